"""The ground station's pure core: chunks in, per-sonde tracks and wind estimates out.

:class:`Station` is what ``chutewind ground`` and ``chutewind replay`` run, and what the Rerun
view and the impact predictor subscribe to. It does no I/O and reads no wall clock: everything
it produces depends only on the chunks it is fed (their bytes, receive times and peers) and its
settings, so a replay of a raw log reproduces a live run exactly.

Data flow, per chunk::

    Chunk -> Ingest (a decoder per stream, sonde keys) -> Track (per sonde: time base,
    outliers, gaps, release/landing) -> WindFilter (per sonde, from release to landing)
    -> Updates -> observers

The wind filter (:class:`ground.wind.WindFilter`) starts at the release the track detects:
the accepted epochs of the last ``release_buffer_s`` are kept until then and fed to the new
filter from the release time on, so the first estimates come about ``release_confirm_s``
after the release and then within the processing time of each fix. That backlog - 50-60
epochs of a 10 Hz sonde, 10 ms of filtering - is filtered at once, unless the station is
given a ``filter_slice``: it then waits in the sonde's queue with the live epochs that come
after it, and :meth:`Station.catch_up` filters a slice of it at a time (a hub whose many
sondes are released within a second or two, ``ground.net.hub``, fits the slices between
the other sondes' fixes). The filter sees the same epochs in the same order either way:
the same estimates, later. At landing the filter's
history is cut at the landing time (the still epochs that proved the landing obey no drag law)
and smoothed (:func:`ground.wind.smooth`); at :meth:`Station.finish` every released sonde not
yet smoothed is. Smoothing runs inline by default; give an ``executor``
(``concurrent.futures``) to run it beside the live loop, so that a landing does not delay the
other sondes' updates.

Observers: :meth:`Station.subscribe` registers a callable that receives every
:class:`Update` in order (``kind`` one of :data:`UPDATE_KINDS`); :meth:`feed` also returns
them.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
from collections import Counter, deque
from collections.abc import Callable, Iterable
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import pymap3d

from ground.ingest import Ingest, Item
from ground.sonde import DEFAULT_SONDE, SondeParams
from ground.track import Decision, Moment, Track, TrackConfig
from ground.wind import FilterConfig, WindEstimate, WindFilter, bin_profile
from ground.wind.batch import exit_before, free_flight
from ground.wind.dragfit import DragEstimate, DragFitConfig
from ground.wind.filter import FilterHistory
from ground.wind.postflight import PostFlight, post_flight
from ground.wind.profile import ProfileRow, accumulate, rows_of
from physics.atmosphere import standard_table
from protocol.clock import Clock, VirtualClock
from protocol.epoch import Epoch
from protocol.links.base import Chunk
from protocol.mavlink.wind import WindReport
from protocol.telemetry import SondeEvent, SondeStatus
from protocol.ubx import as_receiver_rates_it, outside_masks

log = logging.getLogger(__name__)

UPDATE_KINDS = ("sonde", "fix", "rejected", "no_fix", "estimate", "release", "landing",
                "smoothed", "status", "event", "wind_report")
#: Events kept per sonde for the summary.
MAX_EVENTS = 200
#: Seconds between two calls of :meth:`Station.finish`'s ``idle`` while it waits.
IDLE_S = 0.2


@functools.lru_cache(maxsize=256)
def _ecef_m(lat_deg: float, lon_deg: float, h_m: float) -> tuple[float, float, float]:
    return pymap3d.geodetic2ecef(lat_deg, lon_deg, h_m)


#: The last points' ECEF: a fix is converted about the track's reference and then about
#: the wind filter's (the same point twice).
_point_ecef_m = functools.lru_cache(maxsize=8)(_ecef_m.__wrapped__)


def geodetic2enu(lat_deg: float, lon_deg: float, h_m: float,
                 ref: tuple[float, float, float]) -> tuple[float, float, float]:
    """East, north, up (m) of a WGS84 point about ``ref`` (lat deg, lon deg, h m):
    ``pymap3d.geodetic2enu``'s own steps (both points to ECEF, the difference rotated by
    ``uvw2enu``) with the reference's ECEF computed once per reference and the point's
    once for its two references - the same floats, at a third of the cost (it ran twice
    per fix for every fix)."""
    x1, y1, z1 = _point_ecef_m(lat_deg, lon_deg, h_m)
    x2, y2, z2 = _ecef_m(*ref)
    return pymap3d.uvw2enu(x1 - x2, y1 - y2, z1 - z2, ref[0], ref[1])


class UpdateKind(StrEnum):
    """What an :class:`Update` says (its fields below name the kinds that fill them)."""

    SONDE = "sonde"              # a new sonde heard
    FIX = "fix"                  # an accepted epoch
    REJECTED = "rejected"        # an epoch the track refused, and why
    NO_FIX = "no_fix"            # an epoch without a fix
    ESTIMATE = "estimate"        # a live wind estimate
    RELEASE = "release"          # the release found (live, or on re-examination)
    LANDING = "landing"          # the landing found
    SMOOTHED = "smoothed"        # the post-flight smoothed estimates
    STATUS = "status"            # the sonde's own status report
    EVENT = "event"              # the sonde's own event report
    WIND_REPORT = "wind_report"  # a wind the sonde sent (MAVLink WIND_COV)


@dataclass(frozen=True, slots=True)
class Update:
    """One thing the station learnt.

    ``kind``: ``sonde`` (a new sonde heard), ``fix`` (an accepted epoch: ``epoch``, ``enu_m`` =
    (east, north, up) metres about the sonde's track reference - its first fix - or None
    for a velocity-only epoch), ``rejected`` (``epoch`` and ``reason``), ``no_fix``,
    ``estimate`` (a live :class:`WindEstimate`, ENU about the sonde's filter reference - its
    first fix after release, :attr:`SondeState.filter_reference`), ``release`` / ``landing``
    (``moment``), ``smoothed`` (``estimates``: the post-flight smoothed estimates),
    ``status`` / ``event`` / ``wind_report`` (``obj``). ``t_s`` is the time on the sonde's
    track axis, ``time_utc_s`` its UTC when known, ``rx_time_s`` the receive time of the
    chunk that caused it (link clock).
    """

    kind: UpdateKind
    sonde: str
    rx_time_s: float
    t_s: float | None = None
    time_utc_s: float | None = None
    epoch: Epoch | None = None
    enu_m: tuple[float, float, float] | None = None
    estimate: WindEstimate | None = None
    estimates: tuple[WindEstimate, ...] = ()
    moment: Moment | None = None
    reason: str = ""
    obj: object = None


class LiveBins:
    """The live profile kept up to date estimate by estimate, so that rewriting it while
    flying costs the number of bins, not the number of estimates.

    The sums are those of :func:`ground.wind.bin_profile` (``ground.wind.profile.accumulate``),
    accumulated in the same order, so :meth:`rows` equals ``bin_profile(estimates, bin_m)``
    exactly (tested).
    """

    def __init__(self, bin_m: float) -> None:
        self.bin_m = bin_m
        self._acc: dict[int, list[float]] = {}

    def add(self, est: WindEstimate) -> None:
        z = est.alt_msl_m
        if not math.isfinite(z):
            return
        accumulate(self._acc, math.floor(z / self.bin_m), est)

    def __len__(self) -> int:
        return len(self._acc)

    def rows(self) -> list[ProfileRow]:
        return rows_of(self._acc, self.bin_m)


@dataclass(frozen=True, kw_only=True)
class CatchUp:
    """What :meth:`Station.catch_up` did: the epochs it filtered, the updates (published),
    and the receive times (link clock, s) of the live epochs among them whose estimates
    waited behind a release's backlog - their latency is the wait."""

    filtered: int
    updates: list[Update]
    held_rx_s: list[float]


