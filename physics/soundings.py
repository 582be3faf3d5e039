"""Radiosonde sounding formats: text in, :class:`physics.profiles.WindProfile` out.

The parsers behind :func:`physics.profiles.read_profile` for the sounding formats (that
module's docstring lists them; ``docs/design.md`` their sources). Each takes a file's text and
its name (for messages) and is pure. Heights are geopotential metres in every format here and
are converted to geometric altitude MSL by :func:`geometric_from_geopotential`; winds are
meteorological direction (from) and speed, turned into components toward east and north
(:func:`physics.wind.wind_components`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from typing import Any

import numpy as np
from numpy.typing import NDArray

from physics.profiles import ProfileError, WindProfile, build_profile
from physics.units import KT_MS
from physics.wind import wind_components

#: Earth radius (m) of the geopotential-to-geometric conversion (US Standard Atmosphere 1976,
#: the ICAO convention).
EARTH_RADIUS_GEOPOTENTIAL_M = 6356766.0


def geometric_from_geopotential(h_m: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Geometric altitude (m) of a geopotential height ``h_m`` (gpm): z = R H / (R - H)
    (US Standard Atmosphere 1976, eq. 18; 16 m at 10 km)."""
    h = np.asarray(h_m, dtype=float)
    return EARTH_RADIUS_GEOPOTENTIAL_M * h / (EARTH_RADIUS_GEOPOTENTIAL_M - h)


# --- University of Wyoming -----------------------------------------------------------------
def _uwyo_csv(text: str, source: str) -> WindProfile:
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise ProfileError(f"{source}: empty file", source) from None
    try:
        ch = header.index("geopotential height_m")
        cd = header.index("wind direction_degree")
        cs = header.index("wind speed_m/s")
    except ValueError:
        raise ProfileError(f"{source}:1: not a University of Wyoming CSV sounding (needs "
                          "'geopotential height_m', 'wind direction_degree', "
                          "'wind speed_m/s')", header) from None
    alt: list[float] = []
    spd: list[float] = []
    drc: list[float] = []
    when = ""
    for ln, row in enumerate(reader, start=2):
        if not row or not any(c.strip() for c in row):
            continue
        try:
            h, d, s = (float(row[c]) for c in (ch, cd, cs))
        except (ValueError, IndexError):
            continue  # a level without height or wind (missing values are empty)
        if not (math.isfinite(h) and math.isfinite(d) and math.isfinite(s)) or s < 0:
            raise ProfileError(f"{source}:{ln}: implausible level {row!r}", ln)
        if not when and "time" in header:
            when = row[header.index("time")].strip()
        alt.append(h)
        spd.append(s)
        drc.append(d)
    e, n = wind_components(np.asarray(spd), np.asarray(drc))
    return build_profile(list(geometric_from_geopotential(np.asarray(alt))), list(e), list(n),
                  source=source, fmt="uwyo-csv", name=f"UWyo sounding {when}".strip())


_PRE_RE = re.compile(r"<pre>(.*?)</pre>", re.IGNORECASE | re.DOTALL)
_H2_RE = re.compile(r"<h2>(.*?)</h2>", re.IGNORECASE | re.DOTALL)


def _uwyo_text(text: str, source: str) -> WindProfile:
    name = ""
    m = _H2_RE.search(text)
    if m:
        name = " ".join(m.group(1).split())
        pre = _PRE_RE.search(text)
        text = pre.group(1) if pre else text
    lines = text.splitlines()
    hdr = next((i for i, s in enumerate(lines) if "HGHT" in s and "PRES" in s), None)
    if hdr is None:
        raise ProfileError(f"{source}: no 'PRES HGHT ...' header of a UWyo text sounding",
                          source)
    if not name:
        name = next((s.strip() for s in lines[:hdr] if s.strip() and "---" not in s), "")
    names = lines[hdr].split()
    width = 7
    try:
        ih, idr, isk = names.index("HGHT"), names.index("DRCT"), names.index("SKNT")
    except ValueError:
        raise ProfileError(f"{source}:{hdr + 1}: the table has no HGHT, DRCT and SKNT "
                          "columns", names) from None
    alt: list[float] = []
    spd: list[float] = []
    drc: list[float] = []
    started = False
    for i in range(hdr + 1, len(lines)):
        s = lines[i]
        if s.strip().startswith("---"):
            if started:
                break
            continue
        if not s.strip():
            if started:
                break
            continue
        if not re.match(r"^\s*-?\d", s):  # units line or the station-information block
            if started:
                break
            continue
        started = True

        def col(k: int, s: str = s, i: int = i) -> float | None:
            cell = s[k * width:(k + 1) * width].strip()
            try:
                return float(cell) if cell else None
            except ValueError:
                raise ProfileError(f"{source}:{i + 1}: column {names[k]}: not a number: "
                                  f"{cell!r}", i + 1) from None

        h, d, k = col(ih), col(idr), col(isk)
        if h is None or d is None or k is None:
            continue
        alt.append(h)
        drc.append(d)
        spd.append(k * KT_MS)
    e, n = wind_components(np.asarray(spd), np.asarray(drc))
    return build_profile(list(geometric_from_geopotential(np.asarray(alt))), list(e), list(n),
                  source=source, fmt="uwyo-text", name=name)


