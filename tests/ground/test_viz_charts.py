"""Chart geometry and colours of the Rerun view (pure functions)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from ground.viz import charts, style


def test_speed_strip_is_sorted_upward_in_chart_units() -> None:
    xy = charts.speed_strip([1000.0, 250.0, 500.0], [3.0, 1.0, 2.0])
    # x = m/s; y = -altitude / 125 m (style.PROFILE_ALT_UNIT_M): bottom first
    assert style.PROFILE_ALT_UNIT_M == 125.0
    assert xy.tolist() == [[1.0, -2.0], [2.0, -4.0], [3.0, -8.0]]


def test_direction_profile_splits_where_it_wraps_through_north() -> None:
    strips = charts.direction_strips([100, 200, 300, 400, 500], [340, 355, 5, 20, 30])
    assert len(strips) == 2
    assert style.DIRECTION_UNIT_DEG == 20.0
    assert strips[0][:, 0].tolist() == [17.0, 17.75]          # degrees / 20
    assert strips[1][:, 0].tolist() == [0.25, 1.0, 1.5]
    assert charts.direction_strips([], []) == []


def test_profile_drawing_leaves_unconverged_bins_out_of_the_line_and_band() -> None:
    """Bins over the sigma limit (the release transient) are dots, not line or shade; a gap
    of more than two bins breaks the line; values beyond the axis are clipped to it."""
    alt = [100.0, 150.0, 200.0, 250.0, 450.0, 500.0, 550.0]
    spd = [5.0, 6.0, 7.0, 30.0, 8.0, 8.5, 9.0]
    sig = [0.1, 0.2, 0.1, 4.0, 0.1, 0.1, 0.3]
    ok = [s <= 1.0 for s in sig]
    d = charts.profile_drawing(alt, spd, sig, x_max=20.0, bin_m=50.0, converged=ok)
    # 100-200 m, then (250 m unconverged) 450-550 m: two runs, the 200 m gap breaks them
    assert [len(x) for x in d.line] == [3, 3]
    assert d.line[1][:, 0].tolist() == [8.0, 8.5, 9.0]
    assert d.unconverged.tolist() == [[20.0, -2.0]]           # 30 m/s clipped to the axis
    # the band: a bar from v - sigma to v + sigma per converged bin, at the bin's height
    assert d.band.shape == (6, 2, 2)
    assert d.band[0].tolist() == [[4.9, -0.8], [5.1, -0.8]]
    # a direction profile splits where it wraps, inside a run
    dd = charts.profile_drawing([100.0, 150.0, 200.0], [350.0, 355.0, 5.0], [0.1] * 3,
                                x_scale=style.DIRECTION_UNIT_DEG, x_max=360.0, wraps=True)
    assert len(dd.line) == 2


def test_direction_sigma_is_the_angle_the_component_sigma_subtends() -> None:
    # 1 m/s at 1 m/s: 45 deg (atan 1); a calm: 180 deg (no direction at all)
    assert charts.direction_sigma_deg(np.array([1.0, 10.0, 0.0]),
                                      np.array([1.0, 1.0, 1.0])).tolist() == \
        pytest.approx([45.0, 5.7106, 180.0], abs=1e-3)


def test_hodograph_points_have_north_up() -> None:
    # a wind toward the north-east (east 3, north 4) is drawn right and up (y = -north)
    assert charts.hodograph_points([3.0], [4.0]).tolist() == [[3.0, -4.0]]


@pytest.mark.parametrize(("value", "step", "top"), [(0.0, 5.0, 5.0), (7.2, 5.0, 10.0),
                                                    (10.0, 5.0, 10.0), (7612, 1000, 8000),
                                                    (float("nan"), 5.0, 5.0)])
def test_nice_top(value, step, top) -> None:
    assert charts.nice_top(value, step) == top


def test_profile_axes_ticks_labels_grid_and_ground() -> None:
    ax, grid = charts.profile_axes(345.0, 7620.0, 20.0, 5.0, "m/s", ground_msl_m=345.0)
    km = [lab for lab in ax.labels if lab.endswith(" km")]
    assert km == [f"{k:g} km" for k in range(0, 9)]           # 0 .. 8 km
    assert [lab for lab in ax.labels if lab in ("0", "5", "10", "15", "20", "m/s")] == \
        ["0", "5", "10", "15", "20", "m/s"]
    assert "ground 345 m" in ax.labels
    assert len(ax.points) == len(ax.labels)
    # a grid line every km (9) and every value tick (5)
    assert len(grid.strips) == 9 + 5
    # km labels sit left of the altitude axis (x = 0), the value labels under the chart
    assert all(p[0] < 0 for p, lab in zip(ax.points, ax.labels, strict=True)
               if lab.endswith(" km"))
    d, _ = charts.profile_axes(0.0, 3000.0, 360.0, 90.0, "from", style.DIRECTION_UNIT_DEG,
                               compass=True)
    names = ["N", "E", "S", "W", "N"]
    xs = [p[0] for p, lab in zip(d.points, d.labels, strict=True) if lab in names]
    assert [lab for lab in d.labels if lab in names] == names
    assert xs == [0.0, 4.5, 9.0, 13.5, 18.0]                  # degrees / 20


def test_chart_bounds_hold_the_labels_and_the_key() -> None:
    b = charts.profile_bounds(345.0, 7620.0, 20.0, 1.0, key_entries=3)
    ax, _ = charts.profile_axes(345.0, 7620.0, 20.0, 5.0, "m/s", ground_msl_m=345.0)
    pts = np.array(ax.points)
    assert b.x_min < pts[:, 0].min() and b.x_max >= 20.0
    assert b.y_min < pts[:, 1].min() and b.y_max > pts[:, 1].max()
    top = float(charts.alt_y(8000.0))
    keys = charts.key_points(10.0, top, float(charts.alt_y(0.0)) - top, 3)
    assert all(b.y_min < y < top for _, y in keys)


def test_profile_key_entries_stay_a_label_apart_in_a_fast_wind() -> None:
    """A 70 m/s speed chart is fitted to its view by its width: the key's entries are
    still about a label's height (18 px) apart in the nominal view, as in a slow one."""
    from ground.viz import blueprint
    vw = 1920.0 * blueprint.COLUMN_SHARES[2] / sum(blueprint.COLUMN_SHARES) / 2.0
    vh = 1040.0 * blueprint.VIEWPORT_HEIGHT_SHARE * 3.0 / 5.0
    assert vw / vh == pytest.approx(charts.PROFILE_VIEW_ASPECT, abs=0.005)
    for x_max in (10.0, 30.0, 70.0):
        b = charts.profile_bounds(0.0, 15000.0 if x_max > 30 else 3000.0, x_max, 1.0, 3)
        px = min(vw / (b.x_max - b.x_min), vh / (b.y_max - b.y_min))   # px per unit
        top = float(charts.alt_y(15000.0 if x_max > 30 else 3000.0))
        keys = charts.key_points(0.62 * x_max, top, -top, 3, x_max)
        assert (keys[1][1] - keys[0][1]) * px >= 17.0
        assert all(b.y_min < y < top for _, y in keys)


