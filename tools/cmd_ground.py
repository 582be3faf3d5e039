"""``chutewind ground``: the ground station on a live link or a recorded file.

Thin front end: options -> :class:`ground.station.Station` + :class:`ground.session.Session`;
progress on stderr. The science is in ``ground``. See docs/ground.md.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from physics.units import FT_M

#: --quiet-s unless given: the quiet period (s) before --exit-on-landing stops a live run.
QUIET_S_DEFAULT = 30.0

EPILOG = """\
products (in --flight-dir, or where the per-product options say):
  raw.cwlog     every received byte with its receive time (replay it: chutewind replay)
  fixes.csv     one row per accepted fix
  profile.csv   the wind profile (live while flying, smoothed at landing / at the end)
  summary.json  sondes, release, landing, counters, warnings
  run.json      what a replay cannot reproduce: wall-clock times, link counters, latency
  flight.rrd    the Rerun recording (open it: rerun FLIGHT_DIR/flight.rrd)
live links default to --flight-dir flights/<UTC time>/; a file source writes only what it is
asked to (with nothing asked, the summary goes to stdout).
"""


def add_core_arguments(p: argparse.ArgumentParser, *, from_folder: bool = False) -> None:
    """The options of the station's core: sonde, ground, bins, units, progress and the
    predictions (shared with ``chutewind replay`` and ``chutewind hub``; ``from_folder``:
    the prediction options a flight folder recorded stand where these are not given)."""
    p.add_argument("--sonde", metavar="FILE",
                   help="sonde file (TOML [sonde] table, docs/design.md); default: the 1 m C-9 "
                        "scale sonde")
    p.add_argument("--ground-msl", metavar="M", type=float, default=None,
                   help="ground elevation, m above mean sea level (landing near the ground, "
                        "heights above ground)")
    bins = p.add_mutually_exclusive_group()
    bins.add_argument("--bin-m", metavar="M", type=float, default=None,
                      help="profile altitude bin, metres (default 50)")
    bins.add_argument("--bin-ft", metavar="FT", type=float, default=None,
                      help="profile altitude bin, feet")
    p.add_argument("--units", choices=("m", "ft"), default="m",
                   help="altitude unit of the profile CSV (winds stay m/s)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--progress-s", metavar="S", type=float, default=5.0,
                   help="seconds between progress lines (default 5)")
    from tools.predict_args import add_prediction_arguments

    add_prediction_arguments(p, from_folder=from_folder)


def add_station_arguments(p: argparse.ArgumentParser, *, from_folder: bool = False) -> None:
    """The options that shape the products (shared with ``chutewind replay``, which reads
    a flight folder's own: ``from_folder``)."""
    add_core_arguments(p, from_folder=from_folder)
    p.add_argument("--flight-dir", metavar="D", help="folder for all products")
    p.add_argument("--profile-csv", metavar="F", help="wind profile CSV")
    p.add_argument("--fixes-csv", metavar="F", help="accepted fixes CSV")
    p.add_argument("--summary-json", metavar="F", help="summary JSON")
    keys = p.add_mutually_exclusive_group()
    keys.add_argument("--signing-key", metavar="FILE",
                      help="MAVLink 2 signing key file (64 hex digits, 32 raw bytes or a "
                           "passphrase): MAVLink sondes are heard only through frames signed "
                           "with it; unsigned, forged and replayed frames are counted")
    keys.add_argument("--signing-key-env", metavar="VAR",
                      help="the same key from an environment variable (hex or passphrase)")


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "ground", help="ground station: telemetry -> tracks, wind profile, products",
        description="Run the ground station on a link (any link string: udpin:PORT, "
                    "/dev/ttyUSB0,9600, pty, tcp:HOST:PORT...) or a recorded file (raw "
                    "NMEA, gpsd capture, raw MAVLink, .tlog, AVAPS D-file, raw log).",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--source", required=True, metavar="LINK", help="link string or file")
    add_station_arguments(p)
    p.add_argument("--rawlog", metavar="F", help="raw log path (default FLIGHT_DIR/raw.cwlog)")
    p.add_argument("--timing", choices=("fast", "recorded"), default="fast",
                   help="file sources: as fast as possible (default) or at the recorded pace")
    p.add_argument("--baud", metavar="N|auto", type=_baud, default=None,
                   help="serial speed (50-10000000) of a serial device whose link string "
                        "gives none (default 9600); auto tries 9600, 4800, 19200, 38400, "
                        "57600, 115200 until the data decode")
    p.add_argument("--exit-on-landing", action="store_true",
                   help="live links: stop once every released sonde has landed and "
                        "--quiet-s seconds passed without a new release or landing")
    p.add_argument("--quiet-s", metavar="S", type=float, default=QUIET_S_DEFAULT,
                   help=f"quiet period for --exit-on-landing (default {QUIET_S_DEFAULT:g} s)")
    p.add_argument("--end-on-stdin-eof", action="store_true",
                   help="live links: the sender has ended when standard input closes; "
                        "read what the link still holds, then stop (chutewind fly closes "
                        "it when the sonde exits)")
    p.add_argument("--rrd", metavar="F",
                   help="Rerun recording (default FLIGHT_DIR/flight.rrd when there is a "
                        "flight folder)")
    from tools.cmd_review import add_viewer_arguments

    add_viewer_arguments(p, "none")
    from tools.netopts import add_publish_arguments

    add_publish_arguments(p)
    return p


# --- shared with cmd_replay ------------------------------------------------------------------
def _baud(text: str) -> int | str:
    """``--baud``: a positive integer, or ``auto``."""
    t = text.strip().lower()
    if t == "auto":
        return "auto"
    try:
        return int(t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of baud or auto, got {text!r}"
                                         ) from None


def check_number(name: str, value: float | None, lo: float, hi: float) -> None:
    from tools.errors import UsageError

    if value is not None and not (math.isfinite(value) and lo <= value <= hi):
        raise UsageError(f"{name} must be a number in [{lo:g}, {hi:g}], got {value!r}")


def station_settings(args: argparse.Namespace) -> dict[str, Any]:
    """Validate the shared options; returns the Station keyword arguments."""
    from ground.sonde import DEFAULT_SONDE, load_sonde_file
    from tools.errors import UsageError

    check_number("--ground-msl", args.ground_msl, -500.0, 9000.0)
    check_number("--progress-s", args.progress_s, 0.1, 86400.0)
    if args.bin_ft is not None:
        check_number("--bin-ft", args.bin_ft, 1.0, 10000.0)
        bin_m = args.bin_ft * FT_M
    else:
        check_number("--bin-m", args.bin_m, 1.0, 3000.0)
        bin_m = args.bin_m if args.bin_m is not None else 50.0
    if args.units not in ("m", "ft"):  # argparse checks; kept for programmatic callers
        raise UsageError(f"--units must be m or ft, got {args.units!r}")
    sonde = load_sonde_file(args.sonde) if args.sonde else DEFAULT_SONDE
    key = None
    if args.signing_key or args.signing_key_env:
        from protocol.mavlink import load_signing_key

        key = load_signing_key(path=args.signing_key, env=args.signing_key_env)
    return {"sonde": sonde, "ground_msl_m": args.ground_msl, "bin_m": bin_m,
            "signing_key": key}


def write_prediction_maps(prog: str, live: Any, paths: Any, args: argparse.Namespace) -> None:
    """``drop.geojson`` / ``drop.kml`` in the flight folder, when there is one to draw."""
    if live is None or paths.flight_dir is None:
        return
    written = live.write_maps(paths.flight_dir)
    if written and not args.quiet:
        print(f"{prog}: maps {', '.join(str(p) for p in written)}", file=sys.stderr)


def format_progress(session: Any) -> str:
    """One compact line: chunks, then per sonde state, altitude, latest wind."""
    st = session.station
    if not session.result.chunks:
        return "waiting for data"
    parts = [f"{session.result.chunks} chunks"]
    for s in st.sondes.values():
        tr = s.track
        txt = f"sonde {s.id}: {tr.state.replace('_', ' ')}, {tr.counters['fixes']} fixes"
        alt = tr.last_alt_msl_m
        if alt is not None:
            txt += f", {alt:.0f} m"
        est = s.latest
        if est is not None:
            sig = math.hypot(est.sigma_e_ms, est.sigma_n_ms) / math.sqrt(2)
            txt += (f", wind {est.wind_speed_ms:.1f} m/s from {est.wind_from_deg:03.0f}"
                    f" +/- {sig:.2f}")
        if tr.landing is not None:
            txt += " (smoothed)" if s.smoothed is not None else ""
        parts.append(txt)
    return " | ".join(parts)


#: Bytes from a live peer for this long (link clock, s) with nothing decoded: warned about.
UNDECODED_WARN_S = 3.0


def undecoded_warnings(session: Any, warned: set[str]) -> list[str]:
    """Warnings for live peers that sent bytes for :data:`UNDECODED_WARN_S` and had nothing
    decoded (a receiver at another baud rate, or not speaking NMEA/UBX/MAVLink); one per peer
    (``warned`` remembers them)."""
    if not session.live:
        return []
    ing = session.station.ingest
    now = session.link_clock.now()
    tried = getattr(session.link, "bauds_tried", None)
    hint = (f"check the baud rate: tried {', '.join(str(b) for b in tried)}" if tried
            else "check the sender's protocol")
    out = []
    for peer, dec in ing.streams.items():
        st = ing.peers.get(peer)
        if (dec.kind is not None or peer in warned or st is None or st.first_rx_s is None
                or now - st.first_rx_s < UNDECODED_WARN_S):
            continue
        warned.add(peer)
        out.append(f"{st.bytes} bytes from {peer or session.source} in "
                   f"{now - st.first_rx_s:.0f} s and nothing decoded (not NMEA, UBX, "
                   f"MAVLink or an AVAPS D-file): {hint}")
    return out


def progress_printer(prog: str, repeat_s: float = 30.0) -> Any:
    """A progress callback printing a line when it changed, or every ``repeat_s`` anyway,
    and the live warnings of :func:`undecoded_warnings` as they arise."""
    import time

    last = {"line": "", "t": -math.inf}
    warned: set[str] = set()
    gone: list[OSError] = []

    def say(text: str) -> None:
        # a standard error that went away (its reader died: ``chutewind fly`` killed) ends
        # the progress lines, not the station: its products and raw log go on
        if gone:
            return
        try:
            print(f"{prog}: {text}", file=sys.stderr, flush=True)
        except OSError as exc:
            gone.append(exc)

    def show(session: Any) -> None:
        for w in undecoded_warnings(session, warned):
            say(f"warning: {w}")
        line = format_progress(session)
        now = time.monotonic()
        if line != last["line"] or now - last["t"] >= repeat_s:
            say(line)
            last["line"], last["t"] = line, now

    return show


@contextmanager
def stop_on_signals(session: Any) -> Iterator[None]:
    """Ctrl-C and SIGTERM ask the session (or a hub: its ``request_stop``) to stop cleanly
    (products written, exit 0); a
    second Ctrl-C while it finishes interrupts it for good. Every SIGTERM only asks: a
    parent's death signal (``chutewind fly`` killed) comes once per thread of the parent,
    as the child is handed from one to the next, so two or three arrive within
    milliseconds - the default action for the second would kill the station before it
    wrote its products (measured with strace: two SIGTERMs 2 ms apart). SIGKILL stops it
    for good."""
    def handler(signum: int, frame: object) -> None:
        session.request_stop()
        if signum == signal.SIGINT:
            signal.signal(signum, signal.default_int_handler)

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def end_on_stdin_eof(session: Any) -> threading.Thread:
    """Tell ``session`` the data ended (:meth:`ground.session.Session.end_of_data`) once
    standard input reaches its end, read on a daemon thread (what it reads is ignored).

    It reads the file descriptor itself (``os.read``), not ``sys.stdin``: a daemon thread
    blocked in a read of Python's buffered stdin holds its lock, and a process that ends
    before its stdin does (Ctrl-C, SIGTERM) then aborts at shutdown ("Fatal Python error:
    _enter_buffered_busy: could not acquire lock for <stdin>"), exit code 134."""
    def wait() -> None:
        fd = _stdin_fd()
        with contextlib.suppress(OSError):
            while fd is not None and os.read(fd, 65536):
                pass
        session.end_of_data()

    t = threading.Thread(target=wait, name="stdin-eof", daemon=True)
    t.start()
    return t


def _stdin_fd() -> int | None:
    """Standard input's file descriptor, or None without one (closed, or not a file)."""
    try:
        return sys.stdin.fileno() if sys.stdin is not None else None
    except (OSError, ValueError):
        return None


def report_end(prog: str, session: Any, args: argparse.Namespace) -> None:
    """The closing lines on stderr (warnings, where the products went) or the summary on
    stdout when nothing was written."""
    res = session.result
    if not res.written:
        sys.stdout.write(json.dumps(res.summary, indent=2) + "\n")
    if args.quiet:
        return
    for w in res.summary.get("warnings", []):
        print(f"{prog}: warning: {w}", file=sys.stderr)
    where = ", ".join(str(p) for p in res.written) or "stdout (summary)"
    print(f"{prog}: {res.stopped_by.replace('_', ' ')} after {res.chunks} chunks, "
          f"{res.wall_s:.1f} s; wrote {where}", file=sys.stderr)


def _unused_name(path: Any) -> Any:
    """``path`` itself if free, else ``stem.1.suffix``, ``stem.2.suffix``..."""
    n = 0
    candidate = path
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.stem}.{n}{path.suffix}")
    return candidate


