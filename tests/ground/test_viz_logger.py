"""The Rerun logger: a synthetic drop through the station into a recording, read back with
rerun's own reader (rerun.chunk.RrdReader) and checked entity by entity against what the
station saw - counts, values, timelines, events, the blueprint - and the batching."""

from __future__ import annotations

import math
import subprocess
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from rerun.chunk import RrdReader

from ground.predict import LivePredictor
from ground.station import Station
from ground.synthetic import FlightPlan, fly, mavlink_chunks, merge, nmea_chunks
from ground.viz import style
from ground.viz.logger import REDRAW_DATA_S, RerunLogger
from ground.viz.recording import FlightRecording
from ground.viz.sinks import open_recording, rerun_env, rerun_executable
from physics.wind import ConstantWind

#: the synthetic drop's wind: 8 m/s toward east, 2 m/s toward north (a 8.25 m/s wind from
#: 256 deg: hypot(8, 2) = 8.246, atan2(-8, -2) = 255.96 deg - computed here, not measured)
WIND = (8.0, 2.0)


def read(path: Path) -> dict[str, list]:
    """{entity path: [record batches]} of the recording's data store."""
    out: dict[str, list] = defaultdict(list)
    for ch in RrdReader(path).stream():
        out[ch.entity_path].append(ch.to_record_batch())
    return out


def column(batches: list, name: str, static: bool | None = False) -> list:
    """All values of a component column over the (temporal by default) batches of one
    entity, in time order of the ``fix`` timeline."""
    rows = []
    for rb in batches:
        is_static = "fix" not in rb.schema.names
        if static is not None and is_static != static:
            continue
        if name not in rb.schema.names:
            continue
        seq = rb.column("fix").to_pylist() if "fix" in rb.schema.names else [0] * rb.num_rows
        rows += list(zip(seq, rb.column(name).to_pylist(), strict=True))
    rows.sort(key=lambda r: r[0])
    return [v for _, v in rows]


def event_texts(data: dict[str, list]) -> list[str]:
    """The events' texts in time order, without the time of day that starts each."""
    return [t[0][10:] for t in column(data["/events"], "TextLog:text")]


def nrows(batches: list, static: bool = False) -> int:
    return sum(rb.num_rows for rb in batches if ("fix" not in rb.schema.names) == static)


