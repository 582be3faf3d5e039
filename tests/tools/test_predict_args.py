"""The prediction options a flight folder records (``summary.json``'s ``prediction.options``)
and gives back to ``chutewind replay`` and ``review``: group by group where the command line
gives none of a group; a flight without predictions replays without them; a recorded prior
that is gone is said and left out."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from ground.synthetic import FlightPlan, fly, nmea_chunks
from physics.wind import LinearShear
from tools.cli import main
from tools.predict_args import DEFAULTS, add_prediction_arguments, apply_recorded

WIND = LinearShear(0.0, 4.0, -2.0, 0.004, 0.002)
IEM = "soundings/iem/raob_1999-05-04_00Z_56stations.json"


def _parser(from_folder: bool) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    add_prediction_arguments(p, from_folder=from_folder)
    return p


RECORDED = {"prior": "/x/forecast.csv", "prior_station": "KOUN", "prior_index": 0,
            "prior_from": None, "prior_sigma_ms": 2.0, "payload": "C-9", "mass_kg": 112.0,
            "payload_delay_s": 20.0, "target": "35.1,-78.95,100", "heading": 90.0,
            "kias": 130.0, "altitude_ft": 10000.0, "carp_members": 300,
            "below": "persistence", "predict_every_s": 2.0}


def test_a_folder_parser_has_no_defaults_until_the_record_is_applied(tmp_path: Path) -> None:
    # the defaults of `chutewind ground` (tools.predict_args.DEFAULTS) stand in a replay only
    # where neither the command line nor the record says
    args = _parser(True).parse_args([])
    assert all(getattr(args, k) is None for k in DEFAULTS)
    assert apply_recorded(args, None) == []
    assert {k: getattr(args, k) for k in DEFAULTS} == DEFAULTS
    assert _parser(False).parse_args([]).below == DEFAULTS["below"]


def test_the_record_comes_back_group_by_group(tmp_path: Path) -> None:
    prior = tmp_path / "forecast.csv"
    prior.write_text("alt_msl_m,wind_e_ms,wind_n_ms\n0,1,1\n5000,2,2\n")
    rec = {**RECORDED, "prior": str(prior)}
    # nothing given: all of it
    args = _parser(True).parse_args([])
    assert apply_recorded(args, rec) == []
    assert {k: getattr(args, k) for k in rec} == rec
    # a payload given again takes none of the recorded mass or delay; the rest stands
    args = _parser(True).parse_args(["--payload", "G-12"])
    apply_recorded(args, rec)
    assert (args.payload, args.mass_kg, args.payload_delay_s) == ("G-12", None, None)
    assert (args.target, args.kias, args.prior, args.below) == (
        rec["target"], 130.0, str(prior), "persistence")
    # a prior given again: not the recorded station or sigma
    args = _parser(True).parse_args(["--prior", "other.csv"])
    apply_recorded(args, rec)
    assert (args.prior, args.prior_station, args.prior_sigma_ms, args.prior_index) == (
        "other.csv", None, None, 0)
    # --no-predict given: nothing from the record
    args = _parser(True).parse_args(["--no-predict"])
    apply_recorded(args, rec)
    assert args.no_predict and args.payload is None


def test_what_the_record_cannot_give_is_said_and_left_out(tmp_path: Path) -> None:
    # a prior file that is gone, a value of the wrong type (a hand-edited summary)
    rec = {**RECORDED, "prior": str(tmp_path / "gone.csv"), "heading": "east"}
    args = _parser(True).parse_args([])
    notes = apply_recorded(args, rec)
    assert len(notes) == 2
    assert "carp options are unusable (heading='east')" in notes[0]
    assert "gone.csv is gone: replayed without it" in notes[1]
    assert (args.prior, args.prior_station, args.prior_sigma_ms) == (None, None, None)
    assert (args.target, args.heading, args.payload) == (None, None, "C-9")
    # booleans are not numbers (JSON true where a mass should be)
    args = _parser(True).parse_args([])
    assert "mass_kg=True" in apply_recorded(args, {**RECORDED, "prior": None,
                                                   "mass_kg": True})[0]
    # a flight without predictions replays without them, unless some are asked for
    args = _parser(True).parse_args([])
    apply_recorded(args, {"no_predict": True})
    assert args.no_predict
    args = _parser(True).parse_args(["--payload", "C-9", "--mass-kg", "100"])
    apply_recorded(args, {"no_predict": True})
    assert not args.no_predict and args.below == DEFAULTS["below"]


@pytest.fixture(scope="module")
def nmea_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    flight = fly(FlightPlan(release_alt_msl_m=1600.0, ground_msl_m=100.0, pre_release_s=10.0,
                            on_ground_s=12.0, rate_hz=2.0, ref_lat_deg=35.1,
                            ref_lon_deg=-79.0), WIND, rng=np.random.default_rng(7))
    path = tmp_path_factory.mktemp("flight") / "drop.nmea"
    path.write_bytes(b"".join(c.data for c in nmea_chunks(flight)))
    return path


def _products(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())
            if p.suffix in (".csv", ".json", ".geojson", ".kml") and p.name != "run.json"}


@pytest.mark.timeout(180)
def test_a_folder_replays_to_the_same_predictions_payload_and_carp(
        nmea_file: Path, tmp_path: Path, data_dir: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    live = tmp_path / "live"
    prior = tmp_path / "forecast.json"
    prior.write_bytes((data_dir / IEM).read_bytes())
    opts = ["--payload", "C-9", "--mass-kg", "112", "--payload-delay-s", "10", "--target",
            "35.1,-78.99,100", "--heading", "90", "--kias", "130", "--altitude-ft", "4900",
            "--carp-members", "200", "--prior", str(prior), "--prior-station", "KOUN",
            "--prior-sigma-ms", "2", "--below", "persistence", "--predict-every-s", "2"]
    assert main(["ground", "--source", str(nmea_file), "--ground-msl", "100", "--flight-dir",
                 str(live), "--quiet", *opts]) == 0
    doc = json.loads((live / "summary.json").read_text())
    rec = doc["prediction"]["options"]
    assert rec["prior"] == str(prior.resolve()) and rec["payload"] == "C-9"
    assert rec["below"] == "persistence" and rec["predict_every_s"] == 2.0
    assert doc["carp"]["status"] == "final" and doc["payload"]["system"] == "C-9"
    products = _products(live)
    assert {"summary.json", "profile.csv", "fixes.csv", "drop.geojson", "drop.kml"} <= set(
        products)
    # the folder alone: the same bytes, payload, CARP and maps included
    rep = tmp_path / "replay"
    assert main(["replay", str(live), "--flight-dir", str(rep), "--quiet"]) == 0
    assert _products(rep) == products
    # and review reads the same record: its predictions are the flight's
    out = tmp_path / "review.rrd"
    assert main(["review", str(live), "--out", str(out), "--quiet"]) == 0
    assert out.stat().st_size > 0
    # a prior-group option alone takes none of the recorded prior: one line, exit 2
    capsys.readouterr()
    assert main(["replay", str(live), "--flight-dir", str(tmp_path / "r2"), "--quiet",
                 "--prior-sigma-ms", "1"]) == 2
    assert "--prior-sigma-ms needs --prior or --prior-from" in capsys.readouterr().err
    assert not (tmp_path / "r2").exists()
    # the recorded prior gone: said, replayed without it
    prior.unlink()
    assert main(["replay", str(live), "--flight-dir", str(tmp_path / "r3")]) == 0
    err = capsys.readouterr().err
    assert f"the flight's prior {prior.resolve()} is gone" in err
    doc3 = json.loads((tmp_path / "r3" / "summary.json").read_text())
    assert doc3["prediction"]["prior"] is None and doc3["payload"]["system"] == "C-9"


@pytest.mark.timeout(120)
def test_a_flight_without_predictions_replays_without_them(nmea_file: Path,
                                                           tmp_path: Path) -> None:
    live, rep = tmp_path / "live", tmp_path / "replay"
    assert main(["ground", "--source", str(nmea_file), "--ground-msl", "100", "--flight-dir",
                 str(live), "--quiet", "--no-predict"]) == 0
    doc = json.loads((live / "summary.json").read_text())
    assert doc["prediction"] == {"options": {"no_predict": True}}
    assert doc["sondes"] and all("predicted_landing" not in s for s in doc["sondes"])
    assert main(["replay", str(live), "--flight-dir", str(rep), "--quiet"]) == 0
    assert _products(rep) == _products(live)


@pytest.mark.parametrize("extra, named", [
    (["--prior", "/nonexistent/forecast.csv"], "--prior"),   # not even read: exit 0
    (["--payload", "C-9", "--mass-kg", "112"], "--payload, --mass-kg"),
    (["--below", "persistence"], "--below"),
    (["--predict-every-s", "5"], "--predict-every-s"),
])
def test_no_predict_with_prediction_options_is_a_mistake(data_dir: Path, capsys,
                                                          extra: list[str], named: str) -> None:
    # they were silently ignored
    src = str(data_dir / "gpsd" / "ublox-lea-4h.log")
    assert main(["ground", "--source", src, "--no-predict", "--quiet", *extra]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"chutewind ground: error: --no-predict contradicts {named}\n"
    assert main(["ground", "--source", src, "--no-predict", "--quiet"]) == 0
