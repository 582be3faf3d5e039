"""The epoch builder: one receiver epoch's sentences (raw wire fields) -> :class:`Epoch`.

Shared by the stream decoder (:mod:`protocol.nmea.decode`) and by
:func:`protocol.nmea.encode.quantise_epoch`, so what the encoder promises is what the
decoder does. Field positions and decode functions come from the tables in
:mod:`protocol.nmea.fields`; fields are decoded only when the epoch needs them.

Merge rules (NMEA 0183 v4.11 semantics, checked against gpsd on tests/data/gpsd):

- GGA quality 0 or empty, GNS with every mode indicator ``N`` or navigational status
  ``U``/``V``, RMC and GLL status ``V`` or mode ``N``: no position, whatever the latitude
  fields say (receivers print stale or placeholder coordinates there; pynmea2 would give 0.0
  for empty ones: never a fix at 0 N 0 E). RMC's own NMEA 4.10 navigational status is not
  read: receivers print ``V`` there beside a valid fix (the Telit PLS83-W), and gpsd ignores
  it too;
- several position sentences in one epoch (GGA, GNS, RMC, GLL of any talkers - a
  multi-constellation receiver prints ``$GPGGA``, ``$GAGGA`` and ``$GNGNS`` of one solution;
  an instrument multiplexer interleaves sources a few decimetres apart): the last valid one
  gives the position, and the last valid GGA/GNS with an altitude the altitude and geoid
  separation, as gpsd merges a cycle's sentences into one report (later fields overwrite
  earlier ones) - as gpsd, a GSA fix type 2 does not drop a GGA altitude
  (``tests/data/gpsd/ublox-lea-4h.log`` at 03:08:58);
- positions more than :data:`SAME_SOLUTION_M` apart are two solutions under one time label
  (a chartplotter multiplexer labels one position with two seconds): the position most of
  the sentences print wins (the last of them; a tie keeps the last), and the altitude only
  from a GGA/GNS among them; counted in ``Fields.split``;
- ``fix_mode`` 3 with a position and an altitude, 2 with a position only, 1 without;
- speed and course from the last valid RMC, else VTG (knots, else km/h), only with a
  position;
- satellites and HDOP from GGA/GNS (also without a fix): the ``GN`` (combined) talker's when
  there is one, else the one talker's, else the sum of the constellations' counts; HDOP
  otherwise from GSA; PDOP and VDOP from GSA; ``fix_quality`` from the GGA, else from the
  GNS mode indicator (A 1, D 2, P 3, R 4, F 5, E 6, M 7, S 8).
"""

from __future__ import annotations

import math
from typing import Any

from physics.units import KT_MS
from protocol.epoch import FIX_MODE_2D, FIX_MODE_3D, FIX_MODE_NONE, Epoch
from protocol.nmea.fields import TALKER_TABLES
from protocol.telemetry import EVENT_KINDS, SondeEvent, SondeStatus

KMH_MS = 1.0 / 3.6
#: Position sentences of one epoch whose positions differ by more than this, north or east,
#: print two solutions (m). One solution printed by GGA, GLL and RMC differs by the print
#: resolution (1e-4 arc-minute is 0.19 m): at most 0.56 m in gpsd's 199 test/daemon
#: captures, whose one multiplexer printing two solutions spans 1.79 m or more with them.
SAME_SOLUTION_M = 1.0
#: The same, in degrees of latitude (1852 m per arc-minute, the nautical mile).
SAME_SOLUTION_DEG = SAME_SOLUTION_M / (1852.0 * 60.0)


# Single-field decoders (wire index, decode function), straight from the tables.
_GGA, _GNS, _GLL, _RMC, _VTG, _GSA = (TALKER_TABLES[k].index for k in (
    "GGA", "GNS", "GLL", "RMC", "VTG", "GSA"))
