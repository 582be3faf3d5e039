"""File links: recorded streams as sources (:class:`FileSourceLink`), files as sinks
(:class:`FileSinkLink`).

A source file is recognised by its content (and ``.tlog`` by its name):

============  ===================================================================  ===========
kind          what                                                                 chunk times
============  ===================================================================  ===========
``rawlog``    our raw log (:mod:`protocol.rawlog`, magic ``CWRAWLG``)             recorded rx
                                                                                   times; peers
                                                                                   as recorded
``tlog``      MAVProxy/QGroundControl telemetry log: before each MAVLink frame    the stamps,
              an 8-byte big-endian timestamp in microseconds since 1970           POSIX s
``nmea``      NMEA text (gpsd captures): lines starting ``$``/``!`` are the        time of day
              majority of the non-comment lines in the first 64 KiB; ``#``        of the
              comment lines and blank lines are skipped                           sentences
``ubx``       u-blox UBX binary (u-center ``.ubx`` logs, gpsd's captures),       GPS time of
              possibly mixed with NMEA: checksum-valid UBX frames make at least   week of the
              a quarter of the first 64 KiB                                       NAV frames
``bytes``     anything else, read in 64 KiB chunks                                the clock's
                                                                                   now()
============  ===================================================================  ===========

``rx_time_s`` of a source's chunks is the time *recorded in the file* (the last column), so
a replay sees the same times whatever the pacing; only ``bytes`` files, which record none,
are stamped with the injected clock. With ``timing="fast"`` chunks come as fast as they are
read; with ``timing="recorded"`` chunk *i* is released when the injected clock has advanced by
``t_i - t_0`` since the first ``read`` (on a :class:`~protocol.clock.VirtualClock` the link
sleeps the clock forward, i.e. no real waiting). A ``bytes`` file has no timing to follow:
asking for it is a :class:`LinkError`.

NMEA text is released one receiver epoch at a time: lines are grouped until a sentence with a
time field (GGA, RMC, GNS, GLL, ZDA, GST, GBS, GRS) gives a new time; the group's time is the
sentence time of day, carried across midnight; a jump backwards or of more than
:data:`NMEA_MAX_GAP_S` forwards (a receiver's bogus first fix, a cut in a capture) is not
waited for (counted in ``format_stats["time_jumps"]``). UBX is released the same way, one
navigation epoch at a time: the frames (and any text between them) up to a navigation frame
(class NAV or HNR) of another ``iTOW``; the group's time is that GPS time of week, carried
across the week's end, with the same rule for jumps.

Sinks write the stream as it is given (``bytes``), except by suffix: ``*.rawlog`` writes a raw
log (each write one record, stamped with the injected clock and the ``peer`` argument), and
``*.tlog`` splits the stream into MAVLink frames and stamps each with the wall time at the
link's creation plus the injected clock's elapsed time (microseconds; bytes that are not
MAVLink frames are dropped and counted).

The .tlog format (records, resynchronisation, writing) is :mod:`protocol.mavlink.tlog`'s and
the frame lengths :mod:`protocol.mavlink.framer`'s; this module only moves their records.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path

from protocol import rawlog
from protocol.clock import Clock
from protocol.errors import LinkError
from protocol.links.base import OPENED, READ_SIZE, Chunk, EventCallback, Link

FILE_KINDS = ("rawlog", "tlog", "nmea", "ubx", "bytes")

#: NMEA text: forward jumps of sentence time longer than this (s) are not waited for.
NMEA_MAX_GAP_S = 60.0
#: An NMEA group (one epoch) longer than this is released in pieces.
_NMEA_MAX_GROUP = 65536
#: Most chunks one ``read`` returns.
_MAX_BATCH = 1024
#: Most bytes one ``read`` returns in fast mode (about).
_MAX_BATCH_BYTES = 1 << 20

#: Sentence types whose field N holds hhmmss.ss (NMEA 0183 v4.11 sentence layouts).
_TIME_FIELD = {b"GGA": 1, b"RMC": 1, b"GNS": 1, b"ZDA": 1, b"GST": 1, b"GBS": 1, b"GRS": 1,
               b"GLL": 5}

Item = tuple[float | None, bytes, str]  # (recorded time or None, data, peer)


def _looks_like_nmea_text(head: bytes) -> bool:
    nmea = other = 0
    for line in head.split(b"\n"):
        s = line.strip()
        if not s or s.startswith(b"#"):
            continue
        if s[:1] in (b"$", b"!"):
            nmea += 1
        else:
            other += 1
    return nmea > 0 and nmea > other


def detect_file_kind(path: str | os.PathLike) -> str:
    """One of :data:`FILE_KINDS` for an existing file (see the module docstring)."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(65536)
    except OSError as exc:
        raise LinkError(f"cannot read {p}: {exc.strerror}", str(p)) from exc
    if head.startswith(rawlog.MAGIC):
        return "rawlog"
    if p.suffix.lower() == ".tlog":
        return "tlog"
    if _looks_like_nmea_text(head):
        return "nmea"
    if _looks_like_ubx(head):
        return "ubx"
    return "bytes"


