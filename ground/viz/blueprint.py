"""The layout a chutewind recording opens with (a Rerun blueprint).

Three columns, the side panels collapsed (the time panel stays, to scrub)::

    +--------------------------------+----------------------+--------------------------+
    | map: track, predictions  | key | altitude             | wind speed | wind from   |
    |  (+ target, CARP if given)|    | descent rate         |  vs alt.   |  vs alt.    |
    |                          |     | wind speed           |            |             |
    +--------------------------------+ wind from            |            |             |
    | 3-D track (ENU)    | events    | CEP90                +--------------------------+
    |                    |           | time to impact       | hodograph                |
    |                    |           | link: counts | gap   |                          |
    +--------------------------------+----------------------+--------------------------+

The time panel follows the latest data on ``time_utc`` (a file opens at its end, a live view
keeps up); every time series shows the whole flight on its own axis, one quantity each,
without a legend over the data (the colours are in the titles).

A :class:`ViewPlan` says what the layout must fit: the sondes (a view that shows one of an
entity's two series, or leaves a sub-entity out, names them), the map's zoom, the 3-D eye,
the charts' extents and whether a CARP is drawn (else no title promises one). The logger
sends a new blueprint when the plan changes (:class:`ground.viz.logger.RerunLogger`). Map
tiles need the internet; without it the map view draws its points and lines on an empty
background.
"""

from __future__ import annotations

import time
import uuid
from dataclasses import dataclass
from typing import Any

import rerun as rr
import rerun.blueprint as rrb
import rerun_bindings
from rerun.blueprint.encodings import TimelineColumn
from rerun.recording_stream import RecordingStream

from ground.viz import style
from ground.viz.charts import Bounds
from ground.viz.framing import Eye
from ground.viz.style import APP_ID, EVENTS, MAP_KEY, SERIES_VIEWS, TL_UTC

#: Column shares of the three columns, and the window the nominal view sizes assume.
COLUMN_SHARES = (5.0, 3.0, 3.0)
WINDOW_PT = (1920.0, 1040.0)
#: Row shares of the first column (map and key; 3-D and events), the map's share beside its
#: key and the 3-D view's beside the events.
SPACE_ROWS = (5.0, 4.0)
MAP_SHARE = (4.0, 1.0)
WORLD_SHARE = (1.0, 1.0)
#: The part of the window's height the views' contents get (the top bar, the collapsed time
#: panel and the views' title bars take the rest; measured on screenshots at WINDOW_PT).
VIEWPORT_HEIGHT_SHARE = 0.9


def map_view_size_pt() -> tuple[float, float]:
    """The map view's nominal size in screen points (the layout's shares of WINDOW_PT)."""
    w = WINDOW_PT[0] * COLUMN_SHARES[0] / sum(COLUMN_SHARES) * MAP_SHARE[0] / sum(MAP_SHARE)
    h = WINDOW_PT[1] * VIEWPORT_HEIGHT_SHARE * SPACE_ROWS[0] / sum(SPACE_ROWS)
    return w, h


def world_view_aspect() -> float:
    """Width / height of the 3-D view in the nominal window."""
    w = WINDOW_PT[0] * COLUMN_SHARES[0] / sum(COLUMN_SHARES) * WORLD_SHARE[0] / sum(WORLD_SHARE)
    h = WINDOW_PT[1] * VIEWPORT_HEIGHT_SHARE * SPACE_ROWS[1] / sum(SPACE_ROWS)
    return w / h


@dataclass(frozen=True, kw_only=True)
class ViewPlan:
    """What the layout fits (module docstring). None: the viewer's own choice."""

    sondes: tuple[str, ...] = ()
    map_zoom: float | None = None
    eye: Eye | None = None
    speed_bounds: Bounds | None = None
    direction_bounds: Bounds | None = None
    hodograph_bounds: Bounds | None = None
    carp: bool = False
    payload: bool = False
    timeline: str = TL_UTC
    #: per :data:`ground.viz.style.SERIES_VIEWS`, the top of a ``labelled`` view's y range
    #: (:func:`ground.viz.charts.labelled_top`; None or missing: the viewer's fit)
    series_tops: tuple[float | None, ...] = ()


def _bounds(b: Bounds | None) -> rrb.VisualBounds2D | None:
    if b is None:
        return None
    return rrb.VisualBounds2D(x_range=[b.x_min, b.x_max], y_range=[b.y_min, b.y_max])


def _y_axis(v: style.SeriesView, top: float | None) -> rrb.ScalarAxis | None:
    """The y range of a series view: 0-360 deg for a direction, 0-``top`` where the plan
    gives one (so that a labelled tick shows), else the viewer's fit."""
    if v.y_axis == "circle":
        return rrb.ScalarAxis(range=(0.0, 360.0))
    if v.y_axis == "labelled" and top is not None:
        return rrb.ScalarAxis(range=(0.0, float(top)))
    return None


def _series_view(v: style.SeriesView, sondes: tuple[str, ...], top: float | None = None
                 ) -> rrb.TimeSeriesView:
    """One time series view over the whole flight (module docstring); ``top`` the top of its
    y range (:func:`_y_axis`)."""
    origin = f"series/{v.kind}"
    contents: list[str] = ["$origin/**"]
    overrides: dict[str, Any] = {}
    if v.part == "counts":
        contents += [f"- {style.series(v.kind, s, 'gap')}" for s in sondes]
    elif v.part == "gap":
        contents = [f"+ {style.series(v.kind, s, 'gap')}" for s in sondes] or contents
    elif v.part in ("first", "second"):
        shown = [v.part == "first", v.part == "second"]
        for s in sondes:
            path = style.series(v.kind, s)
            vis = rr.SeriesLines(visible_series=shown).visualizer()
            # the same id every time the layout is sent: the store keeps no orphans
            vis.id = uuid.uuid5(_ID_NAMESPACE, f"{v.title}|{path}")
            overrides[path] = vis
    whole = rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(),
                          end=rrb.TimeRangeBoundary.infinite())
    return rrb.TimeSeriesView(
        origin=origin, contents=contents, name=v.title, overrides=overrides or None,
        axis_x=rrb.TimeAxis(view_range=whole, link="Independent"), axis_y=_y_axis(v, top),
        plot_legend=rrb.PlotLegend(visible=False))


