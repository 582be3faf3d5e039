"""AVAPS dropsonde D-files -> :class:`~protocol.epoch.Epoch`, and ASPEN QC CSV profiles.

The D-file ("NOAA 1.7" format, AVAPS software 4.x) is fixed-width text, one record per line,
whitespace separated. Header lines start ``AVAPS-Tnn`` (``STA`` start, ``COM`` comments and the
column titles, ``LAU`` launch time, ``END``, ``VER``, ``FMT``, ``TOF``); data lines start
``AVAPS-Dnn`` followed by a record code and 18 fields, as the files' own header says::

    code  sonde_id  yymmdd  hhmmss.ss  press(mb)  temp(C)  RH(%)  wind_dir(deg)  wind_spd(m/s)
    vert_veloc(m/s)  lon(deg)  lat(deg)  geopot_alt(m)  gps_wnd_sat  RH1(%)  RH2(%)
    gps_snd_sat  wind_error(m/s)  gps_alt(m)

Record codes: ``P..`` before launch (the sonde in the aircraft), ``S..`` after launch, ``A00``
the aircraft's own pre-launch observation (not the sonde: skipped). Lines with PTU data come at
2 Hz and carry the GPS position and altitude; every line (4 Hz) carries the sonde's GPS-derived
"wind", which in the raw record is the sonde's horizontal GPS velocity (the direction it comes
*from*, meteorological, and its speed) - the ground speed of the sonde, not yet corrected for
its response (that is what ASPEN's dynamic correction and our estimator do). Missing values are
the sentinels 9999.00 (pressure), 99.00 (temperature, vertical velocity, wind error),
999.00 (RH, wind), 999.000000 / 99.000000 (lon / lat), 99999.00 (altitudes): they become None.

Mapping to :class:`Epoch`: ``speed_ms`` = wind speed, ``course_deg`` = (wind_dir + 180) mod 360
(the direction of motion), ``climb_ms`` = vertical velocity (positive up, as in the file),
``alt_msl_m`` = GPS altitude, ``sats`` = GPS satellites of the sonde, ``vel_acc_ms`` = the
file's wind error, ``source`` = the sonde id, ``sentences`` = ``(record code,)``. ``fix_mode``
is 3 with position and altitude, 2 with a position only, and 0 (unknown) on velocity-only lines.

The ASPEN QC CSV (an export of ASPEN's Level-1 QC NetCDF, see tests/data/SOURCES.md) has two
``#`` header lines - the second one ``key=value`` pairs with the parachute parameters
(``ChuteArea`` cm^2, ``DragCoef``, ``DropSondeMass`` g) - a column-title line, and rows in
reverse time order, empty fields for missing values.
"""

from __future__ import annotations

import calendar
import gzip
import logging
import math
import re
import zlib
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ground.errors import GroundError
from ground.sonde import SondeParams, make_sonde
from protocol.epoch import FIX_MODE_2D, FIX_MODE_3D, FIX_MODE_UNKNOWN, Epoch

log = logging.getLogger(__name__)

#: Number of whitespace-separated tokens on a data line (prefix, code, id, date, time + 15).
_N_TOKENS = 20
#: The :class:`AvapsDecoder` counters of lines that could not be used (damaged).
DAMAGED_LINE_REASONS = ("bad_field_count", "bad_number", "bad_time", "not_avaps",
                        "bad_sonde_id", "overlong")
_HEADER_KINDS = frozenset({"STA", "COM", "LAU", "END", "VER", "FMT", "TOF"})


def parse_line_time(date_tok: str, time_tok: str) -> tuple[float, float] | None:
    """(POSIX seconds, seconds of day) from ``yymmdd`` and ``hhmmss.ss``; None if malformed."""
    if len(date_tok) != 6 or not date_tok.isdigit() or len(time_tok) < 6:
        return None
    try:
        yy, mo, dd = int(date_tok[0:2]), int(date_tok[2:4]), int(date_tok[4:6])
        hh, mi = int(time_tok[0:2]), int(time_tok[2:4])
        ss = float(time_tok[4:])
    except ValueError:
        return None
    if not (1 <= mo <= 12 and 1 <= dd <= 31 and hh < 24 and mi < 60 and 0.0 <= ss < 61.0):
        return None
    tod = hh * 3600.0 + mi * 60.0 + ss
    day0 = calendar.timegm((2000 + yy, mo, dd, 0, 0, 0))
    return day0 + tod, tod


