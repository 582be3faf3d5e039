"""Station: synthetic flights against their truth, several sondes, observers, bad input,
real captures."""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground.products import build_summary
from ground.sources.files import open_source
from ground.station import Station, geodetic2enu
from ground.synthetic import FlightPlan, fly, mavlink_chunks, merge, nmea_chunks
from ground.wind import bin_profile, estimate_winds
from ground.wind.evaluate import (
    profile_dict,
    raw_velocity_estimates,
    rms_vector_error,
    truth_profile,
)
from physics.geodesy import distance_m
from physics.wind import LinearShear
from protocol.links.base import Chunk

BIN = 50.0
# a strong shear (0.015 1/s, as docs/winds.md's test flights): GPS velocity as wind lags it
SHEAR = LinearShear(0.0, 2.0, -1.0, 0.012, 0.009)


def run(chunks, **kw) -> Station:
    st = Station(**kw)
    for c in chunks:
        st.feed(c)
    st.finish()
    return st


def score(rows, flight, wind, lo: float, hi: float) -> float:
    """RMS vector error of a profile against the true wind averaged over the same 50 m bins
    (ground.wind.evaluate.truth_profile), over [lo, hi] m MSL."""
    bins = [int(math.floor(r.alt_msl_m / BIN)) for r in rows]
    truth = truth_profile(wind, bins, BIN, lo, hi)
    ours = {b: v for b, v in profile_dict(rows, BIN).items() if b in truth
            and lo <= (b + 0.5) * BIN <= hi}
    rms, n = rms_vector_error(ours, truth)
    assert n >= 0.8 * (hi - lo) / BIN
    return rms


@pytest.fixture(scope="module")
def flight5():
    return fly(FlightPlan(release_alt_msl_m=3048.0, rate_hz=5.0), SHEAR,
               rng=np.random.default_rng(21))


@pytest.fixture(scope="module")
def flight1():
    return fly(FlightPlan(release_alt_msl_m=3048.0, rate_hz=1.0), SHEAR,
               rng=np.random.default_rng(22))


@pytest.mark.parametrize("which", ["flight1", "flight5"])
def test_nmea_flight_profile_beats_gps_velocity(request, which) -> None:
    # docs/winds.md's accuracy target: RMS vector error <= 0.15 m/s in 50 m bins from 200 m below release to
    # 100 m above ground, against the true wind (physics.wind) averaged over the same bins
    fl = request.getfixturevalue(which)
    st = run(nmea_chunks(fl), ground_msl_m=0.0)
    (s,) = st.sondes.values()
    assert s.track.release.detected_by == "data" and s.track.landing.detected_by == "data"
    lo, hi = 100.0, 3048.0 - 200.0
    ours = score(st.profile(s.id), fl, SHEAR, lo, hi)
    raw = score(bin_profile(raw_velocity_estimates(fl.epochs, fl.release_utc_s), BIN), fl,
                SHEAR, lo, hi)
    print(f"{which}: ours {ours:.3f} m/s, GPS velocity as wind {raw:.3f} m/s")
    assert ours <= 0.15
    assert raw > 2 * ours


def test_station_equals_batch_estimator(flight5) -> None:
    # the station feeds the filter exactly what ground.wind.estimate_winds would get from the
    # accepted epochs between release and landing: same live and smoothed estimates
    fixes = []
    st = Station(ground_msl_m=0.0)
    st.subscribe(lambda u: fixes.append((u.t_s, u.epoch)) if u.kind == "fix" else None)
    for c in mavlink_chunks(flight5, 2):
        st.feed(c)
    st.finish()
    s = st.sondes["2"]
    rel, land = s.track.release.t_s, s.track.landing.t_s
    sel = [e for t, e in fixes if rel <= t <= land]
    live, smoothed = estimate_winds(sel, st.sonde)
    assert [x.t_s for x in s.live] == [x.t_s for x in live]
    assert s.live == live
    assert s.smoothed == smoothed
    # the filter's origin: its first epoch, the first one out of the aircraft (free_flight)
    from ground.wind.batch import epoch_time_s, free_flight

    first = free_flight([(epoch_time_s(e), e) for e in sel])[0][1]
    assert first is not sel[0]     # the release epoch itself was still in the aircraft
    assert s.filter_reference == (first.lat_deg, first.lon_deg, first.alt_msl_m)


