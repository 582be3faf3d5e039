"""MAVLink stream decoding: resync in garbage, counters, sequence gaps, bounded memory.

The frame format (MAVLink developer guide "Packet serialization"): v2 = FD len incompat compat
seq sys comp msgid(3) payload crc(2) [+13 signature]; CRC-16/MCRF4XX over all but the magic,
plus the message's crc_extra. pymavlink is the independent reference for which frames are
valid (its ``decode`` checks the same CRC).
"""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from protocol.epoch import Epoch
from protocol.mavlink import MavlinkDecoder, MavlinkEncoder
from protocol.mavlink.framer import MAX_FRAME_LEN, MavlinkFramer
from protocol.telemetry import SondeEvent

EPOCH = Epoch(time_utc_s=1_765_700_000.0, fix_mode=3, fix_quality=1, lat_deg=48.1,
              lon_deg=11.5, alt_msl_m=900.0, climb_ms=-7.5, speed_ms=6.0, course_deg=45.0)


def events_stream(n: int, system_id: int = 3) -> list[bytes]:
    enc = MavlinkEncoder(system_id)
    return [enc.encode_event(SondeEvent(str(system_id), "other", f"msg {i}")) for i in range(n)]


def test_frames_in_garbage_all_recovered_where_pymavlink_loses_some() -> None:
    rnd = random.Random(1)
    frames = events_stream(300)
    data = b"".join(rnd.randbytes(rnd.randrange(0, 60)) + f for f in frames)
    dec = MavlinkDecoder()
    out = [o for k in range(0, len(data), 97) for o in dec.feed(data[k:k + 97])] + dec.flush()
    assert [o.text for o in out] == [f"msg {i}" for i in range(300)]
    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True
    theirs = [m for m in mav.parse_buffer(data) or [] if m.get_type() == "STATUSTEXT"]
    # pymavlink's robust parser trusts the length after a stray magic byte (framer.py)
    assert len(theirs) < 300


def test_chunking_does_not_change_the_result() -> None:
    enc = MavlinkEncoder(8)
    data = b"".join(enc.encode_heartbeat("descent") + enc.encode_epoch(EPOCH)
                    for _ in range(20))
    whole = MavlinkDecoder()
    ref = whole.feed(data) + whole.flush()
    bytewise = MavlinkDecoder()
    got = [o for b in data for o in bytewise.feed(bytes((b,)))] + bytewise.flush()
    assert got == ref and len(ref) == 20
    assert all(e.climb_ms == -7.5 and e.sentences[-1] == "GLOBAL_POSITION_INT" for e in ref)
    assert whole.counters == bytewise.counters


def test_unknown_id_dropped_and_counted_where_pymavlink_returns_it() -> None:
    frame = bytearray(events_stream(1)[0])
    frame[7:10] = (11000).to_bytes(3, "little")  # an id the common dialect does not define
    good = events_stream(1)[0]
    dec = MavlinkDecoder()
    out = dec.feed(bytes(frame) + good) + dec.flush()
    assert len(out) == 1 and dec.counters["unknown_id"] == 1
    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True
    assert [m.get_type() for m in mav.parse_buffer(bytes(frame))] == ["UNKNOWN_11000"]


def test_corrupted_frame_counts_once_as_bad_crc() -> None:
    enc = MavlinkEncoder(5)
    frames = [enc.encode_event(SondeEvent("5", "other", "x" * 40)) for _ in range(3)]
    bad = bytearray(frames[1])
    bad[20] ^= 0x10
    dec = MavlinkDecoder()
    out = dec.feed(frames[0] + bytes(bad) + frames[2]) + dec.flush()
    assert len(out) == 2 and dec.counters["bad_crc"] == 1
    assert dec.counters["lost"] == 1 and dec.per_system[5].lost == 1  # its seq never arrived


def test_sequence_gaps_duplicates_and_reordering() -> None:
    frames = events_stream(10, system_id=9)
    order = [0, 1, 1, 2, 5, 4, 6, 9]  # 1 duplicated, 3 lost, 4 late, 7-8 lost
    dec = MavlinkDecoder()
    out = dec.feed(b"".join(frames[i] for i in order)) + dec.flush()
    assert [o.text for o in out] == [f"msg {i}" for i in (0, 1, 2, 5, 4, 6, 9)]
    s = dec.per_system[9]
    assert (s.duplicates, s.lost, s.out_of_order, s.frames) == (1, 2 + 2, 1, 7)
    assert dec.counters["duplicates"] == 1 and dec.counters["lost"] == 4


def test_interleaved_senders_merge_their_own_positions() -> None:
    a, b = MavlinkEncoder(1), MavlinkEncoder(2)
    ea = EPOCH
    eb = Epoch(**{**{f: getattr(EPOCH, f) for f in EPOCH.__dataclass_fields__},
                  "lat_deg": 10.0, "climb_ms": -3.0})
    fa, fb = a.encode_epoch(ea), b.encode_epoch(eb)
    # a's GPS_RAW_INT, b's GPS_RAW_INT, a's GLOBAL_POSITION_INT, b's GLOBAL_POSITION_INT
    na, nb = 12 + fa[1], 12 + fb[1]
    dec = MavlinkDecoder()
    out = dec.feed(fa[:na] + fb[:nb] + fa[na:] + fb[nb:]) + dec.flush()
    assert {(o.source, o.climb_ms) for o in out} == {("1", -7.5), ("2", -3.0)}
    assert dec.counters["gpi_unmatched"] == 0


