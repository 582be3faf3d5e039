"""Scenario files: the shipped ones load, and every mistake is one line naming the key."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.errors import ScenarioError
from firmware_sim.scenario import (
    DEFAULT_SCENARIO,
    SondeSpec,
    load_scenario,
    parse_scenario,
    resolve_scenario,
    shipped_scenarios,
)
from physics.units import FT_M
from tests.support.firmware import make_scenario, scenario_doc

REPO = Path(__file__).resolve().parents[2]


def test_shipped_scenarios_all_load() -> None:
    names = set(shipped_scenarios())
    # The issue asks for these four at least.
    assert {"c9_10k", "g12_25k", "shear", "sinusoid"} <= names
    for name in names:
        sc = load_scenario(name)
        assert sc.name == name
        assert sc.description


def test_default_is_c9_10k_with_design_default_sonde() -> None:
    assert DEFAULT_SCENARIO == "c9_10k"
    sc = load_scenario(None)
    assert sc.name == "c9_10k"
    # docs/design.md "The default scale sonde": 1 m canopy, 0.785 m^2, 1.76 kg, CD 0.80 / 0.30,
    # horizontal area of a sphere of 0.7 x canopy diameter (0.385 m^2).
    assert sc.sonde == SondeSpec()
    assert sc.sonde.mass_kg == 1.76
    assert sc.sonde.reference_area_m2 == pytest.approx(0.785, abs=0.001)
    assert sc.sonde.horizontal_area_m2 == pytest.approx(0.385, abs=0.001)
    # 10,000 ft above the 100 m drop zone (FT_M exact by definition).
    assert sc.release.alt_msl_m == pytest.approx(100.0 + 10000 * FT_M)
    assert sc.system is not None and sc.system.name == "C-9"


def test_g12_scale_sonde_has_the_g12_area_to_mass_ratio() -> None:
    sc = load_scenario("g12_25k")
    assert sc.system is not None and sc.system.name == "G-12"
    # Seed, "Diameter of Scale Model Parachute": A/m = A*/m*; G-12 A = 314 m^2.
    assert sc.sonde.reference_area_m2 / sc.sonde.mass_kg == pytest.approx(
        314.0 / sc.system.payload_mass_kg, rel=1e-12)
    assert sc.release.alt_msl_m == pytest.approx(25000 * FT_M)
    # The wind is the real OUN sounding shipped beside the scenario.
    assert sc.wind.model == "csv"
    assert Path(sc.wind.params["csv"]).name == "oun_2023-05-22_12z.csv"


def test_oun_csv_matches_its_source_sounding(data_dir: Path) -> None:
    """The shipped wind CSV is the siphon OUN fixture with geopotential -> geometric height."""
    src = data_dir / "soundings" / "siphon_fixtures" / "uwyo_OUN_2023-05-22_12Z.csv"
    lines = src.read_text().splitlines()
    first = [c.strip() for c in lines[2].split(",")]  # 397 m level: dir 145, 5.2 m/s
    sc = load_scenario("g12_25k")
    # geometric altitude of the 397 m geopotential level (R = 6356766 m, US Std Atm 1976),
    # as the CSV stores it (0.1 m)
    z = round(6356766.0 * 397 / (6356766.0 - 397), 1)
    e_arr, n_arr = sc.wind.field.components(np.array([z]))
    e, n = float(np.ravel(e_arr)[0]), float(np.ravel(n_arr)[0])
    speed = math.hypot(e, n)
    assert speed == pytest.approx(float(first[-1]), abs=1e-9)
    # Direction from which it blows: 145 deg (meteorological), i.e. toward 325 deg.
    assert math.degrees(math.atan2(e, n)) % 360 == pytest.approx((float(first[-2]) + 180) % 360)


def test_wind_from_a_sounding_file(data_dir: Path) -> None:
    """``[wind] file = ...`` reads any format physics.profiles reads; ``station`` picks one
    sounding of the IEM file. KOUN's 925 hPa level: hght 671 gpm, 164 deg, 38 kt."""
    iem = data_dir / "soundings" / "iem" / "raob_1999-05-04_00Z_56stations.json"
    doc = scenario_doc()
    doc["wind"] = {"model": "sounding", "file": str(iem), "station": "KOUN"}
    sc = parse_scenario(doc, REPO / "scenario.toml")
    assert sc.wind.model == "sounding"
    assert sc.wind.params["station"] == "KOUN"
    assert sc.wind.params["surface_msl_m"] == pytest.approx(6356766.0 * 362 / (6356766.0 - 362))
    z = 6356766.0 * 671 / (6356766.0 - 671)
    e, n = (float(np.ravel(c)[0]) for c in sc.wind.field.components(np.array([z])))
    assert math.hypot(e, n) == pytest.approx(38 * 1852 / 3600)
    assert math.degrees(math.atan2(-e, -n)) % 360 == pytest.approx(164.0)
    with pytest.raises(ScenarioError, match="wind.file: .*no sounding of station 'NOPE'"):
        parse_scenario({**doc, "wind": {"file": str(iem), "station": "NOPE"}},
                       REPO / "scenario.toml")


