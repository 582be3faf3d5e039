"""Wind profiles read from files: our profile CSV and real soundings (physics.profiles)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground.wind import ProfileRow, write_profile_csv
from physics.profiles import ProfileError, WindProfile, detect_format, read_profile
from physics.soundings import geometric_from_geopotential
from physics.units import KT_MS as KT


def _components(speed_ms: float, from_deg: float) -> tuple[float, float]:
    r = math.radians(from_deg)
    return -speed_ms * math.sin(r), -speed_ms * math.cos(r)


def test_geopotential_to_geometric() -> None:
    # US Standard Atmosphere 1976 (NOAA-S/T 76-1562) table: 10,000 gpm = 10,015.8 m geometric
    assert float(geometric_from_geopotential(10000.0)) == pytest.approx(10015.8, abs=0.1)
    assert float(geometric_from_geopotential(0.0)) == 0.0


@pytest.mark.parametrize("path,fmt,alt_gpm,from_deg,speed_ms", [
    # the file's own line: " 953.0 462 21.4 20.7 96 16.42 184 16 ..." (DRCT 184, SKNT 16)
    ("soundings/metpy/20110522_OUN_12Z.txt", "uwyo-text", 462.0, 184.0, 16 * KT),
    # oun_uwyo.html line " 943.0 542 6.4 -2.6 53 3.36 137 12 ..."
    ("soundings/sharppy/oun_uwyo.html", "uwyo-text", 542.0, 137.0, 12 * KT),
    # 14061619.OAX %RAW% line " 965.00, 350.00, 27.80, 23.80, 150.00, 23.00"
    ("soundings/sharppy/14061619.OAX", "sharppy", 350.0, 150.0, 23 * KT),
    # uwyo_OUN_2023-05-22_12Z.csv line "...971.0, 397, ... 145, 5.2"
    ("soundings/siphon_fixtures/uwyo_OUN_2023-05-22_12Z.csv", "uwyo-csv", 397.0, 145.0, 5.2),
    # IGRA2 data line "10   242  92500   712B  -12B  954     7    41    26" (WSPD tenths)
    ("soundings/siphon_fixtures/igra2_USM00070026-data_2010-06-01to02.txt", "igra2", 712.0,
     41.0, 2.6),
])
def test_soundings_read_levels_as_the_files_state(data_dir, path, fmt, alt_gpm, from_deg,
                                                  speed_ms) -> None:
    p = read_profile(data_dir / path)
    assert p.fmt == fmt
    z = float(geometric_from_geopotential(alt_gpm))
    i = int(np.argmin(np.abs(p.alt_msl_m - z)))
    assert p.alt_msl_m[i] == pytest.approx(z, abs=1e-6)
    e, n = _components(speed_ms, from_deg)
    assert p.wind_e_ms[i] == pytest.approx(e, abs=1e-9)
    assert p.wind_n_ms[i] == pytest.approx(n, abs=1e-9)
    assert np.all(np.diff(p.alt_msl_m) > 0)


def test_igra2_derived_uses_the_wind_components(data_dir) -> None:
    # line " 101816      37      37 ... UWND -63 ... VWND -31 ..." (tenths of m/s)
    p = read_profile(data_dir / "soundings/siphon_fixtures/igra2_USM00070026-drvd_2014-09-10.txt")
    i = int(np.argmin(np.abs(p.alt_msl_m - 37.0)))
    assert (p.wind_e_ms[i], p.wind_n_ms[i]) == pytest.approx((-6.3, -3.1))
    assert "derived" in p.name


def test_igra2_picks_a_sounding_by_index(data_dir) -> None:
    path = data_dir / "soundings/siphon_fixtures/igra2_USM00070026-data_2010-06-01to02.txt"
    a, b = read_profile(path, index=0), read_profile(path, index=1)
    assert a.name != b.name and "2010-06-01" in a.name
    with pytest.raises(ProfileError, match="holds 3 soundings"):
        read_profile(path, index=3)


def test_levels_without_wind_are_skipped(data_dir) -> None:
    # the 1000 hPa line "1000.0 36" lies below the station (345 m) and has no wind
    p = read_profile(data_dir / "soundings/metpy/20110522_OUN_12Z.txt")
    assert p.alt_min_m == pytest.approx(float(geometric_from_geopotential(345.0)))


def test_every_shipped_sounding_is_recognised(data_dir) -> None:
    for f in sorted((data_dir / "soundings").rglob("*")):
        if f.suffix in (".rst",) or f.name.startswith("LICENSE") or f.is_dir():
            continue
        p = read_profile(f)
        assert p.levels >= 20, f
        assert p.alt_max_m > 10000, f


def test_our_profile_csv_round_trips_with_sigma(tmp_path) -> None:
    rows = [ProfileRow(25.0 + 50 * i, 5.0 + 0.1 * i, -1.0, 0.0, 0.0, 0.1 + 0.01 * i, 10)
            for i in range(20)]
    path = tmp_path / "profile.csv"
    write_profile_csv(rows, path)
    p = read_profile(path, strict_order=True)
    assert p.fmt == "profile" and p.levels == 20
    assert p.wind_e_ms[3] == pytest.approx(5.3)
    assert p.sigma_ms is not None and p.sigma_ms[3] == pytest.approx(0.13)
    write_profile_csv(rows, tmp_path / "ft.csv", units="ft")
    q = read_profile(tmp_path / "ft.csv")
    np.testing.assert_allclose(q.alt_msl_m, p.alt_msl_m, atol=0.05)  # 0.1 ft printed


def _csv(tmp_path, lines: list[str]) -> str:
    path = tmp_path / "p.csv"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def test_out_of_order_profile_is_refused_in_strict_mode(tmp_path) -> None:
    path = _csv(tmp_path, ["alt_msl_m,wind_e_ms,wind_n_ms", "100,1,0", "300,1,0", "200,1,0"])
    with pytest.raises(ProfileError, match=r"p.csv:4: altitude 200.0 m is out of order"):
        read_profile(path, strict_order=True)
    assert read_profile(path).levels == 3            # as a prior it is just sorted
    down = _csv(tmp_path, ["alt_msl_m,wind_e_ms,wind_n_ms", "300,1,0", "200,2,0", "100,3,0"])
    p = read_profile(down, strict_order=True)        # a dropsonde runs top-down: fine
    assert list(p.wind_e_ms) == [3.0, 2.0, 1.0]


def test_repeated_altitude_and_empty_cell_are_named(tmp_path) -> None:
    rep = _csv(tmp_path, ["alt_msl_m,wind_e_ms,wind_n_ms", "100,1,0", "100,1,0"])
    with pytest.raises(ProfileError, match="repeats"):
        read_profile(rep, strict_order=True)
    hole = _csv(tmp_path, ["alt_msl_m,wind_e_ms,wind_n_ms", "100,1,0", "150,,0"])
    with pytest.raises(ProfileError, match=r":3: column 'wind_e_ms' is empty"):
        read_profile(hole)
    junk = _csv(tmp_path, ["alt_msl_m,wind_e_ms,wind_n_ms", "100,abc,0"])
    with pytest.raises(ProfileError, match="not a number"):
        read_profile(junk)


def test_unknown_text_and_binary_files_are_refused(tmp_path) -> None:
    t = tmp_path / "x.txt"
    t.write_text("hello world\n")
    with pytest.raises(ProfileError, match="not a wind profile"):
        read_profile(t)
    b = tmp_path / "x.bin"
    b.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(ProfileError, match="not a text file"):
        read_profile(b)
    with pytest.raises(FileNotFoundError):
        read_profile(tmp_path / "missing.csv")
    assert detect_format("") is None


def _profile(alt: list[float]) -> WindProfile:
    a = np.array(alt)
    return WindProfile(a, np.ones(a.size), np.zeros(a.size), source="p.csv")


def test_check_span_refuses_holes_and_short_profiles() -> None:
    p = _profile([100, 150, 200, 900, 950, 1000])
    with pytest.raises(ProfileError, match=r"hole: no wind between 200 and 900 m MSL \(700 m"):
        p.check_span(100, 1000)
    p.check_span(100, 1000, max_gap_m=800)
    q = _profile([100, 150, 200])
    with pytest.raises(ProfileError, match="tops out at 200 m MSL, 800 m below the release"):
        q.check_span(100, 1000)
    with pytest.raises(ProfileError, match="starts at 200 m MSL"):
        _profile([200, 250, 1000]).check_span(-100, 1000)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-500, 20000, allow_nan=False), min_size=1, max_size=40, unique=True))
def test_profile_interpolation_holds_the_ends(alts: list[float]) -> None:
    a = np.sort(np.array(alts))
    p = WindProfile(a, a * 0.001, -a * 0.002)
    e, n = p.components(np.array([a[0] - 100.0, a[-1] + 100.0]))
    assert e[0] == pytest.approx(a[0] * 0.001) and e[1] == pytest.approx(a[-1] * 0.001)
    assert n[1] == pytest.approx(-a[-1] * 0.002)
    assert np.all(p.sigma_at(a, 0.7) == 0.7)


def test_uncertain_levels_are_dropped() -> None:
    a = np.array([100.0, 150.0, 200.0, 250.0])
    p = WindProfile(a, np.array([1.0, 2.0, 3.0, 9.0]), np.zeros(4),
                    np.array([0.1, 0.1, 0.2, 1.5]), source="p.csv")
    q, dropped = p.drop_uncertain(1.0)
    assert dropped == [250.0] and q.levels == 3
    assert q.components(np.array([250.0]))[0][0] == 3.0     # the neighbour holds
    assert p.drop_uncertain(0.01) == (p, [])                # never everything
    nosig = WindProfile(a, np.ones(4), np.zeros(4))
    assert nosig.drop_uncertain(0.5) == (nosig, [])


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "profile.csv"
    path.write_text(text)
    return path


def test_csv_design_format(tmp_path: Path) -> None:
    # our wind profile CSV header (docs/design.md); extra columns ignored.
    path = _write(tmp_path, "# written by chutewind ground\n"
                  "alt_msl_m,wind_e_ms,wind_n_ms,wind_speed_ms,wind_from_deg,sigma_ms,samples\n"
                  "25,1.0,0.0,1.0,270.0,0.2,3\n75,3.0,-1.0,3.16,288.4,0.1,12\n")
    w = read_profile(path).field()
    assert w(np.array([50.0]))[0] == pytest.approx([2.0, -0.5])


def test_csv_speed_direction_and_units(tmp_path: Path) -> None:
    path = _write(tmp_path, "alt_msl_m,wind_speed_ms,wind_from_deg\n0,10,270\n1000,10,180\n")
    w = read_profile(path).field()
    assert w(np.array([0.0, 1000.0])) == pytest.approx(np.array([[10.0, 0.0], [0.0, 10.0]]),
                                                        abs=1e-12)
    path = _write(tmp_path, "alt_msl_ft,wind_speed_kt,wind_from_deg\n1000,20,90\n")
    w = read_profile(path).field()
    assert w.alt_msl_m[0] == pytest.approx(304.8)
    assert w(np.array([0.0]))[0] == pytest.approx([-20 * 0.514444, 0.0], rel=1e-5)


@pytest.mark.parametrize(("text", "message"), [
    ("", "empty wind profile"),
    ("height,u,v\n1,2,3\n", "no altitude column"),
    ("alt_msl_m,foo\n1,2\n", "need columns"),
    ("alt_msl_m,wind_e_ms,wind_n_ms\n", "header but no levels"),
    ("alt_msl_m,wind_e_ms,wind_n_ms\n0,1,0\n100,abc,0\n", ":3: column 'wind_e_ms': not a number"),
    ("alt_msl_m,wind_e_ms,wind_n_ms\n0,1,0\n100,2\n", ":3: column 'wind_n_ms' is empty"),
    ("alt_msl_m,wind_e_ms,wind_n_ms\n0,1,0\nnan,2,0\n", ":3: column 'alt_msl_m': not finite"),
    ("alt_msl_m,wind_speed_ms,wind_from_deg\n0,-1,0\n", ":2: column 'wind_speed_ms': negative"),
    ("alt_msl_m,wind_e_ms,wind_n_ms\n0,1,0\n0,2,0\n", "repeats"),
])
def test_csv_malformed(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(ProfileError, match=message):
        read_profile(_write(tmp_path, text), "profile", strict_order=True)


def test_csv_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        read_profile(tmp_path / "nope.csv")


IEM = "soundings/iem/raob_1999-05-04_00Z_56stations.json"


def test_iem_json_reads_a_station_as_the_file_states(data_dir: Path) -> None:
    # The file's KOUN levels: {"pres": 1000.0, "hght": 0.0, ... "drct": null, "sknt": null}
    # (below ground, no wind), {"pres": 959.0, "hght": 362.0, "tmpc": 22.3, ..., "drct": 160.0,
    # "sknt": 18.0} (the surface), {"pres": 925.0, "hght": 671.0, ..., "drct": 164.0,
    # "sknt": 38.0}; heights in geopotential metres.
    p = read_profile(data_dir / IEM, station="KOUN")
    assert (p.fmt, p.station) == ("iem-json", "KOUN")
    assert p.name == "IEM RAOB KOUN 1999-05-04T00:00:00Z"
    z362 = float(geometric_from_geopotential(362.0))
    assert p.alt_min_m == pytest.approx(z362)
    assert p.surface_msl_m == pytest.approx(z362)
    e, n = p.components(float(geometric_from_geopotential(671.0)))
    assert (float(e), float(n)) == pytest.approx(_components(38 * KT, 164.0), abs=1e-9)
    # the same sounding by its position in the file (KOUN is the 45th profile)
    q = read_profile(data_dir / IEM, index=44)
    assert q.station == "KOUN" and np.array_equal(q.wind_e_ms, p.wind_e_ms)


def test_iem_json_every_sounding(data_dir: Path) -> None:
    from physics.profiles import read_profiles

    ps = read_profiles(data_dir / IEM)
    assert len(ps) == 56                      # tests/data/SOURCES.md: 56 soundings
    assert len({p.station for p in ps}) == 56
    # SOURCES.md: every one has winds through 8 km
    assert all(p.alt_max_m > 8000.0 for p in ps)
    # the surface is never above the lowest wind (CYZS: surface 57 m, first wind at 1800 m)
    assert all(p.surface_msl_m is not None and p.surface_msl_m <= p.alt_min_m + 1e-9
               for p in ps)
    cyzs = next(p for p in ps if p.station == "CYZS")
    assert cyzs.surface_msl_m == pytest.approx(57.0, abs=0.01)
    assert cyzs.alt_min_m == pytest.approx(float(geometric_from_geopotential(1800.0)))


@pytest.mark.parametrize("text,message", [
    ('{"profiles": [', "not JSON"),
    ('{"profiles": {}}', "needs a 'profiles' list"),
    ('{"profiles": []}', "holds no soundings"),
    ('{"profiles": [{"station": "X", "profile": [{"hght": "high", "drct": 1, "sknt": 1}]}]}',
     "hght is not a number"),
    ('{"profiles": [{"station": "X", "profile": [{"hght": 1, "drct": 400, "sknt": 1}]}]}',
     "implausible wind"),
    ('{"profiles": [{"station": "X", "profile": [{"hght": 1, "drct": null, "sknt": 1}]}]}',
     "no level with both a height and a wind"),
])
def test_iem_json_malformed(tmp_path: Path, text: str, message: str) -> None:
    f = tmp_path / "iem.json"
    f.write_text(text)
    with pytest.raises(ProfileError, match=message):
        read_profile(f, "iem-json")


def test_iem_json_choice_errors(data_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(ProfileError, match="no sounding of station 'XXXX'"):
        read_profile(data_dir / IEM, station="XXXX")
    with pytest.raises(ProfileError, match="holds 56 soundings, asked for number 56"):
        read_profile(data_dir / IEM, index=56)
    with pytest.raises(ProfileError, match="a station can be chosen only"):
        read_profile(data_dir / "soundings/metpy/20110522_OUN_12Z.txt", station="OUN")


@pytest.mark.parametrize("fmt, text, message", [
    ("uwyo-text", '{"profiles": []}\n', "no 'PRES HGHT ...' header"),
    ("sharppy", "%TITLE%\n OAX\n%RAW%\n1,2,3\n%END%\n", "must name HGHT, WDIR, WSPD"),
    ("sharppy", "LEVEL, HGHT, TEMP, DWPT, WDIR, WSPD\n%RAW%\n1000, 100, x\n%END%\n",
     "not a row of numbers"),
    ("sharppy", "LEVEL, HGHT, TEMP, DWPT, WDIR, WSPD\n%RAW%\n1000, 100, 20\n%END%\n",
     "3 values, 6 expected"),
    ("igra2", "#USM00070026 2010 06 01 00 2300    3 ncdc-gts ncdc-gts  712867 -1567883\n"
              "#USM00070026 2010 06 01 12 2300    3 ncdc-gts ncdc-gts  712867 -1567883\n",
     "header says 3 levels, found 0"),
])
def test_malformed_soundings_are_profile_errors(tmp_path: Path, fmt: str, text: str,
                                                message: str) -> None:
    # these raised TypeError (a keyword the error family does not take): an internal error
    f = tmp_path / "s.txt"
    f.write_text(text)
    with pytest.raises(ProfileError, match=message):
        read_profile(f, fmt)


def test_a_sounding_index_needs_a_file_of_several(data_dir: Path) -> None:
    # the index was ignored: a single-sounding file read as if the choice had been made
    with pytest.raises(ProfileError, match="a sounding can be chosen by index only"):
        read_profile(data_dir / "soundings/sharppy/14072800.BNA", index=2)
    with pytest.raises(ProfileError, match="by station or by index, not both"):
        read_profile(data_dir / IEM, station="KOUN", index=3)
    assert read_profile(data_dir / IEM, station="KOUN", index=0).station == "KOUN"