class Seen:
    """What the station published (an independent subscriber)."""

    def __init__(self) -> None:
        self.updates: list = []

    def __call__(self, u) -> None:
        self.updates.append(u)

    def kind(self, k: str) -> list:
        return [u for u in self.updates if u.kind == k]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 1500 m MAVLink drop at 5 Hz in a constant wind, recorded with predictions."""
    fl = fly(FlightPlan(release_alt_msl_m=1500.0, rate_hz=5.0, ground_msl_m=0.0),
             ConstantWind(*WIND))
    st = Station(ground_msl_m=0.0)
    seen = Seen()
    st.subscribe(seen)
    pred = LivePredictor(st.sonde, ground_msl_m=0.0)
    st.subscribe(pred.observe)
    path = tmp_path_factory.mktemp("viz") / "flight.rrd"
    rec = FlightRecording.start(st, path, predictor=pred, replay=True)
    for c in mavlink_chunks(fl):
        st.feed(c)
    st.finish()
    rec.close()
    return {"path": path, "station": st, "seen": seen, "pred": pred, "flight": fl,
            "logger": rec.logger, "data": read(path)}


def test_entities_of_a_flight(recorded) -> None:
    data = recorded["data"]
    want = ["/world", "/world/sonde/1/position", "/world/sonde/1/velocity",
            "/world/sonde/1/wind", "/world/sonde/1/wind_profile", "/world/sonde/1/release",
            "/world/sonde/1/landing", "/world/sonde/1/predicted", "/map/sonde/1/position",
            "/map/sonde/1/release", "/map/sonde/1/landing", "/map/sonde/1/predicted",
            "/map/sonde/1/predicted_path", "/map/sonde/1/predicted_ellipse",
            "/series/altitude/1", "/series/descent_rate/1", "/series/wind_speed/1/live",
            "/series/wind_speed/1/smoothed", "/series/wind_from/1/live",
            "/series/wind_from/1/smoothed", "/series/link/1", "/series/link/1/gap",
            "/series/impact/1", "/profile/speed/1/live", "/profile/speed/1/smoothed",
            "/profile/direction/1/live", "/profile/direction/1/smoothed",
            "/hodograph/1/live", "/hodograph/1/smoothed", "/profile/speed/axes",
            "/hodograph/axes", "/events",
            # what makes it readable: the latest prediction, the ellipses kept, the map's
            # scale and key, the 3-D axes, the shaded sigma, the grid, the charts' keys
            "/map/sonde/1/predicted_latest", "/map/sonde/1/predicted_ellipses", "/map/scale",
            "/key/map", "/world/axes", "/world/axes/labels", "/profile/speed/1/live_sigma",
            "/profile/direction/1/live_sigma", "/profile/speed/grid", "/profile/speed/key",
            "/hodograph/1/smoothed_ends", "/hodograph/1/smoothed_labels"]
    missing = [p for p in want if p not in data]
    assert not missing
    segments = [p for p in data if p.startswith("/world/sonde/1/track/")]
    # one segment per 100 m band crossed (1500 m of descent: 15-16 bands) plus the level
    # flight before release, split every 300 points (docs: style.SEGMENT_MAX_POINTS)
    assert 15 <= len(segments) <= 20
    assert len([p for p in data if p.startswith("/map/sonde/1/track/")]) == len(segments)
    # the declared world frame (rerun's ViewCoordinates RIGHT_HAND_Z_UP = [Right, Forward, Up]
    # = x east, y north, z up)
    vc = column(data["/world"], "ViewCoordinates:xyz", static=True)
    assert vc and list(vc[0][0]) == [3, 5, 1]


def test_series_rows_and_values_are_the_stations(recorded) -> None:
    data, seen = recorded["data"], recorded["seen"]
    fixes = seen.kind("fix")
    ests = seen.kind("estimate")
    alt = column(data["/series/altitude/1"], "Scalars:scalars")
    assert len(alt) == len([u for u in fixes if u.epoch.alt_msl_m is not None])
    assert [a[0] for a in alt] == pytest.approx([u.epoch.alt_msl_m for u in fixes
                                                 if u.epoch.alt_msl_m is not None])
    spd = column(data["/series/wind_speed/1/live"], "Scalars:scalars")
    assert len(spd) == len(ests)
    for (s, hi, lo), u in zip(spd[::50], ests[::50], strict=True):
        e = u.estimate
        sig = math.hypot(e.sigma_e_ms, e.sigma_n_ms) / math.sqrt(2)
        assert s == pytest.approx(e.wind_speed_ms)
        assert hi == pytest.approx(e.wind_speed_ms + sig)
        assert lo == pytest.approx(max(e.wind_speed_ms - sig, 0.0))
    # the estimates converge to the true wind (speed 8.246 m/s, from 255.96 deg)
    tail = np.array([s[0] for s in spd[len(spd) // 3:]])
    assert abs(np.median(tail) - math.hypot(*WIND)) < 0.3
    frm = np.array([f[0] for f in column(data["/series/wind_from/1/live"], "Scalars:scalars")])
    assert abs(np.median(frm[len(frm) // 3:]) - math.degrees(math.atan2(-8.0, -2.0)) % 360) < 3
    sm = column(data["/series/wind_speed/1/smoothed"], "Scalars:scalars")
    smoothed = recorded["station"].sondes["1"].smoothed
    assert len(sm) == len(smoothed)
    assert [v[0] for v in sm] == pytest.approx([x.wind_speed_ms for x in smoothed])
    # descent rate = minus the filter's climb rate
    dr = column(data["/series/descent_rate/1"], "Scalars:scalars")
    assert [v[0] for v in dr[::40]] == pytest.approx([-u.estimate.climb_ms for u in ests[::40]])


def test_timelines(recorded) -> None:
    data, seen = recorded["data"], recorded["seen"]
    rbs = [rb for rb in data["/series/altitude/1"] if "fix" in rb.schema.names]
    assert all({"time_utc", "fix", "rx_time"} <= set(rb.schema.names) for rb in rbs)
    utc = sorted(t.timestamp() for rb in rbs for t in rb.column("time_utc").to_pylist())
    want = sorted(u.time_utc_s for u in seen.kind("fix"))
    assert utc == pytest.approx(want, abs=1e-6)
    seq = sorted(s for rb in rbs for s in rb.column("fix").to_pylist())
    assert seq == list(range(len(want)))          # one fix index per accepted fix
    rx = sorted(ns * 1e-9 for rb in rbs for ns in rb.column("rx_time").cast("int64").to_pylist())
    first_rx = seen.updates[0].rx_time_s
    assert rx == pytest.approx(sorted(u.rx_time_s - first_rx for u in seen.kind("fix")),
                               abs=1e-6)


def test_positions_in_the_world_frame(recorded) -> None:
    data, seen = recorded["data"], recorded["seen"]
    pos = column(data["/world/sonde/1/position"], "Points3D:positions")
    fixes = [u for u in seen.kind("fix") if u.epoch.has_position]
    assert len(pos) == len(fixes)
    first, last = fixes[0].epoch, fixes[-1].epoch
    # the origin is the first fix, z = 0 at the ground (0 m MSL here)
    assert pos[0][0][:2] == pytest.approx([0.0, 0.0], abs=1e-6)
    e, n, u = pymap3d.geodetic2enu(last.lat_deg, last.lon_deg, last.alt_msl_m,
                                   first.lat_deg, first.lon_deg, 0.0)
    assert pos[-1][0] == pytest.approx([e, n, u], abs=0.01)
    # the drop drifts downwind: east of the release by about wind x descent time
    fl = recorded["flight"]
    assert pos[-1][0][0] > 0.5 * WIND[0] * fl.impact_t_s
    vel = column(data["/world/sonde/1/velocity"], "Arrows3D:vectors")
    assert len(vel) == len([u for u in fixes if u.epoch.speed_ms is not None])


def test_events_log(recorded) -> None:
    """Events are timed rows (a static one would hide every later one in the viewer), each
    with its UTC time of day first."""
    data = recorded["data"]
    assert nrows(data["/events"], static=True) == 0
    texts = [t[0] for t in column(data["/events"], "TextLog:text")]
    levels = [v[0] for v in column(data["/events"], "TextLog:level")]
    assert all(len(t) > 10 and t[2] == ":" and t[5] == ":" for t in texts)
    texts = [t[10:] for t in texts]
    joined = "\n".join(texts)
    assert "world frame: ENU metres about" in joined
    assert "sonde 1 heard (mavlink)" in joined
    assert any(t.startswith("sonde 1: release at ") for t in texts)
    assert any(t.startswith("sonde 1: landing at ") for t in texts)
    assert "smoothed profile ready" in joined
    assert "first landing prediction" in joined
    assert set(levels) <= {"INFO", "WARN"}


def test_predictions_converge_on_the_map(recorded) -> None:
    data, pred = recorded["data"], recorded["pred"]
    s = pred.sondes["1"]
    pts = data["/map/sonde/1/predicted"]
    last = column(pts, "GeoPoints:positions")[-1]
    assert len(last) == min(len(s.predictions), 500)
    assert last[-1] == pytest.approx([s.predictions[-1].lat_deg, s.predictions[-1].lon_deg])
    imp = column(data["/series/impact/1"], "Scalars:scalars")
    assert len(imp) == len(s.predictions)
    assert [v[0] for v in imp] == pytest.approx([p.cep90_m for p in s.predictions])
    # the uncertainty shrinks as the sonde comes down
    assert imp[-1][0] < imp[0][0]


def test_profile_charts_match_the_station(recorded) -> None:
    """The smoothed profile drawn is the station's (profile.csv's rows): the line through the
    converged bins and the dots of the others, together every bin once."""
    data, st = recorded["data"], recorded["station"]
    rows = st.sondes["1"].smoothed_rows
    strips = column(data["/profile/speed/1/smoothed"], "LineStrips2D:strips")[-1]
    dots = column(data["/profile/speed/1/smoothed_unconverged"], "Points2D:positions")[-1]
    xy = np.array(sorted([tuple(p) for s in strips for p in s] + [tuple(p) for p in dots],
                         key=lambda p: -p[1]))
    # chart units: x = m/s, y = -altitude / 125 m (ground.viz.style.PROFILE_ALT_UNIT_M)
    assert xy[:, 0] == pytest.approx([r.wind_speed_ms for r in rows], abs=1e-4)
    assert xy[:, 1] == pytest.approx([-r.alt_msl_m / style.PROFILE_ALT_UNIT_M for r in rows],
                                     abs=1e-4)
    assert len(dots) == sum(r.sigma_ms > 1.0 for r in rows)   # PredictConfig.max_sigma_ms
    # the hodograph: segments between neighbouring converged bins, bottom to top (an
    # unconverged bin is the release transient, not wind)
    segs = column(data["/hodograph/1/smoothed"], "LineStrips2D:strips")[-1]
    hodo = np.array([segs[0][0]] + [s[1] for s in segs])
    conv = [r for r in rows if r.sigma_ms <= 1.0]
    assert hodo[:, 0] == pytest.approx([r.wind_e_ms for r in conv], abs=1e-4)
    assert hodo[:, 1] == pytest.approx([-r.wind_n_ms for r in conv], abs=1e-4)
    # the live profile's +-1 sigma: one bar per converged bin, v - sigma to v + sigma
    live = st.sondes["1"].live_bins.rows()
    bars = column(data["/profile/speed/1/live_sigma"], "LineStrips2D:strips")[-1]
    ok = [r for r in live if r.sigma_ms <= 1.0]
    assert len(bars) == len(ok)
    assert [b[1][0] - b[0][0] for b in bars] == pytest.approx(
        [min(r.wind_speed_ms + r.sigma_ms, 10.0) - max(r.wind_speed_ms - r.sigma_ms, 0.0)
         for r in ok], abs=1e-4)


def test_chart_extents_are_the_converged_bins(recorded) -> None:
    """The speed axis and the hodograph's rings reach the converged bins' fastest wind
    (8.25 m/s: 10), not the release transient's speed the first profiles hold (before
    any bin converged): the extent only grows, so it would squash the whole flight."""
    data, lg = recorded["data"], recorded["logger"]
    assert lg._axes_extent[2] == 10.0
    rings = [lab for lab in column(data["/hodograph/axes/labels"], "Points2D:labels")[-1]
             if lab.endswith("m/s")]
    assert rings == ["5 m/s", "10 m/s"]


def test_series_panels_get_a_labelled_y_range_from_their_data(recorded) -> None:
    """The descent-rate, CEP90 and time-to-impact panels run from 0 to a top that shows a
    labelled tick (charts.labelled_top of the largest value logged: the viewer labels none
    but 0 in them otherwise), the wind direction 0-360 deg; the others keep the viewer's
    fit."""
    from ground.viz import blueprint, charts

    lg, st = recorded["logger"], recorded["station"]
    plan = lg.plan()
    views = dict(zip((v.title for v in style.SERIES_VIEWS), plan.series_tops, strict=True))
    sid = next(iter(st.sondes))
    rates = [-r for r in lg.series_max[style.series("descent_rate", sid)]]
    assert views["descent rate (m/s)"] == charts.labelled_top(-min(rates))
    impact = lg.series_max[style.series("impact", sid)]
    assert views["predicted landing: CEP90 (m)"] == charts.labelled_top(impact[0])
    assert views["predicted landing: time to impact (s)"] == charts.labelled_top(impact[1])
    # the tracked maximum is the predictor's own largest time to impact
    assert impact[1] == pytest.approx(max(p.time_to_impact_s for p in
                                          recorded["pred"].sondes[sid].predictions))
    bp = blueprint.flight_blueprint(plan)
    series = {v.name: v for v in _views(bp.root_container) if hasattr(v, "properties")
              and "ScalarAxis" in (v.properties or {})}
    ranges = {str(name): series[name].properties["ScalarAxis"].range.as_arrow_array()
              .to_pylist()[0] for name in series}
    assert ranges["wind from (deg): orange live, pale +-1 sigma, blue smoothed"] == [0.0, 360.0]
    for title, top in views.items():
        if top is not None:
            assert ranges[title] == [0.0, top]
    assert "altitude (m MSL)" not in ranges


def _views(node):  # noqa: ANN001, ANN202 - a blueprint container or view
    yield node
    for child in getattr(node, "contents", None) or []:
        if not isinstance(child, str):
            yield from _views(child)


def test_unconverged_bins_set_no_extent_and_no_hodograph(tmp_path) -> None:
    """A first live profile whose bins have all still the aircraft's speed (sigma over the
    limit, as a real drop's from 14 km) neither widens the charts nor draws a hodograph."""
    from types import SimpleNamespace
    st = Station(ground_msl_m=0.0)
    rec = FlightRecording.start(st, tmp_path / "f.rrd", replay=True)
    lg = rec.logger
    fl = fly(FlightPlan(release_alt_msl_m=1500.0, rate_hz=5.0, ground_msl_m=0.0),
             ConstantWind(*WIND))
    for c in list(mavlink_chunks(fl))[:40]:
        st.feed(c)
    sv = next(iter(lg.sondes.values()))
    rows = [SimpleNamespace(alt_msl_m=1400.0 + 50.0 * i, wind_speed_ms=70.0,
                            wind_from_deg=200.0, sigma_ms=9.0, wind_e_ms=24.0,
                            wind_n_ms=66.0) for i in range(3)]
    lg._profile_charts(sv, rows, "live", style.LIVE_COLOR, lg._ctx(None, None))
    assert lg._axes_extent is not None and lg._axes_extent[2] == 5.0
    rec.close()
    data = read(tmp_path / "f.rrd")
    assert not any(p.startswith(f"/hodograph/{style.sonde_part(sv.id)}") for p in data)


