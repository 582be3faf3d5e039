"""The readers of the real drops' other formats: gzipped AVAPS D-files (RSS903, 2008), NCAR EOL
sounding files (ASPEN 2.8 QC) and ASPEN QC netCDF files (EUREC4A).

Reference values are read off the files themselves (``zcat FILE | sed -n ...`` for the text
formats; ``scipy.io.netcdf_file`` for the netCDF one, as tests/data/SOURCES.md says it reads
them), and where they say a value is missing (-999) the reader must say NaN.
"""

from __future__ import annotations

import gzip
import math

import numpy as np
import pytest

from ground.errors import GroundError
from ground.sources.aspen_nc import read_aspen_netcdf
from ground.sources.avaps import read_dfile, sonde_from_aspen
from ground.sources.eol import read_eol
from ground.sources.files import avaps_items, detect_source_file

RSS = "dropsonde_rss903_2008"


def test_gzipped_dfile_reads_as_the_plain_one(data_dir, tmp_path):
    gz = data_dir / RSS / "D20080815_172011_P.1.gz"
    snd = read_dfile(gz)
    plain = tmp_path / "D20080815_172011_P.1"
    plain.write_bytes(gzip.decompress(gz.read_bytes()))
    assert read_dfile(plain).epochs == snd.epochs
    # header: "AVAPS-T01 LAU 070819213 080815 172011.36"
    assert snd.sonde_id == "070819213"
    assert snd.launch_time_utc_s == pytest.approx(1218820811.36)
    # the first line with a position after launch:
    # "AVAPS-D01 S00 070819213 080815 172012.32 ... 30.35 -0.02 145.420243 14.856336 7740.76
    #  9 ... 9 3.49 7770.68": speed 30.35 m/s from 186.79 deg, GPS altitude 7770.68 m
    first = next(e for e in snd.descent if e.lat_deg is not None)
    assert (first.lat_deg, first.lon_deg, first.alt_msl_m) == (14.856336, 145.420243, 7770.68)
    assert first.speed_ms == 30.35 and first.course_deg == pytest.approx(6.79)


def test_a_cut_gzipped_dfile_gives_what_it_holds(data_dir, tmp_path):
    # a gzip stream cut short raised EOFError through the station (an internal error)
    gz = data_dir / RSS / "D20080815_172011_P.1.gz"
    cut = tmp_path / "cut.gz"
    cut.write_bytes(gz.read_bytes()[:gz.stat().st_size // 2])
    counters: dict[str, int] = {}
    lines = list(avaps_items(cut, counters))
    whole = gzip.decompress(gz.read_bytes()).splitlines(True)
    assert counters == {"truncated": 1} and 100 < len(lines) < len(whole)
    assert [raw for _, raw, _ in lines] == whole[:len(lines)]


def test_gzipped_dfile_is_a_station_source(data_dir):
    gz = data_dir / RSS / "D20080815_172011_P.1.gz"
    assert detect_source_file(gz) == "avaps"
    lines = list(avaps_items(gz))
    assert len(lines) == len(gzip.decompress(gz.read_bytes()).splitlines())
    assert lines[0][1].startswith(b"AVAPS-T01 STA") and lines[0][0] == pytest.approx(
        1218819250.16)  # 080815 165410.16 UTC


def test_eol_file(data_dir):
    q = read_eol(data_dir / RSS / "D20080815_172011_PQC.eol.gz")
    # "UTC Launch Time (y,m,d,h,m,s): 2008, 08, 15, 17:20:11"
    assert q.time_origin_utc_s == 1218820811.0
    assert q.params["Sonde Id/Sonde Type"].startswith("070819213/Vaisala RSS903")
    assert np.all(np.diff(q.time_s) >= 0)
    # row "  1.0   17 20 12.00 -999.00 ... -999.00  145.420243   14.856336   7770.68"
    i = int(np.flatnonzero(q.time_s == 1.0)[0])
    assert (q.lon_deg[i], q.lat_deg[i], q.gpsalt_m[i]) == (145.420243, 14.856336, 7770.68)
    assert math.isnan(q.u_ms[i]) and math.isnan(q.dz_ms[i])
    # row "572.5 17 29 43.50 1005.88 ... -4.68 -6.07 7.67 37.62 -11.40 29.02 145.390012
    #  14.825183 87.37"
    j = int(np.flatnonzero(q.time_s == 572.5)[0])
    assert (q.u_ms[j], q.v_ms[j], q.dz_ms[j], q.gpsalt_m[j]) == (-4.68, -6.07, -11.40, 87.37)
    t, alt, u, v = q.wind_samples()
    assert len(t) == 291 and np.all(np.isfinite(u)) and alt.max() < 7800.0


def test_eol_file_errors(tmp_path):
    bad = tmp_path / "bad.eol"
    bad.write_text("not a sounding\n")
    with pytest.raises(GroundError, match="not an EOL sounding file"):
        read_eol(bad)
    with pytest.raises(GroundError, match="cannot read"):
        read_eol(tmp_path / "missing.eol")


def test_aspen_netcdf(data_dir):
    from scipy.io import netcdf_file

    path = data_dir / "dropsonde_qc_eurec4a" / "D20200122_152800QC.nc"
    q = read_aspen_netcdf(path)
    with netcdf_file(path, "r", mmap=False) as f:
        raw_lat = np.array(f.variables["lat"].data, dtype=float)
        raw_u = np.array(f.variables["u_wind"].data, dtype=float)
    # "seconds since 2020-01-22 15:28:00 UTC"; the file holds time in reverse order
    assert q.time_origin_utc_s == 1579706880.0
    assert np.all(np.diff(q.time_s) >= 0)
    assert np.isfinite(q.lat_deg).sum() == (raw_lat != -999.0).sum() == 1400
    assert np.isfinite(q.u_ms).sum() == (raw_u != -999.0).sum()
    assert sonde_from_aspen(q.params).mass_kg == 0.32     # DropSondeMass = 320 g
    track = q.track_epochs()
    assert len(track) == 1398                             # rows with lat, lon and gpsalt
    assert track[0].time_utc_s == pytest.approx(1579706880.0 + 1.0, abs=0.01)
    assert track[0].alt_msl_m == pytest.approx(10358, abs=1)


def test_aspen_netcdf_errors(tmp_path, data_dir):
    bad = tmp_path / "bad.nc"
    bad.write_bytes(b"CDF\x01 not really")
    with pytest.raises(GroundError, match="cannot read ASPEN netCDF"):
        read_aspen_netcdf(bad)
    with pytest.raises(GroundError, match="cannot read ASPEN netCDF"):
        read_aspen_netcdf(data_dir / RSS / "D20080815_172011_PQC.eol.gz")
