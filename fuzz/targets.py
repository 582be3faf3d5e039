"""Fuzz targets: one function per input path, ``target(data: bytes) -> None``.

A target feeds the bytes to one of chutewind's readers and checks what must hold for *any*
input; it raises :class:`Finding` when something does not, and any exception other than the
reader's documented ones escapes (a crash is a finding too):

- stream readers (NMEA framer and decoder, MAVLink stream / signed / .tlog decoders, AVAPS
  D-file lines, the station itself) never raise on input; what they produce is well formed
  (latitudes in range, finite numbers, JSON without NaN), and their buffers stay within their
  documented bounds;
- loaders (scenario TOML, sonde file TOML, profile CSV, raw log, impairment table) either
  load or raise one of the CLI's user-error types (:func:`tools.errors.user_error_types`:
  one line, exit 2), never anything else (a ``KeyError`` or ``UnicodeDecodeError`` would be
  a traceback, exit 1).

Structure-aware inputs: checksums defeat a blind mutator (a flipped bit in a sentence is
simply rejected), so the stream targets read the first byte of the input as flags: bit 0
repairs every NMEA ``*HH`` checksum, bit 1 every MAVLink CRC and bit 2 every UBX checksum
after mutation, so mutated *fields* reach the parsers behind the checks. Every decoded value
must then lie in its field's domain (:class:`Domain`: satellites, DOPs, fix quality, time of
day and date): a mangled field must be refused and counted, never become a value. The rest of the input is the stream; how it is
cut into chunks is drawn from a hash of the input (deterministic).

Soaks (:data:`SOAKS`): one long-lived reader per kind fed every input of a run, whose
reachable size (:func:`approx_size`) must stay under a fixed bound: unbounded growth across
inputs is a finding.
"""

from __future__ import annotations

import atexit
import json
import math
import os
import random
import re
import shutil
import sys
import tempfile
import tomllib
import types
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink_common

from ground.ingest import AvapsStreamDecoder, Ingest
from ground.sonde import load_sonde_file
from ground.station import Station
from physics.profiles import read_profile
from protocol.epoch import Epoch
from protocol.impair import Impairment, parse_impairment
from protocol.links.base import Chunk
from protocol.mavlink import MavlinkDecoder
from protocol.mavlink.framer import MAX_FRAME_LEN, _crc_function
from protocol.nmea import NmeaDecoder
from protocol.nmea.framer import NmeaFramer
from protocol.rawlog import RawLogReader
from protocol.ubx import UbxDecoder
from protocol.ubx.frames import CHECKSUM_LEN, DEFAULT_MAX_PAYLOAD, HEADER_LEN, checksum
from tools.errors import user_error_types

#: The signing key of the signed-MAVLink target (any fixed 32 bytes).
FUZZ_KEY = bytes(range(32))
_USER_ERRORS = user_error_types()


class Finding(AssertionError):
    """An input broke a property that must hold for every input."""


# --- input helpers -------------------------------------------------------------------------
_NMEA_RE = re.compile(rb"([$!])([^*$!\r\n]*)\*([0-9A-Fa-f]{0,2})")
_CRC = _crc_function(mavlink_common)
_EXTRA = {mid: cls.crc_extra for mid, cls in mavlink_common.mavlink_map.items()}


def repair_nmea(data: bytes) -> bytes:
    """Every ``$body*HH`` (or ``*`` with missing digits) given its correct checksum."""
    def fix(m: re.Match) -> bytes:
        body = m.group(2)
        ck = 0
        for b in body:
            ck ^= b
        return m.group(1) + body + b"*%02X" % ck
    return _NMEA_RE.sub(fix, data)


def repair_mavlink(data: bytes) -> bytes:
    """Every complete MAVLink 1/2 frame candidate of a known id given its correct CRC."""
    buf = bytearray(data)
    i, n = 0, len(buf)
    while i < n:
        b = buf[i]
        if b not in (0xFD, 0xFE) or i + 6 > n:
            i += 1
            continue
        plen = buf[i + 1]
        if b == 0xFE:
            hdr, msgid, sig = 6, buf[i + 5], 0
        else:
            if i + 10 > n or buf[i + 2] & 0xFE:
                i += 1
                continue
            hdr = 10
            msgid = buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16)
            sig = 13 if buf[i + 2] & 1 else 0
        end = i + hdr + plen
        extra = _EXTRA.get(msgid)
        if extra is None or end + 2 + sig > n:
            i += 1
            continue
        crc = _CRC(bytes((extra,)), _CRC(bytes(buf[i + 1:end]), 0xFFFF))
        buf[end] = crc & 0xFF
        buf[end + 1] = crc >> 8
        i = end + 2 + sig
    return bytes(buf)


