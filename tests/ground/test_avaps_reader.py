"""AVAPS D-file reader and ASPEN QC CSV reader, on the three real HALO dropsondes."""

from __future__ import annotations

import calendar
import math

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground.errors import GroundError
from ground.sources.avaps import (
    AvapsDecoder,
    decode_lines,
    looks_like_dfile,
    read_aspen_qc_csv,
    read_dfile,
    sonde_from_aspen,
)
from protocol.epoch import FIX_MODE_2D, FIX_MODE_3D, FIX_MODE_UNKNOWN

DROPS = {  # D-file: (QC CSV, sonde id and launch time from the file's STA/LAU lines)
    "D20240811_173334.4": ("D20240811_173334QC.csv", "234150007", (17, 33, 34.50)),
    "D20240811_173838.6": ("D20240811_173838QC.csv", "234140294", (17, 38, 37.76)),
    "D20240811_174332.7": ("D20240811_174332QC.csv", "233530220", (17, 43, 32.00)),
}


def _lines_counted(counters):
    """Lines counted by reason (``out_of_range_<field>`` counts fields, not lines)."""
    return sum(v for k, v in counters.items() if not k.startswith("out_of_range_"))


def _utc(h, m, s):
    return calendar.timegm((2024, 8, 11, h, m, 0)) + s


def _independent_counts(text: str):
    """Data lines with a position or a wind vector, counted straight from the text
    (sentinels as in the header: lat 99.000000, lon 999.000000, wind dir/speed 999.00)."""
    n = 0
    for line in text.splitlines():
        f = line.split()
        if len(f) == 20 and f[0].startswith("AVAPS-D") and f[1] != "A00" \
                and ((f[12] != "99.000000" and f[11] != "999.000000")
                     or (f[9] != "999.00" and f[8] != "999.00")):
            n += 1
    return n


@pytest.mark.parametrize("name", sorted(DROPS))
def test_reads_every_data_line(data_dir, name):
    path = data_dir / "dropsonde" / name
    snd = read_dfile(path)
    text = path.read_text(encoding="latin-1")
    assert snd.counters["data"] == len(snd.epochs) == _independent_counts(text)
    assert snd.counters["aircraft_obs"] == 1          # the single A00 line
    assert snd.counters.get("bad_field_count", 0) == 0
    assert snd.sonde_id == DROPS[name][1]
    assert snd.launch_time_utc_s == pytest.approx(_utc(*DROPS[name][2]))
    # every line of the file is accounted for under exactly one reason
    assert _lines_counted(snd.counters) == len(text.splitlines())


def test_first_descent_record_decoded_field_by_field(data_dir):
    snd = read_dfile(data_dir / "dropsonde" / "D20240811_173334.4")
    e = snd.descent[0]
    # the line: AVAPS-D04 S00 234150007 240811 173334.50  147.83 -37.58  12.57 200.07 213.47
    #           -13.20  -24.642752  11.038282 99999.00   9  12.57 999.00   9  3.51 14499.51
    assert e.time_utc_s == pytest.approx(_utc(17, 33, 34.50))
    assert e.tod_s == pytest.approx(17 * 3600 + 33 * 60 + 34.5)
    assert (e.lat_deg, e.lon_deg, e.alt_msl_m) == (11.038282, -24.642752, 14499.51)
    assert e.speed_ms == 213.47
    assert e.course_deg == pytest.approx(20.07)      # wind from 200.07 -> moving toward 20.07
    assert (e.climb_ms, e.sats, e.vel_acc_ms) == (-13.20, 9, 3.51)
    assert e.fix_mode == FIX_MODE_3D and e.sentences == ("S00",) and e.source == "234150007"
    # the 4 Hz line between two 2 Hz position lines carries the velocity only
    v = snd.descent[1]
    assert v.sentences == ("S10",) and v.fix_mode == FIX_MODE_UNKNOWN
    assert v.lat_deg is None and v.alt_msl_m is None and v.speed_ms == 208.66


