"""Recorded files as ground-station sources: what kind a file is, and a link that reads it.

``chutewind ground --source FILE`` accepts (detected from the content, not the name, except
``.tlog``):

==========  ===========================================================  ===================
kind        what                                                         chunk receive times
==========  ===========================================================  ===================
``rawlog``  our raw log (:mod:`protocol.rawlog`, magic ``CWRAWLG``)      as recorded, with
                                                                         the recorded peers
``tlog``    MAVProxy/QGroundControl telemetry log (8-byte big-endian     the records' stamps
            microsecond stamp before each MAVLink frame)
``nmea``    NMEA text: a raw receiver capture, or a gpsd-style capture   the sentences' time
            with ``#`` comment lines (skipped)                           of day
``ubx``     u-blox UBX binary, possibly mixed with NMEA (a u-center      the NAV frames' GPS
            ``.ubx`` log)                                                time of week
``avaps``   AVAPS dropsonde D-file (``AVAPS-T``/``AVAPS-D`` lines), also each line's UTC time
            gzipped
``mavlink`` a raw MAVLink 1/2 byte stream (no stamps)                    none recorded: the
                                                                         clock's ``now()``
``bytes``   anything else: read as bytes; the stream decoder counts it   the clock's ``now()``
==========  ===========================================================  ===================

``rawlog``, ``tlog``, ``nmea``, ``ubx``, ``mavlink`` and ``bytes`` are read by
:class:`protocol.links.files.FileSourceLink`; ``avaps`` by the same link fed by
:func:`avaps_items`: one chunk per line stamped with the line's own time, so that
``timing="recorded"`` replays a drop at its real pace and a raw log of the run carries
meaningful receive times.
"""

from __future__ import annotations

import gzip
import os
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from ground.errors import GroundError
from ground.sources.avaps import GZIP_MAGIC, looks_like_dfile, parse_line_time
from protocol import rawlog
from protocol.autodetect import KIND_MAVLINK, KIND_NMEA, KIND_TLOG, KIND_UBX, detect_stream_kind
from protocol.clock import Clock
from protocol.errors import LinkError
from protocol.links import FileSourceLink, Link, detect_file_kind, open_link, parse_link
from protocol.links.base import EventCallback
from protocol.links.spec import FileSpec

SOURCE_KINDS = ("rawlog", "tlog", "nmea", "ubx", "avaps", "mavlink", "bytes")
_HEAD_BYTES = 65536

TimedItem = tuple[float | None, bytes, str]  # (recorded time or None, data, peer)


def detect_source_file(path: str | os.PathLike) -> str:
    """One of :data:`SOURCE_KINDS` for an existing file (module docstring).

    Raises GroundError if the file cannot be read.
    """
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(_HEAD_BYTES)
    except OSError as exc:
        raise GroundError(f"cannot read source file {p}: {exc.strerror}", data=str(p)) from exc
    if head.startswith(rawlog.MAGIC):
        return "rawlog"
    if looks_like_dfile(head) or (head.startswith(GZIP_MAGIC) and looks_like_dfile(
            _gunzipped_head(p))):
        return "avaps"
    if p.suffix.lower() == ".tlog":
        return "tlog"
    try:
        kind = detect_file_kind(p)
    except LinkError as exc:
        raise GroundError(str(exc), data=str(p)) from exc
    if kind in ("nmea", "ubx"):
        return kind
    stream = detect_stream_kind(head, final=len(head) < _HEAD_BYTES)
    if stream == KIND_TLOG:
        return "tlog"
    if stream == KIND_MAVLINK:
        return "mavlink"
    if stream in (KIND_NMEA, KIND_UBX):
        return "bytes"  # GNSS data in a file of other bytes: decoded, no recorded timing
    return "bytes"


def _gunzipped_head(path: Path) -> bytes:
    """The first bytes of a gzipped file's content (b"" if it is not valid gzip)."""
    try:
        with gzip.open(path, "rb") as f:
            return f.read(_HEAD_BYTES)
    except (OSError, EOFError, zlib.error):
        return b""


def open_maybe_gzip(path: Path) -> BinaryIO:
    """The file opened for reading, through gzip when it starts with gzip's magic."""
    with open(path, "rb") as f:
        gz = f.read(2) == GZIP_MAGIC
    return gzip.open(path, "rb") if gz else open(path, "rb")  # noqa: SIM115 - caller closes


def _line_time(date_tok: bytes, time_tok: bytes) -> float | None:
    """POSIX seconds of a D-file line's ``yymmdd hhmmss.ss`` fields (None if malformed)."""
    times = parse_line_time(date_tok.decode("ascii", "replace"),
                            time_tok.decode("ascii", "replace"))
    return None if times is None else times[0]


def avaps_items(path: Path, counters: dict[str, int] | None = None
                ) -> Iterator[TimedItem]:
    """One item per line of a D-file (plain or gzipped), stamped with the line's UTC time
    (POSIX s).

    Lines without a parseable time (comments, damaged lines) take the previous line's time
    (None before any): they are still delivered, so a raw log holds every byte. A gzipped
    file cut short (or damaged) gives what decompresses before the damage, then ends,
    counted as ``truncated`` in ``counters``.
    """
    t: float | None = None
    with open_maybe_gzip(path) as f:
        lines = iter(f)
        while True:
            try:
                raw = next(lines)
            except StopIteration:
                return
            except (EOFError, zlib.error, gzip.BadGzipFile):
                if counters is not None:
                    counters["truncated"] = counters.get("truncated", 0) + 1
                return
            toks = raw.split()
            if len(toks) >= 5 and toks[0].startswith(b"AVAPS-"):
                tt = _line_time(toks[3], toks[4])
                if tt is not None:
                    t = tt
            yield t, raw, ""


def is_file_source(spec: str) -> bool:
    """Whether a link string names a file (docs/design.md: anything that is not another kind)."""
    return isinstance(parse_link(spec), FileSpec)


def open_source(spec: str, *, clock: Clock | None = None, timing: str = "fast",
                on_event: EventCallback | None = None) -> tuple[Link, str]:
    """Open ``--source``: a live link (``protocol.links.open_link``) or a recorded file.

    Returns ``(link, kind)``: ``kind`` is ``"live"`` for a live link, else the file kind of
    :data:`SOURCE_KINDS`. Raises LinkError / GroundError for a bad link string, a missing or
    unreadable file, or an empty file.
    """
    parsed = parse_link(spec)
    if not isinstance(parsed, FileSpec):
        return open_link(spec, clock=clock, timing=timing, on_event=on_event), "live"
    path = Path(parsed.path)
    if not path.is_file():
        raise GroundError(f"source file {path} does not exist or is not a file", data=str(path))
    if path.stat().st_size == 0:
        raise GroundError(f"source file {path} is empty", data=str(path))
    kind = detect_source_file(path)
    if kind == "avaps":
        return FileSourceLink(path, timing=timing, file_kind=kind, name=spec, clock=clock,
                              on_event=on_event, items=avaps_items), kind
    file_kind = kind if kind in ("rawlog", "tlog", "nmea", "ubx") else "bytes"
    if timing == "recorded" and file_kind == "bytes":
        raise GroundError(f"{path}: a {kind} file records no timing; use --timing fast",
                          data=str(path))
    return FileSourceLink(path, timing=timing, file_kind=file_kind, name=spec, clock=clock,
                          on_event=on_event), kind