def _value(tok: str, sentinel: float, lo: float, hi: float) -> tuple[float | None, bool]:
    """(value or None, out_of_range) for one numeric token with its missing-value sentinel."""
    v = float(tok)  # ValueError handled by the caller
    if not math.isfinite(v) or abs(v - sentinel) < 1e-6:
        return None, False
    if not lo <= v <= hi:
        return None, True
    return v, False


#: Most ``COM`` header lines kept (a D-file has a handful; a stream could send them forever).
MAX_COMMENTS = 100


def _plausible_id(sid: str) -> bool:
    """An AVAPS sonde serial is ASCII letters and digits (e.g. ``233530220``); anything
    else on a line is damage (or hostile: it names products)."""
    return sid.isascii() and sid.isalnum()


@dataclass
class AvapsDecoder:
    """Streaming decoder of D-file lines: :meth:`feed_line` -> an :class:`Epoch` or None.

    Never raises on bad input: every line is counted in :attr:`counters` under one reason
    (``data``, ``header``, ``aircraft_obs``, ``no_sonde_data``, ``bad_field_count``,
    ``bad_number``, ``bad_time``, ``not_avaps``, ``bad_sonde_id`` (not letters and digits,
    or not of the length and kind of the file's sonde id), ``blank``) and fields outside their physical
    range are counted as ``out_of_range_<field>`` and dropped (None). ``launch_time_utc_s`` is
    set from the ``LAU`` line, ``sonde_id`` from the first line that names one.
    """

    source: str | None = None
    counters: Counter = field(default_factory=Counter)
    launch_time_utc_s: float | None = None
    start_time_utc_s: float | None = None
    end_time_utc_s: float | None = None
    sonde_id: str | None = None
    comments: list[str] = field(default_factory=list)

    def feed_line(self, line: str) -> Epoch | None:
        """Decode one line (with or without its newline)."""
        toks = line.split()
        if not toks:
            self.counters["blank"] += 1
            return None
        head = toks[0]
        if head.startswith("AVAPS-T") and len(toks) >= 2 and toks[1] in _HEADER_KINDS:
            self._header(toks, line)
            return None
        if not head.startswith("AVAPS-D") or len(toks) < 2:
            self.counters["not_avaps"] += 1
            return None
        if len(toks) != _N_TOKENS:
            self.counters["bad_field_count"] += 1
            return None
        code = toks[1]
        if code == "A00":
            self.counters["aircraft_obs"] += 1
            return None
        if len(code) != 3 or code[0] not in "PS" or not code[1:].isdigit():
            self.counters["not_avaps"] += 1
            return None
        sid, own = toks[2], self.sonde_id
        if not _plausible_id(sid) or (own is not None and (
                len(sid) != len(own) or (own.isdigit() and not sid.isdigit()))):
            self.counters["bad_sonde_id"] += 1  # a damaged id: not a sonde of its own
            return None
        times = parse_line_time(toks[3], toks[4])
        if times is None:
            self.counters["bad_time"] += 1
            return None
        try:
            epoch = self._data(toks, code, times)
        except ValueError:
            self.counters["bad_number"] += 1
            return None
        if epoch is None:
            self.counters["no_sonde_data"] += 1
            return None
        self.counters["data"] += 1
        return epoch

    def _header(self, toks: list[str], line: str) -> None:
        self.counters["header"] += 1
        kind = toks[1]
        if kind in ("STA", "LAU", "END") and len(toks) >= 5:
            times = parse_line_time(toks[3], toks[4])
            if times is None:
                self.counters["bad_time"] += 1
                return
            if self.sonde_id is None:
                if not _plausible_id(toks[2]):
                    self.counters["bad_sonde_id"] += 1
                    return
                self.sonde_id = toks[2]
            if kind == "LAU":
                self.launch_time_utc_s = times[0]
            elif kind == "STA":
                self.start_time_utc_s = times[0]
            else:
                self.end_time_utc_s = times[0]
        elif kind == "COM":
            if len(self.comments) < MAX_COMMENTS:
                self.comments.append(line.split("COM", 1)[1].strip())
            else:
                self.counters["comments_dropped"] += 1

    def _range(self, name: str, tok: str, sentinel: float, lo: float, hi: float) -> float | None:
        v, bad = _value(tok, sentinel, lo, hi)
        if bad:
            self.counters[f"out_of_range_{name}"] += 1
        return v

    def _data(self, toks: list[str], code: str, times: tuple[float, float]) -> Epoch | None:
        wdir = self._range("wind_dir", toks[8], 999.0, 0.0, 360.0)
        wspd = self._range("wind_speed", toks[9], 999.0, 0.0, 400.0)
        vz = self._range("vert_veloc", toks[10], 99.0, -150.0, 150.0)
        lon = self._range("lon", toks[11], 999.0, -180.0, 180.0)
        lat = self._range("lat", toks[12], 99.0, -90.0, 90.0)
        snd_sat: int | None = int(toks[17])
        if not 0 <= snd_sat <= 255:  # type: ignore[operator]
            self.counters["out_of_range_sats"] += 1
            snd_sat = None
        werr = self._range("wind_error", toks[18], 99.0, 0.0, 98.0)
        galt = self._range("gps_alt", toks[19], 99999.0, -1000.0, 40000.0)
        if lat is None or lon is None:
            lat = lon = None
        if wdir is None or wspd is None:
            wdir = wspd = None
        if lat is None and wspd is None:
            return None
        if self.sonde_id is None:
            self.sonde_id = toks[2]
        if lat is not None:
            fix = FIX_MODE_3D if galt is not None else FIX_MODE_2D
        else:
            fix = FIX_MODE_UNKNOWN
            galt = None
        return Epoch(
            time_utc_s=times[0],
            tod_s=times[1],
            fix_mode=fix,
            lat_deg=lat,
            lon_deg=lon,
            alt_msl_m=galt,
            speed_ms=wspd,
            course_deg=None if wdir is None else (wdir + 180.0) % 360.0,
            climb_ms=vz if wspd is not None else None,
            sats=snd_sat,
            vel_acc_ms=werr if wspd is not None else None,
            source=self.source if self.source is not None else toks[2],
            sentences=(code,),
        )


