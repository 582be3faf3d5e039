"""``chutewind ground`` / ``chutewind replay`` end to end: real dropsondes against ASPEN, real
peers (loopback UDP, a pty) in a subprocess, live vs replay byte-identical, bad input, CLI
mistakes."""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ground.sources.avaps import read_aspen_qc_csv
from ground.synthetic import FlightPlan, fly, mavlink_chunks, nmea_chunks
from ground.wind.evaluate import aspen_reference_bins
from physics.wind import LinearShear
from tests.support.peers import wait_line
from tools.cli import main

REPO = Path(__file__).resolve().parents[2]
SONDES = REPO / "tests" / "ground" / "data" / "dropsonde"
WIND = LinearShear(0.0, 3.0, -1.0, 0.01, 0.005)


def cli(*argv: str) -> int:
    return main(list(argv))


def _profile(path: Path) -> dict[int, tuple[float, float]]:
    rows = list(csv.DictReader(path.open()))
    return {int(np.floor(float(r["alt_msl_m"]) / 50.0)): (float(r["wind_e_ms"]),
                                                          float(r["wind_n_ms"]))
            for r in rows}


@pytest.mark.parametrize("drop, target, splash, predict", [
    # one drop with the command's default impact predictions, the others without them (the
    # winds do not depend on them; they are 40 % of the run)
    ("D20240811_173334", 0.5, True, True), ("D20240811_174332", 0.5, True, False),
    # the drop that lost its link at 13 km, published by ASPEN without its dynamic correction
    # (docs/winds.md): 25 bins, recorded here as it is, not to the 0.5 m/s target
    ("D20240811_173838", 0.65, False, False),
])
def test_dropsonde_through_the_cli_matches_aspen(data_dir: Path, tmp_path: Path, drop: str,
                                                 target: float, splash: bool,
                                                 predict: bool) -> None:
    # reference: ASPEN V4.0.4's QC'd profile of the same drop (tests/data/SOURCES.md), binned
    # like ours; docs/winds.md's score: RMS vector difference in 50 m bins from 100 m up to 300 m below
    # release
    dfile = next((data_dir / "dropsonde").glob(f"{drop}.[0-9]"))
    out = tmp_path / "flight"
    assert cli("ground", "--source", str(dfile), "--sonde", str(SONDES / f"{drop}.sonde.toml"),
               "--ground-msl", "0", "--flight-dir", str(out), "--quiet",
               *([] if predict else ["--no-predict"])) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert ("counters" in summary["prediction"]) == predict, summary["prediction"]
    primary = next(s for s in summary["sondes"] if s["id"] == summary["primary_sonde"])
    release = primary["release"]["alt_msl_m"]
    qc = read_aspen_qc_csv(data_dir / "dropsonde" / f"{drop}QC.csv")
    t, alt, u, v = qc.wind_samples()
    ref = {b: (x[0], x[1]) for b, x in aspen_reference_bins(t, alt, u, v, 50.0).items()
           if 100.0 <= (b + 0.5) * 50.0 <= release - 300.0}
    ours = _profile(out / "profile.csv")
    common = sorted(set(ref) & set(ours))
    assert len(common) >= 0.9 * len(ref)
    rms = float(np.sqrt(np.mean([(ours[b][0] - ref[b][0]) ** 2 + (ours[b][1] - ref[b][1]) ** 2
                                 for b in common])))
    print(f"{drop}: {len(common)} bins, RMS vector difference to ASPEN {rms:.3f} m/s")
    assert rms <= target
    if splash:   # the sonde fell into the sea: its signal ends at the surface
        assert primary["landed"]["detected_by"] == "signal_lost_near_ground"
    else:
        assert primary["landed"] is None
        assert any("never landed" in w for w in summary["warnings"])
    assert primary["reported"]["release"] is not None                     # the LAU header
    assert (out / "raw.cwlog").stat().st_size > dfile.stat().st_size


def test_file_source_to_stdout(data_dir: Path, capsys) -> None:
    assert cli("ground", "--source", str(data_dir / "gpsd" / "ublox-lea-4h.log"),
               "--quiet") == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["sondes"][0]["id"] == "nmea" and doc["sondes"][0]["fixes"] > 0


