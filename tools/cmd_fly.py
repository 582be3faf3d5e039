"""``chutewind fly``: a whole flight test in one command.

Runs ``chutewind sonde`` and ``chutewind ground`` as two processes over a real link (UDP on a
free loopback port, or a pty the sonde makes), faster than real time; shows progress from
the station's own progress lines; at the end prints the wind profile, predicted against
actual impact, the wind error against the emulator's truth, and the flight folder. See
docs/rerun-fly.md. Orchestration and reporting only: the science is in the two commands.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from ground.folders import (
    PROFILE_NAME,
    RAWLOG_NAME,
    SONDE_RUN_NAME,
    SUMMARY_NAME,
    TRUTH_NAME,
    default_flight_dir,
)
from tools.cmd_review import add_viewer_arguments, viewer_settings

if TYPE_CHECKING:
    from physics.profiles import WindProfile

DEFAULT_SCENARIO = "c9_10k"
DEFAULT_SPEED = 20.0
#: ``--speed max``: as fast as the station keeps up with. The sonde alone runs at 600-900x
#: (docs/sonde.md); the station costs about GROUND_S_PER_SIM_S of one core per second of
#: flight (the impact predictions, one every second or more of data) plus GROUND_S_PER_FIX
#: per receiver epoch (decoding, tracking, the wind filter, the Rerun recording), measured
#: with benchmarks/bench_fly.py on g12_25k (0.59 ms per fix for the station and 0.36 ms
#: for its recording; 2.4 ms per second of flight for the predictions). "max"
#: paces the sonde so that the station needs MAX_GROUND_LOAD of a core on average, at most
#: MAX_SPEED times real time. Bursts above the average (predictions from high up cost more
#: than near the ground) are absorbed by the station's reader thread (ground.linkreader):
#: a pty holds only about 18 KB and a UDP socket's buffer is finite, but the station reads
#: them while it works.
GROUND_S_PER_SIM_S = 2.4e-3
GROUND_S_PER_FIX = 0.95e-3
MAX_GROUND_LOAD = 1.0
MAX_SPEED = 1000.0
#: Wall seconds the station waits after the last landing before it stops (--quiet-s) while
#: the sonde still runs; once the sonde exited the station stops when it read all it sent.
QUIET_S = 0.5
#: Wall seconds we wait for the station to stop by itself after the sonde ended.
GROUND_GRACE_S = 15.0
#: Wall seconds children get to stop after SIGTERM before they are killed.
STOP_TIMEOUT_S = 20.0
#: Predictions from lower than this above the ground are not shown (they are the landing).
PREDICTION_FLOOR_AGL_M = 20.0
#: Wall seconds between progress lines (a change of state is shown at once).
PROGRESS_S = 2.0
#: The truth comparison window: from this height above the ground to this far below the
#: release (the sonde still carries the aircraft's speed just after release).
TRUTH_FLOOR_AGL_M = 100.0
TRUTH_TOP_BELOW_RELEASE_M = 200.0

PROGRESS_RE = re.compile(
    r"sonde (?P<id>\S+): (?P<state>[^,|]+), (?P<fixes>\d+) fixes(?:, (?P<alt>-?\d+) m)?"
    r"(?:, wind (?P<spd>[\d.]+) m/s from (?P<dir>\d+) \+/- (?P<sig>[\d.]+))?")
LISTEN_RE = re.compile(r"listening on (?P<host>[^\s:]+):(?P<port>\d+)")
PTY_RE = re.compile(r"pty far end: (?P<path>\S+)")
SONDE_LINE_RE = re.compile(r"^sonde \S+: t=\s*(?P<t>[\d.]+) s\s+(?P<what>.*)$")


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "fly", help="a whole flight test: the sonde emulator and the ground station over a "
                    "real link, then the wind profile, impact and errors",
        description="Fly the emulated sonde (chutewind sonde) to the ground station "
                    "(chutewind ground) as two processes over a real link, faster than real "
                    "time, and report the wind profile, the predicted against the actual "
                    "impact and the wind error against the emulator's truth. Everything goes "
                    "to a flight folder: raw log, products, truth, Rerun recording.")
    p.add_argument("--scenario", metavar="FILE|NAME", default=DEFAULT_SCENARIO,
                   help=f"scenario file or shipped name (default {DEFAULT_SCENARIO}; "
                        "chutewind sonde --list)")
    p.add_argument("--link", choices=("udp", "pty"), default="udp",
                   help="UDP on a free loopback port (default) or a virtual serial port")
    p.add_argument("--proto", choices=("nmea", "ubx", "mavlink"), default=None,
                   help="telemetry protocol (default: the scenario's); ubx flies a u-blox "
                        "receiver and relays its UBX")
    p.add_argument("--speed", default=str(DEFAULT_SPEED), metavar="N|max",
                   help=f"times real time (default {DEFAULT_SPEED:g}); max: as fast as the "
                        "ground station keeps up")
    p.add_argument("--flight-dir", metavar="D",
                   help="flight folder (default flights/<UTC time>/; must be new or empty)")
    p.add_argument("--seed", type=int, default=None, metavar="N",
                   help="seed of the receiver errors and link impairment")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--stations", type=int, default=0, metavar="N",
                   help="N ground stations hear the sonde, each through its own impaired "
                        "radio (station 2 loses it for a stretch), and publish to a broker "
                        "fly starts; a hub merges them (docs/network.md; default 0: one "
                        "station, no broker)")
    add_viewer_arguments(p, "auto")
    return p


# --- pacing, commands ---------------------------------------------------------------------------
def resolve_speed(text: str, rate_hz: float) -> float:
    """Times real time for ``--speed`` (``max``: module constants)."""
    from tools.errors import UsageError

    t = text.strip().lower()
    if t == "max":
        cost = GROUND_S_PER_SIM_S + GROUND_S_PER_FIX * max(rate_hz, 0.0)
        return round(min(MAX_SPEED, MAX_GROUND_LOAD / cost))
    try:
        v = float(t)
    except ValueError:
        raise UsageError(f"--speed must be a positive number or 'max', got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise UsageError(f"--speed must be a positive number or 'max', got {text!r}")
    return v


def cli_command(*args: str) -> list[str]:
    """A chutewind subcommand run with this interpreter (no PATH needed)."""
    return [sys.executable, "-m", "tools.cli", *args]


def _fmt_cmd(cmd: list[str]) -> str:
    return " ".join(cmd[2:] if cmd[:2] == [sys.executable, "-m"] else cmd)


# --- the two processes ----------------------------------------------------------------------------
@dataclass
class Child:
    """A child process with its stderr read line by line into a shared queue and a log file."""

    name: str
    cmd: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None
    rc: int | None = None
    tail: list[str] = field(default_factory=list)

    def start(self, lines: queue.Queue, *, stdin_pipe: bool = False) -> None:
        from ground.viz.procs import die_with_parent

        env = dict(os.environ, PYTHONUNBUFFERED="1")
        # a session of its own: a Ctrl-C in the terminal reaches us only, and we stop the
        # children cleanly (SIGTERM: products written, exit 0); if we are killed, Linux
        # sends them the SIGTERM (the parent-death signal)
        self.proc = subprocess.Popen(self.cmd,
                                     stdin=subprocess.PIPE if stdin_pipe else subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     text=True, bufsize=1, env=env, start_new_session=True,
                                     preexec_fn=die_with_parent)
        logf = open(self.log_path, "w", encoding="utf-8")  # noqa: SIM115 - closed by the reader
        logf.write(f"$ {_fmt_cmd(self.cmd)}\n")
        threading.Thread(target=self._read, args=(self.proc.stderr, logf, lines),
                         name=f"fly-{self.name}", daemon=True).start()

    def _read(self, stream: IO[str], logf: IO[str], lines: queue.Queue) -> None:
        try:
            for line in stream:
                logf.write(line)
                line = line.rstrip("\n")
                self.tail = (self.tail + [line])[-20:]
                lines.put((self.name, line))
        finally:
            logf.close()
            lines.put((self.name, None))

    def send_line(self, text: str = "") -> None:
        """A line to the child's stdin (started with ``stdin_pipe``); ignored once it ended."""
        if self.proc is None or self.proc.stdin is None:
            return
        with contextlib.suppress(OSError):
            self.proc.stdin.write(text + "\n")
            self.proc.stdin.flush()

    def close_stdin(self) -> None:
        """Close the child's stdin (started with ``stdin_pipe``): its end of input."""
        if self.proc is not None and self.proc.stdin is not None:
            with contextlib.suppress(OSError):
                self.proc.stdin.close()

    def poll(self) -> int | None:
        if self.proc is not None and self.rc is None:
            self.rc = self.proc.poll()
        return self.rc

    @property
    def running(self) -> bool:
        return self.proc is not None and self.poll() is None

    def stop(self) -> None:
        """SIGTERM (the commands stop cleanly on it)."""
        if self.running:
            assert self.proc is not None
            self.proc.send_signal(signal.SIGTERM)

    def wait(self, timeout_s: float) -> int | None:
        if self.proc is None:
            return None
        self.close_stdin()
        try:
            self.rc = self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.rc = self.proc.wait(5.0)
        return self.rc


