"""The sonde's horizontal drag measured from its release transient (post-flight).

Steady descent cannot tell the horizontal drag: any response time fits a wind that is itself
unknown (:mod:`ground.wind.filter`). The release transient can: the sonde leaves the aircraft
with its airspeed (30-100 m/s relative to the air) and sheds it by seed eq. 1,
``dv/dt = -k (v - w)`` with ``k = r c 0.5 rho CDx Ax V / m``, V the 3-D airspeed: quadratic
drag, a deceleration whose shape over the first seconds fixes ``r`` - the ratio of the true
horizontal drag area to the sonde file's - while the wind it decays to is nearly constant.

:func:`fit_transient` fits, by nonlinear least squares (``scipy.optimize.least_squares``,
soft-L1 loss against the odd glitch), the measured GPS velocities of the first ``window_s``
of the descent with that equation integrated from an unknown initial velocity, with ``ln r``,
through a wind that is a function of height: linear in the depth below the fit's start
(2 x 2 parameters; the fall rate changes through the transient, so a wind linear in *time*
is not a wind linear in height, and fitting one biased ``r`` by 7-10 % on real soundings'
shear), and, when the data demand it, bending at knots every ``knot_spacing_m`` from
``first_knot_m`` down (a sonde falling through a shear layer's edge in those seconds): that
wind is taken when its residuals pay for the extra parameters (the Bayesian information
criterion). The vertical state (altitude for the depth and the density, descent rate for V,
the drag scale ``c`` calibrated on the steady descent) is the
smoother's. A prior ``ln r ~ N(0, ln 2)`` says the sonde file is right to a factor of two.
The uncertainty of ``ln r`` is the fit's (its covariance, scaled by the residuals' reduced
chi-square when above 1) combined with the model's: the change of ``ln r`` when the wind is
let curve (a quadratic in depth), when the fit starts one fix later (eq. 1 holds from the
start on, a canopy still opening does not), and between every other fix and the rest. A fit that tells ``r`` no better than half the
prior's width is not used either. Without a transient
(data that begin in steady descent, or no GPS velocity), or when the transient does not
follow the law (RMS residual above ``max_residual_ms``: the real dropsondes of tests/data,
whose canopies open seconds after the exit at 200-250 m/s, leave 3-8 m/s), or when the fit
runs to a bound, nothing is taken from it: the sonde file's drag stays, with the prior's
uncertainty (which then widens every estimate's sigma, :mod:`ground.wind.postflight`).

Validated on emulated flights (``benchmarks/bench_real_winds.py``): true CDx 0.1/0.3/0.5
with the file saying 0.30, four scenarios at 1-10 Hz, estimates within 0.025 of the truth.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ground.sonde import SondeParams
from ground.wind.filter import FilterHistory, Measurement, WindEstimate
from physics.units import G0_MS2

if TYPE_CHECKING:
    from scipy.optimize import OptimizeResult

#: ln 2: the sonde file's horizontal drag is known to a factor of two (docs/winds.md)
PRIOR_LN_SIGMA = math.log(2.0)


@dataclass(frozen=True, kw_only=True)
class DragFitConfig:
    """Settings of :func:`fit_transient` (SI): the fitted span, the integration step, the
    least relative airspeed at the start that makes a transient (below it there is none to
    fit), the largest RMS residual of a fit that follows the drag law (above it the
    transient is something else - a dropsonde's canopy opening seconds after the exit - and
    nothing is fitted), the largest RMS mismatch of the descent rate with the same law
    (:meth:`_Transient.vertical_mismatch`), the prior's width in ``ln r`` and the bounds
    of ``r``."""

    window_s: float = 30.0
    #: the wind's knots (m below the fit's start), when it bends; 0 spacing: never
    first_knot_m: float = 100.0
    knot_spacing_m: float = 80.0
    step_s: float = 0.05
    min_transient_ms: float = 8.0
    max_residual_ms: float = 0.5
    max_vertical_mismatch_ms: float = 1.0
    min_points: int = 6
    prior_ln_sigma: float = PRIOR_LN_SIGMA
    ratio_bounds: tuple[float, float] = (0.1, 10.0)


@dataclass(frozen=True, kw_only=True)
class DragEstimate:
    """The horizontal drag the data show: ``ratio`` (the drag-rate factor the wind filter
    needs on top of its drag scale) and its 1-sigma in ``ln`` (``ln_sigma``), the
    corresponding ``cd_horizontal`` for the sonde file's horizontal area (drag scale x ratio
    x the file's) and its 1-sigma; ``observed`` whether a transient was fitted
    (else the file's value and the prior), ``reason`` why not, ``initial_airspeed_ms`` the
    fitted horizontal airspeed at the window's start, ``points`` the velocities fitted,
    ``residual_ms`` their RMS residual."""

    ratio: float
    ln_sigma: float
    cd_horizontal: float
    cd_horizontal_sigma: float
    observed: bool
    reason: str = ""
    initial_airspeed_ms: float = math.nan
    points: int = 0
    residual_ms: float = math.nan


def unobserved(sonde: SondeParams, reason: str,
               config: DragFitConfig | None = None) -> DragEstimate:
    """The sonde file's drag with the prior's uncertainty (nothing fitted)."""
    cfg = config if config is not None else DragFitConfig()
    cd = sonde.cd_horizontal
    return DragEstimate(ratio=1.0, ln_sigma=cfg.prior_ln_sigma, cd_horizontal=cd,
                        cd_horizontal_sigma=cd * cfg.prior_ln_sigma, observed=False,
                        reason=reason)


class _Transient:
    """The integration of seed eq. 1 over the window for given parameters."""

    def __init__(self, t0: float, t_end: float, step_s: float,
                 smoothed: Sequence[WindEstimate], sonde: SondeParams) -> None:
        from physics.atmosphere import standard_table

        self.t0 = t0
        self.h = step_s
        self.grid = np.arange(t0, t_end + 1e-9, step_s)
        ts = np.array([e.t_s for e in smoothed])
        z = np.interp(self.grid, ts, [e.alt_msl_m for e in smoothed])
        #: the depth below the window's start (m, the smoothed altitude): the wind's axis
        self.depth_m = z[0] - z
        #: the wind's knots (m below the start; none: a straight wind, :meth:`bent`)
        self.knots_m: list[float] = []
        #: the wind's shape functions beyond the straight line: a ramp per knot
        self._basis: list[np.ndarray] = []
        self.vz = np.interp(self.grid, ts, [e.climb_ms for e in smoothed]).tolist()
        c = np.interp(self.grid, ts, [e.drag_scale for e in smoothed])
        #: the mean drag scale over the window (the vertical calibration, seed eq. 2)
        self.drag_scale = float(np.mean(c))
        rho = np.asarray(standard_table().density_kgm3(z), dtype=float)
        # k = kf x r x V, and vertically kz = kzf x V
        self.kf = (c * 0.5 * rho * sonde.cdx_ax_m2 / sonde.mass_kg).tolist()
        self.kzf = (c * 0.5 * rho * sonde.cdz_az_m2 / sonde.mass_kg).tolist()

    def bent(self, knots_m: Sequence[float]) -> _Transient:
        """The same transient with a wind that may change slope at ``knots_m`` (m below the
        start; those within ``_KNOT_MARGIN_M`` of the window's deepest point are left out):
        the air, the grid and the vertical state shared, not computed again."""
        out = copy.copy(self)
        out.knots_m = [k for k in knots_m if k < self.depth_m[-1] - _KNOT_MARGIN_M]
        out._basis = [np.maximum(self.depth_m - k, 0.0) for k in out.knots_m]
        return out

    def vertical_mismatch(self, p: np.ndarray) -> float:
        """RMS (m/s) of the smoothed descent rate minus the one seed eq. 1 gives with the
        fitted horizontal airspeed (same V), both from the window's start: a horizontal
        decay the vertical does not share (a receiver's velocity filter settling, a canopy
        not yet open) is no drag transient."""
        oe, on = self.velocities(p, False)
        we, wn = self.wind(p, False)
        he, hn = oe - we, on - wn
        vz = self.vz[0]
        err = []
        h = self.h
        for i in range(len(self.grid)):
            err.append(vz - self.vz[i])
            v = math.sqrt(he[i] * he[i] + hn[i] * hn[i] + vz * vz)
            lam = self.kzf[i] * v
            # exponential step of dvz/dt = -g - lam vz
            e = math.exp(-lam * h)
            vz = -G0_MS2 / lam + (vz + G0_MS2 / lam) * e if lam > 1e-9 else vz - G0_MS2 * h
        return float(np.sqrt(np.mean(np.square(err))))

    def n_params(self, curved: bool) -> int:
        """The number of parameters: the wind's (linear, [quadratic,] one slope change per
        knot, east and north each), the initial velocity's two and ``ln r``."""
        return 4 + (2 if curved else 0) + 2 * len(self._basis) + 3

    def scales(self, curved: bool) -> list[float]:
        """Typical sizes of the parameters (``least_squares``'s ``x_scale``)."""
        return ([1.0, 1.0, 0.01, 0.01] + ([1e-4, 1e-4] if curved else [])
                + [0.01, 0.01] * len(self.knots_m) + [1.0, 1.0, 0.1])

    def wind(self, p: np.ndarray, curved: bool) -> tuple[np.ndarray, np.ndarray]:
        """East, north wind on the grid, a function of the depth ``d`` below the window's
        start (the wind is a field in altitude; the sonde's fall rate changes through the
        transient, so a wind linear in time is not one linear in height): linear in ``d``
        (``p[0:4]`` = w0e, w0n, w1e, w1n), with a quadratic term (``p[4:6]``) when
        ``curved``, and a change of slope at each knot (the next pairs: a wind that bends
        as the sonde falls through a shear layer's edge)."""
        d = self.depth_m
        we = p[0] + p[2] * d
        wn = p[1] + p[3] * d
        j = 4
        if curved:
            we = we + p[4] * d * d
            wn = wn + p[5] * d * d
            j = 6
        for shape in self._basis:
            we = we + p[j] * shape
            wn = wn + p[j + 1] * shape
            j += 2
        return we, wn

    def velocities(self, p: np.ndarray, curved: bool) -> tuple[np.ndarray, np.ndarray]:
        """East, north sonde velocity on the grid; ``p`` = (the wind's parameters
        (:meth:`wind`), v0e, v0n, ln r)."""
        v_e, v_n, lr = p[-3], p[-2], p[-1]
        r = math.exp(lr)
        h = self.h
        n = len(self.grid)
        oe = np.empty(n)
        on = np.empty(n)
        we_a, wn_a = self.wind(p, curved)
        wes, wns = we_a.tolist(), wn_a.tolist()
        vz, kf = self.vz, self.kf
        exp, sqrt = math.exp, math.sqrt
        for i in range(n):
            oe[i] = v_e
            on[i] = v_n
            we, wn = wes[i], wns[i]
            de, dn = v_e - we, v_n - wn
            e = exp(-kf[i] * r * sqrt(de * de + dn * dn + vz[i] * vz[i]) * h)
            v_e, v_n = we + de * e, wn + dn * e
        return oe, on


def fit_transient(history: FilterHistory, smoothed: Sequence[WindEstimate],
                  config: DragFitConfig | None = None, *,
                  drag_scale_ln_sigma: float = 0.0) -> DragEstimate:
    """Fit the release transient (module docstring). ``history`` is the wind filter's run
    from the release (its records' GPS velocities are fitted), ``smoothed`` the smoother's
    estimates of the same run (the vertical state) and ``drag_scale_ln_sigma`` the relative
    1-sigma of their drag scale ``c``.

    The ratio ``r`` is what the filter needs (it applies ``c`` itself); the drag it reports,
    ``cd_horizontal``, is ``c r`` times the sonde file's (seed eq. 1: ``k = c r 0.5 rho CDx
    Ax V / m``, the file's mass and area), and its sigma includes that of ``c``."""
    cfg = config if config is not None else DragFitConfig()
    sonde = history.sonde
    recs = [m for m in history.records if m.vel_e_ms is not None]
    if not recs or not smoothed:
        return unobserved(sonde, "no GPS velocity", cfg)
    recs = _release_window(recs, cfg.window_s)
    t0 = recs[0].t_s
    if len(recs) < cfg.min_points or smoothed[0].t_s > t0 + 1.0:
        return unobserved(sonde, "too few velocities in the release window", cfg)
    tm = np.array([m.t_s for m in recs])
    model = _Transient(t0, float(tm[-1]), cfg.step_s, smoothed, sonde)
    fx = _Fixes.on_grid(recs, tm, model, history.config.sigma_vel_ms)
    model, lin = _fit_wind(model, fx, cfg)
    p = lin.x
    airspeed0 = math.hypot(p[-3] - p[0], p[-2] - p[1])
    oe, on = model.velocities(p, False)
    resid = np.hypot(oe[fx.idx] - fx.vel_e, on[fx.idx] - fx.vel_n)
    rms = float(np.sqrt(np.mean(resid * resid)))
    reason = _not_the_drag_law(model, p, airspeed0, rms, cfg)
    if reason:
        return unobserved(sonde, reason, cfg)
    ln_sigma = _ln_ratio_sigma(lin, model, fx, cfg)
    if ln_sigma > 0.5 * cfg.prior_ln_sigma:
        return unobserved(sonde, f"the transient tells the drag only to a factor "
                                 f"{math.exp(ln_sigma):.2f}", cfg)
    ratio = math.exp(p[-1])
    cd = sonde.cd_horizontal * ratio * model.drag_scale
    return DragEstimate(ratio=ratio, ln_sigma=ln_sigma, cd_horizontal=cd,
                        cd_horizontal_sigma=cd * math.hypot(ln_sigma, drag_scale_ln_sigma),
                        observed=True, initial_airspeed_ms=airspeed0, points=len(recs),
                        residual_ms=rms)


def _release_window(recs: list[Measurement], window_s: float) -> list[Measurement]:
    """The records (each with a GPS velocity, in time order) fitted: the first ``window_s``
    (s) of them, from the strongest deceleration within the first half of that on - the
    canopy is open from there (a dropsonde's opens seconds after the exit, which it flies
    ballistically). Never empty when ``recs`` is not."""
    recs = [m for m in recs if m.t_s <= recs[0].t_s + window_s]
    if len(recs) >= 2:
        dv = [math.hypot(b.vel_e_ms - a.vel_e_ms, b.vel_n_ms - a.vel_n_ms)  # type: ignore[operator]
              / max(b.t_s - a.t_s, 1e-3) for a, b in zip(recs[:-1], recs[1:], strict=True)]
        half = [i for i, m in enumerate(recs[:-1]) if m.t_s <= recs[0].t_s + 0.5 * window_s]
        recs = recs[max(half, key=lambda i: dv[i]):]
    return recs


@dataclass(frozen=True)
class _Fixes:
    """The fitted GPS velocities, one entry a fix in time order: ``idx`` the index of the
    model's grid point nearest each fix (clipped to the grid), ``vel_e``, ``vel_n`` the
    measured east and north velocity (m/s) and ``sigma`` their 1-sigma (m/s)."""

    idx: np.ndarray
    vel_e: np.ndarray
    vel_n: np.ndarray
    sigma: np.ndarray

    @classmethod
    def on_grid(cls, recs: list[Measurement], tm: np.ndarray, model: _Transient,
                default_sigma_ms: float) -> _Fixes:
        """The records' velocities at the times ``tm`` (s) on ``model``'s grid; a record
        without its own velocity sigma takes ``default_sigma_ms`` (the filter's)."""
        return cls(idx=np.minimum(np.round((tm - model.t0) / model.h).astype(int),
                                  len(model.grid) - 1),
                   vel_e=np.array([m.vel_e_ms for m in recs]),
                   vel_n=np.array([m.vel_n_ms for m in recs]),
                   sigma=np.array([m.sigma_vel_ms or default_sigma_ms for m in recs]))

    def subset(self, keep: np.ndarray) -> _Fixes:
        """The fixes ``keep`` (indices into these) only."""
        return _Fixes(idx=self.idx[keep], vel_e=self.vel_e[keep], vel_n=self.vel_n[keep],
                      sigma=self.sigma[keep])


def _residuals(p: np.ndarray, m: _Transient, curved: bool, fx: _Fixes,
               prior_ln_sigma: float) -> np.ndarray:
    """The normalised residuals of the parameters ``p`` (:meth:`_Transient.velocities`):
    east then north velocity minus the fixes' over their sigma, then the prior's term
    ``ln r / prior_ln_sigma`` (dimensionless, ``2 len(fx.idx) + 1`` of them)."""
    oe, on = m.velocities(p, curved)
    return np.concatenate([(oe[fx.idx] - fx.vel_e) / fx.sigma, (on[fx.idx] - fx.vel_n) / fx.sigma,
                           [p[-1] / prior_ln_sigma]])


def _least_squares(p0: list[float], m: _Transient, curved: bool, fx: _Fixes,
                   cfg: DragFitConfig) -> OptimizeResult:
    """The soft-L1 fit of :func:`_residuals` from ``p0`` (its ``ln r`` first clipped into
    ``cfg.ratio_bounds``; ``ln r`` bounded there, the wind and the initial velocity free)."""
    from scipy.optimize import least_squares

    lo, hi = math.log(cfg.ratio_bounds[0]), math.log(cfg.ratio_bounds[1])
    p0[-1] = min(max(p0[-1], lo), hi)
    return least_squares(_residuals, p0, args=(m, curved, fx, cfg.prior_ln_sigma),
                         x_scale=m.scales(curved), loss="soft_l1", f_scale=3.0,
                         bounds=([-np.inf] * (len(p0) - 1) + [lo],
                                 [np.inf] * (len(p0) - 1) + [hi]))


def _fit_wind(model: _Transient, fx: _Fixes,
              cfg: DragFitConfig) -> tuple[_Transient, OptimizeResult]:
    """The fit with the wind straight in depth, or bending at the knots (every
    ``cfg.knot_spacing_m`` from ``cfg.first_knot_m`` down, m) if its residuals pay for
    that (the Bayesian information criterion): the model taken and its fit."""
    knots = (np.arange(cfg.first_knot_m, model.depth_m[-1], cfg.knot_spacing_m).tolist()
             if cfg.knot_spacing_m > 0 else [])
    straight = _least_squares([fx.vel_e[-1], fx.vel_n[-1], 0.0, 0.0, fx.vel_e[0], fx.vel_n[0],
                               0.0], model, False, fx, cfg)
    bent_model = model.bent(knots)
    extra = bent_model.n_params(False) - len(straight.x)
    if extra:
        bent = _least_squares(list(straight.x[:4]) + [0.0] * extra + list(straight.x[4:]),
                              bent_model, False, fx, cfg)
        if _bic(bent.fun[:-1], len(bent.x)) < _bic(straight.fun[:-1], len(straight.x)):
            return bent_model, bent
    return model, straight


def _not_the_drag_law(model: _Transient, p: np.ndarray, airspeed0: float, rms: float,
                      cfg: DragFitConfig) -> str:
    """Why the fit ``p`` is no drag transient (the reason :func:`fit_transient` gives), or
    "" when it is one: the fitted airspeed at the first fix ``airspeed0`` (m/s) below
    ``cfg.min_transient_ms``, the RMS velocity residual ``rms`` (m/s) above
    ``cfg.max_residual_ms``, ``ln r`` at a bound, or the descent rate not following."""
    if airspeed0 < cfg.min_transient_ms:
        return f"no release transient (airspeed {airspeed0:.1f} m/s at the first fix)"
    if rms > cfg.max_residual_ms:
        return (f"the transient does not follow the drag law (residual {rms:.2f} m/s: canopy "
                "deployment, receiver)")
    lo, hi = math.log(cfg.ratio_bounds[0]), math.log(cfg.ratio_bounds[1])
    if not lo + _BOUND_MARGIN < p[-1] < hi - _BOUND_MARGIN:
        return "the drag fit ran to its bound"
    vmis = model.vertical_mismatch(p)
    if vmis > cfg.max_vertical_mismatch_ms:
        return f"the descent rate does not follow the fitted transient (RMS {vmis:.1f} m/s)"
    return ""


def _ln_ratio_sigma(lin: OptimizeResult, model: _Transient, fx: _Fixes,
                    cfg: DragFitConfig) -> float:
    """The 1-sigma of the fitted ``ln r`` (module docstring): the fit's own (its covariance,
    scaled by the reduced chi-square when above 1; the prior's width if singular) combined
    with the change of ``ln r`` when the wind is let curve, when the fit starts one fix
    later, and between every other fix and the rest."""
    p = lin.x
    # the shape's own uncertainty: ln r with the wind let curve as well
    alt = _least_squares(list(p[:4]) + [0.0, 0.0] + list(p[4:]), model, True, fx, cfg).x
    n = len(fx.idx)
    res = lin.fun[:2 * n]
    dof = max(len(res) - len(p), 1)
    chi2 = float(res @ res) / dof
    try:
        cov = np.linalg.inv(lin.jac.T @ lin.jac)
        formal = math.sqrt(max(cov[-1, -1], 0.0) * max(chi2, 1.0))
    except np.linalg.LinAlgError:
        formal = cfg.prior_ln_sigma
    # the start: a law that holds from the strongest deceleration on gives the same drag
    # from the next fix on; a canopy still opening does not
    later = _refit(p, fx.subset(np.arange(1, n)), model, cfg)
    # ... and every other fix gives it again (a sampling the law does not care about)
    even = _refit(p, fx.subset(np.arange(0, n, 2)), model, cfg)
    odd = _refit(p, fx.subset(np.arange(1, n, 2)), model, cfg)
    return math.sqrt(formal ** 2 + (alt[-1] - p[-1]) ** 2 + (later - p[-1]) ** 2
                     + 0.25 * (even - odd) ** 2)


def _bic(residuals: np.ndarray, k: int) -> float:
    """The Bayesian information criterion of a least-squares fit with ``k`` parameters, its
    noise scale unknown (``n ln(RSS / n) + k ln n``; the GPS noise is not known)."""
    n = len(residuals)
    rss = max(float(residuals @ residuals), 1e-300)
    return n * math.log(rss / n) + k * math.log(n)


#: A knot closer than this to the window's deepest point has no data below it to bend.
_KNOT_MARGIN_M = 20.0

#: How close to a bound of ln r a fit counts as having run to it.
_BOUND_MARGIN = 0.1


def _refit(p: np.ndarray, fx: _Fixes, model: _Transient, cfg: DragFitConfig) -> float:
    """``ln r`` fitted again (linear wind, from ``p``, whose ``ln r`` lies within the
    bounds) on the fixes ``fx`` only."""
    return float(_least_squares(list(p), model, False, fx, cfg).x[-1])


__all__ = ["PRIOR_LN_SIGMA", "DragEstimate", "DragFitConfig", "fit_transient", "unobserved"]
