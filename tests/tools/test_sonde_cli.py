"""``chutewind sonde`` and ``chutewind ground`` as a new user meets them with a real receiver:
inputs checked before any output is touched, Ctrl-C, UBX relays, a failed start, a receiver
at the wrong baud rate."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tools.cli import main

REPO = Path(__file__).resolve().parents[2]


def digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.mark.parametrize("argv, message", [
    (["--gps", "/dev/ttyUSB9", "--speed", "max"], "cannot open serial port '/dev/ttyUSB9'"),
    (["--gps", "udpin:notaport"], "port must be a number"),
    (["--gps", "no-such-capture.nmea"], "does not exist"),
    (["--link", "udpout:127.0.0.1"], "expected HOST:PORT"),
])
def test_a_mistake_leaves_the_existing_sink_byte_for_byte(tmp_path: Path, capsys, argv,
                                                          message: str) -> None:
    old = tmp_path / "old.nmea"
    old.write_bytes(os.urandom(129_000))
    before = digest(old)
    link = [] if "--link" in argv else ["--link", str(old)]
    assert main(["sonde", *argv, *link, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("chutewind sonde: error: ") and message in err
    assert "Traceback" not in err and digest(old) == before


@pytest.mark.parametrize("out, message", [
    ("folder", "--truth {folder} is a folder, not a file"),
    ("nofolder/t.json", "no such folder"),
    ("old.nmea", "--truth {old} would overwrite --link"),
    ("scenario.toml", "would overwrite --scenario"),
])
def test_an_unwritable_or_clashing_truth_is_said_before_the_flight(tmp_path: Path, capsys,
                                                                   out: str,
                                                                   message: str) -> None:
    # --truth/--summary-json were written after the flight (or over the downlink file or
    # the scenario itself): the link file was made, then the run failed
    old = tmp_path / "old.nmea"
    old.write_bytes(os.urandom(1000))
    (tmp_path / "folder").mkdir()
    scenario = tmp_path / "scenario.toml"
    scenario.write_bytes((REPO / "firmware_sim" / "scenarios" / "c9_10k.toml").read_bytes())
    kept = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    target = tmp_path / out
    for option in ("--truth", "--summary-json"):
        assert main(["sonde", "--scenario", str(scenario), "--speed", "max", "--duration",
                     "5", "--link", str(old), option, str(target), "--quiet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message.format(folder=tmp_path / "folder", old=old).replace(
            "--truth", option) in err[0], err
        assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()} == kept


def test_ctrl_c_ends_the_run_like_sigterm(tmp_path: Path) -> None:
    """SIGINT delivered at its default disposition (as a terminal's Ctrl-C; a background job
    of a script starts with it ignored): the summary, the end: line, exit 0."""
    summary = tmp_path / "run.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "sonde", "--speed", "20", "--link",
         str(tmp_path / "out.nmea"), "--summary-json", str(summary)], cwd=REPO,
        stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = proc.stderr.readline()  # type: ignore[union-attr]
            if "state acquiring" in line or not line:
                break
        proc.send_signal(signal.SIGINT)
        rest = proc.communicate(timeout=30)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, rest
    assert "end: stopped in state" in rest
    assert json.loads(summary.read_text())["end"] == "stopped"


def test_ubx_capture_relayed_by_the_cli_and_read_by_the_station(data_dir: Path,
                                                                tmp_path: Path) -> None:
    """--gps with a recorded u-blox capture and --proto ubx; the station reads the relay
    (autodetected, a UBX file source) and gets the capture's 39 fixes."""
    relay = tmp_path / "relay.ubx"
    assert main(["sonde", "--gps", str(data_dir / "ubx" / "pygpsdata-MIXED.log"),
                 "--speed", "max", "--proto", "ubx", "--link", str(relay), "--quiet"]) == 0
    out = tmp_path / "flight"
    assert main(["ground", "--source", str(relay), "--flight-dir", str(out), "--quiet",
                 "--no-predict"]) == 0
    rows = (out / "fixes.csv").read_text().splitlines()
    assert len(rows) == 1 + 39


def test_proto_ubx_sends_ubx(tmp_path: Path, capsys) -> None:
    """``--proto ubx`` on the default scenario (its receiver model prints NMEA) relays a
    u-blox's NAV-PVT frames, as pyubx2 reads them - not the receiver's NMEA alone - and
    ``--gps-proto nmea`` with it is refused before the downlink file is made."""
    from pyubx2 import UBXReader

    relay = tmp_path / "relay.ubx"
    assert main(["sonde", "--proto", "ubx", "--speed", "max", "--duration", "120",
                 "--link", str(relay), "--quiet"]) in (0, 3)
    with relay.open("rb") as f:
        ids = [m.identity for _, m in UBXReader(f, protfilter=2, quitonerror=0)
               if m is not None]
    # the receiver is configured at once and prints one NAV-PVT per 1 Hz epoch
    assert ids.count("NAV-PVT") >= 100, ids[:10]
    bad = tmp_path / "bad.ubx"
    assert main(["sonde", "--proto", "ubx", "--gps-proto", "nmea", "--speed", "max",
                 "--link", str(bad), "--quiet"]) == 2
    assert "not with --gps-proto nmea" in capsys.readouterr().err
    assert not bad.exists()


def test_a_failed_start_leaves_no_flight_folder(tmp_path: Path, capsys) -> None:
    folder = tmp_path / "flight"
    assert main(["ground", "--source", "/dev/ttyUSB9", "--flight-dir", str(folder),
                 "--quiet"]) == 2
    assert "cannot open serial port" in capsys.readouterr().err
    assert not folder.exists()


def test_ground_warns_live_when_bytes_decode_to_nothing(tmp_path: Path) -> None:
    """A receiver at 38400 baud read at the default 9600 (a pty behind a mis-set UART
    model): within seconds the station says what is wrong and what it tried."""
    from tests.support.uart import MisSetUart
    from tools.cmd_ground import UNDECODED_WARN_S

    line = (b"$GNGGA,080640.00,4807.03800,N,01131.00200,E,1,08,0.90,545.40,M,,,,*2A\r\n"
            b"$GNRMC,080640.00,A,4807.03800,N,01131.00200,E,0.000,0.00,060826,,,A*70\r\n")
    with MisSetUart(line, 38400) as rx:
        proc = subprocess.Popen(
            [sys.executable, "-m", "tools.cli", "ground", "--source", rx.path,
             "--flight-dir", str(tmp_path / "f"), "--progress-s", "0.5", "--no-predict",
             "--end-on-stdin-eof"], cwd=REPO, stdin=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True)
        try:
            warning = ""
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not warning:
                line_ = proc.stderr.readline()  # type: ignore[union-attr]
                if not line_:
                    break
                if "nothing decoded" in line_:
                    warning = line_
            proc.stdin.close()  # type: ignore[union-attr]
            proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert "warning:" in warning and "check the baud rate: tried 9600" in warning
    assert f"in {int(UNDECODED_WARN_S)} s" in warning or "bytes from" in warning