def test_hodograph_bounds_hold_the_s() -> None:
    """The S is drawn from its point down, under the outer ring: inside the bounds."""
    for speed in (4.0, 12.0, 70.0):
        ax = charts.hodograph_axes(speed)
        top = charts.nice_top(speed, 5.0 if speed <= 20.0 else 10.0)
        x, y = ax.points[ax.labels.index("S")]
        box = charts.label_box(x, y, "S", top)
        assert box[2] > top and box[3] <= charts.hodograph_bounds(speed).y_max


def test_hodograph_rings() -> None:
    ax = charts.hodograph_axes(23.0)                 # up to 30 m/s: 5, 10, 15, 20, 30
    rings = [lab for lab in ax.labels if lab.endswith("m/s")]
    assert rings == ["5 m/s", "10 m/s", "15 m/s", "20 m/s", "30 m/s"]
    r = np.hypot(ax.strips[0][:, 0], ax.strips[0][:, 1])
    assert r == pytest.approx(5.0)


def test_km_labels_along_a_profile() -> None:
    alt = np.arange(25.0, 3000.0, 50.0)
    xy = np.column_stack([alt / 100.0, -alt])
    pts, labels = charts.km_labels(alt, xy)
    assert labels == ["1 km", "2 km"]          # the whole km inside 25-2975 m
    assert pts[0] == (pytest.approx(9.75), pytest.approx(-975.0))   # the level nearest 1 km


