"""The sonde's landing from its state: the assumption below it, the ensemble, the predictor
(see :mod:`ground.predict`)."""

from __future__ import annotations

import bisect
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ground.carp import ResponseWeights, dispersion_stats, fall_of
from ground.errors import GroundError
from ground.predict.below import GUESSES, BelowMethod, WindBelow, WindStructure, t_scales
from ground.sonde import SondeParams
from physics.atmosphere import standard_table
from physics.errors import PhysicsError
from physics.geodesy import LocalChart
from physics.profiles import WindProfile
from physics.trajectory import DescentBody, fly_from
from physics.units import G0_MS2

log = logging.getLogger(__name__)


def iso_utc(t_s: float | None) -> str | None:
    """POSIX seconds as ISO 8601 UTC with milliseconds and ``Z`` (None for None)."""
    if t_s is None or not math.isfinite(t_s):
        return None
    ms = round(t_s * 1000.0)
    return datetime.fromtimestamp(ms // 1000, tz=UTC).strftime("%Y-%m-%dT%H:%M:%S") \
        + f".{ms % 1000:03d}Z"


def _r(x: float | None, nd: int) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), nd)


@dataclass(frozen=True)
class PredictConfig:
    """Settings of the predictors (module docstring). Lengths m, speeds m/s, times s."""

    min_interval_s: float = 1.0
    interval_fraction: float = 0.01
    members: int = 1000
    seed: int = 0
    #: the guess of the wind below the sonde without a prior (ground.predict.below)
    below: str = str(BelowMethod.BOUNDARY_LAYER)
    #: the prior's 1-sigma per component (None: the fitted default, WindStructure)
    prior_sigma_ms: float | None = None
    drag_rel_sigma: float = 0.03
    grid_step_m: float = 25.0
    dt_s: float = 1.0
    #: the integrator's split threshold for the predictions' flights (physics.trajectory;
    #: the truth uses 0.5): half the substeps for an impact within centimetres (7 mm for a
    #: 7 km sonde fall, 11 cm for a C-9 from an aircraft at 130 kt)
    stiff_limit: float = 1.0
    payload_interval_s: float = 10.0
    carp_interval_s: float = 60.0
    carp_live_members: int = 200
    summary_every_s: float = 10.0
    similar_tolerance: float = 0.02
    max_sigma_ms: float = 1.0
    long_baseline_drag: bool = True

    def __post_init__(self) -> None:
        for k in self.__dataclass_fields__:
            v = getattr(self, k)
            if isinstance(v, bool) or k == "below" or (k == "prior_sigma_ms" and v is None):
                continue
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise GroundError(f"prediction setting {k} must be a finite number >= 0, "
                                  f"got {v!r}", data=v)
        if self.members < 2 or self.dt_s <= 0 or self.grid_step_m <= 0 \
                or not 0 < self.stiff_limit < 2:
            raise GroundError("prediction needs members >= 2, positive grid step and time "
                              "step, and a stiff limit in (0, 2)")
        if self.below not in GUESSES:
            raise GroundError(f"unknown guess of the wind below {self.below!r} (known: "
                              f"{', '.join(GUESSES)})", data=self.below)
        if self.prior_sigma_ms is not None and self.prior_sigma_ms <= 0:
            raise GroundError(f"prior sigma must be > 0 m/s, got {self.prior_sigma_ms}")

    def as_json(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


# --- predictions --------------------------------------------------------------------------------
def dispersion_fields(stats: dict[str, float]) -> dict[str, float]:
    """The spread of :func:`ground.carp.dispersion_stats` as :class:`ImpactPrediction` fields."""
    return {"cep50_m": stats["cep50_m"], "cep90_m": stats["cep90_m"],
            "sigma_major_m": stats["semi_major_m"], "sigma_minor_m": stats["semi_minor_m"],
            "orientation_deg": stats["orientation_deg"]}


class ImpactKind(StrEnum):
    """What an :class:`ImpactPrediction` is the landing of."""

    SONDE = "sonde"        # the sonde's, from its state
    LANDED = "landed"      # the sonde's landing point, seen
    PAYLOAD = "payload"    # the full-size payload's


@dataclass(frozen=True, kw_only=True)
class ImpactPrediction:
    """A predicted landing point (WGS84) with its uncertainty (m; ellipse 1 sigma, major-axis
    compass bearing), made at ``t_s`` (track axis) / ``time_utc_s`` from ``from_alt_msl_m``;
    ``east_m``/``north_m`` in the sonde's chart. ``kind``: ``sonde`` (from its state),
    ``landed`` (its landing point), ``payload`` (the full-size payload's)."""

    sonde: str
    kind: ImpactKind
    t_s: float
    time_utc_s: float | None
    from_alt_msl_m: float
    lat_deg: float
    lon_deg: float
    east_m: float
    north_m: float
    time_to_impact_s: float = 0.0
    cep50_m: float = 0.0
    cep90_m: float = 0.0
    sigma_major_m: float = 0.0
    sigma_minor_m: float = 0.0
    orientation_deg: float = 0.0
    members: int = 0
    prior: bool = False
    method: str = "fall"

    @property
    def impact_time_utc_s(self) -> float | None:
        if self.time_utc_s is None:
            return None
        return self.time_utc_s + self.time_to_impact_s

    def as_json(self) -> dict[str, Any]:
        """docs/design.md's ``predicted_impacts`` entry, extended."""
        return {"time_utc": iso_utc(self.time_utc_s), "lat_deg": _r(self.lat_deg, 7),
                "lon_deg": _r(self.lon_deg, 7), "from_alt_msl_m": _r(self.from_alt_msl_m, 1),
                "impact_time_utc": iso_utc(self.impact_time_utc_s),
                "time_to_impact_s": _r(self.time_to_impact_s, 1),
                "cep50_m": _r(self.cep50_m, 1), "cep90_m": _r(self.cep90_m, 1),
                "sigma_major_m": _r(self.sigma_major_m, 1),
                "sigma_minor_m": _r(self.sigma_minor_m, 1),
                "orientation_deg": _r(self.orientation_deg, 1), "method": self.method,
                "prior": self.prior}


@dataclass(frozen=True)
class _Template:
    """A flown remaining fall (nominal and +1 sigma drag) and its linear-response weights."""

    nominal: ResponseWeights
    plus: ResponseWeights
    drag_scale: float
    t_s: float
    vz: NDArray[np.float64]          # vertical velocity at the nominal's samples


class SondePredictor:
    """One sonde's landing from its state (module docstring). Pure: no station, no clock.

    Cost: a full flight of the remaining fall (:func:`physics.trajectory.fly_from`, two
    members) is a few hundred integrator steps. It is flown when needed - the first time,
    while the sonde still carries the aircraft's speed (horizontal airspeed above a third of
    the descent rate: the drag is then not linear in the wind), when the calibrated drag
    changes by ``template_drag_tolerance`` (3 %: as far apart as the two flown members), when
    the descent rate departs from the flown one by 25 %, and at least every
    ``template_max_age_s``. In between, a prediction reuses that flight: below the
    sonde's altitude the flown vertical motion holds, and the horizontal motion through the
    new winds is the exact solution of the linear drag response along it
    (:class:`ground.carp.ResponseWeights`), and a drag recalibrated since (within 3 %) is
    interpolated between the two flown members (the landing is smooth in the drag: a
    second-order error of about 1e-4 of the drift); tests and benchmarks/bench_predict.py
    check it against fresh flights (agreement within about a metre).
    """

    template_max_age_s = 180.0
    #: the relative drag change that needs a fresh flight (within it the two flown drags,
    #: ``drag_rel_sigma`` apart, are interpolated)
    template_drag_tolerance = 0.03

    def __init__(self, sonde: SondeParams, ground_msl_m: float, chart: LocalChart,
                 prior: WindProfile | None = None, config: PredictConfig = PredictConfig(),
                 structure: WindStructure | None = None) -> None:
        self.sonde = sonde
        self.ground_msl_m = float(ground_msl_m)
        self.chart = chart
        self.prior = prior
        self.cfg = config
        self.structure = structure
        self.last_below: WindBelow | None = None
        self.flights = 0
        self._tpl: _Template | None = None

    def _kx(self, c: float) -> float:
        sd = self.sonde
        return 0.5 * sd.cd_horizontal * sd.horizontal_area_m2 / sd.mass_kg * c

    def _stale(self, t_s: float, alt: float, climb: float, airspeed_h: float, c: float) -> bool:
        tpl = self._tpl
        if tpl is None or airspeed_h > abs(climb) / 3.0 + 1.0:
            return True
        if abs(c / tpl.drag_scale - 1.0) > self.template_drag_tolerance \
                or t_s - tpl.t_s > self.template_max_age_s:
            return True
        z = tpl.nominal.alt_msl_m
        if not z[-1] < alt <= z[0]:
            return True
        # the vertical velocity relaxes to the terminal rate within a second (rate 2 kz rho V,
        # about 3 1/s), so only a gross departure (still accelerating after release) counts;
        # the filter's climb rate from NMEA altitudes is noisy by about 1 m/s
        vz = float(np.interp(-alt, -z, tpl.vz))
        return abs(climb - vz) > 0.25 * abs(vz) + 0.5

    def _fly(self, t_s: float, pos: NDArray[np.float64], vel: NDArray[np.float64],
             wind: Any, c: float, sonde_id: str) -> tuple[_Template, NDArray[np.float64]]:
        sd = self.sonde
        cfg = self.cfg
        mass = np.array([sd.mass_kg / c, sd.mass_kg / (c * (1.0 + cfg.drag_rel_sigma))])
        body = DescentBody(mass, sd.cd_vertical, sd.reference_area_m2, sd.cd_horizontal,
                           sd.horizontal_area_m2)
        try:
            tr = fly_from(np.array([pos, pos]), np.array([vel, vel]), t_s, body, wind,
                          ground_msl_m=self.ground_msl_m, dt_s=cfg.dt_s, record_every=1,
                          stiff_limit=cfg.stiff_limit)
        except PhysicsError as exc:
            raise GroundError(f"sonde {sonde_id}: cannot fly the remaining fall: {exc}") from exc
        self.flights += 1
        f0, f1 = fall_of(tr, wind, 0), fall_of(tr, wind, 1)
        tpl = _Template(ResponseWeights.of(f0, self._kx(c), wind),
                        ResponseWeights.of(f1, self._kx(c * (1 + cfg.drag_rel_sigma)), wind),
                        c, t_s, f0.vel_ms[:, 2].copy())
        return tpl, tr.impact_pos_m[:, :2] - pos[:2]

    @staticmethod
    def _displacement(w: ResponseWeights, alt: float, u0: tuple[float, float],
                      we: NDArray[np.float64], wn: NDArray[np.float64], first: int = 0
                      ) -> tuple[NDArray[np.float64], float]:
        """Displacement (2,) - or (2, N) for winds (T-1-first, N) - from ``alt`` with
        velocity ``u0`` through winds at the fall's mid-altitudes from interval ``first`` on
        (at most the interval ``alt`` is in); and the remaining time."""
        m, s0, wm, t_rem = w.suffix(alt)
        rest = w.interval[m + 1:]
        j = m - first
        x = s0 * u0[0] + wm * we[j] + rest @ we[j + 1:]
        y = s0 * u0[1] + wm * wn[j] + rest @ wn[j + 1:]
        return np.array([x, y]), t_rem

    def predict(self, *, t_s: float, lat_deg: float, lon_deg: float, alt_msl_m: float,
                vel_e_ms: float, vel_n_ms: float, climb_ms: float, wind_e_ms: float,
                wind_n_ms: float, wind_sigma_ms: float, drag_scale: float = 1.0,
                drag_rel_sigma: float | None = None, sigma_alt_m: float = 0.0,
                time_utc_s: float | None = None, sonde_id: str = "",
                measured: WindProfile | None = None) -> ImpactPrediction:
        """The predicted landing (velocities m/s, ``climb_ms`` positive up; the wind where the
        sonde is with its 1-sigma per component; ``drag_scale`` the filter's calibration;
        ``drag_rel_sigma`` its relative 1-sigma (default the config's); ``sigma_alt_m`` the
        altitude's 1-sigma: a GPS altitude error of dz moves the landing by the final ground
        velocity times dz / descent rate); ``measured`` the profile measured so far (the
        converged bins; None: no wind measured yet, method ``no_wind_yet`` or ``prior``)."""
        cfg = self.cfg
        e0, n0 = (float(v) for v in self.chart.to_enu(lat_deg, lon_deg))
        prior = self.prior is not None
        if alt_msl_m <= self.ground_msl_m + 0.5:
            return ImpactPrediction(sonde=sonde_id, kind=ImpactKind.SONDE, t_s=t_s,
                                    time_utc_s=time_utc_s, from_alt_msl_m=alt_msl_m,
                                    lat_deg=lat_deg, lon_deg=lon_deg, east_m=e0, north_m=n0,
                                    prior=prior, method="on_ground")
        below = self.below(alt_msl_m, (wind_e_ms, wind_n_ms), wind_sigma_ms, measured)
        wind = below.field()
        c = max(float(drag_scale), 1e-3)
        u0 = (float(vel_e_ms), float(vel_n_ms))
        airspeed_h = math.hypot(u0[0] - wind_e_ms, u0[1] - wind_n_ms)
        flown = None
        if self._stale(t_s, alt_msl_m, climb_ms, airspeed_h, c):
            self._tpl, flown = self._fly(t_s, np.array([e0, n0, alt_msl_m]),
                                         np.array([u0[0], u0[1], climb_ms]), wind, c, sonde_id)
        tpl = self._tpl
        assert tpl is not None
        w = tpl.nominal
        we, wn = (np.broadcast_to(np.asarray(v, dtype=float), w.alt_mid_m.shape)
                  for v in wind.components(w.alt_mid_m, t_s))
        if flown is not None:                     # a fresh flight: its impacts are exact
            nominal, plus = flown[0], flown[1] - flown[0]
            t_rem = float(w.t_s[-1] - w.t_s[0])
        else:
            nominal, t_rem = self._displacement(w, alt_msl_m, u0, we, wn)
            wp = tpl.plus
            pe, pn = (np.broadcast_to(np.asarray(v, dtype=float), wp.alt_mid_m.shape)
                      for v in wind.components(wp.alt_mid_m, t_s))
            xp, tp = self._displacement(wp, alt_msl_m, u0, pe, pn)
            plus = xp - nominal
            # the drag calibrated since the flight (within 3 %): interpolate between the two
            # flown drags (a 1 % drag change is 0.5 % of the fall time: 20 m in 10 m/s)
            f = (c / tpl.drag_scale - 1.0) / cfg.drag_rel_sigma
            nominal = nominal + f * plus
            t_rem = t_rem + f * (tp - t_rem)
        rng = np.random.default_rng(cfg.seed)
        n = int(cfg.members)
        eps = rng.standard_normal(n)
        # the wind below: the displacement is linear in its errors, so each part of them
        # moves the landing by a Gaussian (or Student-t) of exactly known sigma per component
        # (a template flown from higher up holds intervals already behind the sonde: skipped)
        m, _, wm, _ = w.suffix(alt_msl_m)
        iw = np.concatenate([[wm], w.interval[m + 1:]])
        spread = np.zeros((2, n))
        for sd, dof in below.response_sigmas(w.alt_mid_m[m:], iw):
            spread += sd * rng.standard_normal((2, n)) * t_scales(rng, dof, n)
        if drag_rel_sigma is not None:
            eps = eps * (drag_rel_sigma / cfg.drag_rel_sigma)   # plus is the config's 1 sigma
        east = e0 + nominal[0] + eps * plus[0] + spread[0]
        north = n0 + nominal[1] + eps * plus[1] + spread[1]
        if sigma_alt_m > 0:
            # the fall ends dz / |vz| earlier or later, at the ground velocity (the wind there)
            zg = np.array([self.ground_msl_m])
            ge, gn = (float(np.ravel(v)[0]) for v in wind.components(zg, t_s))
            vz = abs(float(tpl.vz[-1])) or 1.0
            ez = rng.standard_normal(n) * (sigma_alt_m / vz)
            east = east + ez * ge
            north = north + ez * gn
        ie, in_ = e0 + float(nominal[0]), n0 + float(nominal[1])
        st = dispersion_stats(east, north, (ie, in_))
        lat, lon = self.chart.to_geodetic(ie, in_)
        return ImpactPrediction(sonde=sonde_id, kind=ImpactKind.SONDE, t_s=t_s,
                                time_utc_s=time_utc_s, from_alt_msl_m=alt_msl_m,
                                lat_deg=float(lat), lon_deg=float(lon), east_m=ie, north_m=in_,
                                time_to_impact_s=t_rem, **dispersion_fields(st), members=n,
                                prior=prior, method=str(below.method))

    def below(self, alt_msl_m: float, w0_ms: tuple[float, float], sigma0_ms: float,
              measured: WindProfile | None) -> WindBelow:
        """The model's belief about the wind below ``alt_msl_m`` (ground.predict.below)."""
        self.last_below = WindBelow(
            alt_msl_m, w0_ms, sigma0_ms, self.ground_msl_m, measured=measured,
            prior=self.prior, prior_sigma_ms=self.cfg.prior_sigma_ms,
            method=BelowMethod(self.cfg.below), structure=self.structure,
            grid_step_m=self.cfg.grid_step_m)
        return self.last_below


def long_baseline_drag(t_s: Sequence[float], alt_msl_m: Sequence[float],
                       sonde: SondeParams, *, skip_s: float = 30.0, min_drop_m: float = 300.0,
                       edge_s: float = 5.0, sigma_alt_m: float = 4.0
                       ) -> tuple[float, float] | None:
    """The drag scale from the whole descent so far, and its relative 1-sigma.

    The wind filter calibrates the drag from the recent descent rate, which a GPS altitude
    error drifting over 100 s (Gauss-Markov, 4 m) biases by a few per cent - 20 to 40 m of
    landing error in a 10 m/s wind. Over a long baseline the same error is small: from
    ``skip_s`` after the first estimate (the release transient) to now, the observed time
    between the two ends (each averaged over ``edge_s``) against the steady-descent time of
    the sonde file's drag, seed eq. 2 integrated over the standard atmosphere
    (``T1 = int dz / v(z)``), gives ``c = (T_obs / T1)^2`` (the descent rate scales as
    ``c^-1/2``). Its error: ``2 sqrt(2) sigma_alt / drop``. None until ``min_drop_m`` of
    descent is covered.

    ``t_s`` ascending (a sonde's estimates always are: the track drops repeated and
    backward times), a list or an array: the two end windows are found by bisection and only
    they are read, so a prediction costs the same late in a flight as early.
    """
    n = len(t_s)
    if n < 4:
        return None
    i0 = bisect.bisect_left(t_s, t_s[0] + skip_s)
    if n - i0 < 4:
        return None
    ia = bisect.bisect_right(t_s, t_s[i0] + edge_s, lo=i0)
    ib = bisect.bisect_left(t_s, t_s[-1] - edge_s, lo=i0)
    ta, tb = np.array(t_s[i0:ia], dtype=float), np.array(t_s[ib:], dtype=float)
    za = float(np.array(alt_msl_m[i0:ia], dtype=float).mean())
    zb = float(np.array(alt_msl_m[ib:], dtype=float).mean())
    drop = za - zb
    if drop < min_drop_m:
        return None
    dt = float(tb.mean() - ta.mean())
    grid = np.linspace(zb, za, 400)
    rho = standard_table().density_kgm3(grid)
    inv_v = np.sqrt(0.5 * rho * sonde.cdz_az_m2 / (sonde.mass_kg * G0_MS2))
    t1 = float(np.sum(0.5 * (inv_v[1:] + inv_v[:-1]) * np.diff(grid)))
    if not (dt > 0 and t1 > 0):
        return None
    return (dt / t1) ** 2, 2.0 * math.sqrt(2.0) * sigma_alt_m / drop
