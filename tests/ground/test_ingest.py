"""Ingest: per-stream kind detection, decoders, sonde keys, counters (real captures too)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground.ingest import (
    KIND_AVAPS,
    UNNAMED_NMEA_SONDE,
    UNNAMED_UBX_SONDE,
    AvapsStreamDecoder,
    Ingest,
    detect_kind,
)
from ground.sources.avaps import read_dfile
from ground.sources.files import detect_source_file, open_source
from ground.synthetic import FlightPlan, fly, mavlink_chunks, nmea_chunks
from physics.wind import ConstantWind
from protocol.epoch import Epoch
from protocol.links.base import Chunk
from protocol.telemetry import SondeEvent

DROP = "D20240811_173334.4"


@pytest.fixture(scope="module")
def flight():
    plan = FlightPlan(release_alt_msl_m=600.0, pre_release_s=5.0, on_ground_s=5.0)
    return fly(plan, ConstantWind(3.0, -2.0), rng=np.random.default_rng(3))


def _epochs(items):
    return [i for i in items if isinstance(i.obj, Epoch)]


def test_nmea_per_peer_sondes(flight) -> None:
    # docs/design.md: NMEA carries no sonde id, so each peer is one sonde
    ing = Ingest()
    a = nmea_chunks(flight, peer="127.0.0.1:40001")
    b = nmea_chunks(flight, peer="127.0.0.1:40002")
    items = []
    for ca, cb in zip(a, b, strict=True):
        items += ing.feed(ca) + ing.feed(cb)
    items += ing.flush()
    eps = _epochs(items)
    assert {i.sonde for i in eps} == {"127.0.0.1:40001", "127.0.0.1:40002"}
    assert all(i.kind == "nmea" for i in eps)
    # one epoch per encoded epoch and per sonde, in order (the receiver's cycle is learnt)
    assert len(eps) == 2 * len(flight.epochs)
    snap = ing.snapshot()
    assert snap["link"]["peers"]["127.0.0.1:40001"]["chunks"] == len(a)
    assert snap["decoders"]["127.0.0.1:40002"]["kind"] == "nmea"
    assert snap["decoders"]["127.0.0.1:40002"]["rejected_frames"] == 0


def test_nmea_without_peer_name(flight) -> None:
    ing = Ingest()
    items = []
    for c in nmea_chunks(flight):
        items += ing.feed(c)
    assert {i.sonde for i in _epochs(items)} == {UNNAMED_NMEA_SONDE}


def test_ubx_without_peer_name_is_named_ubx(data_dir) -> None:
    """A file of a u-blox receiver's UBX (pyubx2's NAV capture, tests/data/SOURCES.md) is a
    sonde named ``ubx``, not ``nmea``; a stream whose first telemetry is NMEA keeps
    ``nmea`` whatever follows (one name per stream, settled at its start)."""
    data = (data_dir / "ubx" / "pygpsdata-NAV.log").read_bytes()
    ing = Ingest()
    eps = _epochs(ing.feed(Chunk(data, 1.0, "")) + ing.flush())
    assert eps and {i.sonde for i in eps} == {UNNAMED_UBX_SONDE} and UNNAMED_UBX_SONDE == "ubx"
    assert ing.snapshot()["decoders"][""]["kind"] == "ubx"
    ing = Ingest()
    gga = b"$GPGGA,120000.00,3500.0000,N,07900.0000,W,1,08,0.9,600.0,M,-33.0,M,,*5F\r\n"
    eps = _epochs(ing.feed(Chunk(gga + data, 1.0, "")) + ing.flush())
    assert {i.sonde for i in eps} == {UNNAMED_NMEA_SONDE}


def test_mavlink_sondes_by_system_id_across_peers(flight) -> None:
    # MAVLink: the system id names the sonde, whichever peer it comes from
    ing = Ingest()
    items = []
    for c in mavlink_chunks(flight, 3, peer="p1") + mavlink_chunks(flight, 4, peer="p2"):
        items += ing.feed(c)
    items += ing.flush()
    eps = _epochs(items)
    assert {i.sonde for i in eps} == {"3", "4"}
    assert sum(1 for i in eps if i.sonde == "3") == len(flight.epochs)
    # GLOBAL_POSITION_INT merged: the climb rate arrives (GPS_RAW_INT has none)
    assert all(i.obj.climb_ms is not None for i in eps)
    assert ing.rejected_frames_of("3") == 0


def test_garbage_is_counted_not_raised() -> None:
    rng = np.random.default_rng(5)
    ing = Ingest()
    items = []
    for _ in range(20):
        items += ing.feed(Chunk(bytes(rng.integers(0, 256, 2000, dtype=np.uint8)), 0.0, "x"))
    items += ing.flush()
    assert _epochs(items) == []
    dec = ing.streams["x"]
    # probe bytes beyond the probe limit are dropped and counted, or the decoder counts them
    assert dec.undetected_bytes > 0 or dec.kind is not None
    assert ing.counters["bytes"] == 40000


def test_max_streams_refuses_extra_peers(flight) -> None:
    ing = Ingest(max_streams=2)
    c = nmea_chunks(flight)[0]
    for peer in ("a", "b", "c", "d"):
        ing.feed(Chunk(c.data, c.rx_time_s, peer))
    assert set(ing.streams) == {"a", "b"}
    assert ing.counters["streams_refused"] == 2
    assert ing.counters["bytes_refused"] == 2 * len(c.data)


def test_detect_kind_avaps_first(data_dir: Path) -> None:
    head = (data_dir / "dropsonde" / DROP).read_bytes()[:4096]
    assert detect_kind(head) == KIND_AVAPS
    nmea = (data_dir / "gpsd" / "ublox-lea-4h.log").read_bytes()
    assert detect_kind(nmea) == "nmea"


def test_avaps_stream_equals_file_reader(data_dir: Path) -> None:
    # the streaming decoder over the whole file in 1000-byte chunks gives exactly the epochs
    # of helper E's whole-file reader (ground.sources.avaps.read_dfile)
    path = data_dir / "dropsonde" / DROP
    data = path.read_bytes()
    dec = AvapsStreamDecoder()
    out = []
    for i in range(0, len(data), 1000):
        out += dec.feed(data[i:i + 1000], 1.0)
    out += dec.flush()
    eps = [o for o in out if isinstance(o, Epoch)]
    ref = read_dfile(path).epochs
    assert [(e.time_utc_s, e.lat_deg, e.alt_msl_m, e.speed_ms) for e in eps] == \
        [(e.time_utc_s, e.lat_deg, e.alt_msl_m, e.speed_ms) for e in ref]
    # the LAU header (17:33:34.50, the file's own line) becomes a reported release
    ev = [o for o in out if isinstance(o, SondeEvent)]
    assert len(ev) == 1 and ev[0].kind == "release"
    assert ev[0].time_utc_s == pytest.approx(1723397614.5)
    assert dec.rejected_frames() == 0


@settings(max_examples=40, deadline=None)
@given(cuts=st.lists(st.integers(min_value=1, max_value=20000), min_size=1, max_size=30))
def test_avaps_chunking_does_not_matter(data_dir_static, cuts) -> None:
    data = data_dir_static
    whole = AvapsStreamDecoder()
    ref = whole.feed(data, 0.0) + whole.flush()
    dec = AvapsStreamDecoder()
    out, pos = [], 0
    for c in sorted(set(cuts)):
        if c >= len(data):
            break
        out += dec.feed(data[pos:c], 0.0)
        pos = c
    out += dec.feed(data[pos:], 0.0) + dec.flush()
    assert out == ref


@pytest.fixture(scope="module")
def data_dir_static(data_dir: Path) -> bytes:
    # the first 20 kB of a real D-file: headers, P and S lines
    return (data_dir / "dropsonde" / DROP).read_bytes()[:20000]


def test_avaps_damaged_lines_counted() -> None:
    dec = AvapsStreamDecoder()
    good = (b"AVAPS-D04 S00 234150007 240811 173335.00  148.15 -49.30  30.39 199.54 204.36 "
            b"-17.72  -24.642461  11.039162 99999.00   7  30.39 999.00   7  4.87 14496.38\n")
    bad = good.replace(b"-17.72", b"-1x.72")       # a corrupted number
    cut = good[:60] + b"\n"                         # a cut line
    out = dec.feed(good + bad + cut + b"\xff\xfe garbage\n", 5.0)
    assert len(out) == 1 and out[0].rx_time_s == 5.0
    c = dec.counters
    assert c["bad_number"] == 1 and c["bad_field_count"] == 1 and c["not_avaps"] == 1
    assert dec.rejected_frames() == 3


@pytest.mark.parametrize("name, kind", [
    ("dropsonde/D20240811_173334.4", "avaps"),
    ("gpsd/ublox-lea-4h.log", "nmea"),           # gpsd capture with '#' comments
    ("gpsd/hp58534a.log", "nmea"),               # NMEA text without checksums
    ("mavlink/ardusub_small.tlog", "tlog"),
])
def test_source_file_kinds(data_dir: Path, name: str, kind: str) -> None:
    assert detect_source_file(data_dir / name) == kind


def test_raw_mavlink_and_rawlog_files(tmp_path: Path, flight) -> None:
    raw = tmp_path / "stream.bin"
    raw.write_bytes(b"".join(c.data for c in mavlink_chunks(flight, 9)))
    assert detect_source_file(raw) == "mavlink"
    from protocol.rawlog import RawLogWriter

    rl = tmp_path / "x.cwlog"
    with RawLogWriter(rl) as w:
        w.append(Chunk(b"$GPGGA", 1.0, "p"))
    assert detect_source_file(rl) == "rawlog"
    link, kind = open_source(str(raw))
    assert kind == "mavlink"
    link.close()


def test_open_source_refuses_empty_file(tmp_path: Path) -> None:
    from ground.errors import GroundError

    p = tmp_path / "empty.log"
    p.write_bytes(b"")
    with pytest.raises(GroundError, match="empty"):
        open_source(str(p))
    with pytest.raises(GroundError, match="does not exist"):
        open_source(str(tmp_path / "nope.log"))