@dataclass
class Flight:
    """What the run needs and learns."""

    flight_dir: Path
    scenario: Any
    proto: str
    link: str
    speed: float
    viewer: dict[str, Any]
    quiet: bool
    seed: int | None
    scenario_arg: str = DEFAULT_SCENARIO
    sonde_file: Path | None = None
    ground_msl_m: float = 0.0
    source: str = ""
    started: float = 0.0
    wall_s: float = 0.0
    interrupted: bool = False
    last_progress: str = ""
    last_progress_t: float = -math.inf
    last_fixes: int = -1
    notes: list[str] = field(default_factory=list)


def _say(fl: Flight, text: str) -> None:
    if not fl.quiet:
        print(f"fly: {text}", file=sys.stderr, flush=True)


def _ground_cmd(fl: Flight, source: str) -> list[str]:
    cmd = cli_command("ground", "--source", source, "--flight-dir", str(fl.flight_dir),
                      "--ground-msl", repr(fl.ground_msl_m), "--exit-on-landing",
                      "--quiet-s", repr(QUIET_S), "--progress-s", "0.5", "--end-on-stdin-eof")
    if fl.sonde_file is not None:
        cmd += ["--sonde", str(fl.sonde_file)]
    # the station records the flight itself, and feeds the live view if one was asked for
    cmd += ["--rrd", str(fl.flight_dir / "flight.rrd")]
    v = fl.viewer
    if v["mode"] == "connect":
        cmd += ["--connect", v["connect_url"]]
    elif v["mode"] == "serve":
        cmd += ["--serve", "--viewer-port", str(v["web_grpc_port"]),
                "--web-port", str(v["web_port"])]
    else:
        cmd += ["--viewer", v["mode"]]
    return cmd


