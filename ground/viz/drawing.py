"""What the Rerun logger redraws whole on the map and in 3-D: the landing predictions and
their ellipses, the payload and the CARP, the map's scale bar and key, the 3-D axes (a mixin
of :class:`ground.viz.logger.RerunLogger`, which owns the state and the primitives ``_log``,
``_row``, ``event``, ``enu``). The profile charts: :mod:`ground.viz.profiles`.

Predictions on the map: every prediction so far as a dot, pale for the first and strong red
for the latest (drawn larger on a white halo: readable on dark and light tiles alike), the
latest's 90 % ellipse, and the 90 % ellipses of the first prediction below each kilometre of
height, fainter (so the end of a flight shows the uncertainty shrinking). A prediction made
before any wind was measured (method ``no_wind_yet``) is grey and gets no ellipse: it
promises nothing. The method of the latest prediction is named in the map key.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import rerun as rr

from ground.geoexport import DropMap, Ellipse
from ground.viz import style
from ground.viz.buffers import Ctx, SondeView
from ground.viz.framing import GeoBox, length_label, nice_length
from physics.geodesy import LocalChart

#: Most predictions drawn in the map's prediction cloud (the newest).
MAX_PREDICTIONS_DRAWN = 500
#: A prediction method that had no measured wind: no ellipse is drawn for it.
NO_WIND_METHOD = "no_wind_yet"
#: Height (m above the ground) between the earlier ellipses kept on the map.
ELLIPSE_HISTORY_STEP_M = 1000.0


def prediction_colors(n: int) -> np.ndarray:
    """(n, 3) uint8: from PREDICTED_OLD_COLOR (the first) to PREDICTED_COLOR (the latest)."""
    f = np.linspace(0.0, 1.0, n)[:, None] if n > 1 else np.ones((1, 1))
    a = np.asarray(style.PREDICTED_OLD_COLOR, dtype=float)
    b = np.asarray(style.PREDICTED_COLOR, dtype=float)
    return np.rint(a * (1.0 - f) + b * f).astype(np.uint8)


def ring_latlon(el: Ellipse) -> np.ndarray:
    """(N, 2) lat, lon of an ellipse's ring."""
    return np.array([(la, lo) for lo, la in el.ring()])