# --- run --------------------------------------------------------------------------------------
PROG = "chutewind ground"


def run(args: argparse.Namespace) -> int:
    """``chutewind ground``: check every option and open the source before any output is
    made (a mistake leaves no folder behind), then the station, its publishing and its
    recording, the session to its end, and the closing report."""
    from ground.session import ProductPaths
    from protocol.links import parse_link
    from protocol.links.spec import FileSpec
    from tools.cmd_review import viewer_settings
    from tools.errors import check_outputs
    from tools.netopts import publish_settings
    from tools.predict_args import live_predictor_from_args

    kwargs = station_settings(args)
    view = viewer_settings(args)
    _check_link_options(args)
    publishing = publish_settings(args)
    source_spec = parse_link(args.source)
    is_file = isinstance(source_spec, FileSpec)
    _check_source_options(args, source_spec)
    if is_file:
        check_telemetry_file(source_spec.path, "--source")
    clock, flight_dir = _clock_and_folder(args, is_file)
    paths = ProductPaths.resolve(flight_dir, rawlog=args.rawlog, fixes_csv=args.fixes_csv,
                                 profile_csv=args.profile_csv, summary_json=args.summary_json)
    check_outputs(product_outputs(args, paths, _recording_path(args, paths, is_file,
                                                               quiet=True)),
                  station_inputs(args, source_spec.path if is_file else None))
    _check_fresh_rawlog(paths, is_file)
    # a prior read from a file is checked before any output, the source opened before the
    # folder is made
    live = live_predictor_from_args(args, kwargs["sonde"], kwargs["ground_msl_m"],
                                    kwargs["bin_m"])
    link, kind = _open_source(args, source_spec, clock, is_file)
    _closing_link_on_error(link, paths.prepare)
    _announce_link(link, kind, args.quiet)
    setup = _Setup(args=args, station_kwargs=kwargs, view=view, publishing=publishing,
                   live=live, source_spec=source_spec, is_file=is_file, clock=clock,
                   paths=paths)
    session, rec, pool, net = _start_station(setup, link, kind)
    _run_session(args, session, link, rec, pool, net, paths)
    report_end(PROG, session, args)
    damage = {k: v for k, v in getattr(link, "format_stats", {}).items()
              if k in ("damaged", "resyncs", "truncated") and v}
    if damage and not args.quiet:  # the file itself: cut short, or damaged where it was read
        print(f"{PROG}: warning: source file damage: "
              + ", ".join(f"{k} {v}" for k, v in damage.items()), file=sys.stderr)
    write_prediction_maps(PROG, live, paths, args)
    return 0