def test_name_or_path(tmp_path: Path) -> None:
    assert resolve_scenario("shear") == shipped_scenarios()["shear"]
    f = tmp_path / "mine.toml"
    f.write_text((shipped_scenarios()["c9_10k"]).read_text())
    assert resolve_scenario(str(f)) == f
    with pytest.raises(ScenarioError, match="not a shipped scenario"):
        resolve_scenario("c9_100k")
    with pytest.raises(ScenarioError, match="is a folder, not a scenario file"):
        resolve_scenario(str(tmp_path))
    with pytest.raises(ScenarioError, match="does not exist"):
        resolve_scenario(str(tmp_path / "none.toml"))


@pytest.mark.parametrize(("table", "values", "message"), [
    ("release", {"airspeed_kias": -5}, "release.airspeed_kias: must be 60-350, got -5"),
    ("release", {"airspeed_kias": "fast"}, "release.airspeed_kias: must be a number"),
    ("release", {"lat_deg": 95.0}, "release.lat_deg: must be -85-85, got 95.0"),
    ("release", {"colour": "red"}, "release.colour: unknown key"),
    ("release", {"time_utc": "2025-06-01T12:00:00"}, "release.time_utc: must be UTC"),
    ("release", {"alt_msl_m": 3000.0}, "give the release altitude as exactly one of"),
    ("receiver", {"rate_hz": 3}, "receiver.rate_hz: must be one of 1, 2, 4, 5, 10, got 3"),
    ("receiver", {"baud": 9601}, "receiver.baud: must be one of"),
    ("receiver", {"sentences": ["GGA", "XYZ"]}, "receiver.sentences: must be a list"),
    ("receiver", {"dropouts": [[10.0]]}, "receiver.dropouts[0]: must be [start_s, duration_s]"),
    ("receiver", {"degraded": [[10.0, 5.0, 0.5]]}, "receiver.degraded[0].factor: must be 1-100"),
    ("receiver", {"sigma_h_m": float("nan")}, "receiver.sigma_h_m: must be a finite number"),
    ("wind", {"model": "hurricane"}, "wind.model: must be one of constant, shear"),
    ("wind", {"csv": "no_such.csv", "model": "csv"}, "wind.csv: no such file"),
    ("downlink", {"proto": "smoke"}, "downlink.proto: must be one of nmea, ubx, mavlink"),
    ("downlink", {"impairment": {"loss": 2}}, "downlink.impairment.loss: must be in [0, 1]"),
    ("downlink", {"impairment": {"los": 0.1}}, "downlink.impairment.los: unknown key"),
    ("firmware", {"tick_hz": 5}, "firmware.tick_hz: must be 10-1000, got 5"),
    ("firmware", {"hangs": [[-1.0, 2.0]]}, "firmware.hangs[0].start_s: must be >= 0"),
    ("system", {"name": "T-11"}, "system.name: unknown parachute system"),
    ("sonde", {"mass_kg": 0}, "sonde.mass_kg: must be 0.05-50, got 0"),
    ("top", {"sonde_id": 255}, "sonde_id: must be 1-254, got 255"),
    ("top", {"extra": 1}, "extra: unknown key"),
])
def test_bad_values_name_the_key(table: str, values: dict, message: str) -> None:
    if table == "release" and "alt_msl_m" in values:
        values = {**values}  # both alt_agl_ft (in the file) and alt_msl_m: ambiguous
    with pytest.raises(ScenarioError) as info:
        make_scenario("c9_10k", **{table: values})
    text = str(info.value)
    assert message in text
    assert "\n" not in text