@dataclass(eq=False)
class SondeState:
    """Everything the station holds about one sonde."""

    id: str
    kind: str
    track: Track
    peers: list[str] = field(default_factory=list)
    filter: WindFilter | None = None
    #: (lat_deg, lon_deg, alt_m) of the wind filter's ENU origin (first fix after release)
    filter_reference: tuple[float, float, float] | None = None
    live: list[WindEstimate] = field(default_factory=list)
    smoothed: list[WindEstimate] | None = None
    smoothing: Future | None = None
    buffer: deque = field(default_factory=deque)   # (t_s, Epoch) before release
    #: epochs the wind filter has yet to take, in order: (t_s, Epoch, rx_s, live) - a
    #: release's backlog (live: only the epoch that confirmed it) and the epochs received
    #: after it (``filter_slice``)
    waiting: deque = field(default_factory=deque)
    statuses: int = 0
    last_status: SondeStatus | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    event_counts: Counter = field(default_factory=Counter)
    wind_reports: int = 0
    #: UBX fixes its receiver flagged outside its masks, given to the track as no fix
    fixes_outside_masks: int = 0
    #: running sums of the live estimates per altitude bin (see :class:`LiveBins`)
    live_bins: LiveBins | None = None
    #: the smoothed profile, binned once when the smoothing is done
    smoothed_rows: list[ProfileRow] | None = None
    #: every accepted epoch, (track time, epoch): the post-flight re-examination's input
    log: list[tuple[float, Epoch]] = field(default_factory=list)
    #: the post-flight estimate of the horizontal drag, and what the noise learning found
    drag: DragEstimate | None = None
    noise: dict[str, Any] | None = None
    #: the descent as seen (post-flight): partial, the altitude it was seen from, why
    descent: dict[str, Any] | None = None

    @property
    def latest(self) -> WindEstimate | None:
        """The latest live estimate (None before release)."""
        return self.live[-1] if self.live else None

    def estimates(self) -> list[WindEstimate]:
        """The best estimates available: smoothed once smoothed, else the live ones."""
        return self.smoothed if self.smoothed is not None else self.live


