"""Predictions inside the ground station: the station observer, and the payload and live CARP
it keeps up to date (see :mod:`ground.predict`); the plans it is given are in
:mod:`ground.predict.plans`, its part of the summary in :mod:`ground.predict.summary`, the
maps it draws in :mod:`ground.predict.maps`."""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ground.carp import (
    CarpSolution,
    Deviations,
    Dispersion,
    Drop,
    Payload,
    WindErrors,
    dispersion_stats,
    fly_payload,
    monte_carlo,
    similarity,
    solve_carp,
    wind_response,
)
from ground.errors import GroundError
from ground.geoexport import (
    DropMap,
)
from ground.predict import summary
from ground.predict.below import FITTED, BelowMethod, WindBelow, WindStructure
from ground.predict.maps import drop_map, write_maps
from ground.predict.plans import CarpPlan, PayloadPlan, PredictionUpdate
from ground.predict.sonde import (
    ImpactKind,
    ImpactPrediction,
    PredictConfig,
    SondePredictor,
    dispersion_fields,
    long_baseline_drag,
)
from ground.sonde import SondeParams
from ground.station import LiveBins, Update, UpdateKind
from ground.wind import WindEstimate, bin_profile
from ground.wind.profile import profile_from_rows
from physics.errors import PhysicsError
from physics.geodesy import LocalChart
from physics.profiles import WindProfile
from physics.trajectory import Release, fly_from
from physics.wind import WindField

log = logging.getLogger(__name__)



def composite_profile(measured: WindProfile | None, below: WindBelow | None,
                      prior: WindProfile | None, top_msl_m: float, step_m: float = 50.0,
                      default_sigma_ms: float = 2.0, fade_length_m: float = 1000.0
                      ) -> WindProfile:
    """The best profile for a payload: the measured levels, the assumption ``below`` the
    sonde (if it is still descending; its sigma is not carried: its errors are correlated
    over the whole layer, see :meth:`WindBelow.deviations`), and above the measured top up
    to ``top_msl_m`` the prior corrected by the top's misfit fading over ``fade_length_m``
    (else persistence of the top level, sigma ``default_sigma_ms``)."""
    alt: list[NDArray[np.float64]] = []
    e: list[NDArray[np.float64]] = []
    n: list[NDArray[np.float64]] = []
    s: list[NDArray[np.float64]] = []
    hi_meas = -math.inf
    if below is not None:
        keep = below.alt_msl_m < below.z0 - 1e-6
        if measured is not None:
            keep &= below.alt_msl_m < measured.alt_min_m
        alt.append(below.alt_msl_m[keep])
        e.append(below.east[keep])
        n.append(below.north[keep])
        s.append(np.zeros(int(np.count_nonzero(keep))))
    if measured is not None:
        hi_meas = measured.alt_max_m
        alt.append(measured.alt_msl_m)
        e.append(measured.wind_e_ms)
        n.append(measured.wind_n_ms)
        s.append(measured.sigma_at(measured.alt_msl_m, default_sigma_ms))
    if not alt:
        raise GroundError("no measured winds yet")
    if top_msl_m > hi_meas + step_m and measured is not None:
        z = np.arange(hi_meas + step_m, top_msl_m + step_m, step_m)
        if prior is not None:
            pe, pn = prior.components(z)
            pe0, pn0 = prior.components(np.array([hi_meas]))
            a = np.exp(-(z - hi_meas) / fade_length_m)
            e.append(pe + (measured.wind_e_ms[-1] - pe0[0]) * a)
            n.append(pn + (measured.wind_n_ms[-1] - pn0[0]) * a)
            s.append(prior.sigma_at(z, default_sigma_ms))
        else:
            e.append(np.full(z.size, measured.wind_e_ms[-1]))
            n.append(np.full(z.size, measured.wind_n_ms[-1]))
            s.append(np.full(z.size, default_sigma_ms))
        alt.append(z)
    a_all = np.concatenate(alt)
    order = np.argsort(a_all, kind="stable")
    a_sorted = a_all[order]
    keep = np.concatenate([[True], np.diff(a_sorted) > 1e-6])
    idx = order[keep]
    return WindProfile(a_all[idx], np.concatenate(e)[idx], np.concatenate(n)[idx],
                       np.concatenate(s)[idx], source="measured+assumed", fmt="composite")


