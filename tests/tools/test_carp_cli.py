"""``chutewind carp``: table, docs/design.md JSON, maps, and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import geojson
import numpy as np
import pytest
from fastkml.validator import validate

from ground.carp import Approach, Payload, Target, solve_carp
from ground.products import write_profiles
from ground.station import Station
from ground.synthetic import FlightPlan, fly, nmea_chunks
from physics.profiles import read_profile
from physics.wind import ConstantWind
from tools.cli import main

BASE = ["--target", "35.1,-79.0,100", "--heading", "90", "--kias", "130",
        "--altitude-ft", "10000", "--payload", "C-9", "--mass-kg", "112"]


@pytest.fixture(scope="module")
def profile_csv(tmp_path_factory) -> Path:
    """A real station product: a synthetic 10,000 ft flight through a 10 m/s west wind,
    decoded from NMEA by the ground station and written as its profile.csv."""
    plan = FlightPlan(release_alt_msl_m=3148.0, ground_msl_m=100.0, ref_lat_deg=35.05,
                      ref_lon_deg=-79.05)
    flight = fly(plan, ConstantWind(10.0, 0.0), rng=np.random.default_rng(4))
    st = Station(ground_msl_m=100.0)
    for c in nmea_chunks(flight):
        st.feed(c)
    st.finish()
    path = tmp_path_factory.mktemp("carp") / "profile.csv"
    write_profiles(st, path)
    return path


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["carp", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_is_design_md_and_matches_the_solver(capsys, profile_csv) -> None:
    code, out, err = _run(capsys, "--profile", str(profile_csv), *BASE, "--json",
                          "--members", "300")
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert set(doc) >= {"release", "payload", "predicted_impact", "dispersion"}
    assert set(doc["release"]) >= {"lat_deg", "lon_deg", "alt_msl_m"}
    assert set(doc["payload"]) >= {"system", "mass_kg", "cd_vertical", "reference_area_m2",
                                   "cd_horizontal", "horizontal_area_m2"}
    assert set(doc["dispersion"]) >= {"cep50_m", "cep90_m"}
    assert doc["dispersion"]["members"] == 300
    # the same solve through the library
    prof = read_profile(profile_csv)
    sol = solve_carp(Payload.from_system("C-9", 112.0), Target(35.1, -79.0, 100.0),
                     Approach(90.0, 130.0, 3048.0), prof.field())
    assert doc["release"]["lat_deg"] == pytest.approx(sol.release_lat_deg, abs=1e-7)
    assert doc["release"]["lon_deg"] == pytest.approx(sol.release_lon_deg, abs=1e-7)
    # 10 m/s from the west, a 423 s fall: released about 4.3 km west of the target
    assert doc["release"]["bearing_from_target_deg"] == pytest.approx(270.0, abs=1.0)
    assert 4200 < doc["release"]["distance_from_target_m"] < 4500
    assert doc["release"]["alt_msl_m"] == pytest.approx(3148.0)


def test_table_and_maps(capsys, profile_csv, tmp_path) -> None:
    gj, km = tmp_path / "d.geojson", tmp_path / "d.kml"
    code, out, err = _run(capsys, "--profile", str(profile_csv), *BASE, "--members", "200",
                          "--geojson", str(gj), "--kml", str(km), "--budget")
    assert code == 0, err
    assert "RELEASE" in out and "CEP50" in out and "error budget" in out
    assert f"wrote            {gj}" in out
    assert geojson.loads(gj.read_text()).is_valid
    assert validate(file_to_validate=km) is True


def test_no_dispersion_with_zero_members(capsys, profile_csv) -> None:
    code, out, _ = _run(capsys, "--profile", str(profile_csv), *BASE, "--json", "--members",
                        "0")
    assert code == 0 and json.loads(out)["dispersion"] is None


def test_uncertain_top_level_is_ignored_with_a_warning(capsys, tmp_path) -> None:
    rows = _levels(50, 3100) + ["3150,30,0,1.6"]       # a release-transient bin: 1.6 m/s
    path = _write(tmp_path, "p.csv", rows)
    code, out, _ = _run(capsys, "--profile", path, *BASE, "--json", "--members", "0")
    doc = json.loads(out)
    assert code == 0
    assert any("1 profile level(s) with sigma above 1 m/s ignored: 3150 m MSL" in w
               for w in doc["warnings"])
    assert doc["profile"]["levels"] == len(rows) - 1
    code, out, _ = _run(capsys, "--profile", path, *BASE, "--json", "--members", "0",
                        "--max-sigma-ms", "inf")
    assert json.loads(out)["profile"]["levels"] == len(rows)


def test_a_sounding_as_the_profile(capsys, data_dir) -> None:
    # the real OUN radiosonde of 2023-05-22 12Z (siphon fixture), a G-12 from 25,000 ft MSL
    snd = data_dir / "soundings/siphon_fixtures/uwyo_OUN_2023-05-22_12Z.csv"
    code, out, err = _run(capsys, "--profile", str(snd), "--target", "35.18,-97.44,345",
                          "--heading", "200", "--kias", "140", "--altitude-msl-ft", "25000",
                          "--payload", "G-12", "--mass-kg", "800", "--json", "--members", "50")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["profile"]["format"] == "uwyo-csv"
    assert doc["release"]["alt_msl_m"] == pytest.approx(7620.0)
    assert doc["fall"]["time_s"] > 500


def _write(tmp_path: Path, name: str, rows: list[str]) -> str:
    p = tmp_path / name
    p.write_text("alt_msl_m,wind_e_ms,wind_n_ms,sigma_ms\n" + "\n".join(rows) + "\n")
    return str(p)


def _levels(lo: float, hi: float, step: float = 50.0, e: float = 10.0) -> list[str]:
    return [f"{z},{e},0,0.2" for z in np.arange(lo, hi + 1, step)]


@pytest.mark.parametrize("case,extra,match", [
    ("out_of_order", [], "is out of order"),
    ("hole", [], "the profile has a hole: no wind between"),
    ("short", [], "tops out at"),
    ("ok", ["--altitude-ft", "-500"], "release below the ground"),
    ("ok", ["--altitude-ft", "0"], "release below the ground"),
    ("ok", ["--altitude-msl-ft", "200"], "target unreachable"),
    ("ok", ["--kias", "1000"], "not an airdrop speed"),
    ("ok", ["--kias", "12"], "not an airdrop speed"),
    ("ok", ["--target", "35.1"], "--target takes 2 or 3"),
    ("ok", ["--target", "north,west"], "--target must be comma-separated numbers"),
    ("ok", ["--payload", "T-11"], "unknown parachute system"),
    ("ok", ["--mass-kg", "-1"], "--mass-kg must be > 0"),
    ("ok", ["--members", "1"], "--members must be"),
    ("ok", ["--cdx-range", "0.5"], "--cdx-range takes 2"),
    ("ok", ["--seed", "-1"], "--seed must be >= 0"),              # was an internal error
    ("ok", ["--payload", "custom", "--area-m2", "-1"], "--area-m2 must be > 0"),  # the same
    ("ok", ["--cd", "0.5"], "--cd is for --payload custom"),      # was silently ignored
    ("ok", ["--payload", "custom", "--area-m2", "1e9"], "would fall for more than 7200 s"),
    ("ok", ["--cdx", "0.5"], "--cdx is for --payload custom"),
    ("strong", [], "target unreachable from 10000 ft"),
    ("missing", [], "No such file or directory"),
])
def test_bad_input_one_line_exit_2(capsys, tmp_path, case, extra, match) -> None:
    files = {
        "ok": _levels(50, 3400),
        "out_of_order": _levels(50, 1000) + ["900,10,0,0.2"] + _levels(1050, 3400),
        "hole": _levels(50, 1000) + _levels(2000, 3400),
        "short": _levels(50, 2000),
        "strong": _levels(50, 3400, e=160.0),
    }
    path = str(tmp_path / "nope.csv") if case == "missing" else \
        _write(tmp_path, f"{case}.csv", files[case])
    argv = list(BASE)
    for i in range(0, len(extra), 2):
        flag, value = extra[i], extra[i + 1]
        if flag == "--altitude-msl-ft":
            j = argv.index("--altitude-ft")
            del argv[j:j + 2]
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    code, out, err = _run(capsys, "--profile", path, "--members", "20", *argv)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and match in err, err


def test_maps_are_checked_before_anything_is_written(capsys, tmp_path, profile_csv) -> None:
    # --geojson was written before an unwritable --kml failed; --kml PROFILE overwrote the
    # profile read, and --geojson F --kml F the first map
    prof = tmp_path / "profile.csv"
    prof.write_bytes(profile_csv.read_bytes())
    (tmp_path / "not_a_folder").write_text("")
    for maps, match in [(["--geojson", str(tmp_path / "a.geojson"), "--kml",
                          str(tmp_path / "not_a_folder" / "a.kml")], "no such folder"),
                        (["--kml", str(prof)], "would overwrite --profile"),
                        (["--geojson", str(tmp_path / "m"), "--kml", str(tmp_path / "m")],
                         "would overwrite --geojson")]:
        code, out, err = _run(capsys, "--profile", str(prof), "--members", "20", *BASE, *maps)
        assert code == 2 and out == "" and err.count("\n") == 1 and match in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["not_a_folder", "profile.csv"]
    assert prof.read_bytes() == profile_csv.read_bytes()


def test_console_script_error_has_no_traceback(tmp_path) -> None:
    path = _write(tmp_path, "p.csv", _levels(50, 1000) + ["500,1,0,0.1"])
    proc = subprocess.run([sys.executable, "-m", "tools.cli", "carp", "--profile", path, *BASE],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.startswith("chutewind carp: error:")


def test_station_prediction_options(tmp_path, data_dir) -> None:
    import argparse

    from ground.sonde import DEFAULT_SONDE
    from tools.errors import UsageError
    from tools.predict_args import add_prediction_arguments, live_predictor_from_args

    p = argparse.ArgumentParser()
    add_prediction_arguments(p)
    snd = str(data_dir / "soundings/siphon_fixtures/uwyo_OUN_2023-05-22_12Z.csv")
    a = p.parse_args(["--prior", snd, "--payload", "C-9", "--mass-kg", "112",
                      "--payload-delay-s", "30", "--target", "35.1,-79.0", "--heading", "90",
                      "--kias", "130", "--altitude-ft", "10000", "--predict-every-s", "2"])
    live = live_predictor_from_args(a, DEFAULT_SONDE, 100.0, 50.0)
    assert live.prior.fmt == "uwyo-csv" and live.payload_plan.delay_s == 30.0
    assert live.carp_plan.target.elev_msl_m == 100.0       # the ground, when not given
    assert live.carp_plan.approach.release_alt_agl_m == pytest.approx(3048.0)
    assert live.cfg.min_interval_s == 2.0
    assert live_predictor_from_args(p.parse_args(["--no-predict"]), DEFAULT_SONDE, 0.0,
                                    50.0) is None
    for bad in (["--payload", "C-9"], ["--mass-kg", "100"],
                ["--target", "35,-79", "--payload", "C-9", "--mass-kg", "112"],
                ["--predict-every-s", "0"]):
        with pytest.raises(UsageError):
            live_predictor_from_args(p.parse_args(bad), DEFAULT_SONDE, 0.0, 50.0)


def test_live_maps_are_written(tmp_path, profile_csv) -> None:
    from ground.predict import LivePredictor
    from ground.sonde import DEFAULT_SONDE

    live = LivePredictor(DEFAULT_SONDE, ground_msl_m=100.0)
    assert live.write_maps(tmp_path) == []                  # nothing to draw yet
    plan = FlightPlan(release_alt_msl_m=1500.0, ground_msl_m=100.0)
    st = Station(ground_msl_m=100.0)
    st.subscribe(live.observe)
    for c in nmea_chunks(fly(plan, ConstantWind(5.0, 5.0))):
        st.feed(c)
    st.finish()
    files = live.write_maps(tmp_path)
    assert [f.name for f in files] == ["drop.geojson", "drop.kml"]
    assert geojson.loads(files[0].read_text()).is_valid
    assert validate(file_to_validate=files[1]) is True


def test_prior_options(tmp_path, data_dir, profile_csv) -> None:
    import argparse

    from ground.predict import FITTED, GUESSES
    from ground.sonde import DEFAULT_SONDE
    from physics.profiles import FORMATS
    from tools import cmd_carp, predict_args
    from tools.errors import UsageError

    # what --help says without importing the station is what the model holds
    assert tuple(str(g) for g in GUESSES) == predict_args.BELOW_CHOICES
    assert FITTED.prior_sigma_ms == predict_args.PRIOR_SIGMA_DEFAULT
    assert ("auto", *FORMATS) == cmd_carp.PROFILE_FORMATS
    p = argparse.ArgumentParser()
    predict_args.add_prediction_arguments(p)

    def live(*argv: str):
        return predict_args.live_predictor_from_args(p.parse_args(list(argv)), DEFAULT_SONDE,
                                                     100.0, 50.0)

    iem = str(data_dir / "soundings/iem/raob_1999-05-04_00Z_56stations.json")
    lv = live("--prior", iem, "--prior-station", "KOUN", "--prior-sigma-ms", "1.5",
              "--below", "persistence")
    assert lv.prior.station == "KOUN" and lv.prior.fmt == "iem-json"
    assert lv.cfg.prior_sigma_ms == 1.5 and lv.cfg.below == "persistence"
    assert live("--prior", iem, "--prior-index", "2").prior.station == "CYBK"
    # --prior-from: the folder's own profile.csv, or the newest flight folder holding one
    # with levels (an empty profile - a flight that measured nothing - is passed over)
    flights = tmp_path / "flights"
    for name, text in (("20260101T100000Z", profile_csv.read_text()),
                       ("20260101T120000Z", profile_csv.read_text()),
                       ("20260101T130000Z", profile_csv.read_text().splitlines()[0] + "\n")):
        (flights / name).mkdir(parents=True)
        (flights / name / "profile.csv").write_text(text)
    lv = live("--prior-from", str(flights))
    assert lv.prior.source.endswith("20260101T120000Z/profile.csv")
    assert live("--prior-from", str(flights / "20260101T100000Z")).prior.levels > 10
    for bad in (["--prior-sigma-ms", "2"], ["--prior", iem, "--prior-from", str(flights)],
                ["--prior-from", str(tmp_path / "none")], ["--prior-from", str(tmp_path)],
                ["--prior-station", "KOUN"], ["--prior", iem, "--prior-sigma-ms", "0"]):
        with pytest.raises(UsageError):
            live(*bad)


def test_ground_with_a_bad_prior_stops_before_any_output(tmp_path, capsys) -> None:
    out = tmp_path / "drop1"
    code = main(["ground", "--source", str(tmp_path / "x.nmea"), "--ground-msl", "100",
                 "--flight-dir", str(out), "--prior-from", str(tmp_path / "nowhere")])
    _, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "--prior-from" in err
    assert not out.exists()


def test_every_sounding_format_can_be_named(data_dir, capsys) -> None:
    """``--profile-format`` takes every format ``auto`` recognises: the 56-station IEM file
    named as iem-json gives what its recognition gives, sounding by sounding."""
    iem = str(data_dir / "soundings/iem/raob_1999-05-04_00Z_56stations.json")
    argv = ["carp", "--profile", iem, "--sounding-index", "3", "--members", "0", "--json",
            "--target", "35.1,-79.0,400", "--heading", "90", "--kias", "130",
            "--altitude-ft", "10000", "--payload", "C-9", "--mass-kg", "112"]
    assert main(argv) == 0
    auto = json.loads(capsys.readouterr().out)
    assert main([*argv, "--profile-format", "iem-json"]) == 0
    named = json.loads(capsys.readouterr().out)
    assert named["release"] == auto["release"] and named["profile"] == auto["profile"]
    # the file's fourth sounding (IEM's JSON, read here without our reader): its station and
    # its lowest level with a wind
    raw = json.loads(Path(iem).read_text())["profiles"][3]
    winds = [lv["hght"] for lv in raw["profile"]
             if None not in (lv["hght"], lv["drct"], lv["sknt"])]
    assert raw["station"] in named["profile"]["name"]
    assert named["profile"]["alt_min_msl_m"] == pytest.approx(min(winds))