def repair_ubx(data: bytes) -> bytes:
    """Every complete UBX frame candidate (sync, header, payload of its length) given its
    correct Fletcher checksum."""
    buf = bytearray(data)
    i, n = 0, len(buf)
    while True:
        i = buf.find(b"\xb5\x62", i)
        if i < 0 or i + HEADER_LEN > n:
            return bytes(buf)
        length = buf[i + 4] | (buf[i + 5] << 8)
        end = i + HEADER_LEN + length + CHECKSUM_LEN
        if length > DEFAULT_MAX_PAYLOAD or end > n:
            i += 2
            continue
        buf[end - CHECKSUM_LEN:end] = checksum(bytes(buf[i + 2:end - CHECKSUM_LEN]))
        i = end


def prepare(data: bytes) -> bytes:
    """The stream a target feeds: the flags byte applied (module docstring), then removed."""
    if not data:
        return b""
    flags, body = data[0], data[1:]
    if flags & 1:
        body = repair_nmea(body)
    if flags & 2:
        body = repair_mavlink(body)
    if flags & 4:
        body = repair_ubx(body)
    return body


def chunks_of(data: bytes, max_chunk: int = 700) -> Iterator[bytes]:
    """``data`` cut into pieces of 1..max_chunk bytes, sizes drawn from a hash of it."""
    rng = random.Random(zlib.crc32(data))
    i = 0
    while i < len(data):
        k = rng.choice((1, 2, 7, 64, max_chunk, rng.randint(1, max_chunk)))
        yield data[i:i + k]
        i += k


# --- output checks ---------------------------------------------------------------------------
def _finite(name: str, v: object) -> None:
    if v is None:
        return
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise Finding(f"{name} is {type(v).__name__} {v!r}, not a number")
    if isinstance(v, float) and not math.isfinite(v):
        raise Finding(f"{name} is {v}")


_EPOCH_NUMBERS = ("time_utc_s", "tod_s", "lat_deg", "lon_deg", "alt_msl_m", "geoid_sep_m",
                  "speed_ms", "course_deg", "climb_ms", "hdop", "vdop", "pdop", "h_acc_m",
                  "v_acc_m", "vel_acc_ms")


@dataclass(frozen=True)
class Domain:
    """The values a reader's fields can hold, whatever the input (the wire's own limits).

    ``max_sats`` and ``max_dop``: the largest the fields print (NMEA: two digits, ``99.99``;
    UBX: uint8, uint16 x 0.01; MAVLink: uint8, uint16 cm); ``qualities``: GGA's indicator
    0-8 (NMEA 0183 v4.11); ``tod_s`` within one day (a leap second is 86400.xx); ``utc_s``:
    ``None`` (the wire can carry any date), or the dates its date fields can print
    (NMEA's two-digit year: 1980-2079)."""

    max_sats: int
    max_dop: float
    qualities: frozenset[int] = frozenset(range(9))
    utc_s: tuple[float, float] | None = None


#: 1980-01-01 and 2080-01-01 (POSIX s): what ``ddmmyy`` and ZDA's 1980-9999 hold in our reader.
_NMEA_UTC = (315_532_800.0, 3_471_292_800.0)
NMEA_DOMAIN = Domain(99, 99.99, utc_s=(_NMEA_UTC[0], 253_402_300_800.0))
UBX_DOMAIN = Domain(255, 655.35, utc_s=(_NMEA_UTC[0], 7_289_654_400.0))  # year <= 2200
ANY_DOMAIN = Domain(255, 655.35)