@dataclass(frozen=True)
class AvapsSounding:
    """A whole D-file: its epochs in file order and what the header said."""

    epochs: list[Epoch]
    sonde_id: str | None
    launch_time_utc_s: float | None
    start_time_utc_s: float | None
    end_time_utc_s: float | None
    counters: dict[str, int]
    comments: list[str]

    @property
    def descent(self) -> list[Epoch]:
        """The file's own sonde after launch: record codes ``S..`` with the header's sonde id
        (a D-file can hold lines of another sonde heard on the same channel), file order."""
        return [e for e in self.epochs if e.sentences and e.sentences[0].startswith("S")
                and (self.sonde_id is None or e.source == self.sonde_id)]


def decode_lines(lines: Iterable[str], source: str | None = None) -> AvapsSounding:
    """Decode D-file lines (any iterable of str) into an :class:`AvapsSounding`."""
    dec = AvapsDecoder(source=source)
    epochs = [e for e in map(dec.feed_line, lines) if e is not None]
    return AvapsSounding(epochs, dec.sonde_id, dec.launch_time_utc_s, dec.start_time_utc_s,
                         dec.end_time_utc_s, dict(dec.counters), dec.comments)


#: The first two bytes of a gzip member (RFC 1952).
GZIP_MAGIC = b"\x1f\x8b"


def read_maybe_gzip(path: Path) -> bytes:
    """A file's bytes, gunzipped when it is gzip (by content, not by name: archives such as
    NCAR's keep their D-files and EOL files gzipped). Raises GroundError if the file cannot be
    read or its gzip stream is damaged."""
    try:
        data = path.read_bytes()
        if data.startswith(GZIP_MAGIC):
            data = gzip.decompress(data)
    except (OSError, EOFError, gzip.BadGzipFile, zlib.error) as exc:
        raise GroundError(f"cannot read {path}: {exc}", data=str(path)) from exc
    return data