class Station:
    """The ground station (module docstring).

    - ``sonde``: the parachute the filter inverts (docs/design.md default sonde);
    - ``ground_msl_m``: ground elevation (m MSL) if known: lets a sonde whose signal is lost
      near the ground count as landed, and gives heights above ground;
    - ``clock``: handed to the decoders (everything is stamped with chunk receive times, so a
      :class:`~protocol.clock.VirtualClock` is the default);
    - ``bin_m``: profile bin (m); ``track_config`` / ``filter_config``: tracker and filter
      settings; ``release_buffer_s``: how much of the pre-release track is kept;
      ``report_grace_s``: how long after a release the sonde reported (event, state,
      AVAPS launch header) the data may take to show it before the report is adopted;
    - ``executor``: where post-flight smoothing runs (None: inline);
    - ``filter_slice``: None (the default) filters a release's backlog at once; N leaves it,
      and the epochs after it, waiting for :meth:`catch_up` (at most N epochs a call);
    - ``max_streams``: most peers decoded at once;
    - ``signing_key``: a 32-byte MAVLink 2 signing key; MAVLink sondes are then heard only
      through frames signed with it (``protocol.mavlink.load_signing_key`` reads key files).
    """

    def __init__(self, sonde: SondeParams = DEFAULT_SONDE, ground_msl_m: float | None = None,
                 clock: Clock | None = None, *, bin_m: float = 50.0,
                 track_config: TrackConfig | None = None,
                 filter_config: FilterConfig | None = None, release_buffer_s: float = 120.0,
                 report_grace_s: float = 20.0, executor: Executor | None = None,
                 release_tolerance_s: float = 5.0, filter_slice: int | None = None,
                 max_streams: int = 64, signing_key: bytes | None = None) -> None:
        if filter_slice is not None and filter_slice < 1:
            raise ValueError(f"filter_slice must be at least 1, not {filter_slice}")
        self.sonde = sonde
        self.ground_msl_m = ground_msl_m
        self.clock = clock if clock is not None else VirtualClock()
        self.bin_m = float(bin_m)
        self.track_config = track_config if track_config is not None else TrackConfig()
        self.filter_config = filter_config
        self.release_buffer_s = float(release_buffer_s)
        self.report_grace_s = float(report_grace_s)
        self.release_tolerance_s = float(release_tolerance_s)
        self.executor = executor
        self.filter_slice = filter_slice
        #: the sondes with epochs waiting for the filter, oldest release first
        self._waiting: dict[str, SondeState] = {}
        self.ingest = Ingest(self.clock, max_streams=max_streams, signing_key=signing_key)
        self.sondes: dict[str, SondeState] = {}
        self.counters: Counter[str] = Counter()
        self._observers: list[Callable[[Update], None]] = []
        self._atm = standard_table()
        self._finished = False

    # --- observers ----------------------------------------------------------------------
    def subscribe(self, fn: Callable[[Update], None]) -> Callable[[], None]:
        """Call ``fn(update)`` for every update from now on; returns an unsubscribe function."""
        self._observers.append(fn)

        def unsubscribe() -> None:
            if fn in self._observers:
                self._observers.remove(fn)

        return unsubscribe

    def _publish(self, updates: list[Update]) -> list[Update]:
        for u in updates:
            for fn in tuple(self._observers):
                fn(u)
        return updates

    # --- input --------------------------------------------------------------------------
    def feed(self, chunk: Chunk) -> list[Update]:
        """Process one received chunk; returns (and publishes) the updates it caused."""
        out: list[Update] = []
        self._collect(out)
        for item in self.ingest.feed(chunk):
            self._item(item, out)
        return self._publish(out)

    def feed_items(self, items: Iterable[Item]) -> list[Update]:
        """Process telemetry decoded elsewhere (:class:`ground.ingest.Item` s: the fixes a
        hub merged from several stations' receptions, :mod:`ground.net.hub`), exactly as
        if the station had decoded them itself; returns (and publishes) the updates."""
        out: list[Update] = []
        self._collect(out)
        for item in items:
            self.counters["items"] += 1
            self._item(item, out)
        return self._publish(out)

    def feed_all(self, chunks: Iterable[Chunk]) -> None:
        """Feed many chunks (a replay); updates go to the observers only."""
        for chunk in chunks:
            self.feed(chunk)

    def behind(self) -> int:
        """Epochs waiting for the wind filter (only with ``filter_slice``)."""
        return sum(len(s.waiting) for s in self._waiting.values())

    def catch_up(self, limit: int | None = None) -> CatchUp:
        """Filter up to ``limit`` waiting epochs (default ``filter_slice``; all when
        neither), oldest release first; publishes the updates."""
        limit = limit if limit is not None else self.filter_slice
        out: list[Update] = []
        held: list[float] = []
        n = 0
        for s in list(self._waiting.values()):
            n += self._drain(s, out, None if limit is None else limit - n, held)
            if limit is not None and n >= limit:
                break
        return CatchUp(filtered=n, updates=self._publish(out), held_rx_s=held)

    def _drain(self, s: SondeState, out: list[Update], limit: int | None = None,
               held: list[float] | None = None) -> int:
        """Filter up to ``limit`` (None: all) of ``s``'s waiting epochs; the receive times
        of the live ones that made an estimate go to ``held``. Returns how many."""
        n = 0
        while s.waiting and (limit is None or n < limit):
            t, e, rx, live = s.waiting.popleft()
            k = len(out)
            self._filter_epoch(s, t, e, rx, out)
            n += 1
            if live and held is not None and len(out) > k:
                held.append(rx)
        if not s.waiting:
            self._waiting.pop(s.id, None)
        return n

    def poll(self) -> list[Update]:
        """Publish the results of background smoothings that finished (with an executor)."""
        out: list[Update] = []
        self._collect(out)
        return self._publish(out)

    def finish(self, idle: Callable[[], None] | None = None) -> list[Update]:
        """End of input: flush the decoders, settle releases and landings, smooth every
        released sonde (waiting for background smoothings - calling ``idle()`` every
        :data:`IDLE_S` meanwhile, when given: a hub serves its connection there).
        Idempotent."""
        out: list[Update] = []
        if self._finished:
            return out
        self._finished = True
        for item in self.ingest.flush():
            self._item(item, out)
        for s in self.sondes.values():
            self._drain(s, out)
            rx = self._last_rx(s)
            tr = s.track
            if tr.landing is None:
                # the whole descent re-examined: a release the live rules missed or placed
                # wrong is taken from it (the landing found again after it)
                self._reexamine(s, out, rx)
            if tr.release is None and tr.use_reported_release():
                self._start_filter(s, out, rx)
            if (tr.release is not None and tr.landing is None
                    and (tr.finish() or tr.use_reported_landing())) or (
                    tr.landing is not None and s.smoothed is None and s.smoothing is None):
                self._landed(s, out, rx)
            elif tr.release is not None and s.smoothed is None and s.smoothing is None:
                self._smooth(s, None, out, rx)
        for s in self.sondes.values():
            if s.smoothing is not None:
                _wait(s.smoothing, idle)
        self._collect(out)
        return self._publish(out)

    def _last_rx(self, s: SondeState) -> float:
        rx = [self.ingest.peers[p].last_rx_s for p in s.peers if p in self.ingest.peers]
        rx = [r for r in rx if r is not None]
        return max(rx) if rx else 0.0

    # --- items --------------------------------------------------------------------------
    def _sonde(self, item: Item, out: list[Update]) -> SondeState:
        s = self.sondes.get(item.sonde)
        if s is None:
            track = Track(item.sonde, self.track_config, terminal_descent_ms=self._terminal,
                          ground_msl_m=self.ground_msl_m)
            s = self.sondes[item.sonde] = SondeState(item.sonde, item.kind, track)
            out.append(Update(UpdateKind.SONDE, item.sonde, item.rx_time_s, reason=item.kind))
            log.info("new sonde %s (%s on %r)", item.sonde, item.kind, item.peer)
        if item.peer not in s.peers:
            s.peers.append(item.peer)
        return s

    def _terminal(self, alt_msl_m: float) -> float:
        z = min(max(alt_msl_m, -500.0), 39000.0)
        return self.sonde.descent_rate_ms(float(self._atm.density_kgm3(z)))

    def _item(self, item: Item, out: list[Update]) -> None:
        s = self._sonde(item, out)
        obj = item.obj
        if isinstance(obj, Epoch):
            self._epoch(s, obj, item.rx_time_s, out)
        elif isinstance(obj, SondeStatus):
            self._status(s, obj, item.rx_time_s, out)
        elif isinstance(obj, SondeEvent):
            self._event(s, obj, item.rx_time_s, out)
        elif isinstance(obj, WindReport):
            s.wind_reports += 1
            out.append(Update(UpdateKind.WIND_REPORT, s.id, item.rx_time_s, obj=obj))

    def _epoch(self, s: SondeState, e: Epoch, rx: float, out: list[Update]) -> None:
        tr = s.track
        was_released = tr.release is not None
        if outside_masks(e):
            # a position its receiver rates invalid (u-blox fix-OK clear: tens to hundreds
            # of metres, docs/ubx.md): the track sees no fix, as in the receiver's NMEA
            s.fixes_outside_masks += 1
            void = tr.add(as_receiver_rates_it(e))
            out.append(Update(UpdateKind.REJECTED, s.id, rx, void.t_s, void.time_utc_s, epoch=e,
                              reason="outside_receiver_masks"))
            return
        d: Decision = tr.add(e)
        if not d.accepted:
            kind = UpdateKind.NO_FIX if d.reason == "no_fix" else UpdateKind.REJECTED
            out.append(Update(kind, s.id, rx, d.t_s, d.time_utc_s, epoch=e, reason=d.reason))
            return
        t = d.t_s
        assert t is not None
        s.log.append((t, e))
        enu = None
        if e.has_position and tr.reference is not None:
            ref = tr.reference
            h = e.alt_msl_m if e.alt_msl_m is not None else ref[2]
            x, y, z = geodetic2enu(e.lat_deg, e.lon_deg, h, ref)
            enu = (float(x), float(y), float(z))
        out.append(Update(UpdateKind.FIX, s.id, rx, t, d.time_utc_s, epoch=e, enu_m=enu))
        if not was_released:
            s.buffer.append((t, e))
            while s.buffer and s.buffer[0][0] < t - self.release_buffer_s:
                s.buffer.popleft()
            if d.released:
                self._start_filter(s, out, rx)
            elif self._overdue(tr.reported_release, t) and tr.use_reported_release():
                log.warning("sonde %s: release taken from its report (not seen in the data)",
                            s.id)
                self._start_filter(s, out, rx)
            return
        if tr.landing is not None and not d.landed:
            return  # on the ground: the drag law no longer holds
        if e.alt_msl_m is None and self._overdue(tr.reported_landing, t) \
                and tr.use_reported_landing():
            # 2-D fixes: the data cannot show the landing (its rules need altitudes)
            log.warning("sonde %s: landing taken from its report (not seen in the data)",
                        s.id)
            self._landed(s, out, rx)
            return
        if d.landed:
            self._landed(s, out, rx)
            return
        if s.waiting:
            s.waiting.append((t, e, rx, True))   # behind the release's backlog
            return
        self._filter_epoch(s, t, e, rx, out)

    def _overdue(self, report: Moment | None, t: float) -> bool:
        """A sonde's report (of its release or landing) the data have not confirmed within
        ``report_grace_s`` of it, at the track time ``t`` (s)."""
        return report is not None and t - report.t_s > self.report_grace_s

    def _start_filter(self, s: SondeState, out: list[Update], rx: float) -> None:
        tr = s.track
        rel = tr.release
        assert rel is not None
        s.filter = WindFilter(self.sonde, self.filter_config)
        first = next((e for t, e in s.buffer if t >= rel.t_s and e.has_position), None)
        first_alt = next((e.alt_msl_m for t, e in s.buffer
                          if t >= rel.t_s and e.alt_msl_m is not None), None)
        if first is not None:
            tr.set_release_position(first.lat_deg, first.lon_deg, first_alt)
        rel = tr.release
        out.append(Update(UpdateKind.RELEASE, s.id, rx, rel.t_s, rel.time_utc_s, moment=rel,
                          reason=rel.detected_by))
        log.info("sonde %s: release at t=%.2f (%s)", s.id, rel.t_s, rel.detected_by)
        # the leading epochs still in the aircraft are not free flight (free_flight)
        pending = free_flight([(t, e) for t, e in s.buffer if t >= rel.t_s])
        s.buffer.clear()
        if self.filter_slice is None:
            for t, e in pending:
                self._filter_epoch(s, t, e, rx, out)
        elif pending:
            # the last is the epoch that confirmed the release, received now: live
            last = len(pending) - 1
            s.waiting.extend((t, e, rx, i == last) for i, (t, e) in enumerate(pending))
            self._waiting[s.id] = s

    def _filter_epoch(self, s: SondeState, t: float, e: Epoch, rx: float,
                      out: list[Update]) -> None:
        flt = s.filter
        if flt is None:
            return
        rel = s.track.release
        if rel is not None and (rel.lat_deg is None or rel.alt_msl_m is None) \
                and (e.has_position or e.alt_msl_m is not None):
            # the release is placed at the descent's first position and first altitude
            s.track.set_release_position(
                rel.lat_deg if rel.lat_deg is not None else e.lat_deg,
                rel.lon_deg if rel.lat_deg is not None else e.lon_deg,
                rel.alt_msl_m if rel.alt_msl_m is not None else e.alt_msl_m)
        east = north = None
        if e.has_position:
            if s.filter_reference is None:
                s.filter_reference = (e.lat_deg, e.lon_deg,  # type: ignore[assignment]
                                      e.alt_msl_m if e.alt_msl_m is not None else 0.0)
            ref = s.filter_reference
            h = e.alt_msl_m if e.alt_msl_m is not None else ref[2]
            x, y, _ = geodetic2enu(e.lat_deg, e.lon_deg, h, ref)
            east, north = float(x), float(y)
        # the same inputs as ground.wind.batch.run_filter, so that a replay of the accepted
        # epochs through estimate_winds gives the same estimates
        est = flt.update(t, east, north, e.alt_msl_m, e.vel_e_ms, e.vel_n_ms, e.climb_ms,
                         None, e.vel_acc_ms)
        if est is not None:
            s.live.append(est)
            if s.live_bins is None:
                s.live_bins = LiveBins(self.bin_m)
            s.live_bins.add(est)
            out.append(Update(UpdateKind.ESTIMATE, s.id, rx, t, s.track.utc_of(t), epoch=e,
                              estimate=est))

    def _reexamine(self, s: SondeState, out: list[Update], rx: float) -> bool:
        """Post-flight: the release the whole track implies (``Track.reexamine``) replaces
        the live one when there was none, or when the live one was only inferred (a
        sustained descent, the sonde's report) and the fall began more than
        ``release_tolerance_s`` earlier; the wind filter is then run again over the stored
        epochs from it. A release the live rules saw at its onset (``data``), at the first
        fix or after a gap stands. True when it replaced it."""
        tr = s.track
        self._drain(s, out)
        if tr.release is not None and tr.release.detected_by not in _REVISABLE:
            return False          # it stands: the whole track is not read again for it
        found = tr.reexamine(s.log)
        # an exit seen in the ground velocity before an inferred release dates it
        late = tr.release if tr.release is not None else found
        exit_t = exit_before(s.log, late.t_s) if late is not None else None
        if exit_t is not None and (found is None or exit_t < found.t_s):
            found = tr.moment_at(exit_t, s.log, "post_flight")
        if found is None or (tr.release is not None
                             and found.t_s >= tr.release.t_s - self.release_tolerance_s):
            return False
        was = tr.release.detected_by if tr.release is not None else None
        tr.adopt_release(found, s.log)
        log.info("sonde %s: release re-examined post-flight at t=%.2f (live: %s)", s.id,
                 found.t_s, was)
        self.counters["releases_reexamined"] += 1
        s.filter = WindFilter(self.sonde, self.filter_config)
        s.filter_reference = None
        s.live = []
        s.live_bins = None
        s.buffer.clear()
        end = tr.landing.t_s if tr.landing is not None else math.inf
        silent: list[Update] = []   # the replayed estimates are not news to observers
        for t, e in free_flight([(t, e) for t, e in s.log if found.t_s <= t <= end]):
            self._filter_epoch(s, t, e, rx, silent)
        rel = tr.release
        out.append(Update(UpdateKind.RELEASE, s.id, rx, rel.t_s, rel.time_utc_s, moment=rel,
                          reason=rel.detected_by))
        return True

    def _landed(self, s: SondeState, out: list[Update], rx: float) -> None:
        self._reexamine(s, out, rx)
        land = s.track.landing
        assert land is not None
        out.append(Update(UpdateKind.LANDING, s.id, rx, land.t_s, land.time_utc_s, moment=land,
                          reason=land.detected_by))
        log.info("sonde %s: landed at t=%.2f (%s)", s.id, land.t_s, land.detected_by)
        s.live = [x for x in s.live if x.t_s <= land.t_s]
        s.live_bins = LiveBins(self.bin_m)
        for est in s.live:
            s.live_bins.add(est)
        self._smooth(s, land.t_s, out, rx)

    def _smooth(self, s: SondeState, until_t_s: float | None, out: list[Update],
                rx: float) -> None:
        self._drain(s, out)
        if s.filter is None:
            return
        hist = s.filter.history()
        if until_t_s is not None:
            hist = dataclasses.replace(
                hist, records=tuple(r for r in hist.records if r.t_s <= until_t_s))
        if not hist.records:
            s.smoothed = []
            s.smoothed_rows = []
            return
        if self.executor is None:
            self._adopt(s, post_flight(hist))
            out.append(Update(UpdateKind.SMOOTHED, s.id, rx, until_t_s,
                              estimates=tuple(s.smoothed)))  # type: ignore[arg-type]
            return
        s.smoothing = self.executor.submit(_smooth_job, hist, rx, until_t_s)

    def _adopt(self, s: SondeState, pf: PostFlight) -> None:
        """Take a post-flight result: the smoothed estimates and profile, the drag and noise
        it measured, and what the descent's start says (partial or not)."""
        s.smoothed = pf.estimates
        s.smoothed_rows = bin_profile(pf.estimates, self.bin_m)
        s.drag = pf.drag
        s.noise = {"sigma": pf.noise.sigma, "downweighted": pf.noise.downweighted,
                   "process_scale": pf.noise.process_scale}
        s.descent = descent_seen(s.track, pf)
        self.counters["smoothings"] += 1

    def _collect(self, out: list[Update]) -> None:
        """Adopt finished background smoothings (in sonde order: deterministic)."""
        for s in self.sondes.values():
            fut = s.smoothing
            if fut is None or not fut.done():
                continue
            s.smoothing = None
            pf, rx, until = fut.result()
            self._adopt(s, pf)
            out.append(Update(UpdateKind.SMOOTHED, s.id, rx, until, estimates=tuple(pf.estimates)))

    # --- housekeeping items --------------------------------------------------------------
    @staticmethod
    def _now_t(s: SondeState) -> float | None:
        """The sonde's current time on its track axis: that of its last accepted epoch."""
        return s.track.last_t_s

    def _status(self, s: SondeState, st: SondeStatus, rx: float, out: list[Update]) -> None:
        prev = s.last_status.state if s.last_status is not None else ""
        s.statuses += 1
        s.last_status = st
        t = self._now_t(s)
        if st.state == "descent" and prev != "descent":
            s.track.note_report("release", t, s.track.utc_of(t))
        elif st.state == "landed" and prev != "landed":
            s.track.note_report("landing", t, s.track.utc_of(t))
        out.append(Update(UpdateKind.STATUS, s.id, rx, t, s.track.utc_of(t), obj=st))

    def _event(self, s: SondeState, ev: SondeEvent, rx: float, out: list[Update]) -> None:
        s.event_counts[ev.kind] += 1
        t = self._now_t(s)
        utc = ev.time_utc_s
        if utc is not None and s.track.t_of_utc(utc) is not None:
            t = s.track.t_of_utc(utc)
        elif utc is None:
            utc = s.track.utc_of(t)
        if ev.kind in ("release", "landing"):
            s.track.note_report(ev.kind, t, utc)
        if len(s.events) < MAX_EVENTS:
            s.events.append({"kind": ev.kind, "text": ev.text, "time_utc_s": utc})
        out.append(Update(UpdateKind.EVENT, s.id, rx, t, utc, obj=ev))

    # --- products -------------------------------------------------------------------------
    def profile(self, sonde_id: str, bin_m: float | None = None) -> list[ProfileRow]:
        """The sonde's wind profile: smoothed once smoothed, else live (empty before
        release). In the station's own bins it is kept up to date, not recomputed."""
        s = self.sondes[sonde_id]
        if bin_m is not None and bin_m != self.bin_m:
            return bin_profile(s.estimates(), bin_m)
        if s.smoothed_rows is not None:
            return s.smoothed_rows
        return s.live_bins.rows() if s.live_bins is not None else []

    def profile_bins(self, sonde_id: str) -> int:
        """How many bins the sonde's profile has (cheap: no rows are built)."""
        s = self.sondes[sonde_id]
        if s.smoothed_rows is not None:
            return len(s.smoothed_rows)
        return len(s.live_bins) if s.live_bins is not None else 0

    def primary_sonde(self) -> str | None:
        """The sonde a single-profile product describes: the first one released, else the
        one with the most fixes (None without sondes)."""
        released = [s for s in self.sondes.values() if s.track.release is not None]
        if released:
            return min(released, key=lambda s: s.track.release.t_s).id  # type: ignore[union-attr]
        if not self.sondes:
            return None
        return max(self.sondes.values(), key=lambda s: s.track.counters["fixes"]).id