_GGA_QUALITY = _GGA["quality"]
_GGA_FIX = tuple(_GGA[k] for k in ("lat_deg", "lon_deg", "alt_msl_m", "sats", "hdop",
                                   "geoid_sep_m"))
((_LAT_I, _LAT_FN), (_LON_I, _LON_FN), (_ALT_I, _ALT_FN), (_SATS_I, _SATS_FN),
 (_HDOP_I, _HDOP_FN), (_GEOID_I, _GEOID_FN)) = _GGA_FIX
_GGA_NOFIX = tuple(_GGA[k] for k in ("sats", "hdop"))
_GNS_MODES = _GNS["modes"]
_GNS_NAV = _GNS["nav_status"][0]
_GNS_FIX = tuple(_GNS[k] for k in ("lat_deg", "lon_deg", "alt_msl_m", "sats", "hdop",
                                   "geoid_sep_m"))
_GNS_NOFIX = tuple(_GNS[k] for k in ("sats", "hdop"))
_GLL_POS = tuple(_GLL[k] for k in ("lat_deg", "lon_deg"))
_GLL_STATUS = _GLL["status"][0]
_GLL_MODE = _GLL["mode"][0]
_RMC_POS = tuple(_RMC[k] for k in ("lat_deg", "lon_deg"))
_RMC_VEL = tuple(_RMC[k] for k in ("speed_kn", "course_deg"))
_VTG_VEL = tuple(_VTG[k] for k in ("speed_kn", "speed_kmh", "course_deg"))
_GSA_DOP = tuple(_GSA[k] for k in ("pdop", "hdop", "vdop"))
_GSA_FIX_TYPE = _GSA["fix_type"]
_RMC_STATUS = _RMC["status"][0]
_RMC_MODE = _RMC["mode"][0]
_VTG_MODE = _VTG["mode"][0]
#: GGA quality for the first usable GNS / RMC mode indicator (NMEA 0183 v4.10).
QUALITY_BY_MODE = {"A": 1, "D": 2, "P": 3, "R": 4, "F": 5, "E": 6, "M": 7, "S": 8}

#: One position sentence of an epoch: ``(kind, talker, wire fields)``, kind GGA, GNS, RMC or
#: GLL, in the order received.
PositionSentence = tuple[str, str, list[str]]


class Fields:
    """Decodes single fields of raw sentences and counts the malformed ones (``errors``) and
    the epochs whose position sentences printed more than one solution (``split``)."""

    __slots__ = ("errors", "split")

    def __init__(self) -> None:
        self.errors = 0
        self.split = 0

    def get(self, data: list[str] | None, spec: tuple[int, Any]) -> Any:
        if data is None:
            return None
        i, fn = spec
        if i >= len(data) or not data[i]:
            return None
        try:
            return fn(data, i)
        except (ValueError, IndexError):
            self.errors += 1
            return None

    def many(self, data: list[str], specs: tuple[tuple[int, Any], ...]) -> list[Any]:
        """Several fields of one sentence at once (None for null or malformed)."""
        try:  # the common case: every field present or empty, none malformed
            return [fn(data, i) if data[i] else None for i, fn in specs]
        except (ValueError, IndexError):
            return [self.get(data, spec) for spec in specs]


def build_epoch(f: Fields, pos: list[PositionSentence], vtg: list[str] | None,
                gsa: list[str] | None, *, tod: float | None, utc: float | None,
                types: tuple[str, ...], source: str = "",
                rx_time_s: float | None = None) -> Epoch:
    """Merge one epoch's sentences (raw wire fields after the address) into an Epoch.

    ``pos`` holds the epoch's position sentences (GGA, GNS, RMC, GLL of any talker) in the
    order received. Fields are decoded only when the epoch needs them; malformed ones count
    in ``f.errors``. See the module rules.
    """
    return merge_epoch(f, pos, vtg, gsa, tod, utc, types, source, rx_time_s)