def test_several_sondes_at_once() -> None:
    # three MAVLink sondes (system ids) and two NMEA sondes (one per peer) on one link
    flights = [fly(FlightPlan(release_alt_msl_m=800.0 + 150 * k, rate_hz=2.0,
                              pre_release_s=10.0, on_ground_s=12.0,
                              t_release_utc_s=1.75e9 + 7 * k), SHEAR,
                   rng=np.random.default_rng(30 + k)) for k in range(5)]
    streams = [mavlink_chunks(flights[k], k + 1, peer=f"10.0.0.{k}:14550") for k in range(3)]
    streams += [nmea_chunks(flights[k], peer=f"10.0.0.{k}:10110") for k in (3, 4)]
    st = run(merge(*streams), ground_msl_m=0.0)
    assert list(st.sondes) == ["1", "2", "3", "10.0.0.3:10110", "10.0.0.4:10110"]
    for k, s in enumerate(st.sondes.values()):
        fl = flights[k]
        assert abs(s.track.release.t_s - fl.release_utc_s) < 1.0
        assert abs(s.track.landing.t_s - fl.landing_utc_s) < 1.5
        assert s.smoothed is not None
        hi = fl.plan.release_alt_msl_m - 200.0
        assert score(st.profile(s.id), fl, SHEAR, 100.0, hi) < 0.2
    assert st.primary_sonde() == "1"     # the first released


def test_observers_and_background_smoothing(flight1) -> None:
    chunks = nmea_chunks(flight1)
    seen: list = []
    inline = Station(ground_msl_m=0.0)
    unsubscribe = inline.subscribe(seen.append)
    returned = []
    for c in chunks:
        returned += inline.feed(c)
    returned += inline.finish()
    assert seen == returned
    kinds = {u.kind for u in seen}
    assert {"sonde", "fix", "estimate", "release", "landing", "smoothed"} <= kinds
    assert sum(u.kind == "release" for u in seen) == 1
    unsubscribe()
    assert inline.poll() == [] and len(seen) == len(returned)
    with ThreadPoolExecutor(1) as pool:
        bg = Station(ground_msl_m=0.0, executor=pool)
        for c in chunks:
            bg.feed(c)
        bg.finish()
    (a,), (b,) = inline.sondes.values(), bg.sondes.values()
    assert a.smoothed == b.smoothed and a.live == b.live