@dataclass(frozen=True, eq=False)
class _OwnErrors:
    """A payload's own errors about its nominal drop: the drop, the wind it was flown
    through, its 0.5 CDx Ax / m (m^2/kg), the members' impacts (m, about the aim) and
    whether the sonde had landed (the profile then is all measured)."""

    drop: Drop
    wind: WindField
    kx_m2kg: float
    east_m: NDArray[np.float64]
    north_m: NDArray[np.float64]
    landed: bool = False


@dataclass(eq=False)
class _Sonde:
    id: str
    chart: LocalChart | None = None
    predictor: SondePredictor | None = None
    fixes: deque = field(default_factory=lambda: deque(maxlen=600))   # (t, ve, vn)
    release_t_s: float | None = None
    release_utc_s: float | None = None
    release_pos: tuple[float, float, float] | None = None            # lat, lon, alt
    aircraft_vel: tuple[float, float] | None = None
    estimates: list[WindEstimate] = field(default_factory=list)
    # the estimates' times (ascending) and altitudes as floats, for the long-baseline drag
    # at every prediction (not rebuilt from the estimates each time)
    est_t_s: list[float] = field(default_factory=list)
    est_alt_m: list[float] = field(default_factory=list)
    bins: LiveBins | None = None
    measured: WindProfile | None = None       # the converged bins, refreshed per prediction
    smoothed: list[WindEstimate] | None = None
    predictions: list[ImpactPrediction] = field(default_factory=list)
    landed: ImpactPrediction | None = None
    last_t_s: float | None = None
    payload_offset: tuple[float, float, float] | None = None         # e, n, dt_s
    payload_t_s: float | None = None
    payload: ImpactPrediction | None = None
    payload_spread: dict[str, float] | None = None        # cep50_m, ... (_payload_spread)
    payload_own: _OwnErrors | None = None
    carp_t_s: float | None = None
    errors: int = 0


def _sigma_ms(est: WindEstimate) -> float:
    return math.hypot(est.sigma_e_ms, est.sigma_n_ms) / math.sqrt(2.0)


#: The update kinds :meth:`LivePredictor.observe` acts on, and the method of each.
_HANDLERS = {UpdateKind.FIX: "_fix", UpdateKind.RELEASE: "_release",
             UpdateKind.ESTIMATE: "_estimate", UpdateKind.LANDING: "_landing",
             UpdateKind.SMOOTHED: "_smoothed"}