def _read_text_lines(path: Path) -> Iterator[str]:
    # latin-1 maps every byte: a corrupted byte spoils its line (counted), never the file
    return iter(read_maybe_gzip(path).decode("latin-1").splitlines())


def read_dfile(path: str | Path, source: str | None = None) -> AvapsSounding:
    """Read an AVAPS D-file, plain or gzipped. Raises GroundError only if the file cannot be
    read."""
    return decode_lines(_read_text_lines(Path(path)), source=source)


def looks_like_dfile(head: bytes) -> bool:
    """True when the first bytes of a file look like an AVAPS D-file (for source detection)."""
    text = head[:4096].decode("latin-1", errors="replace")
    return re.search(r"^AVAPS-[TD]\d\d (STA|COM|P\d\d|S\d\d) ", text, re.MULTILINE) is not None


# --- ASPEN QC CSV (the reference profile) -------------------------------------------------

_QC_COLUMNS = ("time", "gpsalt", "alt", "lat", "lon", "pres", "tdry", "rh", "wspd", "wdir",
               "u_wind", "v_wind", "dz")


@dataclass(frozen=True)
class AspenProfile:
    """ASPEN's QC'd profile of one drop, sorted by time (arrays; NaN = missing).

    ``time_s`` counts from the launch (the D-file's ``LAU`` time, e.g. 17:38:37.76);
    ``time_origin_utc_s`` is the column title's epoch, which in these exports is that launch
    time truncated to whole seconds (17:38:37) - pair profiles with D-files by the ``LAU``
    time, or by altitude as the comparisons do; ``gpsalt_m`` is GPS altitude MSL,
    ``alt_m`` ASPEN's geopotential altitude; ``u_ms``/``v_ms`` the QC'd wind toward east/north
    (ASPEN removes the release transient and glitches, smooths and applies its dynamic
    correction); ``dz_ms`` the vertical velocity (negative down). ``params`` holds the second
    header line's ``key=value`` pairs as strings.
    """

    time_origin_utc_s: float | None
    params: dict[str, str]
    time_s: NDArray[np.float64]
    gpsalt_m: NDArray[np.float64]
    alt_m: NDArray[np.float64]
    lat_deg: NDArray[np.float64]
    lon_deg: NDArray[np.float64]
    u_ms: NDArray[np.float64]
    v_ms: NDArray[np.float64]
    dz_ms: NDArray[np.float64]

    def wind_samples(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """(time_s, gps altitude MSL m, u, v) of every row with a wind, altitude interpolated
        linearly in time from the rows that carry one (winds come at 4 Hz, positions at 2 Hz)."""
        have_alt = np.isfinite(self.gpsalt_m)
        have_wind = np.isfinite(self.u_ms) & np.isfinite(self.v_ms)
        if have_alt.sum() < 2 or not have_wind.any():
            empty = np.zeros(0)
            return empty, empty, empty, empty
        t = self.time_s[have_wind]
        alt = np.interp(t, self.time_s[have_alt], self.gpsalt_m[have_alt])
        return t, alt, self.u_ms[have_wind], self.v_ms[have_wind]

    def track_epochs(self, source: str = "") -> list[Epoch]:
        """The GPS track the profile carries: one 3-D :class:`Epoch` per row with latitude,
        longitude and GPS altitude (positions only: no velocity), UTC = origin + time. Empty
        without a time origin."""
        if self.time_origin_utc_s is None:
            return []
        ok = np.isfinite(self.lat_deg) & np.isfinite(self.lon_deg) & np.isfinite(self.gpsalt_m)
        t0 = self.time_origin_utc_s
        return [Epoch(time_utc_s=t0 + float(t), fix_mode=FIX_MODE_3D, fix_quality=1,
                      lat_deg=float(la), lon_deg=float(lo), alt_msl_m=float(z), source=source,
                      sentences=("track",))
                for t, la, lo, z in zip(self.time_s[ok], self.lat_deg[ok], self.lon_deg[ok],
                                        self.gpsalt_m[ok], strict=True)]


def utc_of_match(m: re.Match[str] | None) -> float | None:
    """POSIX seconds (UTC) of a match whose six groups are year, month, day, hour, minute
    and (possibly fractional) seconds; None for no match."""
    if m is None:
        return None
    y, mo, d, h, mi = (int(g) for g in m.groups()[:5])
    return calendar.timegm((y, mo, d, h, mi, 0)) + float(m.group(6))


def since_origin_utc_s(title: str) -> float | None:
    """The epoch of a ``... since YYYY-MM-DD hh:mm:ss ...`` time title or units string
    (ASPEN's CSV column titles, CF netCDF units), POSIX s; None without one."""
    return utc_of_match(re.search(
        r"since (\d{4})-(\d\d)-(\d\d)[ T](\d\d):(\d\d):(\d\d(?:\.\d*)?)", title))


def read_aspen_qc_csv(path: str | Path) -> AspenProfile:
    """Read an ASPEN QC CSV, plain or gzipped. Raises GroundError for an unreadable or
    malformed file.

    (This is a reference for tests and benchmarks, not a stream: a bad file is an error.)
    """
    p = Path(path)
    try:
        lines = read_maybe_gzip(p).decode("utf-8").splitlines()
    except (GroundError, UnicodeDecodeError) as exc:
        why = exc.__cause__ if isinstance(exc, GroundError) and exc.__cause__ else exc
        raise GroundError(f"cannot read ASPEN QC CSV {p}: {why}", data=str(p)) from exc
    params: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].startswith("#"):
        params.update(re.findall(r"(\w+)=(\S+)", lines[i]))
        i += 1
    if i >= len(lines):
        raise GroundError(f"ASPEN QC CSV {p} has no column-title line", data=str(p))
    titles = [t.split("[", 1)[0].strip() for t in lines[i].split(",")]
    if tuple(titles) != _QC_COLUMNS:
        raise GroundError(f"ASPEN QC CSV {p}: unexpected columns {titles}", data=titles)
    origin = since_origin_utc_s(lines[i].split(",", 1)[0])
    rows = []
    for n, line in enumerate(lines[i + 1:], start=i + 2):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != len(_QC_COLUMNS):
            raise GroundError(f"ASPEN QC CSV {p} line {n}: {len(cells)} fields, expected "
                              f"{len(_QC_COLUMNS)}", data=line)
        try:
            rows.append([float(c) if c.strip() else math.nan for c in cells])
        except ValueError as exc:
            raise GroundError(f"ASPEN QC CSV {p} line {n}: {exc}", data=line) from exc
    a = np.array(rows, dtype=float).reshape(-1, len(_QC_COLUMNS))
    a = a[np.argsort(a[:, 0], kind="stable")]
    col = {name: a[:, j] for j, name in enumerate(_QC_COLUMNS)}
    return AspenProfile(origin, params, col["time"], col["gpsalt"], col["alt"], col["lat"],
                        col["lon"], col["u_wind"], col["v_wind"], col["dz"])


