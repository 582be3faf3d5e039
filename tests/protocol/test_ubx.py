"""protocol.ubx against its authorities: pyubx2 (semuconsulting's parser and builder, whose
message tables our layouts are compiled from), gpsd (what Debian's gpsd 3.22 reports for the
real u-blox captures of tests/data/ubx, recorded in gpsd-3.22-fixes.json by
benchmarks/bench_gpsd.py; and the newer gpsd's .log.chk of two gpsd captures), and the u-blox
8 protocol specification (UBX-13003221) for the frame and the units."""

from __future__ import annotations

import dataclasses
import io
import json
import math
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyubx2 import GET, SET, UBXMessage, UBXReader

from ground.products import warnings_for
from ground.station import Station
from protocol.autodetect import TelemetryDecoder, detect_stream_kind
from protocol.clock import VirtualClock
from protocol.epoch import Epoch
from protocol.links import FileSourceLink, detect_file_kind
from protocol.links.base import Chunk
from protocol.ubx import (
    UbxDecoder,
    UbxEpochs,
    UbxSplitter,
    as_receiver_rates_it,
    frame,
    outside_masks,
)
from protocol.ubx.encode import (
    cfg_msg,
    cfg_nav5,
    cfg_prt_uart1,
    cfg_rate,
    encode_nav_pvt,
    itow_ms,
    quantise_nav_pvt,
)
from protocol.ubx.geoid import GEOID_CM, geoid_separation_m
from protocol.ubx.layouts import layout
from tests.support.gpsd import chk_sentences_and_fixes

NAV = ("NAV-PVT", "NAV-POSLLH", "NAV-VELNED", "NAV-SOL", "NAV-STATUS", "NAV-DOP",
       "NAV-TIMEUTC", "NAV-TIMEGPS", "HNR-PVT")


def ubx_files(data_dir: Path) -> list[Path]:
    return sorted(p for p in (data_dir / "ubx").iterdir()
                  if p.suffix in (".log", ".ubx") and not p.name.startswith("LICENSE"))


def decode(data: bytes, chunk: int = 4096) -> tuple[UbxDecoder, list]:
    dec = UbxDecoder("t")
    out = [o for i in range(0, len(data), chunk) for o in dec.feed(data[i:i + chunk])]
    return dec, out + dec.flush()


def test_layouts_read_what_pyubx2_reads(data_dir: Path) -> None:
    """Every navigation message of the real captures: our struct layout (compiled from
    pyubx2's table) gives pyubx2's own parse, field for field, scales applied."""
    from pyubx2 import ubxtypes_get

    seen = set()
    for path in ubx_files(data_dir):
        with path.open("rb") as f:
            for raw, msg in UBXReader(f, protfilter=2, quitonerror=0):
                if msg is None or msg.identity not in NAV:
                    continue
                seen.add(msg.identity)
                values = layout(msg.identity).unpack(raw[6:-2])
                table = ubxtypes_get.UBX_PAYLOADS_GET[msg.identity]
                for name, v in values.items():
                    if name.startswith("reserved"):
                        continue
                    spec = table.get(name)
                    scale = spec[1] if isinstance(spec, tuple) and isinstance(
                        spec[1], float) else 1.0
                    assert getattr(msg, name) == pytest.approx(v * scale, rel=1e-12,
                                                               abs=1e-12), (msg.identity, name)
    assert {"NAV-PVT", "NAV-POSLLH", "NAV-VELNED", "NAV-SOL", "HNR-PVT"} <= seen


def test_configuration_commands_are_pyubx2s_bytes() -> None:
    """The start-up commands, byte for byte as pyubx2's builder serialises them."""
    assert cfg_prt_uart1(115200) == UBXMessage(
        "CFG", "CFG-PRT", SET, portID=1, charLen=3, parity=4, nStopBits=0, reserved2=16,
        baudRate=115200, inUBX=1, inNMEA=1, outUBX=1).serialize()
    assert cfg_rate(100) == UBXMessage("CFG", "CFG-RATE", SET, measRate=100, navRate=1,
                                       timeRef=1).serialize()
    assert cfg_msg(0x01, 0x07, 1) == UBXMessage("CFG", "CFG-MSG", SET, msgClass=1, msgID=7,
                                                rateUART1=1).serialize()
    assert cfg_nav5() == UBXMessage("CFG", "CFG-NAV5", SET, dyn=1, dynModel=6).serialize()