def _sonde_cmd(fl: Flight, link: str) -> list[str]:
    cmd = cli_command("sonde", "--scenario", fl.scenario_arg,
                      "--link", link, "--proto", fl.proto, "--speed", repr(fl.speed),
                      "--truth", str(fl.flight_dir / TRUTH_NAME),
                      "--summary-json", str(fl.flight_dir / SONDE_RUN_NAME))
    if fl.seed is not None:
        cmd += ["--seed", str(fl.seed)]
    if fl.proto == "ubx":  # a UBX relay of a u-blox receiver
        cmd += ["--gps-proto", "ubx"]
    return cmd


def _progress(fl: Flight, who: str, line: str) -> bool:
    """Our progress line from a child's line (the station's progress: state, altitude,
    wind; the sonde's state changes and events). True when the station's line shows new
    fixes (it is still working through data)."""
    t = time.monotonic() - fl.started
    if who == "ground":
        m = PROGRESS_RE.search(line)
        if m is None:
            return False
        moved = int(m["fixes"]) != fl.last_fixes
        fl.last_fixes = int(m["fixes"])
        if fl.quiet:
            return moved
        txt = f"sonde {m['id']} {m['state'].strip()}"
        if m["alt"] is not None:
            txt += f", {int(m['alt']):5d} m MSL"
        if m["spd"] is not None:
            txt += f", wind {m['spd']} m/s from {m['dir']} +/- {m['sig']}"
        txt += f", {m['fixes']} fixes"
        state = f"{m['id']} {m['state'].strip()}"
        if state != fl.last_progress or t - fl.last_progress_t >= PROGRESS_S:
            fl.last_progress, fl.last_progress_t = state, t
            print(f"fly: {t:6.1f} s  {txt}", file=sys.stderr, flush=True)
        return moved
    if not fl.quiet:
        m = SONDE_LINE_RE.match(line)
        if m is not None and ("state" in m["what"] or "event release" in m["what"]
                              or "event landing" in m["what"]):
            print(f"fly: {t:6.1f} s  sonde (flight time {float(m['t']):.0f} s): {m['what']}",
                  file=sys.stderr, flush=True)
    return False