def check_epoch(e: Epoch, positions_in_range: bool = True, null_island: bool = True,
                domain: Domain = ANY_DOMAIN) -> None:
    """What every decoded epoch must satisfy, whatever the input. ``positions_in_range``:
    MAVLink's int32 degE7 can carry +-214 deg, and its decoder hands such a value on (the
    station's track rejects it as ``bad_field``); NMEA and AVAPS cannot. ``null_island``:
    no fix at exactly 0 N 0 E - NMEA receivers print placeholder coordinates without a
    fix, which must never become one; MAVLink and AVAPS have their own null values, and
    0/0 is a place there."""
    for name in _EPOCH_NUMBERS:
        _finite(name, getattr(e, name))
    if (e.lat_deg is None) != (e.lon_deg is None):
        raise Finding(f"half a position: lat {e.lat_deg} lon {e.lon_deg}")
    if e.lat_deg is not None:
        if positions_in_range and not (-90.0 <= e.lat_deg <= 90.0
                                       and -180.0 <= e.lon_deg <= 180.0):
            raise Finding(f"position out of range: {e.lat_deg}, {e.lon_deg}")
        if null_island and e.lat_deg == 0.0 and e.lon_deg == 0.0:
            raise Finding("a fix at 0 N 0 E (a placeholder taken for a position)")
    if e.fix_mode not in (0, 1, 2, 3):
        raise Finding(f"fix_mode {e.fix_mode!r}")
    if e.speed_ms is not None and e.speed_ms < 0:
        raise Finding(f"negative speed {e.speed_ms}")
    if e.sats is not None and not (isinstance(e.sats, int)
                                   and 0 <= e.sats <= domain.max_sats):
        raise Finding(f"sats {e.sats!r} outside 0..{domain.max_sats}")
    for name in ("hdop", "vdop", "pdop"):
        v = getattr(e, name)
        if v is not None and not 0.0 <= v <= domain.max_dop:
            raise Finding(f"{name} {v!r} outside 0..{domain.max_dop}")
    if e.fix_quality is not None and e.fix_quality not in domain.qualities:
        raise Finding(f"fix quality {e.fix_quality!r}")
    if e.tod_s is not None and not 0.0 <= e.tod_s < 86401.0:
        raise Finding(f"time of day {e.tod_s!r} s outside the day")
    if e.time_utc_s is not None and domain.utc_s is not None and not (
            domain.utc_s[0] <= e.time_utc_s < domain.utc_s[1]):
        raise Finding(f"time {e.time_utc_s!r} outside the dates the wire can print")
    if e.time_utc_s is not None and e.tod_s is not None and domain.utc_s is not None and (
            abs((e.time_utc_s - e.tod_s) % 86400.0 - 0.0) > 1e-3
            and abs((e.time_utc_s - e.tod_s) % 86400.0 - 86400.0) > 1e-3):
        raise Finding(f"time {e.time_utc_s!r} and time of day {e.tod_s!r} disagree")


def check_outputs(objs: list, positions_in_range: bool = True,
                  null_island: bool = True, domain: Domain = ANY_DOMAIN) -> None:
    from protocol.mavlink.wind import WindReport
    from protocol.telemetry import SondeEvent, SondeStatus

    for o in objs:
        if isinstance(o, Epoch):
            check_epoch(o, positions_in_range, null_island, domain)
        elif isinstance(o, SondeStatus):
            _finite("battery_v", o.battery_v)
            _finite("uptime_s", o.uptime_s)
        elif isinstance(o, SondeEvent):
            if not isinstance(o.text, str) or not isinstance(o.kind, str):
                raise Finding(f"event fields {o!r}")
        elif not isinstance(o, WindReport):
            raise Finding(f"unexpected output {type(o).__name__}")


# --- stream targets --------------------------------------------------------------------------
def nmea_framer(data: bytes) -> None:
    body = prepare(data)
    fr = NmeaFramer()
    out = []
    for piece in chunks_of(body):
        out += fr.feed(piece)
        if len(fr._buf) > fr.max_line:
            raise Finding(f"framer holds {len(fr._buf)} bytes > max_line {fr.max_line}")
    out += fr.flush()
    for s in out:
        if len(s) > fr.max_line or s[0] not in "$!" or s[-3] != "*":
            raise Finding(f"framer returned {s!r}")
        ck = 0
        for ch in s[1:-3].encode("ascii"):
            ck ^= ch
        if int(s[-2:], 16) != ck:
            raise Finding(f"framer returned a sentence with a wrong checksum: {s!r}")
    if fr.counters.bytes_in != len(body):
        raise Finding(f"bytes_in {fr.counters.bytes_in} != {len(body)}")