def test_blueprint_is_stored(recorded) -> None:
    """One blueprint store (the file opens with it whatever order the optimiser writes),
    whose latest layout fits the flight: views by kind, the time panel following the data
    on time_utc, the map zoomed to what it shows, no title promising a CARP."""
    r = RrdReader(recorded["path"])
    (bp,) = r.blueprints()
    latest: dict[tuple[str, str], tuple[int, object]] = {}
    for ch in r.stream(store=bp):
        rb = ch.to_record_batch()
        t = rb.column("blueprint").to_pylist() if "blueprint" in rb.schema.names \
            else [0] * rb.num_rows
        for name in (n for n in rb.schema.names if ":" in n):       # components
            for ti, v in zip(t, rb.column(name).to_pylist(), strict=True):
                key = (ch.entity_path, name)
                if v is not None and (key not in latest or ti >= latest[key][0]):
                    latest[key] = (ti, v)

    def values(component: str) -> dict[str, object]:
        return {e: v[1] for (e, c), v in latest.items() if c == component}

    kinds = Counter(v[0] if isinstance(v, list) else v
                    for v in values("ViewBlueprint:class_identifier").values())
    assert kinds == {"3D": 1, "Map": 1, "TextLog": 1, "TimeSeries": 8, "2D": 4}
    assert list(values("TimePanelBlueprint:timeline").values()) in (["time_utc"],
                                                                    [["time_utc"]])
    play = values("TimePanelBlueprint:play_state")
    assert [v[0] if isinstance(v, list) else v for v in play.values()] == [3]   # Following
    zoom = values("MapZoom:zoom")
    plan = recorded["logger"].plan()
    assert [v[0] if isinstance(v, list) else v for v in zoom.values()] == \
        [pytest.approx(plan.map_zoom)]
    names = [v[0] if isinstance(v, list) else v for v in values("ViewBlueprint:display_name")
             .values()]
    map_title = next(n for n in names if n.startswith("map"))
    assert "CARP" not in map_title and "target" not in map_title