def _looks_like_ubx(head: bytes) -> bool:
    from protocol.ubx import UbxSplitter

    sp = UbxSplitter()
    sp.feed(head)
    c = sp.counters
    return c.frames >= 1 and c.frame_bytes * 4 >= len(head)


def nmea_time_of_day(line: bytes) -> float | None:
    """Seconds since UTC midnight printed in a sentence's time field, None if it has none."""
    if len(line) < 7 or line[:1] not in (b"$", b"!"):
        return None
    fields = line[1:].split(b"*", 1)[0].split(b",")
    addr = fields[0]
    if len(addr) != 5 or addr[:1] == b"P":
        return None
    idx = _TIME_FIELD.get(addr[2:5])
    if idx is None or idx >= len(fields):
        return None
    f = fields[idx].strip()
    if len(f) < 6 or not f[:6].isdigit():
        return None
    try:
        h, m, s = int(f[0:2]), int(f[2:4]), float(f[4:])
    except ValueError:
        return None
    if h > 23 or m > 59 or not 0 <= s < 61:
        return None
    return h * 3600 + m * 60 + s


def _timed_groups(units: Iterator[tuple[float | None, bytes]], period_s: float,
                  counters: dict[str, int]) -> Iterator[Item]:
    """Units (an NMEA line, a UBX frame) with their printed time or None, grouped into
    receiver epochs (module docstring): a group ends before a unit of another time; its time
    is the first one's, carried over the period's wrap (midnight, the GPS week's end)."""
    group: list[bytes] = []
    size = 0
    group_t: float | None = None
    sched: float | None = None
    for t, raw in units:
        if t is not None and group_t is None:
            group_t = sched = t
        elif t is not None and t != group_t:
            if group:
                yield sched, b"".join(group), ""
                group, size = [], 0
            dt = t - group_t  # type: ignore[operator]
            if dt < -period_s / 2:  # across the period's end
                dt += period_s
            if 0.0 <= dt <= NMEA_MAX_GAP_S:
                sched += dt  # type: ignore[operator]
            else:
                counters["time_jumps"] += 1
            group_t = t
        group.append(raw)
        size += len(raw)
        if size >= _NMEA_MAX_GROUP:
            yield sched, b"".join(group), ""
            group, size = [], 0
    if group:
        yield sched, b"".join(group), ""


def _nmea_items(path: Path, counters: dict[str, int]) -> Iterator[Item]:
    def lines() -> Iterator[tuple[float | None, bytes]]:
        with open(path, "rb") as f:
            for raw in f:
                s = raw.strip()
                if not s:
                    continue
                if s.startswith(b"#"):
                    counters["comment_lines"] += 1
                    continue
                yield nmea_time_of_day(s), raw

    yield from _timed_groups(lines(), 86400.0, counters)


#: UBX message classes whose payload starts with the GPS time of week (ms): NAV, HNR.
_UBX_TIMED_CLASSES = (0x01, 0x28)
_WEEK_S = 604800.0


