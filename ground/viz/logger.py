"""The Rerun logger: a ground-station observer that turns station and prediction updates into
a Rerun recording (entity tree and timelines: :mod:`ground.viz.style`).

Cost. Per-fix and per-estimate data (time series, the position, velocity and wind arrows)
are buffered and sent as columns (``RecordingStream.send_columns``): one call per entity per
flush instead of one ``log`` per row (each costs 100-200 us). A flush happens when
``flush_interval_s`` wall seconds passed since the last one (live: the view lags the data by
at most that much while data flow), when ``max_rows`` rows are waiting (replays), at a
release, landing or smoothing, and at :meth:`RerunLogger.close`. What is redrawn whole - the
open track segment, the wind arrows along the track, the prediction cloud - is redrawn at
every flush and every ``redraw_data_s`` of flight; the profile charts at most every
``chart_interval_s`` of wall time unless that much flight passed. ENU coordinates are
computed per flush for the whole batch (pymap3d, vectorised). Scrubbing stays exact to the
fix: the columns carry every row's own time.

Time. Every temporal row is on ``time_utc`` as well as ``fix`` and ``rx_time``: a row whose
update has no UTC of its own (a status, a sonde heard, the smoothing) takes the latest UTC
seen, and the few before any UTC (a sonde heard before its first fix) wait for the first
one. Static data only where nothing ever changes (series names and colours, the world
frame's axes, a reference profile). Besides the wall-clock flushes, the recording is
redrawn at least every ``redraw_data_s`` of flight time (15 s) - the predictions, profile
charts and wind arrows - so scrubbing a file (a review, or a live run at ``--speed max``)
replays the flight as it happened.

Layout. The logger keeps what the blueprint must fit (:class:`ground.viz.blueprint.ViewPlan`:
the map's zoom, the 3-D eye, the charts' extents, the sondes) and sends a new blueprint when
it changes, at most every ``blueprint_every_s`` wall seconds with a live viewer (None: only
at :meth:`RerunLogger.close`, for files), and always at close: a file opens on the whole
flight.

Frames. ``world`` is ENU metres about the world origin: the first position fix heard (any
sonde), with z = 0 at the ground elevation when the station knows it, else at mean sea
level, so z is the height above that level (minus the Earth's curvature drop, 8 m at 10 km).
Every sonde and every prediction share it. ``map`` is WGS84.

The logger reads the station (profiles, smoothed estimates, decoder counters) and never
changes it; it is called from the station's thread only. Row buffers and per-sonde state:
:mod:`ground.viz.buffers`; what is redrawn whole: :mod:`ground.viz.drawing` (predictions,
CARP, the map's scale and key, the 3-D axes), :mod:`ground.viz.profiles` (profile charts,
hodograph), :mod:`ground.viz.tracks` (track segments, wind arrows); the layout's plan:
:mod:`ground.viz.planning`.
"""

from __future__ import annotations

import bisect
import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pymap3d
import rerun as rr

from ground.station import Station, Update
from ground.viz import blueprint, style
from ground.viz.buffers import Ctx, Rows, SondeView, index_groups
from ground.viz.drawing import Drawing
from ground.viz.framing import GeoBox
from ground.viz.planning import LABELLED_SERIES, Planning
from ground.viz.profiles import Profiles
from ground.viz.style import TL_FIX, TL_RX, TL_UTC
from ground.viz.tracks import Tracks

log = logging.getLogger(__name__)

