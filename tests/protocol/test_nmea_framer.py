"""NmeaFramer: sentences out of any byte soup, every rejection counted."""

from __future__ import annotations

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.nmea import NMEA0183_MAX_LINE, REJECT_REASONS, NmeaFramer
from protocol.nmea.fields import nmea_checksum


def sentence(body: str) -> str:
    return f"${body}*{nmea_checksum(body):02X}"


GGA = sentence("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,")  # *47
RMC = sentence("GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W")  # *6A
# A Trimble RTK GGA, 90 characters (tests/data/gpsd/nmea-rtk.log, first line).
LONG_GGA = ("$GNGGA,132819.60,4134.49795459,N,09345.03431408,W,2,10,0.9,278.161,M,-31.442,M,"
            "6.6,0133*6A")


def rejects(fr: NmeaFramer) -> dict[str, int]:
    return {k: v for k, v in fr.counters.rejects.items() if v}


def test_clean_stream_crlf_and_lf() -> None:
    fr = NmeaFramer()
    assert fr.feed(f"{GGA}\r\n{RMC}\n".encode()) == [GGA, RMC]
    assert GGA.endswith("*47") and RMC.endswith("*6A")
    assert rejects(fr) == {} and fr.counters.garbage_bytes == 0
    assert fr.counters.sentences == 2 and fr.buffered == 0


def test_byte_at_a_time_equals_one_block() -> None:
    data = f"noise{GGA}\r\n\x00\xff{RMC}\r\n$GPGGA,1,2*00\r\n{GGA[:30]}{RMC}\r\n".encode("latin-1")
    whole = NmeaFramer()
    out_whole = whole.feed(data) + whole.flush()
    fr = NmeaFramer()
    out = []
    for i in range(len(data)):
        out += fr.feed(data[i:i + 1])
    out += fr.flush()
    assert out == out_whole == [GGA, RMC, RMC]
    assert fr.counters == whole.counters


def test_each_reject_reason() -> None:
    fr = NmeaFramer()
    cases = [
        (GGA[:40] + RMC + "\r\n", "truncated"),             # a new '$' before the line end
        (GGA[:20] + "\x00" + GGA[21:] + "\r\n", "nul"),
        (GGA[:20] + "\xe9" + GGA[21:] + "\r\n", "non_ascii"),
        (GGA[:20] + "\x07" + GGA[21:] + "\r\n", "non_ascii"),  # control characters too
        ("$GP" + "A" * 300 + "\r\n", "overlong"),
        (GGA[:-3] + "\r\n", "no_checksum"),
        (GGA[:-3] + "*4\r\n", "malformed"),
        (GGA[:-3] + "*4G\r\n", "malformed"),
        (GGA + " \r\n", "malformed"),                         # trailing junk after *HH
        ("$*00\r\n", "malformed"),                            # empty body
        (GGA[:-2] + "48\r\n", "bad_checksum"),
    ]
    for text, reason in cases:
        before = dict(fr.counters.rejects)
        out = fr.feed(text.encode("latin-1"))
        after = fr.counters.rejects
        changed = {k: after[k] - before[k] for k in after if after[k] != before[k]}
        if reason == "truncated":
            assert out == [RMC]
        else:
            assert out == []
        assert changed == {reason: 1}, (text, changed)
    assert set(fr.counters.rejects) == set(REJECT_REASONS)


def test_lowercase_checksum_hex_is_accepted() -> None:
    body = "GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"
    line = f"${body}*{nmea_checksum(body):02x}"  # *47 has no letters: pick one that has
    rmc_body = RMC[1:-3]
    rmc_lower = f"${rmc_body}*{nmea_checksum(rmc_body):02x}"
    fr = NmeaFramer()
    assert fr.feed(f"{line}\r\n{rmc_lower}\r\n".encode()) == [line, rmc_lower]


def test_garbage_is_counted_and_skipped() -> None:
    fr = NmeaFramer()
    out = fr.feed(b"\xb5b\x01\x07binary UBX\r\n" + GGA.encode() + b"\r\n# comment\n")
    assert out == [GGA]
    # 10 bytes before the first CR LF, 9 of "# comment" (line ends are not garbage)
    assert fr.counters.garbage_bytes == len(b"\xb5b\x01\x07binary UBX") + len(b"# comment")
    assert rejects(fr) == {}


def test_buffer_is_bounded_and_resyncs() -> None:
    fr = NmeaFramer(max_line=128)
    out = fr.feed(b"$" + b"x" * 10_000)  # a runaway line, no terminator
    assert out == [] and fr.buffered == 0
    assert rejects(fr) == {"overlong": 1}
    for _ in range(100):
        fr.feed(b"y" * 100)  # more of it: garbage now, nothing is buffered
        assert fr.buffered == 0
    assert fr.feed(b"\r\n" + GGA.encode() + b"\r\n") == [GGA]
    assert rejects(fr) == {"overlong": 1}
    assert fr.counters.garbage_bytes == 100 * 100


def test_pending_line_is_kept_between_chunks() -> None:
    fr = NmeaFramer()
    assert fr.feed(GGA[:50].encode()) == []
    assert fr.buffered == 50
    assert fr.feed(GGA[50:].encode() + b"\r") == [GGA]
    assert fr.feed(b"\n") == [] and fr.counters.garbage_bytes == 0