def test_missing_required_key() -> None:
    doc = scenario_doc()
    del doc["release"]["lat_deg"]
    from firmware_sim.scenario import parse_scenario

    with pytest.raises(ScenarioError, match=r"^release\.lat_deg: missing \(required\)$"):
        parse_scenario(doc)


def test_release_must_be_above_ground() -> None:
    with pytest.raises(ScenarioError, match="release.alt_agl_ft: must put the release 100 m"):
        make_scenario("c9_10k", release={"alt_agl_ft": 100.0})


def test_bad_profile_csv_names_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "w.csv"
    bad.write_text("alt_msl_m,wind_speed_ms,wind_from_deg\n0,5,270\n1000,abc,270\n")
    f = tmp_path / "s.toml"
    f.write_text(shipped_scenarios()["c9_10k"].read_text().replace(
        'model = "constant"\nspeed_ms = 10.0\nfrom_deg = 270.0', 'csv = "w.csv"'))
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(f))
    text = str(info.value)
    assert text.startswith(f"{f}: wind.csv: ")
    assert "w.csv:3" in text  # physics names the file and line


def test_invalid_toml(tmp_path: Path) -> None:
    f = tmp_path / "broken.toml"
    f.write_text("[release\nlat_deg = 1\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(str(f))


def test_cli_bad_scenario_is_one_line_exit_2(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(shipped_scenarios()["c9_10k"].read_text().replace(
        "airspeed_kias = 130.0", "airspeed_kias = -5"))
    p = subprocess.run([sys.executable, "-m", "tools.cli", "sonde", "--scenario", str(f),
                        "--speed", "max", "--link", str(tmp_path / "out.bin")],
                       capture_output=True, text=True, cwd=REPO, timeout=60)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0] == (f"chutewind sonde: error: {f}: release.airspeed_kias: must be 60-350, "
                        "got -5")


def test_cli_lists_scenarios() -> None:
    p = subprocess.run([sys.executable, "-m", "tools.cli", "sonde", "--scenario", "list"],
                       capture_output=True, text=True, cwd=REPO, timeout=60)
    assert p.returncode == 0
    names = [line.split()[0] for line in p.stdout.splitlines()]
    assert names == sorted(shipped_scenarios())


def test_the_impairment_table_of_docs_links_md_loads_as_a_scenario(tmp_path: Path) -> None:
    # the documented snippet, appended to a shipped scenario, is what the scenario then holds
    doc = (REPO / "docs" / "links.md").read_text(encoding="utf-8")
    section = doc[doc.index("## Link impairments"):]
    snippet = section[section.index("```toml\n") + 8:]
    snippet = snippet[:snippet.index("```")]
    assert snippet.startswith("[downlink.impairment]")
    f = tmp_path / "impaired.toml"
    f.write_text(shipped_scenarios()["c9_10k"].read_text() + "\n" + snippet)
    imp = load_scenario(str(f)).downlink.impairment
    assert (imp.loss, imp.burst_loss, imp.burst_len_s, imp.ber) == (0.05, 0.02, 30.0, 1e-5)
    assert imp.outages[0] == (120.0, 30.0) and len(imp.outages) == 1
    assert (imp.latency_s, imp.jitter_s, imp.baud, imp.seed) == (0.2, 0.05, 9600, 42)