epochs = st.builds(
    Epoch,
    time_utc_s=st.floats(1.6e9, 2.5e9),
    lat_deg=st.floats(-89.9, 89.9), lon_deg=st.floats(-179.9, 179.9),
    alt_msl_m=st.floats(-400.0, 40_000.0), geoid_sep_m=st.floats(-100.0, 90.0),
    speed_ms=st.floats(0.0, 300.0), course_deg=st.floats(0.0, 359.99),
    climb_ms=st.floats(-80.0, 40.0), sats=st.integers(4, 60),
    pdop=st.floats(0.5, 50.0), h_acc_m=st.floats(0.01, 1000.0),
    v_acc_m=st.floats(0.01, 1000.0), vel_acc_ms=st.floats(0.01, 20.0), fix_mode=st.just(3)
).filter(lambda e: (round(e.lat_deg * 1e7), round(e.lon_deg * 1e7)) != (0, 0))  # no 0 N 0 E


@settings(max_examples=60, deadline=None)
@given(epochs)
def test_nav_pvt_round_trip_through_pyubx2(ep: Epoch) -> None:
    """What we write, pyubx2 reads with its checksum check on and the same values; what we
    read back is the epoch at NAV-PVT's resolution (1e-7 deg, mm, mm/s, ns)."""
    raw = encode_nav_pvt(ep, itow_ms(ep.time_utc_s))
    _, msg = UBXReader(io.BytesIO(raw), protfilter=2, quitonerror=2, validate=1).read()
    assert msg.identity == "NAV-PVT" and msg.fixType == 3 and msg.gnssFixOk == 1
    assert msg.lat == pytest.approx(ep.lat_deg, abs=5.1e-8)
    assert msg.hMSL == round(ep.alt_msl_m * 1000) and msg.velD == round(-ep.climb_ms * 1000)
    q = quantise_nav_pvt(ep, itow_ms(ep.time_utc_s))
    assert q.lat_deg == pytest.approx(ep.lat_deg, abs=5.1e-8)
    assert q.alt_msl_m == pytest.approx(ep.alt_msl_m, abs=5.1e-4)
    assert q.climb_ms == pytest.approx(ep.climb_ms, abs=5.1e-4)
    assert q.vel_e_ms == pytest.approx(ep.vel_e_ms, abs=5.1e-4)
    assert q.vel_n_ms == pytest.approx(ep.vel_n_ms, abs=5.1e-4)
    assert q.time_utc_s == pytest.approx(ep.time_utc_s, abs=1e-6)
    assert q.geoid_sep_m == pytest.approx(ep.geoid_sep_m, abs=1.1e-3)
    assert q.h_acc_m == pytest.approx(ep.h_acc_m, abs=5.1e-4) and q.sats == ep.sats
    dec, out = decode(raw)
    assert out == [dataclasses.replace(q, source="t")] and dec.counters.errors == 0


@settings(max_examples=40, deadline=None)
@given(st.binary(max_size=400), st.integers(1, 97), st.integers(0, 3))
def test_splitter_finds_frames_in_any_chunking_and_mix(junk: bytes, chunk: int, k: int) -> None:
    """Frames between NMEA text and noise come out whole, in order, whatever the chunking;
    the text reaches the NMEA side; a frame with a broken checksum is counted and dropped."""
    good = [frame(0x01, 0x07, bytes(range(92))), frame(0x05, 0x01, b"\x06\x08")]
    bad = bytearray(frame(0x01, 0x02, bytes(28)))
    bad[-1] ^= 0xFF
    text = b"$GPGGA,,,,,,0,,,,,,,,*66\r\n"
    parts = [text, good[0], junk.replace(b"\xb5", b"b"), bytes(bad), good[1], text]
    data = b"".join(parts[k:] + parts[:k])
    sp = UbxSplitter()
    pieces = [p for i in range(0, len(data), chunk) for p in sp.feed(data[i:i + chunk])]
    pieces += sp.flush()
    assert [p.raw for p in pieces if not isinstance(p, bytes)] == [
        g for g in (parts[k:] + parts[:k]) if g in good]
    other = b"".join(p for p in pieces if isinstance(p, bytes))
    assert other.count(text) == 2
    assert sp.counters.bad_checksum == 1 and sp.buffered == 0


