"""A review recording from a raw log (``chutewind review``).

The station is deterministic (docs/ground.md: a replay reproduces a live run exactly), so
replaying a flight's raw log through a new :class:`~ground.station.Station` and
:class:`~ground.predict.LivePredictor` with the logger attached gives the live estimates and
predictions as they were during the flight; at the landing (or the end of the data) the
station smooths the descent, and the smoothed profile and time series are logged beside the
live ones. A truth or reference profile (the emulator's ``--truth`` file) can be drawn too.

Any recording ``chutewind ground --source`` reads works as the input (raw log, NMEA capture,
.tlog, AVAPS D-file); ``chutewind review`` reads a flight folder as its ``raw.cwlog``, with
the settings the flight ran with and its ``truth.json`` (:mod:`ground.flightdir`).
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ground.errors import GroundError
from ground.sonde import DEFAULT_SONDE, SondeParams
from ground.station import Station
from ground.viz.recording import FlightRecording

log = logging.getLogger(__name__)


def read_truth_wind(path: str | os.PathLike) -> tuple[list[float], list[float], list[float]]:
    """(altitude m MSL, wind east, wind north) of a truth file's ``wind`` columns (the
    emulator's ``--truth``, format chutewind-truth/1, docs/sonde.md). GroundError if it has
    none."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
        w = doc["wind"]
        cols = ([float(x) for x in w["alt_msl_m"]], [float(x) for x in w["wind_e_ms"]],
                [float(x) for x in w["wind_n_ms"]])
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError,
            ValueError) as exc:
        raise GroundError(f"{p} is not a truth file with wind columns: {exc}",
                          data=str(p)) from exc
    if not (len(cols[0]) == len(cols[1]) == len(cols[2])):
        raise GroundError(f"{p}: wind columns of different lengths", data=str(p))
    return cols


@dataclass
class ReviewResult:
    """A finished review: where it went, the station and predictor it ran, counters."""

    rrd_path: Path
    station: Station
    predictor: Any
    recording: FlightRecording | None = None
    chunks: int = 0
    logger_counters: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def review_recording(source: str | os.PathLike, out: str | os.PathLike, *,
                     sonde: SondeParams = DEFAULT_SONDE, ground_msl_m: float | None = None,
                     bin_m: float = 50.0, truth: str | os.PathLike | None = None,
                     mode: str = "none", connect_url: str | None = None,
                     name: str | None = None, keep_open: bool = False,
                     predictor: Any = "default", **view_options: Any) -> ReviewResult:
    """Replay ``source`` (any recording the station reads) into a recording at ``out``
    (module docstring). Predictions are made when the ground elevation is known. ``mode`` /
    ``connect_url`` / ``view_options``: the live view (:func:`ground.viz.sinks.open_recording`).
    ``keep_open``: leave the recording open (a web viewer being served goes on serving it);
    the caller closes ``result.recording``. ``predictor``: a
    :class:`~ground.predict.LivePredictor` made for these settings (payload, CARP, prior: as
    the flight's), None for no predictions; by default one for the sonde and ground.
    """
    from ground.predict import LivePredictor
    from ground.sources.files import open_source
    from protocol.clock import VirtualClock

    truth_cols = read_truth_wind(truth) if truth is not None else None
    clock = VirtualClock()
    link, _kind = open_source(str(source), clock=clock, timing="fast")
    try:
        station = Station(sonde, ground_msl_m, clock, bin_m=bin_m)
        if isinstance(predictor, str):
            predictor = LivePredictor(sonde, ground_msl_m=ground_msl_m, bin_m=bin_m)
        if predictor is not None:
            station.subscribe(predictor.observe)
        rec = FlightRecording.start(station, out, mode=mode, connect_url=connect_url,
                                    predictor=predictor, replay=True,
                                    name=name or f"review of {source}", **view_options)
        result = ReviewResult(rec.path, station, predictor, rec, notes=rec.describe())
        done = False
        try:
            if truth_cols is not None:
                rec.logger.log_truth_profile(*truth_cols, label="truth")
            while not link.eof:
                for chunk in link.read(0.1):
                    station.feed(chunk)
                    result.chunks += 1
            station.finish()
            done = True
        finally:
            if keep_open and done:
                rec.logger.flush()
                rec.view.rec.flush()
            else:
                rec.close()
        result.logger_counters = dict(rec.logger.counters)
        return result
    finally:
        link.close()
