"""``chutewind sonde``: fly the emulated GPS sonde and stream its telemetry over a link."""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType

from tools.errors import UsageError

DEFAULT_LINKS = {"nmea": "udpout:127.0.0.1:10110", "ubx": "udpout:127.0.0.1:10110",
                 "mavlink": "udpout:127.0.0.1:14550"}


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "sonde", help="fly the emulated GPS sonde and stream its telemetry",
        description="Fly the emulated scale-chute GPS sonde (truth flight, GPS receiver "
                    "model, embedded-style firmware) and stream its telemetry over a link. "
                    "With --gps the firmware relays a real receiver instead (hardware in "
                    "the loop). Progress goes to stderr.")
    p.add_argument("--scenario", metavar="FILE|NAME", default=None,
                   help="scenario file or shipped scenario name (default c9_10k; "
                        "'list' lists the shipped ones)")
    p.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    p.add_argument("--link", metavar="LINK", default=None,
                   help="downlink: udpout:HOST:PORT, tcpin:PORT, pty, /dev/ttyUSB0,57600, a "
                        "file... (default udpout:127.0.0.1:10110 for NMEA, :14550 for MAVLink)")
    p.add_argument("--proto", choices=("nmea", "ubx", "mavlink"), default=None,
                   help="telemetry protocol: the receiver's NMEA relayed, its UBX relayed "
                        "(with the sonde's status as NMEA; the receiver is then a u-blox, "
                        "as with --gps-proto ubx), or MAVLink 2 (default: the scenario's)")
    p.add_argument("--speed", default="1", metavar="N|max",
                   help="sim seconds per real second, or 'max' for as fast as possible "
                        "(default 1: real time)")
    p.add_argument("--gps", metavar="LINK", default=None,
                   help="read a real receiver (NMEA and/or UBX) from this link: a serial "
                        "device (/dev/ttyUSB0,9600 or ,auto to find the rate), pty far end, "
                        "network link, or a recorded file replayed at its timing")
    p.add_argument("--gps-proto", choices=("nmea", "ubx"), default=None,
                   help="the receiver the firmware is built for: nmea (taken as it prints) "
                        "or ubx (a u-blox, configured over UBX-CFG at start-up for NAV-PVT); "
                        "default: the scenario's [receiver] protocol")
    p.add_argument("--truth", metavar="FILE", default=None,
                   help="write the truth flight (track, wind, impact) as JSON")
    p.add_argument("--seed", type=int, default=None, metavar="N",
                   help="seed of the receiver errors and link impairment (default: the "
                        "scenario's)")
    p.add_argument("--sonde-id", type=int, default=None, metavar="N",
                   help="sonde id = MAVLink system id, 1-254 (default: the scenario's)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after S seconds of sonde time")
    p.add_argument("--summary-json", metavar="FILE", default=None,
                   help="write the run's counters and events as JSON")
    keys = p.add_mutually_exclusive_group()
    keys.add_argument("--signing-key", metavar="FILE", default=None,
                      help="sign MAVLink frames with this key file (64 hex digits, 32 raw "
                           "bytes or a passphrase, see docs/mavlink.md)")
    keys.add_argument("--signing-key-env", metavar="VAR", default=None,
                      help="the same key from an environment variable (hex or passphrase)")
    p.add_argument("--no-wait", action="store_true",
                   help="with --link pty: start at once instead of waiting for a reader")
    p.add_argument("--start-on-stdin", action="store_true",
                   help="set up (scenario, truth flight, link), print 'ready', then wait for "
                        "a line on standard input before switching the sonde on: for a script "
                        "that starts the sonde and its receiver side by side (chutewind fly)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def _wait_for_start(stop_flag: dict[str, bool]) -> bool:
    """Block until a line arrives on stdin (True), or stdin closes or a stop signal comes
    (False). Polls, so that a signal is seen while waiting."""
    import select

    while not stop_flag["stop"]:
        r, _, _ = select.select([sys.stdin], [], [], 0.1)
        if r:
            return bool(sys.stdin.readline())
    return False


def _list() -> int:
    from firmware_sim.scenario import describe_shipped

    for name, desc in describe_shipped():
        print(f"{name:12s} {desc}")
    return 0


def _speed(text: str) -> float | str:
    t = text.strip().lower()
    if t == "max":
        return "max"
    try:
        v = float(t)
    except ValueError:
        raise UsageError(f"--speed must be a positive number or 'max', got {text!r}") from None
    if not v > 0 or v != v or v == float("inf"):
        raise UsageError(f"--speed must be a positive number or 'max', got {text!r}")
    return v


def _gps_proto(args: argparse.Namespace, proto: str) -> str | None:
    """The receiver the firmware is built for: ``--gps-proto``, and a u-blox whenever the
    telemetry is the UBX relay (``proto`` ubx): the relay passes on the receiver's UBX
    frames, of which an NMEA receiver sends none (its sentences would go out alone). None:
    the scenario's ``[receiver] protocol``."""
    from tools.errors import UsageError

    if proto != "ubx":
        return args.gps_proto
    if args.gps_proto == "nmea":
        raise UsageError("--proto ubx relays a u-blox receiver's UBX: not with --gps-proto nmea")
    return "ubx"


def _with_receiver(scenario, proto: str | None, seed: int | None):  # noqa: ANN001, ANN202
    """The scenario with ``--gps-proto`` and ``--seed`` applied."""
    from firmware_sim.firmware.config import for_receiver

    receiver = scenario.receiver
    if proto is not None:
        receiver = dataclasses.replace(receiver, protocol=proto)
    if seed is not None:
        receiver = dataclasses.replace(receiver, seed=seed)
        scenario = dataclasses.replace(scenario, downlink=dataclasses.replace(
            scenario.downlink,
            impairment=dataclasses.replace(scenario.downlink.impairment, seed=seed)))
    return dataclasses.replace(scenario, receiver=receiver,
                               firmware=for_receiver(scenario.firmware, receiver))


def _stop_on_signals(stop_flag: dict[str, bool]) -> dict[int, object]:
    """Ctrl-C (SIGINT) and SIGTERM both ask the run to stop: it then writes its summary and
    ``end:`` line and exits 0 (docs/sonde.md); a second Ctrl-C interrupts for good. Returns
    the handlers it replaced."""
    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop_flag["stop"] = True
        if signum == signal.SIGINT:
            signal.signal(signum, signal.default_int_handler)

    return {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}


def _check_args(args: argparse.Namespace) -> float | str:
    """The ``--speed`` asked for, after every option that can be checked alone is."""
    speed = _speed(args.speed)
    if args.gps is not None and args.truth is not None:
        raise UsageError("--truth needs the simulated receiver: it cannot be used with --gps")
    if args.sonde_id is not None and not 1 <= args.sonde_id <= 254:
        raise UsageError(f"--sonde-id must be 1-254, got {args.sonde_id}")
    if args.duration is not None and not args.duration > 0:
        raise UsageError(f"--duration must be > 0 s, got {args.duration}")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    return speed


def _check_outputs(args: argparse.Namespace, link_spec: object, scenario: Path) -> None:
    """``--truth`` and ``--summary-json`` can be written, and no output (they and a file
    ``--link``) overwrites another or an input: checked before the link is opened."""
    from protocol.links import parse_link
    from protocol.links.spec import FileSpec
    from tools.errors import check_outputs, check_writable

    def file_of(spec: object) -> Path | None:
        return spec.path if isinstance(spec, FileSpec) else None

    check_writable("--truth", args.truth)
    check_writable("--summary-json", args.summary_json)
    gps = file_of(parse_link(args.gps)) if args.gps is not None else None
    check_outputs({"--link": file_of(link_spec), "--truth": args.truth,
                   "--summary-json": args.summary_json},
                  {"--scenario": scenario, "--gps": gps, "--signing-key": args.signing_key})


def _signing_key(args: argparse.Namespace, proto: str) -> bytes | None:
    """The MAVLink signing key of ``--signing-key`` / ``--signing-key-env``, if one is given."""
    if args.signing_key is None and args.signing_key_env is None:
        return None
    if proto != "mavlink":
        raise UsageError("--signing-key signs MAVLink: use it with --proto mavlink")
    from protocol.mavlink import load_signing_key

    return load_signing_key(path=args.signing_key, env=args.signing_key_env)


def _open_gps(args: argparse.Namespace, scenario, clock, speed: float | str,  # noqa: ANN001
              on_event: Callable[[object], None]):  # noqa: ANN202
    """(the ``--gps`` link or None, the scenario with the firmware's UART at a serial GPS's
    rate)."""
    from protocol.links import FileSourceLink, SerialLink, open_link

    if args.gps is None:
        return None, scenario
    gps_link = open_link(args.gps, clock=clock, timing="recorded", create=False,
                         on_event=on_event)
    if speed == "max" and not isinstance(gps_link, FileSourceLink):
        gps_link.close()
        raise UsageError("--gps with a live link needs --speed 1 (or N, if its data "
                         "also come N times faster), not max")
    if isinstance(gps_link, SerialLink):  # the firmware's UART runs at the link's rate
        scenario = dataclasses.replace(scenario, firmware=dataclasses.replace(
            scenario.firmware, gps_baud=gps_link.baud))
    return gps_link, scenario


def _truth(args: argparse.Namespace, scenario, say: Callable[[str], None]):  # noqa: ANN001, ANN202
    """The truth flight of the simulated receiver (None with ``--gps``), written to
    ``--truth`` if asked."""
    if args.gps is not None:
        return None
    from firmware_sim.world import fly_truth

    truth = fly_truth(scenario)
    if args.truth is not None:
        from firmware_sim.truth import write_truth

        write_truth(args.truth, scenario, truth)
        say(f"truth written to {args.truth}")
    return truth


def _wait_for_reader(link, stop_flag: dict[str, bool],  # noqa: ANN001
                     say: Callable[[str], None]) -> bool:
    """With a pty downlink: wait until a reader opens its far end (True) or a stop (False)."""
    say(f"waiting for a reader on {link.far_end_path} (Ctrl-C to stop)")
    while not any(e.kind == "opened" for e in link.events):
        if stop_flag["stop"]:
            say("stopped before a reader came")
            return False
        link.read(0.1)
    return True


def _log_printer(say: Callable[[str], None]) -> Callable[[object], None]:
    """The firmware's log entries as progress lines (state changes, events but boot, text)."""
    from firmware_sim.firmware.core import LogEntry

    def on_log(entry: object) -> None:
        assert isinstance(entry, LogEntry)
        if entry.kind == "state":
            say(f"t={entry.t_s:8.2f} s  state {entry.text}")
        elif entry.kind == "event" and entry.event is not None:
            if entry.event.kind not in ("boot",):
                say(f"t={entry.t_s:8.2f} s  event {entry.text}")
        else:
            say(f"t={entry.t_s:8.2f} s  {entry.text}")

    return on_log


def _report(args: argparse.Namespace, result, wall: float,  # noqa: ANN001
            say: Callable[[str], None]) -> int:
    """Write ``--summary-json`` and say the ``end:`` line; the exit status (3: time limit)."""
    fw = result.firmware
    # the summary first: stderr may be a pipe whose reader is gone (chutewind fly killed)
    if args.summary_json is not None:
        Path(args.summary_json).write_text(json.dumps(result.summary(), indent=1) + "\n",
                                           encoding="utf-8")
    say(f"end: {result.end} in state {result.final_state} after {result.sim_time_s:.1f} s "
        f"({wall:.2f} s wall, {result.sim_time_s / max(wall, 1e-9):.0f}x); sent "
        f"{fw['tx_messages']} messages, {fw['tx_bytes']} bytes; overflows tx "
        f"{fw['tx_overflows']} uart {fw['uart_overflows']}, resets {fw['resets']}")
    return 3 if result.end == "time_limit" else 0


def run(args: argparse.Namespace) -> int:
    if args.list or (args.scenario or "").strip().lower() == "list":
        return _list()
    speed = _check_args(args)

    from firmware_sim.scenario import load_scenario, resolve_scenario
    from firmware_sim.sonde import run_sonde
    from protocol.clock import make_clock
    from protocol.links import PtyLink, open_link, parse_link

    scenario = load_scenario(args.scenario)
    proto = args.proto or scenario.downlink.proto
    scenario = _with_receiver(scenario, _gps_proto(args, proto), args.seed)
    sonde_id = args.sonde_id if args.sonde_id is not None else scenario.sonde_id
    key = _signing_key(args, proto)
    quiet = args.quiet
    link_spec = args.link or DEFAULT_LINKS[proto]
    spec = parse_link(link_spec)  # a malformed downlink string fails here, before anything opens
    _check_outputs(args, spec, resolve_scenario(args.scenario))

    def say(text: str) -> None:
        if not quiet:
            print(f"sonde {sonde_id}: {text}", file=sys.stderr, flush=True)

    def on_link_event(event: object) -> None:
        kind = getattr(event, "kind", "")
        if kind in ("lost", "reopened", "baud_found"):
            say(f"link {getattr(event, 'link', '')}: {kind} ({getattr(event, 'detail', '')})")

    clock = make_clock(speed)
    # Every input is opened and checked before any output is created or truncated: a
    # mistyped --gps must not cost the file --link names (docs/sonde.md).
    gps_link, scenario = _open_gps(args, scenario, clock, speed, on_link_event)
    try:
        link = open_link(link_spec, clock=clock, on_event=on_link_event)
    except BaseException:
        if gps_link is not None:
            gps_link.close()
        raise
    stop_flag = {"stop": False}
    old_handlers = _stop_on_signals(stop_flag)
    try:
        if isinstance(link, PtyLink):
            # said at once, so that a reader starts while the truth flight is computed
            print(f"sonde {sonde_id}: pty far end: {link.far_end_path}", file=sys.stderr,
                  flush=True)
        truth = _truth(args, scenario, say)
        if isinstance(link, PtyLink) and not args.no_wait and not _wait_for_reader(
                link, stop_flag, say):
            return 0
        source = f"GPS from {args.gps}" if args.gps else (
            f"{scenario.receiver.rate_hz} Hz {scenario.receiver.protocol.upper()} receiver "
            "model")
        say(f"scenario {scenario.name}, {source}, {proto} to {link_spec}, speed {speed}")
        if args.start_on_stdin:
            print(f"sonde {sonde_id}: ready: waiting for a line on stdin to switch on",
                  file=sys.stderr, flush=True)
            if not _wait_for_start(stop_flag):
                say("not started (stdin closed or stopped)")
                return 0
        wall0 = time.perf_counter()
        result = run_sonde(scenario, link, proto=proto, clock=clock, gps_link=gps_link,
                           sonde_id=sonde_id, duration_s=args.duration, truth=truth,
                           on_log=_log_printer(say), stop=lambda: stop_flag["stop"],
                           signing_key=key)
        return _report(args, result, time.perf_counter() - wall0, say)
    finally:
        for sig, handler in old_handlers.items():
            signal.signal(sig, handler)  # type: ignore[arg-type]
        if gps_link is not None:
            gps_link.close()
        link.close()