def test_damaged_captures_count_what_pyubx2_refuses(data_dir: Path) -> None:
    """pyubx2's deliberately broken captures: the frames whose checksum pyubx2 refuses are
    the ones we count as bad, and the rest decode."""
    for name, bad in (("pygpsdata-BADCK2.log", 2), ("pygpsdata-MIXED3BADCK.log", 1)):
        data = (data_dir / "ubx" / name).read_bytes()
        dec, out = decode(data, chunk=13)
        assert dec.counters.splitter.bad_checksum == bad
        ok = 0
        for raw, _ in UBXReader(io.BytesIO(data), protfilter=2, quitonerror=0, validate=0):
            if raw is not None:
                try:
                    UBXReader.parse(raw, validate=1)
                    ok += 1
                except Exception:  # noqa: BLE001 - pyubx2's checksum error
                    pass
        assert dec.counters.splitter.frames == ok
        assert any(isinstance(e, Epoch) and e.has_position for e in out)


def test_fixes_match_gpsd_on_the_real_ubx_captures(data_dir: Path) -> None:
    """Every fix gpsd 3.22 reports for tests/data/ubx (recorded with gpsfake), we have: same
    time of day, mode, position (1e-7 deg) and MSL altitude (1 cm)."""
    ref = json.loads((data_dir / "ubx" / "gpsd-3.22-fixes.json").read_text())["captures"]
    total = matched = 0
    for path in ubx_files(data_dir):
        _, out = decode(path.read_bytes())
        ours = {f"{int(e.tod_s // 3600):02d}:{int(e.tod_s % 3600 // 60):02d}:"
                f"{e.tod_s % 60:06.3f}": e for e in out
                if isinstance(e, Epoch) and e.tod_s is not None and e.has_position}
        for t, fix in ref[path.name]["fixes"].items():
            total += 1
            e = ours.get(t)
            assert e is not None, (path.name, t)
            assert e.fix_mode == fix["mode"]
            assert abs(e.lat_deg - fix["lat"]) <= 1e-7 and abs(e.lon_deg - fix["lon"]) <= 1e-7
            if fix["mode"] == 3:
                assert abs(e.alt_msl_m - fix["altMSL"]) <= 0.01
            matched += 1
    assert (matched, total) == (44, 44)


def _strip_header(path: Path) -> bytes:
    """A gpsd capture without its ``#`` header (what gpsfake plays)."""
    lines = path.read_bytes().splitlines(keepends=True)
    while lines[0].startswith(b"#"):
        lines.pop(0)
    return b"".join(lines)


def _gpsd_capture(data_dir: Path, name: str) -> tuple[UbxDecoder, list[Epoch], dict[str, dict]]:
    """The decoder, our epochs of a gpsd capture, and its .log.chk's fixes by time."""
    path = data_dir / "gpsd" / f"{name}.log"
    dec, out = decode(_strip_header(path))
    _, fixes = chk_sentences_and_fixes(path.with_suffix(".log.chk"))
    return dec, [e for e in out if isinstance(e, Epoch)], fixes


@pytest.mark.parametrize("name", ["ublox-neo-m8n", "ublox-zed-f9p-rtk"])
def test_fixes_match_gpsd_chk_on_gpsd_ubx_captures(data_dir: Path, name: str) -> None:
    """gpsd's own u-blox regression captures (binary UBX, NAV-PVT + NAV-EOE) against the
    newer gpsd's .log.chk: every fix, same mode and position."""
    _, out, fixes = _gpsd_capture(data_dir, name)
    ours = {round(e.tod_s, 3): e for e in out if e.tod_s is not None and e.has_position}
    assert len(fixes) >= 9
    for t, tpv in fixes.items():
        h, m, s = int(t[11:13]), int(t[14:16]), float(t[17:23])
        e = ours[round(h * 3600 + m * 60 + s, 3)]
        assert e.fix_mode == tpv["mode"]
        assert abs(e.lat_deg - tpv["lat"]) <= 1e-7 and abs(e.lon_deg - tpv["lon"]) <= 1e-7