def test_garbage_file_still_writes_products(tmp_path: Path, capsys) -> None:
    src = tmp_path / "noise.bin"
    src.write_bytes(bytes(np.random.default_rng(1).integers(0, 256, 30000, dtype=np.uint8)))
    out = tmp_path / "out"
    assert cli("ground", "--source", str(src), "--flight-dir", str(out)) == 0
    err = capsys.readouterr().err
    assert "warning: no telemetry recognised" in err
    assert "Traceback" not in err
    assert (out / "fixes.csv").read_text().count("\n") == 1      # header only
    assert (out / "profile.csv").read_text().startswith("alt_msl_m,")
    assert json.loads((out / "summary.json").read_text())["sondes"] == []


@pytest.mark.parametrize("argv, message", [
    (["ground"], "the following arguments are required: --source"),
    (["ground", "--source", "/nonexistent/file.log"], "does not exist"),
    (["ground", "--source", "x.log", "--bin-m", "-5"], "--bin-m must be"),
    (["ground", "--source", "x.log", "--units", "yd"], "invalid choice"),
    (["ground", "--source", "udpin:host:notaport"], "udpin"),
    (["ground", "--source", "x.log", "--bin-m", "10", "--bin-ft", "30"], "not allowed"),
    (["replay", "/nonexistent.cwlog"], "no such raw log or flight folder"),
    (["replay", "."], "is a folder without a raw.cwlog"),
])
def test_cli_mistakes_one_line_exit_2(tmp_path: Path, argv: list[str], message: str) -> None:
    proc = subprocess.run([sys.executable, "-m", "tools.cli", *argv], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr


@pytest.mark.parametrize("argv, message", [
    (["--source", "x.log", "--exit-on-landing"], "--exit-on-landing: for a live link"),
    (["--source", "x.log", "--quiet-s", "5"], "--quiet-s: for a live link"),
    (["--source", "x.log", "--baud", "4800"], "--baud: for a live link"),
    (["--source", "x.log", "--end-on-stdin-eof"], "--end-on-stdin-eof: for a live link"),
    (["--source", "udpin:127.0.0.1:0", "--timing", "recorded"],
     "--timing is for a file source"),
])
def test_options_of_the_other_kind_of_source_are_refused(tmp_path: Path, capsys, argv,
                                                         message: str) -> None:
    # they did nothing, silently (a file is read to its end, a live link has no pace to keep)
    src = tmp_path / "x.log"
    src.write_text("$GPGGA,,,,,,0,,,,,,,,*66\n")
    argv = [str(src) if a == "x.log" else a for a in argv]
    assert cli("ground", *argv, "--flight-dir", str(tmp_path / "f")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "f").exists()


@pytest.mark.parametrize("argv, message", [
    # pyserial raised OverflowError: "internal error", exit 1
    (["--source", "TTY", "--baud", "99999999999"], "--baud must be 50-10000000"),
    (["--source", "TTY", "--baud", "1"], "--baud must be 50-10000000"),
    # the link string's rate won, --baud did nothing, silently
    (["--source", "TTY,4800", "--baud", "9600"], "give the rate once"),
    (["--source", "TTY,auto", "--baud", "4800"], "give the rate once"),
    # a network link has no baud rate
    (["--source", "udpin:127.0.0.1:0", "--baud", "4800"], "--baud: for a serial device"),
    (["--source", "tcpin:127.0.0.1:0", "--baud", "auto"], "--baud: for a serial device"),
])
@pytest.mark.timeout(20)  # before the fix some of them ran a live station until stopped
def test_a_baud_that_cannot_apply_is_refused(tmp_path: Path, capsys, argv: list[str],
                                             message: str) -> None:
    master, slave = os.openpty()   # a real serial device: the station would open it
    try:
        tty_path = os.ttyname(slave)
        argv = [a.replace("TTY", tty_path) for a in argv]
        assert cli("ground", *argv, "--flight-dir", str(tmp_path / "f")) == 2
    finally:
        os.close(slave)
        os.close(master)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "f").exists()


def test_bad_sonde_file_and_not_a_rawlog(tmp_path: Path, data_dir: Path, capsys) -> None:
    bad = tmp_path / "s.toml"
    bad.write_text("[sonde]\nmass_kg = -1\n")
    src = str(data_dir / "gpsd" / "ublox-lea-4h.log")
    assert cli("ground", "--source", src, "--sonde", str(bad)) == 2
    assert "mass_kg" in capsys.readouterr().err
    assert cli("replay", src) == 2
    assert "not a chutewind raw log" in capsys.readouterr().err