def _ubx_items(path: Path, counters: dict[str, int]) -> Iterator[Item]:
    from protocol.ubx import UbxSplitter

    sp = UbxSplitter()

    def units() -> Iterator[tuple[float | None, bytes]]:
        def pieces() -> Iterator[object]:
            with open(path, "rb") as f:
                while True:
                    data = f.read(READ_SIZE)
                    if not data:
                        break
                    yield from sp.feed(data)
            yield from sp.flush()

        for piece in pieces():
            if isinstance(piece, bytes):
                yield None, piece
                continue
            f = piece  # a UbxFrame
            timed = f.cls in _UBX_TIMED_CLASSES and len(f.payload) >= 4  # type: ignore
            t = int.from_bytes(f.payload[:4], "little") / 1000.0 if timed else None  # type: ignore
            yield t, f.raw  # type: ignore[attr-defined]
        counters["ubx_frames"] = sp.counters.frames
        counters["ubx_bad_checksum"] = sp.counters.bad_checksum

    yield from _timed_groups(units(), _WEEK_S, counters)


def _tlog_items(path: Path, counters: dict[str, int]) -> Iterator[Item]:
    # the one .tlog reader (protocol.mavlink.tlog), imported here: pymavlink only when needed
    from protocol.mavlink.tlog import read_tlog_batches

    c: Counter[str] = Counter()
    try:
        for batch in read_tlog_batches(path, c):
            _tlog_stats(c, counters)
            for t_s, frame in batch:
                yield t_s, frame, ""
    finally:
        _tlog_stats(c, counters)


def _tlog_stats(c: Counter[str], counters: dict[str, int]) -> None:
    counters["resyncs"] = c["tlog_resyncs"]
    counters["bytes_skipped"] = c["tlog_skipped_bytes"]
    counters["truncated"] = c["tlog_truncated"]


def _rawlog_items(path: Path, counters: dict[str, int]) -> Iterator[Item]:
    reader = rawlog.RawLogReader(path)
    st = reader.stats

    def sync() -> None:
        counters["damaged"], counters["bytes_skipped"] = st.damaged, st.bytes_skipped
        counters["truncated"] = st.truncated

    for chunk in reader:
        sync()
        yield chunk.rx_time_s, chunk.data, chunk.peer
    sync()


def _bytes_items(path: Path) -> Iterator[Item]:
    with open(path, "rb") as f:
        while True:
            data = f.read(READ_SIZE)
            if not data:
                return
            yield None, data, ""


