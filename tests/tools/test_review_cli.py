"""``chutewind review``: a raw log or a flight folder into a review recording, read back with
rerun's reader; the live estimates as they were beside the smoothed profile; user errors."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from ground.products import build_summary, write_json
from ground.station import Station
from ground.synthetic import FlightPlan, fly, mavlink_chunks
from ground.viz.style import PROFILE_ALT_UNIT_M
from physics.wind import ConstantWind
from protocol.rawlog import RawLogWriter
from tools.cli import main

WIND = (8.0, 2.0)


def read(path: Path) -> dict[str, list]:
    out: dict[str, list] = defaultdict(list)
    for ch in RrdReader(path).stream():
        out[ch.entity_path].append(ch.to_record_batch())
    return out


def scalars(batches: list) -> list[list[float]]:
    rows = []
    for rb in batches:
        if "fix" in rb.schema.names:
            rows += list(zip(rb.column("fix").to_pylist(),
                             rb.column("Scalars:scalars").to_pylist(), strict=True))
    rows.sort(key=lambda r: r[0])
    return [v for _, v in rows]


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """A flight folder as chutewind ground leaves it: raw log, summary (its settings), and a
    truth file with the true wind columns."""
    d = tmp_path_factory.mktemp("flight")
    fl = fly(FlightPlan(release_alt_msl_m=1200.0, rate_hz=5.0, ground_msl_m=20.0),
             ConstantWind(*WIND))
    chunks = mavlink_chunks(fl)
    w = RawLogWriter(d / "raw.cwlog")
    for c in chunks:
        w.append(c)
    w.close()
    st = Station(ground_msl_m=20.0)
    for c in chunks:
        st.feed(c)
    st.finish()
    write_json(build_summary(st), d / "summary.json")
    alt = list(np.arange(1200.0, 19.0, -10.0))
    (d / "truth.json").write_text(json.dumps({"format": "chutewind-truth/1", "wind": {
        "alt_msl_m": alt, "wind_e_ms": [WIND[0]] * len(alt), "wind_n_ms": [WIND[1]] * len(alt)}}))
    return {"dir": d, "station": st}


def test_review_of_a_flight_folder(flight, capsys) -> None:
    d = flight["dir"]
    assert main(["review", str(d)]) == 0
    err = capsys.readouterr().err
    out = d / "review.rrd"
    assert f"-> {out}; open it with: rerun {out}" in err
    assert "landing predictions, landed" in err
    data = read(out)
    st = flight["station"]
    s = st.sondes["1"]
    # the live estimates as they were (the live run's own), the smoothed beside them
    live = scalars(data["/series/wind_speed/1/live"])
    assert len(live) >= len(s.live)
    smoothed = scalars(data["/series/wind_speed/1/smoothed"])
    assert [v[0] for v in smoothed] == pytest.approx([x.wind_speed_ms for x in s.smoothed])
    # the folder's settings were used: the ground at 20 m MSL gives landing predictions
    # (none without a ground elevation) and z = 0 at 20 m MSL in the world frame
    assert "/map/sonde/1/predicted" in data
    assert "/series/impact/1" in data
    # the truth is drawn beside the estimates
    assert "/profile/speed/truth" in data and "/hodograph/truth" in data


def test_a_truth_of_another_flight_is_warned_of(flight, tmp_path, capsys) -> None:
    # the folder's own truth carries no flight times here (nothing to say); a truth whose
    # release and impact are a year before this recording's fixes is another flight's
    st = flight["station"]
    t0 = st.sondes["1"].track.first_fix.time_utc_s
    d = flight["dir"]
    wind = json.loads((d / "truth.json").read_text())["wind"]
    other = tmp_path / "truth.json"
    other.write_text(json.dumps({"format": "chutewind-truth/1", "wind": wind,
                                 "release": {"time_utc_s": t0 - 365 * 86400.0},
                                 "impact": {"time_utc_s": t0 - 365 * 86400.0 + 500.0}}))
    assert main(["review", str(d), "--truth", str(other), "--out",
                 str(tmp_path / "r.rrd")]) == 0
    said = [x for x in capsys.readouterr().err.splitlines() if "another flight" in x]
    assert len(said) == 1 and str(other) in said[0]
    # the same truth at this flight's own times: nothing said
    other.write_text(json.dumps({"format": "chutewind-truth/1", "wind": wind,
                                 "release": {"time_utc_s": t0 + 10.0},
                                 "impact": {"time_utc_s": t0 + 300.0}}))
    assert main(["review", str(d), "--truth", str(other), "--out",
                 str(tmp_path / "r2.rrd")]) == 0
    assert "another flight" not in capsys.readouterr().err


def test_review_of_a_raw_log_with_options(flight, tmp_path, capsys) -> None:
    raw = flight["dir"] / "raw.cwlog"
    out = tmp_path / "r.rrd"
    assert main(["review", str(raw), "--out", str(out), "--bin-m", "100"]) == 0
    err = capsys.readouterr().err
    # a bare raw log brings no settings: no ground elevation, so no predictions
    assert "no landing predictions: the ground elevation is unknown" in err
    data = read(out)
    assert "/map/sonde/1/predicted" not in data
    strips = []
    for rb in data["/profile/speed/1/smoothed"]:
        strips += rb.column("LineStrips2D:strips").to_pylist()
    alts = -np.array(strips[-1][0])[:, 1] * PROFILE_ALT_UNIT_M
    assert np.allclose(np.diff(alts), 100.0)          # 100 m bins asked for


def test_review_is_deterministic(flight, tmp_path) -> None:
    raw = flight["dir"] / "raw.cwlog"
    a, b = tmp_path / "a.rrd", tmp_path / "b.rrd"
    for p in (a, b):
        assert main(["review", str(raw), "--out", str(p), "--ground-msl", "20", "--quiet"]) == 0
    da, db = read(a), read(b)
    assert set(da) == set(db)
    for ent in ("/series/wind_speed/1/live", "/series/altitude/1", "/series/impact/1"):
        assert scalars(da[ent]) == scalars(db[ent])


@pytest.mark.parametrize(("argv", "msg"), [
    (["review", "/nonexistent/raw.cwlog"], "no such raw log or flight folder"),
    (["review", "{tmp}"], "without a raw.cwlog"),
    (["review", "{raw}", "--connect", "http://x"], "--connect needs a rerun+http"),
    (["review", "{raw}", "--connect", "rerun+http://127.0.0.1:1/proxy", "--serve"],
     "choose one"),
    (["review", "{raw}", "--bin-m", "0"], "--bin-m must be"),
    (["review", "{raw}", "--viewer-port", "70000"], "--viewer-port must be 1-65535"),
    (["review", "{raw}", "--out", "{raw}"], "is the input itself"),
])
def test_user_errors_are_one_line(flight, tmp_path, capsys, argv, msg) -> None:
    raw = str(flight["dir"] / "raw.cwlog")
    argv = [a.format(tmp=tmp_path, raw=raw) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("chutewind review: error: ") and msg in err[0]


def test_review_serves_the_recording_until_stopped(flight, tmp_path) -> None:
    """--serve: the web viewer goes on serving the finished recording (on loopback) until
    SIGTERM / Ctrl-C; then it and its server stop."""
    import os
    import subprocess
    import sys
    import time
    import urllib.request

    from protocol.ports import free_port

    web, grpc = free_port(), free_port()
    p = subprocess.Popen([sys.executable, "-m", "tools.cli", "review", str(flight["dir"]),
                          "--out", str(tmp_path / "s.rrd"), "--serve", "--web-port", str(web),
                          "--viewer-port", str(grpc)],
                         env=dict(os.environ, PYTHONPATH=str(Path(__file__).parents[2])),
                         stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        for line in p.stderr:
            if "until Ctrl-C" in line:
                break
            assert time.monotonic() < deadline
        assert f"http://127.0.0.1:{web}/?url=" in line
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as r:
            assert r.status == 200
        p.terminate()
        assert p.wait(30) == 0
    finally:
        if p.poll() is None:
            p.kill()
    from ground.viz.sinks import port_open

    assert not port_open("127.0.0.1", web) and not port_open("127.0.0.1", grpc)
    assert (tmp_path / "s.rrd").stat().st_size > 0


def test_what_the_data_did_not_show_is_said(data_dir, tmp_path, capsys) -> None:
    # review said nothing of damaged sentences or bytes it could not read (ground does)
    src = tmp_path / "damaged.log"
    text = (data_dir / "gpsd" / "ublox-lea-4h.log").read_bytes()
    src.write_bytes(text.replace(b"*", b"*0", 5))        # five bad checksums
    assert main(["review", str(src), "--out", str(tmp_path / "r.rrd")]) == 0
    err = capsys.readouterr().err
    assert ("chutewind review: warning: stream the source: 5 damaged nmea sentences/frames/"
            "lines rejected" in err), err
    noise = tmp_path / "noise.bin"
    noise.write_bytes(bytes(range(256)) * 40)
    assert main(["review", str(noise), "--out", str(tmp_path / "n.rrd")]) == 0
    assert "chutewind review: warning: no telemetry recognised" in capsys.readouterr().err
