"""Loopback flights through real links: ``chutewind sonde`` as its own process.

- sonde -> pty -> a pyserial reader (NMEA), with the truth file;
- sonde -> UDP -> a reader (MAVLink), every epoch;
- hardware in the loop: a real capture fed into a pty at its recorded timing, the sonde
  reading it with ``--gps`` and relaying it over UDP: every fix reaches the far end.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import serial

from firmware_sim.scenario import load_scenario
from protocol.clock import ScaledClock
from protocol.epoch import Epoch
from protocol.links import FileSourceLink, PtyLink, UdpInLink
from protocol.mavlink import MavlinkDecoder
from protocol.nmea import NmeaDecoder
from tests.support.firmware import decode, epochs_of, expected_epochs

REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "tools.cli", "sonde"]


def _start(args: list[str]) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(CLI + args, cwd=REPO, stderr=subprocess.PIPE, text=True, env=env)


def _stderr_until(proc: subprocess.Popen, marker: str, timeout_s: float = 30.0) -> str:
    deadline = time.monotonic() + timeout_s
    seen = []
    while time.monotonic() < deadline:
        line = proc.stderr.readline()  # type: ignore[union-attr]
        if not line:
            break
        seen.append(line)
        if marker in line:
            return line
    raise AssertionError(f"no {marker!r} on stderr: {''.join(seen)}")


def test_sonde_pty_pyserial_reader(tmp_path: Path) -> None:
    """The far end's path is printed at once; the sonde waits for the reader; every epoch
    the receiver printed arrives through the pty, byte-exact as NMEA."""
    truth_path = tmp_path / "truth.json"
    summary = tmp_path / "summary.json"
    proc = _start(["--link", "pty", "--speed", "200", "--truth", str(truth_path),
                   "--summary-json", str(summary)])
    try:
        line = _stderr_until(proc, "pty far end:")
        path = line.split("pty far end:")[1].strip()
        data = bytearray()
        with serial.Serial(path, 9600, timeout=0.2) as port:
            try:
                while True:
                    data += port.read(port.in_waiting or 1)
            except serial.SerialException:
                pass  # the sonde closed its end (pyserial's way of saying so, docs/dependencies.md)
        rest = proc.stderr.read()  # type: ignore[union-attr]
        assert proc.wait(timeout=30) == 0, rest
    finally:
        if proc.poll() is None:
            proc.kill()
    run = json.loads(summary.read_text())
    assert run["end"] == "landed" and run["downlink"]["drops"] == 0
    got = {round(e.time_utc_s, 2): e for e in epochs_of(decode(bytes(data), "nmea"))
           if e.time_utc_s is not None}
    sc = load_scenario("c9_10k")

    class _Run:
        sim_time_s = run["sim_time_s"]

    exp = expected_epochs(sc, _Run)
    assert len(exp) > 400 and set(exp) <= set(got)
    for t, q in exp.items():
        assert (got[t].lat_deg, got[t].lon_deg, got[t].alt_msl_m) == (q.lat_deg, q.lon_deg,
                                                                      q.alt_msl_m)
    # the truth file: its impact is the end of its track, inside the last fixes' reach
    truth = json.loads(truth_path.read_text())
    assert truth["format"] == "chutewind-truth/1" and truth["scenario"] == "c9_10k"
    track = truth["track"]
    assert len({len(v) for v in track.values()}) == 1
    assert track["lat_deg"][-1] == pytest.approx(truth["impact"]["lat_deg"], abs=1e-8)
    assert track["alt_msl_m"][-1] == truth["impact"]["alt_msl_m"] == 100.0
    assert truth["wind"]["wind_speed_ms"][0] == 10.0 and truth["wind"]["wind_from_deg"][0] == 270
    landed = [e for e in got.values() if e.time_utc_s > truth["impact"]["time_utc_s"] + 5]
    assert landed and all(abs(e.alt_msl_m - 100.0) < 15 for e in landed)


def test_sonde_udp_mavlink_every_epoch(tmp_path: Path) -> None:
    """Over UDP every epoch that arrives is the receiver's, within MAVLink's units, and
    what does not arrive is a counted datagram loss: loopback UDP drops datagrams when the
    reader falls behind (docs/dependencies.md: 38 in 20,000 on this machine), so the test measures
    the loss - datagrams sent (the sonde's link count) against datagrams received, MAVLink
    sequence gaps, epochs missing - and bounds it, rather than asserting it away."""
    rx = UdpInLink("127.0.0.1", 0)
    port = rx.local_address[1]
    summary = tmp_path / "summary.json"
    # 100x real time: about 300 datagrams a second, which a reader keeps up with even on a
    # busy machine (at --speed max a whole flight's datagrams would have to wait in the
    # kernel's receive buffer, whose size the system caps)
    proc = _start(["--link", f"udpout:127.0.0.1:{port}", "--proto", "mavlink", "--speed", "100",
                   "--duration", "200", "--sonde-id", "17", "--summary-json", str(summary),
                   "--quiet"])
    data = bytearray()
    datagrams = 0
    try:
        while proc.poll() is None:
            for chunk in rx.read(0.1):
                data += chunk.data
                datagrams += 1
        for chunk in rx.read(0.3):
            data += chunk.data
            datagrams += 1
        assert proc.wait(timeout=30) == 0, proc.stderr.read()  # type: ignore[union-attr]
    finally:
        if proc.poll() is None:
            proc.kill()
        rx.close()
    dec = MavlinkDecoder()
    items = dec.feed(bytes(data)) + dec.flush()
    assert set(dec.per_system) == {17}
    assert dec.counters["bad_crc"] == 0 and dec.counters["duplicates"] == 0
    run = json.loads(summary.read_text())
    assert run["end"] == "duration" and run["downlink"]["drops"] == 0
    sent = run["downlink"]["chunks_out"]  # one datagram each
    lost = sent - datagrams
    assert lost >= 0
    # a lost datagram is at least one lost frame, which a sequence gap shows (unless it was
    # the very last one)
    assert lost <= dec.counters["lost"] + 1 and (lost > 0 or dec.counters["lost"] == 0)
    # bound: 1 %, five times the rate measured on loopback (docs/dependencies.md, 38 in 20,000)
    assert lost <= max(3, 0.01 * sent), f"{lost} of {sent} datagrams lost on loopback"
    got = {round(e.time_utc_s, 2): e for e in epochs_of(items) if e.time_utc_s is not None}

    class _Run:
        sim_time_s = run["sim_time_s"]

    exp = expected_epochs(load_scenario("c9_10k"), _Run)
    assert len(exp) > 190 and set(got) <= set(exp)
    missing = set(exp) - set(got)
    # an epoch is one GPS_RAW_INT frame: only a lost frame loses it
    assert len(missing) <= dec.counters["lost"]
    for t, e in got.items():
        q = exp[t]
        assert e.fix_mode == q.fix_mode
        if q.lat_deg is not None:  # degE7 and mm on the wire (docs/mavlink.md)
            assert e.lat_deg == pytest.approx(q.lat_deg, abs=1.01e-7)
            assert e.lon_deg == pytest.approx(q.lon_deg, abs=1.01e-7)
            assert e.alt_msl_m == pytest.approx(q.alt_msl_m, abs=0.0011)


def test_hardware_in_the_loop_over_a_pty(data_dir: Path, tmp_path: Path) -> None:
    """gpsd's Trimble RTK capture (nmea-rtk.log, 10 Hz GGA+RMC) played into a pty at its
    recorded timing (6x, both sides on 6x clocks); the sonde reads the far end with --gps
    and sends MAVLink over UDP; every fix of the capture arrives."""
    capture = data_dir / "gpsd" / "nmea-rtk.log"
    dec = NmeaDecoder()
    ref = [o for o in dec.feed(capture.read_bytes()) + dec.flush()
           if isinstance(o, Epoch) and o.has_position]
    assert len(ref) > 100
    rx = UdpInLink("127.0.0.1", 0)
    feeder = PtyLink()
    proc = _start(["--gps", feeder.far_end_path, "--link",
                   f"udpout:127.0.0.1:{rx.local_address[1]}", "--proto", "mavlink",
                   "--speed", "6", "--duration", "120", "--quiet"])
    data = bytearray()
    try:
        deadline = time.monotonic() + 30
        while not any(e.kind == "opened" for e in feeder.events):
            assert time.monotonic() < deadline and proc.poll() is None, "sonde never opened it"
            feeder.read(0.05)
        time.sleep(0.3)  # the sonde's UART is up (boot 0.3 s sim) - the pty buffers anyway
        src = FileSourceLink(capture, timing="recorded", clock=ScaledClock(6.0))
        while not src.eof:
            for chunk in src.read(0.5):
                assert feeder.write(chunk.data) == len(chunk.data)
            for c in rx.read(0.0):
                data += c.data
        feeder.flush(2.0)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            for c in rx.read(0.05):
                data += c.data
        proc.send_signal(signal.SIGTERM)  # the sonde stops cleanly: drains, exit 0
        assert proc.wait(timeout=30) == 0, proc.stderr.read()  # type: ignore[union-attr]
        for c in rx.read(0.3):
            data += c.data
    finally:
        if proc.poll() is None:
            proc.kill()
        feeder.close()
        rx.close()
    mdec = MavlinkDecoder()
    got = [e for e in epochs_of(mdec.feed(bytes(data)) + mdec.flush()) if e.has_position]
    assert mdec.counters["lost"] == 0
    by_t = {round(e.time_utc_s, 2): e for e in got}
    for e in ref:
        g = by_t[round(e.time_utc_s, 2)]
        assert g.lat_deg == pytest.approx(e.lat_deg, abs=1.01e-7)
        assert g.lon_deg == pytest.approx(e.lon_deg, abs=1.01e-7)
        assert g.alt_msl_m == pytest.approx(e.alt_msl_m, abs=0.0011)
    assert len(by_t) == len(ref)


def test_no_landing_exits_3(tmp_path: Path) -> None:
    f = tmp_path / "nofix.toml"
    text = (REPO / "firmware_sim" / "scenarios" / "c9_10k.toml").read_text()
    f.write_text(text.replace("rate_hz = 1", "rate_hz = 1\nttff_s = inf")
                 + "\n[run]\nafter_impact_s = 5.0\n")
    p = subprocess.run(CLI + ["--scenario", str(f), "--speed", "max", "--link",
                              str(tmp_path / "out.bin")], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 3
    assert "end: time_limit in state acquiring" in p.stderr


def test_start_on_stdin_holds_the_sonde_until_told(tmp_path: Path) -> None:
    # chutewind fly starts the sonde beside the station and releases it once the station
    # listens: set up (truth written), nothing sent before the line, the whole flight after
    out = tmp_path / "flight.nmea"
    truth = tmp_path / "truth.json"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    p = subprocess.Popen(CLI + ["--speed", "max", "--link", str(out), "--truth", str(truth),
                                "--start-on-stdin"], cwd=REPO, stdin=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env)
    try:
        _stderr_until(p, "ready: waiting for a line on stdin")
        time.sleep(0.3)
        assert truth.is_file()
        assert not out.exists() or out.stat().st_size == 0
        assert p.poll() is None
        p.stdin.write("\n")            # type: ignore[union-attr]
        p.stdin.flush()                # type: ignore[union-attr]
        _stderr_until(p, "end: landed")
        assert p.wait(30) == 0
        # the c9_10k flight, every message (docs/sonde.md: 2489 messages, 129 KB)
        assert out.stat().st_size > 100_000
    finally:
        if p.poll() is None:
            p.kill()
        p.wait()


def test_start_on_stdin_closed_without_a_line_flies_nothing(tmp_path: Path) -> None:
    out = tmp_path / "flight.nmea"
    p = subprocess.run(CLI + ["--speed", "max", "--link", str(out), "--start-on-stdin"],
                       cwd=REPO, input="", capture_output=True, text=True, timeout=60)
    assert p.returncode == 0
    assert "not started (stdin closed or stopped)" in p.stderr
    assert not out.exists() or out.stat().st_size == 0


def test_a_slow_set_up_does_not_unpace_the_flight(tmp_path: Path, monkeypatch) -> None:
    """On a paced clock the firmware's time 0 is when its loop starts. The set-up before
    it computes the receiver's whole run (when it imported scipy.signal for that: 0.65 s on a
    quiet machine, 13 s measured on the loaded 2-core one): counted as flight time, the firmware ran that
    much of the flight unpaced at once, a burst that overflowed the pty's transmit queue and
    the UDP receive buffer in the two loopback tests above. Here a set-up longer than the
    whole flight at this speed: the bytes still leave paced, over the flight time / speed."""
    from firmware_sim import sonde as sonde_mod
    from firmware_sim.sonde import run_sonde
    from protocol.links import open_link
    from tests.support.firmware import make_scenario

    set_up_s, speed = 1.0, 100.0
    for_truth = sonde_mod.ReceiverRun.for_truth

    def slow_for_truth(*a, **kw):  # a set-up as slow as on a loaded machine
        time.sleep(set_up_s)
        return for_truth(*a, **kw)

    monkeypatch.setattr(sonde_mod.ReceiverRun, "for_truth", slow_for_truth)
    sc = make_scenario("c9_10k", release={"alt_agl_ft": 1000.0, "delay_s": 5.0})
    clock = ScaledClock(speed)
    link = open_link(str(tmp_path / "down.nmea"), clock=clock)
    sent: list[float] = []
    write = link.write

    def timed_write(data: bytes, peer: str | None = None) -> int:
        sent.append(clock.now())
        return write(data, peer)

    link.write = timed_write  # type: ignore[method-assign]
    try:
        run = run_sonde(sc, link, clock=clock)
    finally:
        link.close()
    # paced, the writes span the flight from the first fix (the receiver's first epoch after
    # the firmware's boot, a few seconds in) to the end; a loaded machine only stretches
    # them. Unpaced, the whole flight leaves in the loop's CPU time: 0.2 s of real time on the
    # loaded machine, 20 s of this clock.
    assert sent[-1] - sent[0] >= 0.8 * 60
    # the flight time the run covered is the firmware's, not the set-up's
    assert run.end == "landed" and 60 < run.sim_time_s < set_up_s * speed
    nmea = (tmp_path / "down.nmea").read_bytes()
    assert len(epochs_of(decode(nmea, "nmea"))) >= 0.8 * run.sim_time_s * sc.receiver.rate_hz


def test_a_whole_sonde_run_imports_no_scipy(tmp_path: Path) -> None:
    # every start of `chutewind sonde` (and of fly's sonde) paid 1.2-2.4 s importing
    # scipy.signal (scipy 1.17) for one recursion (firmware_sim.receiver._ar1): a fresh
    # interpreter flies a whole short descent into a file and lists the scipy it loaded
    out = tmp_path / "down.nmea"
    code = (
        "import sys\n"
        "from firmware_sim.sonde import run_sonde\n"
        "from protocol.clock import VirtualClock\n"
        "from protocol.links import open_link\n"
        "from tests.support.firmware import make_scenario\n"
        "sc = make_scenario('c9_10k', release={'alt_agl_ft': 1000.0, 'delay_s': 5.0})\n"
        "clock = VirtualClock()\n"
        f"link = open_link({str(out)!r}, clock=clock)\n"
        "run_sonde(sc, link, clock=clock)\n"
        "link.close()\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                       timeout=120, env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.strip() == "[]", p.stdout
    assert len(NmeaDecoder().feed(out.read_bytes())) > 100
