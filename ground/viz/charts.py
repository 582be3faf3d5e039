"""Geometry of the 2-D charts (pure numpy, no Rerun): the wind profile against altitude and
the hodograph, with their grid, axes, labels and keys.

Rerun's 2-D views are pixel-like (x right, y down) and draw no axes, so the charts carry
their own: chart units are 1 m/s across (speed), ``DIRECTION_UNIT_DEG`` degrees across
(direction) and ``PROFILE_ALT_UNIT_M`` metres of altitude upward (logged as negative y). A
10,000 ft profile in 10 m/s is then about 25 units tall and 15 wide, a 25,000 ft one in
25 m/s about 60 by 30: tall panels, as wind profiles are read (ASPEN, SHARPpy).

A profile is drawn as meteorologists read one: the estimate per altitude bin as a line, its
+-1 sigma shaded (one horizontal bar per bin, as thick as the bin), bins whose sigma says the
estimator had not converged (the release transient) left out of the line and shaded band and
drawn as grey dots, a grid every kilometre and every tick of the value axis, altitude
labelled in km MSL with the ground marked, and a key of the colours above the chart.

Labels are text in screen points centred on a point; the margins that hold them are a share
of the chart's size (:data:`LABEL_MARGIN`), so they fit the nominal view the blueprint gives
the chart.

The hodograph is the curve traced by the tip of the wind vector (toward which the air moves)
as altitude changes: east to the right, north up (y = -north), in m/s on both axes, with
speed rings every 5 m/s (10 beyond 20 m/s), coloured by height like the track, its top and
bottom marked and labelled, and kilometre labels where they do not crowd each other.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ground.viz.style import DIRECTION_UNIT_DEG, PROFILE_ALT_UNIT_M

#: Shares of the chart's width / height kept free left of it (altitude labels), below it
#: (value labels) and above it (the key, per entry).
LABEL_MARGIN = (0.22, 0.07, 0.045)
#: Hodograph labels closer than this share of the outer ring to one already drawn are left
#: out (a steady wind puts every level on one point).
HODO_LABEL_SPACING = 0.12
#: Where the hodograph's S goes, in shares of the outer ring's radius below the centre.
HODO_S_Y = 1.05
#: Width / height of each profile chart's view in the nominal window (the blueprint's
#: shares of its WINDOW_PT, checked by the tests), and the least step between the key's
#: entries as a share of that view's height (a label is about 18 px of its 560).
PROFILE_VIEW_ASPECT = 0.466
KEY_STEP_MIN_SHARE = 0.032
#: Compass names of the direction axis ticks.
COMPASS = {0: "N", 90: "E", 180: "S", 270: "W", 360: "N"}


@dataclass
class Chart:
    """What to draw: line strips (each (N, 2)) and labelled points."""

    strips: list[NDArray[np.float64]] = field(default_factory=list)
    points: list[tuple[float, float]] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)


@dataclass(frozen=True, kw_only=True)
class Bounds:
    """A chart's extent in chart units, labels included: x_min..x_max, y_min..y_max (y down,
    as Rerun's 2-D views)."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float


def alt_y(alt_msl_m: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Chart y of altitudes (m MSL): upward, ``PROFILE_ALT_UNIT_M`` per unit."""
    return -np.asarray(alt_msl_m, dtype=float) / PROFILE_ALT_UNIT_M


def speed_strip(alt_msl_m: Sequence[float], speed_ms: Sequence[float]) -> NDArray[np.float64]:
    """(N, 2) points of a speed profile (x = m/s), bottom to top."""
    a = np.asarray(alt_msl_m, dtype=float)
    order = np.argsort(a, kind="stable")
    return np.column_stack([np.asarray(speed_ms, dtype=float)[order], alt_y(a[order])])


def direction_strips(alt_msl_m: Sequence[float], from_deg: Sequence[float]
                     ) -> list[NDArray[np.float64]]:
    """Strips of a direction profile (x = degrees / DIRECTION_UNIT_DEG), split where the
    direction wraps through north (a jump of more than 180 degrees between levels)."""
    a = np.asarray(alt_msl_m, dtype=float)
    order = np.argsort(a, kind="stable")
    a = a[order]
    d = np.asarray(from_deg, dtype=float)[order] % 360.0
    if a.size == 0:
        return []
    cuts = np.nonzero(np.abs(np.diff(d)) > 180.0)[0] + 1
    out = []
    for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, a.size], strict=True):
        if hi - lo >= 1:
            out.append(np.column_stack([d[lo:hi] / DIRECTION_UNIT_DEG, alt_y(a[lo:hi])]))
    return out


def runs(keep: NDArray[np.bool_], alt_msl_m: NDArray[np.float64], max_gap_m: float
         ) -> list[slice]:
    """Slices of consecutive kept levels (sorted altitudes) with no gap over ``max_gap_m``
    between neighbours: where a profile's line is drawn unbroken."""
    out: list[slice] = []
    start = None
    for i in range(keep.size):
        if keep[i] and start is not None and alt_msl_m[i] - alt_msl_m[i - 1] > max_gap_m:
            out.append(slice(start, i))
            start = None
        if keep[i] and start is None:
            start = i
        elif not keep[i] and start is not None:
            out.append(slice(start, i))
            start = None
    if start is not None:
        out.append(slice(start, keep.size))
    return out


@dataclass
class ProfileDrawing:
    """One profile drawn on one chart: the line (strips), the shaded +-1 sigma band (one
    horizontal bar per bin, ``band_half_h`` chart units thick each way) and the unconverged
    bins (points)."""

    line: list[NDArray[np.float64]] = field(default_factory=list)
    band: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2, 2)))
    band_half_h: float = 0.0
    unconverged: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))