def test_unmatched_global_position_is_not_merged() -> None:
    enc = MavlinkEncoder(4)
    raw = enc.encode_epoch(Epoch(**{**{f: getattr(EPOCH, f) for f in
                                       EPOCH.__dataclass_fields__}, "climb_ms": None}))
    other = enc.encode_epoch(Epoch(**{**{f: getattr(EPOCH, f) for f in
                                         EPOCH.__dataclass_fields__}, "lat_deg": 48.2}))
    gpi_other = other[12 + other[1]:]
    dec = MavlinkDecoder()
    out = dec.feed(raw + gpi_other) + dec.flush()
    assert len(out) == 1 and out[0].climb_ms is None and out[0].lat_deg == 48.1
    assert dec.counters["gpi_unmatched"] == 1


def test_mavlink1_frames_are_read() -> None:
    mav = mavlink.MAVLink(None, srcSystem=6, srcComponent=1)
    msg = mav.statustext_encode(mavlink.MAV_SEVERITY_NOTICE, b"release now")
    v1 = msg.pack(mav, force_mavlink1=True)
    assert v1[0] == 0xFE
    dec = MavlinkDecoder()
    out = dec.feed(v1) + dec.flush()
    assert out == [SondeEvent(source="6", kind="release", text="release now")]
    assert dec.counters["frames_v1"] == 1


def test_flush_recovers_a_frame_behind_an_incomplete_candidate() -> None:
    frame = events_stream(1)[0]
    dec = MavlinkDecoder()
    assert dec.feed(b"\xfd\xf0\x00\x00" + frame) == []  # a stray header claiming 240 bytes
    out = dec.flush()
    assert [o.text for o in out] == ["msg 0"] and dec.counters["truncated"] == 1


def test_eviction_emits_pending_epoch_and_is_counted() -> None:
    a, b = MavlinkEncoder(1), MavlinkEncoder(2)
    fa = a.encode_epoch(EPOCH)
    dec = MavlinkDecoder(max_sources=1)
    out = dec.feed(fa[:12 + fa[1]])  # GPS_RAW_INT of system 1, pending its position
    out += dec.feed(b.encode_heartbeat("ready"))
    assert len(out) == 1 and out[0].source == "1" and out[0].climb_ms is None
    assert dec.counters["sources_evicted"] == 1 and dec.tracked_sources == 1


# --- property tests -----------------------------------------------------------------------------
@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=3000), st.integers(1, 64))
def test_random_bytes_never_raise_and_frames_are_valid(data: bytes, chunk: int) -> None:
    framer = MavlinkFramer()
    frames = [f for k in range(0, len(data), chunk) for f in framer.feed(data[k:k + chunk])]
    frames += framer.flush()
    mav = mavlink.MAVLink(None)
    for f in frames:  # every frame we accept passes pymavlink's own CRC check
        assert mav.decode(bytearray(f.raw)).get_msgId() == f.msgid
    dec = MavlinkDecoder(signing_key=bytes(32))
    for k in range(0, len(data), chunk):
        dec.feed(data[k:k + chunk])
    dec.flush()
    assert framer.buffered == 0


_VALID = b"".join(MavlinkEncoder(2, signing_key=bytes(32)).encode_epoch(EPOCH)
                  for _ in range(4)) + b"".join(events_stream(4))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, len(_VALID) - 1), st.integers(0, 255)), max_size=30),
       st.lists(st.integers(0, len(_VALID) - 1), max_size=5), st.integers(1, 64))
def test_mutated_streams_never_raise_and_yield_only_valid_frames(
        flips: list[tuple[int, int]], cuts: list[int], chunk: int) -> None:
    data = bytearray(_VALID)
    for at, value in flips:
        data[at] = value
    for at in sorted(set(cuts), reverse=True):
        del data[at:at + 7]
    framer = MavlinkFramer()
    frames = [f for k in range(0, len(data), chunk) for f in framer.feed(bytes(data[k:k + chunk]))]
    frames += framer.flush()
    mav = mavlink.MAVLink(None)
    for f in frames:
        assert mav.decode(bytearray(f.raw)).get_msgId() == f.msgid
    assert len(frames) <= 12
    # utc_now=None: _VALID was signed at import; with the wall clock, a suite that reaches
    # this test more than 60 s later finds the signed stream stale (a test-order flake)
    dec = MavlinkDecoder(signing_key=bytes(32), utc_now=None)
    out = dec.feed(bytes(data)) + dec.flush()
    assert all(isinstance(o, Epoch | SondeEvent) for o in out)
    if not flips and not cuts:
        assert len(out) == 4 and dec.counters["unsigned_rejected"] == 4


