"""The real-time wind estimator: a Kalman filter whose process model is the sonde's drag.

Why: a parachute sonde is not a perfect tracer. Seed eq. 1 gives ``dv/dt = -k (v - w)`` with
``k = 0.5 rho CDx Ax V / m`` (about 0.27 1/s for the default sonde (docs/design.md) at sea level, a
response time of 3.7 s), so in a shear the GPS velocity lags the wind by about ``tau dw/dt =
tau x shear x descent rate`` (0.3-0.9 m/s in real shear), and right after release the sonde
still carries the aircraft's speed. The filter inverts that response.

State (ENU about the caller's reference; altitudes MSL):

- per horizontal axis (east and north, sharing one covariance: same model, same measurement
  times, same noise): ``[p, v, w, a, e]`` = sonde position, sonde velocity, wind, wind rate
  ``dw/dt``, and the GPS position error (first-order Gauss-Markov, ``pos_gm_sigma_m`` /
  ``pos_gm_tau_s``). The wind is an integrated random walk whose driving noise comes from a
  vertical shear spectrum: with ``d2w/dz2`` white in altitude with density ``shear_psd``
  (1/(m s^2)), the wind seen by a sonde descending at ``vz`` has ``d2w/dt2`` white in time with
  density ``shear_psd x |vz|^3``. The default 3e-6 is three times the saturated gravity-wave
  spectrum of horizontal wind, ``F(m) = N^2 / (6 m^3)`` (Smith, Fritts & VanZandt 1987, per
  component), at a 150 m vertical wavelength with N = 0.012 1/s: ``q = F(m) m^4 = N^2 m / 6``
  = 1e-6.
- vertical: ``[z, vz, ez, c]`` = altitude, vertical velocity, GPS altitude error (Gauss-Markov)
  and a drag scale ``c`` (random walk about 1). NMEA gives no vertical velocity: ``vz`` comes
  from the altitude track through the vertical drag equation ``dvz/dt = -g - c kz vz`` (an
  extended Kalman filter; a vertical velocity, when the wire has one, is a measurement too).
  ``c`` is calibrated in steady descent only (not while the horizontal airspeed exceeds the
  descent rate, i.e. in the release transient), where it becomes whatever explains the
  observed descent rate. With ``adapt_drag`` (default) it also scales the horizontal k: mass,
  CDz Az and density errors scale both drag rates alike, so they are calibrated out, leaving
  the horizontal drag rate as
  ``k = (CDx Ax / CDz Az) g V / vz^2``: only the sonde's drag-area *ratio* must be known. That
  ratio (the seed's CDx = 0.1-0.5) is not observable in steady descent - any k fits a wind
  that is itself unknown - so it is taken from the sonde parameters; see docs/winds.md for the
  sensitivity (the lag correction scales with 1/k).

Each step ``k`` is recomputed from the density (``physics.atmosphere``) at the altitude
estimate and the current 3-D airspeed ``V = |v - w|`` (large just after release, when k is
large: the model holds), and the prediction is sub-stepped so that ``k dt <= 0.25``.
The model's own error is process noise: a floor (``accel_psd``, ``climb_accel_psd``: pendulum
swing, turbulence) plus ``drag_model_error`` (30 %) of the drag deceleration, which matters only
in the release transient (canopy inflation, receiver lag: real dropsondes do not follow eq. 1
in their first seconds). Measurements: GPS velocity (white noise), horizontal position and
altitude (white + the Gauss-Markov states), optionally the vertical velocity. Each is gated
on its normalised innovation (chi-square, 1 or 2 degrees of freedom: 25 and 28.7, about 5
sigma) and down-weighted between ``huber_nis`` and the gate (noise x NIS/huber_nis, a Huber-
style robust update). A run of rejections of one kind - at least ``reset_after`` of them,
spanning ``reset_min_s``, none more than ``reset_max_spacing_s`` apart, while another kind
was accepted within ``reset_support_s`` - is taken as a real change: that state's covariance
is inflated by the innovation and decorrelated, and the measurement accepted (a counted
reset). Sparse glitches, or everything rejected at once (another sonde's data), never reset
the filter. Gaps are
predicted through (sigma grows); beyond ``max_gap_s`` the filter restarts, keeping its wind.
Without an accepted altitude for ``max_coast_s`` it stops emitting estimates (their altitude
would be unknown) until one comes.

The filter should be started at release (the station's tracker decides when); before release
the sonde rides in the aircraft and obeys no drag law.
"""

from __future__ import annotations

import functools
import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ground.errors import GroundError
from ground.sonde import DEFAULT_SONDE, SondeParams
from ground.wind import kalman
from ground.wind.model import drag_transition
from physics.units import G0_MS2
from physics.wind import wind_from_deg

# decision bits of a history record
USE_POS = 1
USE_VEL = 2
USE_ALT = 4
USE_CLIMB = 8
RESET_POS = 16
RESET_VEL = 32
RESET_ALT = 64
RESET_CLIMB = 128
EMITTED = 256
# events
EV_STEP = 0
EV_START = 1
EV_RESTART = 2

_MAX_SUBSTEPS = 400
_DRAG_SCALE_MIN = 0.25
_DRAG_SCALE_MAX = 4.0