@dataclass(frozen=True, kw_only=True)
class _Setup:
    """What :func:`run` settled before the station starts: the options, the station's
    settings, the viewer's, publishing, the live predictor, the source and its clock, the
    product paths."""

    args: argparse.Namespace
    station_kwargs: dict[str, Any]
    view: dict[str, Any]
    publishing: Any
    live: Any
    source_spec: Any
    is_file: bool
    clock: Any
    paths: Any


def station_inputs(args: argparse.Namespace, source: Any) -> dict[str, Any]:
    """The files a station run reads, by option (for :func:`tools.errors.check_outputs`):
    the recording ``source`` (None: a live link), the sonde, the prior, the keys."""
    from tools.predict_args import earlier_profile

    prior_from = args.prior_from and earlier_profile(args.prior_from)
    return {"the source": source, "--sonde": args.sonde, "--prior": args.prior,
            "--prior-from's profile": prior_from or None,
            "--signing-key": getattr(args, "signing_key", None),
            "--mqtt-password-file": getattr(args, "mqtt_password_file", None),
            "--mqtt-ca": getattr(args, "mqtt_ca", None)}


def product_outputs(args: argparse.Namespace, paths: Any, rrd: Any = None
                    ) -> dict[str, Any]:
    """The files a station run writes, by the option that names each (for
    :func:`tools.errors.check_outputs`)."""
    def name(option: str, given: Any, default: str) -> str:
        return option if given is not None else f"the flight folder's {default}"

    from ground.folders import FIXES_NAME, PROFILE_NAME, RAWLOG_NAME, RUN_NAME, SUMMARY_NAME

    return {name("--rawlog", getattr(args, "rawlog", None), RAWLOG_NAME): paths.rawlog,
            name("--fixes-csv", args.fixes_csv, FIXES_NAME): paths.fixes_csv,
            name("--profile-csv", args.profile_csv, PROFILE_NAME): paths.profile_csv,
            name("--summary-json", args.summary_json, SUMMARY_NAME): paths.summary_json,
            f"the flight folder's {RUN_NAME}": paths.run_json,
            name("--rrd", getattr(args, "rrd", None), "flight.rrd"): rrd}


