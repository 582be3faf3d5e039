"""``chutewind fly --stations N``: one sonde heard by N ground stations, one hub.

Processes: a Mosquitto broker (``tools.broker``), ``chutewind hub`` on it, N ``chutewind
ground --publish`` stations each listening on its own UDP port, and the sonde. The sonde
transmits once; a radio fan-out (:class:`FanOut`, a thread here) gives every station its
own copy through its own seeded link impairment (``protocol.impair``): different loss and
latency, and station 2 loses the sonde for a stretch of the descent (an outage from
:data:`OUTAGE_START` to :data:`OUTAGE_END` of the fall). The stations publish what they
accept; the hub merges them. The report shows what each station got, the gaps each had,
and the merged profile against the emulator's truth: the merged track has no gap where only
one station had one. Orchestration and reporting only: the science is in the commands.
"""

from __future__ import annotations

import contextlib
import math
import queue
import re
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ground.folders import PROFILE_NAME, SONDE_RUN_NAME, SUMMARY_NAME, TRUTH_NAME
from protocol.impair import ImpairmentParams
from tools.cmd_fly import (
    GROUND_GRACE_S,
    QUIET_S,
    STOP_TIMEOUT_S,
    Child,
    Flight,
    _progress,
    _read_json,
    _say,
    _sonde_cmd,
    cli_command,
    impact_lines,
    next_line,
    profile_table,
    read_station_profile,
    wind_error,
)

if TYPE_CHECKING:
    from physics.profiles import WindProfile

#: The stretch of the fall (fractions of the descent time) during which station 2 hears
#: nothing: the sonde behind a hill.
OUTAGE_START = 0.30
OUTAGE_END = 0.55
#: Each station's own radio: (random loss, latency s, jitter s); station i takes row i % 3.
STATION_LINKS = ((0.02, 0.05, 0.01), (0.01, 0.10, 0.02), (0.05, 0.20, 0.05))
#: Wall seconds we wait for the hub to finish after the last station ended.
HUB_GRACE_S = 30.0
#: Sonde seconds the fan-out's clock runs on past the last epoch heard.
CLOCK_COAST_S = 1.0
#: Receive buffer asked for the fan-out's socket (bytes).
RCVBUF_BYTES = 4 << 20
LISTEN_RE = re.compile(r"listening on (?P<host>[^\s:]+):(?P<port>\d+)")


def station_impairments(n: int, seed: int, outage: tuple[float, float] | None
                        ) -> list[ImpairmentParams]:
    """The N stations' links (module constants); ``outage`` (start s, duration s on the
    sonde's clock) for station 2."""
    out = []
    for i in range(n):
        loss, latency, jitter = STATION_LINKS[i % len(STATION_LINKS)]
        outages = (outage,) if outage is not None and i == 1 else ()
        out.append(ImpairmentParams(loss=loss, latency_s=latency, jitter_s=jitter,
                                    outages=outages, seed=seed * 100 + i + 1))
    return out


class SondeClock:
    """The sonde's own time as the fan-out hears it: the time its telemetry carries (the
    GPS UTC of each epoch, decoded as a station would, less the power-on time), moving on at
    the sonde's pace for at most :data:`CLOCK_COAST_S` after the last epoch (so that delayed
    deliveries come out). Not the wall clock: the emulator may send a stretch of its flight
    in a burst (its set-up counts as flight time), and a loaded machine may run this thread
    late - neither must move an outage."""

    def __init__(self, speed: float, power_on_utc_s: float | None) -> None:
        from protocol.autodetect import TelemetryDecoder

        self.speed = float(speed)
        self.power_on_utc_s = power_on_utc_s
        self.decoder = TelemetryDecoder("fanout")
        self._t = 0.0
        self._data_t: float | None = None
        self._wall = time.monotonic()

    def heard(self, data: bytes) -> None:
        """A datagram: its epochs set the time."""
        from protocol.epoch import Epoch

        for obj in self.decoder.feed(data, None):
            if isinstance(obj, Epoch) and obj.time_utc_s is not None \
                    and self.power_on_utc_s is not None:
                self._data_t = obj.time_utc_s - self.power_on_utc_s
                self._t = max(self._t, self._data_t)
                self._wall = time.monotonic()

    def tick(self) -> None:
        if self._data_t is None:
            return
        coast = min(self.speed * (time.monotonic() - self._wall), CLOCK_COAST_S)
        self._t = max(self._t, self._data_t + coast)

    def now(self) -> float:
        return self._t

    def sleep_until(self, t_s: float) -> None:
        dt = (t_s - self._t) / self.speed
        if dt > 0:
            time.sleep(dt)
        self._t = max(self._t, t_s)

    def sleep(self, dt_s: float) -> None:
        self.sleep_until(self._t + dt_s)