#: A gap between fixes longer than this (s of data time) is an event (the tracker's own
#: gap threshold, docs/ground.md).
GAP_EVENT_S = 3.0
#: Event kinds a sonde reports that are warnings.
WARN_EVENTS = frozenset({"fix_lost", "reset", "overflow", "low_battery"})
VELOCITY_COLOR = (200, 200, 200)
#: Flight time (s of data) between redraws of what is drawn whole, at the latest.
REDRAW_DATA_S = 15.0
class RerunLogger(Drawing, Profiles, Planning, Tracks):
    """Station (and predictor) observer writing a Rerun recording (module docstring).

    ``rec`` a recording stream whose sinks are set (:func:`ground.viz.sinks.open_recording`);
    ``station`` the station observed (read for profiles and counters). ``flush_interval_s``:
    wall seconds between flushes (None: flush by ``max_rows`` only, for replays);
    ``chart_interval_s``: wall seconds between redraws of the profile charts (default five
    flush intervals; every flush for replays); ``redraw_data_s``: flight seconds between
    redraws at the latest; ``blueprint_every_s``: wall seconds between blueprints sent while
    it records (None: at close only); ``wall_clock``: a monotonic clock (injected for tests).
    :attr:`counters` counts updates, predictions, flushes, rows sent as columns, single
    ``log`` calls and blueprints sent.
    """

    def __init__(self, rec: rr.RecordingStream, station: Station, *,
                 flush_interval_s: float | None = 0.1, max_rows: int = 2048,
                 chart_interval_s: float | None = None, redraw_data_s: float = REDRAW_DATA_S,
                 blueprint_every_s: float | None = None,
                 wall_clock: Callable[[], float] = time.monotonic) -> None:
        self.rec = rec
        self.station = station
        self.flush_interval_s = flush_interval_s
        if chart_interval_s is None:
            chart_interval_s = 0.0 if flush_interval_s is None else 5.0 * flush_interval_s
        self.chart_interval_s = float(chart_interval_s)
        self.max_rows = max(1, int(max_rows))
        self.wall = wall_clock
        self.ground_msl_m = station.ground_msl_m
        self.sondes: dict[str, SondeView] = {}
        self.origin: tuple[float, float, float] | None = None
        self.seq = -1
        self.rx0: float | None = None
        self.rx = 0.0
        self._rows: dict[str, Rows] = {}
        #: per series entity of a ``labelled`` view, the largest value of each of its columns
        self.series_max: dict[str, tuple[float, ...]] = {}
        self._pending = 0
        self._last_flush = self.wall()
        self._axes_extent: tuple[float, float, float] | None = None
        self._unsub: list[Callable[[], None]] = []
        self.counters = {"updates": 0, "predictions": 0, "flushes": 0, "rows": 0,
                         "log_calls": 0, "blueprints": 0, "redraws": 0}
        self._closed = False
        self.redraw_data_s = float(redraw_data_s)
        self.blueprint_every_s = blueprint_every_s
        self.bin_m = float(getattr(station, "bin_m", 50.0))
        from ground.predict.sonde import PredictConfig

        self.max_sigma_ms = PredictConfig.max_sigma_ms
        self.last_utc: float | None = None
        self._deferred: list[tuple[str, tuple[Any, ...], Ctx]] = []
        self._redraw_utc: float | None = None
        self.geo_box: GeoBox | None = None
        self.world_lo: np.ndarray | None = None
        self.world_hi: np.ndarray | None = None
        # the same without the tracks (tracks._reframe adds the tracks' drawn points)
        self.geo_other: GeoBox | None = None
        self.world_other_lo: np.ndarray | None = None
        self.world_other_hi: np.ndarray | None = None
        self.key_state: tuple = ()
        self.axes_hi: np.ndarray | None = None
        self.color_top_m = style.COLOR_TOP_M
        self.chart_keys: dict[str, tuple[int, ...]] = {}
        self.drawn: dict[str, tuple[bytes, tuple]] = {}
        self.carp_given = False
        self.payload_given = False
        self._frame_state: tuple | None = None
        self.scale_m: float | None = None
        self._plan_sent: blueprint.ViewPlan | None = None
        self._blueprints = blueprint.BlueprintSender(rec)
        self._plan_wall = -math.inf
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    # --- wiring ---------------------------------------------------------------------------
    def attach(self, predictor: Any = None) -> Callable[[], None]:
        """Subscribe to the station (and to a :class:`ground.predict.LivePredictor`'s
        updates if given); returns a function that unsubscribes both."""
        self._unsub.append(self.station.subscribe(self.observe))
        if predictor is not None:
            self._unsub.append(predictor.subscribe(self.observe_prediction))
            cfg = getattr(predictor, "cfg", None)
            if cfg is not None:
                self.max_sigma_ms = float(cfg.max_sigma_ms)
            self.carp_given = getattr(predictor, "carp_plan", None) is not None
            self.payload_given = getattr(predictor, "payload_plan", None) is not None
            prior = getattr(predictor, "prior", None)
            if prior is not None:
                self.log_reference_profile(prior.alt_msl_m, prior.wind_e_ms, prior.wind_n_ms,
                                           "prior", style.PRIOR_COLOR)

        def detach() -> None:
            while self._unsub:
                self._unsub.pop()()

        return detach

    # --- time context and primitives ------------------------------------------------------
    def _ctx(self, rx_time_s: float | None, utc: float | None) -> Ctx:
        """Where a row goes: its own UTC if it has one, else the latest seen (module
        docstring)."""
        if rx_time_s is not None:
            if self.rx0 is None:
                self.rx0 = rx_time_s
            self.rx = rx_time_s - self.rx0
        if utc is not None and math.isfinite(utc):
            first = self.last_utc is None
            if first or utc > self.last_utc:  # type: ignore[operator]
                self.last_utc = utc
            if first and self._deferred:
                self._log_deferred(utc)
        else:
            utc = self.last_utc
        return Ctx(utc, max(self.seq, 0), self.rx)

    def _log(self, ctx: Ctx | None, path: str, *entities: Any, static: bool = False) -> None:
        """One ``log`` at ``ctx`` (or static); a temporal row without a UTC waits for the
        first one (module docstring)."""
        r = self.rec
        if not static:
            if ctx is None:
                ctx = self._ctx(None, None)
            if ctx.utc is None:
                self._deferred.append((path, entities, ctx))
                return
            r.set_time(TL_FIX, sequence=ctx.seq)
            r.set_time(TL_RX, duration=ctx.rx)
            r.set_time(TL_UTC, timestamp=ctx.utc)
        r.log(path, *entities, static=static)
        self.counters["log_calls"] += 1

    def _log_without_utc(self) -> None:
        """What still waits for a UTC when the data ended without one (a receiver that never
        gave a date): on ``fix`` and ``rx_time`` only, the timeline such a recording opens
        on."""
        pending, self._deferred = self._deferred, []
        r = self.rec
        for path, entities, ctx in pending:
            r.set_time(TL_FIX, sequence=ctx.seq)
            r.set_time(TL_RX, duration=ctx.rx)
            r.disable_timeline(TL_UTC)
            if path == style.EVENTS:
                text, level = entities
                entities = (rr.TextLog(text, level=level),)
            r.log(path, *entities)
            self.counters["log_calls"] += 1

    def _log_deferred(self, utc: float) -> None:
        pending, self._deferred = self._deferred, []
        for path, entities, ctx in pending:
            at = Ctx(utc, ctx.seq, ctx.rx)
            if path == style.EVENTS:
                self.event(at, *entities)
            else:
                self._log(at, path, *entities)

    def _ctx_at(self, s: SondeView, t_s: float | None, utc: float | None) -> Ctx:
        """The timelines of a time on the sonde's track axis: its UTC (else the latest), the
        fix index and receive time of the last fix at or before it."""
        i = bisect.bisect_right(s.fix_t, t_s) - 1 if t_s is not None and s.fix_t else -1
        seq, rx = (s.fix_seq[i], s.fix_rx[i]) if i >= 0 else (max(self.seq, 0), self.rx)
        if utc is None:
            utc = self.last_utc
        return Ctx(utc, seq, rx)

    def _columns(self, path: str, ctxs: list[Ctx], build: Callable[[np.ndarray], Any]) -> None:
        """Send rows as columns: ``build(mask)`` gives the component columns of the masked
        rows."""
        for sel, idx in index_groups(ctxs):
            self.rec.send_columns(path, indexes=idx, columns=build(sel))
        self.counters["rows"] += len(ctxs)

    def _row(self, path: str, ctx: Ctx, vals: Any, width: int = 1) -> None:
        rows = self._rows.get(path)
        if rows is None:
            rows = self._rows[path] = Rows(width)
        rows.add(ctx, vals)
        self._pending += 1
        if path.startswith(LABELLED_SERIES):
            self._note_max(path, vals if isinstance(vals, tuple) else (vals,))

    def _note_max(self, path: str, vals: tuple[Any, ...]) -> None:
        """Keep the largest value of each column of a series entity (:attr:`series_max`)."""
        top = self.series_max.get(path) or (-math.inf,) * len(vals)
        self.series_max[path] = tuple(max(float(v), t) if v is not None and v == v else t
                                      for v, t in zip(vals, top, strict=True))

    def event(self, ctx: Ctx | None, text: str, level: str = "INFO") -> None:
        """A line in the events log, at ``ctx`` (None: the latest time), its UTC time of day
        first (the view's time column is too narrow for a whole timestamp)."""
        if ctx is None:
            ctx = self._ctx(None, None)
        if ctx.utc is None:
            self._deferred.append((style.EVENTS, (text, level), ctx))
            return
        text = f"{time.strftime('%H:%M:%S', time.gmtime(ctx.utc))}  {text}"
        self._log(ctx, style.EVENTS, rr.TextLog(text, level=level))

    # --- frames and sondes ----------------------------------------------------------------
    def _set_origin(self, lat: float, lon: float, ctx: Ctx | None) -> None:
        h0 = self.ground_msl_m if self.ground_msl_m is not None else 0.0
        self.origin = (lat, lon, h0)
        ref = "the ground" if self.ground_msl_m is not None else "mean sea level"
        self.event(ctx, f"world frame: ENU metres about {lat:.6f}, {lon:.6f}; z = 0 at {ref} "
                         f"({h0:.0f} m MSL); x east, y north, z up")

    def enu(self, lat: Any, lon: Any, alt: Any) -> np.ndarray:
        """(N, 3) world ENU (m) of geodetic points (deg, deg, m MSL)."""
        assert self.origin is not None
        lat0, lon0, h0 = self.origin
        e, n, u = pymap3d.geodetic2enu(np.asarray(lat, dtype=float),
                                       np.asarray(lon, dtype=float),
                                       np.asarray(alt, dtype=float), lat0, lon0, h0)
        return np.column_stack([np.atleast_1d(e), np.atleast_1d(n), np.atleast_1d(u)])

    def _sonde(self, sid: str) -> SondeView:
        s = self.sondes.get(sid)
        if s is None:
            paths = {"altitude": style.series("altitude", sid),
                     "descent_rate": style.series("descent_rate", sid),
                     "speed": style.series("wind_speed", sid, "live"),
                     "from": style.series("wind_from", sid, "live"),
                     "gap": style.series("link", sid, "gap"),
                     "link": style.series("link", sid),
                     "impact": style.series("impact", sid)}
            s = self.sondes[sid] = SondeView(sid, paths)
            self._declare(s)
        return s

    def _declare(self, s: SondeView) -> None:
        """Static names and colours of the sonde's series and markers."""
        lv, sg, sm = style.LIVE_COLOR, style.SIGMA_COLOR, style.SMOOTHED_COLOR
        p = s.paths
        decl = {
            p["altitude"]: (["altitude"], [lv]),
            p["descent_rate"]: (["descent rate (filter)"], [lv]),
            p["speed"]: (["live", "+1 sigma", "-1 sigma"], [lv, sg, sg]),
            style.series("wind_speed", s.id, "smoothed"): (["smoothed"], [sm]),
            p["from"]: (["live", "+1 sigma", "-1 sigma"], [lv, sg, sg]),
            style.series("wind_from", s.id, "smoothed"): (["smoothed"], [sm]),
            p["link"]: (["fixes", "rejected fixes", "damaged frames", "no-fix epochs"],
                        [(60, 200, 60), (230, 60, 60), (200, 120, 40), (150, 150, 150)]),
            p["gap"]: (["gap between fixes (s)"], [(230, 200, 40)]),
            p["impact"]: (["CEP90 (m)", "time to impact (s)"],
                          [style.PREDICTED_COLOR, (150, 150, 220)]),
        }
        for path, (names, colors) in decl.items():
            self._log(None, path, rr.SeriesLines(names=[f"{s.id}: {n}" for n in names],
                                                 colors=style.rgb(*colors)), static=True)
        white = style.rgb(style.SONDE_COLOR)
        # the sonde's own colour, not the height's: its label stays readable near the ground
        self._log(None, style.world(s.id, "position"),
                  rr.Points3D.from_fields(radii=rr.Radius.ui_points(5.0), colors=white,
                                          labels=[f"sonde {s.id}"], show_labels=True),
                  static=True)
        self._log(None, style.geo(s.id, "position"),
                  rr.GeoPoints.from_fields(radii=rr.Radius.ui_points(6.0), colors=white),
                  static=True)
        self._log(None, style.world(s.id, "velocity"),
                  rr.Arrows3D.from_fields(colors=style.rgb(VELOCITY_COLOR),
                                          radii=rr.Radius.ui_points(1.0)), static=True)
        self._log(None, style.world(s.id, "wind"),
                  rr.Arrows3D.from_fields(colors=style.rgb(style.LIVE_COLOR),
                                          radii=rr.Radius.ui_points(2.0)), static=True)

    # --- station updates ------------------------------------------------------------------
    def observe(self, u: Update) -> None:
        """The station observer: every :class:`ground.station.Update`."""
        self.counters["updates"] += 1
        k = u.kind
        urgent = False
        if k == "fix":
            self._fix(u)
        elif k == "estimate":
            self._estimate(u)
        elif k == "rejected":
            self._rejected(u)
        elif k == "no_fix":
            self._no_fix(u)
        elif k in ("release", "landing"):
            self.flush()
            self._moment(u)
            urgent = True
        elif k == "smoothed":
            self.flush()
            self._smoothed(u)
            urgent = True
        elif k == "sonde":
            self._sonde(u.sonde)
            self.event(self._ctx(u.rx_time_s, u.time_utc_s),
                       f"sonde {u.sonde} heard ({u.reason})")
        elif k == "status":
            self._status(u)
        elif k == "event":
            self._sonde_event(u)
        self._maybe_flush(urgent)

    def _maybe_flush(self, urgent: bool = False) -> None:
        due = self.flush_interval_s is not None and self._pending > 0 \
            and self.wall() - self._last_flush >= self.flush_interval_s
        if urgent or due or self._pending >= self.max_rows:
            self.flush()
        elif self._data_due():
            self._redraw(True)

    def _data_due(self) -> bool:
        """``redraw_data_s`` of flight time passed since the last redraw."""
        if self.last_utc is None:
            return False
        return self._redraw_utc is None or \
            self.last_utc - self._redraw_utc >= self.redraw_data_s

    def _fix(self, u: Update) -> None:
        e = u.epoch
        if e is None:
            return
        s = self._sonde(u.sonde)
        self.seq += 1
        s.fixes += 1
        ctx = self._ctx(u.rx_time_s, u.time_utc_s)
        if s.in_fix_loss:
            s.in_fix_loss = False
            self.event(ctx, f"sonde {u.sonde}: fix regained")
        if s.last_t is not None and u.t_s is not None:
            dt = u.t_s - s.last_t
            self._row(s.paths["gap"], ctx, dt)
            if dt > GAP_EVENT_S:
                self.event(ctx, f"sonde {u.sonde}: {dt:.1f} s gap in the fixes", "WARN")
        if u.t_s is not None:
            s.last_t = u.t_s
            if not s.fix_t or u.t_s >= s.fix_t[-1]:
                s.fix_t.append(u.t_s)
                s.fix_seq.append(ctx.seq)
                s.fix_rx.append(ctx.rx)
        alt = e.alt_msl_m
        if alt is not None:
            s.last_alt = alt
            self._row(s.paths["altitude"], ctx, alt)
        if not e.has_position:
            return
        if self.origin is None:
            self._set_origin(e.lat_deg, e.lon_deg, ctx)  # type: ignore[arg-type]
            if alt is not None:
                self.color_top_m = style.color_top_m(alt - self.origin[2])  # type: ignore
        ve, vn = e.vel_e_ms, e.vel_n_ms
        vel = None if ve is None or vn is None else (ve, vn, e.climb_ms or 0.0)
        a = alt if alt is not None else (s.last_alt if s.last_alt is not None
                                         else self.origin[2])  # type: ignore[index]
        s.pending.append((e.lat_deg, e.lon_deg, a, ctx, vel))  # type: ignore[arg-type]
        self._pending += 1

    def _no_fix(self, u: Update) -> None:
        s = self._sonde(u.sonde)
        s.no_fix += 1
        if not s.in_fix_loss and s.fixes:
            s.in_fix_loss = True
            self.event(self._ctx(u.rx_time_s, u.time_utc_s),
                       f"sonde {u.sonde}: fix lost (the receiver reports no fix)", "WARN")

    def _rejected(self, u: Update) -> None:
        s = self._sonde(u.sonde)
        s.rejected += 1
        if u.reason not in s.reject_reasons:
            s.reject_reasons.add(u.reason)
            self.event(self._ctx(u.rx_time_s, u.time_utc_s),
                       f"sonde {u.sonde}: fix rejected ({u.reason}; further ones are counted "
                       "in link health)", "WARN")

    def _estimate(self, u: Update) -> None:
        est = u.estimate
        if est is None:
            return
        s = self._sonde(u.sonde)
        ctx = self._ctx(u.rx_time_s, u.time_utc_s)
        # 1-sigma of the speed: the RMS of the component sigmas (the products' sigma_ms);
        # of the direction: the angle that sigma subtends at the wind vector's tip
        sig = math.hypot(est.sigma_e_ms, est.sigma_n_ms) / math.sqrt(2.0)
        spd = est.wind_speed_ms
        frm = est.wind_from_deg
        sig_deg = math.degrees(math.atan2(sig, spd)) if spd > 0 else 180.0
        self._row(s.paths["speed"], ctx, (spd, spd + sig, max(spd - sig, 0.0)), 3)
        self._row(s.paths["from"], ctx, (frm, frm + sig_deg, frm - sig_deg), 3)
        self._row(s.paths["descent_rate"], ctx, -est.climb_ms)
        s.est_ctx = ctx
        e = u.epoch
        if e is not None and e.has_position:
            s.pending_winds.append((e.lat_deg, e.lon_deg, est.alt_msl_m,  # type: ignore[arg-type]
                                    est.wind_e_ms, est.wind_n_ms, ctx))
            self._pending += 1
            base = self.origin[2] if self.origin is not None else 0.0
            band = math.floor((est.alt_msl_m - base) / style.BAND_M)
            if band not in s.band_arrows:           # the first estimate in a new 100 m band
                s.band_arrows[band] = (e.lat_deg, e.lon_deg, est.alt_msl_m,  # type: ignore
                                       est.wind_e_ms, est.wind_n_ms)
                s.bands_dirty = True
        s.charts_dirty = True

    def _moment(self, u: Update) -> None:
        m = u.moment
        s = self._sonde(u.sonde)
        ctx = self._ctx(u.rx_time_s, u.time_utc_s)
        if m is None:
            return
        if u.kind == "landing":
            s.landing_ctx = ctx
        where = ""
        if m.lat_deg is not None and m.lon_deg is not None:
            if self.origin is None:
                self._set_origin(m.lat_deg, m.lon_deg, ctx)
            alt = m.alt_msl_m if m.alt_msl_m is not None else (s.last_alt or 0.0)
            color = style.rgb(style.RELEASE_COLOR if u.kind == "release"
                              else style.LANDING_COLOR)
            xyz = self.enu(m.lat_deg, m.lon_deg, alt)
            # the landing unlabelled (green, as the map key says): the sonde's own label is
            # there, and the two were printed over each other
            rel = u.kind == "release"
            self._log(ctx, style.world(s.id, u.kind),
                      rr.Points3D(xyz, radii=rr.Radius.ui_points(6.0), colors=color,
                                  labels=[u.kind] if rel else None, show_labels=rel))
            # the landing larger than the predictions' dot and halo: a green ring around them
            self._log(ctx, style.geo(s.id, u.kind),
                      rr.GeoPoints(lat_lon=[[m.lat_deg, m.lon_deg]],
                                   radii=rr.Radius.ui_points(7.0 if u.kind == "release"
                                                             else 11.0), colors=color))
            self._grow_world(xyz)
            self._grow_geo(m.lat_deg, m.lon_deg)
            where = f" at {m.lat_deg:.5f}, {m.lon_deg:.5f}"
            if m.alt_msl_m is not None:
                where += f", {m.alt_msl_m:.0f} m MSL"
        if u.kind == "release" and m.time_utc_s is not None and self.origin is not None:
            # at the latest time logged: the segments were drawn at their last points',
            # which may be later than the release itself
            self._set_run_in(s, m.time_utc_s, self._ctx(None, None))
        self.event(ctx, f"sonde {s.id}: {u.kind}{where} (detected by {m.detected_by})")

    def _smoothed(self, u: Update) -> None:
        """The post-flight smoothed estimates: time series beside the live ones, and the
        smoothed profile beside the live one."""
        sid = u.sonde
        s = self._sonde(sid)
        ests = u.estimates
        now = self._ctx(u.rx_time_s, u.time_utc_s)
        # drawn at the landing, where the flight ends on every timeline
        ctx = s.landing_ctx if s.landing_ctx is not None else now
        st = self.station.sondes.get(sid)
        if ests and st is not None:
            sp, fr = Rows(1), Rows(1)
            for x in ests:
                c = self._ctx_at(s, x.t_s, st.track.utc_of(x.t_s))
                sp.add(c, x.wind_speed_ms)
                fr.add(c, x.wind_from_deg)
            self.counters["rows"] += sp.send(self.rec, style.series("wind_speed", sid,
                                                                     "smoothed"))
            self.counters["rows"] += fr.send(self.rec, style.series("wind_from", sid,
                                                                     "smoothed"))
        rows = st.smoothed_rows if st is not None else None
        if rows:
            self._profile_charts(s, rows, "smoothed", style.SMOOTHED_COLOR, ctx)
        self._live_profile(s)
        self.event(ctx, f"sonde {sid}: smoothed profile ready ({len(ests)} estimates, "
                        f"{len(rows or [])} bins)")

    def _status(self, u: Update) -> None:
        s = self._sonde(u.sonde)
        state = getattr(u.obj, "state", "")
        if state and state != s.last_state:
            s.last_state = state
            self.event(self._ctx(u.rx_time_s, u.time_utc_s),
                       f"sonde {u.sonde} reports state {state}")

    def _sonde_event(self, u: Update) -> None:
        kind = getattr(u.obj, "kind", "other")
        text = getattr(u.obj, "text", "")
        self.event(self._ctx(u.rx_time_s, u.time_utc_s), f"sonde {u.sonde} event {kind}: {text}",
                   "WARN" if kind in WARN_EVENTS else "INFO")

    # --- flushing -----------------------------------------------------------------------------
    def flush(self) -> None:
        """Send everything buffered; redraw what changed."""
        data_due = self._data_due()
        for s in self.sondes.values():
            self._flush_track(s)
            self._flush_winds(s)
        for path, rows in self._rows.items():
            self.counters["rows"] += rows.send(self.rec, path)
        for s in self.sondes.values():
            self._flush_link(s)
        self._redraw(data_due)
        now = self.wall()
        self._pending = 0
        self._last_flush = now
        self.counters["flushes"] += 1
        if self.blueprint_every_s is not None \
                and now - self._plan_wall >= self.blueprint_every_s:
            self.send_blueprint(force=False)

    def _redraw(self, data_due: bool) -> None:
        """Redraw what is drawn whole and changed: the wind arrows, the predictions, the
        profile charts (at most every ``chart_interval_s`` of wall time, unless
        ``data_due``: ``redraw_data_s`` of flight passed), the frames."""
        now = self.wall()
        for s in self.sondes.values():
            if s.bands_dirty:
                self._flush_band_arrows(s)
            if s.charts_dirty and (data_due or now - s.chart_wall >= self.chart_interval_s):
                s.chart_wall = now
                self._live_profile(s)
            if s.predictions_dirty:
                self._flush_predictions(s)
        self._flush_frames()
        self._redraw_utc = self.last_utc
        self.counters["redraws"] += 1

    def _flush_link(self, s: SondeView) -> None:
        ctx = s.pos_ctx or s.est_ctx
        if ctx is None:
            return
        damaged = self.station.ingest.rejected_frames_of(s.id)
        rows = Rows(4)
        counts = (s.fixes, s.rejected, damaged, s.no_fix)
        rows.add(ctx, counts)
        self._note_max(s.paths["link"], counts)
        self.counters["rows"] += rows.send(self.rec, s.paths["link"])

    def close(self) -> None:
        """Flush what is left, redraw stale charts, unsubscribe (idempotent). The recording's
        sinks are closed by their owner (:class:`ground.viz.sinks.LiveView`)."""
        if self._closed:
            return
        self._closed = True
        self.flush()
        for s in self.sondes.values():
            if s.charts_dirty:
                self._live_profile(s)
        self._flush_frames()
        self._log_without_utc()
        self.send_blueprint(force=True)
        while self._unsub:
            self._unsub.pop()()