def test_missing_values_are_none_never_sentinels():
    dec = AvapsDecoder()
    # position without GPS altitude (99999.00) and without wind (999.00)
    e = dec.feed_line("AVAPS-D04 S00 234150007 240811 173600.00  200.00 -40.00  50.00 999.00 "
                      "999.00  99.00  -24.600000  11.030000 99999.00   0  50.00 999.00   0 "
                      "99.00 99999.00")
    assert e.fix_mode == FIX_MODE_2D and e.alt_msl_m is None
    assert e.speed_ms is None and e.course_deg is None and e.climb_ms is None
    assert e.vel_acc_ms is None
    # all missing: no epoch, counted
    assert dec.feed_line("AVAPS-D04 P11 234150007 240811 172824.50 9999.00  99.00 999.00 "
                         "999.00 999.00  99.00  999.000000  99.000000 99999.00   0 999.00 "
                         "999.00   0 99.00 99999.00") is None
    assert dec.counters["no_sonde_data"] == 1


def test_foreign_sonde_on_the_channel_is_kept_apart(data_dir):
    # D20240811_173838.6 also holds 8849 lines of sonde 234140488 (still in the aircraft,
    # cabin pressure ~843 hPa) heard on the same channel after 234140294 was lost
    snd = read_dfile(data_dir / "dropsonde" / "D20240811_173838.6")
    by_source = {}
    for e in snd.epochs:
        by_source[e.source] = by_source.get(e.source, 0) + 1
    assert set(by_source) == {"234140294", "234140488"}
    assert all(e.source == "234140294" for e in snd.descent)
    assert len(snd.descent) == 355


def test_raw_wind_is_the_gps_velocity_not_a_corrected_wind(data_dir):
    # our reading of the format: the raw "wind" is the sonde's GPS ground velocity. Check it
    # against the GPS track: the track's 2 s central difference equals the velocity averaged
    # over the same 2 s, so the two must agree at zero lag (a response-corrected wind would
    # lead the track by tau = |vz|/g ~ 1-2 s)
    snd = read_dfile(data_dir / "dropsonde" / "D20240811_174332.7")
    d = [e for e in snd.descent if e.time_utc_s > snd.launch_time_utc_s + 30]
    p = np.array([(e.time_utc_s, e.lat_deg, e.lon_deg, e.alt_msl_m) for e in d
                  if e.lat_deg is not None and e.alt_msl_m is not None])
    v = np.array([(e.time_utc_s, e.vel_e_ms, e.vel_n_ms) for e in d if e.vel_e_ms is not None])
    v = v[np.hypot(v[:, 1], v[:, 2]) < 60]  # the odd glitch (a 123 m/s line) would dominate
    east, north, _ = pymap3d.geodetic2enu(p[:, 1], p[:, 2], p[:, 3], p[0, 1], p[0, 2], p[0, 3])
    tt = np.arange(p[0, 0] + 5, p[-1, 0] - 5, 0.25)

    def mean_over(tv, x, lo, hi):  # time average of x over [lo, hi] (trapezoid integral)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(tv))])
        return (np.interp(hi, tv, cum) - np.interp(lo, tv, cum)) / (hi - lo)

    track = [(np.interp(tt + 1, p[:, 0], c) - np.interp(tt - 1, p[:, 0], c)) / 2
             for c in (east, north)]

    def rms_at(lag):
        de = mean_over(v[:, 0], v[:, 1], tt + lag - 1, tt + lag + 1) - track[0]
        dn = mean_over(v[:, 0], v[:, 2], tt + lag - 1, tt + lag + 1) - track[1]
        return float(np.sqrt(np.mean(de * de + dn * dn)))

    lags = [-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0]
    best = min(lags, key=rms_at)
    assert abs(best) <= 0.5
    # measured: 0.143 m/s at 0 s, 0.313 at +1.5 s, 0.336 at -1.5 s
    assert rms_at(0.0) < 0.6 * rms_at(1.5)


