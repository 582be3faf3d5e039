"""Wind profiles as data: one record, one reader for every profile and sounding format.

A :class:`WindProfile` is a table of levels: altitudes geometric metres MSL (strictly
ascending), wind components toward east and north (m/s), optionally a 1-sigma per component
(``sigma_ms``) and a sample count, with where it came from. Everything that reads a wind
profile from a file goes through :func:`read_profile` (one sounding) or :func:`read_profiles`
(every sounding of a file): the scenario's wind (``firmware_sim.scenario``), the station's
prior (``--prior``), ``chutewind carp --profile`` and the benchmarks.

Formats (``fmt="auto"`` recognises each from its content; :data:`FORMATS`):

``profile``   our wind profile CSV (``docs/design.md``): ``alt_msl_m,wind_e_ms,wind_n_ms,
              ...,sigma_ms,samples``; also ``alt_msl_ft``, the ``wind_speed_ms,wind_from_deg``
              form, and knots (``wind_e_kt``, ``wind_speed_kt``...). ``#`` lines are comments.
``uwyo-csv``  University of Wyoming sounding CSV (its web service, as stored by Unidata siphon).
``uwyo-text`` University of Wyoming "TEXT:LIST" soundings (plain or the HTML page).
``sharppy``   SPC tabular soundings as read by SHARPpy (``%RAW%`` ... ``%END%``).
``igra2``     IGRA 2 sounding data and derived parameters (NOAA NCEI); several per file.
``iem-json``  Iowa Environmental Mesonet RAOB JSON (``{"profiles": [{"station", "valid",
              "profile": [{"pres", "hght", "tmpc", "dwpc", "drct", "sknt"}]}]}``, nulls
              missing); several soundings per file.

The sounding formats are parsed in :mod:`physics.soundings`. Sounding heights are geopotential
metres, converted to geometric altitude (:func:`geometric_from_geopotential`). Levels without a
height or a wind are skipped, repeated heights keep the first, and the result is sorted upward;
with ``strict_order=True`` (CARP input) a profile CSV whose levels are out of order or repeated
is refused instead. Directions are meteorological (from); components are the air's motion
(toward).

Malformed content raises :class:`ProfileError` (a :class:`~physics.errors.PhysicsError`)
naming the file and line; a missing file raises ``FileNotFoundError``.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from physics.errors import PhysicsError
from physics.units import FT_M, KT_MS
from physics.wind import TabulatedWind, wind_components

FORMATS = ("profile", "uwyo-csv", "uwyo-text", "sharppy", "igra2", "iem-json")
#: Formats that hold several soundings in one file (``index``/``station`` pick one).
MULTI_FORMATS = ("igra2", "iem-json")


class ProfileError(PhysicsError):
    """A wind profile or sounding that cannot be read or used; ``value`` the offending data."""


@dataclass(frozen=True)
class WindProfile:
    """A wind profile: ``alt_msl_m`` (K,) strictly ascending geometric m MSL; ``wind_e_ms`` /
    ``wind_n_ms`` (K,) the air's velocity (toward); ``sigma_ms`` (K,) 1-sigma per component or
    None (unknown); ``samples`` (K,) or None; ``source`` the file, ``fmt`` its format, ``name``
    a label (station, time); ``station`` the sounding's station id where the format gives one;
    ``surface_msl_m`` the sounding's surface (launch site) altitude where the format tells it
    (IEM: the lowest level with a temperature), else None."""

    alt_msl_m: NDArray[np.float64]
    wind_e_ms: NDArray[np.float64]
    wind_n_ms: NDArray[np.float64]
    sigma_ms: NDArray[np.float64] | None = None
    samples: NDArray[np.float64] | None = None
    source: str = ""
    fmt: str = ""
    name: str = ""
    station: str = ""
    surface_msl_m: float | None = None
    _field: TabulatedWind = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        alt = np.array(self.alt_msl_m, dtype=float)
        if alt.ndim != 1 or alt.size == 0:
            raise ProfileError(f"{self.source or 'wind profile'}: no wind levels")
        cols = {"wind_e_ms": self.wind_e_ms, "wind_n_ms": self.wind_n_ms,
                "sigma_ms": self.sigma_ms, "samples": self.samples}
        for k, v in cols.items():
            if v is None:
                continue
            arr = np.array(v, dtype=float)
            if arr.shape != alt.shape:
                raise ProfileError(f"wind profile column {k} has {arr.size} values for "
                                   f"{alt.size} levels", arr.size)
            if not np.all(np.isfinite(arr)):
                raise ProfileError(f"wind profile column {k} holds non-finite values")
            arr.setflags(write=False)
            object.__setattr__(self, k, arr)
        if not np.all(np.isfinite(alt)) or np.any(np.diff(alt) <= 0):
            raise ProfileError("wind profile altitudes must be finite and strictly ascending")
        if self.sigma_ms is not None and np.any(self.sigma_ms < 0):
            raise ProfileError("wind profile sigma_ms must be >= 0")
        alt.setflags(write=False)
        object.__setattr__(self, "alt_msl_m", alt)
        object.__setattr__(self, "_field", TabulatedWind(alt, self.wind_e_ms, self.wind_n_ms))

    @property
    def levels(self) -> int:
        """Number of levels."""
        return int(self.alt_msl_m.size)

    @property
    def alt_min_m(self) -> float:
        return float(self.alt_msl_m[0])

    @property
    def alt_max_m(self) -> float:
        return float(self.alt_msl_m[-1])

    def field(self) -> TabulatedWind:
        """The profile as a wind field (:class:`physics.wind.TabulatedWind`: linear in
        altitude, the end values held beyond)."""
        return self._field

    def components(self, alt_msl_m: NDArray[np.float64] | float
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(east, north) m/s at ``alt_msl_m`` (linear interpolation, ends held)."""
        e, n = self._field.components(np.asarray(alt_msl_m, dtype=float))
        return np.asarray(e, dtype=float), np.asarray(n, dtype=float)

    def sigma_at(self, alt_msl_m: NDArray[np.float64] | float, default_ms: float
                 ) -> NDArray[np.float64]:
        """1-sigma per component at ``alt_msl_m``: interpolated, or ``default_ms`` if unknown."""
        z = np.asarray(alt_msl_m, dtype=float)
        if self.sigma_ms is None:
            return np.full(z.shape, float(default_ms))
        return np.interp(z, self.alt_msl_m, self.sigma_ms)

    def drop_uncertain(self, max_sigma_ms: float) -> tuple[WindProfile, list[float]]:
        """The profile without the levels whose ``sigma_ms`` exceeds ``max_sigma_ms`` (e.g.
        the sonde's release transient, where the estimator has not converged yet) and the
        altitudes dropped; the neighbours' winds then hold there. Unchanged without sigmas,
        or if every level would go."""
        if self.sigma_ms is None:
            return self, []
        keep = self.sigma_ms <= max_sigma_ms
        if keep.all() or not keep.any():
            return self, []

        def k(v: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
            return None if v is None else v[keep]

        out = WindProfile(self.alt_msl_m[keep], self.wind_e_ms[keep], self.wind_n_ms[keep],
                          k(self.sigma_ms), k(self.samples), source=self.source,
                          fmt=self.fmt, name=self.name, station=self.station,
                          surface_msl_m=self.surface_msl_m)
        return out, [float(z) for z in self.alt_msl_m[~keep]]

    def check_span(self, alt_lo_msl_m: float, alt_hi_msl_m: float, *,
                   max_gap_m: float = 500.0, max_extrapolation_m: float = 250.0) -> None:
        """Refuse the profile for a drop from ``alt_hi_msl_m`` to ``alt_lo_msl_m`` if it leaves
        more than ``max_extrapolation_m`` uncovered at either end or has a hole (two adjacent
        levels inside the drop more than ``max_gap_m`` apart). ProfileError, one line."""
        src = self.source or "wind profile"
        if self.alt_max_m < alt_hi_msl_m - max_extrapolation_m:
            raise ProfileError(
                f"{src}: the profile tops out at {self.alt_max_m:.0f} m MSL, "
                f"{alt_hi_msl_m - self.alt_max_m:.0f} m below the release at "
                f"{alt_hi_msl_m:.0f} m MSL (at most {max_extrapolation_m:.0f} m may be "
                "extrapolated)", self.alt_max_m)
        if self.alt_min_m > alt_lo_msl_m + max_extrapolation_m:
            raise ProfileError(
                f"{src}: the profile starts at {self.alt_min_m:.0f} m MSL, "
                f"{self.alt_min_m - alt_lo_msl_m:.0f} m above the ground at "
                f"{alt_lo_msl_m:.0f} m MSL (at most {max_extrapolation_m:.0f} m may be "
                "extrapolated)", self.alt_min_m)
        z = self.alt_msl_m
        inside = (z[1:] >= alt_lo_msl_m) & (z[:-1] <= alt_hi_msl_m)
        gaps = np.diff(z)
        bad = np.nonzero(inside & (gaps > max_gap_m))[0]
        if bad.size:
            i = int(bad[np.argmax(gaps[bad])])
            raise ProfileError(
                f"{src}: the profile has a hole: no wind between {z[i]:.0f} and "
                f"{z[i + 1]:.0f} m MSL ({gaps[i]:.0f} m; at most {max_gap_m:.0f} m allowed)",
                (float(z[i]), float(z[i + 1])))


def build_profile(alt: list[float] | NDArray[np.float64], east: list[float] | NDArray[np.float64],
                  north: list[float] | NDArray[np.float64], *, source: str, fmt: str,
                  name: str = "", station: str = "", surface_msl_m: float | None = None,
                  sigma: list[float] | None = None,
                  samples: list[float] | None = None) -> WindProfile:
    """A :class:`WindProfile` from levels in any order: sorted upward, the first of repeated
    heights kept (a stable sort keeps the file's order among equal heights)."""
    if len(alt) == 0:
        raise ProfileError(f"{source}: no level with both a height and a wind", source)
    a = np.asarray(alt, dtype=float)
    order = np.argsort(a, kind="stable")
    a = a[order]
    idx = order[np.concatenate([[True], np.diff(a) > 0])]

    def pick(v: list[float] | NDArray[np.float64] | None) -> NDArray[np.float64] | None:
        return None if v is None else np.asarray(v, dtype=float)[idx]

    return WindProfile(np.asarray(alt, dtype=float)[idx], pick(east),  # type: ignore[arg-type]
                       pick(north), pick(sigma), pick(samples), source=source, fmt=fmt,
                       name=name, station=station, surface_msl_m=surface_msl_m)


# --- our profile CSV -----------------------------------------------------------------------
_ALT_COLUMNS = {"alt_msl_m": 1.0, "alt_msl_ft": FT_M}
_SPEED_UNITS = {"ms": 1.0, "kt": KT_MS}


def _column(header: list[str], names: dict[str, float]) -> tuple[int, float] | None:
    """(index, scale to SI) of the first of ``names`` in ``header``."""
    for name, scale in names.items():
        if name in header:
            return header.index(name), scale
    return None


def _wind_columns(header: list[str]) -> tuple[bool, tuple[int, float], tuple[int, float]] | None:
    """(polar, first, second): components ``wind_e_*``/``wind_n_*`` first, else speed and
    direction ``wind_speed_*``/``wind_from_deg``."""
    for unit, scale in _SPEED_UNITS.items():
        e = _column(header, {f"wind_e_{unit}": scale})
        n = _column(header, {f"wind_n_{unit}": scale})
        if e and n:
            return False, e, n
    frm = _column(header, {"wind_from_deg": 1.0})
    for unit, scale in _SPEED_UNITS.items():
        s = _column(header, {f"wind_speed_{unit}": scale})
        if s and frm:
            return True, s, frm
    return None


def parse_profile_csv(text: str, source: str, *, strict_order: bool = False) -> WindProfile:
    """Our wind profile CSV (module docstring) from its text."""
    try:
        rows = [(i + 1, r) for i, r in enumerate(csv.reader(io.StringIO(text)))]
    except csv.Error as exc:
        raise ProfileError(f"{source}: malformed CSV: {exc}", source) from None
    body = [(ln, [c.strip() for c in r]) for ln, r in rows
            if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not body:
        raise ProfileError(f"{source}: empty wind profile (no header)", source)
    hline, header = body[0]
    alt_col = _column(header, _ALT_COLUMNS)
    if alt_col is None:
        raise ProfileError(f"{source}:{hline}: no altitude column (alt_msl_m or alt_msl_ft)",
                           header)
    wind = _wind_columns(header)
    if wind is None:
        raise ProfileError(f"{source}:{hline}: need columns wind_e_ms,wind_n_ms or "
                           "wind_speed_ms,wind_from_deg (or their _kt forms)", header)
    polar, c1, c2 = wind
    cs = _column(header, {"sigma_ms": 1.0})
    cn = _column(header, {"samples": 1.0})

    def num(line: int, row: list[str], col: tuple[int, float]) -> float:
        idx, scale = col
        what = header[idx]
        if idx >= len(row) or not row[idx]:
            raise ProfileError(f"{source}:{line}: column {what!r} is empty (a hole in the "
                               "profile)", line)
        try:
            v = float(row[idx])
        except ValueError:
            raise ProfileError(f"{source}:{line}: column {what!r}: not a number: "
                               f"{row[idx]!r}", line) from None
        if not math.isfinite(v):
            raise ProfileError(f"{source}:{line}: column {what!r}: not finite", line)
        return v * scale

    alt: list[float] = []
    v1: list[float] = []
    v2: list[float] = []
    sig: list[float] | None = [] if cs is not None else None
    smp: list[float] | None = [] if cn is not None else None
    lines: list[int] = []
    for ln, row in body[1:]:
        alt.append(num(ln, row, alt_col))
        v1.append(num(ln, row, c1))
        v2.append(num(ln, row, c2))
        if polar and v1[-1] < 0:
            raise ProfileError(f"{source}:{ln}: column {header[c1[0]]!r}: negative wind "
                               "speed", ln)
        if sig is not None and cs is not None:
            sig.append(num(ln, row, cs))
            if sig[-1] < 0:
                raise ProfileError(f"{source}:{ln}: column 'sigma_ms' is negative", ln)
        if smp is not None and cn is not None:
            smp.append(num(ln, row, cn))
        lines.append(ln)
    if not alt:
        raise ProfileError(f"{source}: wind profile has a header but no levels", source)
    if strict_order:
        _check_order(alt, lines, source)
    if polar:
        e, n = wind_components(np.asarray(v1), np.asarray(v2))
        v1, v2 = list(np.asarray(e, dtype=float)), list(np.asarray(n, dtype=float))
    return build_profile(alt, v1, v2, source=source, fmt="profile", sigma=sig, samples=smp)


def _check_order(alt: list[float], lines: list[int], source: str) -> None:
    """Refuse levels that do not run one way (up or down) without repeats."""
    if len(alt) < 2:
        return
    d = np.diff(np.asarray(alt))
    sign = 1.0 if d[0] > 0 else -1.0
    wrong = np.nonzero(d * sign <= 0)[0]
    if wrong.size:
        k = int(wrong[0])
        word = "repeats" if d[k] == 0 else "is out of order"
        raise ProfileError(
            f"{source}:{lines[k + 1]}: altitude {alt[k + 1]:.1f} m {word} (after "
            f"{alt[k]:.1f} m on line {lines[k]}); levels must run one way, without "
            "repeats", lines[k + 1])


def detect_format(text: str) -> str | None:
    """The format of a file's text (one of :data:`FORMATS`), or None."""
    from physics import soundings

    found = soundings.detect_sounding(text)
    if found is not None:
        return found
    head = text[:4000]
    data_first = next((s for s in head.splitlines() if s.strip()
                       and not s.lstrip().startswith("#")), "")
    cols = [c.strip() for c in data_first.split(",")]
    if "alt_msl_m" in cols or "alt_msl_ft" in cols:
        return "profile"
    return None


def _read_text(path: str | Path) -> str:
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError as exc:
        raise ProfileError(f"{p}: not a text file ({exc.reason})", str(p)) from exc
    except (FileNotFoundError, PermissionError, IsADirectoryError):
        raise
    except OSError as exc:
        raise ProfileError(f"cannot read {p}: {exc.strerror}", str(p)) from exc


def _format_of(text: str, fmt: str, source: str) -> str:
    if fmt == "auto":
        found = detect_format(text)
        if found is None:
            raise ProfileError(f"{source}: not a wind profile or sounding chutewind reads "
                               f"({', '.join(FORMATS)})", source)
        return found
    if fmt not in FORMATS:
        raise ProfileError(f"unknown profile format {fmt!r} (known: auto, "
                           f"{', '.join(FORMATS)})", fmt)
    return fmt


def parse_profile(text: str, source: str, fmt: str = "auto", *, index: int = 0,
                  station: str | None = None, strict_order: bool = False) -> WindProfile:
    """One wind profile from a file's ``text`` (the pure form of :func:`read_profile`)."""
    from physics import soundings

    fmt = _format_of(text, fmt, source)
    if station is not None and fmt != "iem-json":
        raise ProfileError(f"{source}: a station can be chosen only in a file of several "
                           f"stations' soundings (iem-json), not in {fmt}", station)
    if index and fmt not in MULTI_FORMATS:
        raise ProfileError(f"{source}: a sounding can be chosen by index only in a file of "
                           f"several ({', '.join(MULTI_FORMATS)}), not in {fmt}", index)
    if index and station is not None:
        raise ProfileError(f"{source}: choose a sounding by station or by index, not both",
                           index)
    if fmt == "profile":
        return parse_profile_csv(text, source, strict_order=strict_order)
    return soundings.parse_sounding(text, source, fmt, index=index, station=station)


def read_profile(path: str | Path, fmt: str = "auto", *, index: int = 0,
                 station: str | None = None, strict_order: bool = False) -> WindProfile:
    """Read one wind profile or sounding (module docstring). ``fmt`` one of :data:`FORMATS`
    or ``auto``; ``index`` the sounding (0-based) in a file of several (IGRA 2, IEM JSON);
    ``station`` picks an IEM JSON sounding by station id instead; ``strict_order`` refuses a
    profile CSV whose levels are out of order or repeated (CARP input) instead of sorting it."""
    return parse_profile(_read_text(path), str(path), fmt, index=index, station=station,
                         strict_order=strict_order)


def read_profiles(path: str | Path, fmt: str = "auto") -> list[WindProfile]:
    """Every sounding of a file (one for the single-profile formats). A sounding of a
    multi-sounding file without a single usable wind level is left out; ProfileError if
    none is left."""
    from physics import soundings

    text = _read_text(path)
    source = str(path)
    fmt = _format_of(text, fmt, source)
    if fmt not in MULTI_FORMATS:
        return [parse_profile(text, source, fmt)]
    out = []
    for i in range(soundings.count_soundings(text, source, fmt)):
        try:
            out.append(soundings.parse_sounding(text, source, fmt, index=i))
        except ProfileError:
            continue
    if not out:
        raise ProfileError(f"{source}: no sounding with winds", source)
    return out