def _gga_fix(f: Fields, data: list[str]) -> list[Any]:
    try:  # the common case inline (same table functions as ``many``)
        return [_LAT_FN(data, _LAT_I) if data[_LAT_I] else None,
                _LON_FN(data, _LON_I) if data[_LON_I] else None,
                _ALT_FN(data, _ALT_I) if data[_ALT_I] else None,
                _SATS_FN(data, _SATS_I) if data[_SATS_I] else None,
                _HDOP_FN(data, _HDOP_I) if data[_HDOP_I] else None,
                _GEOID_FN(data, _GEOID_I) if data[_GEOID_I] else None]
    except (ValueError, IndexError):
        return f.many(data, _GGA_FIX)


def _gns_quality(f: Fields, data: list[str]) -> int | None:
    """The quality a GNS reports: 0 when void (every indicator ``N``, or the navigational
    status Unsafe / not Valid), else that of its first usable indicator; None if absent."""
    modes = f.get(data, _GNS_MODES)
    if not modes:
        return None
    nav = data[_GNS_NAV] if len(data) > _GNS_NAV else ""
    if nav in ("U", "V"):
        return 0
    for c in modes:
        if c != "N":
            return QUALITY_BY_MODE.get(c, 1)
    return 0


def merge_epoch(f: Fields, pos: list[PositionSentence], vtg: list[str] | None,
                gsa: list[str] | None, tod: float | None, utc: float | None,
                types: tuple[str, ...], source: str,
                rx_time_s: float | None, was_3d: bool = False) -> Epoch:
    """:func:`build_epoch` with positional arguments (the decoder's hot path); ``was_3d``
    whether the receiver's last fix was 3-D (the mode of a fix without an altitude when
    the epoch has no GSA fix type). The module's merge rules, in their order: the position
    sentences, the position (and altitude) they agree on, speed and course, the fix mode,
    satellites and HDOP, then the GSA's DOPs. Fields decode in that order (``f.errors``)."""
    fixes, counts, quality, rmc_vel = _position_sentences(f, pos)
    lat = lon = alt = geoid = speed = course = None
    mode = FIX_MODE_NONE
    if fixes:
        lat, lon, alt, geoid = _merged_fix(f, fixes)
        speed, course = _velocity(f, rmc_vel, vtg)
        mode = _fix_mode(f, alt, gsa, was_3d)
    sats, hdop = _sats_hdop(counts)
    pdop = vdop = None
    if gsa is not None:
        pdop, gsa_hdop, vdop = f.many(gsa, _GSA_DOP)
        if hdop is None:
            hdop = gsa_hdop
    # Positional, in Epoch's field order (faster than keywords; tests pin the order).
    return Epoch(utc, tod, mode, quality, lat, lon, alt, geoid, speed, course, None, sats,
                 hdop, vdop, pdop, None, None, None, source, rx_time_s, types)


#: One valid position of an epoch: (lat deg, lon deg, alt m MSL or None, geoid m or None).
_Fix = tuple[float, float, Any, Any]


def _position_sentences(f: Fields, pos: list[PositionSentence]
                        ) -> tuple[list[_Fix], dict[str, tuple[Any, Any]], int | None,
                                   list[str] | None]:
    """The epoch's position sentences, in the order received: their valid positions (an
    altitude and geoid separation from GGA/GNS only), each talker's (sats, hdop) of its last
    GGA/GNS (also without a fix), the GGA quality (the last one given, a void 0 never
    overriding a valid one; None if none given) and the fields of the last valid RMC with
    a position (its speed and course), None without one. A kind other than GGA, GNS or RMC
    is read as a GLL."""
    quality = None
    rmc_vel: list[str] | None = None
    counts: dict[str, tuple[Any, Any]] = {}   # talker -> (sats, hdop) of its GGA/GNS
    fixes: list[_Fix] = []                    # valid (lat, lon, alt, geoid), in order
    for kind, talker, data in pos:
        if kind == "GGA" or kind == "GNS":
            q, (la, lo, al, sats, hdop, ge) = _solution_fields(f, kind, data)
            counts[talker] = (sats, hdop)
            if q is not None and (quality is None or q):
                quality = q
            if la is not None and lo is not None:
                fixes.append((la, lo, al, ge))
        elif kind == "RMC":
            fix = _status_position(f, data, _RMC_STATUS, _RMC_MODE, _RMC_POS)
            if fix is not None:
                fixes.append(fix)
                rmc_vel = data
        else:  # GLL
            fix = _status_position(f, data, _GLL_STATUS, _GLL_MODE, _GLL_POS)
            if fix is not None:
                fixes.append(fix)
    return fixes, counts, quality, rmc_vel


