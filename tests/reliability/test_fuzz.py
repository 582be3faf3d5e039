"""Fuzzing in CI: a short bounded pass of every fuzz target (fuzz/), hypothesis-driven byte
streams into the stream readers, a short coverage-guided atheris run, and the regressions
of what fuzzing found (each fixed; the inputs are rebuilt here, not stored).

The long runs are ``python -m fuzz --seconds T`` (docs/reliability.md).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fuzz.corpus import MANGLED_GGA, seeds
from fuzz.run import run_builtin
from fuzz.targets import (
    NMEA_DOMAIN,
    TARGETS,
    Finding,
    check_epoch,
    repair_mavlink,
    repair_nmea,
    repair_ubx,
)
from ground.station import Station
from physics.errors import PhysicsError
from physics.profiles import read_profile
from protocol.links.base import Chunk
from protocol.mavlink import MavlinkDecoder, MavlinkEncoder
from protocol.nmea import NmeaDecoder
from protocol.nmea.decode import MAX_CYCLES, MAX_EPOCH_SENTENCES

REPO = Path(__file__).resolve().parents[2]


def _nmea(body: str) -> bytes:
    ck = 0
    for ch in body.encode():
        ck ^= ch
    return f"${body}*{ck:02X}\r\n".encode()


@pytest.mark.parametrize("target", list(TARGETS))
def test_bounded_builtin_pass(target: str, tmp_path: Path) -> None:
    r = run_builtin(target, 400, None, seed=1, timeout_s=5.0, soak_every=200,
                    artifacts=tmp_path)
    assert r["inputs"] == 400
    assert r["findings"] == [], r["findings"]
    assert r["slowest_input_s"] < 2.0


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=3000), st.sampled_from(["nmea", "ubx", "mavlink", "avaps", "station"]))
def test_hypothesis_bytes_into_stream_readers(data: bytes, target: str) -> None:
    TARGETS[target].fn(data)


@settings(max_examples=100, deadline=None)
@given(st.data())
def test_hypothesis_mutated_seeds(data: st.DataObject) -> None:
    target = data.draw(st.sampled_from(["nmea", "ubx", "mavlink", "station"]))
    seed = data.draw(st.sampled_from(seeds(target)))
    i = data.draw(st.integers(0, len(seed)))
    j = data.draw(st.integers(i, min(len(seed), i + 64)))
    junk = data.draw(st.binary(max_size=64))
    TARGETS[target].fn(seed[:i] + junk + seed[j:])


def test_repair_helpers_make_valid_units() -> None:
    dec = NmeaDecoder()
    out = dec.feed(repair_nmea(b"$GPGGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,,M,,*00"
                               b"\r\n$GPRMC,120000.00,A,4807.038,N,01131.000,E,1.0,84.4,230394,,*"
                               b"\r\n")) + dec.flush()
    assert dec.counters.errors == 0 and out and out[0].lat_deg == pytest.approx(48.1173)
    frame = bytearray(MavlinkEncoder(3).encode_heartbeat("descent"))
    frame[-1] ^= 0xFF                                  # break the CRC
    assert MavlinkDecoder().feed(bytes(frame)) == []
    dec2 = MavlinkDecoder()
    dec2.feed(repair_mavlink(bytes(frame)))
    assert dec2.counters["frames"] == 1


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_atheris_short_pass(tmp_path: Path) -> None:
    out = tmp_path / "report.json"
    proc = subprocess.run([sys.executable, "-m", "fuzz", "nmea", "mavlink", "--engine",
                           "atheris", "--runs", "200", "--soak-every", "100",
                           "--artifacts", str(tmp_path / "art"), "--json", str(out)], cwd=REPO, capture_output=True, text=True,
                          timeout=170)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    doc = json.loads(out.read_text())
    assert doc["findings"] == 0
    for r in doc["targets"]:
        # the soaks were checked twice in each target's 200 inputs (every 100)
        assert r["inputs"] >= 200 and r["coverage"]["edges"] > 100


# --- regressions of what fuzzing found ------------------------------------------------------
def test_regression_nmea_epoch_cannot_grow_without_end() -> None:
    # one epoch, then timeless GSVs whose free-text part numbers never repeat: before the
    # fix 100,000 of them held 52 MB in one open epoch
    dec = NmeaDecoder()
    tracemalloc.start()
    try:
        dec.feed(_nmea("GPGGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"))
        m0 = tracemalloc.get_traced_memory()[0]
        dec.feed(b"".join(_nmea(f"GPGSV,3,{i},11,03,03,111,00") for i in range(20000)))
        grown = tracemalloc.get_traced_memory()[0] - m0
    finally:
        tracemalloc.stop()
    assert len(dec._open.raw) <= MAX_EPOCH_SENTENCES
    assert dec.counters.overfull_sentences == 20000 - (MAX_EPOCH_SENTENCES - 1)
    assert grown < 200_000
    assert dec.counters.errors == dec.counters.overfull_sentences


def test_regression_nmea_cycle_table_is_bounded() -> None:
    # epochs of ever different sentence orders: the cycle table stops at MAX_CYCLES
    dec = NmeaDecoder()
    kinds = ["GPGGA,{t},4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
             "GPVTG,054.7,T,034.4,M,005.5,N,010.2,K", "GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1",
             "GPGSV,3,{p},11,03,03,111,00"]
    for ep in range(600):
        t = f"12{ep // 60 % 60:02d}{ep % 60:02d}.00"
        order = [kinds[0]] + [kinds[1 + (ep >> b) % 3] for b in range(ep % 7 + 1)]
        dec.feed(b"".join(_nmea(k.format(t=t, p=i)) for i, k in enumerate(order)))
    assert len(dec.counters.cycles) == MAX_CYCLES
    assert dec.counters.other_cycles > 0
    assert sum(dec.counters.cycles.values()) + dec.counters.other_cycles == dec.counters.epochs


def test_regression_profile_csv_not_utf8_is_a_user_error(tmp_path: Path) -> None:
    p = tmp_path / "p.csv"
    p.write_bytes(b"alt_msl_m,wind_speed_ms,wind_from_deg\n0,10,27\xfe0\n")
    with pytest.raises(PhysicsError, match="not a text file"):
        read_profile(p)
    p.write_bytes(b"alt_msl_m,wind_speed_ms,wind_from_deg\n" + b"1" * 200_000 + b",1,1\n")
    with pytest.raises(PhysicsError):
        read_profile(p)


def test_regression_mavlink_time_far_in_the_future_cannot_break_the_summary() -> None:
    # a CRC-valid GPS_RAW_INT with time_usec near 2**63 (the year 292,000): it used to become
    # the sonde's first fix and its UTC made the summary raise (datetime out of range)
    from ground.products import build_summary, json_text
    from protocol.epoch import Epoch

    enc = MavlinkEncoder(4)
    e = Epoch(time_utc_s=1.75e9, fix_mode=3, fix_quality=1, lat_deg=45.0, lon_deg=5.0,
              alt_msl_m=900.0, speed_ms=3.0, course_deg=10.0, sats=9, hdop=0.9)
    frame = bytearray(enc.encode_epoch(e))
    payload_start = 10
    frame[payload_start:payload_start + 8] = (2**63 - 1).to_bytes(8, "little")
    data = repair_mavlink(bytes(frame))
    out = MavlinkDecoder(utc_now=None).feed(data)
    assert out == [] or all(getattr(o, "time_utc_s", None) is None for o in out)
    st = Station()
    st.feed(Chunk(data, 1.0, "x"))
    st.feed(Chunk(MavlinkEncoder(4).encode_epoch(e), 2.0, "x"))
    st.finish()
    json_text(build_summary(st))


def test_regression_track_refuses_utc_outside_gps_era() -> None:
    from ground.track import Track
    from protocol.epoch import Epoch

    tr = Track("t")
    for utc in (1e13, 100.0, -5.0):
        d = tr.add(Epoch(time_utc_s=utc, fix_mode=3, lat_deg=1.0, lon_deg=1.0,
                         alt_msl_m=10.0))
        assert not d.accepted and d.reason == "bad_field"
    assert tr.add(Epoch(time_utc_s=1.75e9, fix_mode=3, lat_deg=1.0, lon_deg=1.0,
                        alt_msl_m=10.0)).accepted
    assert tr.snapshot()["time_base"] == "utc"


def test_regression_avaps_comments_bounded() -> None:
    from ground.sources.avaps import MAX_COMMENTS, AvapsDecoder

    dec = AvapsDecoder()
    for i in range(5000):
        dec.feed_line(f"AVAPS-T01 COM 123456789 comment {i}")
    assert len(dec.comments) == MAX_COMMENTS
    assert dec.counters["comments_dropped"] == 5000 - MAX_COMMENTS


def test_regression_avaps_negative_satellite_count() -> None:
    # a damaged D-file data line with -312 satellites (atheris) became a fix with sats=-312
    from ground.sources.avaps import AvapsDecoder

    # a real data line of D20240811_174332 (token 17: the GPS satellites, 11) ...
    real = ("AVAPS-D07 P00 233530220 240811 173137.00  843.12  26.11  11.28 214.47 226.76"
            "  -0.77  -24.761136  10.824642 99999.00  11  11.28 999.00  11  0.18 14485.61")
    good = AvapsDecoder().feed_line(real)
    assert good is not None and good.sats == 11
    # ... with -312 there
    toks = real.split()
    toks[17] = "-312"
    dec = AvapsDecoder()
    e = dec.feed_line(" ".join(toks))
    assert e is not None and e.sats is None
    assert dec.counters["out_of_range_sats"] == 1


def test_regression_garbage_peers_cannot_lock_out_a_later_sonde() -> None:
    # 64 spoofed addresses sending garbage fill every stream slot; a real MAVLink sonde that
    # then appears on a new address used to be refused for the rest of the run
    from protocol.epoch import Epoch

    st = Station(max_streams=64)
    for i in range(200):
        st.feed(Chunk(bytes([i % 256]) * 50, float(i), f"10.0.{i}.1:9"))
    enc = MavlinkEncoder(9)
    for k in range(5):
        e = Epoch(time_utc_s=1.75e9 + k, fix_mode=3, fix_quality=1, lat_deg=45.0,
                  lon_deg=5.0, alt_msl_m=900.0 - k, speed_ms=3.0, course_deg=10.0, sats=9)
        st.feed(Chunk(enc.encode_epoch(e), 300.0 + k, "127.0.0.1:14551"))
    st.finish()
    assert "9" in st.sondes and st.sondes["9"].track.counters["fixes"] == 5
    assert len(st.ingest.streams) <= 64
    assert st.ingest.counters["streams_evicted"] >= 137


def test_regression_a_field_out_of_its_domain_never_becomes_a_value() -> None:
    # python -m fuzz --seconds 60 found this GGA (quality and satellite fields mangled,
    # "...,E,M,-085,24,..."): it decoded to sats = -85. The field is refused and counted; the
    # epoch keeps the valid RMC position. The domain check itself has teeth: the value the
    # old decoder produced is a finding.
    dec = NmeaDecoder()
    out = dec.feed(repair_nmea(MANGLED_GGA)) + dec.flush()
    assert len(out) == 1 and out[0].sats is None and out[0].fix_quality is None
    assert out[0].has_position and dec.counters.field_errors == 2
    TARGETS["nmea"].fn(b"\x01" + MANGLED_GGA)  # the short pass's own check: no finding
    import dataclasses

    for bad in ({"sats": -85}, {"sats": 100}, {"hdop": 120.0}, {"fix_quality": 12},
                {"tod_s": 90000.0}, {"time_utc_s": 1.0, "tod_s": 1.0}):
        with pytest.raises(Finding):
            check_epoch(dataclasses.replace(out[0], **bad), domain=NMEA_DOMAIN)


def test_repair_ubx_makes_valid_frames() -> None:
    from protocol.ubx import UbxSplitter, frame

    good = frame(0x01, 0x07, bytes(92))
    broken = good[:-2] + b"\x00\x00"
    sp = UbxSplitter()
    assert [p for p in sp.feed(broken) if not isinstance(p, bytes)] == []
    sp = UbxSplitter()
    assert [p.raw for p in sp.feed(repair_ubx(b"junk" + broken)) if not isinstance(p, bytes)
            ] == [good]


def test_regression_a_bare_pubx_is_a_parse_error_not_a_crash() -> None:
    # python -m fuzz ubx --seconds 60 found it: pynmea2.parse("$PUBX") raises IndexError (its
    # u-blox class reads the message id a bare $PUBX lacks); the decoder counts it and goes on
    dec = NmeaDecoder()
    out = dec.feed(_nmea("PUBX") + _nmea("GPGGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,"
                                          "545.4,M,46.9,M,,")) + dec.flush()
    assert dec.counters.parse_errors == 1 and len(out) == 1 and out[0].has_position