class LivePredictor:
    """Predictions inside the ground station (module docstring).

    ``sonde`` the scale sonde the station flies; ``ground_msl_m`` the ground elevation (else
    the CARP target's, else the prior's lowest level - a sounding starts at its station;
    without any, no sonde predictions are made and the summary says so); ``prior`` a prior
    profile (a forecast, an earlier sonde) blended with the measurements below the sonde
    (:mod:`ground.predict.below`); ``payload`` / ``carp`` the optional payload prediction
    and CARP; ``bin_m`` the profile bins the payload and CARP are flown through (and the
    measured profile the model of the winds below is conditioned on); ``structure`` the
    model's fitted constants (default :data:`ground.predict.below.FITTED`); ``options`` the
    command-line options that made it (``tools.predict_args``; the summary's
    ``prediction.options``, which a replay of the folder reads back).

    Deterministic: everything depends on the updates fed and the settings (data time only),
    so a replay reproduces a live run. Prediction failures are counted and logged, never
    raised into the station.
    """

    def __init__(self, sonde: SondeParams, *, ground_msl_m: float | None = None,
                 prior: WindProfile | None = None, config: PredictConfig | None = None,
                 payload: PayloadPlan | None = None, carp: CarpPlan | None = None,
                 bin_m: float = 50.0, structure: WindStructure | None = None,
                 options: dict[str, Any] | None = None) -> None:
        self.sonde = sonde
        self.structure = structure if structure is not None else FITTED
        if ground_msl_m is None and carp is not None:
            ground_msl_m = carp.target.elev_msl_m
        if ground_msl_m is None and prior is not None:
            ground_msl_m = prior.alt_min_m
        self.ground_msl_m = ground_msl_m
        self.prior = prior
        self.cfg = config if config is not None else PredictConfig()
        self.payload_plan = payload
        self.carp_plan = carp
        self.bin_m = float(bin_m)
        self.sondes: dict[str, _Sonde] = {}
        self.primary: str | None = None
        self._handlers: dict[UpdateKind, Callable[[Update], None]] = {
            k: getattr(self, name) for k, name in _HANDLERS.items()}
        self.counters: dict[str, int] = {"sonde_predictions": 0, "payload_predictions": 0,
                                         "carps": 0, "errors": 0, "no_ground": 0}
        self.last_error: str | None = None
        self.carp_solution: CarpSolution | None = None
        self.carp_dispersion: Dispersion | None = None
        self.carp_profile: WindProfile | None = None
        self.carp_final = False
        self.options = options
        self._observers: list[Callable[[PredictionUpdate], None]] = []

    # --- wiring --------------------------------------------------------------------------------
    def subscribe(self, fn: Callable[[PredictionUpdate], None]) -> Callable[[], None]:
        """Call ``fn(update)`` for every prediction from now on; returns an unsubscribe."""
        self._observers.append(fn)

        def unsubscribe() -> None:
            if fn in self._observers:
                self._observers.remove(fn)

        return unsubscribe

    def _publish(self, u: PredictionUpdate) -> None:
        for fn in tuple(self._observers):
            fn(u)

    def _state(self, sonde_id: str) -> _Sonde:
        s = self.sondes.get(sonde_id)
        if s is None:
            s = self.sondes[sonde_id] = _Sonde(sonde_id)
        return s

    @staticmethod
    def sieve() -> Callable[[Update], bool]:
        """A filter of a station's updates, in their order, that passes every update
        :meth:`observe` can act on and drops the rest: the kinds it has no handler for, and a
        sonde's fixes once its release is known (:meth:`_fix` keeps fixes only until
        then, as :meth:`_release` sets it). Fed the sieved updates, a predictor makes the
        very predictions it makes of them all (tested) - for a proxy that sends the updates
        to another process (``ground.net.predict_worker``)."""
        released: set[str] = set()

        def passes(u: Update) -> bool:
            if u.kind is UpdateKind.FIX:
                return u.sonde not in released
            if u.kind is UpdateKind.RELEASE:
                t = u.t_s if u.moment is None else u.moment.t_s
                if t is None:
                    released.discard(u.sonde)
                else:
                    released.add(u.sonde)
            return u.kind in _HANDLERS

        return passes

    def observe(self, u: Update) -> None:
        """The station observer (``station.subscribe(live.observe)``): takes every
        :class:`ground.station.Update`; acts on fixes, releases, estimates, landings and the
        smoothed profile."""
        handler = self._handlers.get(u.kind)
        if handler is None:
            return
        try:
            handler(u)
        except (GroundError, PhysicsError) as exc:
            self.counters["errors"] += 1
            self.last_error = f"sonde {u.sonde}: {exc}"
            log.warning("prediction failed: %s", self.last_error)

    # --- updates -----------------------------------------------------------------------------
    def _fix(self, u: Update) -> None:
        e = u.epoch
        if e is None or u.t_s is None:
            return
        s = self._state(u.sonde)
        ve, vn = e.vel_e_ms, e.vel_n_ms
        if ve is not None and vn is not None and s.release_t_s is None:
            s.fixes.append((u.t_s, ve, vn))

    def _release(self, u: Update) -> None:
        s = self._state(u.sonde)
        m = u.moment
        s.release_t_s = u.t_s if m is None else m.t_s
        s.release_utc_s = u.time_utc_s
        if m is not None and m.lat_deg is not None and m.alt_msl_m is not None:
            s.release_pos = (m.lat_deg, m.lon_deg, m.alt_msl_m)
            s.chart = LocalChart(m.lat_deg, m.lon_deg)
        before = [f for f in s.fixes if f[0] < s.release_t_s]
        if before:
            s.aircraft_vel = (before[-1][1], before[-1][2])
        if self.primary is None:
            self.primary = s.id

    def _estimate(self, u: Update) -> None:
        s = self._state(u.sonde)
        est: WindEstimate | None = u.estimate
        e = u.epoch
        if est is None or u.t_s is None:
            return
        s.estimates.append(est)
        s.est_t_s.append(est.t_s)
        s.est_alt_m.append(est.alt_msl_m)
        if s.bins is None:
            s.bins = LiveBins(self.bin_m)
        s.bins.add(est)
        if s.aircraft_vel is None and len(s.estimates) == 1:
            s.aircraft_vel = (est.vel_e_ms, est.vel_n_ms)   # just after release: the aircraft's
        if self.primary is None:
            self.primary = s.id
        if e is None or not e.has_position:
            return
        if s.release_pos is None and e.alt_msl_m is not None and len(s.estimates) == 1:
            s.release_pos = (e.lat_deg, e.lon_deg, est.alt_msl_m)
        if s.chart is None:
            s.chart = LocalChart(e.lat_deg, e.lon_deg)
        if self.ground_msl_m is None:
            self.counters["no_ground"] += 1
            return
        if s.last_t_s is not None and u.t_s - s.last_t_s < self._interval(s):
            return
        s.last_t_s = u.t_s
        if s.predictor is None:
            s.predictor = SondePredictor(self.sonde, self.ground_msl_m, s.chart, self.prior,
                                         self.cfg, self.structure)
        s.measured = self._measured(s)
        c, c_sigma = est.drag_scale, None
        if self.cfg.long_baseline_drag:
            lb = long_baseline_drag(s.est_t_s, s.est_alt_m, self.sonde,
                                    sigma_alt_m=est.sigma_alt_m)
            if lb is not None:
                c, c_sigma = lb[0], min(max(lb[1], 0.005), self.cfg.drag_rel_sigma)
        pred = s.predictor.predict(
            t_s=u.t_s, lat_deg=e.lat_deg, lon_deg=e.lon_deg, alt_msl_m=est.alt_msl_m,
            vel_e_ms=est.vel_e_ms, vel_n_ms=est.vel_n_ms, climb_ms=est.climb_ms,
            wind_e_ms=est.wind_e_ms, wind_n_ms=est.wind_n_ms, wind_sigma_ms=_sigma_ms(est),
            drag_scale=c, drag_rel_sigma=c_sigma, sigma_alt_m=est.sigma_alt_m,
            time_utc_s=u.time_utc_s, sonde_id=s.id, measured=s.measured)
        s.predictions.append(pred)
        self.counters["sonde_predictions"] += 1
        self._publish(PredictionUpdate("sonde_impact", s.id, u.t_s, prediction=pred))
        if s.id == self.primary:
            self._payload(s, u.t_s, final=False)
            self._carp(s, u.t_s, final=False)

    def _measured(self, s: _Sonde) -> WindProfile | None:
        """The live bins whose estimator had converged (sigma at most ``max_sigma_ms``): what
        the model of the winds below is conditioned on; None before the first."""
        if s.bins is None or not len(s.bins):
            return None
        rows = [r for r in s.bins.rows() if r.sigma_ms <= self.cfg.max_sigma_ms]
        return profile_from_rows(rows, f"sonde {s.id}") if rows else None

    def _interval(self, s: _Sonde) -> float:
        """Seconds of data between two predictions: ``min_interval_s``, or
        ``interval_fraction`` of the last predicted time to impact if longer (a prediction
        costs in proportion to the fall it integrates; far up it also changes slowly)."""
        last = s.predictions[-1].time_to_impact_s if s.predictions else 0.0
        return max(self.cfg.min_interval_s, self.cfg.interval_fraction * last)

    def _landing(self, u: Update) -> None:
        s = self._state(u.sonde)
        m = u.moment
        if m is None or m.lat_deg is None or s.chart is None:
            return
        e, n = (float(v) for v in s.chart.to_enu(m.lat_deg, m.lon_deg))
        s.landed = ImpactPrediction(
            sonde=s.id, kind=ImpactKind.LANDED, t_s=m.t_s, time_utc_s=m.time_utc_s,
            from_alt_msl_m=m.alt_msl_m if m.alt_msl_m is not None else math.nan,
            lat_deg=m.lat_deg, lon_deg=m.lon_deg, east_m=e, north_m=n,
            prior=self.prior is not None, method="landed")
        if s.id == self.primary:
            self._payload(s, m.t_s, final=True)

    def _smoothed(self, u: Update) -> None:
        s = self._state(u.sonde)
        s.smoothed = list(u.estimates)
        if s.id == self.primary and s.smoothed:
            t = u.t_s if u.t_s is not None else (s.last_t_s or 0.0)
            self._payload(s, t, final=True)
            self._carp(s, t, final=True)

    # --- profiles ---------------------------------------------------------------------------
    def best_profile(self, sonde_id: str | None = None, top_msl_m: float = -math.inf
                     ) -> WindProfile:
        """The sonde's measured profile (smoothed if available), the assumption below it while
        it descends, and the prior (or persistence) above it up to ``top_msl_m``."""
        sid = sonde_id or self.primary
        if sid is None or sid not in self.sondes:
            raise GroundError("no sonde has measured winds yet")
        s = self.sondes[sid]
        ests = s.smoothed if s.smoothed else s.estimates
        rows = bin_profile(ests, self.bin_m)
        measured = profile_from_rows(rows, f"sonde {sid}") if rows else None
        if measured is not None:
            # bins the estimator had not converged in (the release transient): dropped
            measured, _ = measured.drop_uncertain(self.cfg.max_sigma_ms)
        below = self.below(s)
        return composite_profile(measured, below, self.prior, top_msl_m,
                                 fade_length_m=self.structure.prior_length_m)

    def below(self, s: _Sonde) -> WindBelow | None:
        """The model's belief about the winds below the sonde while it descends (None once
        it has landed, or without a ground elevation)."""
        if s.landed is not None or s.smoothed is not None or not s.estimates or \
                self.ground_msl_m is None:
            return None
        last = s.estimates[-1]
        measured = s.measured if s.measured is not None else self._measured(s)
        low = min(last.alt_msl_m, measured.alt_min_m if measured else last.alt_msl_m)
        return WindBelow(low, (last.wind_e_ms, last.wind_n_ms), _sigma_ms(last),
                         self.ground_msl_m, measured=measured, prior=self.prior,
                         prior_sigma_ms=self.cfg.prior_sigma_ms,
                         method=BelowMethod(self.cfg.below), structure=self.structure,
                         grid_step_m=self.cfg.grid_step_m)

    def _wind_errors(self, s: _Sonde) -> WindErrors | None:
        """The errors of the winds still below the sonde, for a payload's or the CARP's Monte
        Carlo (None once it has landed): the same model as the sonde's own prediction."""
        below = self.below(s)
        if below is None:
            return None

        def draw(rng: np.random.Generator, n: int) -> Deviations:
            return below.deviations(rng, n, zero_above=True)

        return draw

    # --- the payload --------------------------------------------------------------------------
    def _payload(self, s: _Sonde, t_s: float, *, final: bool) -> None:
        plan = self.payload_plan
        if plan is None or self.ground_msl_m is None or s.chart is None:
            return
        base = s.landed if s.landed is not None else (s.predictions[-1] if s.predictions
                                                      else None)
        if plan.release is not None:
            if final or s.payload_t_s is None or \
                    t_s - s.payload_t_s >= self.cfg.payload_interval_s:
                s.payload_t_s = t_s
                s.payload = self._payload_own_release(s, plan, t_s, base)
                self.counters["payload_predictions"] += 1
                self._publish(PredictionUpdate("payload_impact", s.id, t_s, s.payload))
            return
        if base is None or s.release_pos is None:
            return
        if final or s.payload_offset is None or s.payload_t_s is None or \
                t_s - s.payload_t_s >= self.cfg.payload_interval_s:
            s.payload_t_s = t_s
            s.payload_offset = self._payload_offset(s, plan)
            s.payload_spread = self._payload_spread(s, plan, final=final)
        de, dn, dt = s.payload_offset
        lat, lon = s.chart.to_geodetic(base.east_m + de, base.north_m + dn)
        method = "sonde_track" if (de, dn) == self._release_shift(s, plan) else \
            "sonde_track+difference"
        when = base.time_utc_s
        p = replace(base, kind=ImpactKind.PAYLOAD, t_s=t_s, time_utc_s=when,
                    lat_deg=float(lat), lon_deg=float(lon),
                    east_m=base.east_m + de, north_m=base.north_m + dn,
                    time_to_impact_s=base.time_to_impact_s + dt, method=method,
                    **(s.payload_spread or {}), members=self.cfg.carp_live_members)
        s.payload = p
        self.counters["payload_predictions"] += 1
        self._publish(PredictionUpdate("payload_impact", s.id, t_s, p))

    def _release_shift(self, s: _Sonde, plan: PayloadPlan) -> tuple[float, float]:
        v = s.aircraft_vel or (0.0, 0.0)
        d = float(plan.delay_s or 0.0)
        return (v[0] * d, v[1] * d)

    def _payload_offset(self, s: _Sonde, plan: PayloadPlan) -> tuple[float, float, float]:
        """(east, north, time) to add to the sonde's impact: the aircraft's motion over the
        delay, plus - for a payload not similar to the sonde - the difference of the two
        systems flown from the same release state through the best profile."""
        de, dn = self._release_shift(s, plan)
        dt = float(plan.delay_s or 0.0)
        sd = self.sonde
        as_payload = Payload("sonde", sd.mass_kg, sd.cd_vertical, sd.reference_area_m2,
                             sd.cd_horizontal, sd.horizontal_area_m2)
        kz, kx = similarity(plan.payload, as_payload)
        tol = self.cfg.similar_tolerance
        if abs(kz - 1) <= tol and abs(kx - 1) <= 5 * tol:
            return de, dn, dt
        assert s.release_pos is not None and self.ground_msl_m is not None
        prof = self.best_profile(s.id, s.release_pos[2])
        wind = prof.field()
        v = s.aircraft_vel or (0.0, 0.0)
        pos = np.array([0.0, 0.0, s.release_pos[2]])
        out = []
        for p in (plan.payload, as_payload):
            tr = fly_from(pos, np.array([v[0], v[1], 0.0]), 0.0, p.body(), wind,
                          ground_msl_m=self.ground_msl_m, dt_s=self.cfg.dt_s, record_every=None,
                          stiff_limit=self.cfg.stiff_limit)
            out.append((tr.impact_pos_m[0, 0], tr.impact_pos_m[0, 1], tr.impact_t_s[0]))
        (pe, pn, pt), (se, sn, st) = out
        return de + float(pe - se), dn + float(pn - sn), dt + float(pt - st)

    def _payload_spread(self, s: _Sonde, plan: PayloadPlan, *, final: bool
                        ) -> dict[str, float]:
        """The spread of a payload's impact about its sonde-track prediction, as the CARP's:
        its own errors (:meth:`_payload_own_errors`) plus those of the winds still below the
        sonde (the model of the sonde's own prediction, by the linear response of the
        payload's nominal fall; none once it has landed)."""
        if s.payload_own is None or (final and not s.payload_own.landed):
            s.payload_own = self._payload_own_errors(s, plan)
        own = s.payload_own
        east, north = own.east_m, own.north_m
        draw = self._wind_errors(s)
        if draw is not None:
            dev = draw(np.random.default_rng(self.cfg.seed), east.size)
            de, dn = wind_response(own.drop.fall, own.kx_m2kg, own.wind, dev)
            east, north = east + de, north + dn
        return dispersion_fields(dispersion_stats(east, north, own.drop.aim_m))

    def _payload_own_errors(self, s: _Sonde, plan: PayloadPlan) -> _OwnErrors:
        """The payload's own errors - mass, drag, area, horizontal drag and release timing
        (``plan.sources``) - as a Monte Carlo of its drop from where the aircraft was
        ``delay_s`` after the sonde, through the best profile (at the first payload
        prediction and once the sonde has landed: 0.4 s each). The profile's own errors do
        not enter: the sonde flew through the winds it measured."""
        assert s.release_pos is not None and self.ground_msl_m is not None
        z = float(s.release_pos[2])
        wind = self.best_profile(s.id, z).field()
        ve, vn = s.aircraft_vel or (0.0, 0.0)
        de, dn = self._release_shift(s, plan)
        we, wn = (float(c[0]) for c in wind.components(np.array([z])))
        ae, an = ve - we, vn - wn               # the aircraft's motion through the air
        release = Release(alt_msl_m=z, heading_deg=math.degrees(math.atan2(ae, an)) % 360.0,
                          tas_ms=math.hypot(ae, an), east_m=de, north_m=dn)
        fall = fly_payload(plan.payload, release, wind, self.ground_msl_m)
        drop = Drop(plan.payload, release, self.ground_msl_m, fall, (ve, vn),
                    (float(fall.impact_m[0]), float(fall.impact_m[1])))
        sources = replace(plan.sources, wind_sigma_scale=0.0, wind_sigma_floor_ms=0.0)
        disp = monte_carlo(drop, wind, None, sources, members=self.cfg.carp_live_members,
                           seed=self.cfg.seed)
        return _OwnErrors(drop, wind, plan.payload.kx_m2kg, disp.east_m, disp.north_m,
                          landed=s.landed is not None)

    def _payload_own_release(self, s: _Sonde, plan: PayloadPlan, t_s: float,
                             base: ImpactPrediction | None) -> ImpactPrediction:
        rel = plan.release
        assert rel is not None and s.chart is not None and self.ground_msl_m is not None
        prof = self.best_profile(s.id, rel.alt_msl_m)
        wind = prof.field()
        e0, n0 = (float(v) for v in s.chart.to_enu(rel.lat_deg, rel.lon_deg))
        release = Release(alt_msl_m=rel.alt_msl_m, heading_deg=rel.heading_deg,
                          airspeed_kias=rel.airspeed_kias, east_m=e0, north_m=n0)
        fall = fly_payload(plan.payload, release, wind, self.ground_msl_m)
        v0 = release.initial_state(wind, 1)[1][0]
        drop = Drop(plan.payload, release, self.ground_msl_m, fall, (float(v0[0]), float(v0[1])),
                    (float(fall.impact_m[0]), float(fall.impact_m[1])))
        disp = monte_carlo(drop, wind, prof, plan.sources, members=self.cfg.carp_live_members,
                           seed=self.cfg.seed, wind_errors=self._wind_errors(s))
        st = disp.stats
        lat, lon = s.chart.to_geodetic(fall.impact_m[0], fall.impact_m[1])
        when = rel.time_utc_s
        return ImpactPrediction(sonde=s.id, kind=ImpactKind.PAYLOAD, t_s=t_s, time_utc_s=when,
                                from_alt_msl_m=rel.alt_msl_m, lat_deg=float(lat),
                                lon_deg=float(lon), east_m=float(fall.impact_m[0]),
                                north_m=float(fall.impact_m[1]),
                                time_to_impact_s=fall.duration_s, **dispersion_fields(st),
                                members=disp.east_m.size, prior=self.prior is not None,
                                method="profile")

    # --- CARP ---------------------------------------------------------------------------------
    def _carp(self, s: _Sonde, t_s: float, *, final: bool) -> None:
        plan = self.carp_plan
        if plan is None or self.carp_final:
            return
        if not final and s.carp_t_s is not None and t_s - s.carp_t_s < self.cfg.carp_interval_s:
            return
        s.carp_t_s = t_s
        top = plan.target.elev_msl_m + plan.approach.release_alt_agl_m
        prof = self.best_profile(s.id, top)
        wind = prof.field()
        sol = solve_carp(plan.payload, plan.target, plan.approach, wind)
        members = plan.members if final else min(plan.members, self.cfg.carp_live_members)
        disp = monte_carlo(sol.drop(), wind, prof, plan.sources, members=members, seed=plan.seed,
                           wind_errors=self._wind_errors(s))
        self.carp_solution, self.carp_dispersion, self.carp_profile = sol, disp, prof
        self.carp_final = final
        self.counters["carps"] += 1
        self._publish(PredictionUpdate("carp", s.id, t_s, solution=sol, dispersion=disp))

    # --- products -------------------------------------------------------------------------------
    def latest(self, sonde_id: str) -> ImpactPrediction | None:
        """The sonde's landing if it landed, else its latest prediction."""
        s = self.sondes.get(sonde_id)
        if s is None:
            return None
        return s.landed or (s.predictions[-1] if s.predictions else None)

    def thinned(self, sonde_id: str) -> list[ImpactPrediction]:
        """The predictions every ``summary_every_s`` of data time, and the last one."""
        s = self.sondes.get(sonde_id)
        if s is None or not s.predictions:
            return []
        out: list[ImpactPrediction] = []
        for p in s.predictions:
            if not out or p.t_s - out[-1].t_s >= self.cfg.summary_every_s - 1e-9:
                out.append(p)
        if out[-1] is not s.predictions[-1]:
            out.append(s.predictions[-1])
        return out

    def payload_json(self) -> dict[str, Any] | None:
        """The summary's ``payload`` section (:func:`ground.predict.summary.payload_json`)."""
        return summary.payload_json(self)

    def carp_json(self) -> dict[str, Any] | None:
        """The summary's ``carp`` section (:func:`ground.predict.summary.carp_section`)."""
        return summary.carp_section(self)

    def apply_to_summary(self, doc: dict[str, Any]) -> dict[str, Any]:
        """Fill the summary JSON (:func:`ground.predict.summary.apply_to_summary`)."""
        return summary.apply_to_summary(self, doc)

    def write_maps(self, folder: str | Path, stem: str = "drop") -> list[Path]:
        """``folder/drop.geojson`` and ``folder/drop.kml`` (:func:`ground.predict.maps.write_maps`)."""
        return write_maps(self, folder, stem)

    def drop_map(self, title: str = "chutewind drop") -> DropMap:
        """Target, release point, run-in, predicted impacts, landings, ellipses
        (:func:`ground.predict.maps.drop_map`)."""
        return drop_map(self, title)
