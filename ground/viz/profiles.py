"""The profile charts and the hodograph the Rerun logger redraws whole (a mixin of
:class:`ground.viz.logger.RerunLogger`; geometry: :mod:`ground.viz.charts`).

Per sonde and estimate (``leaf``: ``live`` while it flies, ``smoothed`` after the landing):
``profile/speed/{s}/{leaf}`` and ``profile/direction/{s}/{leaf}`` the line through the
converged bins, ``..._sigma`` their +-1 sigma shaded, ``..._unconverged`` the bins whose
sigma exceeds the predictor's limit (``PredictConfig.max_sigma_ms``: the predictor leaves
them out too) as grey dots; ``hodograph/{s}/{leaf}`` the hodograph, coloured by height for
the best estimate there is (the smoothed one once it exists), with its top and bottom
(``..._ends``) and kilometre labels (``..._km``). A reference profile (the emulator's truth,
the predictor's prior) is static: it holds at all times. The grid, axes and keys change as
the data grow and are logged at the time they do.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import rerun as rr

from ground.viz import charts, style
from ground.viz.buffers import Ctx, SondeView

#: Key entries of the profile charts: leaf -> (text, colour).
KEY_TEXT = {"live": "live ±1σ", "smoothed": "smoothed", "truth": "truth (wide)",
            "prior": "prior (wide)", "unconverged": "σ > {:g} m/s"}


class Profiles:
    """Profile charts and hodograph (module docstring); state owned by the logger."""

    sondes: dict[str, SondeView]
    station: Any
    ground_msl_m: float | None
    max_sigma_ms: float
    bin_m: float
    _axes_extent: tuple[float, float, float] | None
    chart_keys: dict[str, tuple[int, ...]]
    drawn: dict[str, tuple[bytes, tuple]]
    color_top_m: float

    def _live_profile(self, s: SondeView) -> None:
        s.charts_dirty = False
        st = self.station.sondes.get(s.id)
        if st is None or st.live_bins is None or s.est_ctx is None:
            return
        rows = st.live_bins.rows()
        if rows:
            self._profile_charts(s, rows, "live", style.LIVE_COLOR, s.est_ctx)

    def _profile_charts(self, s: SondeView, rows: list, leaf: str,
                        color: tuple[int, int, int], ctx: Ctx) -> None:
        """Speed and direction against altitude, and the hodograph, from profile rows
        (:class:`ground.wind.profile.ProfileRow`; module docstring)."""
        sid = s.id
        alt = np.array([r.alt_msl_m for r in rows])
        spd = np.array([r.wind_speed_ms for r in rows])
        frm = np.array([r.wind_from_deg for r in rows])
        sig = np.array([r.sigma_ms for r in rows])
        ok = sig <= self.max_sigma_ms
        # the extent of the converged bins only: it only ever grows, and the first draws
        # (nothing converged yet) would fix it at the release transient's speed (the
        # aircraft's, 70 m/s and more for a real drop), squashing the whole profile
        top = float(spd[ok].max()) if ok.any() else 0.0
        self._axes(float(alt.min()), float(alt.max()), top, ctx)
        _lo, _hi, x_max = self._axes_extent  # type: ignore[misc]
        r = rr.Radius.ui_points(1.75)
        c = style.rgb(color)
        shade = style.rgb((*color, 110))
        sp = charts.profile_drawing(alt, spd, sig, x_max=x_max, bin_m=self.bin_m, converged=ok)
        dr = charts.profile_drawing(alt, frm, charts.direction_sigma_deg(spd, sig),
                                    x_scale=style.DIRECTION_UNIT_DEG, x_max=360.0,
                                    bin_m=self.bin_m, converged=ok, wraps=True)
        order = 32.0 if leaf == "smoothed" else 30.0      # the best estimate on top
        for chart, d in (("speed", sp), ("direction", dr)):
            self._log(ctx, style.profile(chart, sid, leaf),
                      rr.LineStrips2D(d.line, colors=c, radii=r, draw_order=order))
            # one thin bar per bin: round caps as thick as a bin would widen a band of
            # a few tenths of a m/s several times over
            self._log(ctx, style.profile(chart, sid, f"{leaf}_sigma"),
                      rr.LineStrips2D(d.band, colors=shade, radii=rr.Radius.ui_points(1.5),
                                      draw_order=10.0))
            self._log_changed(ctx, style.profile(chart, sid, f"{leaf}_unconverged"),
                              d.unconverged, (),
                              lambda d=d: rr.Points2D(d.unconverged,
                                                      radii=rr.Radius.ui_points(2.5),
                                                      colors=style.rgb(style.UNCONVERGED_COLOR),
                                                      draw_order=20.0))
        self._chart_key(leaf, color, ctx)
        if not ok.all():
            self._chart_key("unconverged", style.UNCONVERGED_COLOR, ctx)
        if ok.any():
            # the converged bins only, as the profile's line: an unconverged bin is the
            # release transient (the aircraft's speed), not wind
            self._hodograph(s, alt[ok], [r for r, k in zip(rows, ok, strict=True) if k],
                            leaf, color, ctx)

    def _hodograph(self, s: SondeView, alt: np.ndarray, rows: list, leaf: str,
                   color: tuple[int, int, int], ctx: Ctx) -> None:
        """The hodograph of one estimate: coloured by height (the ground the ramp's start)
        when it is the best one, else thin in its colour; the best one's ends and km."""
        sid = s.id
        xy = charts.hodograph_points([x.wind_e_ms for x in rows], [x.wind_n_ms for x in rows])
        best = leaf == "smoothed" or not s.smoothed_drawn
        base = self.ground_msl_m if self.ground_msl_m is not None else 0.0
        if best:
            segs, seg_alt = charts.hodograph_segments(xy, alt)
            self._log(ctx, style.hodograph(sid, leaf),
                      rr.LineStrips2D(segs, colors=style.altitude_colors(seg_alt, base,
                                                                         self.color_top_m),
                                      radii=rr.Radius.ui_points(2.5), draw_order=30.0))
            top = self._axes_extent[2] if self._axes_extent else 10.0
            pts, labels = charts.km_labels(alt, xy, charts.HODO_LABEL_SPACING * top)
            self._log_changed(ctx, style.hodograph(sid, f"{leaf}_km"), pts, [],
                              lambda: rr.Points2D(pts, colors=style.rgb(style.SCALE_COLOR),
                                                  radii=rr.Radius.ui_points(2.0),
                                                  draw_order=40.0))
            ends, names = charts.hodograph_ends(alt, xy, charts.HODO_LABEL_SPACING * top)
            self._log_changed(ctx, style.hodograph(sid, f"{leaf}_ends"), ends, [],
                              lambda: rr.Points2D(ends, radii=rr.Radius.ui_points(4.0),
                                                  colors=style.rgb(style.SCALE_COLOR),
                                                  draw_order=40.0))
            # the labels beside their points, clear of the compass letters and ring labels
            axes = charts.hodograph_axes(top)
            taken = [charts.label_box(*p, t, top) for p, t in zip(axes.points, axes.labels,
                                                                   strict=True)]
            placed = charts.label_anchors([*ends, *pts], [*names, *labels], top, taken,
                                          keep=len(ends))
            at = [p for p in placed if p is not None]
            texts = [t for p, t in zip(placed, [*names, *labels], strict=True) if p is not None]
            self._log_changed(ctx, style.hodograph(sid, f"{leaf}_labels"), at, texts,
                              lambda: rr.Points2D(at, labels=texts, radii=0.01,
                                                  colors=style.rgb(style.SCALE_COLOR),
                                                  show_labels=True, draw_order=40.0))
        else:
            order = np.argsort(alt, kind="stable")
            self._log(ctx, style.hodograph(sid, leaf),
                      rr.LineStrips2D([xy[order]], colors=style.rgb(color),
                                      radii=rr.Radius.ui_points(1.0), draw_order=20.0))
            for extra in ("km", "ends", "labels"):
                path = style.hodograph(sid, f"{leaf}_{extra}")
                self._log(ctx, path, rr.Clear(recursive=False))
                self.drawn.pop(path, None)
        if leaf == "smoothed":
            s.smoothed_drawn = True

    def _log_changed(self, ctx: Ctx, path: str, points: Any, labels: Any,
                     build: Callable[[], Any]) -> None:
        """Log ``build()`` at ``path`` unless it would draw the ``points`` (to the
        centimetre) and ``labels`` drawn there last: labels that did not move are not sent
        again every redraw."""
        key = (np.round(np.asarray(points, dtype=float), 2).tobytes(), tuple(labels))
        if self.drawn.get(path) == key:
            return
        self.drawn[path] = key
        self._log(ctx, path, build())

    def _axes(self, alt_lo: float, alt_hi: float, speed_max: float, ctx: Ctx) -> None:
        """Grid, axes and labels of the charts, redrawn (at ``ctx``) only when the data
        outgrow them."""
        ground = self.ground_msl_m if self.ground_msl_m is not None else alt_lo
        ext = (math.floor(min(alt_lo, ground) / 1000.0) * 1000.0,
               charts.nice_top(alt_hi, 1000.0),
               charts.nice_top(speed_max, 5.0 if speed_max <= 20.0 else 10.0))
        old = self._axes_extent
        if old is not None:
            if old[0] <= ext[0] and old[1] >= ext[1] and old[2] >= ext[2]:
                return
            ext = (min(old[0], ext[0]), max(old[1], ext[1]), max(old[2], ext[2]))
        self._axes_extent = ext
        lo, hi, top = ext
        grey = style.rgb(style.AXIS_COLOR)
        # a tick every 5 m/s up to 20, then every 10: labels that fit a narrow panel
        sp = charts.profile_axes(lo, hi, top, 5.0 if top <= 20.0 else 10.0, "m/s",
                                 ground_msl_m=self.ground_msl_m)
        dr = charts.profile_axes(lo, hi, 360.0, 90.0, "from", style.DIRECTION_UNIT_DEG,
                                 ground_msl_m=self.ground_msl_m, compass=True)
        for root, (ax, grid) in (("profile/speed", sp), ("profile/direction", dr)):
            self._log(ctx, f"{root}/grid",
                      rr.LineStrips2D(grid.strips, colors=style.rgb(style.GRID_COLOR),
                                      radii=rr.Radius.ui_points(0.5), draw_order=0.0))
            self._draw_axes(f"{root}/axes", ax, grey, ctx)
        self._draw_axes("hodograph/axes", charts.hodograph_axes(top), grey, ctx)
        if self.chart_keys:
            self._draw_chart_key(ctx)

    def _draw_axes(self, root: str, ax: charts.Chart, color: Any, ctx: Ctx) -> None:
        self._log(ctx, root, rr.LineStrips2D(ax.strips, colors=color,
                                             radii=rr.Radius.ui_points(0.75), draw_order=5.0))
        self._log(ctx, f"{root}/labels",
                  rr.Points2D(ax.points, labels=ax.labels, colors=color,
                              radii=rr.Radius.ui_points(0.5), show_labels=True,
                              draw_order=50.0))

    def _chart_key(self, leaf: str, color: tuple[int, ...], ctx: Ctx) -> None:
        """Add ``leaf`` to the charts' key (redrawn when an entry is new)."""
        if leaf in self.chart_keys:
            return
        self.chart_keys[leaf] = color
        self._draw_chart_key(ctx)

    def _draw_chart_key(self, ctx: Ctx) -> None:
        if self._axes_extent is None:
            return
        lo, hi, top = self._axes_extent
        kms_lo, kms_hi = float(charts.alt_y(lo)), float(charts.alt_y(hi))
        order = [k for k in ("live", "smoothed", "truth", "prior", "unconverged")
                 if k in self.chart_keys]
        names = [KEY_TEXT[k].format(self.max_sigma_ms) for k in order]
        colors = style.rgb(*(self.chart_keys[k][:3] for k in order))
        h = kms_lo - kms_hi
        for root, width in (("profile/speed", top),
                            ("profile/direction", 360.0 / style.DIRECTION_UNIT_DEG)):
            pts = charts.key_points(0.62 * width, kms_hi, h, len(names), width)
            self._log(ctx, f"{root}/key",
                      rr.Points2D(pts, labels=names, colors=colors, radii=0.01,
                                  show_labels=True, draw_order=50.0))
        hb = charts.hodograph_bounds(top)
        step = 0.07 * (hb.y_max - hb.y_min)
        pts = [(0.72 * hb.x_min, hb.y_min + step * (i + 0.5)) for i in range(len(names))]
        self._log(ctx, "hodograph/key",
                  rr.Points2D(pts, labels=names, colors=colors, radii=0.01, show_labels=True,
                              draw_order=50.0))

    # --- reference profiles ---------------------------------------------------------------------
    def log_reference_profile(self, alt_msl_m: Any, wind_e_ms: Any, wind_n_ms: Any,
                              label: str = "truth",
                              color: tuple[int, int, int] = style.TRUTH_COLOR) -> None:
        """A reference profile (the emulator's truth, a radiosonde, the predictor's prior)
        beside the estimates in the profile charts and the hodograph (static: it holds at
        all times)."""
        alt = np.asarray(alt_msl_m, dtype=float)
        e = np.asarray(wind_e_ms, dtype=float)
        n = np.asarray(wind_n_ms, dtype=float)
        if not alt.size:
            return
        spd = np.hypot(e, n)
        frm = np.degrees(np.arctan2(-e, -n)) % 360.0
        # wide and pale, under the estimates: where they agree the estimate runs inside it
        c = style.rgb((*color, 120))
        r = rr.Radius.ui_points(4.0)
        part = style.sonde_part(label)
        ctx = self._ctx(None, None)
        self._axes(float(alt.min()), float(alt.max()), float(spd.max()), ctx)
        self._log(None, f"profile/speed/{part}",
                  rr.LineStrips2D([charts.speed_strip(alt, spd)], colors=c, radii=r,
                                  draw_order=25.0), static=True)
        self._log(None, f"profile/direction/{part}",
                  rr.LineStrips2D(charts.direction_strips(alt, frm), colors=c, radii=r,
                                  draw_order=25.0), static=True)
        self._log(None, f"hodograph/{part}",
                  rr.LineStrips2D([charts.hodograph_points(e, n)], colors=c, radii=r,
                                  draw_order=25.0), static=True)
        self._chart_key(label if label in KEY_TEXT else "truth", color, ctx)

    def log_truth_profile(self, alt_msl_m: Any, wind_e_ms: Any, wind_n_ms: Any,
                          label: str = "truth") -> None:
        """The emulator's truth (or any reference) in green: :meth:`log_reference_profile`."""
        self.log_reference_profile(alt_msl_m, wind_e_ms, wind_n_ms, label, style.TRUTH_COLOR)