def test_garbage_lines_are_counted_not_raised():
    snd = decode_lines([
        "", "hello world", "AVAPS-D04 S00 short line",
        "AVAPS-D04 S00 234150007 24x811 173600.00 " + "1.0 " * 15,            # bad date
        "AVAPS-D04 S00 234150007 240811 173600.00 " + "abc " * 15,            # bad numbers
        "AVAPS-D04 Q00 234150007 240811 173600.00 " + "1.0 " * 15,            # bad code
        "AVAPS-D04 S00 234150007 240811 173600.00  200.00 -40.00  50.00 90.00 5.00 -10.00 "
        "-24.600000  95.000000 99999.00   9  50.00 999.00   9  0.20 500.00",  # lat 95
        "AVAPS-T04 LAU 234150007 240811 173334.50",
    ])
    c = snd.counters
    assert (c["blank"], c["not_avaps"], c["bad_field_count"], c["bad_time"],
            c["bad_number"]) == (1, 2, 1, 1, 1)
    assert c["out_of_range_lat"] == 1
    assert len(snd.epochs) == 1 and snd.epochs[0].lat_deg is None  # velocity kept, lat dropped
    assert snd.launch_time_utc_s == pytest.approx(_utc(17, 33, 34.5))


@settings(max_examples=150, deadline=None)
@given(st.lists(st.text(alphabet=st.characters(codec="latin-1"), max_size=200), max_size=20))
def test_decoder_never_raises_on_random_text(lines):
    snd = decode_lines(lines)
    assert _lines_counted(snd.counters) == len(lines)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 190), st.characters(codec="latin-1"))
def test_decoder_never_raises_on_mutated_real_lines(pos, ch):
    real = ("AVAPS-D04 S00 234150007 240811 173334.50  147.83 -37.58  12.57 200.07 213.47 "
            "-13.20  -24.642752  11.038282 99999.00   9  12.57 999.00   9  3.51 14499.51")
    line = real[:pos] + ch + real[pos + 1:]
    dec = AvapsDecoder()
    e = dec.feed_line(line)
    assert _lines_counted(dec.counters) == 1
    if e is not None:
        for x in (e.lat_deg, e.lon_deg, e.alt_msl_m, e.speed_ms, e.course_deg):
            assert x is None or math.isfinite(x)


def test_detection(data_dir):
    assert looks_like_dfile((data_dir / "dropsonde" / "D20240811_173334.4").read_bytes()[:2000])
    assert not looks_like_dfile((data_dir / "gpsd" / "holux-gm-210.log").read_bytes()[:2000])
    assert not looks_like_dfile((data_dir / "dropsonde" / "A20240811_173334.4").read_bytes())


def test_unreadable_dfile_raises_ground_error(tmp_path):
    with pytest.raises(GroundError, match="cannot read"):
        read_dfile(tmp_path / "nope")


@pytest.mark.parametrize("name", sorted(DROPS))
def test_aspen_qc_reader(data_dir, name):
    qc_name = DROPS[name][0]
    path = data_dir / "dropsonde" / qc_name
    q = read_aspen_qc_csv(path)
    rows = [ln for ln in path.read_text().splitlines()[3:] if ln.strip()]
    assert len(q.time_s) == len(rows)
    assert np.all(np.diff(q.time_s) >= 0)
    # header line 2 of every file: ChuteArea=900 DragCoef=0.61 DropSondeMass=320 (RSS421)
    assert q.params["ChuteArea"] == "900" and q.params["DropSondeMass"] == "320"
    assert q.params["SondeModel"] == "RSS421" and q.params["WindDynCor"] == "1"
    # the column title gives the launch time truncated to whole seconds (LAU line: .50/.76)
    h, m, s = DROPS[name][2]
    assert q.time_origin_utc_s == pytest.approx(_utc(h, m, math.floor(s)))
    t, alt, u, v = q.wind_samples()
    n_wind = sum(1 for ln in rows if ln.split(",")[10] != "")
    assert len(t) == n_wind > 200
    assert np.all(np.isfinite(alt)) and alt.min() > -50 and alt.max() < 15000