def next_line(lines: queue.Queue, closed: set[str], timeout_s: float = 0.2
              ) -> tuple[str, str | None]:
    """The next (child, line) the children printed, or ("", None) after ``timeout_s``; a
    child whose output ended is added to ``closed`` (and its None returned)."""
    try:
        who, line = lines.get(timeout=timeout_s)
    except queue.Empty:
        return "", None
    if line is None:
        closed.add(who)
    return who, line


class Supervisor:
    """The station and the sonde as two children, followed line by line until both ended.

    One step at a time (:meth:`step`): a child's line may release the held sonde (the station
    listens) or start the station (the sonde's pty is up); the sonde's end closes the station's
    stdin (it reads what is in the link and stops); a failed child stops the other; a station
    that sees no landing is stopped :data:`GROUND_GRACE_S` after the data ended and it went
    quiet. Ctrl-C (:meth:`interrupt`) stops both, a second one kills them.
    """

    def __init__(self, fl: Flight) -> None:
        self.fl = fl
        self.lines: queue.Queue = queue.Queue()
        self.sonde = Child("sonde", [], fl.flight_dir / "sonde.log")
        self.ground = Child("ground", [], fl.flight_dir / "ground.log")
        self.sonde_held = False
        self.sonde_end_t: float | None = None
        self.ground_busy_t = time.monotonic()
        self.stopping = False
        self.closed: set[str] = set()
        self.interrupts = 0

    def start(self) -> None:
        """Start the children in the order the link needs."""
        fl = self.fl
        fl.started = time.monotonic()
        if fl.link == "udp":
            # both start at once on a free loopback port (their start-up, imports and the
            # truth flight, a second or two, overlaps); the sonde, set up, holds until the
            # station says it is listening, so not a datagram is sent before
            from protocol.ports import free_port

            port = free_port(kind=socket.SOCK_DGRAM)
            fl.source = f"udp 127.0.0.1:{port}"
            self.ground.cmd = _ground_cmd(fl, f"udpin:127.0.0.1:{port}")
            self.ground.start(self.lines, stdin_pipe=True)
            self.sonde.cmd = _sonde_cmd(fl, f"udpout:127.0.0.1:{port}") + ["--start-on-stdin"]
            self.sonde.start(self.lines, stdin_pipe=True)
            self.sonde_held = True
        else:
            # the sonde makes the pty, prints its far end and waits for the station to open it
            self.sonde.cmd = _sonde_cmd(fl, "pty")
            self.sonde.start(self.lines)

    def on_line(self, who: str, line: str) -> None:
        """A child's line: the hand-offs between them, and our progress."""
        if who == "ground" and self.sonde_held and LISTEN_RE.search(line):
            self.sonde.send_line()
            self.sonde_held = False
        elif who == "sonde" and self.ground.proc is None and (m := PTY_RE.search(line)):
            self.fl.source = f"pty {m['path']}"
            self.ground.cmd = _ground_cmd(self.fl, m["path"])
            self.ground.start(self.lines, stdin_pipe=True)
        if who == "ground" and _progress(self.fl, who, line):
            self.ground_busy_t = time.monotonic()
        elif who == "sonde":
            _progress(self.fl, who, line)

    def stop_both(self) -> None:
        self.stopping = True
        self.sonde.stop()
        self.ground.stop()

    def step(self) -> bool:
        """Read one line (or wait 0.2 s), act on the children's state; True when done."""
        sonde, ground = self.sonde, self.ground
        who, line = next_line(self.lines, self.closed)
        if line is not None:
            self.on_line(who, line)
        s_rc, g_rc = sonde.poll(), ground.poll()
        if sonde.proc is not None and s_rc is not None and self.sonde_end_t is None:
            self.sonde_end_t = time.monotonic()
            # all it sent is in the link now: the station reads that and stops
            # (--end-on-stdin-eof) instead of waiting out its quiet period
            ground.close_stdin()
        failed = (ground.proc is not None and g_rc not in (None, 0)) \
            or (sonde.proc is not None and s_rc not in (None, 0, 3))
        if failed and not self.stopping:
            self.stop_both()
        if sonde.proc is None and ground.proc is not None and g_rc is not None:
            return True                        # the station ended before the sonde started
        if ground.proc is None and sonde.proc is not None and s_rc is not None:
            return True                        # the sonde ended before the station started
        if self.sonde_end_t is not None and ground.running and not self.stopping \
                and time.monotonic() - max(self.sonde_end_t, self.ground_busy_t) \
                > GROUND_GRACE_S:
            self.stopping = True
            self.fl.notes.append(f"the station saw no landing: stopped {GROUND_GRACE_S:g} s "
                                 "after the data ended")
            ground.stop()
        started = {c.name for c in (sonde, ground) if c.proc is not None}
        return not sonde.running and not ground.running and started <= self.closed

    def interrupt(self) -> None:
        """Ctrl-C: the first stops both children cleanly, the next kills them."""
        self.interrupts += 1
        self.fl.interrupted = True
        if self.interrupts == 1:
            _say(self.fl, "interrupted: stopping the sonde and the station (Ctrl-C again to "
                          "kill them)")
            self.stop_both()
            return
        for c in (self.sonde, self.ground):
            if c.running:
                assert c.proc is not None
                c.proc.kill()