def _check_nmea_bounds(dec: NmeaDecoder) -> None:
    from protocol.nmea.decode import MAX_CYCLES, MAX_EPOCH_SENTENCES

    op = dec._open
    if op is not None and len(op.raw) > MAX_EPOCH_SENTENCES:
        raise Finding(f"open epoch holds {len(op.raw)} sentences")
    if len(dec.counters.cycles) > MAX_CYCLES:
        raise Finding(f"{len(dec.counters.cycles)} cycles remembered")


def nmea(data: bytes) -> None:
    body = prepare(data)
    dec = NmeaDecoder(source="fuzz")
    out = []
    t = 0.0
    for piece in chunks_of(body):
        t += 0.1
        out += dec.feed(piece, rx_time_s=t)
        _check_nmea_bounds(dec)
    out += dec.flush()
    check_outputs(out, domain=NMEA_DOMAIN)


def ubx(data: bytes) -> None:
    """The GNSS stream decoder: UBX frames and NMEA text mixed."""
    body = prepare(data)
    dec = UbxDecoder(source="fuzz")
    out = []
    t = 0.0
    limit = HEADER_LEN + dec.splitter.max_payload + CHECKSUM_LEN
    for piece in chunks_of(body):
        t += 0.1
        out += dec.feed(piece, rx_time_s=t)
        if dec.splitter.buffered > limit:
            raise Finding(f"UBX splitter holds {dec.splitter.buffered} bytes > {limit}")
        if len(dec.epochs._open) > 16:
            raise Finding(f"open UBX epoch holds {len(dec.epochs._open)} messages")
        _check_nmea_bounds(dec.nmea)
    out += dec.flush()
    # NMEA epochs come out too: the NMEA domain is the narrower one where they differ,
    # so UBX's is checked here and the NMEA target checks NMEA's
    check_outputs(out, domain=UBX_DOMAIN)


def _mavlink_run(dec: MavlinkDecoder, body: bytes) -> None:
    out = []
    t = 0.0
    for piece in chunks_of(body):
        t += 0.1
        out += dec.feed(piece, rx_time_s=t)
        if dec._framer.buffered >= MAX_FRAME_LEN:
            raise Finding(f"MAVLink framer holds {dec._framer.buffered} bytes")
    out += dec.flush()
    check_outputs(out, positions_in_range=False, null_island=False)
    if dec.tracked_sources > 64:
        raise Finding(f"{dec.tracked_sources} MAVLink senders tracked")


def mavlink(data: bytes) -> None:
    body = prepare(data)
    _mavlink_run(MavlinkDecoder(utc_now=None), body)
    _mavlink_run(MavlinkDecoder(FUZZ_KEY, utc_now=None), body)
    _mavlink_run(MavlinkDecoder(framing="tlog", utc_now=None), body)


def avaps(data: bytes) -> None:
    dec = AvapsStreamDecoder()
    out = []
    for piece in chunks_of(data):
        out += dec.feed(piece, rx_time_s=0.0)
    out += dec.flush()
    check_outputs(out, null_island=False)


_PEERS = ("", "127.0.0.1:40001", "/dev/pts/9", "10.0.0.2:14550")


def station(data: bytes) -> None:
    """The whole station: ingest, tracks, wind filters, smoothing, products as JSON."""
    from ground.products import build_summary, profile_text
    from ground.station import Update

    body = prepare(data)
    st = Station(ground_msl_m=0.0)

    def accepted(u: Update) -> None:
        # what the station accepts as a fix is always a real position, whatever came in
        if u.kind == "fix" and u.epoch is not None:
            check_epoch(u.epoch, positions_in_range=False, null_island=False)
            e = u.epoch
            if e.lat_deg is not None and not (-90 <= e.lat_deg <= 90 and -180 <= e.lon_deg <= 180):
                raise Finding(f"the station accepted a fix at {e.lat_deg}, {e.lon_deg}")
            if u.enu_m is not None and not all(math.isfinite(x) for x in u.enu_m):
                raise Finding(f"fix with ENU {u.enu_m}")
        if u.kind == "estimate" and u.estimate is not None:
            for name in ("wind_e_ms", "wind_n_ms", "sigma_e_ms", "sigma_n_ms"):
                _finite(name, getattr(u.estimate, name))

    st.subscribe(accepted)
    rng = random.Random(len(body))
    t = 1000.0
    for piece in chunks_of(body):
        t += rng.choice((0.0, 0.05, 0.2, 1.0, 30.0))
        st.feed(Chunk(piece, t, rng.choice(_PEERS)))
    st.finish()
    doc = build_summary(st, {"units": "m"})
    try:
        json.dumps(doc, allow_nan=False)
    except ValueError as exc:
        raise Finding(f"summary not valid JSON: {exc}") from None
    for sid in st.sondes:
        text = profile_text(st.profile(sid))
        if "nan" in text.lower() or "inf" in text.lower():
            raise Finding(f"profile of {sid} has non-finite values:\n{text}")


