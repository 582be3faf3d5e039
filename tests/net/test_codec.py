"""The network's messages: every kind round-trips exactly (property tests over the table's
own types and ranges), every epoch of the real receiver captures in tests/data/gpsd survives
a fix message to the bit, and nothing but NetMessageError ever comes out of a bad payload."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from pathlib import Path

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ground.ingest import AvapsStreamDecoder
from ground.net.codec import (
    EPOCH_FIELDS,
    KINDS,
    PROFILE_COLUMNS,
    FixMessage,
    Kind,
    NetMessageError,
    OversizedMessageError,
    ProfileMessage,
    StatusMessage,
    check_station,
    decode,
    encode,
    kind_of,
    parse_topic,
    sonde_topic,
    split_fix,
    topic_name,
)
from ground.net.hub import prediction_message
from ground.predict.sonde import ImpactKind, ImpactPrediction
from protocol.epoch import Epoch
from protocol.nmea import NmeaDecoder

_NAME = st.text(alphabet="abcdefghijklmnopqrstuvwxyzABC0123456789._:@-", min_size=1,
                max_size=64)


def _value(kind: Kind, name: str, typ: type) -> st.SearchStrategy:
    lo, hi = KINDS[kind].ranges.get(name, (-1e6, 1e6))
    if typ is float:
        return st.floats(max(lo, -1e12), min(hi, 1e12), allow_nan=False)
    if typ is int:
        return st.integers(int(max(lo, -2**31)), int(min(hi, 2**31)))
    if typ is bool:
        return st.booleans()
    if typ is str:
        return _NAME
    if name == "rows":
        return st.lists(st.lists(st.floats(-1e4, 1e4, allow_nan=False), min_size=5,
                                 max_size=5), max_size=8)
    if name == "stations":
        return st.lists(_NAME, max_size=5)
    return st.dictionaries(st.text(max_size=8), st.integers(), max_size=5)


def message(kind: Kind) -> st.SearchStrategy:
    """Any valid message of ``kind``, from the codec's own table (types and ranges)."""
    from ground.net import codec

    fields = {}
    for fs in codec._FIELDS[kind]:
        v = _value(kind, fs.name, fs.type)
        fields[fs.name] = st.none() | v if fs.optional else v
    return st.fixed_dictionaries(fields).map(lambda d: KINDS[kind].cls(**d))


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(list(Kind)).flatmap(message))
def test_every_kind_round_trips_exactly(msg) -> None:
    back = decode(encode(msg), kind_of(msg))
    expected = msg
    if isinstance(msg, FixMessage):          # the receive time travels to the millisecond
        expected = dataclasses.replace(msg, rx_s=round(msg.rx_s, 3))
    assert back == expected


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=2000) | st.text(max_size=300).map(str.encode)
       | st.dictionaries(st.sampled_from(["v", "k", "seq", "rx_s", "lat_deg", "rows"]),
                         st.none() | st.integers() | st.floats() | st.text(max_size=5)
                         | st.lists(st.integers(), max_size=3), max_size=6)
       .map(lambda d: json.dumps(d).encode()))
def test_a_bad_payload_is_a_net_message_error_never_anything_else(data: bytes) -> None:
    for kind in (None, *Kind):
        with contextlib.suppress(NetMessageError):
            decode(data, kind)


@settings(max_examples=40, deadline=None)
@given(message(Kind.FIX), message(Kind.FIX))
# found by hypothesis: a value that reads like a head key (proto "k") was taken for one
@example(FixMessage(seq=1, rx_s=0.0, proto="k"), FixMessage(seq=1, rx_s=0.0))
def test_a_fixs_fields_split_off_as_the_decoder_reads_them(a, b) -> None:
    """The reference is :func:`decode` itself: what ``split_fix`` reads of a message is what
    decode reads, and two messages with the same wire text of fields decode to the same
    fix - so a copy whose fields equal a merged one's need not be decoded again."""
    da, db = encode(a), encode(b)
    sa, sb = split_fix(da), split_fix(db)
    if a.proto is None and all(getattr(a, f) is None for f in EPOCH_FIELDS):
        assert sa is None                           # nothing after the receive time
        return
    assert sa is not None                           # the layout encode writes
    full_a = decode(da, Kind.FIX)
    assert sa[:2] == (full_a.seq, full_a.rx_s)
    if sb is not None and sa[2] == sb[2]:
        assert full_a.epoch("s") == decode(db, Kind.FIX).epoch("s")
    # the same fields under another seq and receive time: the same text
    again = encode(dataclasses.replace(a, seq=a.seq % 1000 + 1, rx_s=a.rx_s / 2))
    assert split_fix(again)[2] == sa[2]


