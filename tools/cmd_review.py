"""``chutewind review RAWLOG_OR_FLIGHT_DIR``: a Rerun review recording of a flight.

Thin front end over :func:`ground.viz.review.review_recording`; also home of the viewer
options every recording command shares (:func:`add_viewer_arguments`, :func:`viewer_settings`).
See docs/rerun-fly.md.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

VIEWER_CHOICES = ("auto", "spawn", "none")


def add_viewer_arguments(p: argparse.ArgumentParser, default: str = "none") -> None:
    """``--viewer``, ``--connect``, ``--serve`` and their ports (shared by the recording
    commands)."""
    g = p.add_argument_group("live view (Rerun)")
    g.add_argument("--viewer", choices=VIEWER_CHOICES, default=default,
                   help="spawn a native Rerun viewer (bound to 127.0.0.1); auto: when a "
                        f"display is available (default {default})")
    g.add_argument("--connect", metavar="URL",
                   help="stream to a running viewer or proxy instead "
                        "(rerun+http://127.0.0.1:9876/proxy)")
    g.add_argument("--serve", action="store_true",
                   help="serve a web viewer on 127.0.0.1 and print its address")
    g.add_argument("--viewer-port", metavar="N", type=int, default=None,
                   help="gRPC port of the spawned viewer (default 9876) or of the web "
                        "viewer's server (default 9877)")
    g.add_argument("--web-port", metavar="N", type=int, default=None,
                   help="HTTP port of the web viewer (default 9090)")


def viewer_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The :meth:`ground.viz.recording.FlightRecording.start` keywords of the viewer
    options (UsageError for a bad combination or port)."""
    from ground.viz.procs import DEFAULT_VIEWER_PORT, DEFAULT_WEB_GRPC_PORT, DEFAULT_WEB_PORT
    from tools.errors import UsageError

    for name in ("viewer_port", "web_port"):
        v = getattr(args, name)
        if v is not None and not 1 <= v <= 65535:
            raise UsageError(f"--{name.replace('_', '-')} must be 1-65535, got {v}")
    if args.connect and args.serve:
        raise UsageError("--connect and --serve are two different live views: choose one")
    if args.connect and not args.connect.startswith(("rerun://", "rerun+http://",
                                                     "rerun+https://")):
        raise UsageError(f"--connect needs a rerun+http://HOST:PORT/proxy URL, got "
                         f"{args.connect!r}")
    out: dict[str, Any] = {"mode": args.viewer}
    if args.connect:
        out = {"mode": "connect", "connect_url": args.connect}
    elif args.serve:
        out = {"mode": "serve", "web_grpc_port": args.viewer_port or DEFAULT_WEB_GRPC_PORT,
               "web_port": args.web_port or DEFAULT_WEB_PORT}
    elif args.viewer != "none":
        out["port"] = args.viewer_port or DEFAULT_VIEWER_PORT
    return out


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "review", help="a Rerun review recording of a flight: live estimates and the "
                       "post-flight smoothed profile",
        description="Replay a flight's raw log (or any recording chutewind ground reads) "
                    "through the ground station into a Rerun recording: the live estimates "
                    "and predictions as they were, the post-flight smoothed profile beside "
                    "them, and the truth when the flight folder has one. A flight folder "
                    "brings its own settings (sonde, ground elevation, bins).")
    p.add_argument("source", metavar="RAWLOG_OR_FLIGHT_DIR",
                   help="a raw log (raw.cwlog), another recording, or a flight folder")
    p.add_argument("--out", metavar="F.rrd",
                   help="the recording (default: review.rrd beside the raw log)")
    p.add_argument("--sonde", metavar="FILE", help="sonde file (default: the flight's, else "
                                                   "the 1 m C-9 scale sonde)")
    p.add_argument("--ground-msl", metavar="M", type=float, default=None,
                   help="ground elevation, m MSL (default: the flight's); needed for landing "
                        "predictions")
    p.add_argument("--bin-m", metavar="M", type=float, default=None,
                   help="profile bin, metres (default: the flight's, else 50)")
    p.add_argument("--truth", metavar="FILE",
                   help="a truth file (chutewind sonde --truth) to draw beside the estimates "
                        "(default: the flight folder's truth.json)")
    p.add_argument("--quiet", action="store_true", help="no messages on stderr")
    from tools.predict_args import add_prediction_arguments

    # as chutewind ground: the same options, the same numbers (a folder's own unless given)
    add_prediction_arguments(p, from_folder=True)
    add_viewer_arguments(p, "none")
    return p


