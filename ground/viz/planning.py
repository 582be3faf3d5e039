"""What the layout must fit and when to send it (a mixin of :class:`ground.viz.logger.
RerunLogger`): the map's scale bar and key and the 3-D axes redrawn when what they frame
grew, the :class:`ground.viz.blueprint.ViewPlan` of the recording so far (the map's zoom, the
3-D eye, the charts' extents, the sondes, whether a payload or CARP is drawn), and the
blueprint sent when that plan changed enough (docs/rerun-fly.md, "What the recording
holds").
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ground.viz import blueprint, charts, style
from ground.viz.framing import GeoBox, eye_for_box, map_zoom
from ground.viz.style import TL_FIX, TL_UTC

#: A new blueprint is sent when the map's fit changes by this many zoom levels or the 3-D
#: eye moves by this share of its distance.
REPLAN_ZOOM = 0.5
REPLAN_EYE = 0.2
#: Share of a box's size it must grow by before what frames it (scale bar, axes) is redrawn.
FRAME_STEP = 0.05
#: The entity prefixes of the series views whose y range the plan sets from their data.
LABELLED_SERIES = tuple(sorted({f"series/{v.kind}/" for v in style.SERIES_VIEWS
                                if v.y_axis == "labelled"}))


class Planning:
    """The layout's plan and its sending (module docstring); state owned by the logger."""

    geo_box: GeoBox | None
    world_lo: np.ndarray | None
    world_hi: np.ndarray | None
    axes_hi: np.ndarray | None
    scale_m: float | None
    sondes: dict[str, Any]
    chart_keys: dict[str, tuple[int, ...]]
    series_max: dict[str, tuple[float, ...]]
    carp_given: bool
    payload_given: bool
    last_utc: float | None
    seq: int
    counters: dict[str, int]
    _axes_extent: tuple[float, float, float] | None
    _frame_state: tuple | None
    _plan_sent: blueprint.ViewPlan | None
    _plan_wall: float
    _blueprints: blueprint.BlueprintSender

    def _flush_frames(self) -> None:
        """The map's scale bar and key and the 3-D axes, redrawn when what they frame grew."""
        state = (_coarse(self.geo_box), _coarse_xyz(self.world_lo, self.world_hi))
        ctx = self._ctx(None, None)
        if state != self._frame_state and ctx.utc is not None:
            self._frame_state = state
            self.scale_m = self._draw_scale(ctx)
            self._draw_world_axes(ctx)
        if ctx.utc is not None:
            self._draw_map_key(ctx, self.scale_m)

    def plan(self) -> blueprint.ViewPlan:
        """What the blueprint must fit now (:class:`ground.viz.blueprint.ViewPlan`)."""
        zoom = eye = None
        if self.geo_box is not None:
            zoom = round(map_zoom(self.geo_box, *blueprint.map_view_size_pt()), 2)
        if self.world_lo is not None and self.world_hi is not None:
            lo = np.minimum(self.world_lo, [self.world_lo[0], self.world_lo[1], 0.0])
            hi = self.world_hi if self.axes_hi is None else np.maximum(self.world_hi,
                                                                        self.axes_hi)
            eye = eye_for_box(lo, hi, blueprint.world_view_aspect())
        sb = db = hb = None
        if self._axes_extent is not None:
            lo_m, hi_m, top = self._axes_extent
            n = max(len(self.chart_keys), 1)
            sb = charts.profile_bounds(lo_m, hi_m, top, 1.0, n)
            db = charts.profile_bounds(lo_m, hi_m, 360.0, style.DIRECTION_UNIT_DEG, n)
            hb = charts.hodograph_bounds(top)
        return blueprint.ViewPlan(
            sondes=tuple(self.sondes), map_zoom=zoom, eye=eye, speed_bounds=sb,
            direction_bounds=db, hodograph_bounds=hb, carp=self.carp_given,
            payload=self.payload_given, series_tops=self._series_tops(),
            timeline=TL_FIX if self.seq >= 0 and self.last_utc is None else TL_UTC)

    def _series_tops(self) -> tuple[float | None, ...]:
        """Per :data:`ground.viz.style.SERIES_VIEWS`, the top of its y range from 0 (None: the
        viewer's fit), from the largest value its entities hold so far."""
        out: list[float | None] = []
        for v in style.SERIES_VIEWS:
            if v.y_axis != "labelled":
                out.append(None)
                continue
            col = 1 if v.part == "second" else 0
            prefix = f"series/{v.kind}/"
            top = max((m[col] for p, m in self.series_max.items()
                       if p.startswith(prefix) and len(m) > col), default=-math.inf)
            out.append(charts.labelled_top(top))
        return tuple(out)

    def send_blueprint(self, force: bool = True) -> bool:
        """Send the blueprint of :meth:`plan` (made active and default) if it differs enough
        from the last one sent (``force``: if it differs at all); True if it was sent."""
        p = self.plan()
        old = self._plan_sent
        if old is not None and (p == old or (not force and not _replan(old, p))):
            return False
        self._blueprints.send(p)
        self._plan_sent = p
        self._plan_wall = self.wall()
        self.counters["blueprints"] += 1
        return True


def _coarse(b: GeoBox | None) -> tuple | None:
    """A box rounded to FRAME_STEP of its size: equal while it barely grows."""
    if b is None:
        return None
    q = FRAME_STEP * max(b.lat_max - b.lat_min, b.lon_max - b.lon_min, 1e-4)
    return tuple(math.floor(v / q) for v in (b.lat_min, b.lat_max, b.lon_min, b.lon_max)) \
        + (math.floor(math.log2(q)),)


def _coarse_xyz(lo: np.ndarray | None, hi: np.ndarray | None) -> tuple | None:
    if lo is None or hi is None:
        return None
    q = FRAME_STEP * max(float(np.max(hi - lo)), 100.0)
    return tuple(int(math.floor(v / q)) for v in (*lo, *hi)) + (math.floor(math.log2(q)),)


def _replan(old: blueprint.ViewPlan, new: blueprint.ViewPlan) -> bool:
    """Whether ``new`` differs from ``old`` enough to send a live viewer a new layout: new
    sondes or what the titles name, the map's fit by REPLAN_ZOOM levels, the 3-D eye by
    REPLAN_EYE of its distance, charts that outgrew theirs."""
    if (old.sondes, old.carp, old.payload, old.timeline) != \
            (new.sondes, new.carp, new.payload, new.timeline):
        return True
    if (old.map_zoom is None) != (new.map_zoom is None) or (
            new.map_zoom is not None and abs(new.map_zoom - old.map_zoom) >= REPLAN_ZOOM):
        return True
    if (old.eye is None) != (new.eye is None):
        return True
    if new.eye is not None and old.eye is not None:
        a, b = np.array(old.eye.position), np.array(new.eye.position)
        dist = np.linalg.norm(a - np.array(old.eye.target))
        if np.linalg.norm(a - b) > REPLAN_EYE * max(dist, 1.0):
            return True
    return old.speed_bounds != new.speed_bounds or old.series_tops != new.series_tops
