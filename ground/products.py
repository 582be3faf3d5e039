"""The station's products (docs/design.md): fixes CSV, wind profile CSV, summary JSON.

- **fixes CSV** (:class:`FixesCsvWriter`): header ``time_utc,sonde,lat_deg,lon_deg,alt_msl_m,
  speed_ms,course_deg,fix_quality,sats,hdop``; one row per accepted receiver epoch with a
  position, in the order the station accepted them (every sonde in one file). ``time_utc`` is
  ISO 8601 with milliseconds and ``Z`` (empty while the receiver's date is unknown); a 2-D fix
  has ``alt_msl_m`` empty; unknown fields are empty, never 0. Rows are written as they come and
  flushed to the operating system at least once a second of the data, so a crash loses at
  most the last second.
- **profile CSV** (:func:`write_profile`): ``ground.wind.profile``'s format (docs/design.md header;
  ``alt_msl_ft`` with ``units="ft"``), replaced atomically (a temporary file renamed over the
  old one), so a reader never sees half a profile while the live one is rewritten.
- **summary JSON** (:func:`build_summary`, :func:`write_json`): docs/design.md's ``{"sondes": [{"id",
  "fixes", "rejected_frames", "landed", "predicted_impacts": []}...]}`` extended with what the
  station counted (module :mod:`ground.station`), link and decoder counters, the settings and
  ``warnings``. Everything in it derives from the chunks fed and the settings, so a replay
  writes the same bytes.

Numbers are printed with fixed precision (positions 1e-7 deg, about 1 cm; altitudes 1 cm;
speeds 1 mm/s; courses 0.01 deg; times 1 ms) so the files are stable across platforms.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

from ground.errors import GroundError
from ground.station import SondeState, Station
from ground.track import Moment
from ground.wind.profile import ProfileRow, profile_csv_lines
from protocol.epoch import Epoch

FIXES_HEADER = ("time_utc", "sonde", "lat_deg", "lon_deg", "alt_msl_m", "speed_ms",
                "course_deg", "fix_quality", "sats", "hdop")
#: Summary format version (bump on incompatible changes).
SUMMARY_VERSION = 1


#: The milliseconds of 10000-01-01T00:00:00Z: below it (and from 1970) ``time.gmtime``'s
#: fields give :func:`iso_utc` the very text of ``datetime.strftime`` in half the time
#: (it times every row of a fixes CSV).
_ISO_FAST_END_MS = 253_402_300_800_000


def iso_utc(t_s: float | None) -> str | None:
    """POSIX seconds as ISO 8601 UTC with milliseconds and ``Z``; None for None."""
    if t_s is None or not math.isfinite(t_s):
        return None
    ms = round(t_s * 1000.0)
    if 0 <= ms < _ISO_FAST_END_MS:
        g = time.gmtime(ms // 1000)
        return (f"{g.tm_year:04d}-{g.tm_mon:02d}-{g.tm_mday:02d}T{g.tm_hour:02d}:"
                f"{g.tm_min:02d}:{g.tm_sec:02d}.{ms % 1000:03d}Z")
    dt = datetime.fromtimestamp(ms // 1000, tz=UTC)
    return dt.strftime("%Y-%m-%dT%H:%M:%S") + f".{ms % 1000:03d}Z"


def _num(x: float | int | None, fmt: str) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return ""
    return format(x, fmt)


def fix_row(sonde: str, e: Epoch, time_utc_s: float | None = None) -> list[str]:
    """The fixes-CSV fields of one epoch (``time_utc_s`` overrides the epoch's UTC, e.g. a
    time the track resolved)."""
    t = e.time_utc_s if time_utc_s is None else time_utc_s
    return [iso_utc(t) or "", sonde, _num(e.lat_deg, ".7f"), _num(e.lon_deg, ".7f"),
            _num(e.alt_msl_m, ".2f"), _num(e.speed_ms, ".3f"), _num(e.course_deg, ".2f"),
            _num(e.fix_quality, "d"), _num(e.sats, "d"), _num(e.hdop, ".2f")]


#: What makes a CSV field need quotes (RFC 4180).
_CSV_SPECIAL = re.compile(r'[,"\r\n]')


def _csv_field(s: str) -> str:
    if _CSV_SPECIAL.search(s) is not None:
        return '"' + s.replace('"', '""') + '"'
    return s


class FixesCsvWriter:
    """Append rows to a fixes CSV as epochs are accepted (module docstring).

    ``flush_interval_s`` is in *data* time (the rows' receive times): the file is flushed when
    a row arrives that much after the last flush, and on :meth:`close`. Raises GroundError if
    the file cannot be created; write errors later are raised as GroundError too (the caller
    decides to stop).
    """

    def __init__(self, path: str | os.PathLike, flush_interval_s: float = 1.0) -> None:
        self.path = Path(path)
        self.flush_interval_s = float(flush_interval_s)
        self.rows = 0
        try:
            self._fh: TextIO | None = open(self.path, "w", encoding="utf-8", newline="")  # noqa: SIM115
            self._fh.write(",".join(FIXES_HEADER) + "\n")
            self._fh.flush()
        except OSError as exc:
            raise GroundError(f"cannot write fixes CSV {self.path}: {exc.strerror}",
                              data=str(self.path)) from exc
        self._last_flush: float | None = None

    def write(self, sonde: str, e: Epoch, time_utc_s: float | None = None,
              rx_time_s: float | None = None) -> None:
        if self._fh is None:
            raise GroundError(f"fixes CSV {self.path} is closed", data=str(self.path))
        line = ",".join(map(_csv_field, fix_row(sonde, e, time_utc_s))) + "\n"
        try:
            self._fh.write(line)
            self.rows += 1
            if rx_time_s is not None and (self._last_flush is None or
                                          rx_time_s - self._last_flush >= self.flush_interval_s):
                self._fh.flush()
                self._last_flush = rx_time_s
        except OSError as exc:
            raise GroundError(f"cannot write fixes CSV {self.path}: {exc.strerror}",
                              data=str(self.path)) from exc

    def close(self) -> None:
        if self._fh is None:
            return
        fh, self._fh = self._fh, None
        try:
            fh.close()
        except OSError as exc:
            raise GroundError(f"cannot write fixes CSV {self.path}: {exc.strerror}",
                              data=str(self.path)) from exc

    def __enter__(self) -> FixesCsvWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename,
    so that a reader sees the old or the new content, never a mix. A symbolic link is
    written through (its target replaced); a device or a pipe is refused (a rename would
    replace the device itself). GroundError on failure."""
    p = Path(os.path.realpath(path))
    if p.exists() and not p.is_file():
        raise GroundError(f"cannot write {path}: not a regular file", data=str(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent or ".")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.chmod(tmp, 0o644)  # mkstemp makes it private; products are ordinary files
            os.replace(tmp, p)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    except OSError as exc:
        raise GroundError(f"cannot write {p}: {exc.strerror or exc}", data=str(p)) from exc


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """:func:`atomic_write_bytes` of ``text`` in UTF-8, its newlines as they are."""
    atomic_write_bytes(path, text.encode("utf-8"))


def profile_text(rows: list[ProfileRow], units: str = "m") -> str:
    """The profile CSV as text (``ground.wind.profile`` format)."""
    return "".join(",".join(r) + "\n" for r in profile_csv_lines(rows, units))


def write_profile(rows: list[ProfileRow], path: str | os.PathLike, units: str = "m") -> None:
    """Write (atomically replace) a profile CSV."""
    atomic_write_text(path, profile_text(rows, units))


#: Longest sonde tag in a file name (a name component may have 255 bytes at most).
MAX_FILE_TAG = 64


def sonde_file_tag(sonde_id: str) -> str:
    """A sonde id made safe for a file name (``127.0.0.1:5000`` -> ``127.0.0.1_5000``).

    Sonde ids come from telemetry (an AVAPS serial, a peer name), so the tag is one path
    component of at most :data:`MAX_FILE_TAG` characters from ``[A-Za-z0-9._-]``, never
    ``.``/``..``: an id that is too long, or has nothing usable, is cut and given a hash of
    the whole id (``sonde-3f2a9c1e``) so that two such sondes do not share a file."""
    tag = re.sub(r"[^A-Za-z0-9._-]+", "_", sonde_id).strip("._")
    if tag and len(tag) <= MAX_FILE_TAG:
        return tag
    digest = hashlib.sha1(sonde_id.encode("utf-8", "surrogatepass")).hexdigest()[:8]
    return f"{tag[:MAX_FILE_TAG - 9].rstrip('._')}-{digest}" if tag else f"sonde-{digest}"


def per_sonde_path(path: str | os.PathLike, sonde_id: str) -> Path:
    """``profile.csv`` -> ``profile.<sonde>.csv``."""
    p = Path(path)
    return p.with_name(f"{p.stem}.{sonde_file_tag(sonde_id)}{p.suffix}")


def profile_files(station: Station, path: str | os.PathLike
                  ) -> list[tuple[Path, list[ProfileRow]]]:
    """What the profile product consists of: ``path`` with the primary sonde's profile (the
    first released; header only if none) and, with several sondes, ``<stem>.<sonde>.csv`` for
    each sonde that has estimates - as (path, rows), each sonde binned once."""
    rows = {s.id: station.profile(s.id) for s in station.sondes.values() if s.estimates()}
    primary = station.primary_sonde()
    out = [(Path(path), rows.get(primary, []) if primary is not None else [])]
    if len(station.sondes) > 1:
        out += [(per_sonde_path(path, sid), r) for sid, r in rows.items()]
    return out


def write_profiles(station: Station, path: str | os.PathLike, units: str = "m"
                   ) -> list[Path]:
    """Write the profile product (:func:`profile_files`); returns the files written."""
    files = profile_files(station, path)
    for p, rows in files:
        write_profile(rows, p, units)
    return [p for p, _ in files]


# --- summary ------------------------------------------------------------------------------
def _r(x: float | None, nd: int) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), nd)