def test_an_output_never_overwrites_an_input_or_another_output(tmp_path: Path, data_dir: Path,
                                                                capsys) -> None:
    # --summary-json SOURCE overwrote the recording read; --rrd SOURCE truncated it before it
    # was read; --profile-csv PRIOR the prior; two products on one path lost the first
    src = tmp_path / "drop.log"
    src.write_bytes((data_dir / "gpsd" / "ublox-lea-4h.log").read_bytes())
    prior = tmp_path / "prior.BNA"
    prior.write_bytes((data_dir / "soundings" / "sharppy" / "14072800.BNA").read_bytes())
    before = src.read_bytes(), prior.read_bytes()
    for extra, message in [(["--summary-json", str(src)], "would overwrite the source"),
                           (["--flight-dir", str(tmp_path / "f"), "--rrd", str(src)],
                            "--rrd"),
                           (["--ground-msl", "0", "--prior", str(prior), "--profile-csv",
                             str(prior)], "would overwrite --prior"),
                           (["--fixes-csv", str(tmp_path / "x"), "--summary-json",
                             str(tmp_path / "x")], "would overwrite --fixes-csv")]:
        assert cli("ground", "--source", str(src), "--quiet", *extra) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert (src.read_bytes(), prior.read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["drop.log", "prior.BNA"]


def test_a_folder_holding_a_flight_is_not_written_over(tmp_path: Path, data_dir: Path,
                                                       capsys) -> None:
    # a recording read into a folder with an earlier raw log was appended to it (two flights
    # in one raw log, the earlier recording overwritten); a replay into the folder it reads
    # replaced the live run's run.json, which no replay can give back
    src = str(data_dir / "gpsd" / "ublox-lea-4h.log")
    fd = tmp_path / "fd"
    assert cli("ground", "--source", src, "--flight-dir", str(fd), "--quiet") == 0
    kept = {p.name: p.read_bytes() for p in fd.iterdir()}
    assert cli("ground", "--source", src, "--flight-dir", str(fd), "--quiet") == 2
    assert "holds an earlier run" in capsys.readouterr().err
    assert cli("replay", str(fd), "--flight-dir", str(fd), "--quiet") == 2
    assert "would overwrite the recorded run's run.json" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in fd.iterdir()} == kept
    assert cli("replay", str(fd), "--flight-dir", str(tmp_path / "again"), "--quiet") == 0


