"""The station network's messages and topics: one table of message kinds drives both
encoding and decoding (docs/network.md has the same table for people).

Topics (``PREFIX`` defaults to ``chutewind``)::

    PREFIX/STATION/online                 retained; the station's last will says offline
    PREFIX/STATION/SONDE/fix              every fix the station accepted, with its receive time
    PREFIX/STATION/SONDE/wind             every live wind estimate, with its sigma
    PREFIX/STATION/SONDE/profile          retained: the station's wind profile
    PREFIX/STATION/SONDE/prediction       retained: its latest predicted landing
    PREFIX/STATION/SONDE/status           retained: track state, release, landing, counts
    PREFIX/hub/SONDE/profile|prediction|carp|status   retained: the hubs' merged products
    PREFIX/hubs/HUB                       retained: a hub's presence; its last will: offline

A message is one small JSON object, ``{"v": 1, "k": KIND, ...}``: ``v`` the format version
(a decoder refuses other versions), ``k`` the kind, which must agree with the topic's last
level; then the kind's fields, named with their units (``lat_deg``, ``alt_msl_m``, ``rx_s``),
SI, WGS84 degrees, times in POSIX seconds (UTC). A field the sender does not know is
absent, never 0; a field the receiver does not know is ignored (a sender of a later v1 may
add optional fields; anything incompatible is a new ``v``). Floats are written exactly (Python's shortest round-trip ``repr``), so a fix
decodes to the very floats the station tracked; ``rx_s`` is rounded to the millisecond.

:func:`decode` never trusts its input: size first (``max_bytes`` per kind, checked before
parsing), then JSON, version, kind, every field's type and range; anything wrong raises
:class:`NetMessageError` (a :class:`~ground.errors.GroundError`) carrying the payload, for
the receiver to count.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, get_type_hints

from ground.errors import GroundError
from protocol.epoch import Epoch

#: Format version of every message (``"v"``).
VERSION = 1
#: Longest station, sonde or hub name in a topic level.
MAX_NAME = 64
#: Station names the network keeps for itself.
RESERVED_STATIONS = ("hub", "hubs")
HUB_LEVEL = "hub"
HUBS_LEVEL = "hubs"
ONLINE_LEVEL = "online"
_NAME_RE = re.compile(r"^[A-Za-z0-9._:@-]{1,64}$")
_BAD_NAME_CHARS = re.compile(r"[^A-Za-z0-9._:@-]+")


class NetMessageError(GroundError):
    """A message or topic that cannot be used; ``data`` carries the offending payload."""


class OversizedMessageError(NetMessageError):
    """A message longer than its kind allows (refused before it is parsed)."""


class Kind(StrEnum):
    """Message kinds: the last level of their topic (``online``: the station's presence)."""

    FIX = "fix"
    WIND = "wind"
    PROFILE = "profile"
    PREDICTION = "prediction"
    STATUS = "status"
    CARP = "carp"
    ONLINE = "online"


# --- the messages -------------------------------------------------------------------------------
#: The Epoch fields a fix carries (everything but its source, receive time and sentences).
EPOCH_FIELDS = tuple(f.name for f in dataclasses.fields(Epoch)
                     if f.name not in ("source", "rx_time_s", "sentences"))


class _FixMethods:
    def epoch(self, sonde: str, rx_time_s: float | None = None) -> Epoch:
        """The epoch back, named ``sonde``, received at ``rx_time_s`` (None: unknown)."""
        vals = {f: getattr(self, f) for f in EPOCH_FIELDS}
        if vals["fix_mode"] is None:
            vals["fix_mode"] = 0
        return Epoch(**vals, source=sonde, rx_time_s=rx_time_s)

    @classmethod
    def from_epoch(cls, e: Epoch, *, seq: int, rx_s: float,
                   proto: str | None = None) -> Any:
        return cls(seq=seq, rx_s=rx_s, proto=proto, **{f: getattr(e, f) for f in EPOCH_FIELDS})


_EPOCH_TYPES = get_type_hints(Epoch)
#: One accepted fix as a station received it: ``seq`` counts the station's fix messages of
#: this sonde from 1 (a gap or repeat tells loss or redelivery), ``rx_s`` the station's
#: receive time (POSIX s), ``proto`` the wire it came over (``nmea``, ``ubx``, ``mavlink``,
#: ``avaps``, ``net``); then every :data:`EPOCH_FIELDS` of :class:`~protocol.epoch.Epoch`
#: (its conventions; each may be absent) - made from the Epoch's own fields, so the two
#: cannot drift apart.
FixMessage = dataclasses.make_dataclass(
    "FixMessage",
    [("seq", int), ("rx_s", float), ("proto", str | None, None)]
    + [(f, _EPOCH_TYPES[f] | None, None) for f in EPOCH_FIELDS],
    bases=(_FixMethods,), frozen=True, kw_only=True, slots=True)
FixMessage.__module__ = __name__
FixMessage.__doc__ = ("One accepted fix as a station received it: seq, rx_s, proto, then "
                      "the Epoch's fields (the comment above it in ground.net.codec).")


@dataclass(frozen=True, kw_only=True, slots=True)
class WindMessage:
    """A live wind estimate (:class:`ground.wind.WindEstimate`): the wind (where the air
    goes, m/s) at ``alt_msl_m``, 1-sigma component errors, at ``time_utc_s``."""

    time_utc_s: float | None = None
    alt_msl_m: float
    wind_e_ms: float
    wind_n_ms: float
    sigma_e_ms: float
    sigma_n_ms: float
    smoothed: bool = False


#: Columns of a profile message's rows (``ground.wind.profile.ProfileRow``'s, less what
#: follows from them: speed and direction).
PROFILE_COLUMNS = ("alt_msl_m", "wind_e_ms", "wind_n_ms", "sigma_ms", "samples")


@dataclass(frozen=True, kw_only=True, slots=True)
class ProfileMessage:
    """A wind profile: ``rows`` of :data:`PROFILE_COLUMNS` (bin centre m MSL, wind east and
    north m/s, RMS 1-sigma per component m/s, estimates in the bin), lowest first;
    ``smoothed`` once the flight was smoothed; ``bin_m`` the bin height."""

    bin_m: float
    smoothed: bool
    rows: list


@dataclass(frozen=True, kw_only=True, slots=True)
class PredictionMessage:
    """A predicted landing (:class:`ground.predict.ImpactPrediction`): where (WGS84), when,
    from which altitude, and its uncertainty (CEP 50/90 %, 1-sigma ellipse in m, its major
    axis' bearing); ``kind`` ``sonde``/``landed``/``payload``."""

    kind: str
    time_utc_s: float | None = None
    from_alt_msl_m: float
    lat_deg: float
    lon_deg: float
    time_to_impact_s: float
    cep50_m: float
    cep90_m: float
    sigma_major_m: float
    sigma_minor_m: float
    orientation_deg: float


@dataclass(frozen=True, kw_only=True, slots=True)
class StatusMessage:
    """The sonde as its station (or the hub) sees it: the track ``state`` (``waiting``,
    ``descent``, ``landed``...), accepted ``fixes``, the last fix (time, position), release
    and landing times, gaps; ``reported_state`` and ``battery_v`` from the sonde's own status;
    from a hub, the ``stations`` merged and the ``hub`` that serves the sonde."""

    state: str
    fixes: int
    last_time_utc_s: float | None = None
    last_lat_deg: float | None = None
    last_lon_deg: float | None = None
    last_alt_msl_m: float | None = None
    release_utc_s: float | None = None
    landing_utc_s: float | None = None
    gaps: int = 0
    longest_gap_s: float = 0.0
    reported_state: str | None = None
    battery_v: float | None = None
    stations: list | None = None
    hub: str | None = None


@dataclass(frozen=True, kw_only=True, slots=True)
class CarpMessage:
    """The live CARP of a sonde's profile (the CARP JSON of docs/design.md, as ``chutewind carp
    --json`` prints it)."""

    carp: dict


@dataclass(frozen=True, kw_only=True, slots=True)
class OnlineMessage:
    """A station's or hub's presence: ``online`` (false in the last will), since when."""

    online: bool
    since_s: float | None = None


Message = (FixMessage | WindMessage | ProfileMessage | PredictionMessage | StatusMessage
           | CarpMessage | OnlineMessage)


@dataclass(frozen=True, slots=True)
class KindSpec:
    """One row of the table: the record class, the largest payload accepted (bytes),
    whether the message is retained by the broker, and per field an allowed range."""

    cls: type
    max_bytes: int
    retained: bool
    ranges: dict[str, tuple[float, float]]


_LAT = (-90.0, 90.0)
_LON = (-180.0, 180.0)
_ALT = (-1000.0, 60000.0)
_SPEED = (0.0, 1000.0)
_POS = (0.0, math.inf)
_TIME = (0.0, 4102444800.0)            # 1970 to 2100 (the track's own window is narrower)
_DEG = (0.0, 360.0)

#: The table: every kind, its record, bounds and retention.
KINDS: dict[Kind, KindSpec] = {
    Kind.FIX: KindSpec(FixMessage, 1024, False, {
        "seq": (1, math.inf), "rx_s": _TIME, "time_utc_s": _TIME, "tod_s": (0.0, 86401.0),
        "fix_mode": (0, 3), "fix_quality": (0, 9), "lat_deg": _LAT, "lon_deg": _LON,
        "alt_msl_m": _ALT, "geoid_sep_m": (-200.0, 200.0), "speed_ms": _SPEED,
        "course_deg": _DEG, "climb_ms": (-1000.0, 1000.0), "sats": (0, 255), "hdop": _POS,
        "vdop": _POS, "pdop": _POS, "h_acc_m": _POS, "v_acc_m": _POS, "vel_acc_ms": _POS}),
    Kind.WIND: KindSpec(WindMessage, 1024, False, {
        "time_utc_s": _TIME, "alt_msl_m": _ALT, "wind_e_ms": (-300.0, 300.0),
        "wind_n_ms": (-300.0, 300.0), "sigma_e_ms": _POS, "sigma_n_ms": _POS}),
    Kind.PROFILE: KindSpec(ProfileMessage, 262_144, True, {"bin_m": (0.1, 10000.0)}),
    Kind.PREDICTION: KindSpec(PredictionMessage, 2048, True, {
        "time_utc_s": _TIME, "from_alt_msl_m": _ALT, "lat_deg": _LAT, "lon_deg": _LON,
        "time_to_impact_s": (0.0, math.inf), "cep50_m": _POS, "cep90_m": _POS,
        "sigma_major_m": _POS, "sigma_minor_m": _POS, "orientation_deg": (-360.0, 360.0)}),
    Kind.STATUS: KindSpec(StatusMessage, 8192, True, {
        "fixes": (0, math.inf), "last_time_utc_s": _TIME, "last_lat_deg": _LAT,
        "last_lon_deg": _LON, "last_alt_msl_m": _ALT, "release_utc_s": _TIME,
        "landing_utc_s": _TIME, "gaps": (0, math.inf), "longest_gap_s": _POS,
        "battery_v": (0.0, 100.0)}),
    Kind.CARP: KindSpec(CarpMessage, 65_536, True, {}),
    Kind.ONLINE: KindSpec(OnlineMessage, 256, True, {"since_s": _TIME}),
}
_KIND_OF_CLASS = {spec.cls: kind for kind, spec in KINDS.items()}


@dataclass(frozen=True, slots=True)
class _FieldSpec:
    """One field of a kind: its JSON type (``float``, ``int``, ``str``, ``bool``, ``list``,
    ``dict``; an int is a valid float), whether it may be absent or null, its range."""

    name: str
    type: type
    required: bool
    optional: bool
    lo: float
    hi: float


def _field_table(kind: Kind) -> tuple[_FieldSpec, ...]:
    spec = KINDS[kind]
    hints = get_type_hints(spec.cls)
    out = []
    for f in dataclasses.fields(spec.cls):
        hint = hints[f.name]
        args = getattr(hint, "__args__", (hint,))
        types = [a for a in args if a is not type(None)]
        lo, hi = spec.ranges.get(f.name, (-math.inf, math.inf))
        required = f.default is dataclasses.MISSING
        out.append(_FieldSpec(f.name, types[0], required, type(None) in args, lo, hi))
    return tuple(out)


_FIELDS: dict[Kind, tuple[_FieldSpec, ...]] = {k: _field_table(k) for k in KINDS}


# --- encoding and decoding ---------------------------------------------------------------------
def kind_of(msg: Message) -> Kind:
    """The kind of a message record."""
    return _KIND_OF_CLASS[type(msg)]


def encode(msg: Message) -> bytes:
    """The message as JSON bytes (``{"v": 1, "k": ...}`` then its fields, None left out).

    NetMessageError if it breaks its own kind's rules (what :func:`decode` would refuse):
    the sender finds out, not every receiver."""
    kind = kind_of(msg)
    doc: dict[str, Any] = {"v": VERSION, "k": kind.value}
    for fs in _FIELDS[kind]:
        value = getattr(msg, fs.name)
        if value is None:
            if not fs.optional:
                raise NetMessageError(f"{kind.value} message: {fs.name} is null", msg)
            continue
        value = _checked(kind, fs, value, msg)
        doc[fs.name] = round(value, 3) if fs.name == "rx_s" else value
    try:
        data = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode("utf-8")
    except (TypeError, ValueError) as exc:
        raise NetMessageError(f"{kind.value} message: {exc}", doc) from exc
    _check_size(kind, data)
    return data


def _check_size(kind: Kind, data: bytes) -> None:
    limit = KINDS[kind].max_bytes
    if len(data) > limit:
        raise OversizedMessageError(f"{kind.value} message of {len(data)} bytes, more than "
                                    f"{limit}", bytes(data[:64]))


def decode(payload: bytes, kind: Kind | str | None = None) -> Message:
    """A message record from its payload; ``kind`` (from the topic) must then match.

    NetMessageError (carrying the payload's first bytes) for anything wrong: oversized
    (:class:`OversizedMessageError`, checked before parsing), not UTF-8 JSON, not an
    object, another version, a kind that is unknown or disagrees with the topic, a missing,
    mistyped or out-of-range field.
    """
    want = Kind(kind) if kind is not None else None
    limit = KINDS[want].max_bytes if want is not None else _MAX_BYTES
    head = bytes(payload[:64])
    if len(payload) > limit:
        raise OversizedMessageError(f"message of {len(payload)} bytes, more than {limit}",
                                    head)
    try:
        doc = json.loads(payload)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise NetMessageError(f"not JSON: {exc}", head) from exc
    if not isinstance(doc, dict):
        raise NetMessageError("not a JSON object", head)
    v = doc.get("v")
    if type(v) is not int or v != VERSION:
        raise NetMessageError(f"format version {v!r}, expected {VERSION}", head)
    got = _KIND_BY_NAME.get(doc.get("k")) if isinstance(doc.get("k"), str) else None
    if got is None:
        raise NetMessageError(f"unknown message kind {doc.get('k')!r}", head)
    if want is not None and got is not want:
        raise NetMessageError(f"a {got.value} message on a {want.value} topic", head)
    _check_size(got, payload)
    vals: dict[str, Any] = {}
    for fs in _FIELDS[got]:
        value = doc.get(fs.name)
        if value is None:
            if fs.required or (fs.name in doc and not fs.optional):
                raise NetMessageError(f"{got.value} message: {fs.name} missing", head)
            continue
        vals[fs.name] = _checked(got, fs, value, head)
    return KINDS[got].cls(**vals)


_MAX_BYTES = max(s.max_bytes for s in KINDS.values())
_KIND_BY_NAME = {k.value: k for k in Kind}


#: The start of a fix message as :func:`encode` writes it: version, kind, ``seq``, ``rx_s``
#: (JSON's own number grammar, RFC 8259 section 6), up to the comma before its fields.
_FIX_HEAD_RE = re.compile(
    rb'\{"v":%d,"k":"%s","seq":(0|[1-9][0-9]*),"rx_s":(-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?'
    rb'(?:[eE][+-]?[0-9]+)?),' % (VERSION, Kind.FIX.value.encode()))
#: One of the head's keys again among the fields (JSON allows blanks before the colon); a
#: string value that reads like one ("proto":"k") is not a key.
_FIX_HEAD_KEY_AGAIN_RE = re.compile(rb'"(?:v|k|seq|rx_s)"\s*:')
_SEQ_SPEC, _RX_SPEC = (next(fs for fs in _FIELDS[Kind.FIX] if fs.name == n)
                       for n in ("seq", "rx_s"))


def fix_head(payload: bytes) -> tuple[int, float] | None:
    """A fix message's ``seq`` and ``rx_s`` read from its head as :func:`encode` lays it out
    (checked as :func:`decode` checks them), the rest not looked at: what a hub needs of a
    copy it only keeps for later (:func:`split_fix` and :func:`decode` judge it then). None
    when the head is not so laid out."""
    if len(payload) > KINDS[Kind.FIX].max_bytes:
        return None
    m = _FIX_HEAD_RE.match(payload)
    if m is None:
        return None
    try:
        return (_checked(Kind.FIX, _SEQ_SPEC, int(m.group(1)), payload),
                _checked(Kind.FIX, _RX_SPEC, float(m.group(2)), payload))
    except NetMessageError:
        return None


def split_fix(payload: bytes) -> tuple[int, float, bytes] | None:
    """A fix message's ``seq`` and ``rx_s`` (checked as :func:`decode` checks them) and the
    wire text of the rest - its fields, the same bytes in every station's copy of one fix -
    when it is laid out as :func:`encode` writes it: the version, kind, ``seq`` and ``rx_s``
    first, none of them again after. None for anything else (then :func:`decode` it whole:
    it may still be a good message, or it is a bad one that ``decode`` tells why)."""
    if len(payload) > KINDS[Kind.FIX].max_bytes:
        return None
    m = _FIX_HEAD_RE.match(payload)
    if m is None:
        return None
    fields = bytes(payload[m.end() - 1:])
    if _FIX_HEAD_KEY_AGAIN_RE.search(fields) is not None or b"\\u" in fields:
        return None           # a head key again, or text a key could be spelled in (\u0073eq)
    try:
        seq = _checked(Kind.FIX, _SEQ_SPEC, int(m.group(1)), payload)
        rx_s = _checked(Kind.FIX, _RX_SPEC, float(m.group(2)), payload)
    except NetMessageError:
        return None
    return seq, rx_s, fields


def _checked(kind: Kind, fs: _FieldSpec, value: Any, data: Any) -> Any:
    """``value`` if it is of the field's type and range (an int taken as a float where a
    float is wanted), else NetMessageError."""
    t = type(value)
    want = fs.type
    if want is float:
        if t is int:
            value = float(value)
        elif t is not float:
            _wrong(kind, fs, value, data)
        if not (fs.lo <= value <= fs.hi):   # NaN fails too
            _range(kind, fs, value, data)
        return value
    if t is not want:
        _wrong(kind, fs, value, data)
    if want is int:
        if not fs.lo <= value <= fs.hi:
            _range(kind, fs, value, data)
    elif want is str:
        if len(value) > MAX_NAME:
            raise NetMessageError(f"{kind.value} message: {fs.name} longer than {MAX_NAME} "
                                  "characters", data)
    elif kind is Kind.PROFILE and fs.name == "rows":
        _check_rows(value, data)
    elif kind is Kind.STATUS and fs.name == "stations" and not all(
            isinstance(x, str) and _NAME_RE.match(x) for x in value):
        raise NetMessageError("status message: stations must be station names", data)
    return value


def _wrong(kind: Kind, fs: _FieldSpec, value: Any, data: Any) -> None:
    raise NetMessageError(f"{kind.value} message: {fs.name} must be {fs.type.__name__}, got "
                          f"{type(value).__name__}", data)


def _range(kind: Kind, fs: _FieldSpec, value: Any, data: Any) -> None:
    raise NetMessageError(f"{kind.value} message: {fs.name} = {value!r} outside "
                          f"[{fs.lo:g}, {fs.hi:g}]", data)


def _check_rows(rows: list, data: Any) -> None:
    n = len(PROFILE_COLUMNS)
    for row in rows:
        if not (type(row) is list and len(row) == n
                and all(type(x) in (int, float) and math.isfinite(x) for x in row)):
            raise NetMessageError(f"profile message: a row must be {n} finite numbers "
                                  f"({', '.join(PROFILE_COLUMNS)})", data)


# --- topics --------------------------------------------------------------------------------------
def check_name(name: str, what: str) -> str:
    """``name`` if it can be a topic level (1-64 of ``A-Z a-z 0-9 . _ : @ -``); else
    NetMessageError naming ``what`` (``station``, ``sonde``, ``hub``)."""
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise NetMessageError(f"{what} name {name!r}: 1-{MAX_NAME} characters of A-Z a-z 0-9 "
                              ". _ : @ - (no '/', '+', '#' or spaces)", name)
    return name


def check_station(name: str) -> str:
    """A station name (:func:`check_name`), not one the network keeps for itself."""
    check_name(name, "station")
    if name.lower() in RESERVED_STATIONS:
        raise NetMessageError(f"station name {name!r} is reserved for the hubs", name)
    return name


def topic_name(local_id: str) -> str:
    """A station-local sonde id made into a topic level (``/dev/pts/3`` -> ``dev_pts_3``);
    empty or too long ids get a stable short form."""
    tag = _BAD_NAME_CHARS.sub("_", local_id).strip("_")
    if not tag:
        tag = "sonde"
    return tag[:MAX_NAME]


def sonde_topic(prefix: str, station: str, sonde: str, kind: Kind) -> str:
    return f"{prefix}/{station}/{sonde}/{kind.value}"


def online_topic(prefix: str, station: str) -> str:
    return f"{prefix}/{station}/{ONLINE_LEVEL}"


def hub_topic(prefix: str, sonde: str, kind: Kind) -> str:
    return f"{prefix}/{HUB_LEVEL}/{sonde}/{kind.value}"


def hub_presence_topic(prefix: str, hub: str) -> str:
    return f"{prefix}/{HUBS_LEVEL}/{hub}"


@dataclass(frozen=True, slots=True)
class Topic:
    """A parsed topic: ``station`` (``hub`` for the hubs' products) and ``sonde`` (None for
    a presence), and the message ``kind``."""

    station: str
    sonde: str | None
    kind: Kind


def parse_topic(topic: str, prefix: str) -> Topic:
    """The station, sonde and kind of a topic under ``prefix``; NetMessageError when it is
    not one of the network's."""
    head = prefix + "/"
    if not topic.startswith(head):
        raise NetMessageError(f"topic {topic!r} is not under {prefix!r}", topic)
    parts = topic[len(head):].split("/")
    try:
        if len(parts) == 2 and parts[0] == HUBS_LEVEL:
            return Topic(HUBS_LEVEL, check_name(parts[1], "hub"), Kind.ONLINE)
        if len(parts) == 2 and parts[1] == ONLINE_LEVEL:
            return Topic(check_name(parts[0], "station"), None, Kind.ONLINE)
        if len(parts) == 3:
            kind = Kind(parts[2])
            if kind is not Kind.ONLINE:
                return Topic(check_name(parts[0], "station"), check_name(parts[1], "sonde"),
                             kind)
    except ValueError as exc:
        raise NetMessageError(f"topic {topic!r}: {exc}", topic) from exc
    raise NetMessageError(f"topic {topic!r} is not one of the network's", topic)