def _check_fresh_rawlog(paths: Any, is_file: bool) -> None:
    """A recording read into a flight folder that holds an earlier run's raw log would add
    this one to it (a restarted live station carries on in its raw log; a file is read
    again from its start): refused."""
    from tools.errors import UsageError

    raw = paths.rawlog
    if is_file and raw is not None and raw.is_file() and raw.stat().st_size > 0:
        raise UsageError(f"{raw} holds an earlier run: read a recording into a new flight "
                         "folder (or give --rawlog another path)")


def _check_link_options(args: argparse.Namespace) -> None:
    from protocol.links.spec import BAUD_MAX, BAUD_MIN
    from tools.errors import UsageError

    check_number("--quiet-s", args.quiet_s, 0.0, 86400.0)
    if isinstance(args.baud, int) and not BAUD_MIN <= args.baud <= BAUD_MAX:
        # the range a link string's ,BAUD has (pyserial raised OverflowError beyond it)
        raise UsageError(f"--baud must be {BAUD_MIN}-{BAUD_MAX} or auto, got {args.baud}")


def _check_source_options(args: argparse.Namespace, spec: Any) -> None:
    """The options of one kind of source refused for the other (they did nothing): a file
    ends at its end and has no baud rate; only a file has a recorded pace; ``--baud`` is
    for a serial device (or a pty, or a pyserial URL) whose link string names no rate of
    its own - a network link has none, and the string's ``,BAUD`` or ``,auto`` wins."""
    from protocol.links.spec import FileSpec, PtySpec, SerialSpec, UrlSpec
    from tools.errors import UsageError

    if isinstance(spec, FileSpec):
        live_only = [o for o, given in (("--exit-on-landing", args.exit_on_landing),
                                        ("--quiet-s", args.quiet_s != QUIET_S_DEFAULT),
                                        ("--end-on-stdin-eof", args.end_on_stdin_eof),
                                        ("--baud", args.baud is not None)) if given]
        if live_only:
            raise UsageError(f"{', '.join(live_only)}: for a live link; a file source is read "
                             "to its end")
        return
    if args.timing != "fast":
        raise UsageError("--timing is for a file source: a live link comes at its own pace")
    if args.baud is None:
        return
    if not isinstance(spec, SerialSpec | PtySpec | UrlSpec):
        raise UsageError(f"--baud: for a serial device; {args.source!r} is a network link "
                         "(no baud rate)")
    own = ("auto" if isinstance(spec, SerialSpec) and spec.auto_baud
           else getattr(spec, "baud", None))
    if own is not None:
        raise UsageError(f"--baud {args.baud} and the link string's ,{own} "
                         f"({args.source!r}): give the rate once")