def moment_json(m: Moment | None, with_method: bool = True) -> dict[str, Any] | None:
    """``{"time_utc", "lat_deg", "lon_deg", "alt_msl_m"[, "detected_by"]}`` or None."""
    if m is None:
        return None
    out: dict[str, Any] = {"time_utc": iso_utc(m.time_utc_s), "lat_deg": _r(m.lat_deg, 7),
                           "lon_deg": _r(m.lon_deg, 7), "alt_msl_m": _r(m.alt_msl_m, 2)}
    if with_method:
        out["detected_by"] = m.detected_by
    return out


def _wind_json(station: Station, s: SondeState) -> dict[str, Any]:
    latest = s.latest
    flt = s.filter
    return {
        "estimates": len(s.live),
        "smoothed": s.smoothed is not None,
        "smoothed_estimates": len(s.smoothed) if s.smoothed is not None else 0,
        "profile_bins": station.profile_bins(s.id),
        "filter_reference": (None if s.filter_reference is None else
                             {"lat_deg": _r(s.filter_reference[0], 7),
                              "lon_deg": _r(s.filter_reference[1], 7),
                              "alt_msl_m": _r(s.filter_reference[2], 2)}),
        "latest": None if latest is None else {
            "time_utc": iso_utc(s.track.utc_of(latest.t_s)),
            "alt_msl_m": _r(latest.alt_msl_m, 2), "wind_e_ms": _r(latest.wind_e_ms, 3),
            "wind_n_ms": _r(latest.wind_n_ms, 3), "wind_speed_ms": _r(latest.wind_speed_ms, 3),
            "wind_from_deg": _r(latest.wind_from_deg, 1),
            "sigma_ms": _r(math.hypot(latest.sigma_e_ms, latest.sigma_n_ms) / math.sqrt(2), 3),
        },
        "filter": dict(sorted(flt.counters.items())) if flt is not None else {},
    }