def fly_processes(fl: Flight) -> tuple[Child, Child]:
    """Start the station and the sonde, follow them until both ended (:class:`Supervisor`);
    Ctrl-C stops both cleanly."""
    sup = Supervisor(fl)
    sup.start()
    while True:
        try:
            if sup.step():
                break
        except KeyboardInterrupt:
            sup.interrupt()
    for c in (sup.sonde, sup.ground):
        c.wait(STOP_TIMEOUT_S)
    fl.wall_s = time.monotonic() - fl.started
    return sup.sonde, sup.ground


# --- the report --------------------------------------------------------------------------------------
def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return doc if isinstance(doc, dict) else None


def read_station_profile(path: Path) -> WindProfile | None:
    """The station's profile CSV (physics.profiles, the one reader), or None if it is absent
    or unreadable (the summary then says there is no profile)."""
    from physics.profiles import read_profile

    try:
        return read_profile(path, "profile")
    except (OSError, ValueError):
        return None


def truth_bins(truth: dict[str, Any], bin_m: float) -> dict[int, tuple[float, float]]:
    """The truth's wind (every 10 m where the sonde passed) averaged per profile bin:
    {floor(z / bin_m): (east, north)}."""
    w = truth.get("wind") or {}
    acc: dict[int, list[float]] = {}
    for z, e, n in zip(w.get("alt_msl_m", []), w.get("wind_e_ms", []), w.get("wind_n_ms", []),
                       strict=False):
        b = math.floor(z / bin_m)
        a = acc.setdefault(b, [0.0, 0.0, 0])
        a[0] += e
        a[1] += n
        a[2] += 1
    return {b: (a[0] / a[2], a[1] / a[2]) for b, a in acc.items()}