@dataclass(frozen=True, slots=True)
class FilterConfig:
    """Noise model and robustness settings of :class:`WindFilter` (SI units).

    Measurement noise (1 sigma, white): ``sigma_vel_ms`` per horizontal velocity component,
    ``sigma_pos_m`` horizontal position, ``sigma_alt_m`` altitude, ``sigma_climb_ms`` vertical
    velocity; per-epoch values passed to :meth:`WindFilter.update` override the first two.
    Correlated GPS error: Gauss-Markov ``pos_gm_sigma_m``/``alt_gm_sigma_m`` with correlation
    time ``pos_gm_tau_s``/``alt_gm_tau_s``.
    Process noise: ``shear_psd`` (1/(m s^2)) of d2w/dz2 (see the module docstring),
    ``wind_psd`` ((m/s)^2/s) white wind change (turbulence), ``accel_psd`` ((m/s^2)^2/s)
    horizontal model error of the sonde (pendulum swing, gusts), ``climb_accel_psd`` the same
    vertically, ``drag_model_error`` the fraction of the drag deceleration taken as model
    error (white over ``drag_model_error_tau_s``; of the part of the horizontal airspeed
    beyond ``drag_model_error_above_ms``: 0 live, raised post-flight once the release
    transient has measured the drag), ``drag_scale_psd`` (1/s) the drag scale's
    random walk from ``1 +- drag_scale_sigma``; ``adapt_drag`` applies it to the horizontal k.
    Priors: wind ``0 +- prior_wind_sigma_ms`` (or the ``prior_wind_ms`` given to the filter),
    wind rate ``0 +- prior_wind_rate_sigma``, vertical velocity ``0 +- initial_climb_sigma_ms``.
    Robustness: see the module docstring (gates, Huber, resets, gaps, coasting); sub-steps
    are at most ``max_substep_s`` long and ``max_substep_kdt / k``.
    """

    sigma_vel_ms: float = 0.1
    sigma_pos_m: float = 0.5
    sigma_alt_m: float = 0.5
    sigma_climb_ms: float = 0.2
    pos_gm_sigma_m: float = 2.0
    pos_gm_tau_s: float = 100.0
    alt_gm_sigma_m: float = 4.0
    alt_gm_tau_s: float = 100.0
    shear_psd: float = 3e-6
    shear_min_descent_ms: float = 1.0
    wind_psd: float = 1e-4
    accel_psd: float = 2e-3
    climb_accel_psd: float = 0.05
    drag_model_error: float = 0.3
    drag_model_error_tau_s: float = 1.0
    drag_model_error_above_ms: float = 0.0
    huber_nis: float = 9.0
    adapt_drag: bool = True
    drag_scale_sigma: float = 0.3
    drag_scale_psd: float = 1e-5
    prior_wind_sigma_ms: float = 20.0
    prior_wind_rate_sigma: float = 0.05
    initial_climb_sigma_ms: float = 10.0
    gate_nis_1d: float = 25.0
    gate_nis_2d: float = 28.7
    reset_after: int = 8
    reset_min_s: float = 3.0
    reset_max_spacing_s: float = 2.5
    reset_support_s: float = 5.0
    gap_s: float = 3.0
    max_gap_s: float = 120.0
    max_coast_s: float = 30.0
    max_substep_s: float = 1.0
    max_substep_kdt: float = 0.25
    drag_iterations: int = 8
    drag_iteration_tol: float = 0.05

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            v = getattr(self, name)
            if isinstance(v, bool):
                continue
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise GroundError(f"filter setting {name} must be a finite number >= 0, "
                                  f"got {v!r}", data=v)
        for name in ("sigma_vel_ms", "sigma_pos_m", "sigma_alt_m", "sigma_climb_ms",
                     "pos_gm_tau_s", "alt_gm_tau_s", "max_substep_s", "max_substep_kdt",
                     "gate_nis_1d", "gate_nis_2d"):
            if getattr(self, name) <= 0:
                raise GroundError(f"filter setting {name} must be > 0", data=name)


@dataclass(frozen=True, slots=True)
class WindEstimate:
    """One wind estimate (ENU about the filter's reference; wind = where the air goes).

    ``sigma_e_ms``/``sigma_n_ms`` are 1-sigma uncertainties of the wind components;
    ``vel_*`` the sonde's estimated ground velocity, ``climb_ms`` its vertical velocity
    (positive up), ``airspeed_ms`` the 3-D airspeed, ``drag_rate_hz`` the horizontal k used,
    ``drag_scale`` the calibrated drag scale (1 = the sonde file's drag).
    """

    t_s: float
    alt_msl_m: float
    wind_e_ms: float
    wind_n_ms: float
    sigma_e_ms: float
    sigma_n_ms: float
    east_m: float
    north_m: float
    vel_e_ms: float
    vel_n_ms: float
    climb_ms: float
    airspeed_ms: float
    drag_rate_hz: float
    drag_scale: float
    sigma_alt_m: float

    @property
    def wind_speed_ms(self) -> float:
        """Horizontal wind speed (m/s)."""
        return math.hypot(self.wind_e_ms, self.wind_n_ms)

    @property
    def wind_from_deg(self) -> float:
        """Meteorological direction the wind blows *from* (degrees, 0 = north, clockwise)."""
        return wind_from_deg(self.wind_e_ms, self.wind_n_ms)


