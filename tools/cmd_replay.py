"""``chutewind replay RAWLOG``: the ground station over a raw log, same products.

Given the same options (sonde, ground elevation, bins, units) as the live run, the fixes CSV,
profile CSV(s) and summary JSON are byte-identical to the live run's: the station depends only
on the recorded chunks. See docs/ground.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tools.cmd_ground import (
    add_station_arguments,
    progress_printer,
    report_end,
    station_settings,
    stop_on_signals,
    write_prediction_maps,
)


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "replay", help="the ground station over a raw log: the same products again",
        description="Replay a raw log written by 'chutewind ground' (raw.cwlog) through the "
                    "ground station as fast as possible. With the live run's options the "
                    "products are byte-identical to the live ones.")
    p.add_argument("rawlog", metavar="RAWLOG",
                   help="a raw log (raw.cwlog), or a flight folder holding one")
    add_station_arguments(p)
    return p


def rawlog_of(path: str) -> Path:
    """``path`` itself, or for a flight folder its raw log (``raw.cwlog``); GroundError for
    a folder without one."""
    from ground.errors import GroundError
    from ground.folders import RAWLOG_NAME

    p = Path(path)
    if p.is_dir():
        if not (p / RAWLOG_NAME).is_file():
            raise GroundError(f"{p} is a folder without a {RAWLOG_NAME}", data=str(p))
        return p / RAWLOG_NAME
    return p


def run(args: argparse.Namespace) -> int:
    from ground.errors import GroundError
    from ground.session import ProductPaths, Session
    from ground.station import Station
    from protocol.clock import VirtualClock
    from protocol.links import FileSourceLink
    from protocol.rawlog import is_rawlog
    from tools.cmd_carp import live_predictor_from_args

    prog = "chutewind replay"
    kwargs = station_settings(args)
    args.rawlog = str(rawlog_of(args.rawlog))
    with open(args.rawlog, "rb"):  # missing / unreadable: one line, exit 2 (cli.main)
        pass
    if not is_rawlog(args.rawlog):
        raise GroundError(f"{args.rawlog} is not a chutewind raw log (to read other "
                          "recordings use: chutewind ground --source FILE)", args.rawlog)
    paths = ProductPaths.resolve(args.flight_dir, fixes_csv=args.fixes_csv,
                                 profile_csv=args.profile_csv, summary_json=args.summary_json,
                                 with_rawlog=False)
    # the prediction options (a prior read from a file) are checked before any output
    live = live_predictor_from_args(args, kwargs["sonde"], kwargs["ground_msl_m"],
                                    kwargs["bin_m"])
    paths.prepare()
    clock = VirtualClock()
    link = FileSourceLink(args.rawlog, timing="fast", file_kind="rawlog", clock=clock)
    station = Station(clock=clock, **kwargs)
    if live is not None:
        station.subscribe(live.observe)
    session = Session(station, link, paths, live=False, source=args.rawlog,
                      source_kind="rawlog", units=args.units,
                      progress_interval_s=args.progress_s,
                      progress=None if args.quiet else progress_printer(prog), link_clock=clock,
                      summary_hook=None if live is None else live.apply_to_summary)
    with stop_on_signals(session):
        session.run()
    report_end(prog, session, args)
    write_prediction_maps(prog, live, paths, args)
    if not args.quiet and (link.format_stats.get("damaged") or link.format_stats.get("truncated")):
        print(f"{prog}: warning: raw log damage: {dict(link.format_stats)}", file=sys.stderr)
    return 0
