"""Find checksum-verified NMEA 0183 sentences in any byte stream.

:class:`NmeaFramer` takes bytes as they arrive (any chunking: a byte at a time or megabytes)
and returns the complete sentences, ``$`` through ``*HH`` without the line terminator, whose
checksum is right. It never raises on input: everything else is counted by reason and dropped.

A candidate sentence starts at ``$`` and ends at the first CR or LF (NMEA 0183 section 5.3
prescribes CR LF; many logs use a bare LF, so either ends a line). Rejection reasons, checked
in this order:

``truncated``     a new ``$`` before the line ended (a receiver reset, a lost radio packet)
                  or a partial line at the end of the stream (``flush``);
``nul``           a NUL byte inside the line;
``non_ascii``     a byte outside printable ASCII (0x20-0x7E) inside the line;
``overlong``      longer than ``max_line`` characters (``$`` to the checksum, without CR LF);
``no_checksum``   no ``*`` at all (NMEA 0183 makes the checksum optional; gpsd drops such
                  lines too, see ``tests/data/gpsd/hp58534a.log``);
``malformed``     a ``*`` that is not followed by exactly two hex digits at the end of the line,
                  or an empty body;
``bad_checksum``  the XOR of the characters between ``$`` and ``*`` differs from ``HH``.

Bytes outside any candidate line (noise between sentences, binary protocols, comments) other
than CR and LF are counted in ``garbage_bytes``. The internal buffer never holds more than
``max_line`` bytes: a partial line that grows past it is counted ``overlong`` and dropped, and
its continuation counts as garbage until the next ``$`` (resynchronisation).

Line length: NMEA 0183 limits a sentence to 82 characters including ``$`` and CR LF, i.e. 80
from ``$`` to the checksum (:data:`NMEA0183_MAX_LINE`). Real receivers exceed it - a Trimble
RTK GGA has up to 92 characters (``tests/data/gpsd/nmea-rtk.log``), a MediaTek ``$PMTKCHN`` 203
(``mtk-3301.log``), and gpsd accepts both - so the default :data:`DEFAULT_MAX_LINE` is 256.
Pass ``max_line=NMEA0183_MAX_LINE`` to be strict.

The scan is vectorised with numpy over a long chunk (``$`` and terminator positions, per-line
XOR by ``bitwise_xor.reduceat``), so the cost per sentence is a few hundred nanoseconds when
data arrive in blocks; a short one (a datagram, a UART read: up to
:data:`SMALL_SCAN_BYTES`) is scanned line by line in Python, where numpy's fixed cost per
chunk would be ten times the work; a chunk with no ``$`` or line end is only counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: NMEA 0183 v4.10 section 5.3: 82 characters including ``$`` and CR LF.
NMEA0183_MAX_LINE = 80
#: Default limit: covers the longest real sentences of gpsd's captures (203 characters).
DEFAULT_MAX_LINE = 256

REJECT_REASONS: tuple[str, ...] = (
    "truncated", "nul", "non_ascii", "overlong", "no_checksum", "malformed", "bad_checksum",
)

_DOLLAR, _STAR, _CR, _LF = 0x24, 0x2A, 0x0D, 0x0A
_HEX = np.full(256, 0xFF, dtype=np.uint16)
for _i, _c in enumerate(b"0123456789ABCDEF"):
    _HEX[_c] = _i
for _i, _c in enumerate(b"abcdef"):
    _HEX[_c] = 10 + _i
_HEX.setflags(write=False)
del _i, _c
#: The same table as a tuple, for the line-by-line scan.
_HEX_OF: tuple[int, ...] = tuple(int(v) for v in _HEX)
#: Printable ASCII, 0x20-0x7E (what a line may hold).
_PRINTABLE = bytes(range(0x20, 0x7F))
#: Buffers up to this many bytes are scanned line by line in Python, longer ones vectorised:
#: numpy's fixed cost (about 40 array operations a chunk, 80-90 us) is that of the Python
#: scan of about 1.5 KB (measured on a 2-CPU host: a 134-byte GGA + RMC datagram 11 us by
#: line against 86 us vectorised, 2144 bytes 125 against 91 us; ``benchmarks/bench_nmea.py
#: --block 134`` times a whole decode so fed).
SMALL_SCAN_BYTES = 1024


@dataclass(slots=True)
class FramerCounters:
    """What the framer saw: bytes in, sentences out, rejects by reason, garbage bytes."""

    bytes_in: int = 0
    sentences: int = 0
    garbage_bytes: int = 0
    rejects: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECT_REASONS, 0))

    @property
    def rejected(self) -> int:
        """Total rejected candidate lines (all reasons)."""
        return sum(self.rejects.values())


class NmeaFramer:
    """Byte stream -> checksum-verified NMEA sentences (``$...*HH``, no CR LF).

    ``max_line``: the longest accepted sentence in characters, ``$`` through the checksum
    (>= 6). See the module docstring for the rules.
    """

    def __init__(self, max_line: int = DEFAULT_MAX_LINE) -> None:
        if max_line < 6:
            raise ValueError(f"max_line must be at least 6 characters, got {max_line!r}")
        self.max_line = int(max_line)
        self.counters = FramerCounters()
        self._buf = b""

    @property
    def buffered(self) -> int:
        """Bytes held for an incomplete line (at most ``max_line``)."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[str]:
        """Add received bytes; return the sentences completed by them, in stream order."""
        if not data:
            return []
        data = bytes(data)
        c = self.counters
        c.bytes_in += len(data)
        if data.find(b"$") < 0 and data.find(b"\n") < 0 and data.find(b"\r") < 0:
            if self._buf:  # more of a pending line
                self._buf += data
                if len(self._buf) > self.max_line:
                    c.rejects["overlong"] += 1
                    self._buf = b""
            else:
                c.garbage_bytes += len(data)
            return []
        return self._scan(self._buf + data, final=False)

    def flush(self) -> list[str]:
        """End of stream: a pending line is accepted if it is a whole valid sentence (a file
        whose last line lacks CR LF), else counted ``truncated``."""
        if not self._buf:
            return []
        before = dict(self.counters.rejects)
        lines = self._scan(self._buf, final=True)
        if not lines:  # the stream ended inside the line: one truncated line, whatever broke
            self.counters.rejects.update(before)
            self.counters.rejects["truncated"] += 1
        return lines

    def _scan(self, buf: bytes, final: bool) -> list[str]:
        """The complete sentences of ``buf`` (the pending line first, then what came);
        ``final``: the stream ends with it. Short buffers - a datagram, a UART read - are
        scanned line by line in Python (:meth:`_scan_lines`), longer ones vectorised
        (:meth:`_scan_blocks`): the same rules, lines and counters
        (tests/protocol/test_nmea_framer.py)."""
        if len(buf) <= SMALL_SCAN_BYTES:
            return self._scan_lines(buf, final)
        return self._scan_blocks(buf, final)

    def _scan_lines(self, buf: bytes, final: bool) -> list[str]:
        c = self.counters
        rejects = c.rejects
        n = len(buf)
        starts = []
        i = buf.find(b"$")
        while i >= 0:
            starts.append(i)
            i = buf.find(b"$", i + 1)
        if not starts:
            self._buf = b""
            c.garbage_bytes += n - buf.count(b"\r") - buf.count(b"\n")
            return []
        ends = []
        for a in starts:
            cr, lf = buf.find(b"\r", a), buf.find(b"\n", a)
            ends.append(n if cr < 0 and lf < 0 else (lf if cr < 0 else cr if lf < 0
                                                     else min(cr, lf)))
        pending = ends[-1] == n
        if pending and not final:
            consumed_end = starts[-1]
            cand = len(starts) - 1
        else:
            consumed_end = n
            cand = len(starts)
        head = buf[:consumed_end]
        garbage = consumed_end - head.count(b"\r") - head.count(b"\n")
        lines = []
        for k in range(cand):
            a, e = starts[k], ends[k]
            nxt = starts[k + 1] if k + 1 < len(starts) else n
            garbage -= min(e, nxt) - a
            if e > nxt:
                rejects["truncated"] += 1
                continue
            line = buf[a:e]
            reason = ""
            if b"\0" in line:
                reason = "nul"
            elif line.translate(None, _PRINTABLE):
                reason = "non_ascii"
            elif e - a > self.max_line:
                reason = "overlong"
            else:
                stars = line.count(b"*")
                if stars == 0:
                    reason = "no_checksum"
                elif stars > 1 or e - a < 5 or line[-3] != _STAR \
                        or _HEX_OF[line[-2]] > 15 or _HEX_OF[line[-1]] > 15:
                    reason = "malformed"
                else:
                    x = 0
                    for b in line[1:-3]:
                        x ^= b
                    if x != _HEX_OF[line[-2]] * 16 + _HEX_OF[line[-1]]:
                        reason = "bad_checksum"
            if reason:
                rejects[reason] += 1
            else:
                lines.append(line.decode("latin-1"))
        c.garbage_bytes += garbage
        self._set_tail(buf, pending, final, consumed_end)
        c.sentences += len(lines)
        return lines

    def _scan_blocks(self, buf: bytes, final: bool) -> list[str]:
        c = self.counters
        rejects = c.rejects
        arr = np.frombuffer(buf, dtype=np.uint8)
        n = arr.size
        dol = np.flatnonzero(arr == _DOLLAR)
        if dol.size == 0:
            self._buf = b""
            c.garbage_bytes += n - buf.count(b"\r") - buf.count(b"\n")
            return []
        terms = np.flatnonzero((arr == _LF) | (arr == _CR))
        k = np.searchsorted(terms, dol)
        ends = np.empty(dol.size, dtype=np.int64)
        has = k < terms.size
        ends[has] = terms[k[has]]
        ends[~has] = n  # no terminator after this '$'
        nxt = np.empty(dol.size, dtype=np.int64)
        nxt[:-1] = dol[1:]
        nxt[-1] = n

        # The last '$' without a terminator is pending (kept for the next chunk) unless the
        # stream ends here, where it is judged as a whole line.
        pending = bool(ends[-1] == n)
        if pending and not final:
            consumed_end = int(dol[-1])
            cand = dol.size - 1
        else:
            consumed_end = n
            cand = dol.size
        starts = dol[:cand]
        ends = ends[:cand]
        nxt = nxt[:cand]

        truncated = ends > nxt
        if final and pending:
            ends[-1] = n  # the end of the stream ends the line
            truncated[-1] = False
        spans = np.minimum(ends, nxt) - starts
        crlf = int(np.searchsorted(terms, consumed_end))
        c.garbage_bytes += consumed_end - crlf - int(spans.sum())

        lengths = ends - starts
        ok = ~truncated
        rejects["truncated"] += int(truncated.sum())

        # Bytes outside printable ASCII (CR/LF never fall inside a line by construction).
        bad = np.flatnonzero((arr < 0x20) | (arr > 0x7E))
        if bad.size > terms.size:  # some besides CR/LF
            bad = bad[(arr[bad] != _CR) & (arr[bad] != _LF)]
            nul = bad[arr[bad] == 0]
            for positions, reason in ((nul, "nul"), (bad, "non_ascii")):
                if positions.size:
                    cnt = (np.searchsorted(positions, ends)
                           - np.searchsorted(positions, starts))
                    hit = ok & (cnt > 0)
                    rejects[reason] += int(hit.sum())
                    ok &= ~hit

        long_ = ok & (lengths > self.max_line)
        rejects["overlong"] += int(long_.sum())
        ok &= ~long_

        stars = np.flatnonzero(arr == _STAR)
        nstar = np.searchsorted(stars, ends) - np.searchsorted(stars, starts)
        nock = ok & (nstar == 0)
        rejects["no_checksum"] += int(nock.sum())
        ok &= ~nock

        # Well formed: exactly one '*', at ends-3, two hex digits after, a non-empty body.
        e3 = np.maximum(ends - 3, 0)
        form = (nstar == 1) & (lengths >= 5) & (arr[e3] == _STAR)
        e2 = np.minimum(ends - 2, n - 1)
        e1 = np.minimum(ends - 1, n - 1)
        given = _HEX[arr[e2]] * 16 + _HEX[arr[e1]]
        form &= given < 256
        bad_form = ok & ~form
        rejects["malformed"] += int(bad_form.sum())
        ok &= form

        idx = np.flatnonzero(ok)
        if idx.size == 0:
            self._set_tail(buf, pending, final, consumed_end)
            return []
        body_lo = starts[idx] + 1
        body_hi = ends[idx] - 3
        seg = np.empty(2 * idx.size, dtype=np.int64)
        seg[0::2] = body_lo
        seg[1::2] = body_hi  # increasing, all < n: reduceat XORs arr[lo:hi] at even slots
        xors = np.bitwise_xor.reduceat(arr, seg)[0::2]
        good = xors == given[idx]
        rejects["bad_checksum"] += int(idx.size - good.sum())
        gidx = idx[good]

        self._set_tail(buf, pending, final, consumed_end)
        if gidx.size == 0:
            return []
        text = buf.decode("latin-1")
        lines = [text[a:b] for a, b in zip(starts[gidx].tolist(), ends[gidx].tolist(),
                                            strict=True)]
        c.sentences += len(lines)
        return lines

    def _set_tail(self, buf: bytes, pending: bool, final: bool, consumed_end: int) -> None:
        if pending and not final:
            tail = buf[consumed_end:]
            if len(tail) > self.max_line:
                self.counters.rejects["overlong"] += 1
                tail = b""
            self._buf = tail
        else:
            self._buf = b""
