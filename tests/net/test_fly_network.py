"""``chutewind fly --stations 2``: one emulated sonde, two stations behind their own radios
(station 2 loses the sonde for a quarter of its fall), a broker and a hub started by fly; the
merged profile has no gap where station 2 had one, and matches the emulator's truth."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from datetime import datetime
from pathlib import Path

from physics.geodesy import distance_m
from tools.fly_network import profile_bins

REPO = Path(__file__).resolve().parents[2]


def test_two_stations_one_hub_no_gap_where_one_station_had_one(tmp_path) -> None:
    d = tmp_path / "flight"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.pop("DISPLAY", None)
    r = subprocess.run([sys.executable, "-m", "tools.cli", "fly", "--stations", "2",
                        "--speed", "40", "--flight-dir", str(d), "--viewer", "none",
                        "--quiet"], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=240)
    assert r.returncode == 0, r.stderr[-2000:] + r.stdout[-2000:]
    assert "the merged track has no gap where station-2 had one" in r.stdout, r.stdout
    s1 = json.loads((d / "station-1" / "summary.json").read_text())["sondes"][0]
    s2 = json.loads((d / "station-2" / "summary.json").read_text())["sondes"][0]
    hub = json.loads((d / "hub" / "1" / "summary.json").read_text())
    merged = hub["sondes"][0]
    # station 2's outage (fly_network.OUTAGE_START..END of the fall): a gap of tens of s
    assert s2["track"]["gaps"] >= 1 and s2["track"]["longest_gap_s"] > 60.0
    assert merged["track"]["gaps"] == 0 and hub["merge"]["gaps"] == 0
    assert merged["fixes"] >= max(s1["fixes"], s2["fixes"])
    assert merged["landed"] is not None and merged["wind"]["smoothed"]
    # the merged landing is the one sonde's: the same point and moment as station 1's, which
    # heard the whole descent (both are its last fixes before it lay still)
    a, b = merged["landed"], s1["landed"]
    assert distance_m(a["lat_deg"], a["lon_deg"], b["lat_deg"], b["lon_deg"]) <= 5.0, (a, b)
    when = [datetime.fromisoformat(x["time_utc"].replace("Z", "+00:00")) for x in (a, b)]
    assert abs((when[0] - when[1]).total_seconds()) <= 2.0, (a, b)
    assert set(hub["merge"]["stations"]) == {"station-1", "station-2"}
    # every product went on the wire: each station's messages and the hub's merged ones,
    # predictions included (retained PREFIX/STATION/SONDE/prediction, PREFIX/hub/SONDE/...)
    for name in ("station-1", "station-2"):
        pub = json.loads((d / name / "run.json").read_text())["publish"]
        assert pub["errors"] == 0 and pub["last_error"] == "", (name, pub)
        assert pub["refused"] == pub["dropped"] == pub["queued"] == pub["unacked"] == 0, pub
        assert pub["published"] == pub["offered"] - pub["superseded"], (name, pub)
    hub_run = json.loads((d / "hub" / "hub.json").read_text())
    assert hub_run["unpublishable"] == 0, hub_run["last_publish_error"]
    # the latency apart for the first seconds of estimates (the release) and the rest
    phases = hub_run["latency_by_phase"]
    assert phases["first"]["n"] > 0 and phases["after"]["n"] > 0
    assert phases["first"]["n"] + phases["after"]["n"] == hub_run["latency"]["n"]
    assert all(hub_run["published"].get(k, 0) >= 1 for k in ("status", "profile", "prediction"))
    # ... and every one of them at QoS 1 was acknowledged by the broker, none refused
    for k in ("status", "profile", "prediction"):
        assert hub_run["acknowledged"].get(k) == hub_run["published"][k], (k, hub_run)
    assert hub_run["refused"] == {}
    # the merged profile covers every bin either station's does
    bins = {n: profile_bins(p, 50.0) for n, p in (("merged", d / "hub" / "1" / "profile.csv"),
                         ("station-1", d / "station-1" / "profile.csv"),
                         ("station-2", d / "station-2" / "profile.csv"))}
    assert bins["station-2"] < bins["merged"] and bins["station-1"] <= bins["merged"]
    # and it is the wind: against the emulator's truth (c9_10k: 10 m/s from 270)
    line = next(x for x in r.stdout.splitlines() if x.startswith("merged wind error"))
    assert float(line.split("RMS ")[1].split()[0]) < 0.1, line
    assert r.stdout.rstrip().endswith(
        "/ (hub/, station-1/, station-2/, broker/, truth.json)"), r.stdout[-300:]