def test_hodograph_labels_do_not_stack_in_a_steady_wind() -> None:
    """A constant wind puts every level on one point: one label says so, not one per km."""
    alt = np.arange(125.0, 3100.0, 50.0)
    xy = charts.hodograph_points(np.full(alt.size, 10.0), np.zeros(alt.size))
    pts, labels = charts.km_labels(alt, xy, min_spacing=1.5)
    assert labels == []
    ends, names = charts.hodograph_ends(alt, xy, min_spacing=1.5)
    assert names == ["0.1-3.1 km (all levels here)"] and len(ends) == 1
    # a turning wind: both ends, and the km labels between
    xy2 = charts.hodograph_points(np.linspace(0.0, 10.0, alt.size), np.linspace(0, 5, alt.size))
    ends, names = charts.hodograph_ends(alt, xy2, min_spacing=1.5)
    assert names == ["bottom 0.1 km", "top 3.1 km"]
    assert charts.km_labels(alt, xy2, min_spacing=1.5)[1] == ["1 km", "2 km"]
    # out and back (the sinusoid scenario's 10 -> 14 -> 10 m/s): the ends meet, the levels
    # between do not - not "all levels here" (seen so in the viewer)
    xy3 = charts.hodograph_points(10.0 + 4.0 * np.sin(np.linspace(0.0, np.pi, alt.size)),
                                  np.zeros(alt.size))
    assert charts.hodograph_ends(alt, xy3, min_spacing=1.5)[1] == ["bottom 0.1 and top 3.1 km"]
    # a profile down to a few metres below sea level (a sonde landed in the sea, its GPS
    # altitude -12 m) reads 0.0 km, not -0.0; one below -50 m is negative
    assert charts.hodograph_ends(alt - 137.0, xy2)[1] == ["bottom 0.0 km", "top 2.9 km"]
    assert charts.hodograph_ends(alt - 200.0, xy2)[1] == ["bottom -0.1 km", "top 2.9 km"]


def test_hodograph_labels_keep_clear_of_the_compass_letters() -> None:
    """A steady 10 m/s from the west puts every level on the east axis at 10 m/s, where its
    28-character label, drawn centred on the point, ran over the "E" of a 15 m/s chart (seen
    in the viewer: tools.viewer_shots --groups). Its anchor moves along the axis just far
    enough to clear the letter's box, or a line down where that is too far; a label with
    room keeps its point; two labels at one point do not cover each other."""
    top = 15.0
    axes = charts.hodograph_axes(top)
    taken = [charts.label_box(*p, t, top) for p, t in zip(axes.points, axes.labels,
                                                          strict=True)]
    e_box = taken[axes.labels.index("E")]
    text = "0.1-3.1 km (all levels here)"
    assert charts.label_box(10.0, 0.0, text, top)[1] > e_box[0]      # as it was: over the E
    (x, y), = charts.label_anchors([(10.0, 0.0)], [text], top, taken)
    box = charts.label_box(x, y, text, top)
    assert not charts._overlap(box, e_box) and box[0] >= charts.hodograph_bounds(top).x_min
    line = charts.LABEL_HEIGHT * top
    assert abs(x - 10.0) <= charts.LABEL_REACH * top + 1e-9 and y in (0.0, -line, line)
    assert (x, y) != (10.0, 0.0)
    assert charts.label_anchors([(-2.0, 6.0)], ["bottom 0.1 km"], top, taken) == [(-2.0, 6.0)]
    a, b = charts.label_anchors([(0.0, 5.0), (0.0, 5.0)], ["1 km", "2 km"], top, taken)
    assert not charts._overlap(charts.label_box(*a, "1 km", top),
                               charts.label_box(*b, "2 km", top))
    # no room within reach: the kept label stays on its point, the other is left out
    wide = ["x" * 80, "y" * 80]          # wider than the chart
    assert charts.label_anchors([(1.0, 1.0), (1.0, 1.0)], wide, top, keep=1) == [(1.0, 1.0),
                                                                                 None]