class FileSourceLink(Link):
    """A recorded stream read from a file (see the module docstring for kinds and timing).

    ``kind`` is detected unless given; :attr:`format_stats` holds the reader's counters
    (``rawlog``: damaged, bytes_skipped, truncated; ``tlog``: resyncs, bytes_skipped,
    truncated; ``nmea``: comment_lines, time_jumps), and every damage or resync also counts in
    ``stats.errors``. Writing to a source drops the write (counted). ``items`` reads a
    format this package does not know: a callable ``items(path, counters)`` yielding
    ``(recorded time or None, data, peer)`` items and counting what it could not read into
    ``counters`` (:attr:`format_stats`), given with its ``file_kind`` name.
    """

    kind = "file"

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        timing: str = "fast",
        file_kind: str | None = None,
        name: str | None = None,
        clock: Clock | None = None,
        on_event: EventCallback | None = None,
        items: Callable[[Path, dict[str, int]], Iterator[Item]] | None = None,
    ) -> None:
        self.path = Path(path)
        super().__init__(name or str(self.path), clock, on_event)
        if timing not in ("fast", "recorded"):
            raise LinkError(f"timing must be 'fast' or 'recorded', got {timing!r}", timing)
        if not self.path.is_file():
            raise LinkError(f"source file {self.path} does not exist or is not a file",
                            str(self.path))
        self.timing = timing
        self._peeked: Item | None = None
        self._eof = False
        self._t0_file: float | None = None
        self._t0_clock = 0.0
        self._errors_seen = 0
        if items is not None:
            # a format this package does not know (the ground station's AVAPS D-files):
            # the caller's reader yields the timed items
            if not file_kind:
                raise LinkError("a file source with its own item reader needs a file_kind")
            self.file_kind = file_kind
            self.format_stats: dict[str, int] = {}
            self._items: Iterator[Item] = items(self.path, self.format_stats)
            self._emit(OPENED, f"{self.file_kind} file, {timing} timing")
            return
        self.file_kind = file_kind or detect_file_kind(self.path)
        if self.file_kind not in FILE_KINDS:
            raise LinkError(f"unknown file kind {self.file_kind!r} (known: {FILE_KINDS})")
        if timing == "recorded" and self.file_kind == "bytes":
            raise LinkError(
                f"{self.path}: no recorded timing in this file (not a raw log, .tlog, NMEA "
                "text or UBX): it cannot be played at its own pace", str(self.path),
            )
        self.format_stats = {
            "rawlog": {"damaged": 0, "bytes_skipped": 0, "truncated": 0},
            "tlog": {"resyncs": 0, "bytes_skipped": 0, "truncated": 0},
            "nmea": {"comment_lines": 0, "time_jumps": 0},
            "ubx": {"time_jumps": 0, "ubx_frames": 0, "ubx_bad_checksum": 0},
            "bytes": {},
        }[self.file_kind]
        counters = self.format_stats
        self._items = {
            "rawlog": lambda: _rawlog_items(self.path, counters),
            "tlog": lambda: _tlog_items(self.path, counters),
            "nmea": lambda: _nmea_items(self.path, counters),
            "ubx": lambda: _ubx_items(self.path, counters),
            "bytes": lambda: _bytes_items(self.path),
        }[self.file_kind]()
        self._emit(OPENED, f"{self.file_kind} file, {timing} timing")

    @property
    def eof(self) -> bool:
        return self._eof

    def _peek(self) -> Item | None:
        if self._peeked is None and not self._eof:
            try:
                self._peeked = next(self._items)
            except StopIteration:
                self._finish()
            except OSError as exc:
                self._record_error(f"read {self.path}", exc)
                self._finish()
        return self._peeked

    def _finish(self) -> None:
        self._eof = True
        self._sync_errors()

    def _sync_errors(self) -> None:
        bad = sum(self.format_stats.get(k, 0) for k in ("damaged", "resyncs", "truncated"))
        if bad > self._errors_seen:
            # One log line per batch of new damage; every damaged region counts as an error.
            self._record_error(f"{self.file_kind} {self.path}",
                               ", ".join(f"{k} {v}" for k, v in self.format_stats.items()))
            self.stats.errors += bad - self._errors_seen - 1
            self._errors_seen = bad

    def _take(self) -> Chunk:
        item = self._peeked
        assert item is not None
        self._peeked = None
        t, data, peer = item
        self.stats.bytes_in += len(data)
        self.stats.chunks_in += 1
        return Chunk(data, self.clock.now() if t is None else t, peer)

    def read(self, timeout_s: float = 0.1) -> list[Chunk]:
        if self._closed:
            return []
        out: list[Chunk] = []
        if self.timing == "fast":
            nbytes = 0
            while len(out) < _MAX_BATCH and nbytes < _MAX_BATCH_BYTES and self._peek():
                out.append(self._take())
                nbytes += len(out[-1].data)
            self._sync_errors()
            return out
        waited = False
        while len(out) < _MAX_BATCH:
            item = self._peek()
            if item is None:
                break
            t = item[0]
            if t is None:
                out.append(self._take())
                continue
            now = self.clock.now()
            if self._t0_file is None:
                self._t0_file, self._t0_clock = t, now
            due = self._t0_clock + (t - self._t0_file)
            if now >= due:
                out.append(self._take())
                continue
            if out or waited:
                break
            self.clock.sleep_until(min(due, now + max(0.0, timeout_s)))
            waited = True
        self._sync_errors()
        return out

    def write(self, data: bytes, peer: str | None = None) -> int:
        self._check_open()
        return self._drop(len(data), "a file source is read-only")

    def _close(self) -> None:
        close = getattr(self._items, "close", None)
        if close is not None:
            close()