#: What the drop formats ``chutewind convert`` reads are, for the user told so.
_REFERENCE_KINDS = {"aspen_nc": "an ASPEN QC netCDF file", "aspen_csv": "an ASPEN QC CSV file",
                    "eol": "an NCAR EOL sounding file"}


def check_telemetry_file(path: str | os.PathLike[str], option: str) -> None:
    """UsageError for a file that no source reads but another command does: a drop's
    quality-controlled profile (``chutewind convert`` makes the NMEA its GPS would have sent)
    or a wind profile or sounding (a ``--prior``). Anything else unrecognised is read as
    bytes, counted and warned about (the stream's rule)."""
    import zlib
    from pathlib import Path

    from ground.errors import GroundError
    from ground.sources.files import detect_source_file, open_maybe_gzip
    from physics.profiles import detect_format
    from tools.cmd_convert import HEAD_BYTES, input_kind
    from tools.errors import UsageError

    if not os.path.isfile(path) or detect_source_file(path) != "bytes":
        return
    try:
        kind = input_kind(Path(os.fspath(path)))
    except GroundError:
        kind = None
    if kind in _REFERENCE_KINDS:
        raise UsageError(f"{option} {path} is {_REFERENCE_KINDS[kind]} (a drop's profile, not "
                         f"telemetry): 'chutewind convert {path} --out FILE.nmea' writes the "
                         "NMEA its GPS would have sent")
    try:
        with open_maybe_gzip(path) as f:
            text = f.read(HEAD_BYTES).decode("latin-1")
    except (OSError, EOFError, zlib.error):
        return
    fmt = detect_format(text)
    if fmt is not None:
        raise UsageError(f"{option} {path} is a wind profile ({fmt}), not telemetry: give it "
                         "as --prior")