# --- SHARPpy / SPC tabular -----------------------------------------------------------------
def _sharppy(text: str, source: str) -> WindProfile:
    lines = text.splitlines()
    try:
        start = next(i for i, s in enumerate(lines) if s.strip() == "%RAW%")
    except StopIteration:
        raise ProfileError(f"{source}: no %RAW% section", source) from None
    name = ""
    if "%TITLE%" in (s.strip() for s in lines):
        t = [s.strip() for s in lines].index("%TITLE%")
        if t + 1 < len(lines):
            name = lines[t + 1].strip()
    hdr = next((s.replace(",", " ").split() for s in lines[:start] if "HGHT" in s), None)
    if hdr is None or not {"HGHT", "WDIR", "WSPD"} <= set(hdr):
        raise ProfileError(f"{source}: the header before %RAW% must name HGHT, WDIR, WSPD",
                          source)
    ih, idr, isp = hdr.index("HGHT"), hdr.index("WDIR"), hdr.index("WSPD")
    alt: list[float] = []
    spd: list[float] = []
    drc: list[float] = []
    for i in range(start + 1, len(lines)):
        s = lines[i].strip()
        if s == "%END%":
            break
        if not s:
            continue
        try:
            vals = [float(v) for v in s.split(",")]
        except ValueError:
            raise ProfileError(f"{source}:{i + 1}: not a row of numbers: {s[:40]!r}",
                              i + 1) from None
        if len(vals) < len(hdr):
            raise ProfileError(f"{source}:{i + 1}: {len(vals)} values, {len(hdr)} expected",
                              i + 1)
        h, d, k = vals[ih], vals[idr], vals[isp]
        if h <= -9999 or d <= -9999 or k <= -9999:
            continue
        alt.append(h)
        drc.append(d)
        spd.append(k * KT_MS)
    e, n = wind_components(np.asarray(spd), np.asarray(drc))
    return build_profile(list(geometric_from_geopotential(np.asarray(alt))), list(e), list(n),
                  source=source, fmt="sharppy", name=name)


# --- IGRA 2 ---------------------------------------------------------------------------------
_IGRA_HEADER_RE = re.compile(r"^#[A-Z0-9]{11} +\d{4} +\d{2} +\d{2} +\d{2}")
_IGRA_MISSING = (-9999, -8888, -99999)


def _igra_int(s: str) -> int | None:
    s = s.strip()
    if not s:
        return None
    s = s.rstrip("ABabc")  # quality flags glued to the value (A/B: climatology checks)
    try:
        v = int(s)
    except ValueError:
        return None
    return None if v in _IGRA_MISSING else v


def _igra2(text: str, source: str, index: int) -> WindProfile:
    lines = text.splitlines()
    heads = [i for i, s in enumerate(lines) if s.startswith("#")]
    if not heads:
        raise ProfileError(f"{source}: no IGRA 2 header record ('#...')", source)
    if not 0 <= index < len(heads):
        raise ProfileError(f"{source}: holds {len(heads)} soundings, asked for number "
                          f"{index} (0-based)", index)
    h = heads[index]
    tok = lines[h].split()
    try:
        station, year, month, day, hour = tok[0][1:], tok[1], tok[2], tok[3], tok[4]
        numlev = int(tok[6])
    except (IndexError, ValueError):
        raise ProfileError(f"{source}:{h + 1}: malformed IGRA 2 header", h + 1) from None
    name = f"IGRA2 {station} {year}-{month}-{day} {hour}Z"
    body = lines[h + 1:h + 1 + numlev]
    derived = bool(body) and len(body[0].rstrip()) > 100
    alt: list[float] = []
    east: list[float] = []
    north: list[float] = []
    for k, s in enumerate(body):
        ln = h + 2 + k
        if s.startswith("#"):
            raise ProfileError(f"{source}:{ln}: header says {numlev} levels, found {k}",
                              ln)
        if derived:
            f = [_igra_int(s[8 * j:8 * j + 7]) for j in range(19)]
            gph = f[1] if f[1] is not None else f[2]
            u, v = f[14], f[16]
            if gph is None or u is None or v is None:
                continue
            alt.append(float(gph))
            east.append(u / 10.0)
            north.append(v / 10.0)
        else:
            gph = _igra_int(s[16:21])
            wdir = _igra_int(s[40:45])
            wspd = _igra_int(s[46:51])
            if gph is None or wdir is None or wspd is None:
                continue
            if not (0 <= wdir <= 360 and wspd >= 0):
                raise ProfileError(f"{source}:{ln}: implausible wind {wdir} deg {wspd / 10} m/s",
                                  ln)
            e, n = wind_components(wspd / 10.0, float(wdir))
            alt.append(float(gph))
            east.append(float(e))
            north.append(float(n))
    return build_profile(list(geometric_from_geopotential(np.asarray(alt))), east, north,
                  source=source, fmt="igra2", name=name + (" (derived)" if derived else ""))