def profile_drawing(alt_msl_m: Sequence[float], value: Sequence[float],
                    sigma: Sequence[float] | None, *, x_scale: float = 1.0,
                    x_max: float = math.inf, bin_m: float = 50.0,
                    converged: Sequence[bool] | None = None, wraps: bool = False
                    ) -> ProfileDrawing:
    """A profile (value per altitude bin, value units; ``sigma`` its 1-sigma) on a chart whose
    x is ``value / x_scale``, values clipped to 0..``x_max``. ``converged`` (default: all)
    marks the bins drawn in the line and band; ``wraps``: the value is a direction (the line
    splits where it wraps through north). Bins more than two apart in altitude break the
    line (a gap in the data)."""
    a = np.asarray(alt_msl_m, dtype=float)
    order = np.argsort(a, kind="stable")
    a = a[order]
    v = np.asarray(value, dtype=float)[order]
    keep = np.ones(a.size, dtype=bool) if converged is None \
        else np.asarray(converged, dtype=bool)[order]
    out = ProfileDrawing(band_half_h=0.5 * bin_m / PROFILE_ALT_UNIT_M)
    y = alt_y(a)
    x = np.clip(v, 0.0, x_max) / x_scale
    for sl in runs(keep, a, 2.0 * bin_m):
        if wraps:
            out.line += direction_strips(a[sl], v[sl])
        else:
            out.line.append(np.column_stack([x[sl], y[sl]]))
    if sigma is not None:
        s = np.asarray(sigma, dtype=float)[order]
        lo = np.clip(v - s, 0.0, x_max) / x_scale
        hi = np.clip(v + s, 0.0, x_max) / x_scale
        # (N, 2, 2): one two-point strip per bin (Rerun takes an array of equal strips in
        # one conversion, a list of arrays one by one)
        out.band = np.stack([np.column_stack([lo, y]), np.column_stack([hi, y])],
                            axis=1)[keep]
    out.unconverged = np.column_stack([x[~keep], y[~keep]])
    return out


def direction_sigma_deg(speed_ms: NDArray[np.float64], sigma_ms: NDArray[np.float64]
                        ) -> NDArray[np.float64]:
    """1-sigma of the direction (deg): the angle a component sigma subtends at the wind
    vector's tip, 180 for a calm."""
    spd = np.asarray(speed_ms, dtype=float)
    sig = np.asarray(sigma_ms, dtype=float)
    return np.where(spd > 0, np.degrees(np.arctan2(sig, np.maximum(spd, 1e-9))), 180.0)


def nice_top(value: float, step: float) -> float:
    """The smallest multiple of ``step`` at or above ``value`` (at least one step)."""
    if not math.isfinite(value) or value <= 0:
        return step
    return max(step, math.ceil(value / step - 1e-9) * step)


#: Rerun's plots (egui_plot) tick the y axis at powers of ten only and label a tick level
#: only when its ticks are at least about 22 points apart: in a series panel about 80 points
#: tall that is at most SERIES_TICKS_LABELLED intervals (measured on the viewer's
#: screenshots, rerun 0.41: 0-360 deg labelled at 100s, 0-430 s not).
SERIES_TICKS_LABELLED = 3.5
#: How far above its labelled tick a range given by :func:`labelled_top` ends.
SERIES_TOP_MARGIN = 1.1