def run(args: argparse.Namespace) -> int:
    from ground.flightdir import resolve_input
    from ground.folders import REVIEW_NAME
    from ground.products import warnings_for
    from ground.sonde import DEFAULT_SONDE, load_sonde_file
    from ground.viz.review import review_recording
    from tools.cmd_ground import check_telemetry_file
    from tools.errors import UsageError
    from tools.predict_args import apply_recorded

    prog = "chutewind review"
    inp = resolve_input(args.source)
    if inp.flight_dir is None:
        check_telemetry_file(inp.source, "RAWLOG_OR_FLIGHT_DIR")
    notes = apply_recorded(args, inp.prediction)
    for name in ("ground_msl", "bin_m"):
        v = getattr(args, name)
        if v is not None and not math.isfinite(v):
            raise UsageError(f"--{name.replace('_', '-')} must be a number, got {v}")
    if args.ground_msl is not None and not -500.0 <= args.ground_msl <= 9000.0:
        raise UsageError(f"--ground-msl must be -500-9000 m, got {args.ground_msl}")
    if args.bin_m is not None and not 1.0 <= args.bin_m <= 3000.0:
        raise UsageError(f"--bin-m must be 1-3000 m, got {args.bin_m}")
    view = viewer_settings(args)
    sonde = load_sonde_file(args.sonde) if args.sonde else (inp.sonde or DEFAULT_SONDE)
    ground = args.ground_msl if args.ground_msl is not None else inp.ground_msl_m
    bin_m = args.bin_m or inp.bin_m or 50.0
    truth = args.truth or inp.truth
    out = Path(args.out) if args.out else inp.source.parent / REVIEW_NAME
    if out.resolve() == inp.source.resolve():
        raise UsageError(f"--out {out} is the input itself")
    from tools.predict_args import live_predictor_from_args

    live = live_predictor_from_args(args, sonde, ground, bin_m)
    if not args.quiet:
        for note in notes:
            print(f"{prog}: warning: {note}", file=sys.stderr)
    res = review_recording(inp.source, out, sonde=sonde, ground_msl_m=ground, bin_m=bin_m,
                           truth=truth, keep_open=view["mode"] == "serve", predictor=live,
                           **view)
    if not args.quiet:
        st = res.station
        for line in res.notes[:-1]:               # the live view (the last: the file)
            print(f"{prog}: {line}", file=sys.stderr)
        for s in st.sondes.values():
            tr = s.track
            what = "landed" if tr.landing is not None else tr.state.replace("_", " ")
            print(f"{prog}: sonde {s.id}: {tr.counters['fixes']} fixes, {len(s.live)} live "
                  f"and {len(s.smoothed or [])} smoothed estimates, "
                  f"{len(res.predictor.thinned(s.id)) if res.predictor else 0} landing "
                  f"predictions, {what}",
                  file=sys.stderr)
        if ground is None and res.predictor is not None:
            print(f"{prog}: no landing predictions: the ground elevation is unknown "
                  "(give --ground-msl)", file=sys.stderr)
        for warning in warnings_for(st):  # what the data did not show, as the station says
            print(f"{prog}: warning: {warning}", file=sys.stderr)
        other = truth_of_another_flight(truth, st) if truth else None
        if other:
            print(f"{prog}: warning: {other}", file=sys.stderr)
        print(f"{prog}: {res.chunks} chunks from {inp.source} -> {res.rrd_path}; open it "
              f"with: rerun {res.rrd_path}", file=sys.stderr)
    serve_until_interrupted(prog, res.recording, args.quiet)
    return 0


#: How far (s) a truth's flight may lie outside the recording's fixes and still be its own:
#: the sonde is heard from power-on (a minute or more before release) to after landing.
TRUTH_SLACK_S = 3600.0


def truth_of_another_flight(truth: str | Path, station: Any) -> str | None:
    """A warning when the truth file's flight (release to impact, UTC) is nowhere near the
    fixes the recording holds (another flight's truth.json drawn beside this one's winds),
    else None; None too for a file without those times (the review said what it drew)."""
    import json

    try:
        doc = json.loads(Path(truth).read_text(encoding="utf-8"))
        t0, t1 = float(doc["release"]["time_utc_s"]), float(doc["impact"]["time_utc_s"])
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError):
        return None
    fixes = [m.time_utc_s for s in station.sondes.values()
             for m in (s.track.first_fix, s.track.last_fix)
             if m is not None and m.time_utc_s is not None]
    if not fixes or (min(fixes) - TRUTH_SLACK_S <= t1 and t0 <= max(fixes) + TRUTH_SLACK_S):
        return None
    day = time.strftime("%Y-%m-%d %H:%M", time.gmtime(t0))
    heard = time.strftime("%Y-%m-%d %H:%M", time.gmtime(min(fixes)))
    return (f"the truth {truth} is of another flight (released {day} UTC; this recording's "
            f"fixes start {heard} UTC): its winds are not this flight's")


def serve_until_interrupted(prog: str, recording: Any, quiet: bool = False) -> None:
    """A web viewer being served goes on serving the finished recording until Ctrl-C (or
    SIGTERM); then the recording and its server are closed. Nothing to do otherwise."""
    import signal
    import time

    if recording is None:
        return
    try:
        if recording.view.mode == "serve" and recording.view.process is not None:
            # the handler first, then the message: a SIGTERM right after it stops us cleanly
            old = signal.signal(signal.SIGTERM, signal.default_int_handler)
            try:
                if not quiet:
                    print(f"{prog}: serving {recording.view.web_url} until Ctrl-C",
                          file=sys.stderr, flush=True)
                while recording.view.process.poll() is None:
                    time.sleep(0.2)
            except KeyboardInterrupt:
                pass
            finally:
                signal.signal(signal.SIGTERM, old)
    finally:
        recording.close()