def _estimated_json(s: SondeState) -> dict[str, Any] | None:
    """What the post-flight estimator measured (None before it ran): the horizontal drag
    (``cd_horizontal`` for the sonde file's horizontal area, 1-sigma, and where it comes
    from) and the GPS noise the data showed."""
    d = s.drag
    if d is None:
        return None
    noise = s.noise or {}
    sig = noise.get("sigma", {})
    down = noise.get("downweighted", {})
    return {
        "cd_horizontal": _r(d.cd_horizontal, 4),
        "cd_horizontal_sigma": _r(d.cd_horizontal_sigma, 4),
        "drag_from": "release_transient" if d.observed else "sonde_file",
        "drag_note": d.reason,
        "release_airspeed_ms": _r(d.initial_airspeed_ms, 2),
        "noise": {"velocity_sigma_ms": _r(sig.get("velocity"), 4),
                  "position_sigma_m": _r(sig.get("position"), 3),
                  "altitude_sigma_m": _r(sig.get("altitude"), 3),
                  "climb_sigma_ms": _r(sig.get("climb"), 4),
                  "velocity_glitch_share": _r(down.get("velocity"), 4)},
    }


def _sonde_json(station: Station, s: SondeState) -> dict[str, Any]:
    tr = s.track
    st = s.last_status
    return {
        "id": s.id,
        "fixes": tr.counters["fixes"],
        "rejected_frames": station.ingest.rejected_frames_of(s.id),
        "landed": moment_json(tr.landing),
        "predicted_impacts": [],
        "protocol": s.kind,
        "streams": list(s.peers),
        "state": tr.state,
        "release": moment_json(tr.release),
        "reported": {"release": moment_json(tr.reported_release, False),
                     "landing": moment_json(tr.reported_landing, False)},
        "first_fix": moment_json(tr.first_fix, False),
        "last_fix": moment_json(tr.last_fix, False),
        "track": tr.snapshot(),
        "wind": _wind_json(station, s),
        "estimated": _estimated_json(s),
        "descent": None if s.descent is None else {
            "partial": s.descent["partial"],
            "seen_from_alt_msl_m": _r(s.descent["seen_from_alt_msl_m"], 2),
            "reason": s.descent["reason"]},
        "statuses": s.statuses,
        "last_status": None if st is None else {
            "state": st.state, "sonde_id": st.sonde_id, "battery_v": _r(st.battery_v, 3),
            "uptime_s": _r(st.uptime_s, 3), "tx_overflows": st.tx_overflows,
            "uart_overflows": st.uart_overflows, "resets": st.resets},
        "events": [{"kind": ev["kind"], "text": ev["text"],
                    "time_utc": iso_utc(ev["time_utc_s"])} for ev in s.events],
        "wind_reports": s.wind_reports,
        "fixes_outside_receiver_masks": s.fixes_outside_masks,
    }