def _clock_and_folder(args: argparse.Namespace, is_file: bool) -> tuple[Any, Any]:
    """The station's clock and its flight folder. A file: receive times come from the file
    and a virtual clock stamps what records none, so two runs over one file agree
    ("recorded" pacing needs real time); products only where asked. A live link: real time,
    and a folder of its own by default (``flights/<UTC time>/``)."""
    from ground.folders import default_flight_dir
    from protocol.clock import RealClock, VirtualClock

    if is_file:
        return (RealClock() if args.timing == "recorded" else VirtualClock()), args.flight_dir
    return RealClock(), (args.flight_dir if args.flight_dir is not None
                         else default_flight_dir())


def _open_source(args: argparse.Namespace, spec: Any, clock: Any, is_file: bool
                 ) -> tuple[Any, str]:
    """(the open link, its kind: the file's format or ``"live"``)."""
    if is_file:
        from ground.sources.files import open_source

        return open_source(args.source, clock=clock, timing=args.timing)
    from protocol.links import open_link
    from protocol.links.spec import MqttSpec
    from tools.netopts import mqtt_auth

    auth = mqtt_auth(args, spec) if isinstance(spec, MqttSpec) else None
    return open_link(args.source, clock=clock, baud=args.baud, mqtt_auth=auth), "live"


def _closing_link_on_error(link: Any, step: Any) -> Any:
    """``step()``; the link closed if it fails (the error goes on)."""
    try:
        return step()
    except BaseException:
        link.close()
        raise


def _announce_link(link: Any, kind: str, quiet: bool) -> None:
    """Where the sonde connects: a pty's far end, a socket's address."""
    if quiet:
        return
    far = getattr(link, "far_end_path", None)
    if far:
        print(f"{PROG}: pty ready, connect the sonde to {far}", file=sys.stderr, flush=True)
    if kind == "live" and getattr(link, "local_address", None) is not None:
        host, port = link.local_address[:2]
        print(f"{PROG}: listening on {host}:{port}", file=sys.stderr, flush=True)