# --- loaders ---------------------------------------------------------------------------------
class _Scratch:
    """A private temporary folder for loaders that read files (removed at exit)."""

    _dir: Path | None = None

    @classmethod
    def path(cls, name: str, data: bytes) -> Path:
        if cls._dir is None:
            cls._dir = Path(tempfile.mkdtemp(prefix="chutewind-fuzz-"))
            atexit.register(shutil.rmtree, cls._dir, ignore_errors=True)
            repo = Path(__file__).resolve().parents[1]
            csv = repo / "firmware_sim" / "scenarios" / "oun_2023-05-22_12z.csv"
            if csv.exists():  # scenarios that name it (wind.csv) find it beside them
                (cls._dir / csv.name).write_bytes(csv.read_bytes())
        p = cls._dir / name
        p.write_bytes(data)
        return p


def _loader(fn: Callable[[], object]) -> object | None:
    try:
        return fn()
    except _USER_ERRORS:
        return None
    except RecursionError as exc:  # deeply nested TOML: tomllib's own limit
        raise Finding(f"RecursionError: {exc}") from None


def scenario(data: bytes) -> None:
    from firmware_sim.scenario import load_scenario

    p = _Scratch.path("fuzz.toml", data)
    sc = _loader(lambda: load_scenario(p))
    if sc is not None:
        from firmware_sim.world import fly_truth  # noqa: F401 - the loaded scenario is usable
        _finite("release alt", sc.release.alt_msl_m)


def sonde_file(data: bytes) -> None:
    p = _Scratch.path("fuzz.sonde.toml", data)
    s = _loader(lambda: load_sonde_file(p))
    if s is not None:
        for name in ("mass_kg", "reference_area_m2", "cd_vertical", "cd_horizontal",
                     "horizontal_area_m2"):
            v = getattr(s, name)
            _finite(name, v)
            if not v > 0:
                raise Finding(f"sonde {name} = {v}")
        v = s.descent_rate_ms(1.225)
        if not (math.isfinite(v) and v > 0):
            raise Finding(f"descent rate {v}")


def profile_csv(data: bytes) -> None:
    p = _Scratch.path("fuzz_profile.csv", data)
    w = _loader(lambda: read_profile(p).field())
    if w is not None:
        import numpy as np

        e, n = w.components(np.array([-1e4, 0.0, 500.0, 3e4]))
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(n))):
            raise Finding(f"profile gives non-finite winds {e} {n}")


def rawlog(data: bytes) -> None:
    p = _Scratch.path("fuzz.cwlog", data)
    try:
        reader = RawLogReader(p)
        got = sum(len(c.data) for c in reader)
    except _USER_ERRORS:
        return
    if got > len(data):
        raise Finding(f"raw log reader returned {got} bytes from a {len(data)}-byte file")


def impairment(data: bytes) -> None:
    def load() -> object:
        try:
            doc = tomllib.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError):
            return None
        return parse_impairment(doc.get("impairment", doc))

    params = _loader(load)
    if params is None:
        return
    model = Impairment(params)  # type: ignore[arg-type]
    for k in range(50):
        for t, payload in model.process(k * 0.1, b"$GPGGA,1*00\r\n" * (1 + k % 3)):
            if not (math.isfinite(t) and t >= k * 0.1 - 1e-9) or not isinstance(payload, bytes):
                raise Finding(f"delivery at {t} for a packet sent at {k * 0.1}")