@pytest.mark.parametrize("every", [1, 7, 10**9])
def test_a_release_backlog_taken_in_slices_gives_the_same_estimates(flight5, every) -> None:
    # filter_slice: the release's backlog waits, with the fixes after it, and catch_up
    # filters 4 epochs a call (every ``every`` chunks; 10**9: never - finish takes it all).
    # The reference: the station that filters it at once, the same chunks.
    chunks = mavlink_chunks(flight5, 2)
    whole = Station(ground_msl_m=0.0)
    told: list = []
    whole.subscribe(lambda u: told.append(u.estimate) if u.kind == "estimate" else None)
    for c in chunks:
        whole.feed(c)
    whole.finish()
    sliced = Station(ground_msl_m=0.0, filter_slice=4)
    seen: list = []
    sliced.subscribe(seen.append)
    held: list[float] = []
    rx_of_release = None
    for i, c in enumerate(chunks):
        for u in sliced.feed(c):
            if u.kind == "release":
                rx_of_release = c.rx_time_s
                # the backlog is waiting: the release made no estimate
                assert not any(x.kind == "estimate" for x in seen)
                assert sliced.behind() > 10
        if i % every == 0:
            before = sliced.behind()
            got = sliced.catch_up()
            assert before - sliced.behind() == got.filtered == min(4, before)
            assert sum(u.kind == "estimate" for u in got.updates) <= 4
            held += got.held_rx_s
    sliced.finish()
    assert sliced.behind() == 0
    (a,), (b,) = whole.sondes.values(), sliced.sondes.values()
    assert a.live == b.live and a.smoothed == b.smoothed
    assert sliced.profile(b.id) == whole.profile(a.id)
    # what waited behind the backlog is told, with the receive times of those fixes
    fix_rx = {c.rx_time_s for c in chunks}
    # (the first: the fix that confirmed the release, its estimate made from the backlog)
    assert set(held) <= fix_rx
    if every < 10**9:
        assert held[0] == rx_of_release and all(t > rx_of_release for t in held[1:])
    else:
        assert held == []          # finish took the backlog: no catch_up told it
    if every == 1:
        # 4 epochs a chunk against one new epoch a chunk: the backlog is gone in a few
        # seconds, and no more than those seconds' fixes waited
        assert 0 < len(held) < 30
    assert [u.estimate for u in seen if u.kind == "estimate"] == told
    with pytest.raises(ValueError, match="filter_slice"):
        Station(filter_slice=0)


def _corrupt(chunks: list[Chunk], rng: np.random.Generator) -> list[Chunk]:
    out = []
    for i, c in enumerate(chunks):
        r = rng.random()
        data = bytearray(c.data)
        if r < 0.03:      # a flipped byte (bad checksum)
            data[int(rng.integers(len(data)))] ^= 0x20
        elif r < 0.05:    # a cut chunk (truncated sentence)
            data = data[: int(rng.integers(1, len(data)))]
        elif r < 0.07:    # line noise between epochs
            data = bytes(rng.integers(0, 256, 40, dtype=np.uint8)) + data
        out.append(Chunk(bytes(data), c.rx_time_s, c.peer))
        if r > 0.97:      # the link repeats a chunk (a duplicated epoch)
            out.append(c)
        if 0.95 < r < 0.96 and i > 10:   # an old epoch arrives late (time going backwards)
            out.append(chunks[i - 8])
    return out


def test_bad_input_counted_products_still_good(flight1) -> None:
    rng = np.random.default_rng(7)
    st = run(_corrupt(nmea_chunks(flight1), rng), ground_msl_m=0.0)
    (s,) = st.sondes.values()
    summary = build_summary(st)
    dec = summary["decoders"][""]
    assert dec["rejected"] > 10 and dec["garbage_bytes"] > 0
    assert summary["sondes"][0]["rejected_frames"] == dec["rejected"] + dec["parse_errors"]
    # repeated and late epochs are dropped by the decoder (late sentences) or the track
    dropped = dec["late_sentences"] + dec["duplicates"] + s.track.counters["rejected"]
    assert dropped > 0
    assert s.track.release is not None and s.track.landing is not None
    assert score(st.profile(s.id), flight1, SHEAR, 100.0, 2848.0) < 0.3


def test_time_going_backwards_and_duplicates_in_mavlink(flight1) -> None:
    chunks = mavlink_chunks(flight1, 5)
    # an epoch from the past sent twice (with its own sequence numbers, so the decoder passes
    # it: only a frame identical to the previous one is a decoder duplicate), then the last
    # epoch again: the track rejects the first two as time going backwards, the third as a
    # duplicated epoch
    from protocol.mavlink import MavlinkEncoder

    enc = MavlinkEncoder(5, utc_now=lambda: 1.9e9)
    rx = chunks[60].rx_time_s
    late = Chunk(enc.encode_epoch(flight1.epochs[40]), rx, "")
    again = Chunk(enc.encode_epoch(flight1.epochs[59]), rx, "")
    seq = chunks[:60] + [late, late, again] + chunks[60:]
    st = run(seq, ground_msl_m=0.0)
    c = st.sondes["5"].track.counters
    assert c["rejected_time_backwards"] == 2 and c["rejected_duplicate"] == 1
    assert c["accepted"] == len(chunks)