def _solution_fields(f: Fields, kind: str, data: list[str]) -> tuple[int | None, list[Any]]:
    """A GGA's or GNS's (``kind``) quality (None when absent, 0 when void) and its
    [lat deg, lon deg, alt m MSL, sats, hdop, geoid m]: the position fields (lat, lon, alt,
    geoid) None when the quality is absent or void, whatever they print."""
    if kind == "GGA":
        q = f.get(data, _GGA_QUALITY)
        if q:  # not None, not 0 (invalid)
            return q, _gga_fix(f, data)
        nofix = _GGA_NOFIX
    else:
        q = _gns_quality(f, data)
        if q:
            return q, f.many(data, _GNS_FIX)
        nofix = _GNS_NOFIX
    sats, hdop = f.many(data, nofix)
    return q, [None, None, None, sats, hdop, None]


def _status_position(f: Fields, data: list[str], status_i: int, mode_i: int,
                     specs: tuple[tuple[int, Any], ...]) -> _Fix | None:
    """An RMC's or GLL's position (lat, lon deg at ``specs``; no altitude): None unless its
    status (wire index ``status_i``) is ``A`` and its mode indicator (``mode_i``), when
    printed, is not ``N``, or when the latitude or longitude is null or malformed."""
    if (len(data) > status_i and data[status_i] == "A"
            and (len(data) <= mode_i or data[mode_i] != "N")):
        la, lo = f.many(data, specs)
        if la is not None and lo is not None:
            return (la, lo, None, None)
    return None


def _merged_fix(f: Fields, fixes: list[_Fix]) -> _Fix:
    """The epoch's (lat, lon, alt, geoid) from its valid positions (at least one, in order):
    the last one's position - of the solution most of them print when they print two
    (counted in ``f.split``) - and the altitude and geoid separation of the last of those
    with an altitude (None, None without one)."""
    if len(fixes) > 1 and not _one_solution(fixes):
        fixes = _majority(fixes)
        f.split += 1
    alt = geoid = None
    for fx in reversed(fixes):
        if fx[2] is not None:
            alt, geoid = fx[2], fx[3]
            break
    return fixes[-1][0], fixes[-1][1], alt, geoid


def _velocity(f: Fields, rmc_vel: list[str] | None, vtg: list[str] | None
              ) -> tuple[float | None, float | None]:
    """Speed (m/s) and course (deg true) of an epoch with a position: the valid RMC's
    (``rmc_vel``), what it leaves null from the VTG unless its mode indicator is ``N``
    (knots, else km/h); None where neither prints one."""
    speed = course = None
    if rmc_vel is not None:
        kn, course = f.many(rmc_vel, _RMC_VEL)
        if kn is not None:
            speed = kn * KT_MS
    if (speed is None or course is None) and vtg is not None and (
            len(vtg) <= _VTG_MODE or vtg[_VTG_MODE] != "N"):
        kn, kmh, vtg_course = f.many(vtg, _VTG_VEL)
        if speed is None:
            speed = kn * KT_MS if kn is not None else (
                kmh * KMH_MS if kmh is not None else None)
        if course is None:
            course = vtg_course
    return speed, course


