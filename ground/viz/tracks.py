"""The sonde's track, its wind arrows and the wind along it (a mixin of
:class:`ground.viz.logger.RerunLogger`): the pending fixes appended to track segments (one per
100 m altitude band, at most SEGMENT_MAX_POINTS points, each logged at its last point's
time) with the positions and velocities sent as columns; the wind arrows as columns; one
arrow of the wind every few hundred metres along the track.
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from ground.viz import style
from ground.viz.buffers import Ctx, SondeView


class Tracks:
    """Track segments and wind arrows (module docstring); state owned by the logger."""

    origin: tuple[float, float, float] | None
    color_top_m: float

    def _flush_track(self, s: SondeView) -> None:
        """Append the pending fixes to the track segments; send positions and velocities."""
        if not s.pending:
            return
        pend, s.pending = s.pending, []
        lat = np.array([p[0] for p in pend])
        lon = np.array([p[1] for p in pend])
        alt = np.array([p[2] for p in pend])
        ctxs = [p[3] for p in pend]
        utc_l = [math.nan if c.utc is None else c.utc for c in ctxs]
        xyz = self.enu(lat, lon, alt)
        base = self.origin[2]  # type: ignore[index]
        bands = np.floor((alt - base) / style.BAND_M).astype(int)
        xyz_l, ll_l = xyz.tolist(), np.column_stack([lat, lon]).tolist()
        # runs of fixes in one altitude band, each cut into segments of at most
        # SEGMENT_MAX_POINTS points
        starts = np.r_[0, np.flatnonzero(np.diff(bands)) + 1, len(pend)]
        for a, b in zip(starts[:-1].tolist(), starts[1:].tolist(), strict=True):
            band = int(bands[a])
            while a < b:
                if s.seg_band is None or band != s.seg_band \
                        or len(s.seg_xyz) >= style.SEGMENT_MAX_POINTS:
                    if s.seg_band is not None:
                        self._log_segment(s)             # the old one, complete
                    s.seg_index += 1
                    s.seg_band = band
                    s.seg_xyz, s.seg_ll = s.seg_xyz[-1:], s.seg_ll[-1:]  # joined to the last
                    s.seg_utc = s.seg_utc[-1:]
                k = min(b - a, style.SEGMENT_MAX_POINTS - len(s.seg_xyz))
                s.seg_xyz += xyz_l[a:a + k]
                s.seg_ll += ll_l[a:a + k]
                s.seg_utc += utc_l[a:a + k]
                s.seg_ctx = ctxs[a + k - 1]          # a segment appears with its last point
                a += k
        s.pos_ctx = ctxs[-1]
        self._log_segment(s)
        ll = np.column_stack([lat, lon])
        self._grow_world(xyz, track=True)
        self._grow_geo(lat, lon, track=True)
        self._columns(style.world(s.id, "position"), ctxs,
                      lambda m: rr.Points3D.columns(positions=xyz[m]))
        self._columns(style.geo(s.id, "position"), ctxs,
                      lambda m: rr.GeoPoints.columns(positions=ll[m]))
        has_vel = [i for i, p in enumerate(pend) if p[4] is not None]
        if has_vel:
            vel = np.array([pend[i][4] for i in has_vel]) * style.ARROW_S
            org = xyz[has_vel]
            self._columns(style.world(s.id, "velocity"), [ctxs[i] for i in has_vel],
                          lambda m: rr.Arrows3D.columns(origins=org[m], vectors=vel[m]))

    def _log_segment(self, s: SondeView) -> None:
        if not s.seg_xyz or s.seg_ctx is None:
            return
        # the open segment's own lists: they grow in place and are replaced, not cleared,
        # when the next segment starts
        s.segments[s.seg_index] = (s.seg_utc, s.seg_ll, s.seg_xyz)
        s.hidden[s.seg_index] = self._draw_segment(s, s.seg_index, s.seg_ctx)

    def _draw_segment(self, s: SondeView, index: int, ctx: Ctx) -> int:
        """Log segment ``index`` at ``ctx`` without its points before the run-in (cleared
        when that is all of it); returns how many of its first points it hides."""
        utc, ll, xyz = s.segments[index]
        hide = _hidden_points(utc, s.run_in_utc)
        name = f"s{index:05d}"
        if hide >= len(xyz):
            for path in (style.world(s.id, f"track/{name}"), style.geo(s.id, f"track/{name}")):
                self._log(ctx, path, rr.Clear(recursive=False))
            return hide
        base = self.origin[2]  # type: ignore[index]
        pts = np.asarray(xyz)
        color = style.altitude_colors(float(pts[:, 2].mean()) + base, base, self.color_top_m)
        self._log(ctx, style.world(s.id, f"track/{name}"),
                  rr.LineStrips3D([pts[hide:]], radii=rr.Radius.ui_points(2.5), colors=color))
        self._log(ctx, style.geo(s.id, f"track/{name}"),
                  rr.GeoLineStrings(lat_lon=[np.asarray(ll[hide:])],
                                    radii=rr.Radius.ui_points(2.5), colors=color))
        return hide

    def _set_run_in(self, s: SondeView, release_utc_s: float, ctx: Ctx) -> None:
        """A release at ``release_utc_s`` (POSIX s) is known: the track before its run-in
        (:data:`ground.viz.style.RUN_IN_S`) is cleared from the map and the 3-D view at
        ``ctx`` (still drawn before it), and the views framed on what stays. A revised
        release moves the cut either way."""
        s.run_in_utc = release_utc_s - style.RUN_IN_S
        for index in sorted(s.segments):
            if _hidden_points(s.segments[index][0], s.run_in_utc) != s.hidden.get(index, 0):
                s.hidden[index] = self._draw_segment(s, index, ctx)
        self._reframe()

    def _flush_winds(self, s: SondeView) -> None:
        """Send the pending wind arrows."""
        if not s.pending_winds or self.origin is None:
            return
        pw, s.pending_winds = s.pending_winds, []
        xyz = self.enu([p[0] for p in pw], [p[1] for p in pw], [p[2] for p in pw])
        w = np.array([[p[3], p[4], 0.0] for p in pw])
        vec = w * style.ARROW_S
        self._columns(style.world(s.id, "wind"), [p[5] for p in pw],
                      lambda m: rr.Arrows3D.columns(origins=xyz[m], vectors=vec[m]))

    def _flush_band_arrows(self, s: SondeView) -> None:
        """The wind along the track: one thin arrow per ``wind_arrow_step_m`` of height, so
        the track's colouring shows between them."""
        s.bands_dirty = False
        if self.origin is None:
            return
        keys = sorted(s.band_arrows)
        step = wind_arrow_step_m(len(keys) * style.BAND_M)
        every = max(1, round(step / style.BAND_M))
        keys = [k for k in keys if k % every == 0] or keys[:1]
        b = np.array([s.band_arrows[k] for k in keys])      # lat, lon, alt, wind e, wind n
        o = self.enu(b[:, 0], b[:, 1], b[:, 2])
        v = np.column_stack([b[:, 3], b[:, 4], np.zeros(len(b))]) * style.ARROW_S
        self._log(s.est_ctx, style.world(s.id, "wind_profile"),
                  rr.Arrows3D(origins=o, vectors=v, colors=style.rgb((*style.LIVE_COLOR, 200)),
                              radii=rr.Radius.ui_points(1.25)))


def _hidden_points(utc: list[float], run_in_utc: float | None) -> int:
    """How many of a segment's first points (their UTC, ascending; NaN: none) lie before
    the run-in's start (none without one)."""
    if run_in_utc is None:
        return 0
    n = 0
    for t in utc:
        if not t < run_in_utc:        # NaN: no UTC, kept
            break
        n += 1
    return n


def wind_arrow_step_m(span_m: float) -> float:
    """Height between the 3-D wind arrows along the track: about a dozen over the flight,
    on 100 m multiples (100 m up to 1.2 km of track, 500 m for 25,000 ft)."""
    return max(style.BAND_M, math.ceil(span_m / 12.0 / style.BAND_M) * style.BAND_M)