def test_never_released_and_never_landed_warnings(flight1) -> None:
    # a sonde that stays in the aircraft, and one whose stream stops mid-descent
    pre = [c for c, e in zip(nmea_chunks(flight1, peer="a"), flight1.epochs, strict=True)
           if e.time_utc_s < flight1.release_utc_s]
    cut = [c for c, e in zip(nmea_chunks(flight1, peer="b"), flight1.epochs, strict=True)
           if e.time_utc_s < flight1.release_utc_s + 150.0]
    st = run(merge(pre, cut), ground_msl_m=0.0)
    w = build_summary(st)["warnings"]
    assert any(x.startswith("sonde a: never released") for x in w)
    assert any(x.startswith("sonde b: never landed") and "above ground" in x for x in w)
    b = st.sondes["b"]
    assert b.smoothed is not None and b.smoothed   # smoothed at the end of the data
    assert build_summary(st)["sondes"][1]["landed"] is None


def test_reported_release_adopted_when_the_data_cannot_show_it(flight1) -> None:
    # no altitude (2-D fixes, NMEA RMC only): the descent cannot be seen; the sonde's own
    # release event ($PCWE) is adopted after the grace period
    from protocol.nmea import encode_epoch, encode_event
    from protocol.telemetry import SondeEvent

    chunks = []
    for e in flight1.epochs:
        data = b"".join(encode_epoch(e, ("RMC",)))
        if e.time_utc_s == flight1.release_utc_s:
            data += encode_event(SondeEvent("", "release", "release", e.time_utc_s))
        chunks.append(Chunk(data, e.time_utc_s, ""))
    st = run(chunks, ground_msl_m=0.0)
    s = st.sondes["nmea"]
    assert s.track.release.detected_by == "reported"
    assert s.track.release.t_s == pytest.approx(flight1.release_utc_s)
    w = build_summary(st)["warnings"]
    assert any("only 2-D fixes" in x for x in w)


def _rmc_only_with_reports(flight) -> list[Chunk]:
    """The flight as a 2-D sonde prints it (RMC only, no altitude), with its release and
    landing events ($PCWE) at their epochs (the landing's: the first on the ground)."""
    from protocol.nmea import encode_epoch, encode_event
    from protocol.telemetry import SondeEvent

    land = min(e.time_utc_s for e in flight.epochs if e.time_utc_s >= flight.landing_utc_s)
    chunks = []
    for e in flight.epochs:
        data = b"".join(encode_epoch(e, ("RMC",)))
        for kind, when in (("release", flight.release_utc_s), ("landing", land)):
            if e.time_utc_s == when:
                data += encode_event(SondeEvent("", kind, kind, e.time_utc_s))
        chunks.append(Chunk(data, e.time_utc_s, ""))
    return chunks


def _true_landing_deg(flight) -> tuple[float, float]:
    plan = flight.plan
    e, n = flight.pos_m[-1, 0], flight.pos_m[-1, 1]      # on the ground: the impact point
    lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, plan.ref_lat_deg, plan.ref_lon_deg, 0.0)
    return float(lat), float(lon)


def test_reported_landing_adopted_at_the_end_when_the_data_cannot_show_it(flight1) -> None:
    # 2-D fixes only: the landing rules need altitudes, so the sonde's own landing event is
    # taken at the end of the data (here 19 s of fixes after it, inside the grace period):
    # where and when the sonde landed, to a GPS fix and an epoch (1 Hz)
    st = run(_rmc_only_with_reports(flight1), ground_msl_m=0.0)
    land = st.sondes["nmea"].track.landing
    assert land is not None and land.detected_by == "reported"
    assert land.time_utc_s == pytest.approx(flight1.landing_utc_s, abs=1.0)
    lat, lon = _true_landing_deg(flight1)
    assert distance_m(land.lat_deg, land.lon_deg, lat, lon) < 15.0
    doc = build_summary(st)
    assert doc["sondes"][0]["landed"]["detected_by"] == "reported"
    assert "sonde nmea: landing not seen in the data; taken from the sonde's report" \
        in doc["warnings"]
    assert not any("never landed" in w for w in doc["warnings"])


