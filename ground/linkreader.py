"""A live link read on its own thread, so that the station's processing never stalls reading.

Why: the operating system buffers a link for a short while only - a pty about 18 KB, a USB
serial adapter a few KB, a UDP socket some 10,000 datagrams (protocol.links.udp) - and the station's processing is
bursty (right after a release every second of data brings an impact prediction from the
whole height: 60-270 ms per 4 KB read at ``chutewind fly --link pty --speed max``). Read
inline, a burst longer than the buffer lasts makes the sender drop data (the sonde's queue
fills) - measured: 1 run in 3 of ``fly --link pty --speed max`` lost 20-70 s of a 500 s
flight. :class:`LinkReader` keeps reading while the station works: every chunk is appended
to the raw log (the caller's ``on_chunk``) the moment it is read, then queued for the
station; the station takes everything queued at once (:meth:`take`).

The queue is bounded (``max_bytes`` and ``max_chunks``): when the station falls that far
behind the reader waits for room, and the link's own buffer and its sender's counters take
over, as without a reader - memory cannot grow without bound under a flood. The times it
waited, and the largest backlog, are counted (:class:`ReaderStats`).

Replay equivalence: nothing is dropped between the raw log and the station, in order.
:meth:`stop` ends the thread and hands back what it read but the station did not take yet,
so a stopping run processes every chunk its raw log holds.

The end of a sender: once the sender is known to have ended (``chutewind fly`` sees the
sonde exit), :meth:`drained_since` tells the station when everything it sent was read and
taken: a read that found the link empty *began* after the sender ended, and the queue is
empty. (An empty read that began before could have ended just before the last bytes came.)
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from protocol.links.base import Chunk, Link

#: Seconds the reader pauses after a read while the station is behind (at least
#: BEHIND_CHUNKS read and not taken yet), so that the next read takes what arrived meanwhile
#: in one go instead of waking (and taking the interpreter lock from the station) for each
#: of the thousands of datagrams a second of ``fly --speed max`` at 10 Hz. The kernel
#: buffers far more than this (a pty 18 KB: 0.2 s at fly's fastest). A station keeping up
#: never waits for it, not even in the bursts of many sondes reporting the same epoch:
#: paused after every read, benchmarks/bench_ground.py (10 sondes at 10 Hz) gave p50 2.1 ms;
#: with this threshold 1.1 ms, as read in the station's loop (same run).
BATCH_S = 0.002
BEHIND_CHUNKS = 64
#: Longest single read of the link (s): how soon the thread notices a stop, and how soon
#: after a sender ended a read begins that finds the link empty (:meth:`drained_since`).
READ_SLICE_S = 0.05
#: Default bound of what was read but not processed yet.
MAX_QUEUED_BYTES = 16 * 1024 * 1024
MAX_QUEUED_CHUNKS = 100_000


@dataclass
class ReaderStats:
    """Counters of a :class:`LinkReader` (for ``run.json``)."""

    chunks: int = 0
    bytes: int = 0
    max_queued_bytes: int = 0
    max_queued_chunks: int = 0
    waits_full: int = 0

    def as_dict(self) -> dict[str, int]:
        return {"chunks": self.chunks, "bytes": self.bytes,
                "max_queued_bytes": self.max_queued_bytes,
                "max_queued_chunks": self.max_queued_chunks, "waits_full": self.waits_full}


class LinkReader:
    """Read ``link`` on a daemon thread (module docstring).

    ``on_chunk(chunk)`` runs on the reader thread for every chunk, before it is queued (the
    raw log append). After a read that found the station behind the thread pauses
    ``batch_s`` (:data:`BATCH_S`). ``read_timeout_s`` bounds how long :meth:`stop` waits
    for the thread. An exception on the reader thread ends it and is raised again by
    :meth:`take`.
    """

    def __init__(self, link: Link, on_chunk: Callable[[Chunk], object] | None = None, *,
                 read_timeout_s: float = 0.2, max_bytes: int = MAX_QUEUED_BYTES,
                 max_chunks: int = MAX_QUEUED_CHUNKS, batch_s: float = BATCH_S) -> None:
        if max_bytes <= 0 or max_chunks <= 0:
            raise ValueError(f"queue bounds must be positive, got {max_bytes} B, "
                             f"{max_chunks} chunks")
        self.link = link
        self.on_chunk = on_chunk
        self.read_timeout_s = float(read_timeout_s)
        self.max_bytes = int(max_bytes)
        self.max_chunks = int(max_chunks)
        self.batch_s = max(0.0, float(batch_s))
        self.stats = ReaderStats()
        self._queue: deque[Chunk] = deque()
        self._queued_bytes = 0
        self._cond = threading.Condition()
        self._stopping = False
        self._ended = False
        self._error: BaseException | None = None
        #: monotonic time at which the latest read that returned nothing began
        self._empty_read_t = -float("inf")
        self._thread = threading.Thread(target=self._run, name=f"read {link.name}",
                                        daemon=True)

    def start(self) -> LinkReader:
        self._thread.start()
        return self

    @property
    def ended(self) -> bool:
        """The thread has ended (stopped, the link at its end, or an error)."""
        return self._ended

    # --- the reader thread ---------------------------------------------------------------
    def _run(self) -> None:
        try:
            while not self._stopping and not self.link.eof:
                t_read = time.monotonic()
                chunks = self.link.read(min(self.read_timeout_s, READ_SLICE_S))
                if not chunks:
                    with self._cond:
                        self._empty_read_t = t_read
                        self._cond.notify_all()
                behind = False
                for chunk in chunks:
                    if self.on_chunk is not None:
                        self.on_chunk(chunk)
                    behind |= self._put(chunk)
                if behind and self.batch_s:
                    time.sleep(self.batch_s)
        except BaseException as exc:  # handed to the station's thread by take()
            self._error = exc
        finally:
            with self._cond:
                self._ended = True
                self._cond.notify_all()

    def _put(self, chunk: Chunk) -> bool:
        """Queue ``chunk``; whether the station is behind (BEHIND_CHUNKS not taken yet)."""
        n = len(chunk.data)
        st = self.stats
        with self._cond:
            behind = len(self._queue) >= BEHIND_CHUNKS
            if self._full():
                st.waits_full += 1
                # every chunk read is in the raw log: it must reach the station too, so the
                # reader waits for room even while stopping (stop() takes the rest)
                while self._full() and not self._stopping:
                    self._cond.wait(0.1)
            self._queue.append(chunk)
            self._queued_bytes += n
            st.chunks += 1
            st.bytes += n
            st.max_queued_bytes = max(st.max_queued_bytes, self._queued_bytes)
            st.max_queued_chunks = max(st.max_queued_chunks, len(self._queue))
            self._cond.notify_all()
        return behind

    def _full(self) -> bool:
        return self._queued_bytes >= self.max_bytes or len(self._queue) >= self.max_chunks

    # --- the station's thread ------------------------------------------------------------
    def take(self, timeout_s: float) -> list[Chunk]:
        """Everything queued, waiting up to ``timeout_s`` for something ([] on timeout or
        once the thread ended with nothing queued)."""
        with self._cond:
            if not self._queue and not self._ended:
                self._cond.wait(max(0.0, timeout_s))
            out = self._drain()
        if not out and self._error is not None:
            err, self._error = self._error, None
            raise err
        return out

    def drained_since(self, t_mono_s: float) -> bool:
        """Whether everything the link held at ``t_mono_s`` (``time.monotonic()``) was read
        and taken: a read that began then or later found it empty (or the thread ended) and
        nothing is queued (module docstring)."""
        with self._cond:
            return not self._queue and (self._empty_read_t >= t_mono_s or self._ended)

    def _drain(self) -> list[Chunk]:
        out = list(self._queue)
        self._queue.clear()
        self._queued_bytes = 0
        self._cond.notify_all()
        return out

    def stop(self) -> list[Chunk]:
        """End the thread (within about ``read_timeout_s``) and return what it read that
        was not taken yet, in order."""
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        if self._thread.is_alive():
            self._thread.join(self.read_timeout_s + 5.0)
        with self._cond:
            return self._drain()


__all__ = ["LinkReader", "ReaderStats", "BATCH_S", "BEHIND_CHUNKS", "MAX_QUEUED_BYTES",
           "MAX_QUEUED_CHUNKS"]
