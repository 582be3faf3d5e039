"""A station run: a link in, a raw log and the products out (the edge around :class:`Station`).

:class:`Session` is what ``chutewind ground`` and ``chutewind replay`` drive. It owns the I/O
the pure station does not do:

- every chunk read from the link is appended to the raw log (:mod:`protocol.rawlog`) *before*
  it is processed, from the first byte, so a crash loses nothing that was received; a live
  link is read on its own thread (:mod:`ground.linkreader`; ``threaded_reader=False`` reads
  it in the loop), so that a burst of processing never leaves the link unread while its
  small buffers overflow (a pty 18 KB, a serial port 4 KB, a UDP socket a few MB);
- accepted fixes go to the fixes CSV as they come (a station observer);
- the live profile and the summary are rewritten every ``live_interval_s`` wall seconds while
  data arrive (by a background thread), and the final ones (smoothed) when the run ends;
- ``run.json`` records what is *not* reproducible by a replay: the source, wall-clock times,
  the live link's counters and events, the raw log writer's counters, latencies.

Stop conditions: the end of a file source; :meth:`Session.request_stop` (the CLI calls it on
Ctrl-C / SIGTERM); with ``exit_on_landing``, when at least one sonde has landed, every released
sonde has, and ``quiet_s`` seconds of the link clock passed since the last landing or release;
after :meth:`Session.end_of_data` (the sender has ended: ``chutewind fly`` closes the station's
stdin when the sonde exits), once everything the link held then was read and processed -
``stopped_by`` is then ``all_landed`` when every released sonde landed, else ``end_of_data``.
An exception escaping the loop still has the products written, ``stopped_by`` then
``error: TYPE``, and is raised again.

Latency: for every chunk that produced a wind estimate, the time from the chunk's receipt
(its ``rx_time_s`` on the link clock) to the end of its processing (``latency_s``, live links
only) and the processing time itself (``processing_s``, wall clock, every source). Two things
would otherwise stall a live loop for hundreds of milliseconds: the post-flight smoothing of
a landed sonde (1-2 s for a 25,000 ft flight at 10 Hz - the CLI gives the station a
background thread for it) and Python's cyclic garbage collector walking the hours of history
the station holds; :class:`GcPacer` moves the objects that survived into the collector's
permanent generation every few seconds (``gc.freeze``), so collections only look at what is
new. (Reference counting still frees everything the station drops; nothing here is cyclic.)
"""

from __future__ import annotations

import contextlib
import gc
import logging
import math
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ground.errors import GroundError
from ground.folders import (
    FIXES_NAME,
    PROFILE_NAME,
    RAWLOG_NAME,
    RUN_NAME,
    SUMMARY_NAME,
    make_folder,
)
from ground.linkreader import LinkReader
from ground.products import (
    FixesCsvWriter,
    build_summary,
    iso_utc,
    profile_files,
    write_json,
    write_profile,
)
from ground.station import Station, Update
from protocol.clock import Clock
from protocol.links.base import Chunk, Link
from protocol.rawlog import RawLogWriter

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ProductPaths:
    """Where a run writes (None: not written). ``flight_dir`` is created if needed."""

    flight_dir: Path | None = None
    rawlog: Path | None = None
    fixes_csv: Path | None = None
    profile_csv: Path | None = None
    summary_json: Path | None = None
    run_json: Path | None = None

    @classmethod
    def resolve(cls, flight_dir: str | os.PathLike | None, *, rawlog: str | None = None,
                fixes_csv: str | None = None, profile_csv: str | None = None,
                summary_json: str | None = None, with_rawlog: bool = True) -> ProductPaths:
        """Explicit paths win; the others default to their standard names in ``flight_dir``
        (raw log only if ``with_rawlog``)."""
        d = Path(flight_dir) if flight_dir is not None else None

        def pick(explicit: str | None, name: str, wanted: bool = True) -> Path | None:
            if explicit is not None:
                return Path(explicit)
            return d / name if d is not None and wanted else None

        return cls(d, pick(rawlog, RAWLOG_NAME, with_rawlog), pick(fixes_csv, FIXES_NAME),
                   pick(profile_csv, PROFILE_NAME), pick(summary_json, SUMMARY_NAME),
                   d / RUN_NAME if d is not None else None)

    def prepare(self) -> None:
        """Create the folders the products go to. GroundError if that fails."""
        for p in (self.flight_dir, *(x.parent for x in (self.rawlog, self.fixes_csv,
                                                        self.profile_csv, self.summary_json)
                                     if x is not None)):
            if p is None or str(p) in ("", "."):
                continue
            make_folder(p)
        for p in (self.rawlog, self.fixes_csv, self.profile_csv, self.summary_json):
            if p is not None and p.is_dir():
                raise GroundError(f"{p} is a folder, not a file", data=str(p))