def test_legacy_messages_and_mixed_nmea(data_dir: Path) -> None:
    """pygpsdata-MIXED.log (NAV-PVT, POSLLH, VELNED, SOL, STATUS, DOP, TIMEGPS and NMEA $GNTXT):
    one epoch per navigation solution; the same solution from POSLLH + VELNED alone, or from
    NAV-SOL's ECEF, agrees with NAV-PVT's."""
    data = (data_dir / "ubx" / "pygpsdata-MIXED.log").read_bytes()
    dec, out = decode(data)
    eps = [e for e in out if isinstance(e, Epoch)]
    assert len(eps) == 39 and all(e.has_position for e in eps)
    assert dec.counters.nmea.framer.sentences == 8 and dec.counters.errors == 0
    # keep only POSLLH + VELNED + STATUS (older receivers), then only NAV-SOL
    sp = UbxSplitter()
    frames = [p for p in sp.feed(data) if not isinstance(p, bytes)]
    for keep in ({(1, 2), (1, 0x12), (1, 3)}, {(1, 6)}):
        legacy = b"".join(f.raw for f in frames if f.key in keep)
        _, sub = decode(legacy)
        ref = {round(e.time_utc_s or 0): e for e in eps}
        got = [e for e in sub if isinstance(e, Epoch) and e.has_position]
        assert got
        for e in got:
            r = ref[round(e.time_utc_s)] if e.time_utc_s is not None else None
            if r is None:
                continue
            assert math.dist((e.lat_deg, e.lon_deg), (r.lat_deg, r.lon_deg)) < 2e-6
            assert math.hypot(e.vel_e_ms - r.vel_e_ms, e.vel_n_ms - r.vel_n_ms) < 0.02


def test_stream_and_file_detection(data_dir: Path, tmp_path: Path) -> None:
    """A UBX stream is told from NMEA and MAVLink by its first checksum-valid frame; a UBX
    capture is a file source timed by the GPS time of week of its NAV frames."""
    path = data_dir / "ubx" / "pygpsdata-MIXED.log"
    data = path.read_bytes()
    assert detect_stream_kind(data[data.index(b"\xb5b"):][:300]) == "ubx"
    assert detect_file_kind(path) == "ubx"
    link = FileSourceLink(path, timing="fast")
    chunks = []
    while not link.eof:
        chunks += link.read(0.0)
    assert b"".join(c.data for c in chunks) == data
    times = [c.rx_time_s for c in chunks]
    assert len(chunks) == 39 and times == sorted(times) and times[0] == 473613.0
    td = TelemetryDecoder("f")
    out = [o for c in chunks for o in td.feed(c.data, c.rx_time_s)] + td.flush()
    assert sum(isinstance(o, Epoch) for o in out) == 39


def _tod_key(t_iso: str) -> float:
    return round(int(t_iso[11:13]) * 3600 + int(t_iso[14:16]) * 60 + float(t_iso[17:23]), 3)


def test_nav_sol_heights_become_msl_through_gpsds_geoid(data_dir: Path) -> None:
    """A u-blox timing receiver printing NAV-SOL alone (ECEF: a height above the ellipsoid,
    none above MSL): every fix of gpsd's .log.chk is ours in 3-D, position within 1e-7 deg,
    MSL altitude within 1 cm and geoid separation within its print (1 mm) of gpsd's."""
    dec, eps, fixes = _gpsd_capture(data_dir, "ublox-neo-m8t-s")
    ours = {round(e.tod_s, 3): e for e in eps if e.has_position}
    assert len(fixes) == 29
    for t, tpv in fixes.items():
        e = ours[_tod_key(t)]
        assert e.fix_mode == tpv["mode"] == 3 and e.sentences[0] == "NAV-SOL"
        assert abs(e.lat_deg - tpv["lat"]) <= 1e-7 and abs(e.lon_deg - tpv["lon"]) <= 1e-7
        assert abs(e.alt_msl_m - tpv["altMSL"]) <= 0.01
        assert abs(e.geoid_sep_m - tpv["geoidSep"]) <= 0.0006
        assert geoid_separation_m(tpv["lat"], tpv["lon"]) == pytest.approx(tpv["geoidSep"],
                                                                           abs=0.0006)


