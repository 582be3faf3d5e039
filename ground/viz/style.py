"""Names and looks shared by the Rerun logger and its blueprint: entity paths, timelines,
colours, scales.

Entity tree of a chutewind recording (``{s}`` is a sonde id, escaped for Rerun paths)::

    world                         ENU metres about the world origin, ViewCoordinates
                                  RIGHT_HAND_Z_UP (x east, y north, z up); z = 0 at the
                                  ground elevation when known, else at mean sea level
      axes                        a labelled scale on the ground: east, north, up (km)
      sonde/{s}/track/{seg}       LineStrips3D, one per 100 m altitude band, coloured by height
      sonde/{s}/position          Points3D, the latest fix (labelled with the sonde id)
      sonde/{s}/velocity          Arrows3D, the GPS ground velocity x ARROW_S
      sonde/{s}/wind              Arrows3D, the latest wind estimate x ARROW_S
      sonde/{s}/wind_profile      Arrows3D, the wind along the track every few hundred metres
      sonde/{s}/release|landing   Points3D
      sonde/{s}/predicted         Points3D, predicted landing points on the ground
      carp/{target,release}       Points3D
    map                           WGS84 (MapView)
      scale                       GeoLineStrings, a scale bar (its length: the map key)
      sonde/{s}/track/{seg}       GeoLineStrings
      sonde/{s}/position|release|landing   GeoPoints
      sonde/{s}/predicted         GeoPoints, every prediction so far (old: pale, new: strong)
      sonde/{s}/predicted_path    GeoLineStrings through them (how they converge)
      sonde/{s}/predicted_ellipse GeoLineStrings, the latest prediction's 90 % ellipse
      sonde/{s}/predicted_ellipses  GeoLineStrings, the 90 % ellipses of earlier predictions
      payload/{s}/predicted       GeoPoints, the full-size payload's predicted impact
      payload/{s}/predicted_ellipse  GeoLineStrings, its 90 % ellipse
      carp/{target,release,impact,run_in,ground_track,ellipse_50,ellipse_90}
    key/map                       Points2D and LineStrips2D: the map's key (colours, scale)
    series/...                    Scalars (time series, see SERIES_*)
    profile/speed|direction/...   LineStrips2D: wind speed / direction against altitude
    hodograph/...                 LineStrips2D: the wind vector's tip, east right, north up
    events                        TextLog

Timelines: ``time_utc`` (timestamp, the fix's UTC), ``fix`` (sequence: accepted fixes of all
sondes, in order) and ``rx_time`` (duration: receive time since the first received data, on
the link clock - for latency studies).
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass

import numpy as np
import rerun as rr
from numpy.typing import NDArray

#: Timelines.
TL_UTC = "time_utc"
TL_FIX = "fix"
TL_RX = "rx_time"

#: Longest sonde id used as is in an entity path (characters).
MAX_ID_CHARS = 64
#: Application id of every chutewind recording (the viewer groups recordings by it).
APP_ID = "chutewind"

#: Arrows are drawn as this many seconds of motion (a 10 m/s wind is a 200 m arrow).
ARROW_S = 20.0
#: Altitude band of a track segment and of the 3-D wind arrows (m).
BAND_M = 100.0
#: Most points in one track segment before a new one starts (level flight, no band change).
SEGMENT_MAX_POINTS = 300
#: Seconds of the track before a release that stay drawn once the release is known: the
#: run-in, 1.3 km at 130 kt, 4 km for a jet. A dropsonde rides minutes in its aircraft (60 km
#: of it), which framed the map and the 3-D view on the aircraft's path, the drop a dot.
RUN_IN_S = 20.0

#: 2-D charts (profile views): one chart unit is 1 m/s (speed), 20 degrees (direction) and
#: PROFILE_ALT_UNIT_M metres of altitude; altitude is drawn upward (2-D views have y down,
#: so the logged y is minus the scaled altitude).
PROFILE_ALT_UNIT_M = 125.0
DIRECTION_UNIT_DEG = 20.0

#: Colour of the altitude scale (m above ground or MSL: see ``altitude_colors``) from low to
#: high: a perceptually ordered ramp (matplotlib's viridis at 0, 0.25, 0.5, 0.75, 1).
_RAMP = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]],
                 dtype=float)
#: Altitude (m above the colour base) that gets the top colour until a flight's first fix
#: sets it (:func:`color_top_m`: the even km above that fix, at least
#: :data:`COLOR_TOP_MIN_M`).
COLOR_TOP_M = 8000.0
COLOR_TOP_MIN_M = 2000.0


def color_top_m(first_height_m: float) -> float:
    """The top of the height ramp for a flight whose first fix is ``first_height_m`` above
    the colour base: the next multiple of 2 km above it, at least COLOR_TOP_MIN_M (a
    10,000 ft release: 4 km; a dropsonde from 14.5 km: 16 km), so that the flight spans
    most of the ramp; COLOR_TOP_M without a finite height."""
    if not np.isfinite(first_height_m):
        return COLOR_TOP_M
    return float(max(COLOR_TOP_MIN_M, np.ceil(first_height_m / 2000.0) * 2000.0))

LIVE_COLOR = (255, 140, 0)          # live estimates: orange
SIGMA_COLOR = (255, 200, 120)       # their +-1 sigma
SIGMA_SHADE = (255, 140, 0, 70)     # the +-1 sigma band of the live profile: pale orange
SMOOTHED_COLOR = (60, 140, 255)     # post-flight smoothed: blue
TRUTH_COLOR = (40, 200, 60)         # a truth or reference profile: green
PRIOR_COLOR = (200, 160, 255)       # the predictor's prior profile: lavender
UNCONVERGED_COLOR = (120, 120, 120)  # bins whose sigma says the estimate had not converged
SONDE_COLOR = (240, 240, 240)       # the sonde's latest position and its label: white
RELEASE_COLOR = (120, 200, 255)     # where the sonde left the aircraft: light blue
LANDING_COLOR = (60, 230, 90)       # where it landed: green (the truth of the predictions)
PREDICTED_COLOR = (235, 45, 45)     # predicted impacts, the latest: red
PREDICTED_OLD_COLOR = (255, 175, 160)  # the earliest prediction: pale red
NO_WIND_COLOR = (170, 170, 170)     # a prediction made before any wind was measured: grey
PAYLOAD_COLOR = (200, 90, 255)      # the full-size payload: purple
CARP_COLOR = (0, 210, 230)          # CARP release point, run-in: cyan
TARGET_COLOR = (255, 255, 255)      # target: white
SCALE_COLOR = (255, 255, 255)       # the map's scale bar, the 3-D axes' labels
GRID_COLOR = (60, 60, 60)           # chart grid lines
AXIS_COLOR = (150, 150, 150)


def altitude_colors(alt_m: NDArray[np.float64] | float, base_m: float = 0.0,
                    top_m: float = COLOR_TOP_M) -> NDArray[np.uint8]:
    """RGB (N, 3) uint8 for altitudes (m): ``base_m`` (the ground) is the ramp's start,
    ``base_m + top_m`` its end; outside, clamped. Non-finite altitudes are grey."""
    a = np.atleast_1d(np.asarray(alt_m, dtype=float))
    x = np.clip((a - base_m) / top_m, 0.0, 1.0) * (len(_RAMP) - 1)
    x = np.where(np.isfinite(x), x, 0.0)
    i = np.minimum(x.astype(int), len(_RAMP) - 2)
    f = (x - i)[:, None]
    rgb = _RAMP[i] * (1.0 - f) + _RAMP[i + 1] * f
    rgb[~np.isfinite(a)] = AXIS_COLOR
    return np.rint(rgb).astype(np.uint8)


@functools.lru_cache(maxsize=64)
def rgb(*colors: tuple[int, ...]) -> NDArray[np.uint8]:
    """Colours as a (N, 3) uint8 array, or (N, 4) when one has an alpha (the others get 255)
    (Rerun converts these without a Python loop); cached, do not modify the result."""
    if all(len(c) == 3 for c in colors):
        a = np.array(colors, dtype=np.uint8).reshape(-1, 3)
    else:
        a = np.array([(*c, 255)[:4] for c in colors], dtype=np.uint8).reshape(-1, 4)
    a.setflags(write=False)
    return a


def sonde_part(sonde_id: str) -> str:
    """A sonde id as one entity path part, escaped the way Rerun escapes (``127.0.0.1:40001``
    -> ``127.0.0.1\\:40001``; injective). Ids come from telemetry, so one longer than
    MAX_ID_CHARS is cut and given a hash of the whole id."""
    sid = sonde_id or "_"
    if len(sid) > MAX_ID_CHARS:
        digest = hashlib.sha1(sid.encode("utf-8", "surrogatepass")).hexdigest()[:8]
        sid = f"{sid[:MAX_ID_CHARS - 9]}-{digest}"
    return rr.escape_entity_path_part(sid)


def world(sonde_id: str, leaf: str) -> str:
    return f"world/sonde/{sonde_part(sonde_id)}/{leaf}"


def geo(sonde_id: str, leaf: str) -> str:
    return f"map/sonde/{sonde_part(sonde_id)}/{leaf}"


def series(kind: str, sonde_id: str, leaf: str = "") -> str:
    """``series/{kind}/{s}[/{leaf}]``; kinds: :data:`SERIES_VIEWS`."""
    base = f"series/{kind}/{sonde_part(sonde_id)}"
    return f"{base}/{leaf}" if leaf else base


@dataclass(frozen=True)
class SeriesView:
    """A time series view: its title, the ``series/{kind}`` it shows and which part of each
    sonde's entities: ``all``; ``first`` / ``second`` of a two-valued entity (the other
    hidden); ``counts`` / ``gap`` of the link entities."""

    kind: str
    title: str
    part: str = "all"
    #: the y axis: ``auto`` (the viewer's fit), ``circle`` (0-360 deg), ``labelled`` (from 0
    #: to a top that puts a labelled tick in the panel: :func:`ground.viz.charts.labelled_top`)
    y_axis: str = "auto"


#: Time series views, one quantity per axis, top to bottom. Entities (series names in
#: brackets): ``altitude/{s}`` (altitude), ``descent_rate/{s}`` (filter),
#: ``wind_speed/{s}/live`` and ``wind_from/{s}/live`` (live, +1 sigma, -1 sigma),
#: ``.../smoothed`` (post-flight), ``impact/{s}`` (CEP90 m, time to impact s of the sonde's
#: latest landing prediction), ``link/{s}`` (fixes, rejected, damaged frames, no-fix epochs;
#: cumulative) and ``link/{s}/gap`` (seconds since the previous fix).
SERIES_VIEWS: tuple[SeriesView, ...] = (
    SeriesView("altitude", "altitude (m MSL)", y_axis="labelled"),
    SeriesView("descent_rate", "descent rate (m/s)", y_axis="labelled"),
    SeriesView("wind_speed", "wind speed (m/s): orange live, pale +-1 sigma, blue smoothed"),
    SeriesView("wind_from", "wind from (deg): orange live, pale +-1 sigma, blue smoothed",
               y_axis="circle"),
    SeriesView("impact", "predicted landing: CEP90 (m)", "first", y_axis="labelled"),
    SeriesView("impact", "predicted landing: time to impact (s)", "second", y_axis="labelled"),
    SeriesView("link", "link (counts): fixes, rejected, damaged frames, no-fix", "counts",
               y_axis="labelled"),
    SeriesView("link", "link: gap between fixes (s)", "gap"),
)


def profile(chart: str, sonde_id: str, leaf: str) -> str:
    """``profile/{chart}/{s}/{leaf}``: chart ``speed`` or ``direction``."""
    return f"profile/{chart}/{sonde_part(sonde_id)}/{leaf}"


def hodograph(sonde_id: str, leaf: str) -> str:
    return f"hodograph/{sonde_part(sonde_id)}/{leaf}"


EVENTS = "events"
MAP_KEY = "key/map"
MAP_SCALE = "map/scale"
WORLD_AXES = "world/axes"