class FileSinkLink(Link):
    """Write the stream to a file (truncated on open): raw bytes, or by suffix a raw log
    (``.rawlog``) or a ``.tlog`` (see the module docstring). ``read`` returns [] after
    waiting ``timeout_s``: a sink receives nothing."""

    kind = "file"

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        file_format: str | None = None,
        name: str | None = None,
        clock: Clock | None = None,
        on_event: EventCallback | None = None,
    ) -> None:
        self.path = Path(path)
        super().__init__(name or str(self.path), clock, on_event)
        suffix = self.path.suffix.lower()
        fmt = file_format or {rawlog.SUFFIX: "rawlog", ".tlog": "tlog"}.get(suffix, "bytes")
        if fmt not in ("rawlog", "tlog", "bytes"):
            raise LinkError(f"unknown sink format {fmt!r} (rawlog, tlog, bytes)")
        self.file_format = fmt
        self._writer: rawlog.RawLogWriter | None = None
        self._fd: int | None = None
        if fmt == "rawlog":
            self._writer = rawlog.RawLogWriter(self.path, self.clock, truncate=True)
        else:
            try:
                self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            except OSError as exc:
                raise LinkError(f"cannot create {self.path}: {exc.strerror}",
                                str(self.path)) from exc
        self._splitter = None
        if fmt == "tlog":
            # the MAVLink framer's length rule and the .tlog record (pymavlink only when needed)
            from protocol.mavlink.framer import FrameCutter
            from protocol.mavlink.tlog import tlog_records

            self._splitter = FrameCutter()
            self._tlog_records = tlog_records
        self._unix0 = time.time()
        self._clock0 = self.clock.now()
        self._emit(OPENED, f"writing {fmt} to {self.path}")

    def _write_fd(self, data: bytes) -> bool:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self._fd, view)  # type: ignore[arg-type]
            except OSError as exc:
                self._record_error(f"write {self.path}", exc)
                return False
            view = view[n:]
            self.stats.bytes_out += n
        return True

    def write(self, data: bytes, peer: str | None = None) -> int:
        self._check_open()
        data = bytes(data)
        if self._writer is not None:
            ok = self._writer.append(Chunk(data, self.clock.now(), peer or ""))
            if not ok:
                self._record_error(f"write {self.path}", self._writer.stats.last_error)
                return self._drop(len(data), "raw log write failed")
            self.stats.bytes_out += len(data)
        elif self._splitter is not None:
            before = self._splitter.skipped
            frames = self._splitter.feed(data)
            if self._splitter.skipped > before:
                self._drop(self._splitter.skipped - before, "bytes that are not MAVLink frames")
            us = int(round((self._unix0 + self.clock.now() - self._clock0) * 1e6))
            if frames and not self._write_fd(self._tlog_records(us, frames)):
                return self._drop(len(data), "write failed")
        elif not self._write_fd(data):
            return self._drop(len(data), "write failed")
        self.stats.chunks_out += 1
        return len(data)

    def read(self, timeout_s: float = 0.1) -> list[Chunk]:
        if timeout_s > 0 and not self._closed:
            time.sleep(timeout_s)
        return []

    def flush(self, timeout_s: float = 1.0) -> bool:
        if self._writer is not None:
            self._writer.sync()
        elif self._fd is not None:
            try:
                os.fsync(self._fd)
            except OSError as exc:
                self._record_error(f"fsync {self.path}", exc)
                return False
        return True

    def _close(self) -> None:
        if self._splitter is not None and self._splitter.pending:
            self._drop(self._splitter.pending, "incomplete MAVLink frame at close")
        if self._writer is not None:
            self._writer.close()
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                os.fsync(fd)
            except OSError as exc:
                self._record_error(f"fsync {self.path}", exc)
            os.close(fd)