def test_a_cut_gzipped_dfile_is_read_up_to_the_cut(data_dir: Path, tmp_path: Path,
                                                   capsys) -> None:
    # it was an internal error (EOFError from gzip), exit 1, no products
    gz = data_dir / "dropsonde_rss903_2008" / "D20080815_173856_P.3.gz"
    cut = tmp_path / "cut.gz"
    cut.write_bytes(gz.read_bytes()[:gz.stat().st_size // 2])
    out = tmp_path / "s.json"
    assert cli("ground", "--source", str(cut), "--ground-msl", "0", "--no-predict",
               "--summary-json", str(out)) == 0
    err = capsys.readouterr().err
    assert "internal error" not in err, err
    assert "chutewind ground: warning: source file damage: truncated 1" in err, err
    assert json.loads(out.read_text())["sondes"][0]["fixes"] > 300


# --- real peers ----------------------------------------------------------------------------
def _spawn(*argv: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "tools.cli", *argv], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _flights():
    a = fly(FlightPlan(release_alt_msl_m=700.0, pre_release_s=8.0, on_ground_s=12.0,
                       rate_hz=2.0), WIND, rng=np.random.default_rng(41))
    b = fly(FlightPlan(release_alt_msl_m=600.0, pre_release_s=8.0, on_ground_s=12.0,
                       rate_hz=2.0, t_release_utc_s=1.75e9 + 5.0), WIND,
            rng=np.random.default_rng(42))
    return a, b


def _same_products(a: Path, b: Path) -> list[str]:
    names = sorted(p.name for p in a.iterdir()
                   if p.suffix in (".csv", ".json") and p.name != "run.json")
    assert names == sorted(p.name for p in b.iterdir()
                           if p.suffix in (".csv", ".json") and p.name != "run.json")
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n
    return names


@pytest.mark.timeout(120)
def test_udp_live_run_then_replay_is_byte_identical(tmp_path: Path) -> None:
    # two sondes over loopback UDP: one MAVLink (system id 3), one NMEA (its own port)
    live = tmp_path / "live"
    proc = _spawn("ground", "--source", "udpin:127.0.0.1:0", "--flight-dir", str(live),
                  "--ground-msl", "0", "--exit-on-landing", "--quiet-s", "1",
                  "--progress-s", "0.5")
    port = int(wait_line(proc, r"listening on 127\.0\.0\.1:(\d+)").group(1))
    fa, fb = _flights()
    sa = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sb = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        ma, nb = mavlink_chunks(fa, 3), nmea_chunks(fb)
        for i in range(max(len(ma), len(nb))):
            if i < len(ma):
                sa.sendto(ma[i].data, ("127.0.0.1", port))
            if i < len(nb):
                sb.sendto(nb[i].data, ("127.0.0.1", port))
            time.sleep(0.001)   # paced: loopback UDP drops bursts (docs/dependencies.md)
        out, err = proc.communicate(timeout=60)
    finally:
        sa.close()
        sb.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "all landed" in err
    summary = json.loads((live / "summary.json").read_text())
    ids = [s["id"] for s in summary["sondes"]]
    assert ids[0] == "3" and ids[1].startswith("127.0.0.1:")
    assert all(s["landed"] is not None for s in summary["sondes"])
    run = json.loads((live / "run.json").read_text())
    assert run["stopped_by"] == "all_landed" and run["latency"]["n"] > 100
    # replay: same options, other folder -> the same bytes
    rep = tmp_path / "replay"
    assert cli("replay", str(live / "raw.cwlog"), "--flight-dir", str(rep), "--ground-msl",
               "0", "--quiet") == 0
    names = _same_products(live, rep)
    assert {"fixes.csv", "profile.csv", "summary.json", "profile.3.csv"} <= set(names)
    # the flight folder itself: its raw log, with the settings it ran with (the ground
    # elevation here) - the same bytes without repeating the options
    rep2 = tmp_path / "replay2"
    assert cli("replay", str(live), "--flight-dir", str(rep2), "--quiet") == 0
    assert _same_products(live, rep2) == names



@pytest.mark.timeout(120)
@pytest.mark.parametrize(("part", "stopped_by"), [(1.0, "all_landed"), (0.5, "end_of_data")])
def test_the_end_of_stdin_ends_the_data(tmp_path: Path, part: float, stopped_by: str) -> None:
    # --end-on-stdin-eof (chutewind fly closes the station's stdin when the sonde exits):
    # the station reads all that was sent and stops at once - no 1000 s quiet period, and
    # also when the sonde never landed
    live = tmp_path / "live"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "ground", "--source", "udpin:127.0.0.1:0",
         "--flight-dir", str(live), "--ground-msl", "0", "--exit-on-landing", "--quiet-s",
         "1000", "--end-on-stdin-eof"], cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1"},
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = int(wait_line(proc, r"listening on 127\.0\.0\.1:(\d+)").group(1))
        chunks = nmea_chunks(_flights()[0])
        chunks = chunks[:int(len(chunks) * part)]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sk:
            for c in chunks:
                sk.sendto(c.data, ("127.0.0.1", port))
                time.sleep(0.001)
        t_close = time.monotonic()
        out, err = proc.communicate(timeout=60)      # closes the station's stdin first
        took = time.monotonic() - t_close
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    run = json.loads((live / "run.json").read_text())
    assert run["stopped_by"] == stopped_by
    assert run["bytes"] == sum(len(c.data) for c in chunks)
    print(f"stopped {took:.2f} s after stdin closed ({stopped_by})")
    assert took < 30.0                     # not the quiet period

@pytest.mark.timeout(60)
def test_ctrl_c_with_stdin_still_open_exits_cleanly(tmp_path: Path) -> None:
    # --end-on-stdin-eof reads stdin on a daemon thread; a Ctrl-C while stdin is still open
    # (chutewind fly's children, a hub in a terminal) must end the process with exit 0, not
    # with CPython's abort at shutdown over the buffered stdin's lock (exit 134: "Fatal
    # Python error: _enter_buffered_busy", which every such run gave before)
    proc = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "ground", "--source", "udpin:127.0.0.1:0",
         "--flight-dir", str(tmp_path / "live"), "--ground-msl", "0", "--end-on-stdin-eof"],
        cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1"}, stdin=subprocess.PIPE,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_line(proc, r"reading udpin")      # the last line before the session runs
        time.sleep(1.0)                        # in its loop (a Ctrl-C before: exit 130)
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=30)                       # stdin not closed
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdin.close()
    assert rc == 0 and "Fatal Python error" not in err, err
    assert json.loads((tmp_path / "live" / "run.json").read_text())["stopped_by"] == \
        "interrupted"