def percentiles_ms(values: list[float]) -> dict[str, Any]:
    """{n, p50_ms, p99_ms, max_ms} of durations in seconds (nearest-rank percentiles)."""
    if not values:
        return {"n": 0, "p50_ms": None, "p99_ms": None, "max_ms": None}
    v = sorted(values)

    def rank(q: float) -> float:
        return v[min(len(v) - 1, max(0, math.ceil(q * len(v)) - 1))] * 1e3

    return {"n": len(v), "p50_ms": round(rank(0.50), 4), "p99_ms": round(rank(0.99), 4),
            "max_ms": round(v[-1] * 1e3, 4)}


def _lower_priority() -> None:
    """Run the calling thread at a lower scheduling priority (Linux: a thread is a task with
    its own nice value; raising it needs no privilege), so the live loop wins the core."""
    import threading

    # not Linux, or not allowed: the thread runs at normal priority
    with contextlib.suppress(AttributeError, OSError):
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 10)


def background_pool(name: str) -> ThreadPoolExecutor:
    """A one-thread executor for work beside the live loop (smoothing, product rewrites),
    its thread at a lower priority."""
    return ThreadPoolExecutor(1, thread_name_prefix=name, initializer=_lower_priority)


class GcPacer:
    """Freeze the garbage collector's survivors every ``interval_s`` wall seconds (module
    docstring); :meth:`close` unfreezes them. Also shortens the interpreter's thread switch
    interval to ``switch_interval_s`` so that the live loop gets the interpreter back quickly
    from a background smoothing thread."""

    def __init__(self, interval_s: float = 2.0, switch_interval_s: float = 0.001) -> None:
        self.interval_s = float(interval_s)
        self._next = 0.0
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(switch_interval_s)
        self.freezes = 0

    def tick(self, now_s: float | None = None) -> None:
        now = time.perf_counter() if now_s is None else now_s
        if now >= self._next:
            gc.freeze()
            self.freezes += 1
            self._next = now + self.interval_s

    def close(self) -> None:
        gc.unfreeze()
        sys.setswitchinterval(self._switch)


@dataclass
class RunResult:
    """How a run went: why it stopped, what it wrote, counts and latencies."""

    stopped_by: str = ""
    chunks: int = 0
    bytes: int = 0
    wall_s: float = 0.0
    latency_s: list[float] = field(default_factory=list)
    processing_s: list[float] = field(default_factory=list)
    written: list[Path] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)


