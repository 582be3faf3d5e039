"""``chutewind hub``: every station's receptions merged per sonde, one picture.

Thin front end: options -> :class:`ground.net.node.HubNode` (the core: ``ground.net.hub``);
progress on stderr. See docs/network.md.
"""

from __future__ import annotations

import argparse
import functools
import multiprocessing
import os
import socket
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from tools.cmd_ground import add_core_arguments
from tools.netopts import add_mqtt_arguments, broker_spec, mqtt_auth

EPILOG = """\
subscribes to PREFIX/+/+/fix (every station's accepted fixes), merges them per sonde (a fix
received twice counts once; of two conflicting ones the better is kept), runs the station's
core on each merged track and publishes retained PREFIX/hub/SONDE/status|profile|prediction
|carp. Several hubs share the sondes (rendezvous hashing over the live hubs); a hub that dies
hands its sondes to the others.
products (with --flight-dir D): D/SONDE/profile.csv, fixes.csv, summary.json; D/hub.json.
example:
  chutewind hub --broker mqtt://127.0.0.1:1883/chutewind --ground-msl 0 --flight-dir hub
"""


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "hub", help="merge every station's receptions per sonde from an MQTT broker",
        description="Merge the fixes every station publishes on an MQTT broker (chutewind "
                    "ground --publish) per sonde, run the ground station's core on each "
                    "merged track (winds, smoother, predictions, CARP) and publish the "
                    "merged products.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--broker", required=True, metavar="URL",
                   help="mqtt://HOST[:PORT][/PREFIX] (mqtts:// for TLS; default prefix "
                        "chutewind)")
    p.add_argument("--name", metavar="NAME",
                   help="this hub's name, unique among the hubs (default HOST-PID)")
    p.add_argument("--flight-dir", metavar="D",
                   help="write each sonde's products to D/SONDE/ (default: publish only)")
    p.add_argument("--end-on-stdin-eof", action="store_true",
                   help="once standard input closes, stop when every station heard has gone "
                        "offline and everything was read (chutewind fly)")
    add_core_arguments(p)
    add_mqtt_arguments(p)
    p.set_defaults(signing_key=None, signing_key_env=None)
    return p


def hub_progress(prog: str) -> Any:
    """A progress callback: one line per change."""
    last = {"line": ""}

    def show(node: Any) -> None:
        c = node.core
        cnt = c.counters
        parts = [f"{cnt['fixes_in']} fixes from {len(c.stations)} stations",
                 f"{len(c.merges)} sondes ({len(c.cores)} here)",
                 f"{cnt['duplicate']} duplicates, {cnt['late']} late, "
                 f"{cnt['malformed'] + cnt['oversized']} bad messages"]
        for sonde in sorted(c.cores)[:4]:
            st = c.cores[sonde].station.sondes.get(sonde)
            if st is None:
                continue
            txt = f"sonde {sonde}: {st.track.state.replace('_', ' ')}"
            est = st.latest
            if est is not None:
                txt += f", wind {est.wind_speed_ms:.1f} m/s from {est.wind_from_deg:03.0f}"
            parts.append(txt)
        line = " | ".join(parts)
        if line != last["line"]:
            print(f"{prog}: {line}", file=sys.stderr, flush=True)
            last["line"] = line

    return show


def smoothing_ready() -> bool:
    """The smoothing worker's first job: its imports, before a landing needs them."""
    import ground.station  # noqa: F401

    return True


def smoothing_pool() -> ProcessPoolExecutor:
    """The process the smoothings at landings run in, started and warmed up. A process of
    its own: a thread would take the interpreter from the loop that reads the messages
    (ground.net.node). A fresh interpreter (spawn: forking this process, which has threads,
    can leave the child waiting on a lock for ever; a fork server outlived a hub killed with
    SIGKILL), ignoring Ctrl-C and SIGTERM from birth, dying with the hub and running below
    its priority (``ground.viz.procs.helper_of_the_parent``): the landings of many sondes
    at once must not take the cores from the reading."""
    from ground.viz.procs import helper_of_the_parent, stop_signals_ignored_by_children

    pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                               initializer=helper_of_the_parent)
    with stop_signals_ignored_by_children():
        pool.submit(smoothing_ready)
    return pool


def run(args: argparse.Namespace) -> int:
    from ground.net.hub import CoreSettings
    from ground.net.node import HubNode, HubOptions
    from ground.predict import LivePredictor
    from tools.cmd_ground import end_on_stdin_eof, station_settings, stop_on_signals
    from tools.errors import UsageError
    from tools.predict_args import live_predictor_from_args

    prog = "chutewind hub"
    spec = broker_spec(args.broker, "--broker")
    kwargs = station_settings(args)
    name = args.name or f"{socket.gethostname().split('.')[0]}-{os.getpid()}"
    from ground.net.codec import NetMessageError, check_name

    try:
        check_name(name, "hub")
    except NetMessageError as exc:
        raise UsageError(f"--name: {exc}") from None
    # one predictor per sonde, each with the options' settings (checked once here)
    live_predictor_from_args(args, kwargs["sonde"], kwargs["ground_msl_m"], kwargs["bin_m"])

    # a picklable factory: the predictors run in the hub's prediction process
    make_predictor = functools.partial(live_predictor_from_args, args, kwargs["sonde"],
                                       kwargs["ground_msl_m"], kwargs["bin_m"])

    pool = smoothing_pool()
    try:
        settings = CoreSettings(sonde=kwargs["sonde"], ground_msl_m=kwargs["ground_msl_m"],
                                bin_m=kwargs["bin_m"], make_predictor=make_predictor,
                                predictor_sieve=LivePredictor.sieve, executor=pool)
        opts = HubOptions(name=name,
                          flight_dir=Path(args.flight_dir) if args.flight_dir else None,
                          units=args.units)
        node = HubNode(spec, settings, opts, auth=mqtt_auth(args, spec, default_user=name),
                       progress=None if args.quiet else hub_progress(prog),
                       progress_interval_s=args.progress_s,
                       on_listening=lambda n: print(f"{prog}: listening on {spec.url} as hub "
                                                    f"{name}", file=sys.stderr, flush=True))
        node.make_flight_dir()           # a folder that cannot be made: one line, exit 2
        if not args.quiet:
            where = opts.flight_dir if opts.flight_dir is not None else "the broker only"
            print(f"{prog}: hub {name} on {spec.url}; products to {where}", file=sys.stderr,
                  flush=True)
        if args.end_on_stdin_eof:
            end_on_stdin_eof(node)
        with stop_on_signals(node):
            res = node.run()
    finally:
        pool.shutdown(wait=True)
    if not args.quiet:
        rec = node.run_record()
        lat = rec["latency"]
        latency = "no latency measured" if not lat["n"] else \
            f"latency p50 {lat['p50_ms']:.1f} ms, p99 {lat['p99_ms']:.1f} ms"
        print(f"{prog}: {res.stopped_by.replace('_', ' ')} after {res.wall_s:.1f} s; "
              f"{len(rec['sondes_heard'])} sondes heard, {len(rec['sondes_owned'])} here; "
              f"{latency}; CPU {res.cpu_s:.1f} s", file=sys.stderr)
        if res.written:
            print(f"{prog}: wrote {', '.join(str(p) for p in res.written)}", file=sys.stderr)
    return 0