def sonde_from_aspen(params: dict[str, str], name: str = "dropsonde") -> SondeParams:
    """Sonde parameters from an ASPEN QC header (``ChuteArea`` cm^2, ``DragCoef``,
    ``DropSondeMass`` g).

    The horizontal drag is taken equal to the vertical one (CDx Ax = CDz Az = DragCoef x
    ChuteArea): drag along the 3-D airspeed, the assumption behind ASPEN's own dynamic wind
    correction ``w_adj = w - (dw/dt) dz / g`` (NCAR ASPEN documentation, "DynWindAdj"), which is
    seed eq. 1 with tau = 1/k = |dz|/g, i.e. k = 0.5 rho CDz Az V / m at terminal descent.
    """
    try:
        area_m2 = float(params["ChuteArea"]) / 1e4
        cd = float(params["DragCoef"])
        mass_kg = float(params["DropSondeMass"]) / 1e3
    except KeyError as exc:
        raise GroundError(f"ASPEN header lacks {exc.args[0]}", data=params) from exc
    except ValueError as exc:
        raise GroundError(f"ASPEN header has a bad chute parameter: {exc}", data=params) from exc
    return make_sonde({"name": name, "mass_kg": mass_kg, "reference_area_m2": area_m2,
                       "cd_vertical": cd, "cd_horizontal": cd, "horizontal_area_m2": area_m2})
