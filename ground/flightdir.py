"""A flight folder read back (``chutewind replay`` and ``review``): its raw log, the settings
the flight ran with (sonde, ground elevation, bins and units: its ``summary.json``'s
``settings``; the prediction options: its ``prediction.options``) and the emulator's truth
beside it (``truth.json``, from ``chutewind fly``).

A path that is not a folder is taken as the recording itself, without settings.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ground.errors import GroundError
from ground.folders import RAWLOG_NAME, SUMMARY_NAME, TRUTH_NAME
from ground.sonde import SondeParams, make_sonde

log = logging.getLogger(__name__)


@dataclass
class FlightInput:
    """What a replay or a review reads: the recording, and the settings found beside it
    (None: not recorded there)."""

    source: Path
    flight_dir: Path | None = None
    sonde: SondeParams | None = None
    ground_msl_m: float | None = None
    bin_m: float | None = None
    units: str | None = None
    truth: Path | None = None
    #: the prediction options recorded (``tools.predict_args.apply_recorded``;
    #: ``{"no_predict": True}``: the flight ran without predictions)
    prediction: dict[str, Any] | None = None


def resolve_input(path: str | os.PathLike) -> FlightInput:
    """A raw log (or other recording) as is; a flight folder as its raw log plus the settings
    of its ``summary.json`` and its ``truth.json`` (module docstring). GroundError if there
    is nothing to read."""
    p = Path(path)
    if p.is_dir():
        raw = p / RAWLOG_NAME
        if not raw.is_file():
            raise GroundError(f"{p} is a folder without a {RAWLOG_NAME}", data=str(p))
        inp = FlightInput(raw, p)
        summary = p / SUMMARY_NAME
        if summary.is_file():
            _settings_from_summary(summary, inp)
        truth = p / TRUTH_NAME
        if truth.is_file():
            inp.truth = truth
        return inp
    if not p.is_file():
        raise GroundError(f"{p}: no such raw log or flight folder", data=str(p))
    return FlightInput(p)


def _settings_from_summary(path: Path, inp: FlightInput) -> None:
    """The sonde, ground, bin and units a flight ran with (its summary's ``settings``) and
    its prediction options (``prediction.options``)."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        log.warning("%s: cannot read the flight's settings (%s); using the defaults", path, exc)
        return
    if not isinstance(doc, dict):
        return
    pred = doc.get("prediction")
    opts = pred.get("options") if isinstance(pred, dict) else None
    inp.prediction = opts if isinstance(opts, dict) else None
    st = doc.get("settings")
    if not isinstance(st, dict):
        return
    g = st.get("ground_msl_m")
    if isinstance(g, int | float):
        inp.ground_msl_m = float(g)
    b = st.get("bin_m")
    if isinstance(b, int | float) and b > 0:
        inp.bin_m = float(b)
    u = st.get("units")
    if u in ("m", "ft"):
        inp.units = u
    sd = st.get("sonde")
    if isinstance(sd, dict):
        keys = ("mass_kg", "canopy_diameter_m", "reference_area_m2", "cd_vertical",
                "cd_horizontal", "horizontal_area_m2", "name")
        try:
            inp.sonde = make_sonde({k: sd[k] for k in keys if sd.get(k) is not None})
        except GroundError as exc:
            log.warning("%s: sonde settings unusable (%s); using the default sonde", path, exc)


__all__ = ["FlightInput", "resolve_input"]
