"""Sources that die and come back: the station recovers within 2 s of data returning and
keeps one continuous flight.

- a USB serial adapter unplugged and replugged (its pty closed, a new one behind the same
  udev-style name), ``chutewind ground`` reading it;
- a MAVLink sonde over UDP that goes silent, then comes back from a new source port (its
  radio bridge restarted), ``chutewind ground`` listening;
- a sonde that reboots mid-descent (watchdog reset: MAVLink sequence and boot time restart),
  the real emulator in virtual time.

"Recovered" is measured on the receive clock the station stamps every chunk with
(``time.monotonic`` for a live link, the same clock as this test's): from the moment data
flow again to the first accepted fix after the silence. What the station did is read back by
replaying its raw log through :class:`ground.station.Station`, which reproduces the live run
exactly (docs/ground.md, "Replay is exact").
"""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path

import numpy as np
import pytest

from ground.station import Station, Update
from ground.synthetic import FlightPlan, fly, mavlink_chunks, nmea_chunks
from physics.wind import LinearShear
from protocol.rawlog import RawLogReader, read_rawlog
from tests.support.loopback import fly_loopback, scenario_with
from tests.support.peers import FakeUsbSerial, spawn, stop, wait_line

WIND = LinearShear(0.0, 3.0, -1.0, 0.01, 0.005)
#: How long the station may take from data returning to its first fix (docs/reliability.md: back within 2 s of the data).
RECOVERY_S = 2.0


def _flight(release_alt_msl_m: float = 700.0, rate_hz: float = 2.0):  # noqa: ANN202
    return fly(FlightPlan(release_alt_msl_m=release_alt_msl_m, pre_release_s=8.0,
                          on_ground_s=12.0, rate_hz=rate_hz), WIND,
               rng=np.random.default_rng(5))


def _replay(rawlog: Path) -> tuple[Station, list[Update]]:
    st = Station(ground_msl_m=0.0)
    ups: list[Update] = []
    st.subscribe(ups.append)
    st.feed_all(read_rawlog(rawlog))
    st.finish()
    return st, ups


def _first_fix_after(ups: list[Update], t_wall: float) -> Update:
    return next(u for u in ups if u.kind == "fix" and u.rx_time_s >= t_wall)


def _assert_one_continuous_flight(st: Station, ups: list[Update]) -> None:
    assert len(st.sondes) == 1, list(st.sondes)
    (s,) = st.sondes.values()
    assert s.track.release is not None and s.track.landing is not None
    assert sum(u.kind == "release" for u in ups) == 1
    assert sum(u.kind == "landing" for u in ups) == 1
    assert s.smoothed is not None and len(s.smoothed) > 50


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_serial_adapter_unplugged_and_replugged(tmp_path: Path) -> None:
    dev = FakeUsbSerial(tmp_path / "ttyUSB-sonde")
    flight_dir = tmp_path / "serial"
    proc = spawn("ground", "--source", f"{dev.symlink},57600", "--flight-dir", str(flight_dir),
                 "--ground-msl", "0", "--exit-on-landing", "--quiet-s", "1",
                 "--progress-s", "0.5")
    try:
        wait_line(proc, r"reading .* \(live link\)")
        chunks = nmea_chunks(_flight())
        cut = len(chunks) // 3             # unplugged about 40 s into the descent
        for c in chunks[:cut]:
            dev.send(c.data)
            time.sleep(0.025)              # 20x real time at 2 Hz
        time.sleep(0.5)
        dev.unplug()
        time.sleep(2.5)                    # long enough for the reopen backoff to reach 1 s
        dev.plug()
        t_back = time.monotonic()
        for c in chunks[cut + 50:]:        # 25 s of flight went by unheard
            dev.send(c.data)
            time.sleep(0.025)
        proc.communicate(timeout=60)
    finally:
        dev.close()
        stop(proc)
    assert proc.returncode == 0
    run = json.loads((flight_dir / "run.json").read_text())
    kinds = [e["kind"] for e in run["link_events"]]
    assert "lost" in kinds and "reopened" in kinds
    st, ups = _replay(flight_dir / "raw.cwlog")
    _assert_one_continuous_flight(st, ups)
    (s,) = st.sondes.values()
    assert s.id.startswith(str(dev.symlink))  # the same device name: the same sonde
    assert s.track.counters["gaps"] >= 1 and s.track.longest_gap_s >= 25.0
    # recovery: first chunk logged after the replug, first fix from it
    first = min(c.rx_time_s for c in RawLogReader(flight_dir / "raw.cwlog")
                if c.rx_time_s >= t_back)
    fix = _first_fix_after(ups, t_back)
    assert first - t_back <= RECOVERY_S - 0.5    # the link's reopen backoff is at most 1 s
    assert fix.rx_time_s - t_back <= RECOVERY_S


