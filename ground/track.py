"""Per-sonde track: time base, outlier rejection, gaps and fix loss, release and landing.

:class:`Track` takes one sonde's receiver epochs in arrival order and decides for each one
whether it is usable, counting every reason (``counters``). It knows nothing of winds: the
station feeds what the track accepts to the wind filter between the release and the landing
the track detects.

**Time base.** A sonde's epochs are put on one increasing time axis ``t_s`` (seconds): UTC
(POSIX) when the first epoch has it; else the NMEA time of day, unwrapped across midnight
(a capture without a date); else the receive time (MAVLink with time since boot). An epoch
that cannot be placed on the sonde's axis is rejected (``no_time``).

**Rejections** (each counted as ``rejected_<reason>``), in the order they are checked:

- ``bad_field``: a non-finite number, a latitude/longitude out of range, a UTC time
  before 1980-01-06 (GPS time 0) or from 2100 on;
- ``altitude_range``: altitude outside [``alt_min_msl_m``, ``alt_max_msl_m``];
- ``speed_range``: ground speed above ``max_speed_ms``;
- ``duplicate``: the same time as the last accepted epoch (a repeated epoch);
- ``time_jump``: more than ``max_time_jump_s`` before or after it (a receiver's bogus date,
  a clock step);
- ``time_backwards``: earlier than the last accepted epoch (a late, reordered epoch);
- ``position_jump`` (multipath): the displacement since the last fix differs from the one the
  two fixes' own Doppler velocities imply (trapezoid rule, exact for constant acceleration)
  by more than ``jump_base_m + jump_rate_ms * dt``; without velocities, or across more than
  ``jump_max_dt_s`` (the track may have turned), an implied speed above ``max_speed_ms``;
- ``altitude_jump``: the altitude change differs from the one the vertical velocity implies
  (both epochs' climb rates, else the recent altitude trend) by more than
  ``alt_jump_base_m + alt_jump_rate_ms * dt``.

A rejected fix that the next ones confirm (``reanchor_after`` consecutive rejected epochs,
each consistent with the one before) means the *previous* track was wrong (a bogus first
fix, a receiver that stepped its clock): the last of them becomes the new anchor and the
track goes on (``reanchors``). When they were refused as a ``time_jump`` (a GPS week
rollover, a receiver reset to its default date) the step is taken out of the track's time
axis (``clock_steps``): the axis stays continuous, so the wind filter and the landing go on,
while UTC stays what the receiver says. These are gross-error checks with generous limits; smaller
glitches are left to the wind filter's innovation gating.

**Gaps and fix loss.** An interval longer than ``gap_s`` between accepted fixes is a gap
(``gaps``, ``gap_s_total``, ``longest_gap_s``); an epoch without a position is ``no_fix``, and
a change from a fix to no fix is a ``fix_losses``.

**Release** (from the data): in the aircraft the sonde flies level; released, it falls, and
its descent rate builds up to the parachute's terminal rate within seconds. Release is
declared when the vertical velocity (the epochs' climb rate, else the least-squares slope of
the altitude over ``vz_window_s``) stays below ``-threshold`` for ``release_confirm_s``, where
``threshold = max(release_descent_ms, release_terminal_fraction x terminal descent rate)``
(the terminal rate of the sonde at that altitude, from the station), and the descent built up
within ``release_onset_s`` of the last level flight (vz > ``-release_level_ms``) - an
aircraft's descent does not start with a fall. The release time is that last level epoch
(the slope estimate's time: the window's mean time). A stream that starts already
descending (joined mid-flight) is released at its first epoch (``descending_at_first_fix``);
one that resumes already descending after a gap longer than ``release_onset_s`` (AVAPS
D-files: a sonde checked minutes before launch, then silent until ejected; or fixes without
altitude across the release) at its first epoch after the gap (``descending_after_gap``).

**Landing** (from the data): after release, the sonde still for ``landing_still_s``: its
ground speed below ``landing_speed_ms`` all along, and its altitude no longer falling (the
least-squares slope over that span, and the mean climb rate when the epochs carry one, below
``landing_vz_ms`` - a span-long slope, so GPS altitude noise does not break it). The landing
time is the impact: the first epoch after the last one more than ``landing_alt_margin_m``
above the still altitude (or when the ground speed dropped, if later); its position the mean
of the fixes since. At the end of the data a sonde not landed is declared landed if it was
still for at least half of ``landing_still_s`` (``still_at_end_of_data``), or if its last fix
was within
``landing_agl_m`` of the ground elevation, when the station knows it (``signal_lost_near_ground``:
the radio horizon ends at the ground, e.g. a dropsonde falling into the sea); a last fix
without altitude takes that of the epoch before it within ``gap_s`` (the link was lost after
the receiver's RMC and before its GGA: :attr:`Track.last_alt_msl_m`).
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from physics.geodesy import WGS84_A_M as _A_M
from physics.geodesy import WGS84_E2 as _E2
from protocol.epoch import Epoch

_DEG = math.pi / 180.0
#: Plausible UTC of a fix (POSIX s): the GPS epoch 1980-01-06 to 2100-01-01.
UTC_MIN_S = 315_964_800.0
UTC_MAX_S = 4_102_444_800.0
_HALF_DAY = 43200.0
_DAY = 86400.0


@dataclass(frozen=True, slots=True)
class TrackConfig:
    """Limits of the tracker (SI units; see the module docstring for what each one does)."""

    alt_min_msl_m: float = -500.0     # the lowest dry land is -430 m (Dead Sea shore)
    alt_max_msl_m: float = 40000.0    # above any parachute release (HALO flies at 15 km)
    max_speed_ms: float = 350.0       # jet aircraft true airspeed plus a jet stream
    max_time_jump_s: float = 3600.0
    jump_base_m: float = 50.0
    jump_rate_ms: float = 10.0
    jump_max_dt_s: float = 30.0
    alt_jump_base_m: float = 50.0
    alt_jump_rate_ms: float = 20.0
    reanchor_after: int = 3
    gap_s: float = 3.0
    vz_window_s: float = 2.0
    release_descent_ms: float = 2.0
    release_terminal_fraction: float = 0.4
    release_level_ms: float = 0.7
    release_onset_s: float = 6.0
    release_confirm_s: float = 4.0
    release_sustained_s: float = 30.0
    release_sustained_speed_ms: float = 40.0
    release_sustained_fraction: float = 0.7
    descent_min_s: float = 30.0
    descent_min_fall_m: float = 150.0
    descent_pause_s: float = 6.0
    landing_speed_ms: float = 1.0
    landing_vz_ms: float = 0.5
    landing_still_s: float = 8.0
    landing_alt_margin_m: float = 3.0
    landing_agl_m: float = 50.0


@dataclass(frozen=True, slots=True)
class Moment:
    """A point of the track: time (track axis, s), UTC (POSIX s) if known, position, how it
    was found (``detected_by``) and, for a release or landing, the epoch it is based on."""

    t_s: float
    time_utc_s: float | None
    lat_deg: float | None
    lon_deg: float | None
    alt_msl_m: float | None
    detected_by: str


@dataclass(frozen=True, slots=True)
class Decision:
    """What the track did with one epoch: ``accepted`` (else ``reason``), its time on the
    track axis (None if it has none), its UTC (POSIX s) if known, and what happened because
    of it: ``released`` / ``landed`` (the track's release / landing was declared now)."""

    accepted: bool
    reason: str
    t_s: float | None
    time_utc_s: float | None
    released: bool = False
    landed: bool = False


def local_offset_m(lat0_deg: float, lon0_deg: float, lat_deg: float, lon_deg: float
                   ) -> tuple[float, float]:
    """(east, north) metres of a point from another on the WGS84 ellipsoid, to first order
    (meridian and prime-vertical radii at their mean latitude): 1e-3 relative accuracy over
    tens of km, enough for gross-error checks (the wind filter uses pymap3d)."""
    latm = 0.5 * (lat0_deg + lat_deg) * _DEG
    s = math.sin(latm)
    w = math.sqrt(1.0 - _E2 * s * s)
    r_n = _A_M / w                        # prime vertical radius of curvature
    r_m = _A_M * (1.0 - _E2) / (w * w * w)  # meridian radius of curvature
    dlon = lon_deg - lon0_deg
    if dlon > 180.0:
        dlon -= 360.0
    elif dlon < -180.0:
        dlon += 360.0
    return dlon * _DEG * r_n * math.cos(latm), (lat_deg - lat0_deg) * _DEG * r_m


def _finite(*values: float | None) -> bool:
    return all(v is None or math.isfinite(v) for v in values)


class _Vz:
    """Vertical velocity estimates: the epochs' climb rates, else an altitude slope."""

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self._alts: deque[tuple[float, float]] = deque()

    def add(self, t: float, alt: float | None, climb: float | None) -> tuple[float, float] | None:
        """(vz m/s up, time it applies to) after this epoch, or None if unknown yet."""
        if alt is not None:
            self._alts.append((t, alt))
            while self._alts and self._alts[0][0] < t - self.window_s:
                self._alts.popleft()
        if climb is not None:
            return climb, t
        pts = self._alts
        if len(pts) < 2 or pts[-1][0] - pts[0][0] < 0.5 * self.window_s or alt is None:
            return None
        n = len(pts)
        tm = sum(p[0] for p in pts) / n
        zm = sum(p[1] for p in pts) / n
        sxx = sum((p[0] - tm) ** 2 for p in pts)
        sxz = sum((p[0] - tm) * (p[1] - zm) for p in pts)
        # a least-squares slope estimates the velocity at the window's mean time
        return sxz / sxx, tm

    def trend(self) -> float | None:
        """The altitude slope over the window (m/s), None with fewer than two points."""
        pts = self._alts
        if len(pts) < 2 or pts[-1][0] - pts[0][0] <= 0:
            return None
        n = len(pts)
        tm = sum(p[0] for p in pts) / n
        zm = sum(p[1] for p in pts) / n
        sxx = sum((p[0] - tm) ** 2 for p in pts)
        return sum((p[0] - tm) * (p[1] - zm) for p in pts) / sxx


class Track:
    """One sonde's track (see the module docstring).

    ``terminal_descent_ms(alt_msl_m)`` gives the sonde's expected terminal descent rate
    (m/s, positive) at an altitude, for the release threshold; ``ground_msl_m`` the ground
    elevation if known. :meth:`add` takes each epoch; :attr:`release` and :attr:`landing`
    hold what was detected (:class:`Moment`), :attr:`reported_release` /
    :attr:`reported_landing` what the sonde itself reported (:meth:`note_report`).
    """

    def __init__(self, sonde_id: str, config: TrackConfig | None = None, *,
                 terminal_descent_ms: Callable[[float], float] | None = None,
                 ground_msl_m: float | None = None) -> None:
        self.sonde_id = sonde_id
        self.config = config if config is not None else TrackConfig()
        self._terminal = terminal_descent_ms
        self.ground_msl_m = ground_msl_m
        self.counters: Counter[str] = Counter()
        self.gap_s_total = 0.0
        self.longest_gap_s = 0.0
        #: (lat_deg, lon_deg, alt_m) of the first accepted fix: the track's ENU reference
        self.reference: tuple[float, float, float] | None = None
        self.release: Moment | None = None
        self.landing: Moment | None = None
        self.reported_release: Moment | None = None
        self.reported_landing: Moment | None = None
        self.first_fix: Moment | None = None
        #: the descent the last post-flight re-examination found (:meth:`reexamine`)
        self.post_flight_span: DescentSpan | None = None
        self.last_fix: Moment | None = None
        self.last_fix_epoch: Epoch | None = None
        self._base: str | None = None
        self._utc_offset: float | None = None    # UTC - t_s, when known
        self._midnight: float | None = None      # UTC base: midnight of the last UTC epoch
        self._tod_day = 0.0                      # tod base: days added by unwrapping
        self._step_s = 0.0                       # receiver clock steps taken out (s)
        self._last_t: float | None = None        # last accepted epoch (any kind)
        self._last_pos: tuple[float, Epoch] | None = None   # last accepted fix with position
        self._last_alt: tuple[float, float, float | None] | None = None  # (t, alt, climb)
        self._had_fix = False
        self._chain: list[tuple[float, Epoch]] = []   # consecutive consistent rejects
        self._vz = _Vz(self.config.vz_window_s)
        # release detection
        self._level_t: float | None = None
        self._descent_t: float | None = None
        self._seg_t: float | None = None       # first vz of the current data segment
        self._seg_first: float | None = None   # first epoch time of that segment
        self._slow_descent = False             # in a descent that built up too slowly
        self._slow_t0: float | None = None     # when that descent began
        self._last_vz_t: float | None = None
        self._first_t: float | None = None
        # landing detection
        self._recent: deque[tuple[float, Epoch]] = deque()  # descent fixes, last minute
        self._slow_t: float | None = None      # first epoch of the current low-speed run

    # --- public ------------------------------------------------------------------------
    @property
    def state(self) -> str:
        """``"pre_release"``, ``"descent"`` or ``"landed"``."""
        if self.landing is not None:
            return "landed"
        return "descent" if self.release is not None else "pre_release"

    @property
    def last_alt_msl_m(self) -> float | None:
        """The last fix's altitude; when it has none, that of the last epoch with one if it
        is at most ``gap_s`` older - the last fix was cut before its altitude came (a link
        stopped or lost after a receiver's RMC and before its GGA) or was a brief 2-D fix -,
        else None."""
        fix = self.last_fix
        if fix is None:
            return None
        if fix.alt_msl_m is not None:
            return fix.alt_msl_m
        la = self._last_alt
        if la is None or fix.t_s is None or fix.t_s - la[0] > self.config.gap_s:
            return None
        return la[1]

    @property
    def last_t_s(self) -> float | None:
        """Time (track axis) of the last accepted epoch, None before any."""
        return self._last_t

    def t_of_utc(self, utc_s: float | None) -> float | None:
        """The track-axis time of a UTC instant (POSIX s), if the offset is known."""
        if utc_s is None or self._utc_offset is None:
            return None
        return utc_s - self._utc_offset

    def utc_of(self, t_s: float | None) -> float | None:
        """UTC (POSIX s) of a time on the track axis, if the offset is known."""
        if t_s is None or self._utc_offset is None:
            return None
        return t_s + self._utc_offset

    def time_of(self, e: Epoch, decide: bool = True) -> float | None:
        """The epoch's time on this sonde's axis (None if it cannot be placed). The first
        epoch with a time - or, with ``decide``, the first one at all - sets the time base
        (a receiver without a fix may print no time yet: that must not decide it)."""
        if self._base is None:
            base = ("utc" if e.time_utc_s is not None
                    else "tod" if e.tod_s is not None
                    else "rx" if e.rx_time_s is not None and decide else None)
            if base is None:
                return None
            self._base = base
        if self._base == "utc":
            if e.time_utc_s is not None:
                return e.time_utc_s - self._step_s
            if e.tod_s is None or self._midnight is None:
                return None
            t = self._midnight + e.tod_s - self._step_s
            if self._last_t is not None:
                if t < self._last_t - _HALF_DAY:
                    t += _DAY
                elif t > self._last_t + _HALF_DAY:
                    t -= _DAY
            return t
        if self._base == "tod":
            tod = e.tod_s if e.tod_s is not None else (
                e.time_utc_s % _DAY if e.time_utc_s is not None else None)
            if tod is None:
                return None
            t = tod + self._tod_day - self._step_s
            if self._last_t is not None:
                if t < self._last_t - _HALF_DAY:
                    self._tod_day += _DAY
                    t += _DAY
                elif t > self._last_t + _HALF_DAY:
                    t -= _DAY
            return t
        return e.rx_time_s

    def add(self, e: Epoch) -> Decision:
        """Judge one epoch (module docstring); updates counters, release and landing."""
        c = self.counters
        c["received"] += 1
        has_pos = e.lat_deg is not None and e.lon_deg is not None
        has_vel = e.speed_ms is not None
        if not has_pos and not has_vel and e.alt_msl_m is None:
            c["no_fix"] += 1
            if self._had_fix:
                c["fix_losses"] += 1
                self._had_fix = False
            t = self.time_of(e, decide=False)
            return Decision(False, "no_fix", t, self.utc_of(t))
        if e.time_utc_s is not None and not (UTC_MIN_S <= e.time_utc_s < UTC_MAX_S):
            # before GPS time began or after 2100: a corrupted time, which must not set the
            # sonde's time base
            return self._reject("bad_field", None, None)
        t = self.time_of(e)
        if t is None:
            return self._reject("no_time", None, None)
        utc = e.time_utc_s
        if utc is not None and self._base != "rx":
            self._utc_offset = utc - t
            if e.tod_s is not None:
                self._midnight = utc - e.tod_s
        elif utc is None:
            utc = self.utc_of(t)
        reason = self._absolute(e)
        if reason:
            return self._reject(reason, t, utc)
        if self._last_t is not None:
            reason = self._relative(self._last_t, self._last_pos, self._last_alt, t, e)
            if reason in ("duplicate", "time_backwards"):
                return self._reject(reason, t, utc)
            if reason:
                if self._confirms(t, e):
                    c["reanchors"] += 1
                    if reason == "time_jump":
                        t = self._take_out_clock_step(t)
                        if e.time_utc_s is not None and self._base != "rx":
                            self._utc_offset = e.time_utc_s - t
                    self._chain.clear()
                else:
                    return self._reject(reason, t, utc)
        if has_pos or e.alt_msl_m is not None:
            # a fix confirms the track; a velocity-only epoch says nothing about positions
            self._chain.clear()
        return self._accept(t, utc, e, has_pos)

    def _take_out_clock_step(self, t: float) -> float:
        """The receiver's clock stepped (a GPS week rollover, a reset to a default date) and
        the epochs since agree with each other: keep the track's axis continuous - the first
        of them one epoch spacing after the last accepted one - so that the wind filter, the
        landing and the release buffer go on; UTC stays the receiver's (``utc_of``). Returns
        the current epoch's time on the continued axis."""
        chain = self._chain
        first = chain[0][0]
        spacing = chain[1][0] - first if len(chain) > 1 else 1.0
        step = first - (self._last_t + max(spacing, 0.0))  # type: ignore[operator]
        self._step_s += step
        self.counters["clock_steps"] += 1
        return t - step

    def note_report(self, kind: str, t_s: float | None, utc_s: float | None) -> None:
        """Record the sonde's own report of its release or landing (an event, a state
        change, an AVAPS launch header); the first report of each kind is kept."""
        if t_s is None:
            return
        fix = self.last_fix
        m = Moment(t_s, utc_s, fix.lat_deg if fix else None, fix.lon_deg if fix else None,
                   fix.alt_msl_m if fix else None, "reported")
        if kind == "release" and self.reported_release is None:
            self.reported_release = m
        elif kind == "landing" and self.reported_landing is None:
            self.reported_landing = m

    def use_reported_release(self) -> bool:
        """Adopt the sonde's reported release when the data showed none (True if adopted)."""
        if self.release is None and self.reported_release is not None:
            self.release = Moment(*self._moment_fields(self.reported_release),
                                  detected_by="reported")
            return True
        return False

    def use_reported_landing(self) -> bool:
        """Adopt the sonde's reported landing when the data showed none after the release
        (True if adopted): the position of the fix before the report, its altitude if it
        had one."""
        rep = self.reported_landing
        if self.release is None or self.landing is not None or rep is None \
                or rep.t_s < self.release.t_s:
            return False
        self.landing = Moment(*self._moment_fields(rep), detected_by="reported")
        return True

    def finish(self) -> bool:
        """End of the data: declare a landing the data imply (module docstring). True if a
        landing was declared now."""
        if self.release is None or self.landing is not None or self.last_fix is None:
            return False
        cfg = self.config
        if self._recent:
            t = self._recent[-1][0]
            m = self._still_check(t, 0.5 * cfg.landing_still_s, "still_at_end_of_data")
            if m is not None:
                self.landing = m
                return True
        last = self.last_fix
        alt = self.last_alt_msl_m
        if self.ground_msl_m is not None and alt is not None \
                and alt - self.ground_msl_m <= cfg.landing_agl_m:
            self.landing = Moment(last.t_s, last.time_utc_s, last.lat_deg, last.lon_deg,
                                  alt, "signal_lost_near_ground")
            return True
        return False

    # --- checks ------------------------------------------------------------------------
    def _absolute(self, e: Epoch) -> str:
        cfg = self.config
        if not _finite(e.lat_deg, e.lon_deg, e.alt_msl_m, e.speed_ms, e.course_deg,
                       e.climb_ms, e.hdop):
            return "bad_field"
        if e.lat_deg is not None and not (-90.0 <= e.lat_deg <= 90.0
                                          and -180.0 <= e.lon_deg <= 180.0):  # type: ignore[operator]
            return "bad_field"
        if e.alt_msl_m is not None and not cfg.alt_min_msl_m <= e.alt_msl_m <= cfg.alt_max_msl_m:
            return "altitude_range"
        if e.speed_ms is not None and not 0.0 <= e.speed_ms <= cfg.max_speed_ms:
            return "speed_range"
        return ""

    def _relative(self, last_t: float, last_pos: tuple[float, Epoch] | None,
                  last_alt: tuple[float, float, float | None] | None, t: float,
                  e: Epoch) -> str:
        """Why ``e`` at ``t`` is inconsistent with the track so far ("" if it is not)."""
        cfg = self.config
        dt = t - last_t
        if dt == 0.0:
            return "duplicate"
        if abs(dt) > cfg.max_time_jump_s:
            return "time_jump"
        if dt < 0.0:
            return "time_backwards"
        if e.lat_deg is not None and last_pos is not None:
            t0, p = last_pos
            dtp = t - t0
            de, dn = local_offset_m(p.lat_deg, p.lon_deg, e.lat_deg, e.lon_deg)  # type: ignore[arg-type]
            ve0, vn0, ve1, vn1 = p.vel_e_ms, p.vel_n_ms, e.vel_e_ms, e.vel_n_ms
            if ve0 is not None and ve1 is not None and dtp <= cfg.jump_max_dt_s:
                re = de - 0.5 * (ve0 + ve1) * dtp
                rn = dn - 0.5 * (vn0 + vn1) * dtp  # type: ignore[operator]
                if math.hypot(re, rn) > cfg.jump_base_m + cfg.jump_rate_ms * dtp:
                    return "position_jump"
            elif math.hypot(de, dn) > cfg.jump_base_m + cfg.max_speed_ms * dtp:
                return "position_jump"
        if e.alt_msl_m is not None and last_alt is not None:
            t0, z0, c0 = last_alt
            dtz = t - t0
            if c0 is not None and e.climb_ms is not None:
                predicted = 0.5 * (c0 + e.climb_ms) * dtz
            else:
                trend = self._vz.trend()
                predicted = (trend if trend is not None else 0.0) * dtz
            if abs(e.alt_msl_m - z0 - predicted) > cfg.alt_jump_base_m \
                    + cfg.alt_jump_rate_ms * dtz:
                return "altitude_jump"
        return ""

    def _confirms(self, t: float, e: Epoch) -> bool:
        """Add a rejected epoch to the chain of consecutive consistent rejects; True when the
        chain is long enough to re-anchor the track on it."""
        chain = self._chain
        if chain:
            t0, p = chain[-1]
            last_pos = (t0, p) if p.lat_deg is not None else None
            last_alt = (t0, p.alt_msl_m, p.climb_ms) if p.alt_msl_m is not None else None
            saved = self._vz
            self._vz = _Vz(self.config.vz_window_s)  # the trend of the old track does not apply
            try:
                ok = not self._relative(t0, last_pos, last_alt, t, e)
            finally:
                self._vz = saved
            if not ok:
                chain.clear()
        chain.append((t, e))
        return len(chain) >= self.config.reanchor_after

    def _reject(self, reason: str, t: float | None, utc: float | None) -> Decision:
        self.counters["rejected"] += 1
        self.counters[f"rejected_{reason}"] += 1
        return Decision(False, reason, t, utc)

    # --- acceptance ----------------------------------------------------------------------
    def _accept(self, t: float, utc: float | None, e: Epoch, has_pos: bool) -> Decision:
        c = self.counters
        cfg = self.config
        c["accepted"] += 1
        if self._first_t is None:
            self._first_t = t
        if has_pos:
            c["fixes"] += 1
            if e.alt_msl_m is None:
                c["fixes_2d"] += 1
            if self._last_pos is not None:
                gap = t - self._last_pos[0]
                if gap > cfg.gap_s:
                    c["gaps"] += 1
                    self.gap_s_total += gap
                    self.longest_gap_s = max(self.longest_gap_s, gap)
            self._last_pos = (t, e)
            self._had_fix = True
            m = Moment(t, utc, e.lat_deg, e.lon_deg, e.alt_msl_m, "fix")
            if self.first_fix is None:
                self.first_fix = m
                self.reference = (e.lat_deg, e.lon_deg,  # type: ignore[assignment]
                                  e.alt_msl_m if e.alt_msl_m is not None else 0.0)
            self.last_fix = m
            self.last_fix_epoch = e
        else:
            c["velocity_only"] += 1
        if e.alt_msl_m is not None:
            self._last_alt = (t, e.alt_msl_m, e.climb_ms)
        prev_t, self._last_t = self._last_t, t
        vz = self._vz.add(t, e.alt_msl_m, e.climb_ms)
        released = landed = False
        if self.release is None:
            released = self._detect_release(t, prev_t, e, vz)
        elif self.landing is None:
            landed = self._detect_landing(t, e, vz)
        return Decision(True, "", t, utc, released, landed)

    def _detect_release(self, t: float, prev_t: float | None, e: Epoch,
                        vz: tuple[float, float] | None) -> bool:
        cfg = self.config
        if prev_t is not None and t - prev_t > cfg.release_onset_s:
            # data resume after a silence: what came before says nothing about how a
            # descent seen now began
            self._seg_t = None
            self._seg_first = t
            self._level_t = self._descent_t = None
            self._slow_descent = False
        if vz is None:
            return False
        v, tv = vz
        if self._seg_t is not None and self._last_vz_t is not None \
                and tv - self._last_vz_t > cfg.release_onset_s and self._descent_t is None:
            # no vertical velocity for a while (2-D fixes) and no descent under way before:
            # the level flight seen before no longer says how a descent seen now began
            self._seg_t = None
            self._seg_first = t
            self._level_t = None
            self._slow_descent = False
        self._last_vz_t = tv
        if self._seg_t is None:
            self._seg_t = tv
            if self._seg_first is None:
                self._seg_first = self._first_t
        alt = e.alt_msl_m if e.alt_msl_m is not None else (
            self._last_alt[1] if self._last_alt is not None else None)
        threshold = cfg.release_descent_ms
        if self._terminal is not None and alt is not None:
            threshold = max(threshold, cfg.release_terminal_fraction * self._terminal(alt))
        if v > -threshold:
            self._descent_t = None
            self._slow_descent = False
            if v >= -cfg.release_level_ms:
                self._level_t = tv
            return False
        if self._slow_descent:
            # built up slowly: an aircraft's let-down - unless it goes on at a parachute's
            # rate, drifting no faster than a wind carries a sonde
            if tv - self._slow_t0 < cfg.release_sustained_s or e.speed_ms is None \
                    or e.speed_ms > cfg.release_sustained_speed_ms or alt is None \
                    or self._terminal is None \
                    or -v < cfg.release_sustained_fraction * self._terminal(alt):
                return False
            fix = self.last_fix
            self.release = Moment(self._slow_t0, self.utc_of(self._slow_t0),  # type: ignore[arg-type]
                                  fix.lat_deg if fix else None, fix.lon_deg if fix else None,
                                  None, "sustained_descent")
            return True
        if self._descent_t is None:
            self._descent_t = tv
        if tv - self._descent_t < cfg.release_confirm_s:
            return False
        if self._level_t is not None and self._descent_t - self._level_t <= cfg.release_onset_s:
            start, how = self._level_t, "data"
        elif self._level_t is None and self._descent_t - self._seg_t <= cfg.release_onset_s:
            # already falling when the data began (joined mid-flight, or a sonde that
            # transmits only once ejected): released at the segment's first epoch
            start = self._seg_first
            how = "descending_at_first_fix" if self._seg_first == self._first_t \
                else "descending_after_gap"
        else:
            # a slow build-up (an aircraft's descent): not a release while it lasts
            self._slow_descent = True
            self._slow_t0 = self._descent_t
            self._level_t = self._descent_t = None
            return False
        fix = self.last_fix
        self.release = Moment(start, self.utc_of(start),  # type: ignore[arg-type]
                              fix.lat_deg if fix else None, fix.lon_deg if fix else None,
                              None, how)
        return True

    def set_release_position(self, lat_deg: float | None, lon_deg: float | None,
                             alt_msl_m: float | None) -> None:
        """Place the release at the first fix of the descent (the station knows it)."""
        if self.release is not None:
            r = self.release
            self.release = Moment(r.t_s, r.time_utc_s, lat_deg, lon_deg, alt_msl_m,
                                  r.detected_by)

    def _detect_landing(self, t: float, e: Epoch, vz: tuple[float, float] | None) -> bool:
        cfg = self.config
        if e.lat_deg is None:
            return False
        rec = self._recent
        rec.append((t, e))
        while rec and rec[0][0] < t - max(60.0, 3.0 * cfg.landing_still_s):
            rec.popleft()
        if e.speed_ms is None or e.speed_ms >= cfg.landing_speed_ms:
            self._slow_t = None
            return False
        if self._slow_t is None:
            self._slow_t = t
        m = self._still_check(t, cfg.landing_still_s, "data")
        if m is None:
            return False
        self.landing = m
        return True

    def _still_check(self, t: float, span_s: float, how: str) -> Moment | None:
        """The landing, if the sonde has been slow for ``span_s`` and its altitude (least-
        squares slope over that span, and the mean climb rate when the epochs carry one) says
        it no longer descends; None otherwise.

        The landing time is the first epoch after the last one more than
        ``landing_alt_margin_m`` above the still altitude (the impact), or when the ground
        speed dropped, whichever is later; a slope would lag the impact by its window.
        """
        cfg = self.config
        slow = self._slow_t
        if slow is None or t - slow < span_s:
            return None
        win = [(tt, p) for tt, p in self._recent if tt >= t - span_s]
        alts = [(tt, p.alt_msl_m) for tt, p in win if p.alt_msl_m is not None]
        if len(alts) < 3 or alts[-1][0] - alts[0][0] < 0.5 * span_s:
            return None
        n = len(alts)
        tm = sum(a[0] for a in alts) / n
        zm = sum(a[1] for a in alts) / n
        sxx = sum((a[0] - tm) ** 2 for a in alts)
        slope = sum((a[0] - tm) * (a[1] - zm) for a in alts) / sxx
        climbs = [p.climb_ms for _, p in win if p.climb_ms is not None]
        if abs(slope) >= cfg.landing_vz_ms or (
                climbs and abs(sum(climbs) / len(climbs)) >= cfg.landing_vz_ms):
            return None
        start = slow
        above = [tt for tt, p in self._recent
                 if p.alt_msl_m is not None and p.alt_msl_m > zm + cfg.landing_alt_margin_m]
        if above:
            after = [tt for tt, _ in self._recent if tt > above[-1]]
            if after:
                start = max(start, after[0])
        pts = [p for tt, p in self._recent if tt >= start]
        lat = sum(p.lat_deg for p in pts) / len(pts)  # type: ignore[misc]
        lon = sum(p.lon_deg for p in pts) / len(pts)  # type: ignore[misc]
        za = [p.alt_msl_m for p in pts if p.alt_msl_m is not None]
        alt = sum(za) / len(za) if za else zm
        return Moment(start, self.utc_of(start), lat, lon, alt, how)

    # --- post-flight ---------------------------------------------------------------------
    def reexamine(self, log: Sequence[tuple[float, Epoch]]) -> Moment | None:
        """The release the whole track implies (:func:`find_descent` over the accepted
        epochs ``log``, (track time, epoch) in order), ``detected_by`` ``"post_flight"``;
        None without a sustained fall."""
        pts = [(t, e.alt_msl_m) for t, e in log if e.alt_msl_m is not None]
        terminal = self._terminal
        span = find_descent(np.array([p[0] for p in pts]), np.array([p[1] for p in pts]),
                            terminal, self.config)
        self.post_flight_span = span
        if span is None:
            return None
        first = next((e for t, e in log if t >= span.start_t_s and e.has_position), None)
        return Moment(span.start_t_s, self.utc_of(span.start_t_s),
                      first.lat_deg if first else None, first.lon_deg if first else None,
                      span.start_alt_m, "post_flight")

    def moment_at(self, t_s: float, log: Sequence[tuple[float, Epoch]], how: str) -> Moment:
        """A moment at track time ``t_s`` placed at the first position and altitude of
        ``log`` ((track time, epoch) in order) from then on."""
        first = next((e for t, e in log if t >= t_s and e.has_position), None)
        alt = next((e.alt_msl_m for t, e in log if t >= t_s and e.alt_msl_m is not None), None)
        return Moment(t_s, self.utc_of(t_s), first.lat_deg if first else None,
                      first.lon_deg if first else None, alt, how)

    def adopt_release(self, release: Moment, log: Sequence[tuple[float, Epoch]]) -> None:
        """Take ``release`` as the sonde's (the post-flight one) and find the landing after
        it again over ``log`` with the live rules, as if the release had been seen live."""
        self.release = release
        self.landing = None
        self._recent.clear()
        self._slow_t = None
        vz = _Vz(self.config.vz_window_s)
        for t, e in log:
            v = vz.add(t, e.alt_msl_m, e.climb_ms)
            if t > release.t_s and self._detect_landing(t, e, v):
                break

    @staticmethod
    def _moment_fields(m: Moment) -> tuple:
        return (m.t_s, m.time_utc_s, m.lat_deg, m.lon_deg, m.alt_msl_m)

    def snapshot(self) -> dict:
        """Counters as JSON-ready data: rejections by reason, gaps, fix losses."""
        c = self.counters
        rejected = {k[len("rejected_"):]: v for k, v in sorted(c.items())
                    if k.startswith("rejected_")}
        return {
            "received": c["received"], "accepted": c["accepted"], "fixes": c["fixes"],
            "fixes_2d": c["fixes_2d"], "velocity_only": c["velocity_only"],
            "no_fix": c["no_fix"], "fix_losses": c["fix_losses"], "rejected": c["rejected"],
            "rejected_by_reason": rejected, "reanchors": c["reanchors"],
            "clock_steps": c["clock_steps"], "gaps": c["gaps"],
            "gap_s_total": round(self.gap_s_total, 3),
            "longest_gap_s": round(self.longest_gap_s, 3), "time_base": self._base,
        }


@dataclass(frozen=True, slots=True)
class DescentSpan:
    """A sustained fall found post-flight: from ``start_t_s`` (the fall's onset: the last
    level epoch before it when there was level flight, ``level_before``; else the first
    falling epoch) to ``end_t_s`` (the last falling epoch), ``start_alt_m`` the altitude
    at its start."""

    start_t_s: float
    end_t_s: float
    start_alt_m: float
    level_before: bool


def centred_vz(t_s: np.ndarray, alt_m: np.ndarray, window_s: float) -> np.ndarray:
    """The least-squares slope of the altitude (m/s) over +-``window_s``/2 about each point
    (NaN with fewer than 3 points or under half the window spanned), vectorised."""
    n = len(t_s)
    out = np.full(n, np.nan)
    if n < 3:
        return out
    t0 = t_s[0]
    tt = t_s - t0
    c1 = np.concatenate([[0.0], np.cumsum(tt)])
    c2 = np.concatenate([[0.0], np.cumsum(tt * tt)])
    cz = np.concatenate([[0.0], np.cumsum(alt_m)])
    ctz = np.concatenate([[0.0], np.cumsum(tt * alt_m)])
    lo = np.searchsorted(tt, tt - 0.5 * window_s, side="left")
    hi = np.searchsorted(tt, tt + 0.5 * window_s, side="right")
    k = (hi - lo).astype(float)
    st, stt = c1[hi] - c1[lo], c2[hi] - c2[lo]
    sz, stz = cz[hi] - cz[lo], ctz[hi] - ctz[lo]
    den = k * stt - st * st
    span = tt[np.maximum(hi - 1, 0)] - tt[lo]
    ok = (k >= 3) & (den > 1e-9) & (span >= 0.5 * window_s)
    out[ok] = (k[ok] * stz[ok] - st[ok] * sz[ok]) / den[ok]
    return out


def find_descent(t_s: np.ndarray, alt_m: np.ndarray,
                 terminal_descent_ms: Callable[[float], float] | None,
                 config: TrackConfig) -> DescentSpan | None:
    """The last sustained fall of a whole track (post-flight re-examination).

    ``t_s``/``alt_m``: the accepted epochs with an altitude, ascending. An epoch is falling
    when its centred altitude slope over ``vz_window_s`` (:func:`centred_vz`; 2 s, at
    least 3.5 sampling intervals) is below
    ``-max(release_descent_ms, release_terminal_fraction x terminal rate)``; across a gap
    the mean rate over the gap counts. From the last falling epoch the fall is followed back
    through pauses of at most ``descent_pause_s`` (an altitude glitch, a noisy stretch) to
    where it began: the last level epoch before it (vz above ``-release_level_ms``), or the
    first falling epoch when the fall came out of a gap, or the data began falling. A fall
    shorter than ``descent_min_s`` or ``descent_min_fall_m`` is not a flight (None)."""
    n = len(t_s)
    if n < 3:
        return None
    cfg = config
    dt = np.diff(t_s)
    # a window of at least 3.5 intervals: 2 s at 2 Hz and above, 3.5 s at 1 Hz
    window = max(cfg.vz_window_s, 3.5 * float(np.median(dt)))
    vz = centred_vz(t_s, alt_m, window)
    gap = np.concatenate([[False], dt > cfg.gap_s])
    # across a gap, or where the window holds too few points (dropouts): the mean rate
    # since the previous epoch
    rate = np.concatenate([[np.nan], np.diff(alt_m) / np.maximum(dt, 1e-9)])
    vz = np.where(gap | np.isnan(vz), rate, vz)
    if terminal_descent_ms is not None:
        term = np.array([terminal_descent_ms(float(z)) for z in alt_m])
        thr = np.maximum(cfg.release_descent_ms, cfg.release_terminal_fraction * term)
    else:
        thr = np.full(n, cfg.release_descent_ms)
    falling = vz < -thr
    idx = np.flatnonzero(falling)
    if not len(idx):
        return None
    end = int(idx[-1])
    i = end
    start = end
    level_before = False
    while i > 0:
        j = i - 1
        if falling[j]:
            start = j
            i = j
            continue
        # a pause: how long until the fall resumes going back?
        k = j
        while k >= 0 and not falling[k] and t_s[start] - t_s[k] <= cfg.descent_pause_s:
            k -= 1
        if k >= 0 and falling[k] and t_s[start] - t_s[k] <= cfg.descent_pause_s:
            start = k
            i = k
            continue
        if gap[start]:
            break   # the fall came out of a gap: it began unseen
        level = np.flatnonzero(vz[max(j - 50, 0):j + 1] >= -cfg.release_level_ms)
        if len(level):
            lj = max(j - 50, 0) + int(level[-1])
            if t_s[start] - t_s[lj] <= cfg.release_onset_s:
                start = lj
                level_before = True
        break
    if t_s[end] - t_s[start] < cfg.descent_min_s \
            or alt_m[start] - alt_m[end] < cfg.descent_min_fall_m:
        return None
    return DescentSpan(float(t_s[start]), float(t_s[end]), float(alt_m[start]), level_before)
