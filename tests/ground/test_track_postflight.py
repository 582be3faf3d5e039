"""Never lose the winds of a descent: the release found when the whole track is re-examined
post-flight, the sustained-descent release, and the descent seen only from the middle."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pymap3d
import pytest

from ground.products import build_summary
from ground.sonde import DEFAULT_SONDE
from ground.sources.avaps import read_dfile, sonde_from_aspen
from ground.sources.gps_nmea import gps_epochs, nmea_chunks
from ground.station import Station
from ground.track import Track, TrackConfig, find_descent
from ground.wind.batch import exit_before
from ground.wind.evaluate import synthetic_epochs
from ground.wind.realdrops import drop_cases, reference_bins, score_rows
from physics.atmosphere import standard_table
from physics.trajectory import DescentBody, Release, simulate
from physics.wind import ConstantWind
from protocol.epoch import FIX_MODE_3D, Epoch

CFG = TrackConfig()


def test_find_descent_from_level_flight():
    t = np.arange(0.0, 300.0, 1.0)
    z = np.where(t < 40.0, 3000.0, 3000.0 - 9.0 * (t - 40.0))
    span = find_descent(t, z, None, CFG)
    assert span is not None and span.level_before
    assert span.start_t_s == pytest.approx(40.0, abs=2.0)
    assert span.end_t_s == 299.0


def test_find_descent_through_altitude_glitches_and_after_a_gap():
    t = np.concatenate([np.arange(0.0, 20.0), np.arange(200.0, 500.0, 0.5)])
    z = np.where(t < 100.0, 5000.0, 5000.0 - 15.0 * (t - 190.0))
    z[25:35] += np.array([0, 60, 130, 90, 20, 110, 70, 0, 40, 0])   # the first seconds jump
    span = find_descent(t, z, None, CFG)
    # the fall came out of a gap (pre-launch check, then silence): it began unseen
    assert span is not None and not span.level_before
    assert span.start_t_s == pytest.approx(200.0, abs=1.0)


def test_too_short_a_fall_is_no_flight():
    t = np.arange(0.0, 40.0)
    z = 2000.0 - 3.0 * t
    assert find_descent(t, z, None, CFG) is None


def _ep(t: float, alt: float, speed: float = 12.0) -> Epoch:
    return Epoch(time_utc_s=1.75e9 + t, fix_mode=FIX_MODE_3D, lat_deg=45.0, lon_deg=5.0,
                 alt_msl_m=alt, speed_ms=speed, course_deg=90.0)


def test_a_slowly_built_up_fall_that_goes_on_is_a_release():
    # vz ramps from 0 to -12 m/s over 20 s (slower than the onset rule's 6 s) and goes on at
    # the sonde's terminal rate, drifting at 12 m/s: not an aircraft's let-down
    tr = Track("s", terminal_descent_ms=lambda z: 12.0)
    alt, vz = 3000.0, 0.0
    for i in range(120):
        vz = -min(12.0, 0.6 * max(0, i - 10))
        alt += vz
        tr.add(_ep(float(i), alt))
    assert tr.release is not None and tr.release.detected_by == "sustained_descent"


@pytest.fixture(scope="module")
def halo_174332(data_dir):
    (case,) = drop_cases(data_dir, ["D20240811_174332.7"])
    return case


def test_a_fall_after_a_slow_let_down_loses_no_winds(halo_174332):
    # The real HALO drop as a plain GPS sonde sends it (GGA + RMC, here 1 Hz), released from
    # an aircraft letting down slowly (vz 0 to -12 m/s over 20 s, flying east at 200 m/s):
    # the fall follows a descent that built up too slowly to be a release, which the live
    # onset rule then never reconsidered (no wind profile at all)
    snd = read_dfile(halo_174332.dfile)
    fall = gps_epochs(snd.descent, 1.0)
    t0, z0 = fall[0].time_utc_s, fall[0].alt_msl_m
    dt = np.arange(-40.0, 0.0, 1.0)
    vz = -12.0 * np.clip((dt + 20.0) / 20.0, 0.0, 1.0)
    z = z0 - np.cumsum(vz[::-1])[::-1]                 # reaches z0 at the release
    lat, lon, _ = pymap3d.enu2geodetic(200.0 * dt, 0.0 * dt, 0.0, fall[0].lat_deg,
                                       fall[0].lon_deg, z0)
    aircraft = [dataclasses.replace(fall[0], time_utc_s=t0 + float(d), lat_deg=float(a),
                                    lon_deg=float(b), alt_msl_m=float(h), speed_ms=200.0,
                                    course_deg=90.0)
                for d, a, b, h in zip(dt, lat, lon, z, strict=True)]
    st = Station(halo_174332.sonde, ground_msl_m=0.0)
    for c in nmea_chunks(aircraft + fall):
        st.feed(c)
    st.finish()
    (s,) = st.sondes.values()
    assert s.track.release is not None
    assert s.track.release.detected_by in ("sustained_descent", "post_flight")
    assert s.track.release.time_utc_s == pytest.approx(t0, abs=5.0)
    rows = st.profile(s.id)
    ref3, kind = reference_bins(halo_174332.reference, 50.0)
    top = float(np.nanmax(halo_174332.reference.gpsalt_m))
    ref = {b: x for b, x in ref3.items() if 100.0 <= (b + 0.5) * 50.0 <= top - 300.0}
    n, rms, within, zmax, _ = score_rows(rows, ref, 0.15, 50.0)
    assert n > 250 and rms <= 0.40                       # measured 0.11
    sj = build_summary(st)["sondes"][0]
    assert sj["release"]["detected_by"] == s.track.release.detected_by
    # the summary carries the station's post-flight drag (to its 4 decimals). A real drop
    # shows no release transient the drag law follows (ground.wind.postflight), so it is the
    # sonde file's: ASPEN's DragCoef 0.61 (the QC header, tests/ground/data/dropsonde), known
    # to a factor of two (1-sigma ln 2 x 0.61 = 0.4228)
    est = sj["estimated"]
    assert est["cd_horizontal"] == pytest.approx(s.drag.cd_horizontal, abs=5e-5)
    assert est["cd_horizontal_sigma"] == pytest.approx(s.drag.cd_horizontal_sigma, abs=5e-5)
    assert est["drag_from"] == ("release_transient" if s.drag.observed else "sonde_file")
    assert est["drag_from"] == "sonde_file" and est["cd_horizontal"] == 0.61
    assert est["cd_horizontal_sigma"] == pytest.approx(math.log(2) * 0.61, abs=1e-4)


def test_a_release_only_the_whole_track_shows_is_found_post_flight():
    # a fall drifting at 45 m/s (a jet stream: faster than the live sustained rule trusts)
    # after a slowly built-up descent: only the post-flight re-examination finds it
    tr = Track("s", terminal_descent_ms=lambda z: 12.0)
    log = []
    alt = 3000.0
    for i in range(200):
        vz = -min(12.0, 0.5 * max(0, i - 10))
        alt += vz
        e = _ep(float(i), alt, speed=45.0)
        d = tr.add(e)
        log.append((d.t_s, e))
    assert tr.release is None
    found = tr.reexamine(log)
    assert found is not None and found.detected_by == "post_flight"
    assert found.t_s == pytest.approx(1.75e9 + 19.0, abs=4.0)  # vz crosses -0.4 x 12 m/s
    tr.adopt_release(found, log)
    assert tr.release is found and tr.state == "descent"


def test_a_descent_seen_only_from_the_middle_is_flagged_and_profiled():
    s = DEFAULT_SONDE
    body = DescentBody(s.mass_kg, s.cd_vertical, s.reference_area_m2, s.cd_horizontal,
                       s.horizontal_area_m2)
    tr = simulate(body, Release(alt_msl_m=1500.0, heading_deg=0.0, airspeed_kias=130.0),
                  ConstantWind(8.0, -3.0), ground_msl_m=0.0, dt_s=0.1)
    ep = synthetic_epochs(tr.t_s[::10], tr.pos_m[::10, 0], tr.vel_ms[::10, 0],
                          (35.0, -117.0, 0.0), np.random.default_rng(3))
    st = Station(s, ground_msl_m=0.0)
    for c in nmea_chunks(ep[60:]):            # the station started a minute late
        st.feed(c)
    st.finish()
    (sid,) = st.sondes
    sd = st.sondes[sid]
    assert sd.track.release.detected_by == "descending_at_first_fix"
    assert sd.descent["partial"] and sd.descent["seen_from_alt_msl_m"] < 1200.0
    rows = st.profile(sid)
    assert rows and max(r.alt_msl_m for r in rows) < 1250.0
    doc = build_summary(st)
    assert doc["sondes"][0]["descent"]["partial"] is True
    assert any("seen only from" in w for w in doc["warnings"])
    assert doc["sondes"][0]["estimated"]["drag_from"] == "sonde_file"
    # the same flight seen from its release: not partial, its drag measured
    st2 = Station(s, ground_msl_m=0.0)
    for c in nmea_chunks(ep):
        st2.feed(c)
    st2.finish()
    (sd2,) = st2.sondes.values()
    assert not sd2.descent["partial"] and sd2.drag.observed
    assert sd2.drag.cd_horizontal == pytest.approx(s.cd_horizontal, abs=0.03)


def test_aspen_header_sonde_is_consistent_with_the_terminal_rate(halo_174332):
    # the sustained-descent rule compares the fall with the sonde file's terminal rate: the
    # HALO sonde's (ASPEN header) at 10 km is the 16-17 m/s the drop shows there
    sonde = sonde_from_aspen(halo_174332.reference.params)
    rate = sonde.descent_rate_ms(float(standard_table().density_kgm3(10000.0)))
    assert 14.0 < rate < 20.0


def _vel_log(t: np.ndarray, ve: np.ndarray, vn: np.ndarray) -> list:
    return [(float(ti), Epoch(time_utc_s=1.75e9 + float(ti), fix_mode=FIX_MODE_3D, lat_deg=45.0,
                              lon_deg=5.0, alt_msl_m=7600.0, speed_ms=math.hypot(a, b),
                              course_deg=math.degrees(math.atan2(a, b)) % 360.0))
            for ti, a, b in zip(t, ve, vn, strict=True)]


def test_an_exit_before_a_late_release_dates_it():
    # 10 Hz: the aircraft at 100 m/s east, the exit at t = 20 s, then eq. 1's decay towards
    # a 5 m/s wind (tau 3 s); the release inferred 7 s late (the sonde's report)
    t = np.round(np.arange(0.0, 40.0, 0.1), 1)
    ve = np.where(t <= 20.0, 100.0, 5.0 + 95.0 * np.exp(-(t - 20.0) / 3.0))
    log = _vel_log(t, ve, np.zeros_like(t))
    assert exit_before(log, 27.0) == pytest.approx(20.0)
    assert exit_before(log, 40.0) is None                # beyond the 15 s looked back


def test_a_turn_or_a_glitch_is_no_exit():
    # 1 Hz: a standard-rate turn (3 deg/s at 100 m/s: 5.2 m/s between fixes, speed kept)
    t = np.arange(0.0, 30.0)
    ang = np.radians(3.0 * t)
    assert exit_before(_vel_log(t, 100.0 * np.cos(ang), 100.0 * np.sin(ang)), 25.0) is None
    # one fix 6 m/s off, then back
    ve = np.full_like(t, 100.0)
    ve[12] = 94.0
    assert exit_before(_vel_log(t, ve, np.zeros_like(t)), 25.0) is None


def test_a_release_seen_live_is_not_looked_for_again(halo_174332, monkeypatch):
    # A release the live rules saw (here: the data resume falling after a gap) stands
    # (Station._reexamine: only an inferred one may move), so at the landing the whole track
    # is not read again: a hub lands many sondes at once, and each reading of a 10 Hz track
    # took milliseconds from the loop that reads the messages
    from ground.wind.realdrops import drop_chunks

    calls = []
    reexamine = Track.reexamine
    monkeypatch.setattr(Track, "reexamine", lambda tr, log: calls.append(len(log))
                        or reexamine(tr, log))
    st = Station(halo_174332.sonde, ground_msl_m=0.0)
    for c in drop_chunks(halo_174332, "dfile"):
        st.feed(c)
    st.finish()
    s = st.sondes[read_dfile(halo_174332.dfile).sonde_id]
    assert s.track.release is not None
    assert s.track.release.detected_by == "descending_after_gap"
    assert s.track.landing is not None and s.smoothed
    assert calls == []