class Session:
    """Run a :class:`Station` over a :class:`Link` (module docstring).

    ``live`` says whether the link is live (latency is measured against its clock, and
    ``exit_on_landing`` applies); ``units`` is the profile's altitude unit; ``settings``
    extra entries for the summary's ``settings``; ``progress(session)`` is called every
    ``progress_interval_s`` wall seconds (and once at the end) - the CLI prints from it.
    ``summary_hook(doc) -> doc`` completes every summary written (predictions, CARP).
    """

    def __init__(self, station: Station, link: Link, paths: ProductPaths, *, live: bool,
                 source: str = "", source_kind: str = "", units: str = "m",
                 exit_on_landing: bool = False, quiet_s: float = 30.0,
                 live_interval_s: float = 2.0, progress_interval_s: float = 5.0,
                 progress: Callable[[Session], None] | None = None,
                 settings: dict[str, Any] | None = None, link_clock: Clock | None = None,
                 read_timeout_s: float = 0.2,
                 summary_hook: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
                 threaded_reader: bool | None = None) -> None:
        self.station = station
        self.link = link
        self.paths = paths
        self.live = live
        self.source = source
        self.source_kind = source_kind
        self.units = units
        self.exit_on_landing = exit_on_landing
        self.quiet_s = float(quiet_s)
        self.live_interval_s = float(live_interval_s)
        self.progress_interval_s = float(progress_interval_s)
        self.progress = progress
        self.settings = dict(settings or {})
        self.link_clock = link_clock if link_clock is not None else link.clock
        self.read_timeout_s = float(read_timeout_s)
        self.summary_hook = summary_hook
        self.threaded_reader = threaded_reader
        self.result = RunResult()
        self._stop = False
        self._data_end_t: float | None = None
        self._rawlog: RawLogWriter | None = None
        self._fixes: FixesCsvWriter | None = None
        self._dirty = False
        self._last_change_rx: float | None = None
        self._started_unix = time.time()
        self._unsubscribe: Callable[[], None] | None = None
        self._bg_pool: ThreadPoolExecutor | None = None
        self._bg_write: Future | None = None
        #: the live link's reader thread while :meth:`run` runs (None for a file)
        self.reader: LinkReader | None = None

    # --- control ---------------------------------------------------------------------------
    def request_stop(self) -> None:
        """Stop after the chunk being processed (safe to call from a signal handler)."""
        self._stop = True

    def end_of_data(self) -> None:
        """The sender has ended: stop once what the link holds now was read and processed
        (module docstring; safe to call from any thread)."""
        if self._data_end_t is None:
            self._data_end_t = time.monotonic()

    def _data_ended(self, reader: LinkReader | None, read_t: float,
                    chunks: list[Chunk]) -> bool:
        end_t = self._data_end_t
        if end_t is None:
            return False
        if reader is not None:
            return reader.drained_since(end_t)
        return not chunks and read_t >= end_t

    def open_outputs(self) -> None:
        """Create folders, the raw log (before the first byte is read) and the fixes CSV."""
        self.paths.prepare()
        if self.paths.rawlog is not None:
            self._rawlog = RawLogWriter(self.paths.rawlog, self.link_clock)
        if self.paths.fixes_csv is not None:
            self._fixes = FixesCsvWriter(self.paths.fixes_csv)
        self._unsubscribe = self.station.subscribe(self._observe)

    def _observe(self, u: Update) -> None:
        if u.kind == "fix" and self._fixes is not None and u.epoch is not None \
                and u.epoch.has_position:
            self._fixes.write(u.sonde, u.epoch, u.time_utc_s, u.rx_time_s)
        if u.kind in ("estimate", "release", "landing", "smoothed", "fix"):
            self._dirty = True
        if u.kind in ("release", "landing"):
            self._last_change_rx = u.rx_time_s

    # --- the loop --------------------------------------------------------------------------
    def run(self) -> RunResult:
        """Read until a stop condition, then finish and write the products."""
        if self._unsubscribe is None:
            self.open_outputs()
        res = self.result
        pacer = GcPacer() if self.live else None
        wall0 = time.perf_counter()
        next_live = wall0 + self.live_interval_s
        next_progress = wall0 + self.progress_interval_s
        # a live link is read (and logged) by a thread while the station works
        # (ground.linkreader); a file is read here, as fast as the station goes
        threaded = self.live if self.threaded_reader is None else self.threaded_reader
        reader = (LinkReader(self.link, self._log_chunk, read_timeout_s=self.read_timeout_s)
                  .start() if threaded else None)
        self.reader = reader
        try:
            while not self._stop:
                read_t = time.monotonic()
                if reader is not None:
                    chunks = reader.take(self.read_timeout_s)
                else:
                    chunks = self.link.read(self.read_timeout_s)
                    for chunk in chunks:
                        self._log_chunk(chunk)
                # a batch read is processed whole even when a stop is asked meanwhile, so
                # that a replay of the raw log sees what this run saw
                self._process(chunks)
                if not chunks:
                    self.station.poll()
                now = time.perf_counter()
                if pacer is not None:
                    pacer.tick(now)
                if self.live and self._dirty and now >= next_live:
                    self.write_products(final=False)
                    next_live = now + self.live_interval_s
                if self.progress is not None and now >= next_progress:
                    self.progress(self)
                    next_progress = now + self.progress_interval_s
                if self.link.eof if reader is None else (reader.ended and not chunks):
                    res.stopped_by = "end_of_file"
                    break
                if self.exit_on_landing and self._all_landed():
                    res.stopped_by = "all_landed"
                    break
                if self._data_ended(reader, read_t, chunks):
                    res.stopped_by = "all_landed" if self._all_landed(quiet_s=0.0) \
                        else "end_of_data"
                    break
            else:
                res.stopped_by = "interrupted"
        except KeyboardInterrupt:
            res.stopped_by = "interrupted"
        except BaseException as exc:
            # the products are still written (below); run.json names what stopped the run
            res.stopped_by = f"error: {type(exc).__name__}"
            raise
        finally:
            try:
                if reader is not None:
                    # what the reader logged but the station did not take yet: processed,
                    # so that the products are those of the raw log
                    self._process(reader.stop())
            finally:
                res.wall_s = time.perf_counter() - wall0
                if pacer is not None:
                    pacer.close()
            try:
                self.station.finish()
                self.write_products(final=True)
            finally:
                self.close()
        if self.progress is not None:
            self.progress(self)
        return res

    def _log_chunk(self, chunk: Chunk) -> None:
        if self._rawlog is not None:
            self._rawlog.append(chunk)

    def _process(self, chunks: list[Chunk]) -> None:
        res = self.result
        for chunk in chunks:
            res.chunks += 1
            res.bytes += len(chunk.data)
            p0 = time.perf_counter()
            updates = self.station.feed(chunk)
            p1 = time.perf_counter()
            if any(u.kind == "estimate" for u in updates):
                res.processing_s.append(p1 - p0)
                if self.live:
                    res.latency_s.append(self.link_clock.now() - chunk.rx_time_s)

    def _all_landed(self, quiet_s: float | None = None) -> bool:
        sondes = self.station.sondes.values()
        released = [s for s in sondes if s.track.release is not None]
        if not released or any(s.track.landing is None for s in released):
            return False
        last = self._last_change_rx
        quiet = self.quiet_s if quiet_s is None else quiet_s
        return last is None or self.link_clock.now() - last >= quiet

    # --- products --------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """The summary JSON document, completed by ``summary_hook`` (the impact predictor
        adds its predictions there) when one was given."""
        doc = build_summary(self.station, {"units": self.units, **self.settings})
        return self.summary_hook(doc) if self.summary_hook is not None else doc

    def write_products(self, final: bool) -> None:
        """Write the profile(s) and the summary (and ``run.json`` when ``final``).

        While live (not ``final``) the documents are built here, from the station's state,
        and written by a background thread (file replacement and JSON encoding take 10-20 ms
        for ten sondes: not in the loop); a rewrite still in progress makes this one skip.
        Errors of a background write are logged (the raw log is what must not stop)."""
        self._dirty = False
        files = (profile_files(self.station, self.paths.profile_csv)
                 if self.paths.profile_csv is not None else [])
        summary = self.summary()
        if not final and self.live:
            prev = self._bg_write
            if prev is not None and not prev.done():
                self._dirty = True   # try again next time
                return
            if prev is not None and prev.exception() is not None:
                log.warning("live products: %s", prev.exception())
            if self._bg_pool is None:
                self._bg_pool = background_pool("products")
            self._bg_write = self._bg_pool.submit(self._write_documents, files, summary)
            return
        if self._bg_pool is not None:
            self._bg_pool.shutdown(wait=True)
            self._bg_pool = None
        written = self._write_documents(files, summary)
        if final:
            self.result.summary = summary
            if self.paths.fixes_csv is not None:
                written.insert(0, self.paths.fixes_csv)
            if self.paths.rawlog is not None:
                written.insert(0, self.paths.rawlog)
            if self.paths.run_json is not None:
                written.append(self.paths.run_json)
            self.result.written = written
            if self.paths.run_json is not None:
                write_json(self.run_record(), self.paths.run_json)

    def _write_documents(self, files: list, summary: dict[str, Any]) -> list[Path]:
        written: list[Path] = []
        for p, rows in files:
            write_profile(rows, p, self.units)
            written.append(p)
        if self.paths.summary_json is not None:
            write_json(summary, self.paths.summary_json)
            written.append(self.paths.summary_json)
        return written

    def run_record(self) -> dict[str, Any]:
        """``run.json``: what a replay cannot reproduce (module docstring)."""
        res = self.result
        rec: dict[str, Any] = {
            "source": self.source, "source_kind": self.source_kind, "live": self.live,
            "started_utc": iso_utc(self._started_unix), "ended_utc": iso_utc(time.time()),
            "wall_s": round(res.wall_s, 3), "stopped_by": res.stopped_by,
            "chunks": res.chunks, "bytes": res.bytes,
            "link": self.link.stats.as_dict(),
            "link_events": [{"kind": e.kind, "detail": e.detail, "t_s": e.t_s}
                            for e in self.link.events],
            "latency": percentiles_ms(res.latency_s),
            "processing": percentiles_ms(res.processing_s),
            "products": [str(p) for p in res.written],
        }
        if self.reader is not None:
            rec["reader"] = self.reader.stats.as_dict()
        fmt = getattr(self.link, "format_stats", None)
        if fmt is not None:
            rec["source_file"] = dict(fmt)
        if self._rawlog is not None:
            st = self._rawlog.stats
            rec["rawlog"] = {"path": str(self.paths.rawlog), "records": st.records,
                             "bytes": st.bytes, "fsyncs": st.fsyncs, "errors": st.errors,
                             "last_error": st.last_error}
        return rec

    def close(self) -> None:
        if self._bg_pool is not None:
            self._bg_pool.shutdown(wait=True)
            self._bg_pool = None
        if self._unsubscribe is not None:
            self._unsubscribe()
        errors = []
        for closer in (self._fixes, self._rawlog):
            if closer is None:
                continue
            try:
                closer.close()
            except GroundError as exc:
                errors.append(str(exc))
        self._fixes = None
        self._rawlog = None
        try:
            self.link.close()
        except OSError as exc:  # closing a device that vanished
            log.warning("closing %s: %s", self.link.name, exc)
        if errors:
            raise GroundError("; ".join(errors))