@dataclass(frozen=True, slots=True)
class Measurement:
    """The inputs of one update, as recorded in the history (None = not given).

    ``decisions`` holds the USE_*/RESET_*/EMITTED bits the live filter chose, ``event`` is
    EV_START, EV_RESTART or EV_STEP.
    """

    t_s: float
    east_m: float | None
    north_m: float | None
    alt_msl_m: float | None
    vel_e_ms: float | None
    vel_n_ms: float | None
    climb_ms: float | None
    sigma_pos_m: float | None
    sigma_vel_ms: float | None
    decisions: int = 0
    event: int = EV_STEP
    #: the wind (east, north) the step's drag rate was linearised about, when the live
    #: filter iterated it (None: the predicted state's own wind)
    lin_wind: tuple[float, float] | None = None
    #: multipliers of the measurement noise variances (velocity, position, altitude, climb)
    #: and of the wind's shear process noise over the step ending here: set only by the
    #: post-flight estimator (:mod:`ground.wind.adaptive`), which learns them from the data
    noise_scale: tuple[float, float, float, float] | None = None
    process_scale: float = 1.0


@dataclass(frozen=True)
class FilterHistory:
    """Everything needed to replay a filter run exactly (for :func:`smooth`)."""

    sonde: SondeParams
    config: FilterConfig
    prior_wind_ms: tuple[float, float]
    records: tuple[Measurement, ...]


@functools.cache
def _density_table() -> tuple[float, float, tuple[float, ...]]:
    """(alt0, step, densities) of the standard atmosphere table as plain floats."""
    from physics.atmosphere import standard_table

    tab = standard_table()
    dens = tuple(float(x) for x in tab.density_kgm3(tab.alt_m))
    return float(tab.alt_m[0]), float(tab.alt_m[1] - tab.alt_m[0]), dens


#: Physically possible inputs (beyond them a value is a glitch, counted and dropped):
#: |east|, |north| (m), altitude MSL (m), |velocity| and |climb| (m/s), sigmas.
_LIMITS = {"pos": 2.0e7, "alt": (-1000.0, 60000.0), "vel": 1000.0, "climb": 500.0,
           "sigma": 1.0e4}