def labelled_top(max_value: float) -> float | None:
    """The top of a series panel's y range from 0 that shows a labelled tick above 0, for
    data reaching ``max_value`` (> 0); None where the viewer's own fit labels one already
    (at most :data:`SERIES_TICKS_LABELLED` intervals of a power of ten below the top), or
    for no data. A range of 0-8.5 m/s gets 0-11 (ticks 0 and 10), 0-6,579 m 0-11,000."""
    if not (math.isfinite(max_value) and max_value > 0):
        return None
    step = 10.0 ** math.floor(math.log10(max_value))
    if max_value / step <= SERIES_TICKS_LABELLED:
        return None
    return SERIES_TOP_MARGIN * 10.0 * step


def _km_ticks(alt_lo_m: float, alt_hi_m: float) -> list[float]:
    lo = math.floor(alt_lo_m / 1000.0)
    hi = math.ceil(alt_hi_m / 1000.0)
    return [k * 1000.0 for k in range(lo, hi + 1)]


def profile_bounds(alt_lo_m: float, alt_hi_m: float, x_max: float, x_scale: float = 1.0,
                   key_entries: int = 4) -> Bounds:
    """The extent of a profile chart with its labels and key (:func:`profile_axes`)."""
    kms = _km_ticks(alt_lo_m, alt_hi_m)
    y0, y1 = float(alt_y(kms[0])), float(alt_y(kms[-1]))
    w, h = x_max / x_scale, y0 - y1
    ml, mb, _ = LABEL_MARGIN
    return Bounds(x_min=-ml * w, x_max=w * 1.06,
                  y_min=y1 - (key_entries + 1.0) * key_step(w, h), y_max=y0 + 3.4 * mb * h)


def key_step(width: float, height: float) -> float:
    """The step between a profile chart's key entries (chart units) for a chart ``width``
    by ``height`` units: a share of its height, or, for a chart wide for its view (fitted
    by its width, so drawn smaller: a fast wind), what keeps the labels a label apart."""
    ml = LABEL_MARGIN[0]
    by_width = KEY_STEP_MIN_SHARE * (1.06 + ml) * width / PROFILE_VIEW_ASPECT
    return max(LABEL_MARGIN[2] * height, by_width)


def profile_axes(alt_lo_m: float, alt_hi_m: float, x_max: float, x_step: float,
                 x_label: str, x_scale: float = 1.0, *, ground_msl_m: float | None = None,
                 compass: bool = False) -> tuple[Chart, Chart]:
    """(axes, grid) of a profile chart. Axes: the altitude axis at x = 0 with a tick every km
    (from ``alt_lo_m`` to ``alt_hi_m``, m MSL; the view's title says so) labelled left of
    it, the value axis along the lowest km line from 0 to ``x_max`` (value units,
    drawn at ``value / x_scale``) with ticks every ``x_step`` labelled with the value
    (``compass``: the compass point, ``W`` for 270) and ``x_label`` under them, and the ground
    (``ground_msl_m``) as a labelled line. Grid: a line every km and every value tick across
    the chart."""
    ax, grid = Chart(), Chart()
    kms = _km_ticks(alt_lo_m, alt_hi_m)
    y0, y1 = float(alt_y(kms[0])), float(alt_y(kms[-1]))
    xm = x_max / x_scale
    h = y0 - y1
    ml, mb, _ = LABEL_MARGIN
    tick = 0.01 * max(xm, h)
    ax.strips.append(np.array([[0.0, y0], [0.0, y1]]))
    ax.strips.append(np.array([[0.0, y0], [xm, y0]]))
    for z in kms:
        y = float(alt_y(z))
        ax.strips.append(np.array([[-tick, y], [0.0, y]]))
        grid.strips.append(np.array([[0.0, y], [xm, y]]))
        ax.points.append((-0.5 * ml * xm, y))
        ax.labels.append(f"{z / 1000.0:g} km")
    v = 0.0
    while v <= x_max + 1e-9:
        x = v / x_scale
        ax.strips.append(np.array([[x, y0], [x, y0 + tick]]))
        grid.strips.append(np.array([[x, y0], [x, y1]]))
        ax.points.append((x, y0 + mb * h))
        ax.labels.append(COMPASS.get(round(v), f"{v:g}") if compass else f"{v:g}")
        v += x_step
    ax.points.append((0.5 * xm, y0 + 2.0 * mb * h))
    ax.labels.append(x_label)
    if ground_msl_m is not None and math.isfinite(ground_msl_m):
        yg = float(alt_y(ground_msl_m))
        ax.strips.append(np.array([[0.0, yg], [xm, yg]]))
        ax.points.append((0.3 * xm, yg - 0.5 * mb * h))
        ax.labels.append(f"ground {ground_msl_m:.0f} m")
    return ax, grid