def test_reported_landing_adopted_live_after_the_grace_period() -> None:
    # ... and live, once its fixes go on past the grace period (report_grace_s, 20 s) without
    # a landing the data can show: the LANDING update comes before the end of the data
    from ground.station import UpdateKind

    fl = fly(FlightPlan(release_alt_msl_m=1500.0, rate_hz=1.0, on_ground_s=60.0), SHEAR,
             rng=np.random.default_rng(23))
    st = Station(ground_msl_m=0.0)
    seen: list = []
    st.subscribe(seen.append)
    for c in _rmc_only_with_reports(fl):
        st.feed(c)
    live = [u for u in seen if u.kind == UpdateKind.LANDING]
    assert len(live) == 1 and live[0].reason == "reported"
    assert live[0].time_utc_s == pytest.approx(fl.landing_utc_s, abs=1.0)
    st.finish()
    assert st.sondes["nmea"].track.landing.detected_by == "reported"
    assert len([u for u in seen if u.kind == UpdateKind.LANDING]) == 1


def test_a_summary_while_the_sonde_reports_a_release_the_data_do_not_show_yet(flight1
                                                                              ) -> None:
    # the sonde's release event ($PCWE) comes with its first falling fix; the track needs
    # a few more to see the descent: a live summary (rebuilt every 2 s) built in between
    # warns of no release and names the report, without failing
    from protocol.nmea import encode_epoch, encode_event
    from protocol.telemetry import SondeEvent

    st = Station(ground_msl_m=0.0)
    for e in flight1.epochs:
        data = b"".join(encode_epoch(e))
        if e.time_utc_s == flight1.release_utc_s:
            data += encode_event(SondeEvent("", "release", "release", e.time_utc_s))
        st.feed(Chunk(data, e.time_utc_s, ""))
        if e.time_utc_s >= flight1.release_utc_s:
            break
    tr = st.sondes["nmea"].track
    assert tr.reported_release is not None and tr.release is None
    w = build_summary(st)["warnings"]
    assert any(x.startswith("sonde nmea: never released") for x in w)


def _gpsd_fixes(chk: Path) -> int:
    """gpsd's own decode of a capture (the .log.chk): TPV reports with a time and a 2-D or
    3-D mode. (gpsd also reports a first epoch's GGA alone, before it has a date: that TPV has
    no time, and no counterpart here, where an epoch is emitted once, complete.)"""
    import json

    n = 0
    for line in chk.read_text().splitlines():
        if line.startswith("{") and '"class":"TPV"' in line:
            tpv = json.loads(line)
            n += "time" in tpv and tpv.get("mode", 0) >= 2
    return n


@pytest.mark.parametrize("log", ["nmea-rtk.log", "firefly-II.log", "nmea-fuzzy-cases.log"])
def test_real_gpsd_captures(data_dir: Path, log: str) -> None:
    fixes = _gpsd_fixes(data_dir / "gpsd" / f"{log}.chk")
    assert fixes > 10
    link, kind = open_source(str(data_dir / "gpsd" / log))
    st = Station()
    while not link.eof:
        for c in link.read():
            st.feed(c)
    st.finish()
    summary = build_summary(st)
    (s,) = summary["sondes"]
    assert kind == "nmea" and s["fixes"] == fixes
    assert s["release"] is None     # receivers on the ground
    assert any("never released" in x for x in summary["warnings"])