@pytest.mark.timeout(120)
def test_pty_live_run_stopped_by_ctrl_c(tmp_path: Path) -> None:
    # a sonde on a virtual serial port: NMEA written to the pty's far end; Ctrl-C (SIGINT)
    # mid-descent writes the products and exits 0
    live = tmp_path / "pty"
    proc = _spawn("ground", "--source", "pty", "--flight-dir", str(live), "--ground-msl", "0")
    far = wait_line(proc, r"connect the sonde to (\S+)").group(1)
    fa, _ = _flights()
    cut = fa.release_utc_s + 40.0
    with _CtrlCAfterWriting(proc, far) as w:
        for c in nmea_chunks(fa):
            if c.rx_time_s > cut:
                break
            os.write(w.fd, c.data)
            time.sleep(0.002)
    assert proc.returncode == 0, w.err
    summary = json.loads((live / "summary.json").read_text())
    (s,) = summary["sondes"]
    assert s["id"] == far and s["release"] is not None and s["landed"] is None
    assert any("never landed" in w for w in summary["warnings"])
    assert json.loads((live / "run.json").read_text())["stopped_by"] == "interrupted"
    rows = (live / "profile.csv").read_text().splitlines()
    assert len(rows) > 3      # the smoothed profile of what was flown
    rep = tmp_path / "replay"
    assert cli("replay", str(live / "raw.cwlog"), "--flight-dir", str(rep), "--ground-msl",
               "0", "--quiet") == 0
    _same_products(live, rep)


class _CtrlCAfterWriting:
    """``with _CtrlCAfterWriting(proc, far) as w: os.write(w.fd, ...)``: the pty's far end
    opened for writing; once the body is done, a second for the station to read it, then
    Ctrl-C (SIGINT) and its stderr in ``w.err``; the end closed and the process gone
    whatever happens."""

    def __init__(self, proc: subprocess.Popen, far: str) -> None:
        self.proc, self.err = proc, ""
        self.fd = os.open(far, os.O_WRONLY | os.O_NOCTTY)

    def __enter__(self) -> _CtrlCAfterWriting:
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        try:
            if kind is None:
                time.sleep(1.0)
                self.proc.send_signal(signal.SIGINT)
                _, self.err = self.proc.communicate(timeout=60)
        finally:
            os.close(self.fd)
            if self.proc.poll() is None:
                self.proc.kill()


def _rmc_first(data: bytes) -> bytes:
    """An epoch's sentences as a u-blox (and our emulator) prints them: RMC first, GGA
    after it."""
    lines = data.splitlines(keepends=True)
    return b"".join(sorted(lines, key=lambda s: s[3:6] != b"RMC"))


@pytest.mark.timeout(120)
def test_signal_lost_near_the_ground_after_an_rmc_is_a_landing(tmp_path: Path) -> None:
    # a receiver printing RMC before GGA whose link is lost near the ground between the two
    # (the radio horizon, or the station stopped): the last epoch is a fix without altitude.
    # The station took it for no altitude at all: "never landed (no landing seen in the
    # data)", no signal_lost_near_ground landing, no "last fix at" - as the same stream cut
    # one sentence earlier gave. The epoch before it (1/2 s earlier) had the altitude.
    live = tmp_path / "pty"
    proc = _spawn("ground", "--source", "pty", "--flight-dir", str(live), "--ground-msl", "0",
                  "--no-predict")
    far = wait_line(proc, r"connect the sonde to (\S+)").group(1)
    fa, _ = _flights()
    with _CtrlCAfterWriting(proc, far) as w:
        for c in nmea_chunks(fa):
            data = _rmc_first(c.data)
            if c.rx_time_s > fa.release_utc_s + 10 and b",M," in data and \
                    float(data.split(b"GGA,")[1].split(b",")[8]) < 20.0:
                os.write(w.fd, data.split(b"\r\n")[0] + b"\r\n")   # its RMC, then nothing
                break
            os.write(w.fd, data)
            time.sleep(0.002)
    assert proc.returncode == 0, w.err
    summary = json.loads((live / "summary.json").read_text())
    (s,) = summary["sondes"]
    assert s["last_fix"]["alt_msl_m"] is None        # the cut epoch: RMC only
    assert s["landed"] is not None, summary["warnings"]
    assert s["landed"]["detected_by"] == "signal_lost_near_ground"
    assert 0.0 < s["landed"]["alt_msl_m"] < 25.0
    assert not any("never landed" in w for w in summary["warnings"])