def wind_error(prof: WindProfile, truth: dict[str, Any], bin_m: float,
               ground_msl_m: float) -> tuple[float, int, float, float]:
    """RMS vector difference (m/s) of the profile against the truth over the comparison
    window (module constants), the number of bins, and the window (m MSL)."""
    from ground.wind.evaluate import rms_vector_error

    rel = (truth.get("release") or {}).get("alt_msl_m")
    lo = ground_msl_m + TRUTH_FLOOR_AGL_M
    hi = (rel - TRUTH_TOP_BELOW_RELEASE_M) if rel is not None else math.inf
    ours = {math.floor(z / bin_m): (float(e), float(n))
            for z, e, n in zip(prof.alt_msl_m, prof.wind_e_ms, prof.wind_n_ms, strict=True)
            if lo <= z <= hi}
    rms, n = rms_vector_error(ours, truth_bins(truth, bin_m))
    return rms, n, lo, hi


def profile_table(prof: WindProfile | None, truth: dict[str, Any] | None, bin_m: float,
                  max_rows: int = 16) -> list[str]:
    """A compact table: the bins nearest every ``step`` metres (100, 250, 500, 1000 or
    2000 m: the finest that fits in ``max_rows``), with the truth beside them."""
    from physics.wind import wind_from_deg

    if prof is None:
        return ["(no wind profile)"]
    alts = prof.alt_msl_m
    span = prof.alt_max_m - prof.alt_min_m
    step = next((s for s in (100.0, 250.0, 500.0, 1000.0, 2000.0) if span / s < max_rows),
                5000.0)
    tb = truth_bins(truth, bin_m) if truth else {}
    head = "   alt m MSL   speed m/s   from deg   sigma m/s"
    if tb:
        head += "   truth m/s   from deg   error m/s"
    out = [head]
    levels = [k * step for k in range(math.ceil(prof.alt_min_m / step),
                                      math.floor(prof.alt_max_m / step) + 1)]
    for z in reversed(levels):
        i = int(abs(alts - z).argmin())
        if abs(alts[i] - z) > bin_m:
            continue
        e, n = float(prof.wind_e_ms[i]), float(prof.wind_n_ms[i])
        sigma = float(prof.sigma_ms[i]) if prof.sigma_ms is not None else math.nan
        line = (f"   {alts[i]:9.0f}   {math.hypot(e, n):9.2f}   "
                f"{float(wind_from_deg(e, n)):8.0f}   {sigma:9.2f}")
        t = tb.get(math.floor(alts[i] / bin_m))
        if t is not None:
            err = math.hypot(e - t[0], n - t[1])
            line += (f"   {math.hypot(*t):9.2f}   {float(wind_from_deg(*t)):8.0f}   "
                     f"{err:9.2f}")
        out.append(line)
    return out


