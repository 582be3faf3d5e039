"""Products: fixes CSV, profile CSV(s), summary JSON (docs/design.md formats)."""

from __future__ import annotations

import csv
import json
import math
import os
import stat
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ground.errors import GroundError
from ground.products import (
    FIXES_HEADER,
    FixesCsvWriter,
    build_summary,
    fix_row,
    iso_utc,
    json_text,
    per_sonde_path,
    write_profiles,
)
from ground.station import Station
from ground.synthetic import FlightPlan, fly, mavlink_chunks, merge, nmea_chunks
from ground.wind.profile import PROFILE_HEADER
from physics.wind import ConstantWind
from protocol.epoch import Epoch


@pytest.fixture(scope="module")
def two_sondes() -> Station:
    fls = [fly(FlightPlan(release_alt_msl_m=700.0, pre_release_s=10.0, on_ground_s=12.0,
                          t_release_utc_s=1.75e9 + 20 * k), ConstantWind(4.0, 1.0),
               rng=np.random.default_rng(k)) for k in range(2)]
    st = Station(ground_msl_m=0.0)
    for c in merge(mavlink_chunks(fls[0], 7, peer="m"), nmea_chunks(fls[1], peer="n:1")):
        st.feed(c)
    st.finish()
    return st


def test_iso_utc() -> None:
    # 2024-08-11T17:33:34.5Z is the LAU time of tests/data/dropsonde/D20240811_173334.4
    assert iso_utc(1723397614.5) == "2024-08-11T17:33:34.500Z"
    assert iso_utc(1723397614.9996) == "2024-08-11T17:33:35.000Z"   # rounds into the next s
    assert iso_utc(0.0) == "1970-01-01T00:00:00.000Z"
    assert iso_utc(None) is None and iso_utc(float("nan")) is None


def test_fix_rows_empty_never_zero() -> None:
    full = Epoch(time_utc_s=1723397614.5, fix_mode=3, fix_quality=1, lat_deg=11.0382820,
                 lon_deg=-24.6427520, alt_msl_m=14499.51, speed_ms=213.47,
                 course_deg=20.07, sats=9, hdop=0.8)
    assert fix_row("234150007", full) == [
        "2024-08-11T17:33:34.500Z", "234150007", "11.0382820", "-24.6427520", "14499.51",
        "213.470", "20.07", "1", "9", "0.80"]
    two_d = Epoch(tod_s=100.0, fix_mode=2, lat_deg=1.0, lon_deg=2.0)
    assert fix_row("x", two_d) == ["", "x", "1.0000000", "2.0000000", "", "", "", "", "", ""]


def test_fixes_csv_file(tmp_path: Path) -> None:
    p = tmp_path / "fixes.csv"
    with FixesCsvWriter(p) as w:
        w.write("a,b", Epoch(time_utc_s=1.0, fix_mode=3, lat_deg=1.0, lon_deg=2.0,
                             alt_msl_m=3.0), rx_time_s=0.0)
    rows = list(csv.reader(p.open()))
    assert tuple(rows[0]) == FIXES_HEADER
    assert rows[1][1] == "a,b"     # a sonde name with a comma is quoted, not split
    assert len(rows) == 2
    with pytest.raises(GroundError):
        FixesCsvWriter(tmp_path / "no" / "such" / "dir.csv")


def test_profiles_primary_and_per_sonde(tmp_path: Path, two_sondes: Station) -> None:
    written = write_profiles(two_sondes, tmp_path / "profile.csv")
    names = sorted(p.name for p in written)
    assert names == ["profile.7.csv", "profile.csv", "profile.n_1.csv"]
    assert (tmp_path / "profile.csv").read_text() == (tmp_path / "profile.7.csv").read_text()
    rows = list(csv.reader((tmp_path / "profile.n_1.csv").open()))
    assert tuple(rows[0]) == PROFILE_HEADER and len(rows) > 10
    ft = write_profiles(two_sondes, tmp_path / "ft.csv", units="ft")
    assert ft[0].read_text().startswith("alt_msl_ft,")
    # no files left behind by the atomic replace
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert per_sonde_path("out/p.csv", "127.0.0.1:5000") == Path("out/p.127.0.0.1_5000.csv")


def test_profile_header_only_without_sondes(tmp_path: Path) -> None:
    st = Station()
    st.finish()
    (p,) = write_profiles(st, tmp_path / "profile.csv")
    assert p.read_text() == ",".join(PROFILE_HEADER) + "\n"


def test_summary_design_keys(two_sondes: Station) -> None:
    doc = json.loads(json_text(build_summary(two_sondes, {"units": "m"})))
    assert [s["id"] for s in doc["sondes"]] == ["7", "n:1"]
    for s in doc["sondes"]:
        # docs/design.md: {"id", "fixes", "rejected_frames", "landed": {...} or null,
        # "predicted_impacts": [...]}
        assert {"id", "fixes", "rejected_frames", "landed", "predicted_impacts"} <= set(s)
        assert s["predicted_impacts"] == []
        assert {"time_utc", "lat_deg", "lon_deg", "alt_msl_m"} <= set(s["landed"])
        assert s["landed"]["time_utc"].endswith("Z")
        assert s["release"]["detected_by"] == "data"
        assert s["fixes"] > 50 and s["rejected_frames"] == 0
        assert set(s["track"]) >= {"rejected_by_reason", "gaps", "fix_losses", "no_fix"}
        assert s["wind"]["smoothed"] is True and s["wind"]["profile_bins"] > 5
    assert doc["settings"]["units"] == "m" and doc["settings"]["bin_m"] == 50.0
    assert doc["link"]["peers"]["m"]["chunks"] > 0
    assert doc["decoders"]["m"]["kind"] == "mavlink"
    assert doc["decoders"]["n:1"]["kind"] == "nmea"
    assert doc["warnings"] == []
    assert doc["primary_sonde"] == "7"


def test_json_refuses_nan() -> None:
    with pytest.raises(GroundError):
        json_text({"x": float("nan")})


@given(st.floats(min_value=-6e10, max_value=2.6e11) | st.sampled_from(
    [0.0, 0.0004, 0.0005, -0.0005, 253402300799.9994, 253402300799.9996, 951782400.0]))
def test_iso_utc_is_the_text_of_datetime_strftime(t_s: float) -> None:
    """The reference: Python's own ``datetime.strftime`` of the millisecond-rounded time
    (both sides of the fast path's range, year 1970 and 10000, and a leap day)."""
    ms = round(t_s * 1000.0)
    try:
        ref = datetime.fromtimestamp(ms // 1000, tz=UTC).strftime("%Y-%m-%dT%H:%M:%S") + \
            f".{ms % 1000:03d}Z"
    except (OverflowError, ValueError, OSError):
        with pytest.raises((OverflowError, ValueError, OSError)):
            iso_utc(t_s)
        return
    assert iso_utc(t_s) == ref
    assert iso_utc(math.nan) is None and iso_utc(None) is None


def test_atomic_write_refuses_a_pipe_and_writes_through_a_link(tmp_path) -> None:
    # a product renamed over a device or a pipe would replace the node itself (as root:
    # /dev/full became a file of JSON once); a symbolic link keeps pointing at the product
    from ground.products import atomic_write_text

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(GroundError, match="not a regular file"):
        atomic_write_text(fifo, "{}")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    atomic_write_text(link, "new")
    assert link.is_symlink() and target.read_text() == "new"