def map_title(plan: ViewPlan) -> str:
    """The map view's title: what it shows, and no more."""
    title = "map: sonde track (colour: height), predicted landings, 90 % ellipse"
    if plan.payload:
        title += ", payload impact"
    if plan.carp:
        title += ", target, CARP"
    return title


def flight_blueprint(plan: ViewPlan | None = None, panels: bool = True) -> rrb.Blueprint:
    """The blueprint of live and review recordings for ``plan`` (module docstring); without
    ``panels``, the layout only (the time panel and side panels as they are)."""
    p = plan if plan is not None else ViewPlan()
    eye = None
    if p.eye is not None:
        eye = rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=p.eye.position,
                                look_target=p.eye.target, eye_up=(0.0, 0.0, 1.0))
    space = rrb.Vertical(
        rrb.Horizontal(
            rrb.MapView(origin="map", name=map_title(p), zoom=p.map_zoom,
                        overrides={style.geo(s, "predicted_path"):
                                   rrb.EntityBehavior(visible=False) for s in p.sondes}
                        or None),
            rrb.Spatial2DView(origin=MAP_KEY, name="map key"),
            column_shares=list(MAP_SHARE)),
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="3-D track (x east, y north, z up)",
                              eye_controls=eye,
                              line_grid=rrb.LineGrid3D(visible=True, spacing=1000.0)),
            rrb.TextLogView(origin=EVENTS, name="events",
                            columns=rrb.TextLogColumns(
                                timeline_columns=[TimelineColumn(p.timeline, visible=False)],
                                text_log_columns=["loglevel", "body"])),
            column_shares=list(WORLD_SHARE)),
        row_shares=list(SPACE_ROWS),
    )
    tops = p.series_tops + (None,) * (len(SERIES_VIEWS) - len(p.series_tops))
    views = [_series_view(v, p.sondes, top) for v, top in zip(SERIES_VIEWS, tops, strict=True)]
    link = [v for v, spec in zip(views, SERIES_VIEWS, strict=True) if spec.kind == "link"]
    series = rrb.Vertical(*(v for v in views if v not in link), rrb.Tabs(*link),
                          row_shares=[1.0] * (len(views) - len(link)) + [1.2])
    charts = rrb.Vertical(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="profile/speed", name="speed m/s · km MSL",
                              visual_bounds=_bounds(p.speed_bounds)),
            rrb.Spatial2DView(origin="profile/direction", name="wind from · km MSL",
                              visual_bounds=_bounds(p.direction_bounds)),
        ),
        rrb.Spatial2DView(origin="hodograph",
                          name="hodograph (m/s; east right, north up; colour: height)",
                          visual_bounds=_bounds(p.hodograph_bounds)),
        row_shares=[3.0, 2.0],
    )
    root = rrb.Horizontal(space, series, charts, column_shares=list(COLUMN_SHARES))
    _stable_ids(root, "root")
    if not panels:
        return rrb.Blueprint(root, collapse_panels=False)
    return rrb.Blueprint(
        root,
        rrb.TimePanel(timeline=p.timeline, play_state="following", state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )


_ID_NAMESPACE = uuid.UUID("5f0d3c2e-8f4b-4a7e-9c1d-2b6a7e3f9a10")


def _stable_ids(node: Any, path: str) -> None:
    """Give every container and view an id that depends on its place in the layout only, so
    a blueprint sent again replaces the same entities of the blueprint store."""
    node.id = uuid.uuid5(_ID_NAMESPACE, path)
    if isinstance(node, rrb.Container):
        for i, child in enumerate(node.contents):
            _stable_ids(child, f"{path}/{i}")


class BlueprintSender:
    """One blueprint store per recording, updated in place.

    Rerun's ``send_blueprint`` makes a new blueprint store each time; a file holding several
    then opens with whichever ``rerun rrd optimize`` happens to write last. Instead, every
    layout goes to one store, each at a later step of its ``blueprint`` timeline (the wall
    clock in microseconds, later than any edit the viewer made in between): the viewer shows
    the latest, live or from the file, and the views keep their ids (:func:`_stable_ids`).
    The first send carries the panels (time panel following the data); later ones the
    layout only, so a live viewer's paused time cursor stays where its user put it. This
    drives ``rerun_bindings`` directly as ``rerun.send_blueprint`` does (rerun-sdk 0.41).
    """

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self.sent = 0
        self._timeline: str | None = None
        self._stream = RecordingStream._from_native(rerun_bindings.new_blueprint(
            application_id=APP_ID, make_default=False, make_thread_default=False,
            default_enabled=True))

    def send(self, plan: ViewPlan) -> None:
        """Send the layout of ``plan`` (with the panels the first time, or when the plan's
        timeline changed)."""
        bp = flight_blueprint(plan, panels=plan.timeline != self._timeline)
        self._timeline = plan.timeline
        mem = self._stream.memory_recording()
        self._stream.set_time("blueprint", sequence=time.time_ns() // 1000)
        bp._log_to_stream(self._stream)
        rerun_bindings.send_blueprint(mem.storage, make_active=True, make_default=True,
                                      recording=self.rec.to_native())
        self.sent += 1