@pytest.mark.parametrize("payload", [
    b'{"v": 1, "k": "fix", "seq": 3, "rx_s": 10.0, "lat_deg": 1.0}',       # other spacing
    b'{"k":"fix","v":1,"seq":3,"rx_s":10.0,"lat_deg":1.0}',                # other order
    b'{"v":1,"k":"fix","seq":3,"rx_s":10.0,"lat_deg":1.0,"seq":4}',        # seq again
    b'{"v":1,"k":"fix","seq":3,"rx_s":10.0,"lat_deg":1.0,"k" :"x"}',       # k again, a blank
    b'{"v":1,"k":"fix","seq":3,"rx_s":10.0,"lat_deg":1.0,"\\u0073eq":4}',  # seq, escaped
    b'{"v":1,"k":"fix","seq":03,"rx_s":10.0,"lat_deg":1.0}',               # not JSON
    b'{"v":1,"k":"fix","seq":0,"rx_s":10.0,"lat_deg":1.0}',                # seq out of range
    b'{"v":2,"k":"fix","seq":3,"rx_s":10.0,"lat_deg":1.0}',                # another version
    b'{"v":1,"k":"fix","seq":3,"rx_s":10.0}',                              # no fields
])
def test_any_other_layout_is_left_to_the_decoder(payload: bytes) -> None:
    assert split_fix(payload) is None


def real_epochs(data_dir: Path) -> list[Epoch]:
    """Every epoch of gpsd's regression captures and of a HALO AVAPS dropsonde."""
    out = []
    for log in sorted((data_dir / "gpsd").glob("*.log")):
        raw = b"".join(line for line in log.read_bytes().splitlines(keepends=True)
                       if not line.startswith(b"#"))
        dec = NmeaDecoder(source=log.stem)
        out += [e for e in dec.feed(raw) + dec.flush() if isinstance(e, Epoch)]
    avaps = AvapsStreamDecoder()
    dfile = data_dir / "dropsonde" / "D20240811_174332.7"
    out += [e for e in avaps.feed(dfile.read_bytes()) + avaps.flush() if isinstance(e, Epoch)]
    return out


def test_every_real_capture_epoch_survives_a_fix_message_to_the_bit(data_dir) -> None:
    # real receivers (tests/data/SOURCES.md): what a station accepted is what the hub tracks
    epochs = real_epochs(data_dir)
    assert len(epochs) > 5000
    for e in epochs:
        msg = FixMessage.from_epoch(e, seq=1, rx_s=1.7e9, proto="nmea")
        back = decode(encode(msg), Kind.FIX).epoch(e.source, e.rx_time_s)
        assert back == dataclasses.replace(e, sentences=()), e


def test_size_is_checked_before_parsing_and_each_kind_has_its_bound() -> None:
    with pytest.raises(OversizedMessageError, match="more than 1024"):
        decode(b"{" * 1025, Kind.FIX)
    rows = [[25.0 + 50 * i, 1.0, 2.0, 0.1, 9] for i in range(2000)]
    big = encode(ProfileMessage(bin_m=50.0, smoothed=True, rows=rows))
    assert 1024 < len(big) <= KINDS[Kind.PROFILE].max_bytes
    assert decode(big, Kind.PROFILE).rows == rows
    with pytest.raises(OversizedMessageError):
        decode(big, Kind.FIX)