def impact_lines(sonde_doc: dict[str, Any] | None, truth: dict[str, Any] | None,
                 ground_msl_m: float) -> list[str]:
    """Predicted against actual landing: the truth's impact, the station's detected landing
    and the predictions from about the release, 75 %, 50 % and 25 % of the height and the
    last one."""
    from physics.geodesy import distance_m

    out = []
    imp = (truth or {}).get("impact")
    if imp:
        out.append(f"actual impact (emulator truth): {imp['lat_deg']:.6f}, {imp['lon_deg']:.6f}"
                   f" at {imp['time_utc']}")
    landed = (sonde_doc or {}).get("landed")
    if landed and landed.get("lat_deg") is not None:
        txt = f"landing seen by the station:    {landed['lat_deg']:.6f}, {landed['lon_deg']:.6f}"
        if imp:
            txt += (f", {distance_m(imp['lat_deg'], imp['lon_deg'], landed['lat_deg'], landed['lon_deg']):.1f} m"
                    " from the actual impact")
        out.append(txt)
    preds = (sonde_doc or {}).get("predicted_impacts") or []
    # predictions made from the ground are the landing itself (no fall left to predict)
    preds = [p for p in preds if p.get("lat_deg") is not None
             and p.get("from_alt_msl_m", 0.0) > ground_msl_m + PREDICTION_FLOOR_AGL_M]
    if not preds:
        out.append("no landing predictions (the station made none)")
        return out
    top = max(p["from_alt_msl_m"] for p in preds)
    picks: list[dict[str, Any]] = []
    for frac in (1.0, 0.75, 0.5, 0.25):
        z = ground_msl_m + frac * (top - ground_msl_m)
        p = min(preds, key=lambda q: abs(q["from_alt_msl_m"] - z))
        if p not in picks:
            picks.append(p)
    if preds[-1] not in picks:
        picks.append(preds[-1])
    out.append("   predicted from m MSL   lat          lon            CEP90 m   miss m")
    for p in picks:
        miss = distance_m(imp["lat_deg"], imp["lon_deg"], p["lat_deg"], p["lon_deg"]) \
            if imp else math.nan
        cep = p.get("cep90_m")
        out.append(f"   {p['from_alt_msl_m']:17.0f}   {p['lat_deg']:10.6f}   {p['lon_deg']:11.6f}"
                   f"   {cep if cep is not None else math.nan:7.0f}   {miss:6.0f}")
    return out


def report(fl: Flight, sonde: Child, ground: Child, rrd: Path | None) -> list[str]:
    """The closing lines (stdout)."""
    d = fl.flight_dir
    summary = _read_json(d / SUMMARY_NAME) or {}
    truth = _read_json(d / TRUTH_NAME)
    sj = _read_json(d / SONDE_RUN_NAME) or {}
    settings = summary.get("settings") or {}
    bin_m = float(settings.get("bin_m") or 50.0)
    sondes = summary.get("sondes") or []
    primary = summary.get("primary_sonde")
    doc = next((s for s in sondes if s.get("id") == primary), sondes[0] if sondes else None)
    sim = sj.get("sim_time_s")
    out = []
    head = f"{fl.scenario.name}: {fl.proto} over {fl.source or fl.link}, paced {fl.speed:g}x"
    if sim:
        head += (f"; {sim:.0f} s of flight in {fl.wall_s:.1f} s "
                 f"({sim / max(fl.wall_s, 1e-9):.0f}x real time)")
    out.append(head)
    if doc is not None:
        out.append(f"sonde {doc.get('id')}: {doc.get('state', '?').replace('_', ' ')}, "
                   f"{doc.get('fixes', 0)} fixes, {doc.get('rejected_frames', 0)} damaged frames")
    prof = read_station_profile(d / PROFILE_NAME)
    out.append("")
    kind = "smoothed" if doc and (doc.get("wind") or {}).get("smoothed") else "live"
    out.append(f"wind profile ({kind}, {bin_m:g} m bins; truth from the emulator):")
    out += profile_table(prof, truth, bin_m)
    if truth and prof is not None:
        rms, n, lo, hi = wind_error(prof, truth, bin_m, fl.ground_msl_m)
        out.append(f"wind error against the truth: RMS {rms:.2f} m/s over {n} bins "
                   f"({lo:.0f} to {hi:.0f} m MSL)")
    out.append("")
    out += impact_lines(doc, truth, fl.ground_msl_m)
    sent = (sj.get("downlink") or {}).get("bytes_out")
    got = (summary.get("link") or {}).get("bytes")
    if sent is not None and got is not None:
        out.append("")
        out.append(f"link: the sonde sent {sent:,} bytes, the station received {got:,} "
                   f"({100.0 * got / max(sent, 1):.1f} %)")
    out += [f"note: {n}" for n in fl.notes]
    out.append("")
    files = sorted(p.name for p in d.iterdir() if p.is_file())
    out.append(f"flight folder: {d}/ ({', '.join(files)})")
    if rrd is not None and rrd.is_file():
        out.append(f"open the recording: rerun {rrd}")
        out.append(f"with the emulator's truth beside the estimates: chutewind review {d}")
    return out