def _start_station(setup: _Setup, link: Any, kind: str) -> tuple[Any, Any, Any, Any]:
    """The station with its predictor, publisher and Rerun recording, and the session that
    runs it: (session, recording, smoothing pool, publisher), the last three possibly
    None."""
    from ground.session import Session, background_pool
    from ground.station import Station
    from protocol.links.spec import MqttSpec
    from tools.netopts import start_publishing
    from tools.predict_args import summary_hook as predict_summary_hook

    args, live, paths, clock, is_file = (setup.args, setup.live, setup.paths, setup.clock,
                                         setup.is_file)
    # live: a landing's smoothing runs beside the loop, not in it (ground.session docstring)
    pool = None if is_file else background_pool("smoother")
    # an mqtt:// source: a stream per topic (station and sonde), so more of them
    is_mqtt = isinstance(setup.source_spec, MqttSpec)
    station = Station(clock=clock, executor=pool, max_streams=4096 if is_mqtt else 64,
                      **setup.station_kwargs)
    if live is not None:
        station.subscribe(live.observe)
    net = None if setup.publishing is None else start_publishing(
        args, setup.publishing, station, live, clock, not is_file)
    summary_hook = predict_summary_hook(live)
    if net is not None:
        summary_hook = net.summary_hook(summary_hook)
    rrd = _recording_path(args, paths, is_file)
    rec = None
    if rrd is not None:
        from ground.viz.recording import FlightRecording

        rec = _closing_link_on_error(link, lambda: FlightRecording.start(
            station, rrd, predictor=live, replay=is_file and args.timing == "fast",
            name=f"chutewind ground {args.source}", **setup.view))
        if not args.quiet:
            for line in rec.describe():
                print(f"{PROG}: {line}", file=sys.stderr, flush=True)
    session = Session(station, link, paths, live=not is_file, source=args.source,
                      source_kind=kind, units=args.units, exit_on_landing=args.exit_on_landing,
                      quiet_s=args.quiet_s, progress_interval_s=args.progress_s,
                      progress=None if args.quiet or (is_file and args.timing == "fast")
                      else progress_printer(PROG),
                      link_clock=clock, summary_hook=summary_hook)
    if not args.quiet:
        what = f"{kind} file" if is_file else "live link"
        dest = str(paths.flight_dir) if paths.flight_dir is not None else "the paths given"
        print(f"{PROG}: reading {args.source} ({what}); products to {dest}",
              file=sys.stderr, flush=True)
    return session, rec, pool, net


def _recording_path(args: argparse.Namespace, paths: Any, is_file: bool,
                    quiet: bool = False) -> Any:
    """The Rerun recording's path (``--rrd``, else the flight folder's ``flight.rrd``, else
    none). A live station restarted into its flight folder (after a crash) appends to the
    raw log and overwrites nothing the raw log cannot give back: its recording then gets an
    unused name (said unless ``quiet``)."""
    rrd = args.rrd or (paths.flight_dir / "flight.rrd" if paths.flight_dir is not None
                       else None)
    if not is_file and paths.rawlog is not None and paths.rawlog.is_file() \
            and paths.rawlog.stat().st_size > 0:
        if rrd is not None and args.rrd is None:
            rrd = _unused_name(rrd)
        if not (args.quiet or quiet):
            print(f"{PROG}: {paths.rawlog} holds an earlier run: appending to it; this run's "
                  f"products cover this run, `chutewind replay {paths.rawlog}` the whole "
                  "flight", file=sys.stderr, flush=True)
    return rrd


def _run_session(args: argparse.Namespace, session: Any, link: Any, rec: Any, pool: Any,
                 net: Any, paths: Any) -> None:
    """The session to its end under Ctrl-C/SIGTERM; then the recording, the smoothing pool
    and the publisher closed (whatever happened), and the last progress line."""
    if args.end_on_stdin_eof:
        end_on_stdin_eof(session)
    try:
        with stop_on_signals(session):
            _closing_link_on_error(link, session.open_outputs)
            session.run()
    finally:
        if rec is not None:
            rec.close()
        if pool is not None:
            pool.shutdown(wait=True)
        if net is not None:
            net.close(PROG, paths.run_json, args.quiet)
    if not args.quiet and session.station.sondes and session.progress is None:
        print(f"{PROG}: {format_progress(session)}", file=sys.stderr)