@pytest.mark.parametrize(("payload", "why"), [
    (b'{"v":2,"k":"fix","seq":1,"rx_s":1}', "format version 2"),
    (b'{"v":"1","k":"fix","seq":1,"rx_s":1}', "format version"),
    (b'{"v":1,"k":"wind","alt_msl_m":1,"wind_e_ms":1,"wind_n_ms":1,"sigma_e_ms":1,'
     b'"sigma_n_ms":1}', "a wind message on a fix topic"),
    (b'{"v":1,"k":"fix","rx_s":1}', "seq missing"),
    (b'{"v":1,"k":"fix","seq":1,"rx_s":1,"lat_deg":91}', "outside"),
    (b'{"v":1,"k":"fix","seq":1,"rx_s":NaN}', "outside"),
    (b'{"v":1,"k":"fix","seq":1,"rx_s":1,"sats":2.5}', "must be int"),
    (b'{"v":1,"k":"fix","seq":true,"rx_s":1}', "must be int"),
    (b'\xff\xfe', "not JSON"),
    (b'[1,2]', "not a JSON object"),
])
def test_malformed_fixes_are_refused_with_the_reason(payload: bytes, why: str) -> None:
    with pytest.raises(NetMessageError, match=why) as e:
        decode(payload, Kind.FIX)
    assert isinstance(e.value.data, bytes)


def test_nesting_too_deep_for_the_parser_is_refused_not_a_crash() -> None:
    deep = b"[" * 100_000 + b"]" * 100_000
    assert len(deep) < KINDS[Kind.PROFILE].max_bytes
    with pytest.raises(NetMessageError, match="not JSON"):
        decode(deep, Kind.PROFILE)


def test_a_field_the_decoder_does_not_know_is_ignored() -> None:
    # a later v1 sender may add optional fields (docs/network.md)
    msg = decode(b'{"v":1,"k":"fix","seq":3,"rx_s":5.0,"future_field":[1]}', Kind.FIX)
    assert msg == FixMessage(seq=3, rx_s=5.0)


def test_the_sender_is_told_first() -> None:
    with pytest.raises(NetMessageError, match="lat_deg"):
        encode(FixMessage(seq=1, rx_s=1.0, lat_deg=math.nan))
    with pytest.raises(NetMessageError, match="stations"):
        encode(StatusMessage(state="descent", fixes=1, stations=["a/b"]))


def test_topics_and_names() -> None:
    t = sonde_topic("dz1/chutewind", "hill", "233530220", Kind.FIX)
    assert t == "dz1/chutewind/hill/233530220/fix"
    assert parse_topic(t, "dz1/chutewind").sonde == "233530220"
    assert parse_topic("chutewind/hubs/h1", "chutewind").kind is Kind.ONLINE
    assert parse_topic("chutewind/hill/online", "chutewind").sonde is None
    for bad in ("chutewind/a/b", "other/a/b/fix", "chutewind/a/b/c/fix", "chutewind/a+/1/fix"):
        with pytest.raises(NetMessageError):
            parse_topic(bad, "chutewind")
    assert topic_name("/dev/pts/3") == "dev_pts_3"
    assert topic_name("127.0.0.1:40001") == "127.0.0.1:40001"
    for bad in ("hub", "hubs", "a b", "a/b", "", "x" * 65):
        with pytest.raises(NetMessageError):
            check_station(bad)
    assert set(PROFILE_COLUMNS) <= {"alt_msl_m", "wind_e_ms", "wind_n_ms", "sigma_ms",
                                     "samples"}
    assert "source" not in EPOCH_FIELDS and "rx_time_s" not in EPOCH_FIELDS


@pytest.mark.parametrize("kind", list(ImpactKind))
def test_a_prediction_as_the_predictors_make_it_goes_on_the_wire(kind: ImpactKind) -> None:
    """The predictors' records carry an ``ImpactKind`` (a StrEnum); the wire carries its text
    (docs/network.md: ``kind`` ``sonde``, ``landed``, ``payload``). Both the station and the
    hub publish through ``prediction_message``: the encoder must take what it makes."""
    p = ImpactPrediction(sonde="7", kind=kind, t_s=120.0, time_utc_s=1_750_000_120.0,
                         from_alt_msl_m=1500.0, lat_deg=45.1, lon_deg=5.2, east_m=10.0,
                         north_m=-20.0, time_to_impact_s=230.0, cep50_m=40.0, cep90_m=90.0,
                         sigma_major_m=35.0, sigma_minor_m=20.0, orientation_deg=60.0)
    back = decode(encode(prediction_message(p)), Kind.PREDICTION)
    assert type(back.kind) is str and back.kind == kind.value
    assert (back.lat_deg, back.cep90_m, back.time_to_impact_s) == (45.1, 90.0, 230.0)