@pytest.mark.timeout(120)
def test_crash_loses_nothing_received(tmp_path: Path) -> None:
    # SIGKILL mid-descent: the raw log still holds every byte written to the pty (a lossless
    # link), the live profile and summary were already on disk, and a replay of the raw log
    # gives the products the killed run could not write
    live = tmp_path / "crash"
    proc = _spawn("ground", "--source", "pty", "--flight-dir", str(live), "--ground-msl", "0")
    far = wait_line(proc, r"connect the sonde to (\S+)").group(1)
    fa, _ = _flights()
    sent = 0
    fd = os.open(far, os.O_WRONLY | os.O_NOCTTY)
    try:
        for c in nmea_chunks(fa):
            if c.rx_time_s > fa.release_utc_s + 60.0:
                break
            sent += os.write(fd, c.data)
            time.sleep(0.002)
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not (live / "profile.csv").exists():
            time.sleep(0.2)
        time.sleep(3.0)   # let the station read the tail and rewrite the live products
        assert (live / "profile.csv").read_text().count("\n") > 3    # the live profile
        assert json.loads((live / "summary.json").read_text())["sondes"][0]["state"] == "descent"
        proc.kill()
        proc.communicate(timeout=30)
    finally:
        os.close(fd)
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    from protocol.rawlog import RawLogReader

    reader = RawLogReader(live / "raw.cwlog")
    logged = sum(len(c.data) for c in reader)
    assert logged == sent and reader.stats.damaged == 0
    rep = tmp_path / "replay"
    assert cli("replay", str(live / "raw.cwlog"), "--flight-dir", str(rep), "--ground-msl",
               "0", "--quiet") == 0
    doc = json.loads((rep / "summary.json").read_text())
    assert doc["sondes"][0]["release"] is not None
    assert (rep / "fixes.csv").read_text().count("\n") > 100


@pytest.mark.parametrize(("rel", "said"), [
    ("dropsonde_qc_eurec4a/D20200122_152800QC.nc", "is an ASPEN QC netCDF file"),
    ("dropsonde/D20240811_174332QC.csv", "is an ASPEN QC CSV file"),
    ("dropsonde_rss903_2008/D20080815_172011_PQC.eol.gz", "is an NCAR EOL sounding file"),
    ("soundings/iem/raob_1999-05-04_00Z_56stations.json", "is a wind profile (iem-json)"),
])
def test_a_reference_file_as_source_says_which_command_reads_it(
        data_dir: Path, tmp_path: Path, capsys, rel: str, said: str) -> None:
    # real files of tests/data (tests/data/SOURCES.md) that are a drop's quality-controlled
    # profile or a sounding, not telemetry: one line naming the command that reads them,
    # exit 2, no folder made (they used to run as bytes and exit 0 with empty products)
    src = data_dir / rel
    out = tmp_path / "out"
    assert cli("ground", "--source", str(src), "--flight-dir", str(out)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0], err
    assert ("chutewind convert" in err[0]) == ("profile (" not in said)
    assert not out.exists()
    assert cli("review", str(src), "--out", str(tmp_path / "r.rrd"), "--viewer", "none") == 2
    assert said in capsys.readouterr().err and not (tmp_path / "r.rrd").exists()


def test_an_output_that_is_a_pipe_or_device_is_refused(tmp_path: Path, capsys) -> None:
    # products are renamed over their paths: over /dev/full (as root) that replaced the
    # device with a file once; refused in one line before anything is written (a FIFO here:
    # a test must not risk a real device)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    src = tmp_path / "noise.bin"
    src.write_bytes(b"\x00" * 100)
    out = tmp_path / "out"
    for opt in ("--summary-json", "--profile-csv", "--fixes-csv"):
        assert cli("ground", "--source", str(src), "--flight-dir", str(out), opt,
                   str(fifo)) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"{opt} {fifo} is not a regular file" in err[0], err
    assert not out.exists()
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
