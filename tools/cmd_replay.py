"""``chutewind replay RAWLOG``: the ground station over a raw log, same products.

Given the same options (sonde, ground elevation, bins, units, predictions) as the live run -
a flight folder brings its own -, the fixes CSV, profile CSV(s) and summary JSON are
byte-identical to the live run's: the station depends only on the recorded chunks. See
docs/ground.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tools.cmd_ground import (
    add_station_arguments,
    product_outputs,
    progress_printer,
    report_end,
    station_inputs,
    station_settings,
    stop_on_signals,
    write_prediction_maps,
)


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "replay", help="the ground station over a raw log: the same products again",
        description="Replay a raw log written by 'chutewind ground' (raw.cwlog) through the "
                    "ground station as fast as possible. With the live run's options (a "
                    "flight folder brings its own) the products are byte-identical to the "
                    "live ones.")
    p.add_argument("rawlog", metavar="RAWLOG",
                   help="a raw log (raw.cwlog), or a flight folder: its raw log, with the "
                        "sonde, ground elevation, bins, units and prediction options it ran "
                        "with unless given")
    add_station_arguments(p, from_folder=True)
    p.set_defaults(units=None)     # a flight folder's own units, else m
    return p


def run(args: argparse.Namespace) -> int:
    from ground.errors import GroundError
    from ground.flightdir import resolve_input
    from ground.folders import RUN_NAME
    from ground.session import ProductPaths, Session
    from ground.station import Station
    from protocol.clock import VirtualClock
    from protocol.links import FileSourceLink
    from protocol.rawlog import is_rawlog
    from tools.errors import check_outputs
    from tools.predict_args import apply_recorded, live_predictor_from_args, summary_hook

    prog = "chutewind replay"
    inp = resolve_input(args.rawlog)
    args.rawlog = str(inp.source)
    notes = apply_recorded(args, inp.prediction)
    if args.units is None:
        args.units = inp.units or "m"
    kwargs = station_settings(args)
    if inp.flight_dir is not None:
        # a flight folder: the settings it ran with, where the command line gives none
        if not args.sonde and inp.sonde is not None:
            kwargs["sonde"] = inp.sonde
        if args.ground_msl is None and inp.ground_msl_m is not None:
            kwargs["ground_msl_m"] = inp.ground_msl_m
        if args.bin_m is None and args.bin_ft is None and inp.bin_m is not None:
            kwargs["bin_m"] = inp.bin_m
    with open(args.rawlog, "rb"):  # missing / unreadable: one line, exit 2 (cli.main)
        pass
    if not is_rawlog(args.rawlog):
        raise GroundError(f"{args.rawlog} is not a chutewind raw log (to read other "
                          "recordings use: chutewind ground --source FILE)", args.rawlog)
    paths = ProductPaths.resolve(args.flight_dir, fixes_csv=args.fixes_csv,
                                 profile_csv=args.profile_csv, summary_json=args.summary_json,
                                 with_rawlog=False)
    # the recorded run's run.json holds what a replay cannot reproduce (docs/ground.md)
    recorded_run = Path(args.rawlog).parent / RUN_NAME
    check_outputs(product_outputs(args, paths),
                  {**station_inputs(args, None), "RAWLOG": args.rawlog,
                   f"the recorded run's {RUN_NAME}": recorded_run if recorded_run.is_file()
                   else None})
    # the prediction options (a prior read from a file) are checked before any output
    live = live_predictor_from_args(args, kwargs["sonde"], kwargs["ground_msl_m"],
                                    kwargs["bin_m"])
    paths.prepare()
    if not args.quiet:
        for note in notes:
            print(f"{prog}: warning: {note}", file=sys.stderr)
    clock = VirtualClock()
    link = FileSourceLink(args.rawlog, timing="fast", file_kind="rawlog", clock=clock)
    station = Station(clock=clock, **kwargs)
    if live is not None:
        station.subscribe(live.observe)
    session = Session(station, link, paths, live=False, source=args.rawlog,
                      source_kind="rawlog", units=args.units,
                      progress_interval_s=args.progress_s,
                      progress=None if args.quiet else progress_printer(prog), link_clock=clock,
                      summary_hook=summary_hook(live))
    with stop_on_signals(session):
        session.run()
    report_end(prog, session, args)
    write_prediction_maps(prog, live, paths, args)
    if not args.quiet and (link.format_stats.get("damaged") or link.format_stats.get("truncated")):
        print(f"{prog}: warning: raw log damage: {dict(link.format_stats)}", file=sys.stderr)
    return 0