def test_geoid_grid_nodes_cells_and_domain() -> None:
    """The grid's nodes are gpsd's table (cm); between them the value is bilinear, so a
    cell's centre is the mean of its corners; outside [-90, 90] x [-180, 180] it refuses."""
    assert len(GEOID_CM) == 37 and {len(r) for r in GEOID_CM} == {73}
    assert geoid_separation_m(0.0, 0.0) == GEOID_CM[18][36] / 100 == 17.23
    assert geoid_separation_m(-90.0, 12.3) == -30.15  # the pole row is constant
    assert geoid_separation_m(90.0, 180.0) == GEOID_CM[36][72] / 100
    corners = (GEOID_CM[28][37], GEOID_CM[28][38], GEOID_CM[29][37], GEOID_CM[29][38])
    assert geoid_separation_m(52.5, 7.5) == pytest.approx(sum(corners) / 400, abs=1e-9)
    for lat, lon in ((90.5, 0.0), (0.0, -180.1), (math.nan, 0.0)):
        with pytest.raises(ValueError):
            geoid_separation_m(lat, lon)


@settings(max_examples=200, deadline=None)
@given(st.floats(-90, 90), st.floats(-180, 180))
def test_geoid_between_its_corners(lat: float, lon: float) -> None:
    """Bilinear: never outside the range of the four nodes around the point."""
    i, j = min(int((lat + 90) // 5), 36), min(int((lon + 180) // 5), 72)
    near = [GEOID_CM[a][b] / 100 for a in {i, min(i + 1, 36)} for b in {j, min(j + 1, 72)}]
    assert min(near) - 1e-9 <= geoid_separation_m(lat, lon) <= max(near) + 1e-9


def test_fixes_outside_the_receivers_masks_are_kept_marked(data_dir: Path) -> None:
    """gpsd reports the NAV-PVT fixes whose gnssFixOK is clear (3-4 satellites); so do we,
    with fix_quality 0 and the receiver's accuracies; the station's track takes them as no
    fix (what the receiver's NMEA would say), and shows them as rejected."""
    dec, eps, fixes = _gpsd_capture(data_dir, "ublox-glo-tail")
    ours = {round(e.tod_s, 3): e for e in eps if e.has_position}
    assert len(fixes) == 54
    for t, tpv in fixes.items():
        e = ours[_tod_key(t)]
        assert e.fix_mode == tpv["mode"]
        assert abs(e.lat_deg - tpv["lat"]) <= 1e-7 and abs(e.lon_deg - tpv["lon"]) <= 1e-7
        if tpv["mode"] == 3:
            assert abs(e.alt_msl_m - tpv["altMSL"]) <= 0.01
    masked = [e for e in eps if outside_masks(e)]
    assert len(masked) == dec.counters.ubx.epochs_outside_masks == 38
    assert all(e.fix_quality == 0 and e.h_acc_m >= 20 for e in masked)
    void = as_receiver_rates_it(masked[0])
    assert (void.fix_mode, void.lat_deg, void.alt_msl_m, void.speed_ms) == (1, None, None, None)
    assert void.time_utc_s == masked[0].time_utc_s and void.sats == masked[0].sats
    station = Station(clock=VirtualClock())
    ups = station.feed(Chunk(_strip_header(data_dir / "gpsd" / "ublox-glo-tail.log"), 0.0))
    ups += station.finish()
    kinds = Counter((u.kind, u.reason) for u in ups if u.epoch is not None)
    assert kinds[("rejected", "outside_receiver_masks")] == 38
    assert kinds[("fix", "")] == 16
    (sonde,) = station.sondes.values()
    assert sonde.track.counters["fixes"] == 16 and sonde.fixes_outside_masks == 38
    assert f"sonde {sonde.id}: 38 fixes outside the receiver's DOP and accuracy masks (UBX " \
           "fix-OK clear) taken as no fix" in warnings_for(station)


def test_week_and_leap_seconds_learned_from_every_epoch(data_dir: Path) -> None:
    """A 2007 LEA-4T: three epochs with NAV-TIMEUTC (their UTC used) and NAV-TIMEGPS (leapS
    14), then one of NAV-SOL alone, whose UTC comes from its week and time of week minus
    those 14 s. The .chk's fixes are ours but the first, which gpsd stamped before it had
    read leapS: with its default 18 s, 4 s early."""
    dec, eps, fixes = _gpsd_capture(data_dir, "ublox-aek-4t")
    assert [round(e.tod_s, 3) for e in eps] == [83483.999, 83484.999, 83485.999, 83486.999]
    assert eps[-1].sentences == ("NAV-SOL",) and eps[-1].has_position
    ours = {round(e.tod_s, 3): e for e in eps}
    keys = sorted(_tod_key(t) for t in fixes)
    assert keys[0] == 83483.999 - 4 and keys[1:] == [83484.999, 83485.999, 83486.999]
    for t, tpv in fixes.items():
        if _tod_key(t) in ours:
            e = ours[_tod_key(t)]
            assert abs(e.lat_deg - tpv["lat"]) <= 1e-7 and abs(e.alt_msl_m - tpv["altMSL"]) < 0.01


def test_hnr_pvt_does_not_split_the_nav_epoch_it_interleaves(data_dir: Path) -> None:
    """A NEO-M8L prints each NAV-PVT after the next few HNR-PVTs (10 Hz): the NAV epoch
    stays whole (NAV-PVT, NAV-DOP, NAV-TIMEGPS), each HNR-PVT is an epoch at once, and every
    fix of gpsd's .log.chk is ours."""
    dec, eps, fixes = _gpsd_capture(data_dir, "ublox-neo-m8l-head")
    nav = [e for e in eps if "NAV-DOP" in e.sentences]
    assert len(nav) == 4 and all(e.sentences == ("NAV-PVT", "NAV-DOP", "NAV-TIMEGPS")
                                 and e.is_3d for e in nav)
    assert all(e.sentences == ("HNR-PVT",) for e in eps if e not in nav)
    assert all(e.has_position for e in eps)
    ours: dict[float, list] = {}
    for e in eps:
        ours.setdefault(round(e.tod_s, 3), []).append(e)
    assert len(fixes) == 35  # distinct times (gpsd reports the NAV instants twice)
    for t, tpv in fixes.items():
        assert any(abs(e.lat_deg - tpv["lat"]) <= 1e-7 and abs(e.lon_deg - tpv["lon"]) <= 1e-7
                   for e in ours[_tod_key(t)])
    # each HNR-PVT frame gives its epoch in the same call
    sp = UbxSplitter()
    ue = UbxEpochs()
    hnr = [f for f in sp.feed(_strip_header(data_dir / "gpsd" / "ublox-neo-m8l-head.log"))
           if not isinstance(f, bytes)]
    assert all(len(ue.frame(f)) >= 1 for f in hnr if f.key == (0x28, 0x00))


@pytest.mark.parametrize(("fix_ok", "diff", "carr", "quality"), [
    (1, 0, 0, 1), (1, 1, 0, 2), (1, 1, 1, 5), (1, 1, 2, 4), (0, 1, 2, 0)])
def test_nav_pvt_solution_kind_becomes_the_gga_quality(fix_ok: int, diff: int, carr: int,
                                                       quality: int) -> None:
    """NAV-PVT's flags (u-blox 8 protocol spec UBX-13003221, UBX-NAV-PVT: gnssFixOK, diffSoln,
    carrSoln 0 none / 1 float / 2 fixed) as the GGA fix quality its receiver would print (the
    same spec's NMEA GGA table and NMEA 0183 v4.10: 1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float;
    0 = invalid, the fix outside the receiver's masks). The frame is pyubx2's."""
    raw = UBXMessage(
        "NAV", "NAV-PVT", GET, iTOW=235_818_000, year=2024, month=8, day=11, hour=17, min=30,
        second=0, validDate=1, validTime=1, fullyResolved=1, fixType=3, gnssFixOk=fix_ok,
        diffSoln=diff, carrSoln=carr, numSV=12, lon=11.5, lat=48.1, height=950_000,
        hMSL=900_000, hAcc=1000, vAcc=2000, velN=1000, velE=2000, velD=-500, gSpeed=2236,
        sAcc=100, pDOP=1.5).serialize()
    dec, out = decode(raw)
    assert len(out) == 1 and dec.counters.errors == 0
    e = out[0]
    assert e.fix_quality == quality
    assert e.lat_deg == pytest.approx(48.1, abs=1e-7) and e.alt_msl_m == pytest.approx(900.0)
    assert outside_masks(e) == (fix_ok == 0)