@pytest.mark.timeout(120)
def test_udp_sender_silent_then_back_on_a_new_port(tmp_path: Path) -> None:
    flight_dir = tmp_path / "udp"
    proc = spawn("ground", "--source", "udpin:127.0.0.1:0", "--flight-dir", str(flight_dir),
                 "--ground-msl", "0", "--exit-on-landing", "--quiet-s", "1",
                 "--progress-s", "0.5")
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        port = int(wait_line(proc, r"listening on 127\.0\.0\.1:(\d+)").group(1))
        chunks = mavlink_chunks(_flight(), 7)
        cut = len(chunks) // 3
        for c in chunks[:cut]:
            a.sendto(c.data, ("127.0.0.1", port))
            time.sleep(0.02)
        time.sleep(3.0)                    # silent: longer than the link's 2 s silence
        t_back = time.monotonic()
        for c in chunks[cut + 20:]:        # 10 s of flight unheard, then a new socket
            b.sendto(c.data, ("127.0.0.1", port))
            time.sleep(0.02)
        proc.communicate(timeout=60)
    finally:
        a.close()
        b.close()
        stop(proc)
    assert proc.returncode == 0
    run = json.loads((flight_dir / "run.json").read_text())
    kinds = [e["kind"] for e in run["link_events"]]
    assert "lost" in kinds and "reopened" in kinds
    st, ups = _replay(flight_dir / "raw.cwlog")
    _assert_one_continuous_flight(st, ups)     # MAVLink: the system id is the sonde
    (s,) = st.sondes.values()
    assert s.id == "7" and len(s.peers) == 2
    fix = _first_fix_after(ups, t_back)
    assert fix.rx_time_s - t_back <= RECOVERY_S


@pytest.mark.parametrize("proto", ["nmea", "mavlink"])
def test_sonde_reboots_mid_descent(tmp_path: Path, proto: str) -> None:
    # a task stuck for 2 s at 200 s after power-on (140 s into the descent): the watchdog
    # (1 s) resets the MCU; the firmware reboots and resumes its descent
    sc = scenario_with("shear", downlink={"baud": 38400}, firmware={"hangs": [[200.0, 2.0]]})
    lb = fly_loopback(sc, tmp_path, proto=proto)
    assert lb.run.firmware["resets"] == 1
    _assert_one_continuous_flight(lb.station, lb.updates)
    s = lb.station.sondes[lb.sonde_id]
    assert s.event_counts["reset"] == 1 and s.event_counts["release"] == 1
    # the link went quiet while the sonde rebooted, then data came back
    rx = np.array([c.rx_time_s for c in lb.chunks])
    k = int(np.argmax(np.diff(rx)))
    assert np.diff(rx)[k] > 1.0
    t_back = rx[k + 1]
    fix = _first_fix_after(lb.updates, t_back)
    est = next(u for u in lb.updates if u.kind == "estimate" and u.rx_time_s >= t_back)
    assert fix.rx_time_s - t_back <= RECOVERY_S and est.rx_time_s - t_back <= RECOVERY_S
    if proto == "mavlink":
        # the sequence numbers restarted: counted by the decoder, never a new sonde
        (stream,) = lb.station.ingest.streams.values()
        c = stream.counters()
        assert c.get("out_of_order", 0) + c.get("lost", 0) > 0, c
        assert s.last_status is not None and s.last_status.resets == 1