def warnings_for(station: Station) -> list[str]:
    """Plain-language warnings about what the data did not show or showed wrong."""
    out: list[str] = []
    ing = station.ingest
    if ing.counters["bytes"] == 0 and not station.counters["items"]:
        out.append("no data received")
    elif not station.sondes:
        kinds = {d.kind for d in ing.streams.values()}
        if kinds == {None}:
            out.append(f"no telemetry recognised in {ing.counters['bytes']} bytes (not NMEA, UBX, "
                       "MAVLink or an AVAPS D-file)")
        else:
            out.append("no sonde data decoded (the streams held no fixes)")
    if ing.counters["streams_refused"]:
        out.append(f"{ing.counters['streams_refused']} chunks from peers beyond the first "
                   f"{ing.max_streams} were dropped")
    for peer, dec in ing.streams.items():
        name = peer or "the source"
        if dec.kind is None and dec.undetected_bytes:
            out.append(f"stream {name}: {dec.undetected_bytes} bytes not recognised")
        bad = dec.rejected_frames()
        signing = {k: v for k, v in dec.signing_rejects().items() if v}
        if signing:
            what = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in signing.items())
            out.append(f"stream {name}: MAVLink frames refused by signing: {what}")
            bad -= sum(signing.values())
        if bad:
            why = {k: v for k, v in (dec.counters().get("rejects") or {}).items() if v}
            reasons = f" ({', '.join(f'{k} {v}' for k, v in why.items())})" if why else ""
            out.append(f"stream {name}: {bad} damaged {dec.kind} sentences/frames/lines "
                       f"rejected{reasons}")
    g = station.ground_msl_m
    for s in station.sondes.values():
        tr = s.track
        c = tr.counters
        sid = f"sonde {s.id}"
        if s.fixes_outside_masks:
            out.append(f"{sid}: {s.fixes_outside_masks} fixes outside the receiver's DOP and "
                       "accuracy masks (UBX fix-OK clear) taken as no fix")
        if c["fixes"] == 0:
            out.append(f"{sid}: no position fix")
            continue
        if c["fixes"] == c["fixes_2d"]:
            out.append(f"{sid}: only 2-D fixes (no altitude): no release or landing seen, "
                       "no winds")
        if tr.release is None:
            out.append(f"{sid}: never released (no descent seen in {c['fixes']} fixes): "
                       "no wind profile")
        elif tr.release.detected_by == "reported":
            out.append(f"{sid}: release not seen in the data; taken from the sonde's report")
        elif tr.release.detected_by == "post_flight":
            out.append(f"{sid}: release found only when the whole descent was re-examined "
                       "(the live rules missed or misplaced it)")
        if s.descent is not None and s.descent["partial"]:
            out.append(f"{sid}: descent seen only from {s.descent['seen_from_alt_msl_m']:.0f} m "
                       "MSL (the data begin mid-descent): the profile covers what was seen")
        elif tr.reported_release is not None and tr.release is not None \
                and tr.release.t_s is not None \
                and abs(tr.release.t_s - tr.reported_release.t_s) > 5.0:
            out.append(f"{sid}: release seen in the data "
                       f"{tr.release.t_s - tr.reported_release.t_s:+.1f} s from the sonde's "
                       "report")
        if tr.release is not None and tr.landing is None:
            alt = tr.last_alt_msl_m
            where = ""
            if alt is not None:
                where = f"; last fix at {alt:.0f} m MSL"
                if g is not None:
                    where += f" ({alt - g:.0f} m above ground)"
            out.append(f"{sid}: never landed (no landing seen in the data{where})")
        elif tr.landing is not None and tr.landing.detected_by == "reported":
            out.append(f"{sid}: landing not seen in the data; taken from the sonde's report")
        rej = c["rejected"]
        if rej and rej > 0.05 * c["received"]:
            reasons = ", ".join(f"{k} {v}" for k, v in tr.snapshot()["rejected_by_reason"].items())
            out.append(f"{sid}: {rej} of {c['received']} epochs rejected ({reasons})")
        if c["gaps"]:
            out.append(f"{sid}: {c['gaps']} gaps in the fixes, longest {tr.longest_gap_s:.1f} s")
        if tr.snapshot()["time_base"] == "rx":
            out.append(f"{sid}: the epochs carry no UTC time; receive times used instead")
        if s.filter is not None and s.filter.counters.get("restarts"):
            out.append(f"{sid}: the wind filter restarted {s.filter.counters['restarts']} "
                       "times after long gaps")
    return out