class FanOut:
    """The sonde's radio heard by several receivers: every datagram the sonde sends to
    :attr:`port` goes to each station through its own impairment, on the sonde's clock
    (:class:`SondeClock`)."""

    def __init__(self, ports: list[int]) -> None:
        self.ports = list(ports)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # a burst of the emulator's must wait in the kernel, not be dropped there (the
        # station's own UDP link asks the same)
        with contextlib.suppress(OSError):
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.005)
        self.port = int(self.sock.getsockname()[1])
        self.links: list[Any] = []
        self.clock: SondeClock | None = None
        self.datagrams = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fly-fanout", daemon=True)

    def start(self, params: list[ImpairmentParams], speed: float,
              power_on_utc_s: float | None) -> FanOut:
        from protocol.impair import ImpairedLink
        from protocol.links import UdpOutLink

        self.clock = SondeClock(speed, power_on_utc_s)
        self.links = [ImpairedLink(UdpOutLink("127.0.0.1", p, clock=self.clock), prm,
                                   self.clock)
                      for p, prm in zip(self.ports, params, strict=True)]
        self._thread.start()
        return self

    def _run(self) -> None:
        assert self.clock is not None
        while not self._stop.is_set():
            try:
                data = self.sock.recv(65536)
            except (TimeoutError, BlockingIOError):
                data = b""
            except OSError:
                return
            if data:
                self.clock.heard(data)
                self.datagrams += 1
            else:
                self.clock.tick()
            for link in self.links:
                if data:
                    link.write(data)
                else:
                    link.service()

    def stop(self) -> list[dict[str, Any]]:
        """Deliver what is in flight, stop; the impairments' counters per station."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        out = []
        for link in self.links:
            link.close()
            out.append(link.counters.as_dict())
        self.sock.close()
        return out


@dataclass
class Network:
    """What the network run needs and learns."""

    n: int
    url: str = ""
    ports: tuple[int, ...] = ()
    outage: tuple[float, float] | None = None
    link_counters: tuple[dict[str, Any], ...] = ()


def _station_cmd(fl: Flight, net: Network, i: int) -> list[str]:
    name = f"station-{i + 1}"
    cmd = cli_command("ground", "--source", f"udpin:127.0.0.1:{net.ports[i]}",
                      "--flight-dir", str(fl.flight_dir / name), "--ground-msl",
                      repr(fl.ground_msl_m), "--exit-on-landing", "--quiet-s", repr(QUIET_S),
                      "--progress-s", "0.5", "--end-on-stdin-eof", "--publish", net.url,
                      "--station", name)
    if fl.sonde_file is not None:
        cmd += ["--sonde", str(fl.sonde_file)]
    return cmd


def _hub_cmd(fl: Flight, net: Network) -> list[str]:
    cmd = cli_command("hub", "--broker", net.url, "--name", "hub-1", "--flight-dir",
                      str(fl.flight_dir / "hub"), "--ground-msl", repr(fl.ground_msl_m),
                      "--progress-s", "0.5", "--end-on-stdin-eof")
    if fl.sonde_file is not None:
        cmd += ["--sonde", str(fl.sonde_file)]
    return cmd


def fly_network(fl: Flight, n: int) -> tuple[Child, list[Child], Child, Network]:
    """Broker, hub, N stations and the sonde (module docstring); Ctrl-C stops them all.

    The broker starts first; then the hub, the stations and the sonde, which waits; once
    every station and the hub listen and the sonde is ready the fan-out starts and the sonde
    flies. Its end closes the stations' stdin, theirs the hub's. A first Ctrl-C stops every
    process (the run then ends as they do), a second one is raised. Whatever happens, the
    processes are stopped and waited for, the fan-out and then the broker stopped, and
    ``fl.wall_s`` set (s since ``fl.started``)."""
    run = _NetworkRun(fl, n)
    try:
        run.start_children()
        interrupts = 0
        while True:
            try:
                if run.step():
                    break
            except KeyboardInterrupt:
                interrupts += 1
                fl.interrupted = True
                if interrupts > 1:
                    raise
                run.stop_all()
    finally:
        run.shut_down()
    return run.sonde, run.stations, run.hub, run.net


class _NetworkRun:
    """One network run (:func:`fly_network`): its broker (started on construction, with
    ``fl.started`` then set), its processes (:class:`Child`: the hub, ``n`` stations, the
    sonde) and the radio fan-out, and what the run has seen so far - who has yet to say it
    listens, whether the sonde is ready and has been released, when (monotonic s) the sonde
    and then every station ended and a station last printed a line, and which processes'
    output has closed (:func:`next_line`)."""

    def __init__(self, fl: Flight, n: int) -> None:
        from protocol.ports import free_port
        from tools.broker import Broker

        self.fl, self.n = fl, n
        self.dir = d = fl.flight_dir
        self.net = Network(n)
        self.broker = Broker(d / "broker").start()
        try:
            self.net.url = f"{self.broker.url}/chutewind"
            self.net.ports = tuple(free_port(kind=socket.SOCK_DGRAM) for _ in range(n))
            self.lines: queue.Queue = queue.Queue()
            fl.started = time.monotonic()
            self.hub = Child("hub", _hub_cmd(fl, self.net), d / "hub.log")
            self.stations = [Child(f"station-{i + 1}", _station_cmd(fl, self.net, i),
                                   d / f"station-{i + 1}.log") for i in range(n)]
            self.sonde = Child("sonde", [], d / "sonde.log")
            self.fanout = FanOut(list(self.net.ports))
            self.released = False
            self.waiting = {c.name for c in self.stations} | {"hub"}
            self.sonde_ready = False
            self.sonde_end_t: float | None = None
            self.stations_end_t: float | None = None
            self.overdue: list[str] = []             # the stations stopped after the grace
            self.busy_t = 0.0                        # when a station last printed a line
            self.closed: set[str] = set()
        except BaseException:
            self.broker.stop()        # nothing else was started yet
            raise

    def start_children(self) -> None:
        """Start the hub, the stations, then the sonde (sending to the fan-out's port; it
        flies once told on its stdin, :meth:`_release`), all reading stdin from a pipe."""
        self.hub.start(self.lines, stdin_pipe=True)
        for c in self.stations:
            c.start(self.lines, stdin_pipe=True)
        self.sonde.cmd = _sonde_cmd(self.fl, f"udpout:127.0.0.1:{self.fanout.port}") + [
            "--start-on-stdin"]
        self.sonde.start(self.lines, stdin_pipe=True)

    def step(self) -> bool:
        """One turn of the run: the next line of a process's output (or a short wait), the
        sonde released once everyone is ready, the ends followed (:meth:`_follow_ends`).
        True when the run is over: a process failed (exit other than 0 or 3; the others are
        left to :meth:`shut_down`), or every process ended and its output was read."""
        who, line = next_line(self.lines, self.closed)
        if line is not None:
            self._heard(who, line)
        if self.sonde_ready and not self.waiting and not self.released:
            self._release()
        children = [self.sonde, self.hub, *self.stations]
        if any(c.proc is not None and c.poll() not in (None, 0, 3) for c in children):
            _say(self.fl, "a process failed: stopping the others")
            return True
        self._follow_ends()
        return all(c.poll() is not None for c in children) \
            and {c.name for c in children} <= self.closed

    def _heard(self, who: str, line: str) -> None:
        """A line ``who`` printed: a station busy (and listening, once it says so), the hub
        listening, the sonde ready; station 1's and the sonde's lines shown as progress."""
        if who.startswith("station-"):
            self.busy_t = time.monotonic()       # a station that talks is working
            if LISTEN_RE.search(line):
                self.waiting.discard(who)
        elif who == "hub" and "listening on" in line:
            self.waiting.discard("hub")
        elif who == "sonde" and "ready" in line:
            self.sonde_ready = True
        if who == "station-1":
            _progress(self.fl, "ground", line)
        elif who == "sonde":
            _progress(self.fl, who, line)

    def _release(self) -> None:
        """Start the fan-out (the stations' impairments, station 2's outage from the
        emulator's truth, on the sonde's clock) and tell the sonde to fly."""
        truth = _read_json(self.dir / TRUTH_NAME) or {}
        self.net.outage = _outage(truth, self.fl)
        self.fanout.start(station_impairments(self.n, self.fl.seed or 0, self.net.outage),
                          self.fl.speed, _power_on_utc_s(truth, self.fl))
        self.sonde.send_line()
        self.released = True

    def _follow_ends(self) -> None:
        """The sonde's end closes the stations' stdin, the last station's end the hub's.
        Stations still running :data:`GROUND_GRACE_S` (wall s) after the sonde ended and
        their last line are stopped, and a hub running :data:`HUB_GRACE_S` after the
        stations ended, each with a note in ``fl.notes``."""
        sonde, stations, hub = self.sonde, self.stations, self.hub
        if sonde.poll() is not None and self.sonde_end_t is None:
            self.sonde_end_t = time.monotonic()
            for c in stations:
                c.close_stdin()
        if self.sonde_end_t is not None and self.stations_end_t is None \
                and all(c.poll() is not None for c in stations):
            self.stations_end_t = time.monotonic()
            hub.close_stdin()
        now = time.monotonic()
        if self.sonde_end_t is not None and self.stations_end_t is None and not self.overdue \
                and now - max(self.sonde_end_t, self.busy_t) > GROUND_GRACE_S:
            self.overdue = [c.name for c in stations if c.poll() is None]
            self.fl.notes.append(f"{', '.join(self.overdue)} saw no end: stopped "
                                 f"{GROUND_GRACE_S:g} s after the data and their last "
                                 "line ended")
            for c in stations:
                c.stop()
        if self.stations_end_t is not None and hub.running \
                and now - self.stations_end_t > HUB_GRACE_S:
            self.fl.notes.append(f"the hub did not finish within {HUB_GRACE_S:g} s")
            hub.stop()

    def stop_all(self) -> None:
        """A first Ctrl-C: say so, stop the sonde, the stations and the hub."""
        _say(self.fl, "interrupted: stopping the sonde, the stations and the hub")
        for c in (self.sonde, *self.stations, self.hub):
            c.stop()

    def shut_down(self) -> None:
        """The run's end, whatever ended it: the sonde and the stations stopped and waited
        for (:data:`STOP_TIMEOUT_S` each), the fan-out stopped (its counters kept in
        ``net.link_counters``), the hub given :data:`HUB_GRACE_S` to finish unless
        interrupted, then stopped and waited for, the broker stopped, ``fl.wall_s`` set."""
        fl, hub = self.fl, self.hub
        for c in (self.sonde, *self.stations):
            if c.running:
                c.stop()
        for c in (self.sonde, *self.stations):
            c.wait(STOP_TIMEOUT_S)
        self.net.link_counters = tuple(self.fanout.stop())
        hub.close_stdin()
        if hub.running and not fl.interrupted:
            with contextlib.suppress(subprocess.TimeoutExpired):
                hub.proc.wait(HUB_GRACE_S)       # type: ignore[union-attr]
        if hub.running:
            hub.stop()
        hub.wait(STOP_TIMEOUT_S)
        self.broker.stop()
        fl.wall_s = time.monotonic() - fl.started


def _outage(truth: dict[str, Any], fl: Flight) -> tuple[float, float] | None:
    """Station 2's outage on the sonde's clock (s from its switch-on), from the truth."""
    rel, imp = truth.get("release") or {}, truth.get("impact") or {}
    if rel.get("time_utc_s") is None or imp.get("time_utc_s") is None:
        return None
    fall = imp["time_utc_s"] - rel["time_utc_s"]
    return (fl.scenario.release.delay_s + OUTAGE_START * fall,
            (OUTAGE_END - OUTAGE_START) * fall)


def _power_on_utc_s(truth: dict[str, Any], fl: Flight) -> float | None:
    t_rel = (truth.get("release") or {}).get("time_utc_s")
    return None if t_rel is None else t_rel - fl.scenario.release.delay_s


# --- the report ------------------------------------------------------------------------------------
def _gap_text(s: dict[str, Any]) -> str:
    g = s.get("gaps", 0)
    return "no gap" if not g else f"{g} gap{'s' if g > 1 else ''}, longest " \
                                  f"{s.get('longest_gap_s', 0.0):.1f} s"


def bins_of(prof: WindProfile | None, bin_m: float) -> set[int]:
    """The profile bins (floor(alt_msl_m / bin_m)) a profile has a wind in (none: empty)."""
    if prof is None:
        return set()
    return {math.floor(z / bin_m) for z in prof.alt_msl_m}


def profile_bins(path: Path, bin_m: float) -> set[int]:
    """:func:`bins_of` a profile CSV (absent or unreadable: empty)."""
    return bins_of(read_station_profile(path), bin_m)


def network_report(fl: Flight, stations: list[Child], hub: Child, net: Network) -> list[str]:
    """The closing lines (stdout)."""
    d = fl.flight_dir
    truth = _read_json(d / TRUTH_NAME)
    sj = _read_json(d / SONDE_RUN_NAME) or {}
    sim = sj.get("sim_time_s")
    out = [f"{fl.scenario.name}: {fl.proto} to {net.n} stations and a hub over "
           f"{net.url}, paced {fl.speed:g}x" + (f"; {sim:.0f} s of flight in {fl.wall_s:.1f} s"
                                                if sim else "")]
    if net.outage is not None:
        out.append(f"station-2 loses the sonde from {net.outage[0]:.0f} s to "
                   f"{net.outage[0] + net.outage[1]:.0f} s of the flight (an outage)")
    hub_dir = next((p for p in sorted((d / "hub").glob(f"*/{SUMMARY_NAME}"))), None)
    merged = _read_json(hub_dir) if hub_dir is not None else None
    mstats = ((merged or {}).get("merge") or {}).get("stations") or {}
    bin_m = float(((merged or {}).get("settings") or {}).get("bin_m") or 50.0)
    merged_prof = read_station_profile(hub_dir.parent / PROFILE_NAME) \
        if hub_dir is not None else None
    merged_bins = bins_of(merged_prof, bin_m)
    out.append("")
    out.append("   station      received   fixes   gaps in its fixes              profile bins")
    for i, c in enumerate(stations):
        summ = _read_json(d / c.name / SUMMARY_NAME) or {}
        sd = (summ.get("sondes") or [{}])[0]
        bins = profile_bins(d / c.name / PROFILE_NAME, bin_m)
        lc = net.link_counters[i] if i < len(net.link_counters) else {}
        got = f"{100.0 * lc['delivered'] / max(lc['packets_in'], 1):5.1f} %" \
            if lc.get("packets_in") else "    ?  "
        missing = len(merged_bins - bins)
        out.append(f"   {c.name:<12} {got:>8}   {sd.get('fixes', 0):5d}   "
                   f"{_gap_text(sd.get('track') or {}):<30} {len(bins):4d}"
                   + (f" ({missing} missing)" if missing else ""))
    if merged is not None:
        m = merged["merge"]
        md = (merged.get("sondes") or [{}])[0]
        out.append(f"   {'merged':<12} {len(mstats):>3} stns   {md.get('fixes', 0):5d}   "
                   f"{_gap_text(md.get('track') or {}):<30} {len(merged_bins):4d}")
        out.append(f"   (hub: {m['copies']} copies of {m['fixes']} fixes, {m['duplicates']} "
                   f"duplicates, {m['conflicts']} conflicts)")
        lone = [n for n, s in mstats.items() if s.get("gaps")]
        if lone and not m.get("gaps"):
            out.append(f"the merged track has no gap where {', '.join(lone)} had one")
    else:
        out.append("no merged products (see hub.log)")
    out.append("")
    if merged_prof is not None:
        kind = "smoothed" if ((merged or {}).get("sondes") or [{}])[0].get("wind", {}).get(
            "smoothed") else "live"
        out.append(f"merged wind profile ({kind}, {bin_m:g} m bins; truth from the emulator):")
        out += profile_table(merged_prof, truth, bin_m)
        if truth:
            rms, nb, lo, hi = wind_error(merged_prof, truth, bin_m, fl.ground_msl_m)
            out.append(f"merged wind error against the truth: RMS {rms:.2f} m/s over {nb} "
                       f"bins ({lo:.0f} to {hi:.0f} m MSL)")
        out.append("")
        out += impact_lines((merged or {}).get("sondes", [{}])[0], truth, fl.ground_msl_m)
    out += [f"note: {n}" for n in fl.notes]
    out.append("")
    folders = ["hub/", *(c.name + "/" for c in stations), "broker/", TRUTH_NAME]
    out.append(f"flight folder: {d}/ ({', '.join(folders)})")
    return out


def run_network(fl: Flight, n: int) -> int:
    """Fly, report; exit status like ``chutewind fly``."""
    sonde, stations, hub, net = fly_network(fl, n)
    failed = [c for c in (sonde, *stations, hub) if c.proc is not None
              and c.rc not in (0, 3) and not fl.interrupted]
    for c in failed:
        print(f"chutewind fly: {c.name} failed (exit {c.rc}); last lines:", file=sys.stderr)
        for line in c.tail[-8:]:
            print(f"  {line}", file=sys.stderr)
    for line in network_report(fl, stations, hub, net):
        print(line, flush=True)
    return 0 if not failed or fl.interrupted else 1