def test_hodograph_segments_are_coloured_by_their_mean_height() -> None:
    segs, mid = charts.hodograph_segments(np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]),
                                          [300.0, 100.0, 200.0])
    assert segs.shape == (2, 2, 2)
    assert segs[0].tolist() == [[3.0, 4.0], [5.0, 6.0]]        # 100 m -> 200 m first
    assert mid.tolist() == [150.0, 250.0]


def test_altitude_colours_span_the_ramp() -> None:
    # ends: matplotlib viridis at 0 and 1, (68, 1, 84) and (253, 231, 37)
    c = style.altitude_colors(np.array([345.0, 345.0 + style.COLOR_TOP_M, 1e6, np.nan]), 345.0)
    assert c.dtype == np.uint8
    assert c[0].tolist() == [68, 1, 84]
    assert c[1].tolist() == [253, 231, 37]
    assert c[2].tolist() == [253, 231, 37]              # clamped
    assert c[3].tolist() == list(style.AXIS_COLOR)      # unknown: grey


@settings(max_examples=100, deadline=None)
@given(hs.lists(hs.floats(-500.0, 20000.0), min_size=2, max_size=50))
def test_altitude_colours_are_monotone_in_the_ramp(alts) -> None:
    """Higher is never 'earlier' on the ramp: the green channel of viridis rises
    monotonically from 1 to 231, so it orders the colours."""
    a = np.sort(np.array(alts))
    g = style.altitude_colors(a, 0.0)[:, 1].astype(int)
    assert np.all(np.diff(g) >= 0)


@pytest.mark.parametrize(("sid", "part"), [("1", "1"), ("127.0.0.1:40001", "127.0.0.1\\:40001"),
                                           ("/dev/pts/3", "\\/dev\\/pts\\/3"), ("", "_")])
def test_sonde_ids_as_entity_path_parts(sid, part) -> None:
    # Rerun's own escaping (rr.escape_entity_path_part): distinct ids stay distinct
    assert style.sonde_part(sid) == part


def test_long_sonde_ids_are_cut_and_hashed() -> None:
    a, b = "x" * 100, "x" * 99 + "y"
    pa, pb = style.sonde_part(a), style.sonde_part(b)
    assert len(pa) == style.MAX_ID_CHARS and pa != pb
    assert pa.startswith("x" * 55 + "-")


def test_the_height_ramp_spans_the_flight() -> None:
    """The even km above the first fix, at least 2 km (a 10,000 ft release: 4 km; the
    25,000 ft g12_25k: 8 km; a dropsonde from 14.5 km: 16 km), so that neither a low flight
    nor a high one is all one colour."""
    assert style.color_top_m(3050.0) == 4000.0
    assert style.color_top_m(7620.0) == 8000.0
    assert style.color_top_m(300.0) == 2000.0
    assert style.color_top_m(14488.0) == 16000.0
    assert style.color_top_m(float("nan")) == style.COLOR_TOP_M
    c = style.altitude_colors(np.array([0.0, 8000.0, 16000.0]), 0.0, 16000.0)
    assert c[0].tolist() == [68, 1, 84] and c[2].tolist() == [253, 231, 37]
    assert c[1].tolist() == [33, 145, 140]                   # viridis at 0.5


@pytest.mark.parametrize(("max_value", "top"), [
    (8.5, 11.0),          # a sonde's descent rate: 0-11, ticks 0 and 10
    (6579.0, 11000.0),    # a CEP90 at release
    (430.0, 1100.0),      # a time to impact: 4.3 intervals of 100 are not labelled
    (23.0, None),         # 2.3 intervals of 10: the viewer's own fit labels 10 and 20
    (300.0, None),
    (0.0, None),
    (float("nan"), None),
])
def test_labelled_top_puts_a_labelled_tick_in_a_series_panel(max_value, top) -> None:
    # the rule measured on Rerun 0.41's screenshots (charts.SERIES_TICKS_LABELLED): ticks at
    # powers of ten, labelled when at most ~3.5 of their intervals fill an 80 pt panel
    got = charts.labelled_top(max_value)
    assert got == (pytest.approx(top) if top is not None else None)
    if got is not None:
        assert got > max_value and got / 10 ** np.floor(np.log10(got)) <= 1.1 + 1e-9