def key_points(x_center: float, y_top: float, height: float, n: int, width: float = 0.0
               ) -> list[tuple[float, float]]:
    """Where the ``n`` entries of a chart's key go: stacked above the chart's top line
    (``y_top``; the chart ``width`` by ``height`` units), first entry highest, a
    :func:`key_step` apart."""
    step = key_step(width, height)
    return [(x_center, y_top - step * (n - i)) for i in range(n)]


def hodograph_points(wind_e_ms: Sequence[float], wind_n_ms: Sequence[float]
                     ) -> NDArray[np.float64]:
    """(N, 2) chart points of wind vectors: x = east, y = -north (north up)."""
    return np.column_stack([np.asarray(wind_e_ms, dtype=float),
                            -np.asarray(wind_n_ms, dtype=float)])


def hodograph_segments(xy: NDArray[np.float64], alt_msl_m: Sequence[float]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The hodograph as segments between neighbouring levels (bottom to top; (N-1, 2, 2))
    and each segment's mean altitude (m MSL), to colour it by height. A single level is one
    segment of no length."""
    a = np.asarray(alt_msl_m, dtype=float)
    order = np.argsort(a, kind="stable")
    p, a = np.asarray(xy, dtype=float)[order], a[order]
    if len(p) < 2:
        return np.stack([p, p], axis=1), a
    return np.stack([p[:-1], p[1:]], axis=1), 0.5 * (a[:-1] + a[1:])


def hodograph_axes(speed_max_ms: float) -> Chart:
    """Speed rings (5 m/s apart up to 20, then 10) out to ``speed_max_ms``, the east and north
    axes through the origin, and their labels."""
    c = Chart()
    top = nice_top(speed_max_ms, 5.0 if speed_max_ms <= 20.0 else 10.0)
    rings = [r for r in (5.0, 10.0, 15.0, 20.0) if r <= top]
    r = 30.0
    while r <= top + 1e-9:
        rings.append(r)
        r += 10.0
    th = np.linspace(0.0, 2.0 * math.pi, 73)
    for r in rings:
        c.strips.append(np.column_stack([r * np.cos(th), r * np.sin(th)]))
        c.points.append((r * math.cos(math.radians(45.0)), -r * math.sin(math.radians(45.0))))
        c.labels.append(f"{r:g} m/s")
    c.strips.append(np.array([[-top, 0.0], [top, 0.0]]))
    c.strips.append(np.array([[0.0, -top], [0.0, top]]))
    c.points += [(1.15 * top, 0.0), (0.0, -1.12 * top), (-1.15 * top, 0.0),
                 (0.0, HODO_S_Y * top)]
    c.labels += ["E", "N", "W", "S"]
    return c


#: A label's size in the hodograph view, in shares of the outer ring's radius: per
#: character, padding, height. Rerun draws a point's label centred on it, from the point
#: down (measured on the viewer's screenshots, ``tools.viewer_shots --groups``: 5.8 px a
#: character and a 20 px box where the outer ring's radius is 150 px, on a 1920-px screen;
#: taken a third larger, for smaller screens and views).
LABEL_CHAR = 0.05
LABEL_PAD = 0.06
LABEL_HEIGHT = 0.15


def label_box(x: float, y: float, text: str, top: float) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) the label ``text`` of a point at (x, y) covers in a hodograph whose
    outer ring is ``top`` (chart units, y down)."""
    half = 0.5 * (len(text) * LABEL_CHAR + LABEL_PAD) * top
    return x - half, x + half, y, y + LABEL_HEIGHT * top


def _overlap(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return a[0] < b[1] and b[0] < a[1] and a[2] < b[3] and b[2] < a[3]


#: How far a hodograph label may move from its point, in shares of the outer ring's radius.
LABEL_REACH = 0.3


def label_anchors(points: Sequence[tuple[float, float]], labels: Sequence[str], top: float,
                  taken: Sequence[tuple[float, float, float, float]] = (), *, keep: int = 0
                  ) -> list[tuple[float, float] | None]:
    """Where to draw each label of ``points`` so that it covers none of ``taken`` (boxes of
    :func:`label_box`: the axes' letters and ring labels), none placed before it, and stays
    inside :func:`hodograph_bounds`: the nearest such place within :data:`LABEL_REACH` of
    its point (sideways, or a line up or down); where none is free, the first ``keep``
    labels stay on their points and the others are left out (None)."""
    b = hodograph_bounds(top)
    h = LABEL_HEIGHT * top
    offsets = sorted(((k * 0.02 * top, dy) for k in range(-15, 16) for dy in (0.0, -h, h)),
                     key=lambda o: math.hypot(o[0], 1.5 * o[1]))
    boxes = list(taken)
    out: list[tuple[float, float] | None] = []
    for i, ((x, y), text) in enumerate(zip(points, labels, strict=True)):
        got = next((c for c in ((x + dx, y + dy) for dx, dy in offsets)
                    if (box := label_box(*c, text, top))[0] >= b.x_min and box[1] <= b.x_max
                    and box[2] >= b.y_min and box[3] <= b.y_max
                    and not any(_overlap(box, t) for t in boxes)), None)
        if got is None and i < keep:
            got = (x, y)
        if got is not None:
            boxes.append(label_box(*got, text, top))
        out.append(got)
    return out


def hodograph_bounds(speed_max_ms: float) -> Bounds:
    """The hodograph's extent: its outer ring and the compass letters."""
    top = nice_top(speed_max_ms, 5.0 if speed_max_ms <= 20.0 else 10.0)
    # Rerun draws a label from its point down: the S under the outer ring needs its box
    return Bounds(x_min=-1.25 * top, x_max=1.25 * top, y_min=-1.2 * top,
                  y_max=(HODO_S_Y + LABEL_HEIGHT + 0.03) * top)


def km_labels(alt_msl_m: Sequence[float], xy: NDArray[np.float64], min_spacing: float = 0.0
              ) -> tuple[list[tuple[float, float]], list[str]]:
    """The chart points of the levels nearest each whole kilometre within the profile (for
    altitude labels along a hodograph), with their labels; a level closer than
    ``min_spacing`` (chart units) to one already labelled, or to the top or bottom level,
    is left out."""
    a = np.asarray(alt_msl_m, dtype=float)
    pts: list[tuple[float, float]] = []
    labels: list[str] = []
    if a.size == 0:
        return pts, labels
    ends = [xy[int(np.argmin(a))], xy[int(np.argmax(a))]] if min_spacing > 0 else []
    lo, hi = math.ceil(float(a.min()) / 1000.0), math.floor(float(a.max()) / 1000.0)
    for z in (k * 1000.0 for k in range(lo, hi + 1)):
        i = int(np.argmin(np.abs(a - z)))
        if abs(a[i] - z) > 100.0:
            continue
        p = (float(xy[i, 0]), float(xy[i, 1]))
        if any(math.hypot(p[0] - q[0], p[1] - q[1]) < min_spacing for q in [*pts, *ends]):
            continue
        pts.append(p)
        labels.append(f"{z / 1000.0:g} km")
    return pts, labels


def hodograph_ends(alt_msl_m: Sequence[float], xy: NDArray[np.float64],
                   min_spacing: float = 0.0) -> tuple[list[tuple[float, float]], list[str]]:
    """The bottom and top levels of a hodograph with labels (``bottom 0.1 km``,
    ``top 3.1 km``, m MSL); one label for both when they are closer than ``min_spacing``
    (chart units): ``0.1-3.1 km (all levels here)`` when every level is, else ``bottom 0.1
    and top 3.1 km`` (a wind that turns away and back)."""
    a = np.asarray(alt_msl_m, dtype=float)
    if a.size == 0:
        return [], []
    i, j = int(np.argmin(a)), int(np.argmax(a))
    pts = [(float(xy[i, 0]), float(xy[i, 1])), (float(xy[j, 0]), float(xy[j, 1]))]
    # rounded as printed, then + 0.0: a level a few metres below sea level reads 0.0, not -0.0
    lo, hi = round(a[i] / 1000.0, 1) + 0.0, round(a[j] / 1000.0, 1) + 0.0
    if math.hypot(pts[0][0] - pts[1][0], pts[0][1] - pts[1][1]) < min_spacing:
        far = np.hypot(xy[:, 0] - pts[1][0], xy[:, 1] - pts[1][1]).max()
        if far < min_spacing:
            return pts[1:], [f"{lo:.1f}-{hi:.1f} km (all levels here)"]
        return pts[1:], [f"bottom {lo:.1f} and top {hi:.1f} km"]
    return pts, [f"bottom {lo:.1f} km", f"top {hi:.1f} km"]