class Drawing:
    """Predictions, CARP, the map's scale and key, the 3-D axes (module docstring). The
    attributes it uses are declared here for readers; :class:`ground.viz.logger.
    RerunLogger` sets them."""

    sondes: dict[str, SondeView]
    origin: tuple[float, float, float] | None
    ground_msl_m: float | None
    seq: int
    rx: float
    counters: dict[str, int]
    station: Any
    geo_box: GeoBox | None
    world_lo: np.ndarray | None
    world_hi: np.ndarray | None
    geo_other: GeoBox | None
    world_other_lo: np.ndarray | None
    world_other_hi: np.ndarray | None
    key_state: tuple
    axes_hi: np.ndarray | None
    color_top_m: float
    carp_given: bool
    payload_given: bool

    # --- predictions ------------------------------------------------------------------------
    def observe_prediction(self, p: Any) -> None:
        """The predictor observer: every :class:`ground.predict.PredictionUpdate`."""
        self.counters["predictions"] += 1
        if p.kind == "sonde_impact" and p.prediction is not None:
            self._sonde_impact(p.prediction)
        elif p.kind == "payload_impact" and p.prediction is not None:
            self._payload_impact(p.prediction)
        elif p.kind == "carp" and p.solution is not None:
            self._carp(p.solution, p.dispersion)
        self._maybe_flush()

    def _pred_ctx(self, pred: Any) -> Ctx:
        return self._ctx(None, pred.time_utc_s)

    def _sonde_impact(self, pred: Any) -> None:
        s = self._sonde(pred.sonde)
        ctx = self._pred_ctx(pred)
        method = str(getattr(pred, "method", "") or "")
        confident = method != NO_WIND_METHOD
        if not s.predictions:
            self.event(ctx, f"sonde {s.id}: first landing prediction {pred.lat_deg:.5f}, "
                            f"{pred.lon_deg:.5f} (CEP90 {pred.cep90_m:.0f} m, from "
                            f"{pred.from_alt_msl_m:.0f} m MSL{_method_note(method)})")
        elif method != s.prediction_method:
            self.event(ctx, f"sonde {s.id}: landing predictions now by {method or '?'} "
                            f"(from {pred.from_alt_msl_m:.0f} m MSL)")
        s.prediction_method = method
        if method and method not in s.methods_seen:
            s.methods_seen.append(method)
        s.predictions.append((pred.lat_deg, pred.lon_deg))
        s.prediction_confident.append(confident)
        s.prediction_ellipse = (Ellipse(pred.lat_deg, pred.lon_deg, pred.sigma_major_m,
                                        max(pred.sigma_minor_m, 0.0), pred.orientation_deg, 0.9)
                                if confident and pred.sigma_major_m > 0 else None)
        if s.prediction_ellipse is not None:
            g = self.ground_msl_m if self.ground_msl_m is not None else 0.0
            level = math.floor((pred.from_alt_msl_m - g) / ELLIPSE_HISTORY_STEP_M)
            if level not in s.ellipse_levels:
                s.ellipse_levels.add(level)
                s.ellipse_history.append(s.prediction_ellipse)
        s.prediction_ctx = ctx
        s.predictions_dirty = True
        self._row(s.paths["impact"], ctx, (pred.cep90_m, pred.time_to_impact_s), 2)

    def _payload_impact(self, pred: Any) -> None:
        ctx = self._pred_ctx(pred)
        part = style.sonde_part(pred.sonde)
        self._log(ctx, f"map/payload/{part}/predicted",
                  rr.GeoPoints(lat_lon=[[pred.lat_deg, pred.lon_deg]],
                               radii=rr.Radius.ui_points(7.0),
                               colors=style.rgb(style.PAYLOAD_COLOR)))
        if pred.sigma_major_m > 0 and getattr(pred, "method", "") != NO_WIND_METHOD:
            ring = ring_latlon(Ellipse(pred.lat_deg, pred.lon_deg, pred.sigma_major_m,
                                       max(pred.sigma_minor_m, 0.0), pred.orientation_deg, 0.9))
            self._log(ctx, f"map/payload/{part}/predicted_ellipse",
                      rr.GeoLineStrings(lat_lon=[ring], radii=rr.Radius.ui_points(1.5),
                                        colors=style.rgb(style.PAYLOAD_COLOR)))
            self._grow_geo(ring[:, 0], ring[:, 1])
        else:
            self._log(ctx, f"map/payload/{part}/predicted_ellipse", rr.Clear(recursive=False))
        self.payload_given = True

    def _carp(self, sol: Any, disp: Any) -> None:
        from ground.predict import add_carp_to_map

        m = add_carp_to_map(DropMap(), sol, disp)
        ctx = self._ctx(None, None)
        self.log_drop_map(m, "map/carp", ctx)
        if self.origin is not None:
            for pt in m.points:
                if pt.kind in ("target", "release"):
                    alt = pt.alt_msl_m if pt.alt_msl_m is not None else self.origin[2]
                    color = style.TARGET_COLOR if pt.kind == "target" else style.CARP_COLOR
                    xyz = self.enu(pt.lat_deg, pt.lon_deg, alt)
                    self._log(ctx, f"world/carp/{pt.kind}",
                              rr.Points3D(xyz, radii=rr.Radius.ui_points(6.0),
                                          colors=style.rgb(color), labels=[pt.name]))
                    self._grow_world(xyz)
        self.carp_given = True
        self.event(ctx, f"CARP: release at {sol.release_lat_deg:.5f}, {sol.release_lon_deg:.5f}, "
                        f"{sol.release_alt_msl_m:.0f} m MSL, heading "
                        f"{sol.approach.heading_deg:.0f}, {sol.release_distance_m:.0f} m from the "
                        "target")

    def log_drop_map(self, m: DropMap, root: str, ctx: Ctx | None) -> None:
        """Points, lines and ellipses of a :class:`ground.geoexport.DropMap` under ``root``:
        one entity per point kind and line kind; ellipses as ``ellipse_50``, ``ellipse_90``
        (at ``ctx``, else at the latest time)."""
        ctx = ctx if ctx is not None else self._ctx(None, None)
        colors = {"target": style.TARGET_COLOR, "release": style.CARP_COLOR,
                  "impact": style.PAYLOAD_COLOR}
        by_kind: dict[str, list[list[float]]] = {}
        for pt in m.points:
            by_kind.setdefault(pt.kind, []).append([pt.lat_deg, pt.lon_deg])
        for kind, ll in by_kind.items():
            self._log(ctx, f"{root}/{kind}",
                      rr.GeoPoints(lat_lon=ll, radii=rr.Radius.ui_points(8.0),
                                   colors=style.rgb(colors.get(kind, style.PREDICTED_COLOR))))
            a = np.asarray(ll)
            self._grow_geo(a[:, 0], a[:, 1])
        for line in m.lines:
            self._log(ctx, f"{root}/{line.kind}",
                      rr.GeoLineStrings(lat_lon=[[(v[0], v[1]) for v in line.vertices]],
                                        radii=rr.Radius.ui_points(2.0),
                                        colors=style.rgb(style.CARP_COLOR)))
        for el in m.ellipses:
            ring = ring_latlon(el)
            self._log(ctx, f"{root}/ellipse_{round(el.probability * 100)}",
                      rr.GeoLineStrings(lat_lon=[ring], radii=rr.Radius.ui_points(1.5),
                                        colors=style.rgb(style.PAYLOAD_COLOR)))
            self._grow_geo(ring[:, 0], ring[:, 1])

    def _flush_predictions(self, s: SondeView) -> None:
        s.predictions_dirty = False
        ctx = s.prediction_ctx
        if ctx is None or not s.predictions:
            return
        ll = np.array(s.predictions[-MAX_PREDICTIONS_DRAWN:])
        ok = np.array(s.prediction_confident[-MAX_PREDICTIONS_DRAWN:])
        n = len(ll)
        rgb = prediction_colors(n)
        rgb[~ok] = style.NO_WIND_COLOR
        self._log(ctx, style.geo(s.id, "predicted"),
                  rr.GeoPoints(lat_lon=ll, radii=rr.Radius.ui_points(3.5), colors=rgb))
        latest = style.PREDICTED_COLOR if ok[-1] else style.NO_WIND_COLOR
        self._log(ctx, style.geo(s.id, "predicted_latest"),
                  rr.GeoPoints(lat_lon=[ll[-1], ll[-1]], radii=rr.Radius.ui_points([8.0, 6.0]),
                               colors=style.rgb(style.SONDE_COLOR, latest)))
        if n > 1:
            self._log(ctx, style.geo(s.id, "predicted_path"),
                      rr.GeoLineStrings(lat_lon=[ll], radii=rr.Radius.ui_points(1.0),
                                        colors=style.rgb(style.PREDICTED_COLOR)))
        self._grow_geo(ll[:, 0], ll[:, 1])
        if s.prediction_ellipse is not None:
            ring = ring_latlon(s.prediction_ellipse)
            self._log(ctx, style.geo(s.id, "predicted_ellipse"),
                      rr.GeoLineStrings(lat_lon=[ring], radii=rr.Radius.ui_points(2.0),
                                        colors=style.rgb(style.PREDICTED_COLOR)))
            self._grow_geo(ring[:, 0], ring[:, 1])
        else:
            self._log(ctx, style.geo(s.id, "predicted_ellipse"), rr.Clear(recursive=False))
        if s.ellipse_history and len(s.ellipse_history) != s.ellipses_drawn:
            s.ellipses_drawn = len(s.ellipse_history)
            rings = [ring_latlon(e) for e in s.ellipse_history]
            for r in rings:
                self._grow_geo(r[:, 0], r[:, 1])
            self._log(ctx, style.geo(s.id, "predicted_ellipses"),
                      rr.GeoLineStrings(lat_lon=rings, radii=rr.Radius.ui_points(1.0),
                                        colors=style.rgb((*style.PREDICTED_OLD_COLOR, 150))))
        if self.origin is not None:
            g = self.ground_msl_m if self.ground_msl_m is not None else self.origin[2]
            xyz = self.enu(ll[:, 0], ll[:, 1], np.full(n, g))
            self._log(ctx, style.world(s.id, "predicted"),
                      rr.Points3D(xyz, radii=rr.Radius.ui_points(3.0), colors=rgb))
            self._grow_world(xyz)

    # --- frames, scale and key --------------------------------------------------------------
    def _grow_geo(self, lat: Any, lon: Any, *, track: bool = False) -> None:
        """Grow the map's box by these points (``track``: a sonde's track, whose points
        before a release's run-in are framed no more once it is known: :meth:`_reframe`)."""
        b = GeoBox.around(np.asarray(lat), np.asarray(lon))
        if b is not None:
            self.geo_box = b.union(self.geo_box)
            if not track:
                self.geo_other = b.union(self.geo_other)

    def _grow_world(self, xyz: np.ndarray, *, track: bool = False) -> None:
        """Grow the 3-D view's box by these ENU points (``track``: as in _grow_geo)."""
        p = np.asarray(xyz, dtype=float).reshape(-1, 3)
        p = p[np.all(np.isfinite(p), axis=1)]
        if not len(p):
            return
        self.world_lo, self.world_hi = _extended(self.world_lo, self.world_hi, p)
        if not track:
            self.world_other_lo, self.world_other_hi = _extended(
                self.world_other_lo, self.world_other_hi, p)

    def _reframe(self) -> None:
        """The map's and the 3-D view's boxes again: everything but the tracks, and the
        tracks' points that are drawn."""
        geo, lo, hi = self.geo_other, self.world_other_lo, self.world_other_hi
        for s in self.sondes.values():
            for index, (_, ll, xyz) in s.segments.items():
                hide = s.hidden.get(index, 0)
                if hide >= len(xyz):
                    continue
                a = np.asarray(ll[hide:])
                b = GeoBox.around(a[:, 0], a[:, 1])
                if b is not None:
                    geo = b.union(geo)
                lo, hi = _extended(lo, hi, np.asarray(xyz[hide:]))
        self.geo_box, self.world_lo, self.world_hi = geo, lo, hi

    def _draw_scale(self, ctx: Ctx) -> float | None:
        """The map's scale bar at the south-west corner of what it shows (with end ticks);
        returns its length (m)."""
        b = self.geo_box
        if b is None:
            return None
        w, h = b.size_m()
        length = nice_length(max(w, h, 200.0))
        ch = LocalChart(b.lat_min, b.lon_min)
        y, tick = -0.05 * max(h, length), 0.04 * length
        e = np.array([0.0, length, 0.0, 0.0, length, length])
        n = np.array([y, y, y - tick, y + tick, y - tick, y + tick])
        lat, lon = ch.to_geodetic(e, n)
        strips = [np.column_stack([lat[i:i + 2], lon[i:i + 2]]) for i in (0, 2, 4)]
        self._log(ctx, style.MAP_SCALE,
                  rr.GeoLineStrings(lat_lon=strips, radii=rr.Radius.ui_points(1.5),
                                    colors=style.rgb(style.SCALE_COLOR)))
        return length

    def _draw_map_key(self, ctx: Ctx, scale_m: float | None) -> None:
        """The map key (``key/map``): each colour on the map named in its colour, the height
        ramp of the track, the scale bar's length; redrawn when what it names changes."""
        methods: list[str] = []
        for sv in self.sondes.values():
            methods += [m for m in sv.methods_seen if m not in methods]
        state = (tuple(methods), scale_m, self.carp_given, self.payload_given,
                 any(s.predictions for s in self.sondes.values()), self.color_top_m)
        if state == self.key_state:
            return
        self.key_state = state
        entries: list[tuple[str, tuple[int, ...]]] = [
            ("sonde now", style.SONDE_COLOR),
            ("release", style.RELEASE_COLOR),
            ("landing", style.LANDING_COLOR),
        ]
        if state[4]:
            # one line per method (in the order they took over): a key's panel is narrow
            entries.append(("predicted landing" + (", by:" if methods else ""),
                            style.PREDICTED_COLOR))
            entries += [(f"  {i}. {m}", style.PREDICTED_COLOR)
                        for i, m in enumerate(methods, start=1)]
            entries += [("earlier predictions: paler", style.PREDICTED_OLD_COLOR),
                        ("ring: 90 % of landings", style.PREDICTED_COLOR),
                        ("faint rings: from higher up", style.PREDICTED_OLD_COLOR)]
            if NO_WIND_METHOD in methods:
                entries.append(("grey: no wind yet, no ring", style.NO_WIND_COLOR))
        if self.payload_given:
            entries.append(("payload impact, 90 % ring", style.PAYLOAD_COLOR))
        if self.carp_given:
            entries += [("target", style.TARGET_COLOR), ("CARP release, run-in", style.CARP_COLOR),
                        ("CARP dispersion 50/90 %", style.PAYLOAD_COLOR)]
        if scale_m is not None:
            entries.append((f"white bar: {length_label(scale_m)}", style.SCALE_COLOR))
        entries.append(("north up", style.AXIS_COLOR))
        pts = [(0.0, 1.0 * i) for i in range(len(entries))]
        self._log(ctx, style.MAP_KEY,
                  rr.Points2D(pts, labels=[t for t, _ in entries], radii=0.05,
                              colors=style.rgb(*(c[:3] for _, c in entries)),
                              show_labels=True))
        # the track's height ramp: a bar from the ground (0) to the ramp's top above it
        k = 16
        x = np.linspace(-2.0, 2.0, k + 1)
        y = len(entries) + 1.0
        strips = np.stack([np.column_stack([x[:-1], np.full(k, y)]),
                           np.column_stack([x[1:], np.full(k, y)])], axis=1)
        colors = style.altitude_colors(np.linspace(0.0, self.color_top_m, k), 0.0,
                                       self.color_top_m)
        self._log(ctx, f"{style.MAP_KEY}/height",
                  rr.LineStrips2D(strips, colors=colors, radii=0.25))
        top_km = self.color_top_m / 1000.0
        what = "above ground" if self.ground_msl_m is not None else "MSL"
        self._log(ctx, f"{style.MAP_KEY}/height/labels",
                  rr.Points2D([(0.0, y - 1.0), (-2.0, y + 0.9), (2.0, y + 0.9)],
                              labels=[f"track: height {what}", "0", f"{top_km:g} km"],
                              radii=0.05, colors=style.rgb(style.SCALE_COLOR), show_labels=True))

    def _draw_world_axes(self, ctx: Ctx) -> None:
        """A labelled scale at the north-west corner of the scene (left, behind the flight
        as the 3-D eye sees it from the south-west): arrows east and north along the ground,
        each a round number of km (said at the corner), and a height axis ticked every km or
        few at the north arrow's tip."""
        if self.world_lo is None or self.world_hi is None:
            return
        lo, hi = self.world_lo, self.world_hi
        span = float(max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1000.0))
        length = max(1000.0, nice_length(span, 0.3))
        up = max(1000.0, math.ceil(max(hi[2], 0.0) / 1000.0) * 1000.0)
        x0, y0 = float(lo[0]), float(hi[1])
        grey = style.rgb(style.AXIS_COLOR)
        # the height axis stands at the north arrow's tip, away from the flight: at the
        # corner its labels met the north arrow's label in the eye's view
        yz = y0 + length
        self._log(ctx, style.WORLD_AXES,
                  rr.LineStrips3D([[[x0, yz, 0.0], [x0, yz, up]]],
                                  radii=rr.Radius.ui_points(1.0), colors=grey))
        self._log(ctx, f"{style.WORLD_AXES}/ground",
                  rr.Arrows3D(origins=[[x0, y0, 0.0], [x0, y0, 0.0]],
                              vectors=[[length, 0.0, 0.0], [0.0, length, 0.0]],
                              radii=rr.Radius.ui_points(1.0), colors=grey))
        ref = "AGL" if self.ground_msl_m is not None else "MSL"
        # the tips say only which way (short: in a tall scene the two meet), the corner how far
        pts = [(x0 + length, y0, 0.0), (x0, y0 + length, 0.0), (x0, y0, 0.0)]
        labels = ["east", "north", f"arrows {length_label(length)}"]
        # at most five or six labels up the axis: more stack into one another
        step_km = 1 if up <= 5000.0 else 2 if up <= 12000.0 else 5
        for k in range(step_km, int(up // 1000.0) + 1, step_km):
            pts.append((x0, yz, 1000.0 * k))
            labels.append(f"{k} km {ref}")
        self._log(ctx, f"{style.WORLD_AXES}/labels",
                  rr.Points3D(pts, labels=labels, radii=rr.Radius.ui_points(2.0),
                              colors=style.rgb(style.SCALE_COLOR), show_labels=True))
        # what the 3-D eye must frame: the scene and its axes
        self.axes_hi = np.array([max(hi[0], x0 + length), y0 + length, max(hi[2], up)])


def _method_note(method: str) -> str:
    return f"; method {method}" if method else ""


def _extended(lo: np.ndarray | None, hi: np.ndarray | None, p: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """The box (lo, hi: per-axis minimum and maximum, or None for none yet) grown by the
    points ``p`` (M, 3), M >= 1."""
    p_lo, p_hi = p.min(axis=0), p.max(axis=0)
    return (p_lo if lo is None else np.minimum(lo, p_lo),
            p_hi if hi is None else np.maximum(hi, p_hi))
