"""Track: outliers, duplicates, time, gaps, fix loss, release and landing detection."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground.sonde import DEFAULT_SONDE, load_sonde_file
from ground.sources.avaps import read_dfile
from ground.synthetic import FlightPlan, fly
from ground.track import Track, local_offset_m
from physics.atmosphere import density_kgm3
from physics.wind import LinearShear
from protocol.epoch import FIX_MODE_NONE, Epoch

LAT0, LON0 = 45.0, 5.0
T0 = 1_750_000_000.0


def ep(t: float, east: float = 0.0, north: float = 0.0, alt: float | None = 1000.0,
       ve: float | None = 10.0, vn: float | None = 0.0, climb: float | None = None,
       utc: bool = True, **kw) -> Epoch:
    lat, lon, _ = pymap3d.enu2geodetic(east, north, 0.0, LAT0, LON0, 0.0)
    speed = course = None
    if ve is not None:
        speed = math.hypot(ve, vn)
        course = math.degrees(math.atan2(ve, vn)) % 360.0
    return Epoch(time_utc_s=T0 + t if utc else None, tod_s=(T0 + t) % 86400.0, fix_mode=3,
                 lat_deg=float(lat), lon_deg=float(lon), alt_msl_m=alt, speed_ms=speed,
                 course_deg=course, climb_ms=climb, **kw)


def straight(n: int, dt: float = 1.0, v: float = 10.0, alt: float = 1000.0) -> list[Epoch]:
    return [ep(i * dt, east=v * i * dt, alt=alt, ve=v) for i in range(n)]


def terminal(alt: float) -> float:
    return DEFAULT_SONDE.descent_rate_ms(float(density_kgm3(alt)))


def test_local_offset_matches_pymap3d() -> None:
    # reference: pymap3d.geodetic2enu (WGS84, exact), 5 km away at 45 N
    lat, lon, _ = pymap3d.enu2geodetic(3000.0, 4000.0, 0.0, LAT0, LON0, 0.0)
    e, n = local_offset_m(LAT0, LON0, float(lat), float(lon))
    assert e == pytest.approx(3000.0, rel=1e-3) and n == pytest.approx(4000.0, rel=1e-3)


def test_clean_track_all_accepted() -> None:
    tr = Track("s")
    assert all(tr.add(e).accepted for e in straight(30))
    c = tr.counters
    assert c["accepted"] == c["fixes"] == 30 and c["rejected"] == 0 and c["gaps"] == 0


def test_multipath_jump_rejected_and_counted() -> None:
    tr = Track("s")
    eps = straight(20)
    # fix 10 jumps 200 m north with an unchanged Doppler velocity (multipath)
    eps[10] = ep(10.0, east=100.0, north=200.0, ve=10.0)
    d = [tr.add(e) for e in eps]
    assert [x.reason for x in d if not x.accepted] == ["position_jump"]
    assert not d[10].accepted and d[11].accepted
    assert tr.counters["rejected_position_jump"] == 1


def test_altitude_jump_and_range() -> None:
    tr = Track("s")
    eps = straight(20)
    eps[5] = ep(5.0, east=50.0, alt=1300.0)     # +300 m in a second
    eps[12] = ep(12.0, east=120.0, alt=61000.0)  # beyond any release altitude
    d = [tr.add(e) for e in eps]
    assert d[5].reason == "altitude_jump" and d[12].reason == "altitude_range"
    assert tr.snapshot()["rejected_by_reason"] == {"altitude_jump": 1, "altitude_range": 1}


def test_duplicate_backwards_and_bad_fields() -> None:
    tr = Track("s")
    eps = straight(10)
    seq = eps[:5] + [eps[4], eps[2]] + eps[5:] + [ep(10.0, east=100.0, ve=float("nan"))]
    reasons = [tr.add(e).reason for e in seq]
    assert reasons[5] == "duplicate" and reasons[6] == "time_backwards"
    assert reasons[-1] == "bad_field"
    assert tr.counters["accepted"] == 10
    assert tr.add(ep(11.0, east=110.0, ve=400.0)).reason == "speed_range"


def test_bogus_first_fix_reanchored() -> None:
    # gpsd's captures note receivers whose first fix is bogus: the consistent track after it
    # must win after reanchor_after (3) confirming fixes
    tr = Track("s")
    bogus = ep(0.0, east=50_000.0, north=-20_000.0)
    d = [tr.add(e) for e in [bogus] + straight(10)[1:]]
    assert [x.accepted for x in d[:4]] == [True, False, False, True]
    assert tr.counters["reanchors"] == 1
    assert all(x.accepted for x in d[4:])


def test_gaps_and_fix_loss() -> None:
    tr = Track("s")
    eps = straight(5)
    nofix = Epoch(time_utc_s=T0 + 5.0, tod_s=0.0, fix_mode=FIX_MODE_NONE)
    later = [ep(t, east=10.0 * t) for t in (15.0, 16.0)]
    for e in eps + [nofix, nofix] + later:
        tr.add(e)
    s = tr.snapshot()
    assert s["no_fix"] == 2 and s["fix_losses"] == 1
    assert s["gaps"] == 1 and s["longest_gap_s"] == pytest.approx(11.0)  # 4 -> 15 s


def test_time_of_day_unwraps_across_midnight() -> None:
    # NMEA without a date (GGA only): time of day, carried across midnight
    tr = Track("s")
    e1 = Epoch(tod_s=86399.0, fix_mode=3, lat_deg=LAT0, lon_deg=LON0, alt_msl_m=10.0)
    e2 = Epoch(tod_s=0.5, fix_mode=3, lat_deg=LAT0, lon_deg=LON0, alt_msl_m=10.0)
    d1, d2 = tr.add(e1), tr.add(e2)
    assert d1.accepted and d2.accepted and d2.t_s - d1.t_s == pytest.approx(1.5)
    assert tr.snapshot()["time_base"] == "tod"


def _release_landing(eps, ground=0.0):
    tr = Track("s", terminal_descent_ms=terminal, ground_msl_m=ground)
    rel = land = None
    for e in eps:
        d = tr.add(e)
        if d.released:
            rel = tr.release
        if d.landed:
            land = tr.landing
    return tr, rel, land


@pytest.mark.parametrize("rate_hz, use_climb, tol_s", [(1.0, False, 1.5), (5.0, False, 1.0),
                                                       (5.0, True, 0.3)])
def test_release_and_landing_from_synthetic_flight(rate_hz, use_climb, tol_s) -> None:
    # truth: physics.trajectory, release at t = 0 (plan), impact at flight.impact_t_s
    wind = LinearShear.between(0.0, (2.0, -1.0), 1500.0, (8.0, 4.0))
    fl = fly(FlightPlan(release_alt_msl_m=1500.0, rate_hz=rate_hz), wind,
             rng=np.random.default_rng(11))
    eps = fl.epochs if use_climb else [e.__class__(**{**_fields(e), "climb_ms": None})
                                       for e in fl.epochs]
    tr, rel, land = _release_landing(eps)
    assert rel is not None and rel.detected_by == "data"
    assert abs(rel.t_s - fl.release_utc_s) <= tol_s
    assert land is not None and land.detected_by == "data"
    assert abs(land.t_s - fl.landing_utc_s) <= tol_s
    assert land.alt_msl_m == pytest.approx(0.0, abs=15.0)   # GPS altitude error 4 m (1 sigma)


def _fields(e: Epoch) -> dict:
    return {f: getattr(e, f) for f in e.__dataclass_fields__}


def test_aircraft_descent_is_not_a_release() -> None:
    # an aircraft letting down: -0.2 m/s per second to -5 m/s, then steady (no fall)
    eps, alt = [], 3000.0
    for i in range(200):
        vz = -min(5.0, 0.2 * max(0, i - 20))
        alt += vz
        eps.append(ep(float(i), east=60.0 * i, ve=60.0, alt=alt, climb=vz))
    tr, rel, _ = _release_landing(eps)
    assert rel is None and tr.state == "pre_release"


def test_joined_mid_descent() -> None:
    eps = [ep(float(i), east=5.0 * i, ve=5.0, alt=2000.0 - 7.0 * i, climb=-7.0)
           for i in range(30)]
    tr, rel, _ = _release_landing(eps)
    assert rel is not None and rel.detected_by == "descending_at_first_fix"
    assert rel.t_s == T0


def test_static_sonde_never_released_and_signal_loss_landing() -> None:
    still = [ep(float(i), ve=0.0, alt=200.0, climb=0.0) for i in range(60)]
    tr, rel, _ = _release_landing(still)
    assert rel is None and not tr.finish()
    # a descent that ends 20 m above known ground (radio horizon): landed at the last fix
    eps = [ep(float(i), east=0.0, ve=0.0, alt=300.0, climb=0.0) for i in range(10)]
    eps += [ep(10.0 + i, east=3.0 * i, ve=3.0, alt=300.0 - 7.0 * (i + 1), climb=-7.0)
            for i in range(40)]
    tr, rel, land = _release_landing(eps, ground=0.0)
    assert rel is not None and land is None
    assert tr.finish() and tr.landing.detected_by == "signal_lost_near_ground"
    assert tr.landing.alt_msl_m == pytest.approx(20.0)


@pytest.mark.parametrize("name, sonde_file", [
    ("D20240811_173334.4", "D20240811_173334.sonde.toml"),
    ("D20240811_174332.7", "D20240811_174332.sonde.toml"),
])
def test_real_dropsonde_release_matches_avaps_launch(data_dir: Path, name: str,
                                                     sonde_file: str) -> None:
    # reference: the D-file's own LAU header line (the launch time AVAPS recorded)
    snd = read_dfile(data_dir / "dropsonde" / name)
    sonde = load_sonde_file(Path(__file__).parent / "data" / "dropsonde" / sonde_file)
    tr = Track(snd.sonde_id, terminal_descent_ms=lambda z: sonde.descent_rate_ms(
        float(density_kgm3(z))), ground_msl_m=0.0)
    for e in snd.epochs:
        if e.source == snd.sonde_id:
            tr.add(e)
    assert tr.release is not None
    assert abs(tr.release.t_s - snd.launch_time_utc_s) <= 1.0
    # the sondes fell into the sea: the signal ends at the surface
    assert tr.finish() and tr.landing.detected_by == "signal_lost_near_ground"
    assert abs(tr.landing.alt_msl_m) < 50.0


def test_altitude_missing_across_release() -> None:
    # 2-D fixes (no altitude, no climb) for 10 s around the release: the descent is seen when
    # altitudes return, and the release placed at the first epoch after the vertical gap
    eps = []
    for i in range(40):                      # level flight at 1500 m, 60 m/s
        eps.append(ep(float(i), east=60.0 * i, ve=60.0, alt=1500.0))
    for i in range(40, 50):                  # released at 45 s, altitude missing
        eps.append(ep(float(i), east=60.0 * i, ve=60.0, alt=None))
    alt = 1500.0 - 7.0 * 5
    for i in range(50, 80):
        alt -= 7.0
        eps.append(ep(float(i), east=2940.0 + 5.0 * (i - 49), ve=5.0, alt=alt))
    tr, rel, _ = _release_landing(eps)
    assert rel is not None and rel.detected_by == "descending_after_gap"
    # the first altitude slope needs two altitudes (50 and 51 s): the release is placed there
    assert rel.t_s == T0 + 51.0
    assert tr.counters["rejected"] == 0


@settings(max_examples=60, deadline=None)
@given(ops=st.lists(st.tuples(st.sampled_from(["dup", "late", "drop", "swap"]),
                              st.integers(min_value=1, max_value=58)), max_size=25))
def test_accepted_times_always_increase(ops) -> None:
    # invariant: whatever the link does to the order (repeats, late epochs, losses, swaps),
    # the accepted epochs' times strictly increase and every epoch is counted once
    eps = straight(60)
    seq = list(eps)
    for op, i in ops:
        i = min(i, len(seq) - 1)
        if op == "dup":
            seq.insert(i, seq[i])
        elif op == "late":
            seq.insert(i, seq[max(0, i - 5)])
        elif op == "drop" and len(seq) > 2:
            del seq[i]
        elif op == "swap" and i + 1 < len(seq):
            seq[i], seq[i + 1] = seq[i + 1], seq[i]
    tr = Track("s")
    times = [d.t_s for d in map(tr.add, seq) if d.accepted]
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    c = tr.counters
    assert c["received"] == len(seq) == c["accepted"] + c["rejected"] + c["no_fix"]


def test_landing_is_the_impact_when_the_sonde_was_slow_before_it() -> None:
    # Calm air near the ground: the sonde drifts at 0.3 m/s (below landing_speed_ms) all the
    # way down at 7 m/s from 300 m (released at t = 10 s, impact 300 / 7 = 42.86 s later at
    # t = 52.86 s, 12.86 m east), then lies still. The module docstring's landing time is the
    # first epoch after the last one more than landing_alt_margin_m (3 m) above the still
    # altitude: t = 53 s (the epoch at 52 s is 6 m up) - not when the ground speed dropped
    # (t = 10 s); its position is the mean of the fixes since, i.e. the impact point.
    t_imp = 10.0 + 300.0 / 7.0
    eps = [ep(float(i), ve=0.0, alt=300.0, climb=0.0) for i in range(10)]
    for i in range(10, 53):
        eps.append(ep(float(i), east=0.3 * (i - 10), ve=0.3, alt=300.0 - 7.0 * (i - 10),
                      climb=-7.0))
    eps += [ep(float(i), east=0.3 * (t_imp - 10.0), ve=0.0, alt=0.0, climb=0.0)
            for i in range(53, 80)]
    tr, rel, land = _release_landing(eps)
    assert rel is not None and rel.t_s == pytest.approx(T0 + 9.0, abs=1.0)
    assert land is not None and land.detected_by == "data"
    assert land.t_s == T0 + 53.0
    e, n = local_offset_m(LAT0, LON0, land.lat_deg, land.lon_deg)
    assert (e, n) == pytest.approx((0.3 * (t_imp - 10.0), 0.0), abs=0.01)
    assert land.alt_msl_m == 0.0