# --- run ----------------------------------------------------------------------------------------------
def run(args: argparse.Namespace) -> int:
    from firmware_sim.scenario import load_scenario
    from ground.sonde import make_sonde, sonde_to_toml
    from tools.errors import UsageError

    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    if not 0 <= args.stations <= 8:
        raise UsageError(f"--stations must be 0-8 (0, the default: one station and no "
                         f"broker), got {args.stations}")
    if args.stations and args.link != "udp":
        raise UsageError("--stations hear the sonde over UDP: --link pty is one receiver")
    viewer = viewer_settings(args)
    scenario = load_scenario(args.scenario)
    speed = resolve_speed(args.speed, scenario.receiver.rate_hz)
    d = Path(args.flight_dir) if args.flight_dir else default_flight_dir()
    if d.exists() and (not d.is_dir() or any(d.iterdir())):
        raise UsageError(f"flight folder {d} exists and is not empty: give a new one")
    d.mkdir(parents=True, exist_ok=True)
    fl = Flight(d, scenario, args.proto or scenario.downlink.proto, args.link, speed, viewer,
                args.quiet, args.seed, args.scenario)
    # what a real user knows: the sonde they built and the drop zone's elevation
    sd = scenario.sonde
    sonde = make_sonde({k: v for k, v in sd.as_dict().items() if k != "reynolds_drag"})
    fl.sonde_file = d / "sonde.toml"
    fl.sonde_file.write_text(sonde_to_toml(sonde, f"the sonde of scenario {scenario.name}"),
                             encoding="utf-8")
    if sd.reynolds_drag:
        fl.notes.append("the scenario's sonde has a Reynolds-dependent drag; the station "
                        "assumes a constant one")
    fl.ground_msl_m = scenario.release.ground_msl_m
    if args.stations:
        from tools.fly_network import run_network

        # every station and the hub do a station's work: max shares the machine among them
        if args.speed.strip().lower() == "max":
            fl.speed = max(1.0, round(speed / (args.stations + 1)))
        _say(fl, f"scenario {scenario.name}, {fl.proto} to {args.stations} stations and a "
                 f"hub, {fl.speed:g}x real time, flight folder {d}")
        return run_network(fl, args.stations)
    _say(fl, f"scenario {scenario.name}, {fl.proto} over {fl.link}, {speed:g}x real time, "
             f"flight folder {d}")
    sonde_c, ground_c = fly_processes(fl)
    for c in (sonde_c, ground_c):
        if c.proc is None:
            continue
        if c.rc not in (0, 3) and not (fl.interrupted and c.rc in (-signal.SIGTERM, 130)):
            print(f"chutewind fly: {c.name} failed (exit {c.rc}); last lines:",
                  file=sys.stderr)
            for line in c.tail[-8:]:
                print(f"  {line}", file=sys.stderr)
    if ground_c.proc is None or not (d / RAWLOG_NAME).is_file():
        print("chutewind fly: the station never started; see "
              f"{d / 'ground.log'} and {d / 'sonde.log'}", file=sys.stderr)
        return 1
    rrd = d / "flight.rrd"
    for line in report(fl, sonde_c, ground_c, rrd):
        print(line, flush=True)
    ok = ground_c.rc == 0 and sonde_c.rc in (0, None)
    return 0 if ok or fl.interrupted else 1