def _clean(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


class WindFilter:
    """Streaming wind estimator for one sonde; see the module docstring for the model.

    ``update`` takes one receiver epoch in local ENU (metres about a fixed reference; any
    input may be None) and returns the current :class:`WindEstimate`, or None when it cannot
    give one (no altitude yet, time not increasing, coasting). Counters are in
    :attr:`counters`; :meth:`history` returns what :func:`ground.wind.smoother.smooth` needs.
    Cost: about 65 us an update (p99 0.15 ms; benchmarks/bench_dropsonde.py).
    """

    def __init__(self, sonde: SondeParams = DEFAULT_SONDE, config: FilterConfig | None = None,
                 *, prior_wind_ms: tuple[float, float] = (0.0, 0.0),
                 keep_history: bool = True) -> None:
        self.sonde = sonde
        self.config = config if config is not None else FilterConfig()
        self.prior_wind_ms = (float(prior_wind_ms[0]), float(prior_wind_ms[1]))
        self.counters: Counter = Counter()
        self._keep = keep_history
        self._records: list[Measurement] = []
        self._alt0, self._dalt, self._dens = _density_table()
        self._init_done = False
        self._need_restart = False
        self._t = -math.inf
        self._last_alt_t = -math.inf
        self._rej_count = {USE_POS: 0, USE_VEL: 0, USE_ALT: 0, USE_CLIMB: 0}
        self._rej_t0 = {USE_POS: 0.0, USE_VEL: 0.0, USE_ALT: 0.0, USE_CLIMB: 0.0}
        self._rej_last = dict(self._rej_t0)
        self._acc_last = {k: -math.inf for k in self._rej_t0}
        self.latest: WindEstimate | None = None
        #: sum of the log-likelihoods of the measurements used (constant left out)
        self.log_likelihood = 0.0
        # the replay hook of :meth:`replay`: called with (kind, payload)
        self._recorder: Callable[[str, object], None] | None = None
        self._ph: list[list[float]] = []
        self._xe: list[float] = []
        self._xn: list[float] = []
        self._pv: list[list[float]] = []
        self._xv: list[float] = []
        self._k = 0.0
        self._airspeed = 0.0
        # of the last _update_rates: the relative air (east, north) and the density
        self._dve = self._dvn = 0.0
        self._rho = 0.0
        #: wind the drag rate is linearised about in the step being predicted (None: the
        #: state's own); set only by the iterated step (see _linearisation)
        self._lin_wind: tuple[float, float] | None = None
        #: the shear process noise multiplier of the step being predicted (a replay's)
        self._q_scale = 1.0
        #: the last velocity measurement (t, east, north), and the acceleration the data
        #: show from it to the epoch being processed (m/s^2; None without two velocities)
        self._last_vel: tuple[float, float, float] | None = None
        self._meas_accel: float | None = None
        #: Huber down-weighting of large innovations (off in the post-flight estimator's
        #: replays, whose noise scales already weigh every measurement)
        self._huber = True

    # --- public -----------------------------------------------------------------------
    def update(self, t_s: float, east_m: float | None = None, north_m: float | None = None,
               alt_msl_m: float | None = None, vel_e_ms: float | None = None,
               vel_n_ms: float | None = None, climb_ms: float | None = None,
               sigma_pos_m: float | None = None,
               sigma_vel_ms: float | None = None) -> WindEstimate | None:
        """Feed one epoch: time (s, any monotonic origin), ENU position (m), altitude MSL
        (m), ground velocity east/north (m/s), vertical velocity (m/s, up), and optional
        1-sigma white noise of this epoch's position (m) and velocity components (m/s)."""
        t = _clean(t_s)
        if t is None:
            self.counters["bad_time"] += 1
            return None
        e, n = self._plausible("pos", _clean(east_m)), self._plausible("pos", _clean(north_m))
        if e is None or n is None:
            e = n = None
        ve, vn = self._plausible("vel", _clean(vel_e_ms)), self._plausible("vel", _clean(vel_n_ms))
        if ve is None or vn is None:
            ve = vn = None
        alt = _clean(alt_msl_m)
        if alt is not None and not _LIMITS["alt"][0] <= alt <= _LIMITS["alt"][1]:
            self.counters["implausible_alt"] += 1
            alt = None
        sp, sv = _clean(sigma_pos_m), _clean(sigma_vel_ms)
        m = Measurement(t, e, n, alt, ve, vn, self._plausible("climb", _clean(climb_ms)),
                        sp if sp is not None and 0 < sp < _LIMITS["sigma"] else None,
                        sv if sv is not None and 0 < sv < _LIMITS["sigma"] else None)
        self.counters["updates"] += 1
        est, rec = self._process(m, None)
        if rec is not None and self._keep:
            self._records.append(rec)
        if est is not None:
            self.latest = est
        return est

    def _plausible(self, kind: str, x: float | None) -> float | None:
        if x is not None and abs(x) > _LIMITS[kind]:
            self.counters[f"implausible_{kind}"] += 1
            return None
        return x

    def history(self) -> FilterHistory:
        """The recorded run (inputs and the filter's decisions) for the smoother."""
        if not self._keep:
            raise GroundError("this WindFilter was created with keep_history=False")
        return FilterHistory(self.sonde, self.config, self.prior_wind_ms, tuple(self._records))

    def replay(self, records: Sequence[Measurement], recorder: Callable[[str, object], None],
               *, huber: bool = True, on_record: Callable[[int], None] | None = None) -> None:
        """Run recorded measurements (a :class:`FilterHistory`'s ``records``) again with the
        decisions recorded with them, the smoother's pass (ground.wind.smoother).

        ``recorder(kind, payload)`` is called at each moment of every step: ``start`` (a
        segment begins), ``h_step`` / ``v_step`` (a transition matrix), ``predicted`` (the
        moments after the prediction, read with :meth:`moments`), ``filtered`` (``(t_s,
        decisions)`` after the update). ``on_record(i)`` is called before record ``i``.
        ``huber=False`` replays without the Huber down-weighting. A replay makes no
        estimates and no history records."""
        self._huber = huber
        self._recorder = recorder
        try:
            for i, m in enumerate(records):
                if on_record is not None:
                    on_record(i)
                self._process(m, m)
        finally:
            self._recorder = None

    def moments(self) -> tuple[list[float], list[float], list[list[float]], list[float],
                               list[list[float]]]:
        """The state now: horizontal means ``x_e``, ``x_n`` with their shared covariance
        ``P_h``, vertical mean ``x_v`` and covariance ``P_v``. The filter never changes these
        lists in place (ground.wind.kalman), so holding them is safe."""
        return self._xe, self._xn, self._ph, self._xv, self._pv

    # --- the step ---------------------------------------------------------------------
    def _process(self, m: Measurement, forced: Measurement | None
                 ) -> tuple[WindEstimate | None, Measurement | None]:
        """One update. ``forced`` (replay) imposes the recorded event and decisions."""
        t = m.t_s
        if m.alt_msl_m is None and m.vel_e_ms is None and m.east_m is None \
                and m.climb_ms is None:
            self.counters["no_data"] += 1
            return None, None
        if forced is not None and forced.event != EV_STEP:
            self._start(m, restart=forced.event == EV_RESTART)
            return self._finish(m, forced.decisions, forced.event, m.lin_wind)
        if self._init_done and t <= self._t:
            self.counters["duplicates" if t == self._t else "time_backwards"] += 1
            return None, None
        if self._init_done and t - self._t > self.config.max_gap_s:
            self._need_restart = True
        if not self._init_done or self._need_restart:
            if m.alt_msl_m is None:
                self.counters["waiting_for_altitude"] += 1
                return None, None
            restart = self._need_restart
            if restart:
                self.counters["restarts"] += 1
            self._start(m, restart=restart)
            return self._finish(m, self._start_decisions(m), EV_RESTART if restart else EV_START,
                                None)
        dt = t - self._t
        if dt > self.config.gap_s:
            self.counters["gaps"] += 1
        self._meas_accel = self._measured_accel(m)
        if forced is None and self._recorder is None and self.config.drag_iterations > 0 \
                and m.vel_e_ms is not None:
            # live: the step is tried and, in steady descent, the first try is kept
            lin, decisions = self._iterated_step(m, dt)
            return self._finish(m, decisions, EV_STEP, lin)
        # a replay takes the linearisation recorded with the step; a live step without a
        # velocity, or with the iteration off, linearises about the state's own wind
        lin = m.lin_wind if forced is not None else None
        self._lin_wind = lin
        self._q_scale = m.process_scale
        try:
            self._predict(dt)
            if self._recorder is not None:
                self._recorder("predicted", None)
            decisions = self._measure(m, None if forced is None else forced.decisions)
        finally:
            self._lin_wind = None
            self._q_scale = 1.0
        if forced is None:
            self._count_rejections(m, decisions)
        return self._finish(m, decisions, EV_STEP, lin)

    def _measured_accel(self, m: Measurement) -> float | None:
        """|dv/dt| between the last velocity measurement and this epoch's (m/s^2)."""
        lv = self._last_vel
        if lv is None or m.vel_e_ms is None or m.t_s <= lv[0]:
            return None
        return math.hypot(m.vel_e_ms - lv[1], m.vel_n_ms - lv[2]) / (m.t_s - lv[0])  # type: ignore[operator]

    def _iterated_step(self, m: Measurement, dt: float
                       ) -> tuple[tuple[float, float] | None, int]:
        """The live step with the drag rate linearised about a wind it agrees with; returns
        that wind (None: the state's own) and the step's decisions.

        k = 0.5 rho CDx Ax |v - w| / m depends on the wind being estimated. Linearised about
        a poor wind - the 0 +- 20 m/s prior at release, when the sonde still sheds the
        aircraft's speed and k changes tenfold within a second - the step explains the
        sonde's deceleration with a wildly wrong wind (an 89 m/s wind for a 29 m/s one when
        an epoch is missing) and keeps it with a small sigma. So the step is tried, and when
        its updated wind gives an airspeed more than ``drag_iteration_tol`` (relative) from
        the one it was linearised about, it is tried again about the mean of the two (an
        iterated extended Kalman step, damped), at most ``drag_iterations`` times; the last
        try is kept. In steady descent the first try agrees: one prediction and update. The
        wind chosen is recorded in the history, so that the smoother replays the very same
        step."""
        cfg = self.config
        saved = self._save()
        v_e, v_n, vz = self._xe[1], self._xn[1], self._xv[1]
        base0 = (self._xe[2], self._xn[2])
        ref: tuple[float, float] | None = None
        try:
            for _ in range(cfg.drag_iterations):
                self._lin_wind = ref
                self._predict(dt)
                d = self._measure(m, None)
                post = (self._xe[2], self._xn[2])
                base = ref if ref is not None else base0
                a_ref = math.sqrt((v_e - base[0]) ** 2 + (v_n - base[1]) ** 2 + vz * vz)
                a_post = math.sqrt((v_e - post[0]) ** 2 + (v_n - post[1]) ** 2 + vz * vz)
                if abs(a_post - a_ref) <= cfg.drag_iteration_tol * max(a_ref, 1.0):
                    self._count_rejections(m, d)
                    if ref is not None:
                        self.counters["drag_iterations"] += 1
                    return ref, d
                self._restore(saved)
                ref = (0.5 * (base[0] + post[0]), 0.5 * (base[1] + post[1]))
            self.counters["drag_iterations"] += 1
            self._lin_wind = ref
            self._predict(dt)
            d = self._measure(m, None)
            self._count_rejections(m, d)
            return ref, d
        finally:
            self._lin_wind = None

    def _save(self) -> tuple:
        """Everything a step changes (for :meth:`_iterated_step`'s trials). The state lists
        are never changed in place (every kernel returns new ones): references suffice.
        The only counter a trial changes is ``resets`` (rejections are counted once a step
        is kept)."""
        return (self._xe, self._xn, self._ph, self._pv, self._xv, self._k, self._airspeed,
                dict(self._rej_count), dict(self._rej_t0), dict(self._rej_last),
                dict(self._acc_last), self.counters.get("resets"), self.log_likelihood)

    def _restore(self, saved: tuple) -> None:
        (self._xe, self._xn, self._ph, self._pv, self._xv, self._k, self._airspeed,
         rc, rt0, rl, al, resets, self.log_likelihood) = saved
        # copies: a saved state may be restored again after another trial
        self._rej_count, self._rej_t0, self._rej_last = dict(rc), dict(rt0), dict(rl)
        self._acc_last = dict(al)
        if resets is None:
            self.counters.pop("resets", None)
        else:
            self.counters["resets"] = resets

    def _start_decisions(self, m: Measurement) -> int:
        d = USE_ALT
        if m.east_m is not None:
            d |= USE_POS
        if m.vel_e_ms is not None:
            d |= USE_VEL
        if m.climb_ms is not None:
            d |= USE_CLIMB
        return d

    def _finish(self, m: Measurement, decisions: int, event: int,
                lin_wind: tuple[float, float] | None
                ) -> tuple[WindEstimate | None, Measurement]:
        self._t = m.t_s
        self._meas_accel = None
        if m.vel_e_ms is not None:
            self._last_vel = (m.t_s, m.vel_e_ms, m.vel_n_ms)  # type: ignore[assignment]
        if decisions & USE_ALT:
            self._last_alt_t = m.t_s
        est = None
        if m.t_s - self._last_alt_t <= self.config.max_coast_s:
            decisions |= EMITTED
            self.counters["estimates"] += 1
        else:
            self.counters["coasting"] += 1
        if self._recorder is not None:
            # a replay for the smoother: it takes the moments, not the estimate or the record
            self._recorder("filtered", (m.t_s, decisions))
            return None, m
        if decisions & EMITTED:
            est = self._estimate(m.t_s)
        # the history record: the inputs, the decisions and the linearisation
        return est, Measurement(m.t_s, m.east_m, m.north_m, m.alt_msl_m, m.vel_e_ms,
                                m.vel_n_ms, m.climb_ms, m.sigma_pos_m, m.sigma_vel_ms,
                                decisions, event, lin_wind)

    # --- initialisation ---------------------------------------------------------------
    def _start(self, m: Measurement, restart: bool) -> None:
        cfg = self.config
        gm2 = cfg.pos_gm_sigma_m ** 2
        sp2 = (m.sigma_pos_m or cfg.sigma_pos_m) ** 2
        sv2 = (m.sigma_vel_ms or cfg.sigma_vel_ms) ** 2
        if restart and self._init_done:
            we, wn = self._xe[2], self._xn[2]
            sw2 = self._ph[2][2] + 4.0
            ae, an = self._xe[3], self._xn[3]
        else:
            we, wn = self.prior_wind_ms
            sw2 = cfg.prior_wind_sigma_ms ** 2
            ae = an = 0.0
        if m.east_m is not None:
            pe, pn, pp = m.east_m, m.north_m, gm2 + sp2
        else:
            pe, pn, pp = 0.0, 0.0, 1e8
        if m.vel_e_ms is not None:
            ve, vn, pvv = m.vel_e_ms, m.vel_n_ms, sv2
        else:
            ve, vn, pvv = we, wn, 1e4
        self._xe = [pe, ve, we, ae, 0.0]
        self._xn = [pn, vn, wn, an, 0.0]
        pe_cross = -gm2 if m.east_m is not None else 0.0
        self._ph = [
            [pp, 0.0, 0.0, 0.0, pe_cross],
            [0.0, pvv, 0.0, 0.0, 0.0],
            [0.0, 0.0, sw2, 0.0, 0.0],
            [0.0, 0.0, 0.0, cfg.prior_wind_rate_sigma ** 2, 0.0],
            [pe_cross, 0.0, 0.0, 0.0, gm2],
        ]
        gz2 = cfg.alt_gm_sigma_m ** 2
        if m.climb_ms is not None:
            vz, pvz = m.climb_ms, cfg.sigma_climb_ms ** 2
        else:
            vz, pvz = 0.0, cfg.initial_climb_sigma_ms ** 2
        c_var = cfg.drag_scale_sigma ** 2
        c0 = 1.0
        if restart and self._init_done:
            c0 = self._xv[3]
            c_var = self._pv[3][3]
        self._xv = [m.alt_msl_m, vz, 0.0, c0]
        self._pv = [
            [gz2 + cfg.sigma_alt_m ** 2, 0.0, -gz2, 0.0],
            [0.0, pvz, 0.0, 0.0],
            [-gz2, 0.0, gz2, 0.0],
            [0.0, 0.0, 0.0, c_var],
        ]
        self._init_done = True
        self._need_restart = False
        self._last_alt_t = m.t_s
        for kind in self._rej_count:
            self._rej_count[kind] = 0
            self._acc_last[kind] = m.t_s
        self._update_rates()
        if self._recorder is not None:
            self._recorder("start", None)

    # --- model ------------------------------------------------------------------------
    def _density(self, alt_m: float) -> float:
        x = (alt_m - self._alt0) / self._dalt
        last = len(self._dens) - 2
        if x <= 0.0:
            return self._dens[0]
        if x >= last + 1:
            return self._dens[-1]
        i = int(x)
        f = x - i
        d0 = self._dens[i]
        return d0 + f * (self._dens[i + 1] - d0)

    def _vertical_scale(self) -> float:
        """The vertical drag scale estimate c, clamped to a sane range."""
        return min(max(self._xv[3], _DRAG_SCALE_MIN), _DRAG_SCALE_MAX)

    def _drag_scale(self) -> float:
        """The scale applied to the horizontal drag rate (c, or 1 without adapt_drag)."""
        return self._vertical_scale() if self.config.adapt_drag else 1.0

    def _relative_air(self) -> tuple[float, float]:
        """(east, north) of the sonde's velocity relative to the air the drag rate is
        linearised about (the state's wind, or the iterated step's)."""
        lw = self._lin_wind
        if lw is None:
            return self._xe[1] - self._xe[2], self._xn[1] - self._xn[2]
        return self._xe[1] - lw[0], self._xn[1] - lw[1]

    def _update_rates(self) -> None:
        """k and the airspeed of the current state; keeps the relative air (east, north) and
        the density it used for the prediction sub-step that follows (same state)."""
        vz = self._xv[1]
        dve, dvn = self._relative_air()
        self._dve, self._dvn = dve, dvn
        self._airspeed = math.sqrt(dve * dve + dvn * dvn + vz * vz)
        rho = self._rho = self._density(self._xv[0])
        self._k = (self._drag_scale() * 0.5 * rho * self.sonde.cdx_ax_m2 * self._airspeed
                   / self.sonde.mass_kg)

    def _predict(self, dt: float) -> None:
        """Predict over ``dt`` in sub-steps. The rates are left those of the last sub-step's
        start: every caller measures next, and :meth:`_measure` recomputes them."""
        cfg = self.config
        remaining = dt
        while remaining > 1e-9:
            self._update_rates()
            h = min(remaining, cfg.max_substep_s)
            if self._k * h > cfg.max_substep_kdt:
                # at most _MAX_SUBSTEPS per prediction, whatever a wild state makes k
                h = max(cfg.max_substep_kdt / self._k, dt / _MAX_SUBSTEPS)
            if remaining - h < 1e-6:
                h = remaining
            self._predict_horizontal(h)
            self._predict_vertical(h)
            remaining -= h

    def _predict_horizontal(self, h: float) -> None:
        """One sub-step of the horizontal model (called right after :meth:`_update_rates`)."""
        cfg = self.config
        k = self._k
        e, c_vw, c_va, c_pv, c_pw, c_pa = drag_transition(k, h)
        phi = math.exp(-h / cfg.pos_gm_tau_s)
        if self._recorder is not None:
            self._recorder("h_step", [[(0, 1.0), (1, c_pv), (2, c_pw), (3, c_pa)],
                                      [(1, e), (2, c_vw), (3, c_va)],
                                      [(2, 1.0), (3, h)],
                                      [(3, 1.0)],
                                      [(4, phi)]])
        vz = max(abs(self._xv[1]), cfg.shear_min_descent_ms)
        qa = cfg.shear_psd * vz * vz * vz * self._q_scale
        # model error: a floor plus a fraction of the drag deceleration itself (large only
        # in the release transient, where canopy inflation and receiver lag break eq. 1)
        dve, dvn = self._dve, self._dvn
        a_drag = k * max(math.sqrt(dve * dve + dvn * dvn) - cfg.drag_model_error_above_ms, 0.0)
        if self._meas_accel is not None and self._meas_accel < a_drag:
            # ... as far as the data show it: a state far off (a wrong wind after a
            # transient) must not buy itself the model error that keeps it there
            a_drag = self._meas_accel
        qv = cfg.accel_psd + (cfg.drag_model_error * a_drag) ** 2 * cfg.drag_model_error_tau_s
        h2, h3 = h * h, h * h * h
        # F = [[1, c_pv, c_pw, c_pa, 0], [0, E, c_vw, c_va, 0], [0, 0, 1, h, 0],
        #      [0, 0, 0, 1, 0], [0, 0, 0, 0, phi]]; Q: the sonde's velocity error (qv),
        # the wind's integrated random walk (qa, wind_psd), the Gauss-Markov position error
        self._ph, (self._xe, self._xn) = kalman.predict_drag5(
            self._ph, c_pv, c_pw, c_pa, e, c_vw, c_va, h, phi,
            qv * h3 / 3.0, qv * h2 / 2.0, qv * h, qa * h3 / 3.0 + cfg.wind_psd * h,
            qa * h2 / 2.0, qa * h, cfg.pos_gm_sigma_m ** 2 * (1.0 - phi * phi),
            [self._xe, self._xn])

    def _predict_vertical(self, h: float) -> None:
        """One sub-step of the vertical model (after the horizontal one: its airspeed is that
        of the horizontally predicted state; the density that of the unchanged altitude)."""
        cfg = self.config
        z, vz, ez, c = self._xv
        cs = self._vertical_scale()
        dve, dvn = self._relative_air()
        hor2 = dve * dve + dvn * dvn
        vel = max(math.sqrt(hor2 + vz * vz), 1e-3)
        az = 0.5 * self._rho * self.sonde.cdz_az_m2 / self.sonde.mass_kg
        accel = -G0_MS2 - cs * az * vel * vz
        lam = cs * az * (vel + vz * vz / vel)  # -d(accel)/d(vz) > 0
        # the drag scale is calibrated on the steady descent only: while the horizontal
        # airspeed exceeds the descent rate (release transient) the drag law is least sure
        dadc = -az * vel * vz if hor2 < vz * vz else 0.0
        e, _, _, c_pv, _, c_pa = drag_transition(lam, h)
        half_h2_minus = 0.5 * h * h - c_pa   # (h - (1-E)/lam)/lam
        phi = math.exp(-h / cfg.alt_gm_tau_s)
        # exponential-Euler step of the linearised vertical drag equation
        self._xv = [z + vz * h + accel * half_h2_minus, vz + accel * c_pv, ez * phi, c]
        a03, a13 = dadc * half_h2_minus, dadc * c_pv
        if self._recorder is not None:
            self._recorder("v_step", [[(0, 1.0), (1, c_pv), (3, a03)],
                                      [(1, e), (3, a13)],
                                      [(2, phi)],
                                      [(3, 1.0)]])
        # model error as horizontally: a floor plus a fraction of the drag deceleration
        qz = cfg.climb_accel_psd + (cfg.drag_model_error * (accel + G0_MS2)) ** 2 \
            * cfg.drag_model_error_tau_s
        self._pv = kalman.predict_drag4(
            self._pv, c_pv, a03, e, a13, phi, qz * h * h * h / 3.0, qz * h * h / 2.0, qz * h,
            cfg.alt_gm_sigma_m ** 2 * (1.0 - phi * phi), cfg.drag_scale_psd * h)

    # --- measurements -----------------------------------------------------------------
    def _gate(self, kind: int, nis: float, gate: float, t: float, forced: int | None
              ) -> tuple[bool, bool]:
        """(accept, reset) for one measurement kind."""
        if forced is not None:
            return bool(forced & kind), bool(forced & (kind << 4))
        if nis <= gate:
            self._rej_count[kind] = 0
            self._acc_last[kind] = t
            return True, False
        cfg = self.config
        # a run counts only rejections that follow each other closely: sparse glitches
        # (another sonde heard now and then on the channel) never add up to a reset
        if self._rej_count[kind] == 0 or t - self._rej_last[kind] > cfg.reset_max_spacing_s:
            self._rej_t0[kind] = t
            self._rej_count[kind] = 0
        self._rej_last[kind] = t
        self._rej_count[kind] += 1
        # ... and only while another kind of measurement is still being accepted: with
        # everything rejected the filter is not diverging on one channel, it is being fed
        # foreign data (it then coasts and stops emitting)
        supported = any(t - self._acc_last[k] <= cfg.reset_support_s
                        for k in self._acc_last if k != kind)
        if self._rej_count[kind] >= cfg.reset_after and supported \
                and t - self._rej_t0[kind] >= cfg.reset_min_s:
            self._rej_count[kind] = 0
            self._acc_last[kind] = t
            self.counters["resets"] += 1
            return True, True
        return False, False

    def _scalar(self, kind: int, horizontal: bool, idx: tuple[int, ...], r: float,
                zs: list[float], gate: float, t: float, forced: int | None,
                inflate: tuple[tuple[int, float], ...]) -> int:
        """Gate and apply one scalar measurement of the sum of the states ``idx`` of the
        horizontal (both columns) or the vertical filter; decision bits.

        Between ``huber_nis`` and the gate the noise is inflated by NIS/huber_nis (a Huber-
        style down-weighting of suspicious data); on a reset, ``inflate`` lists the
        covariance diagonal entries to raise by (factor x mean squared innovation)."""
        if horizontal:
            p, xs = self._ph, [self._xe, self._xn]
        else:
            p, xs = self._pv, [self._xv]
        ph, s, ys = kalman.innovation_unit(p, idx, r, xs, zs)
        nis = (ys[0] * ys[0] + ys[1] * ys[1] if horizontal else ys[0] * ys[0]) / s
        if forced is None and nis <= gate:
            # the common case of _gate, inline
            self._rej_count[kind] = 0
            self._acc_last[kind] = t
            reset = False
        else:
            ok, reset = self._gate(kind, nis, gate, t, forced)
            if not ok:
                return 0
        if reset:
            # inflate the listed states and decorrelate them from the rest, so that the
            # large innovation moves only them
            y2 = nis * s / len(ys)
            p = [row[:] for row in p]
            n = len(p)
            for i, factor in inflate:
                for j in range(n):
                    if j != i:
                        p[i][j] = p[j][i] = 0.0
                p[i][i] += factor * y2
            ph, s, ys = kalman.innovation_unit(p, idx, r, xs, zs)
        elif nis > self.config.huber_nis and self._huber:
            ph, s, ys = kalman.innovation_unit(p, idx, r * nis / self.config.huber_nis, xs, zs)
        if not reset:
            # the measurement's Gaussian log-likelihood under the model (prediction error
            # decomposition), without the constant: the post-flight drag fit maximises it
            yy = ys[0] * ys[0] + ys[1] * ys[1] if horizontal else ys[0] * ys[0]
            self.log_likelihood -= 0.5 * (yy / s + len(ys) * math.log(s))
        p, xs = kalman.updated(p, ph, s, xs, ys)
        if horizontal:
            self._ph, (self._xe, self._xn) = p, xs
        else:
            self._pv, (self._xv,) = p, xs
        return kind | ((kind << 4) if reset else 0)

    def _measure(self, m: Measurement, forced: int | None) -> int:
        """Apply the epoch's measurements (``forced``: the recorded decisions); decision
        bits. Rejections are counted by the caller (:meth:`_count_rejections`) once the
        step is kept."""
        cfg = self.config
        t = m.t_s
        d = 0
        sv = m.sigma_vel_ms or cfg.sigma_vel_ms
        gv, gp, ga, gc = m.noise_scale if m.noise_scale is not None else (1.0, 1.0, 1.0, 1.0)
        # vertical first: the descent rate sets k for the horizontal step
        if m.climb_ms is not None:
            # GPS vertical velocity is noisier than horizontal: 1.5 x an epoch's sigma
            sc = max(cfg.sigma_climb_ms, 1.5 * m.sigma_vel_ms) if m.sigma_vel_ms \
                else cfg.sigma_climb_ms
            d |= self._scalar(USE_CLIMB, False, (1,), sc * sc * gc, [m.climb_ms],
                              cfg.gate_nis_1d, t, forced, ((1, 1.0),))
        if m.alt_msl_m is not None:
            d |= self._scalar(USE_ALT, False, (0, 2), cfg.sigma_alt_m ** 2 * ga, [m.alt_msl_m],
                              cfg.gate_nis_1d, t, forced, ((0, 1.0), (1, 0.01)))
        if m.vel_e_ms is not None:
            d |= self._scalar(USE_VEL, True, (1,), sv * sv * gv, [m.vel_e_ms, m.vel_n_ms],
                              cfg.gate_nis_2d, t, forced, ((1, 1.0), (2, 1.0)))
        if m.east_m is not None:
            sp = m.sigma_pos_m or cfg.sigma_pos_m
            d |= self._scalar(USE_POS, True, (0, 4), sp * sp * gp, [m.east_m, m.north_m],
                              cfg.gate_nis_2d, t, forced, ((0, 1.0),))
        self._update_rates()
        return d

    def _count_rejections(self, m: Measurement, d: int) -> None:
        """Count the measurements of a kept live step that its decisions ``d`` rejected."""
        if m.east_m is not None and not d & USE_POS:
            self.counters["rejected_pos"] += 1
        if m.vel_e_ms is not None and not d & USE_VEL:
            self.counters["rejected_vel"] += 1
        if m.alt_msl_m is not None and not d & USE_ALT:
            self.counters["rejected_alt"] += 1
        if m.climb_ms is not None and not d & USE_CLIMB:
            self.counters["rejected_climb"] += 1

    # --- output -----------------------------------------------------------------------
    def _estimate(self, t: float) -> WindEstimate:
        xe, xn, xv, p = self._xe, self._xn, self._xv, self._ph
        sw = math.sqrt(max(p[2][2], 0.0))
        return WindEstimate(
            t_s=t, alt_msl_m=xv[0], wind_e_ms=xe[2], wind_n_ms=xn[2], sigma_e_ms=sw,
            sigma_n_ms=sw, east_m=xe[0], north_m=xn[0], vel_e_ms=xe[1], vel_n_ms=xn[1],
            climb_ms=xv[1], airspeed_ms=self._airspeed, drag_rate_hz=self._k,
            drag_scale=self._drag_scale(), sigma_alt_m=math.sqrt(max(self._pv[0][0], 0.0)))


__all__ = ["FilterConfig", "FilterHistory", "Measurement", "WindEstimate", "WindFilter",
           "wind_from_deg"]