def test_flush_accepts_a_whole_last_line_and_counts_a_cut_one() -> None:
    fr = NmeaFramer()
    assert fr.feed(GGA.encode()) == []
    assert fr.flush() == [GGA]
    fr = NmeaFramer()
    fr.feed(GGA[:-2].encode())
    assert fr.flush() == []
    assert rejects(fr) == {"truncated": 1}
    assert fr.flush() == []  # idempotent


def test_line_length_limits() -> None:
    assert len(LONG_GGA) == 90  # > NMEA 0183 limit of 80 (82 with CR LF)
    assert NmeaFramer().feed(LONG_GGA.encode() + b"\r\n") == [LONG_GGA]  # default: 256
    strict = NmeaFramer(max_line=NMEA0183_MAX_LINE)
    assert strict.feed(LONG_GGA.encode() + b"\r\n" + GGA.encode() + b"\r\n") == [GGA]
    assert rejects(strict) == {"overlong": 1}


def test_mtk_proprietary_203_characters_pass(data_dir: Path) -> None:
    # $PMTKCHN lines of tests/data/gpsd/mtk-3301.log are 203 characters; gpsd accepts them.
    lines = [ln for ln in (data_dir / "gpsd" / "mtk-3301.log").read_text().splitlines()
             if ln.startswith("$PMTKCHN")]
    assert len(lines) == 11 and {len(ln) for ln in lines} == {203}
    fr = NmeaFramer()
    assert fr.feed(("\r\n".join(lines) + "\r\n").encode()) == lines


# -- properties -----------------------------------------------------------------------------
VALID = st.sampled_from([GGA, RMC, LONG_GGA, sentence("GNVTG,,,,,,,,,N"), sentence("PCWS,1")])


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=2000), st.integers(min_value=6, max_value=300))
def test_any_bytes_never_raise_and_only_valid_sentences_come_out(data: bytes,
                                                                 max_line: int) -> None:
    fr = NmeaFramer(max_line=max_line)
    out = fr.feed(data) + fr.flush()
    for line in out:
        assert line.startswith("$") and len(line) <= max_line
        assert all(" " <= ch <= "~" for ch in line)
        body, _, cs = line[1:].rpartition("*")
        assert int(cs, 16) == nmea_checksum(body)
    assert fr.buffered == 0
    assert fr.counters.sentences == len(out)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.binary(max_size=60), VALID,
                          st.sampled_from([b"\r\n", b"\n", b"\r"])), max_size=20),
       st.binary(max_size=60))
def test_valid_sentences_spliced_into_garbage_are_all_recovered(
        parts: list[tuple[bytes, str, bytes]], tail: bytes) -> None:
    data = b"".join(g + s.encode() + end for g, s, end in parts) + tail
    fr = NmeaFramer()
    out = iter(fr.feed(data) + fr.flush())
    # Ours appear in order (random garbage may hold extra valid sentences of its own).
    for _, s, _ in parts:
        assert any(line == s for line in out), s


@settings(max_examples=100, deadline=None)
@given(st.lists(st.one_of(VALID.map(lambda s: s.encode() + b"\r\n"), st.binary(max_size=40)),
                max_size=30),
       st.lists(st.integers(min_value=0, max_value=4000), max_size=10))
def test_chunking_never_changes_the_result(pieces: list[bytes], cuts: list[int]) -> None:
    data = b"".join(pieces)
    one = NmeaFramer()
    expected = one.feed(data) + one.flush()
    fr = NmeaFramer()
    got = []
    bounds = sorted({0, len(data), *(c for c in cuts if c < len(data))})
    for a, b in zip(bounds, bounds[1:], strict=False):
        got += fr.feed(data[a:b])
    got += fr.flush()
    assert got == expected
    assert fr.counters == one.counters


# Pieces of NMEA and of what breaks it: every rule of the module docstring gets inputs.
_PIECES = st.one_of(
    st.sampled_from([GGA, RMC, LONG_GGA, "$", "*", "\r", "\n", "\r\n", "*4", "*ZZ", "*6a",
                     ",", "\x00", "\xff", "\x7f", "\x1f", "$GP*00", "$*00", "$A*41"]),
    st.text(alphabet="$*,.0123456789ABCDEFGPabcdef\r\n\x00\xff ", max_size=12),
    st.builds(lambda body: sentence(body), st.text(alphabet="GPAB,.019", max_size=90)),
)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_PIECES, max_size=40), st.booleans(), st.sampled_from([6, 12, 80, 256]),
       st.binary(max_size=8))
def test_the_line_scan_and_the_vectorised_scan_agree(pieces: list[str], final: bool,
                                                     max_line: int, tail: bytes) -> None:
    # the two scans of NmeaFramer._scan (short buffers in Python, long ones with numpy) on
    # the same bytes: the same sentences, counters and pending line, whatever the bytes
    buf = "".join(pieces).encode("latin-1") + tail
    a, b = NmeaFramer(max_line), NmeaFramer(max_line)
    out_a = a._scan_lines(buf, final)
    out_b = b._scan_blocks(buf, final)
    assert out_a == out_b
    assert a.counters == b.counters and a._buf == b._buf