def _wait(fut: Future, idle: Callable[[], None] | None) -> None:
    """Until ``fut`` is done (its exception raised), ``idle()`` every :data:`IDLE_S`."""
    if idle is None:
        fut.result()
        return
    while True:
        try:
            fut.result(timeout=IDLE_S)
            return
        except TimeoutError:
            idle()


def _smooth_job(hist: FilterHistory, rx: float, until: float | None
                ) -> tuple[PostFlight, float, float | None]:
    return post_flight(hist), rx, until


#: Live releases the post-flight re-examination may move earlier (inferred, not seen).
_REVISABLE = ("sustained_descent", "reported")
#: How a release found at the start of the data says the descent began unseen.
_UNSEEN_START = ("descending_at_first_fix", "descending_after_gap")


def descent_seen(track: Track, pf: PostFlight) -> dict[str, Any]:
    """``{"partial", "seen_from_alt_msl_m", "reason"}``: a descent is *partial* when the
    data began mid-descent - its release was found at the first fix or after a gap, or
    post-flight without level flight before - and the first fixes show no release
    transient (the sonde already drifting with the wind, :mod:`ground.wind.dragfit`)."""
    rel = track.release
    top = pf.estimates[0].alt_msl_m if pf.estimates else None
    span = track.post_flight_span
    unseen = rel is not None and (rel.detected_by in _UNSEEN_START or (
        rel.detected_by == "post_flight" and span is not None and not span.level_before))
    # ... and the sonde already drifts with the wind at the first estimate (no transient)
    first = pf.estimates[0] if pf.estimates else None
    steady = first is not None and math.hypot(
        first.vel_e_ms - first.wind_e_ms, first.vel_n_ms - first.wind_n_ms) \
        < DragFitConfig().min_transient_ms
    partial = bool(unseen and steady)
    reason = ""
    if partial:
        reason = (f"the data begin mid-descent ({rel.detected_by}, no release transient): "  # type: ignore[union-attr]
                  "the profile covers what was seen")
    return {"partial": partial, "seen_from_alt_msl_m": top, "reason": reason}


def finite_or_none(x: float | None, ndigits: int) -> float | None:
    """``round(x, ndigits)``, None for None or a non-finite number (JSON has no NaN)."""
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), ndigits)