@settings(max_examples=100, deadline=None)
@given(st.lists(st.binary(max_size=80), min_size=1, max_size=12), st.integers(1, 50))
def test_frames_spliced_into_garbage_are_all_recovered(garbage: list[bytes],
                                                       chunk: int) -> None:
    frames = events_stream(len(garbage))
    data = b"".join(g + f for g, f in zip(garbage, frames, strict=True))
    dec = MavlinkDecoder()
    out = [o for k in range(0, len(data), chunk) for o in dec.feed(data[k:k + chunk])]
    out += dec.flush()
    texts = [o.text for o in out if isinstance(o, SondeEvent) and o.source == "3"]
    assert texts[-len(frames):] == [f"msg {i}" for i in range(len(frames))]


# --- bounded memory -------------------------------------------------------------------------------
def test_millions_of_garbage_bytes_keep_the_buffer_bounded() -> None:
    rnd = random.Random(7)
    dec = MavlinkDecoder()
    for _ in range(60):
        dec.feed(rnd.randbytes(50_000))
        assert dec._framer.buffered < MAX_FRAME_LEN
    dec.flush()
    assert dec.counters["bytes"] == 3_000_000
    assert dec.counters["skipped_bytes"] >= 3_000_000 - 1000
    assert dec.tracked_sources <= 64


def test_300_000_frames_from_random_systems_keep_state_bounded() -> None:
    template = MavlinkEncoder(1).encode_heartbeat("ready")
    extra = bytes((mavlink.MAVLink_heartbeat_message.crc_extra,))
    crc16 = mavlink.mcrf4xx  # fastcrc's CRC-16/MCRF4XX, as pymavlink uses it
    head, tail = template[1:4], template[7:-2]
    rnd = random.Random(3)
    dec = MavlinkDecoder(max_sources=64)
    total = 0
    for _ in range(30):
        parts = []
        for _ in range(10_000):
            ids = rnd.randbytes(3)  # seq, system id, component id (0 included: still bounded)
            body = head + ids + tail
            parts.append(b"\xfd" + body + crc16(extra, crc16(body, 0xFFFF)).to_bytes(2, "little"))
        dec.feed(b"".join(parts))
        total += 10_000
        assert dec.tracked_sources <= 64
    dec.flush()
    assert dec.counters["frames"] == total == 300_000
    assert len(dec.per_system) <= 256
    assert dec.counters["sources_evicted"] >= total - 64 - 2000  # nearly every frame is new


def _recrc(frame: bytearray, extra_of_id: int) -> bytes:
    """The frame with its X.25 CRC recomputed over bytes 1..end of payload plus the
    crc_extra of message ``extra_of_id`` (MAVLink guide, "Packet serialization"),
    by pymavlink's own x25crc."""
    body_end = len(frame) - 2
    crc = mavlink.x25crc(bytes(frame[1:body_end]))
    crc.accumulate(bytes((mavlink.mavlink_map[extra_of_id].crc_extra,)))
    frame[body_end:] = crc.crc.to_bytes(2, "little")
    return bytes(frame)


def test_an_unknown_incompat_flag_is_not_a_frame_as_for_pymavlink() -> None:
    # MAVLink guide, "Packet Serialization": incompat_flags are "flags that must be understood
    # for MAVLink compatibility (implementation discards packet if it does not understand
    # flag)"; the only one defined is 0x01 (MAVLINK_IFLAG_SIGNED). pymavlink's robust parser refuses such a frame ("invalid incompat_flags")
    # even with a valid CRC; so must the framer, for each undefined bit.
    good = events_stream(1)[0]
    assert _recrc(bytearray(good), mavlink.MAVLINK_MSG_ID_STATUSTEXT) == good  # CRC as sent
    for bit in (0x02, 0x04, 0x80):
        frame = bytearray(good)
        frame[2] |= bit
        raw = _recrc(frame, mavlink.MAVLINK_MSG_ID_STATUSTEXT)
        mav = mavlink.MAVLink(None)
        mav.robust_parsing = True
        assert [m.get_type() for m in mav.parse_buffer(raw) or []] == ["BAD_DATA"]
        dec = MavlinkDecoder()
        out = dec.feed(raw + good) + dec.flush()
        assert [o.text for o in out] == ["msg 0"], bit       # only the good frame
        assert dec.counters["frames"] == 1, bit


def test_the_third_message_id_byte_counts() -> None:
    # MAVLink 2 message ids are 24 bits (msgid 3 bytes, little-endian). STATUSTEXT (253)
    # with 0x01 in the top byte is message 65789, which the common dialect does not define:
    # an unknown id even when its CRC is made with STATUSTEXT's crc_extra (pymavlink
    # reports it as UNKNOWN_65789, i.e. reads all three bytes).
    frame = bytearray(events_stream(1)[0])
    assert frame[7:10] == bytes((253, 0, 0))
    frame[9] = 0x01
    raw = _recrc(frame, mavlink.MAVLINK_MSG_ID_STATUSTEXT)
    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True
    assert [m.get_type() for m in mav.parse_buffer(raw) or []] == [f"UNKNOWN_{253 + 65536}"]
    dec = MavlinkDecoder()
    assert dec.feed(raw) + dec.flush() == []
    assert dec.counters["unknown_id"] == 1
