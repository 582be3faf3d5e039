"""ground.flightdir: a flight folder read back by ``chutewind replay`` and ``review``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ground.errors import GroundError
from ground.flightdir import resolve_input
from ground.sonde import DEFAULT_SONDE


def _folder(tmp_path: Path, settings: object | None) -> Path:
    d = tmp_path / "flight"
    d.mkdir()
    (d / "raw.cwlog").write_bytes(b"")
    if settings is not None:
        (d / "summary.json").write_text(json.dumps({"settings": settings}))
    return d


def test_a_folder_brings_the_settings_its_summary_recorded(tmp_path: Path) -> None:
    sonde = {"name": "test sonde", "mass_kg": 2.5, "canopy_diameter_m": 0.8,
             "reference_area_m2": 0.5026548245743669, "cd_vertical": 0.75,
             "cd_horizontal": 0.4, "horizontal_area_m2": 0.25}
    d = _folder(tmp_path, {"ground_msl_m": 12.5, "bin_m": 30.0, "units": "ft",
                           "sonde": sonde})
    (d / "truth.json").write_text("{}")
    inp = resolve_input(d)
    assert inp.source == d / "raw.cwlog" and inp.flight_dir == d
    assert (inp.ground_msl_m, inp.bin_m, inp.units) == (12.5, 30.0, "ft")
    assert inp.truth == d / "truth.json"
    assert inp.sonde is not None and inp.sonde.mass_kg == 2.5
    assert inp.sonde.horizontal_area_m2 == 0.25 and inp.sonde.cd_horizontal == 0.4


def test_what_a_folder_does_not_say_stays_unknown(tmp_path: Path) -> None:
    # no summary; then one with nonsense in its settings: nothing taken, nothing raised
    inp = resolve_input(_folder(tmp_path, None))
    assert (inp.sonde, inp.ground_msl_m, inp.bin_m, inp.units, inp.truth) == (None,) * 5
    other = tmp_path / "b"
    other.mkdir()
    d = _folder(other, {"ground_msl_m": "high", "bin_m": -5, "units": "yd",
                        "sonde": {"mass_kg": -1.0}})
    inp = resolve_input(d)
    assert (inp.sonde, inp.ground_msl_m, inp.bin_m, inp.units) == (None,) * 4
    assert DEFAULT_SONDE.mass_kg == 1.76     # untouched (docs/design.md's default sonde)


def test_a_file_is_itself_and_nothing_is_an_error(tmp_path: Path) -> None:
    f = tmp_path / "capture.nmea"
    f.write_text("$GPGGA\r\n")
    inp = resolve_input(f)
    assert inp.source == f and inp.flight_dir is None and inp.sonde is None
    with pytest.raises(GroundError, match="no such raw log or flight folder"):
        resolve_input(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(GroundError, match="is a folder without a raw.cwlog"):
        resolve_input(tmp_path / "empty")