def test_real_ardusub_tlog_as_mavlink(data_dir: Path) -> None:
    # a real QGroundControl log (ArduSub, static GPS position, time since boot only)
    link, kind = open_source(str(data_dir / "mavlink" / "ardusub_small.tlog"))
    st = Station()
    while not link.eof:
        for c in link.read():
            st.feed(c)
    st.finish()
    summary = build_summary(st)
    (s,) = summary["sondes"]
    assert kind == "tlog" and s["id"] == "1" and s["protocol"] == "mavlink"
    assert s["fixes"] == 489               # GPS_RAW_INT with a 3-D fix in the log
    assert s["track"]["time_base"] == "rx"  # no UTC on the wire: the tlog stamps
    assert s["release"] is None
    dec = summary["decoders"][""]
    assert dec["bad_crc"] == 4 and dec["per_system"]["1"]["frames"] > 0
    w = summary["warnings"]
    assert any("receive times used" in x for x in w)


def test_garbage_only_source() -> None:
    rng = np.random.default_rng(9)
    chunks = [Chunk(bytes(rng.integers(0, 256, 500, dtype=np.uint8)).replace(b"$", b"#"),
                    float(i), "") for i in range(50)]
    st = run(chunks)
    summary = build_summary(st)
    assert summary["sondes"] == []
    assert any("no telemetry recognised" in x for x in summary["warnings"])


def test_2d_fix_rows_are_kept(flight1) -> None:
    # an epoch with RMC but no GGA is a 2-D fix (docs/design.md): accepted, no altitude
    from protocol.nmea import encode_epoch

    chunks = [Chunk(b"".join(encode_epoch(e, ("RMC",) if i % 10 == 5 else ("GGA", "RMC"))),
                    e.time_utc_s, "") for i, e in enumerate(flight1.epochs)]
    st = run(chunks, ground_msl_m=0.0)
    c = st.sondes["nmea"].track.counters
    assert c["fixes"] == len(flight1.epochs) - c["rejected"]
    assert c["fixes_2d"] == sum(1 for i in range(len(flight1.epochs)) if i % 10 == 5)
    assert st.sondes["nmea"].track.landing is not None


def test_replaying_the_same_chunks_gives_the_same_summary(flight1) -> None:
    chunks = merge(nmea_chunks(flight1, peer="x"), mavlink_chunks(flight1, 3, peer="y"))
    a = build_summary(run(chunks, ground_msl_m=0.0))
    b = build_summary(run([dataclasses.replace(c) for c in chunks], ground_msl_m=0.0))
    assert a == b


def test_live_profile_kept_incrementally_equals_binning(flight1) -> None:
    # the live profile is accumulated estimate by estimate; it must equal ground.wind's
    # bin_profile over the same estimates, before and after the landing cut
    st = Station(ground_msl_m=0.0)
    checked = 0
    for i, c in enumerate(nmea_chunks(flight1)):
        st.feed(c)
        s = st.sondes.get("nmea")
        if s is not None and s.live and i % 97 == 0 and s.smoothed is None:
            assert st.profile("nmea") == bin_profile(s.live, BIN)
            checked += 1
    assert checked > 3
    s = st.sondes["nmea"]
    assert s.live_bins.rows() == bin_profile(s.live, BIN)
    st.finish()
    assert st.profile("nmea") == bin_profile(s.smoothed, BIN)
    assert st.profile("nmea", bin_m=100.0) == bin_profile(s.smoothed, 100.0)


@settings(max_examples=300, deadline=None)
@given(st.floats(-85.0, 85.0), st.floats(-180.0, 180.0), st.floats(-400.0, 15000.0),
       st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-200.0, 9000.0))
def test_the_stations_enu_is_pymap3ds_to_the_bit(lat0: float, lon0: float, h0: float,
                                                  dlat: float, dlon: float, h: float) -> None:
    # the station converts every fix about a fixed reference whose ECEF it computes once;
    # the result must be exactly pymap3d.geodetic2enu's (replays and ground.wind.batch agree)
    ref = (lat0, lon0, h0)
    want = pymap3d.geodetic2enu(lat0 + dlat, lon0 + dlon, h, lat0, lon0, h0)
    assert geodetic2enu(lat0 + dlat, lon0 + dlon, h, ref) == want