def _fix_mode(f: Fields, alt: float | None, gsa: list[str] | None, was_3d: bool) -> int:
    """The mode of an epoch with a position: 3-D with an altitude (``alt``, m MSL); without
    one, the receiver's own GSA fix type (3: 3-D, else 2-D), else 3-D if ``was_3d``."""
    if alt is not None:
        return FIX_MODE_3D
    # no altitude printed this epoch: the receiver's own mode, else its last one
    ft = f.get(gsa, _GSA_FIX_TYPE) if gsa is not None else None
    return FIX_MODE_3D if ft == 3 or (ft is None and was_3d) else FIX_MODE_2D


def _sats_hdop(counts: dict[str, tuple[Any, Any]]) -> tuple[Any, Any]:
    """(satellites used, HDOP) from each talker's GGA/GNS (``counts``, in the order first
    seen): the one talker's, else the combined ``GN`` talker's, else the sum of the
    constellations' counts and the last HDOP printed; (None, None) without a GGA/GNS."""
    if not counts:
        return None, None
    if len(counts) == 1:
        return next(iter(counts.values()))
    if "GN" in counts:  # the combined solution's count
        return counts["GN"]
    # one sentence per constellation (SiRFstarV: GPGGA + GLGGA): their sum
    used = [c[0] for c in counts.values() if c[0] is not None]
    sats = sum(used) if used else None
    hdop = next((c[1] for c in reversed(counts.values()) if c[1] is not None), None)
    return sats, hdop


def _one_solution(fixes: list[tuple[float, float, Any, Any]]) -> bool:
    """True when every position agrees with the last within :data:`SAME_SOLUTION_M` north
    and east (the common case: one solution printed by several sentences)."""
    la0, lo0 = fixes[-1][0], fixes[-1][1]
    tol = SAME_SOLUTION_DEG
    for x in fixes:  # the common case first: no cosine needed (a degree of longitude is
        if abs(x[0] - la0) > tol or abs(x[1] - lo0) > tol:  # never longer than one of latitude)
            break
    else:
        return True
    tol_lon = tol / max(math.cos(math.radians(la0)), 1e-6)
    return all(abs(x[0] - la0) <= tol and abs(x[1] - lo0) <= tol_lon for x in fixes)


def _majority(fixes: list[tuple[float, float, Any, Any]]) -> list[tuple[float, float, Any, Any]]:
    """The positions of the solution most sentences print (each position's group: those
    within :data:`SAME_SOLUTION_M` of it); on a tie, the group of the last of them."""
    best: list[tuple[float, float, Any, Any]] = []
    for x in fixes:
        tol_lon = SAME_SOLUTION_DEG / max(math.cos(math.radians(x[0])), 1e-6)
        group = [y for y in fixes
                 if abs(y[0] - x[0]) <= SAME_SOLUTION_DEG and abs(y[1] - x[1]) <= tol_lon]
        if len(group) >= len(best):
            best = group
    return best


def status_from_values(v: dict[str, Any], source: str, rx_time_s: float | None) -> SondeStatus:
    """A :class:`SondeStatus` from decoded ``$PCWS`` values."""
    return SondeStatus(
        source=source, sonde_id=v.get("sonde_id"), state=v.get("state", ""),
        battery_v=v.get("battery_v"), uptime_s=v.get("uptime_s"),
        tx_overflows=v.get("tx_overflows"), uart_overflows=v.get("uart_overflows"),
        resets=v.get("resets"), rx_time_s=rx_time_s,
    )


def event_from_values(v: dict[str, Any], source: str, rx_time_s: float | None) -> SondeEvent:
    """A :class:`SondeEvent` from decoded ``$PCWE`` values (unknown kinds become "other")."""
    kind = v.get("kind", "")
    t = v["date"] + v["tod_s"] if "date" in v and "tod_s" in v else None
    return SondeEvent(source=source, kind=kind if kind in EVENT_KINDS else "other",
                      text=v.get("text", ""), time_utc_s=t, rx_time_s=rx_time_s)
