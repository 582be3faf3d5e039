"""Hubs as processes on a real broker: the recorded receptions of two drops by three stations
replayed into two prefixes - two hubs sharing ``pair``, one hub alone on ``solo`` - and the
hub serving one of the sondes killed with SIGKILL mid-flight. Its sonde must be served by
the other hub within 5 s (its ``PREFIX/hub/SONDE/status`` names the new hub), and at the end
the survivor's products must be byte-identical to the single hub's."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from ground.net.codec import Kind, decode
from ground.net.hub import owner
from ground.net.loadgen import Replayer
from protocol.links.mqtt import MqttLink
from protocol.links.spec import parse_mqtt
from tests.support.net import FAST, RADIOS, T0_UTC_S, subscribed

REPO = Path(__file__).resolve().parents[2]
#: The replay's pace: about 120 messages a second into each prefix, which three hub
#: processes keep up with even on a 2-core machine busy with other work (at 30x they fell
#: seconds behind there, and the 5 s bound measured their backlog, not the handover).
SPEED = 20.0


def start_hub(broker_url: str, prefix: str, name: str, folder: Path) -> subprocess.Popen:
    log = open(folder / f"{name}.log", "w")  # noqa: SIM115 - the child's
    return subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "hub", "--broker", f"{broker_url}/{prefix}",
         "--name", name, "--flight-dir", str(folder / name), "--ground-msl", "0",
         "--predict-every-s", "10", "--end-on-stdin-eof", "--progress-s", "60"],
        stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=log, cwd=REPO,
        env=dict(os.environ, PYTHONPATH=str(REPO)))


def wait_listening(folder: Path, names: list[str], timeout_s: float = 60.0) -> None:
    end = time.monotonic() + timeout_s
    for n in names:
        while "listening on" not in (folder / f"{n}.log").read_text():
            assert time.monotonic() < end, (folder / f"{n}.log").read_text()
            time.sleep(0.05)


def test_a_killed_hub_hands_its_sonde_over_within_5_s_and_nothing_is_lost(
        broker, recorded, tmp_path) -> None:
    hubs = ["hub-a", "hub-b"]
    doomed = owner("1", hubs)
    survivor = next(h for h in hubs if h != doomed)
    assert owner("2", hubs) == survivor, "one sonde each (rendezvous hashing of these names)"
    procs = {n: start_hub(broker.url, "pair", n, tmp_path) for n in hubs}
    procs["solo"] = start_hub(broker.url, "solo", "solo", tmp_path)
    watch = MqttLink(parse_mqtt(f"{broker.url}/pair/hub/+/status"), config=FAST)
    try:
        wait_listening(tmp_path, [*hubs, "solo"])
        subscribed(watch)
        time.sleep(1.2)                       # the pair's hubs hear each other's presence
        both = sorted([dataclasses.replace(r, topic=f"{p}{r.topic[len('chutewind'):]}")
                       for r in recorded for p in ("pair", "solo")], key=lambda r: r.t_s)
        rep = Replayer(parse_mqtt(f"{broker.url}/pair"), sorted(RADIOS), speed=SPEED,
                       prefixes=("pair", "solo"))
        assert rep.connect()
        t_first, t_last = both[0].t_s, both[-1].t_s
        t_kill = t_first + 0.45 * (t_last - t_first)      # mid-descent
        rep.run(both, stop_after_s=t_kill, timeout_s=10.0)
        procs[doomed].send_signal(signal.SIGKILL)
        killed_at = time.monotonic()
        served_at = None
        rest = [r for r in both if r.t_s >= t_kill]
        for i in range(0, len(rest), 40):            # replay on, watching the status
            rep.run(rest[i:i + 40], start_s=rest[i].t_s, timeout_s=10.0)
            for ch in watch.read(0.0):
                st = decode(ch.data, Kind.STATUS)
                if ch.peer == "pair/hub/1/status" and st.hub == survivor and served_at is None:
                    served_at = time.monotonic()
        end = time.monotonic() + 10
        while served_at is None and time.monotonic() < end:
            for ch in watch.read(0.1):
                if ch.peer == "pair/hub/1/status" and decode(ch.data, Kind.STATUS).hub \
                        == survivor:
                    served_at = time.monotonic()
        stats = rep.stats
        rep.close()                                   # the stations go offline: hubs end
        for n in (survivor, "solo"):
            procs[n].stdin.close()
            assert procs[n].wait(60) == 0, (tmp_path / f"{n}.log").read_text()
    finally:
        watch.close()
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    assert served_at is not None, "the survivor never served the dead hub's sonde"
    assert served_at - killed_at <= 5.0, f"served {served_at - killed_at:.1f} s after the kill"
    assert stats.acked == stats.sent == 2 * len(recorded)
    rec = json.loads((tmp_path / survivor / "hub.json").read_text())
    assert {"sonde": "1", "what": "taken"} in rec["takeovers"]
    assert rec["messages"]["fixes_in"] == len(recorded)          # every copy, once
    for sonde in ("1", "2"):
        for f in ("profile.csv", "fixes.csv", "summary.json"):
            mine = (tmp_path / survivor / sonde / f).read_bytes()
            alone = (tmp_path / "solo" / sonde / f).read_bytes()
            assert mine == alone, f"{sonde}/{f} differs"
    doc = json.loads((tmp_path / survivor / "1" / "summary.json").read_text())
    assert doc["sondes"][0]["landed"] is not None and doc["merge"]["gaps"] == 0


def stopped_with_its_group(broker, recs, tmp_path: Path, sig: int) -> None:
    """A hub in a process group of its own (as under a terminal or a service manager)
    reads ``recs``, then ``sig`` goes to the whole group; it must exit 0 having read every
    message, interrupted, without an internal error."""
    log = open(tmp_path / "h.log", "w")  # noqa: SIM115 - the child's
    p = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "hub", "--broker", f"{broker.url}/chutewind",
         "--name", "h", "--flight-dir", str(tmp_path / "h"), "--ground-msl", "0",
         "--predict-every-s", "10"],
        stdout=subprocess.DEVNULL, stderr=log, cwd=REPO, start_new_session=True,
        env=dict(os.environ, PYTHONPATH=str(REPO)))
    try:
        wait_listening(tmp_path, ["h"])
        rep = Replayer(parse_mqtt(f"{broker.url}/chutewind"), sorted(RADIOS), speed=100.0)
        assert rep.connect()
        stats = rep.run(recs, timeout_s=10.0)
        rep.close()
        time.sleep(0.5)
        os.killpg(p.pid, sig)
        assert p.wait(60) == 0, (tmp_path / "h.log").read_text()
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    text = (tmp_path / "h.log").read_text()
    assert "internal error" not in text and "Traceback" not in text, text
    assert "worker died" not in text, text
    assert stats.acked == stats.sent == len(recs)
    assert json.loads((tmp_path / "h" / "hub.json").read_text())["stopped_by"] == "interrupted"


def test_ctrl_c_ends_a_hub_with_its_smoothed_products_and_predictions(
        broker, recorded, tmp_path) -> None:
    """Ctrl-C in a terminal interrupts the hub's whole process group - its smoothing and
    prediction processes too: the hub must still finish its sondes (smoothed, with their
    predictions) and exit 0."""
    stopped_with_its_group(broker, recorded, tmp_path, signal.SIGINT)
    for sonde in ("1", "2"):
        doc = json.loads((tmp_path / "h" / sonde / "summary.json").read_text())
        entry = doc["sondes"][0]
        assert entry["landed"] is not None and entry["wind"]["smoothed"], entry
        assert entry["predicted_impacts"] and doc["prediction"]["counters"]["sonde_predictions"]


def test_sigterm_to_its_process_group_mid_flight_ends_a_hub_with_its_products(
        broker, recorded, tmp_path) -> None:
    """A service manager's stop (systemd's SIGTERM to the whole control group, ``kill --
    -PGID``) reaches the hub's smoothing and prediction processes too: the hub must still
    finish its sondes - smoothed there, mid-descent - and exit 0."""
    part = [r for r in recorded if r.t_s < T0_UTC_S + 60.0]       # both descending
    stopped_with_its_group(broker, part, tmp_path, signal.SIGTERM)
    for sonde in ("1", "2"):
        entry = json.loads((tmp_path / "h" / sonde / "summary.json").read_text())["sondes"][0]
        assert entry["landed"] is None and entry["wind"]["smoothed"], entry