def test_recording_verifies_with_the_rerun_cli(recorded) -> None:
    exe = rerun_executable()
    assert exe is not None
    r = subprocess.run([exe, "rrd", "verify", str(recorded["path"])], env=rerun_env(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    # a truncated copy fails (the footer is what a complete recording ends with)
    cut = recorded["path"].with_name("cut.rrd")
    cut.write_bytes(recorded["path"].read_bytes()[:-1000])
    r = subprocess.run([exe, "rrd", "verify", str(cut)], env=rerun_env(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    # optimised when closed: nothing left for `rerun rrd optimize` to merge
    r = subprocess.run([exe, "rrd", "stats", str(recorded["path"])], env=rerun_env(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "unoptimized" not in (r.stdout + r.stderr)


def test_every_row_is_on_time_utc(recorded) -> None:
    """Every temporal chunk carries time_utc on every row beside fix and rx_time (a row
    without it is invisible on the timeline the recording opens on); static data only on
    entities where nothing changes."""
    static = set()
    for ch in RrdReader(recorded["path"]).stream():
        if ch.is_static:
            static.add(ch.entity_path)
            continue
        rb = ch.to_record_batch()
        assert {"time_utc", "fix", "rx_time"} <= set(ch.timeline_names), ch.entity_path
        assert rb.column("time_utc").null_count == 0, ch.entity_path
    temporal = {ch.entity_path for ch in RrdReader(recorded["path"]).stream()
                if not ch.is_static}
    # what is static: the world frame, series names and colours, the sonde's markers' looks
    # (and Rerun's own recording properties)
    assert "/events" not in static
    assert all(p in ("/world", "/__properties")
               or p.startswith(("/series/", "/world/sonde/", "/map/sonde/")) for p in static), \
        static
    # and nothing static is also drawn over time (static data would hide it)
    clash = {p for p in static & temporal if not p.startswith(("/series/", "/world/sonde/",
                                                                "/map/sonde/"))}
    assert not clash


def _times(batches: list, timeline: str = "time_utc") -> list[float]:
    return sorted(t.timestamp() for rb in batches if timeline in rb.schema.names
                  for t in rb.column(timeline).to_pylist())


def test_redrawn_at_least_every_15_s_of_flight(recorded) -> None:
    """A replay (rows flushed by count) still redraws the predictions, the live profile and
    the hodograph every 15 s of flight (ground.viz.logger.REDRAW_DATA_S), so scrubbing the
    file replays the flight; the smoothed profile appears at the landing."""
    assert REDRAW_DATA_S == 15.0
    data, seen = recorded["data"], recorded["seen"]
    (rel,) = seen.kind("release")
    (land,) = seen.kind("landing")
    for ent in ("/profile/speed/1/live", "/hodograph/1/live"):
        # from the first estimate after the release (the filter's warm-up) to the landing
        t = [x for x in _times(data[ent]) if rel.time_utc_s <= x <= land.time_utc_s]
        assert t[0] - rel.time_utc_s < 10.0 + REDRAW_DATA_S        # warm-up + one interval
        gaps = np.diff([*t, land.time_utc_s])
        assert gaps.max() <= REDRAW_DATA_S + 1.0, (ent, gaps.max())   # + a 5 Hz data step
    # the predictions: each redraw at the latest prediction's time, from the first on, at
    # least every 30 s of flight (the predictor itself makes one every few seconds)
    first = min(_times(data["/series/impact/1"]))
    t = [x for x in _times(data["/map/sonde/1/predicted"]) if x <= land.time_utc_s]
    assert t[0] == pytest.approx(first)
    assert np.diff([first, *t, land.time_utc_s]).max() <= 30.0
    for ent in ("/profile/speed/1/smoothed", "/hodograph/1/smoothed"):
        assert _times(data[ent]) == [pytest.approx(land.time_utc_s)]


def test_rows_go_out_as_columns(recorded) -> None:
    """The cost design: per-fix data travel as columns, so single log calls are a small
    fraction of the rows (docs/rerun-fly.md, Cost)."""
    c = recorded["logger"].counters
    fixes = len(recorded["seen"].kind("fix"))
    assert c["rows"] > 5 * fixes
    # single calls: what is redrawn whole (about 15 entities per redraw, one redraw per 10 s
    # of flight), not one per fix
    assert c["log_calls"] < 20 * c["redraws"] + 100
    assert c["redraws"] < 2 * recorded["flight"].impact_t_s / 10.0


def test_flush_interval_with_an_injected_clock(tmp_path) -> None:
    """Live: a flush once ``flush_interval_s`` of wall time passed (plus at release, landing,
    smoothing); replay: by row count only."""
    fl = fly(FlightPlan(release_alt_msl_m=600.0, rate_hz=5.0), ConstantWind(*WIND))
    chunks = mavlink_chunks(fl)
    wall = {"t": 0.0}
    for interval in (0.1, None):
        st = Station(ground_msl_m=0.0)
        view = open_recording(tmp_path / f"f{interval}.rrd")
        lg = RerunLogger(view.rec, st, flush_interval_s=interval, max_rows=400,
                         wall_clock=lambda: wall["t"])
        times: list[float] = []
        flush = lg.flush

        def timed(flush=flush, times=times) -> None:
            times.append(wall["t"])
            flush()

        lg.flush = timed  # type: ignore[method-assign]
        lg.attach()
        for c in chunks:
            wall["t"] += 0.03              # 30 ms of wall time per chunk
            st.feed(c)
        st.finish()
        lg.close()
        view.close()
        gaps = np.diff(times)
        if interval is not None:
            # never sooner than the interval but for the urgent ones (release, landing and
            # smoothing each flush before and after; close once), never later than the
            # interval plus one chunk while data flow
            assert (gaps < interval - 1e-9).sum() <= 7
            assert gaps[:-3].max() <= interval + 0.03 + 1e-9
        else:
            # rows buffered per chunk: altitude, gap, position (a fix) and three series and
            # a wind arrow (an estimate): at most 7, flushed by 400, plus the 7 urgent ones
            assert len(times) <= len(chunks) * 7 / 400 + 7
def test_two_sondes_and_their_ids(tmp_path) -> None:
    """A MAVLink and an NMEA sonde on one station: each gets its own entities; the NMEA
    sonde's id (its UDP peer) is escaped into one entity path part."""
    a = fly(FlightPlan(release_alt_msl_m=700.0, rate_hz=2.0), ConstantWind(*WIND))
    b = fly(FlightPlan(release_alt_msl_m=900.0, rate_hz=1.0, ref_lon_deg=5.01),
            ConstantWind(*WIND), rng=np.random.default_rng(3))
    chunks = merge(mavlink_chunks(a, 7, peer="10.0.0.2:14550"),
                   nmea_chunks(b, peer="127.0.0.1:40001"))
    st = Station(ground_msl_m=0.0)
    rec = FlightRecording.start(st, tmp_path / "two.rrd", replay=True)
    for c in chunks:
        st.feed(c)
    st.finish()
    rec.close()
    data = read(tmp_path / "two.rrd")
    for part in ("7", "127.0.0.1\\:40001"):
        assert f"/series/altitude/{part}" in data
        assert f"/world/sonde/{part}/landing" in data
    names = column(data["/series/altitude/127.0.0.1\\:40001"], "SeriesLines:names",
                   static=True)
    assert names[0] == ["127.0.0.1:40001: altitude"]


def test_gap_and_fix_loss_are_events(tmp_path) -> None:
    """A 20 s hole in the data is a WARN event and a 20 s spike in the gap series."""
    fl = fly(FlightPlan(release_alt_msl_m=900.0, rate_hz=2.0), ConstantWind(*WIND))
    chunks = mavlink_chunks(fl)
    t_rel = fl.release_utc_s
    kept = [c for c in chunks if not (t_rel + 60.0 <= c.rx_time_s < t_rel + 80.0)]
    st = Station(ground_msl_m=0.0)
    rec = FlightRecording.start(st, tmp_path / "gap.rrd", replay=True)
    for c in kept:
        st.feed(c)
    st.finish()
    rec.close()
    data = read(tmp_path / "gap.rrd")
    texts = event_texts(data)
    gaps = [t for t in texts if "gap in the fixes" in t]
    assert len(gaps) == 1 and gaps[0].startswith("sonde 1: 20.")
    gap = [v[0] for v in column(data["/series/link/1/gap"], "Scalars:scalars")]
    assert max(gap) == pytest.approx(20.5, abs=0.6)     # 2 Hz: 20 s removed + 0.5 s spacing
    assert sorted(gap)[len(gap) // 2] == pytest.approx(0.5)


def test_carp_and_payload_on_the_map(tmp_path) -> None:
    """A CARP kept up to date from the live profile and a full-size payload's predicted
    impact: drawn on the map (target, release point, run-in, ellipses) and in 3-D."""
    from ground.carp import Approach, Payload, Target
    from ground.predict import CarpPlan, PayloadPlan

    fl = fly(FlightPlan(release_alt_msl_m=1200.0, rate_hz=2.0), ConstantWind(*WIND))
    st = Station(ground_msl_m=0.0)
    payload = Payload.from_system("C-9", 112.0)
    target = Target(45.0, 5.05, 0.0)
    pred = LivePredictor(st.sonde, ground_msl_m=0.0, payload=PayloadPlan(payload, delay_s=2.0),
                         carp=CarpPlan(target, Approach(90.0, 130.0, 1000.0), payload,
                                       members=200))
    st.subscribe(pred.observe)
    rec = FlightRecording.start(st, tmp_path / "carp.rrd", predictor=pred, replay=True)
    for c in mavlink_chunks(fl):
        st.feed(c)
    st.finish()
    rec.close()
    assert pred.carp_solution is not None
    data = read(tmp_path / "carp.rrd")
    for p in ("/map/carp/target", "/map/carp/release", "/map/carp/run_in",
              "/map/carp/ground_track", "/map/carp/impact", "/map/carp/ellipse_50",
              "/map/carp/ellipse_90", "/world/carp/target", "/world/carp/release",
              "/map/payload/1/predicted"):
        assert p in data, p
    tgt = column(data["/map/carp/target"], "GeoPoints:positions")[-1]
    assert tgt[0] == pytest.approx([45.0, 5.05])
    rel = column(data["/map/carp/release"], "GeoPoints:positions")[-1]
    sol = pred.carp_solution
    assert rel[0] == pytest.approx([sol.release_lat_deg, sol.release_lon_deg])
    texts = event_texts(data)
    assert any(t.startswith("CARP: release at ") for t in texts)


def test_a_prediction_without_wind_draws_no_ellipse(tmp_path) -> None:
    """The predictor names what made each prediction (``method``): the map key says it, and
    a prediction made before any wind was measured (``no_wind_yet``) is grey with no ellipse
    (an ellipse would promise an accuracy it does not have)."""
    fl = fly(FlightPlan(release_alt_msl_m=600.0, rate_hz=2.0), ConstantWind(*WIND))
    st = Station(ground_msl_m=0.0)
    pred = LivePredictor(st.sonde, ground_msl_m=0.0)
    st.subscribe(pred.observe)
    rec = FlightRecording.start(st, tmp_path / "nowind.rrd", replay=True)
    lg = rec.logger
    lg.attach()
    made = []

    def keep(u) -> None:
        made.append(u)
        lg.observe_prediction(u)

    pred.subscribe(keep)
    for c in mavlink_chunks(fl):
        st.feed(c)
    st.finish()
    rec.close()
    data = read(tmp_path / "nowind.rrd")
    sonde = [u for u in made if u.kind == "sonde_impact"]
    # the predictor's own first predictions, made before any wind was measured
    n = next(i for i, u in enumerate(sonde) if u.prediction.method != "no_wind_yet")
    assert n >= 1
    first = sonde[0].prediction.time_utc_s
    rows = [(t, rb) for rb in data["/map/sonde/1/predicted_ellipse"]
            for t in rb.column("time_utc").to_pylist()]
    assert rows and min(t.timestamp() for t, _ in rows) >= first
    # at the first predictions the ellipse is cleared (none drawn), later ones draw it
    ring = column(data["/map/sonde/1/predicted_ellipse"], "GeoLineStrings:line_strings")
    assert ring[-1] is not None and len(ring[-1][0]) > 10
    grey = int.from_bytes(bytes((*style.NO_WIND_COLOR, 255)), "big")
    cloud = column(data["/map/sonde/1/predicted"], "GeoPoints:colors")[-1]
    assert cloud[:n] == [grey] * n and grey not in cloud[n:]
    # no ellipse of theirs is kept either: the kept ones are centred on later predictions
    firsts = {(round(u.prediction.lat_deg, 7), round(u.prediction.lon_deg, 7))
              for u in sonde[:n]}
    kept = lg.sondes["1"].ellipse_history
    assert kept and not {(round(e.lat_deg, 7), round(e.lon_deg, 7)) for e in kept} & firsts
    keys = [t for t in column(data["/key/map"], "Points2D:labels")]
    assert any("no wind yet" in lab for k in keys for lab in k)
    then = sonde[n].prediction.method     # the method that took over once wind was measured
    # the methods one per line, in the order they took over
    assert any(k[k.index("  1. no_wind_yet") + 1] == f"  2. {then}" for k in keys
               if "  1. no_wind_yet" in k)


def test_the_map_title_names_the_carp_only_when_there_is_one(tmp_path) -> None:
    from ground.viz.blueprint import ViewPlan, map_title

    assert "CARP" not in map_title(ViewPlan())
    assert map_title(ViewPlan(carp=True)).endswith("target, CARP")
    assert "payload" in map_title(ViewPlan(payload=True))


def test_events_before_the_first_utc_wait_for_it(tmp_path) -> None:
    """A sonde heard before its first fix (no UTC yet) is an event at the first UTC, not a
    row missing from the time_utc timeline."""
    fl = fly(FlightPlan(release_alt_msl_m=400.0, rate_hz=2.0), ConstantWind(*WIND))
    st = Station(ground_msl_m=0.0)
    rec = FlightRecording.start(st, tmp_path / "early.rrd", replay=True)
    seen = Seen()
    st.subscribe(seen)
    for c in mavlink_chunks(fl):
        st.feed(c)
    st.finish()
    rec.close()
    heard = seen.kind("sonde")[0]
    assert heard.time_utc_s is None                     # MAVLink: heard before any fix
    data = read(tmp_path / "early.rrd")
    rows = [(t.timestamp(), txt[0]) for rb in data["/events"]
            for t, txt in zip(rb.column("time_utc").to_pylist(),
                              rb.column("TextLog:text").to_pylist(), strict=True)]
    t_heard = next(t for t, txt in rows if "heard" in txt)
    assert t_heard == pytest.approx(seen.kind("fix")[0].time_utc_s)


def test_the_3d_scale_keeps_its_labels_apart_and_the_landing_leaves_the_sonde_s(
        recorded) -> None:
    """What a person saw in the 3-D view (screenshots of the shipped flights): the height
    labels stood at the corner where the north arrow's label met them in the eye's view,
    and the landing's label was printed over the sonde's. Now the arrows' tips say only
    which way, the corner how far, the height axis stands at the north tip (at most six
    labels) and the landing point has no label (the map key names green)."""
    data = recorded["data"]
    labels = column(data["/world/axes/labels"], "Points3D:labels")[-1]
    pos = np.array(column(data["/world/axes/labels"], "Points3D:positions")[-1])
    assert labels[:3] == ["east", "north", "arrows 1 km"]       # a 1500 m drop: 1 km arrows
    heights = labels[3:]
    assert heights and len(heights) <= 6 and all(h.endswith(" km AGL") for h in heights)
    north_tip = pos[1]
    assert np.allclose(pos[3:, :2], north_tip[:2]) and (pos[3:, 2] >= 1000.0).all()
    assert not any(column(data["/world/sonde/1/landing"], "Points3D:labels"))
    assert column(data["/world/sonde/1/landing"], "Points3D:show_labels") == [[False]]
    assert column(data["/world/sonde/1/release"], "Points3D:labels") == [["release"]]


def test_a_long_carry_in_the_aircraft_leaves_the_views_on_the_drop(tmp_path) -> None:
    """A dropsonde rides minutes in its aircraft (the HALO drops of tests/data: 12 min, 60 km
    at 14 km up): the map and the 3-D view were framed on that path, the drop a dot in a
    corner (screenshots of review on D20240811_174332). Once the release is known the track
    before its run-in (style.RUN_IN_S) is cleared at the latest time logged - drawn before
    it, gone after - and the views framed on what stays: the run-in, the descent, the
    predictions."""
    from ground.viz import blueprint
    from ground.viz.framing import GeoBox, map_zoom
    from physics.geodesy import distance_m

    carry_s = 300.0
    fl = fly(FlightPlan(release_alt_msl_m=1500.0, rate_hz=2.0, ground_msl_m=0.0,
                        pre_release_s=carry_s), ConstantWind(*WIND))
    st = Station(ground_msl_m=0.0)
    path = tmp_path / "carry.rrd"
    rec = FlightRecording.start(st, path, replay=True)
    for c in mavlink_chunks(fl):
        st.feed(c)
    st.finish()
    lg = rec.logger
    (sv,) = lg.sondes.values()
    box = lg.geo_box
    plan = lg.plan()
    rec.close()
    e = [x for x in fl.epochs if x.has_position]
    first, rel = e[0], st.sondes["1"].track.release
    # the aircraft flew ~25 km in the 300 s (130 kt plus the wind): none of its start is framed
    assert distance_m(first.lat_deg, first.lon_deg, rel.lat_deg, rel.lon_deg) > 15_000.0
    assert not (box.lat_min <= first.lat_deg <= box.lat_max
                and box.lon_min <= first.lon_deg <= box.lon_max)
    w, h = box.size_m()
    assert max(w, h) < 6_000.0, (w, h)          # the run-in (1.5 km) and the 1500 m drop's drift
    everything = GeoBox.around(np.array([f.lat_deg for f in e]), np.array([f.lon_deg for f in e]))
    assert plan.map_zoom >= map_zoom(everything, *blueprint.map_view_size_pt()) + 2.0
    # in the recording: every map and 3-D track segment ends either cleared or with no point
    # before the run-in; the segments of the early carry were drawn before they were cleared
    data = read(path)
    run_in = rel.time_utc_s - style.RUN_IN_S
    cleared = 0
    for p in (p for p in data if "/sonde/1/track/" in p):
        rows = sorted(((rb.column("time_utc").to_pylist()[i], rb, i) for rb in data[p]
                       for i in range(rb.num_rows)), key=lambda r: r[0])
        last_t, last_rb, i = rows[-1]
        if "Clear:is_recursive" in last_rb.schema.names:
            cleared += 1
            assert len(rows) >= 2 and "Clear:is_recursive" not in rows[0][1].schema.names
        else:
            idx = int(p.rsplit("/s", 1)[1])
            utc = sv.segments[idx][0]
            assert utc[sv.hidden[idx]] >= run_in or math.isnan(utc[sv.hidden[idx]])
    assert cleared >= 2        # map and 3-D: at least one segment of the carry each