def test_aspen_time_axis_counts_from_the_launch(data_dir):
    # QC row t=0.49 s has gpsalt 14467.0 m: the raw S00 line of 17:38:38.25 = LAU + 0.49 s
    q = read_aspen_qc_csv(data_dir / "dropsonde" / "D20240811_173838QC.csv")
    i = int(np.argmin(abs(q.time_s - 0.49)))
    assert q.gpsalt_m[i] == pytest.approx(14467.0)
    snd = read_dfile(data_dir / "dropsonde" / "D20240811_173838.6")
    e = next(e for e in snd.descent if e.alt_msl_m is not None)
    assert e.time_utc_s - snd.launch_time_utc_s == pytest.approx(0.49)
    assert e.alt_msl_m == pytest.approx(14467.01)


def test_bad_qc_csv(tmp_path):
    p = tmp_path / "q.csv"
    p.write_text("# x\n# ChuteArea=900\na,b,c\n")
    with pytest.raises(GroundError, match="unexpected columns"):
        read_aspen_qc_csv(p)
    with pytest.raises(GroundError, match="lacks ChuteArea"):
        sonde_from_aspen({"DragCoef": "0.6", "DropSondeMass": "300"})


def test_gzipped_qc_csv_reads_as_the_plain_one(data_dir, tmp_path):
    import gzip

    plain = data_dir / "dropsonde" / "D20240811_173838QC.csv"
    gz = tmp_path / "q.csv.gz"
    gz.write_bytes(gzip.compress(plain.read_bytes()))
    a, b = read_aspen_qc_csv(plain), read_aspen_qc_csv(gz)
    assert a.params == b.params and a.time_origin_utc_s == b.time_origin_utc_s
    np.testing.assert_array_equal(a.time_s, b.time_s)
    np.testing.assert_array_equal(a.u_ms, b.u_ms)
    gz.write_bytes(gzip.compress(plain.read_bytes())[:500])   # cut short
    with pytest.raises(GroundError, match="cannot read ASPEN QC CSV"):
        read_aspen_qc_csv(gz)


def test_validation_drops_pair_with_their_qc_profiles(data_dir):
    # tests/data/dropsonde_pydropsonde: each QC export is the matching D-file's (its sonde id
    # and launch), and the 2024-08-31 small sonde keeps the parachute its QC file records
    # (400 cm^2, 158 g: ASPEN's ChuteArea / DropSondeMass attributes)
    d = data_dir / "dropsonde_pydropsonde"
    raws = sorted(d.glob("D*.[0-9].gz"))
    assert len(raws) == 12
    for raw in raws:
        stem = raw.name.split(".")[0]
        q = read_aspen_qc_csv(d / f"{stem}QC.csv.gz")
        snd = read_dfile(raw)
        assert q.time_origin_utc_s == pytest.approx(math.floor(snd.launch_time_utc_s), abs=1.0)
        assert len(q.wind_samples()[0]) > 500
    q = read_aspen_qc_csv(d / "D20240831_130923QC.csv.gz")
    assert (q.params["ChuteArea"], q.params["DropSondeMass"]) == ("400", "158")


def test_a_damaged_sonde_id_is_a_damaged_line_not_another_sonde(data_dir):
    # each damaged id made a sonde of its own: 69 phantom sondes (and as many warnings) from
    # a D-file with one byte in 500 damaged
    line = ("AVAPS-D04 S00 234150007 240811 173334.50  147.83 -37.58  12.57 200.07 213.47 "
            "-13.20  -24.642752  11.038282 99999.00   9  12.57 999.00   9  3.51 14499.51")
    damaged = [line.replace("234150007", bad) for bad in
               ("2341\xc00007", "23415=007", "2341500", "23415A007", "2341500070")]
    snd = decode_lines(["AVAPS-T04 STA 234150007 240811 172949.96", line, *damaged, line])
    assert snd.counters["bad_sonde_id"] == 5 and snd.counters["data"] == 2
    assert {e.source for e in snd.epochs} == {"234150007"}
    # a second sonde heard on the channel (same kind of id) is still a sonde of its own
    two = read_dfile(data_dir / "dropsonde" / "D20240811_173838.6")
    assert two.counters.get("bad_sonde_id", 0) == 0
    assert {e.source for e in two.epochs} == {"234140294", "234140488"}