def build_summary(station: Station, settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """The summary JSON document (module docstring)."""
    snap = station.ingest.snapshot()
    sonde = station.sonde
    base_settings = {
        "ground_msl_m": station.ground_msl_m, "bin_m": station.bin_m,
        "sonde": {"name": sonde.name, "mass_kg": sonde.mass_kg,
                  "canopy_diameter_m": sonde.canopy_diameter_m,
                  "reference_area_m2": sonde.reference_area_m2,
                  "cd_vertical": sonde.cd_vertical, "cd_horizontal": sonde.cd_horizontal,
                  "horizontal_area_m2": sonde.horizontal_area_m2},
    }
    if settings:
        base_settings.update(settings)
    return {
        "sondes": [_sonde_json(station, s) for s in station.sondes.values()],
        "primary_sonde": station.primary_sonde(),
        "link": snap["link"],
        "decoders": snap["decoders"],
        "settings": base_settings,
        "warnings": warnings_for(station),
        "format_version": SUMMARY_VERSION,
    }


def json_text(doc: Any) -> str:
    """Stable JSON text (2-space indent, no NaN: GroundError if one slipped in)."""
    try:
        return json.dumps(doc, indent=2, allow_nan=False) + "\n"
    except ValueError as exc:
        raise GroundError(f"summary holds a non-finite number: {exc}") from exc


def write_json(doc: Any, path: str | os.PathLike) -> None:
    """Write (atomically replace) a JSON document."""
    atomic_write_text(path, json_text(doc))