# --- Iowa Environmental Mesonet RAOB JSON ---------------------------------------------------
def _iem_doc(text: str, source: str) -> list[dict[str, Any]]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ProfileError(f"{source}:{exc.lineno}: not JSON: {exc.msg}", exc.lineno) from None
    profiles = doc.get("profiles") if isinstance(doc, dict) else None
    if not isinstance(profiles, list) or not all(isinstance(p, dict) for p in profiles):
        raise ProfileError(f"{source}: not an IEM RAOB JSON document (needs a 'profiles' "
                           "list)", source)
    if not profiles:
        raise ProfileError(f"{source}: holds no soundings", source)
    return profiles


def _iem_number(level: dict[str, Any], key: str) -> float | None:
    v = level.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(key)
    return float(v)


def _iem(text: str, source: str, index: int, station: str | None) -> WindProfile:
    profiles = _iem_doc(text, source)
    if station is not None:
        names = [str(p.get("station", "")) for p in profiles]
        if station not in names:
            raise ProfileError(f"{source}: no sounding of station {station!r} (it holds "
                               f"{len(names)}: {', '.join(names[:6])}...)", station)
        index = names.index(station)
    if not 0 <= index < len(profiles):
        raise ProfileError(f"{source}: holds {len(profiles)} soundings, asked for number "
                           f"{index} (0-based)", index)
    snd = profiles[index]
    stn, valid = str(snd.get("station", "")), str(snd.get("valid", ""))
    levels = snd.get("profile")
    if not isinstance(levels, list):
        raise ProfileError(f"{source}: sounding {index} ({stn}) has no 'profile' list", index)
    alt: list[float] = []
    spd: list[float] = []
    drc: list[float] = []
    temp_alt: list[float] = []
    for k, lev in enumerate(levels):
        if not isinstance(lev, dict):
            raise ProfileError(f"{source}: sounding {index} ({stn}) level {k} is not an "
                               "object", k)
        try:
            h, d, s = (_iem_number(lev, key) for key in ("hght", "drct", "sknt"))
            t = _iem_number(lev, "tmpc")
        except ValueError as exc:
            raise ProfileError(f"{source}: sounding {index} ({stn}) level {k}: {exc} is not "
                               "a number", k) from None
        if h is not None and t is not None:
            temp_alt.append(h)
        if h is None or d is None or s is None:
            continue
        if not (0.0 <= d <= 360.0 and s >= 0.0):
            raise ProfileError(f"{source}: sounding {index} ({stn}) level {k}: implausible "
                               f"wind {d:g} deg {s:g} kt", k)
        alt.append(h)
        drc.append(d)
        spd.append(s * KT_MS)
    e, n = wind_components(np.asarray(spd), np.asarray(drc))
    # Below-ground mandatory levels carry no temperature: the surface is the lowest that does.
    surface = float(geometric_from_geopotential(min(temp_alt))) if temp_alt else None
    return build_profile(geometric_from_geopotential(np.asarray(alt)), e, n, source=source,
                         fmt="iem-json", name=f"IEM RAOB {stn} {valid}".strip(), station=stn,
                         surface_msl_m=surface)


# --- entry ----------------------------------------------------------------------------------
_IEM_RE = re.compile(r'^\s*\{\s*"profiles"\s*:')


def detect_sounding(text: str) -> str | None:
    """The sounding format of a file's text, or None (not a sounding)."""
    head = text[:4000]
    first = next((s for s in head.splitlines() if s.strip()), "")
    if _IEM_RE.match(head):
        return "iem-json"
    if "%RAW%" in head:
        return "sharppy"
    if _IGRA_HEADER_RE.match(first):
        return "igra2"
    if "geopotential height_m" in first and "wind" in first:
        return "uwyo-csv"
    if re.search(r"PRES\s+HGHT", head):
        return "uwyo-text"
    return None


def count_soundings(text: str, source: str, fmt: str) -> int:
    """How many soundings a file of a multi-sounding format holds."""
    if fmt == "iem-json":
        return len(_iem_doc(text, source))
    if fmt == "igra2":
        return sum(1 for s in text.splitlines() if s.startswith("#"))
    return 1


def parse_sounding(text: str, source: str, fmt: str, *, index: int = 0,
                   station: str | None = None) -> WindProfile:
    """One sounding of format ``fmt`` (a sounding format of :data:`physics.profiles.FORMATS`)
    from a file's text; ``index`` (0-based) or ``station`` (IEM JSON) picks one of several."""
    if fmt == "uwyo-csv":
        return _uwyo_csv(text, source)
    if fmt == "uwyo-text":
        return _uwyo_text(text, source)
    if fmt == "sharppy":
        return _sharppy(text, source)
    if fmt == "igra2":
        return _igra2(text, source, index)
    if fmt == "iem-json":
        return _iem(text, source, index, station)
    raise ProfileError(f"{source}: {fmt!r} is not a sounding format", fmt)