# --- soaks: one reader fed every input of a run --------------------------------------------
def approx_size(root: object, limit: int = 2_000_000) -> int:
    """Bytes reachable from ``root`` (``sys.getsizeof`` summed over the object graph, each
    object once; modules, classes, functions and numpy arrays' shared tables excluded).
    Stops counting at ``limit`` objects."""
    skip = (types.ModuleType, type, types.FunctionType, types.BuiltinFunctionType,
            types.MethodType)
    seen: set[int] = set()
    stack = [root]
    total = 0
    while stack and len(seen) < limit:
        o = stack.pop()
        if id(o) in seen or isinstance(o, skip):
            continue
        seen.add(id(o))
        total += sys.getsizeof(o, 64)
        if isinstance(o, dict):
            stack.extend(o.keys())
            stack.extend(o.values())
        elif isinstance(o, list | tuple | set | frozenset) or type(o).__name__ == "deque":
            stack.extend(o)
        elif isinstance(o, str | bytes | bytearray | int | float):
            continue
        else:
            d = getattr(o, "__dict__", None)
            if d is not None:
                stack.append(d)
            for cls in type(o).__mro__:
                for slot in getattr(cls, "__slots__", ()):
                    v = getattr(o, slot, None)
                    if v is not None:
                        stack.append(v)
    return total


@dataclass
class Soak:
    """A long-lived reader fed every input (``feed``); ``bound_bytes`` caps its size."""

    name: str
    make: Callable[[], object]
    feed: Callable[[object, bytes], None]
    bound_bytes: int
    obj: object = None
    inputs: int = 0
    peak_bytes: int = 0

    def __call__(self, data: bytes) -> None:
        if self.obj is None:
            self.obj = self.make()
        self.feed(self.obj, prepare(data))
        self.inputs += 1

    def check(self) -> int:
        size = approx_size(self.obj) if self.obj is not None else 0
        self.peak_bytes = max(self.peak_bytes, size)
        if size > self.bound_bytes:
            raise Finding(f"soak {self.name}: {size} bytes after {self.inputs} inputs "
                          f"(bound {self.bound_bytes})")
        return size


def _feed_nmea(dec: object, data: bytes) -> None:
    assert isinstance(dec, NmeaDecoder)
    dec.feed(data)
    _check_nmea_bounds(dec)


def _feed_stream(dec: object, data: bytes) -> None:
    dec.feed(data)  # type: ignore[attr-defined]


def _feed_ingest(ing: object, data: bytes) -> None:
    assert isinstance(ing, Ingest)
    peer = f"10.0.{data[:1].hex() or '0'}.1:{zlib.crc32(data) % 128}"
    ing.feed(Chunk(data, 0.0, peer))


SOAKS: dict[str, Callable[[], Soak]] = {
    "nmea": lambda: Soak("nmea", lambda: NmeaDecoder(source="soak"), _feed_nmea, 1 << 20),
    "mavlink": lambda: Soak("mavlink", lambda: MavlinkDecoder(utc_now=None), _feed_stream,
                            4 << 20),
    "mavlink_signed": lambda: Soak("mavlink_signed",
                                   lambda: MavlinkDecoder(FUZZ_KEY, utc_now=None),
                                   _feed_stream, 4 << 20),
    "avaps": lambda: Soak("avaps", AvapsStreamDecoder, _feed_stream, 1 << 20),
    # 64 streams at most, each a decoder with bounded state
    "ingest": lambda: Soak("ingest", lambda: Ingest(max_streams=64), _feed_ingest, 48 << 20),
}


# --- the registry ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Target:
    name: str
    fn: Callable[[bytes], None]
    soaks: tuple[str, ...] = ()
    what: str = ""


TARGETS: dict[str, Target] = {t.name: t for t in (
    Target("nmea_framer", nmea_framer, (), "NMEA framer: checksum-verified sentences"),
    Target("nmea", nmea, ("nmea",), "NMEA decoder: sentences -> epochs, status, events"),
    Target("ubx", ubx, (), "UBX + NMEA decoder (a GNSS port): frames -> epochs"),
    Target("mavlink", mavlink, ("mavlink", "mavlink_signed"),
           "MAVLink stream, signed stream and .tlog decoders"),
    Target("avaps", avaps, ("avaps",), "AVAPS D-file line decoder"),
    Target("station", station, ("ingest",),
           "the whole station: ingest, tracks, filters, smoothing, summary JSON, profiles"),
    Target("scenario", scenario, (), "scenario TOML loader"),
    Target("sonde_file", sonde_file, (), "sonde file TOML loader"),
    Target("profile_csv", profile_csv, (), "profile CSV reader (physics.wind)"),
    Target("rawlog", rawlog, (), "raw log reader"),
    Target("impairment", impairment, (), "impairment table parser and model"),
)}


def scratch_dir() -> str | None:
    """Where the loaders' files go (None before the first loader ran)."""
    return os.fspath(_Scratch._dir) if _Scratch._dir is not None else None
