"""Ingest: link chunks -> one decoder per stream -> telemetry items keyed by sonde.

A *stream* is what one peer of a link sends (:attr:`protocol.links.base.Chunk.peer`: a UDP or
TCP sender ``host:port``, a serial or pty device, ``""`` for a file). Each stream gets its own
:class:`StreamDecoder`, which decides from the stream's first bytes what it carries:

- ``nmea``, ``ubx``, ``mavlink`` or ``tlog`` (:func:`protocol.autodetect.detect_stream_kind`:
  the first checksum-verified NMEA sentence or UBX frame, or CRC-verified MAVLink frame),
  decoded by :class:`protocol.autodetect.TelemetryDecoder` (NMEA and UBX, which a GNSS
  receiver mixes on one port, by one decoder);
- ``avaps``: AVAPS dropsonde D-file lines (:func:`ground.sources.avaps.looks_like_dfile`),
  decoded line by line by :class:`ground.sources.avaps.AvapsDecoder`;
- ``net``: the station network's fix messages, one per chunk (an ``mqtt://`` source),
  decoded by :class:`ground.net.ingest.NetStreamDecoder`.

The decision is made once per stream. Every decoded object becomes an :class:`Item` with a
*sonde key* (docs/design.md: several sondes at once):

- MAVLink: the system id as decimal text (``"1"``), whichever stream it came over;
- AVAPS: the sonde serial number on each data line (a D-file can hold lines of another sonde
  heard on the same channel: that is a second sonde);
- NMEA and UBX: one sonde per stream, named by the peer (``"127.0.0.1:40001"``,
  ``"/dev/pts/3"``), or for a stream without a peer name (a file) ``"nmea"`` - ``"ubx"``
  when its first telemetry is UBX.

Nothing here raises on input: bytes a decoder cannot use are counted by the decoder, and a
link with more than ``max_streams`` peers has the extra peers' bytes dropped and counted
(``streams_refused``), so a flood of spoofed UDP senders cannot exhaust memory; to make room
for a new peer, a stream that never proved to carry telemetry is forgotten first
(``streams_evicted``), so such a flood cannot lock a later sonde out either.
"""

from __future__ import annotations

import dataclasses
import logging
from collections import Counter
from dataclasses import dataclass
from typing import Any

from ground.net.ingest import KIND_NET, NetStreamDecoder, looks_like_message
from ground.sources.avaps import DAMAGED_LINE_REASONS, AvapsDecoder, looks_like_dfile
from protocol.autodetect import (
    GNSS_KINDS,
    KIND_MAVLINK,
    KIND_NMEA,
    KIND_TLOG,
    KIND_UBX,
    TelemetryDecoder,
    detect_stream_kind,
)
from protocol.clock import Clock
from protocol.epoch import Epoch
from protocol.links.base import Chunk
from protocol.mavlink.framer import MAX_FRAME_LEN
from protocol.mavlink.wind import WindReport
from protocol.telemetry import SondeEvent, SondeStatus

log = logging.getLogger(__name__)

KIND_AVAPS = "avaps"
#: Stream kinds a :class:`StreamDecoder` can settle on.
STREAM_KINDS = (KIND_NMEA, KIND_UBX, KIND_MAVLINK, KIND_TLOG, KIND_AVAPS, KIND_NET)
#: Sonde key of an NMEA stream whose peer has no name (a file source).
UNNAMED_NMEA_SONDE = "nmea"
#: Sonde key of such a stream whose first telemetry is UBX (a u-blox receiver's file).
UNNAMED_UBX_SONDE = "ubx"
#: Longest AVAPS line kept while waiting for its end (a D-file line is about 170 characters).
AVAPS_MAX_LINE = 1024

Telemetry = Epoch | SondeStatus | SondeEvent | WindReport


@dataclass(frozen=True, slots=True)
class Item:
    """One decoded object with the sonde it belongs to and where it came from.

    ``obj`` is an :class:`~protocol.epoch.Epoch`, :class:`~protocol.telemetry.SondeStatus`,
    :class:`~protocol.telemetry.SondeEvent` or :class:`~protocol.mavlink.wind.WindReport`;
    ``sonde`` its sonde key (module docstring), ``peer`` the stream, ``kind`` the stream kind,
    ``rx_time_s`` the receive time of the chunk that completed it (link clock, s).
    """

    sonde: str
    obj: Telemetry
    peer: str
    kind: str
    rx_time_s: float


class AvapsStreamDecoder:
    """AVAPS D-file text in any chunking -> :class:`Epoch` objects (``feed``/``flush``).

    Lines are cut at LF (CR stripped) and decoded as latin-1, so a corrupted byte spoils only
    its line (counted by :class:`AvapsDecoder`). A ``LAU`` header line (the launch time the
    AVAPS operator software recorded) is turned into a :class:`SondeEvent` of kind
    ``"release"`` for the file's sonde: the sonde's *report*, which the tracker compares with
    the release it detects in the data. Epochs get the chunk's receive time.
    """

    def __init__(self) -> None:
        self.decoder = AvapsDecoder()
        self._buf = bytearray()
        self.overlong = 0

    @property
    def counters(self) -> Counter:
        return self.decoder.counters

    def feed(self, data: bytes, rx_time_s: float | None = None) -> list[Telemetry]:
        self._buf += data
        out: list[Telemetry] = []
        end = self._buf.rfind(b"\n")
        if end < 0:
            if len(self._buf) > AVAPS_MAX_LINE:
                self.overlong += 1
                self.decoder.counters["overlong"] += 1
                self._buf.clear()
            return out
        lines = bytes(self._buf[:end]).split(b"\n")
        del self._buf[:end + 1]
        for raw in lines:
            self._line(raw, rx_time_s, out)
        return out

    def flush(self) -> list[Telemetry]:
        out: list[Telemetry] = []
        if self._buf:
            raw, self._buf = bytes(self._buf), bytearray()
            self._line(raw, None, out)
        return out

    def _line(self, raw: bytes, rx_time_s: float | None, out: list[Telemetry]) -> None:
        dec = self.decoder
        launch = dec.launch_time_utc_s
        ep = dec.feed_line(raw.decode("latin-1").rstrip("\r"))
        if ep is not None:
            out.append(dataclasses.replace(ep, rx_time_s=rx_time_s))
        elif dec.launch_time_utc_s is not None and dec.launch_time_utc_s != launch:
            out.append(SondeEvent(source=dec.sonde_id or "", kind="release",
                                  text="AVAPS LAU header (launch time recorded by AVAPS)",
                                  time_utc_s=dec.launch_time_utc_s, rx_time_s=rx_time_s))

    def rejected_frames(self) -> int:
        """Lines that could not be used (malformed), not counting headers and blank lines."""
        c = self.decoder.counters
        return sum(c.get(k, 0) for k in DAMAGED_LINE_REASONS)


def detect_kind(prefix: bytes, final: bool = False) -> str | None:
    """The stream kind the first bytes prove (one of :data:`STREAM_KINDS`), or None yet.

    AVAPS text is tested first: it contains no ``$`` sentence and no MAVLink frame, so the
    protocol detector would never decide on it.
    """
    if looks_like_dfile(prefix):
        return KIND_AVAPS
    if looks_like_message(prefix):
        return KIND_NET
    return detect_stream_kind(prefix, final=final)


class StreamDecoder:
    """The decoder of one stream: kind detection, then NMEA / MAVLink / tlog / AVAPS decoding.

    ``nmea_source`` names the NMEA or UBX sonde of this stream; None for a stream without a
    name (a file), which is named by its kind once that is known (:data:`UNNAMED_NMEA_SONDE`,
    :data:`UNNAMED_UBX_SONDE`). Until the kind is known at most
    ``probe_limit`` bytes are held; older bytes are dropped and counted ``undetected_bytes``.
    Never raises on input.
    """

    def __init__(self, peer: str, nmea_source: str | None, clock: Clock | None = None, *,
                 probe_limit: int = 8192, kind: str | None = None,
                 signing_key: bytes | None = None) -> None:
        self.peer = peer
        self.nmea_source = nmea_source or ""
        self._unnamed = nmea_source is None
        self._clock = clock
        self.signing_key = signing_key
        self.probe_limit = max(int(probe_limit), 2 * MAX_FRAME_LEN)
        self._probe = bytearray()
        self.undetected_bytes = 0
        self.kind: str | None = None
        self.inner: TelemetryDecoder | AvapsStreamDecoder | NetStreamDecoder | None = None
        if kind is not None:
            self._start(kind)

    def _start(self, kind: str) -> None:
        self.kind = kind
        if self._unnamed:
            self.nmea_source = UNNAMED_UBX_SONDE if kind == KIND_UBX else UNNAMED_NMEA_SONDE
        if kind == KIND_AVAPS:
            self.inner = AvapsStreamDecoder()
        elif kind == KIND_NET:
            self.inner = NetStreamDecoder(self.peer)
        else:
            # utc_now=None: signature timestamps are not compared with the wall clock, so a
            # replay decodes exactly as the live run did; with a signing key, unsigned,
            # wrongly signed and replayed frames are still rejected (the replay rule is per
            # stream: a timestamp must be newer than the last one accepted)
            opts: dict[str, Any] = {"utc_now": None}
            if self.signing_key is not None:
                opts["signing_key"] = self.signing_key
            self.inner = TelemetryDecoder(self.nmea_source, self._clock, kind=kind,
                                          mavlink_options=opts)

    def feed(self, data: bytes, rx_time_s: float) -> list[Telemetry]:
        if self.inner is not None:
            return self.inner.feed(data, rx_time_s)
        self._probe += data
        kind = detect_kind(bytes(self._probe))
        if kind is None:
            if len(self._probe) > self.probe_limit:
                drop = len(self._probe) - MAX_FRAME_LEN
                del self._probe[:drop]
                self.undetected_bytes += drop
            return []
        self._start(kind)
        held, self._probe = bytes(self._probe), bytearray()
        return self.inner.feed(held, rx_time_s)  # type: ignore[union-attr]

    def flush(self) -> list[Telemetry]:
        """End of the stream: decide on what is held, decode it and flush the decoder."""
        if self.inner is None:
            kind = detect_kind(bytes(self._probe), final=True) if self._probe else None
            if kind is None:
                self.undetected_bytes += len(self._probe)
                self._probe.clear()
                return []
            self._start(kind)
            held, self._probe = bytes(self._probe), bytearray()
            return self.inner.feed(held, None) + self.inner.flush()  # type: ignore[union-attr]
        return self.inner.flush()

    # -- counters -------------------------------------------------------------------------
    def rejected_frames(self) -> int:
        """Sentences, frames or lines of this stream the decoder rejected as damaged."""
        inner = self.inner
        if inner is None:
            return 0
        if isinstance(inner, AvapsStreamDecoder | NetStreamDecoder):
            return inner.rejected_frames()
        c = inner.counters
        if self.kind in GNSS_KINDS:
            n = c.nmea
            return int(n.framer.rejected + n.parse_errors + n.overfull_sentences
                       + c.splitter.rejected + c.ubx.short_payloads)
        return int(sum(c.get(k, 0) for k in ("bad_crc", "bad_signature", "replayed",
                                             "stale_timestamp", "unsigned_rejected",
                                             "decode_errors", "tlog_truncated")))

    def signing_rejects(self) -> dict[str, int]:
        """MAVLink frames refused by signing, by reason (part of :meth:`rejected_frames`)."""
        inner = self.inner
        if inner is None or self.kind in GNSS_KINDS \
                or isinstance(inner, AvapsStreamDecoder | NetStreamDecoder):
            return {}
        c = inner.counters
        return {k: int(c.get(k, 0)) for k in ("bad_signature", "replayed", "stale_timestamp",
                                               "unsigned_rejected")}

    def counters(self) -> dict[str, Any]:
        """The decoder's counters as plain JSON-ready data (sorted keys)."""
        out: dict[str, Any] = {"kind": self.kind, "undetected_bytes": self.undetected_bytes}
        inner = self.inner
        if inner is None:
            return out
        if isinstance(inner, AvapsStreamDecoder | NetStreamDecoder):
            out.update(sorted(inner.counters.items()))
        elif self.kind in GNSS_KINDS:
            g = inner.counters
            c = g.nmea
            f = c.framer
            u, sp = g.ubx, g.splitter
            out.update({
                "bytes": f.bytes_in, "sentences_framed": f.sentences,
                "garbage_bytes": f.garbage_bytes, "rejected": f.rejected,
                "rejects": dict(sorted(f.rejects.items())), "sentences_ok": c.sentences_ok,
                "unknown_types": c.unknown_types, "parse_errors": c.parse_errors,
                "field_errors": c.field_errors, "duplicates": c.duplicates,
                "late_sentences": c.late_sentences, "epochs": c.epochs,
                "epochs_3d": c.epochs_3d, "epochs_2d": c.epochs_2d,
                "epochs_no_fix": c.epochs_no_fix, "statuses": c.statuses, "events": c.events,
                "overfull_sentences": c.overfull_sentences, "proprietary": c.proprietary,
                "ubx": {"frames": sp.frames, "frame_bytes": sp.frame_bytes,
                        "bad_checksum": sp.bad_checksum, "overlong": sp.overlong,
                        "truncated": sp.truncated, "nav_messages": u.nav_messages,
                        "other_messages": u.other_messages,
                        "short_payloads": u.short_payloads, "field_errors": u.field_errors,
                        "duplicates": u.duplicates, "late": u.late, "epochs": u.epochs,
                        "epochs_3d": u.epochs_3d, "epochs_2d": u.epochs_2d,
                        "epochs_no_fix": u.epochs_no_fix,
                        "by_message": dict(sorted(u.by_identity.items()))},
                "nmea_superseded": g.nmea_superseded,
            })
        else:
            mav = inner.decoder
            out.update(sorted(inner.counters.items()))
            out["per_system"] = {
                str(k): {"frames": s.frames, "lost": s.lost, "duplicates": s.duplicates,
                         "out_of_order": s.out_of_order}
                for k, s in sorted(mav.per_system.items())}  # type: ignore[union-attr]
        out["rejected_frames"] = self.rejected_frames()
        return out


@dataclass(slots=True)
class PeerStats:
    """What one peer sent: chunks and bytes, first and last receive time (link clock, s)."""

    chunks: int = 0
    bytes: int = 0
    first_rx_s: float | None = None
    last_rx_s: float | None = None


class Ingest:
    """Chunks in, :class:`Item` s out: per-peer decoders, sonde keys, peer counters.

    ``clock`` is handed to the decoders (they stamp with the chunk's ``rx_time_s`` anyway).
    ``kind`` forces every stream's kind instead of detecting it. ``signing_key`` (32 bytes):
    MAVLink streams accept only frames signed with it (MAVLink 2 signing: unsigned, forged
    and replayed frames are dropped and counted by the decoder).
    """

    def __init__(self, clock: Clock | None = None, *, max_streams: int = 64,
                 kind: str | None = None, signing_key: bytes | None = None) -> None:
        self._clock = clock
        self.max_streams = max(1, int(max_streams))
        self._kind = kind
        self.signing_key = signing_key
        self.streams: dict[str, StreamDecoder] = {}
        self.peers: dict[str, PeerStats] = {}
        #: sonde keys heard on each stream, in order of first appearance
        self.stream_sondes: dict[str, dict[str, None]] = {}
        self.counters: Counter[str] = Counter()

    def _stream(self, peer: str) -> StreamDecoder | None:
        dec = self.streams.get(peer)
        if dec is None:
            if len(self.streams) >= self.max_streams and not self._evict_undetected():
                return None
            dec = self.streams[peer] = StreamDecoder(peer, peer or None, self._clock,
                                                     kind=self._kind,
                                                     signing_key=self.signing_key)
            self.stream_sondes[peer] = {}
            log.info("new stream %r", peer)
        return dec

    def _evict_undetected(self) -> bool:
        """Make room for a new stream by forgetting the least recently heard one that never
        proved to carry telemetry (garbage, or a sender that never got a frame through):
        otherwise a flood of garbage from many spoofed addresses would lock every later
        sonde out. Streams that carry telemetry are never evicted. True if one was."""
        idle = [p for p, d in self.streams.items() if d.kind is None]
        if not idle:
            return False
        peers = self.peers
        victim = min(idle, key=lambda p: (peers[p].last_rx_s if p in peers
                                          and peers[p].last_rx_s is not None else -1e300))
        dec = self.streams.pop(victim)
        self.stream_sondes.pop(victim, None)
        peers.pop(victim, None)
        c = self.counters
        c["streams_evicted"] += 1
        c["bytes_evicted_undetected"] += dec.undetected_bytes + len(dec._probe)
        return True

    def feed(self, chunk: Chunk) -> list[Item]:
        """Decode one chunk; returns the items it completed, in stream order."""
        c = self.counters
        c["chunks"] += 1
        c["bytes"] += len(chunk.data)
        dec = self._stream(chunk.peer)
        if dec is None:
            c["streams_refused"] += 1
            c["bytes_refused"] += len(chunk.data)
            return []
        st = self.peers.get(chunk.peer)
        if st is None:
            st = self.peers[chunk.peer] = PeerStats()
        st.chunks += 1
        st.bytes += len(chunk.data)
        if st.first_rx_s is None:
            st.first_rx_s = chunk.rx_time_s
        st.last_rx_s = chunk.rx_time_s
        return self._items(dec, dec.feed(chunk.data, chunk.rx_time_s), chunk.rx_time_s)

    def flush(self, rx_time_s: float | None = None) -> list[Item]:
        """End of input: flush every stream's decoder (open NMEA epochs, pending MAVLink)."""
        out: list[Item] = []
        for dec in self.streams.values():
            st = self.peers.get(dec.peer)
            rx = rx_time_s if rx_time_s is not None else (
                st.last_rx_s if st is not None and st.last_rx_s is not None else 0.0)
            out += self._items(dec, dec.flush(), rx)
        return out

    def _items(self, dec: StreamDecoder, objs: list[Telemetry], rx: float) -> list[Item]:
        if not objs:
            return []
        kind = dec.kind or ""
        sondes = self.stream_sondes[dec.peer]
        out = []
        for obj in objs:
            key = dec.nmea_source if kind in GNSS_KINDS else obj.source or dec.nmea_source
            if key not in sondes:
                sondes[key] = None
            t = obj.rx_time_s if obj.rx_time_s is not None else rx
            out.append(Item(key, obj, dec.peer, kind, t))
        return out

    def rejected_frames_of(self, sonde: str) -> int:
        """Decoder rejects attributable to ``sonde``: those of the streams that carried only
        this sonde (a damaged frame's sender cannot be known on a shared stream)."""
        return sum(self.streams[p].rejected_frames() for p, s in self.stream_sondes.items()
                   if list(s) == [sonde])

    def snapshot(self) -> dict[str, Any]:
        """Link and decoder counters as JSON-ready data (deterministic order)."""
        return {
            "link": {
                "chunks": self.counters["chunks"], "bytes": self.counters["bytes"],
                "streams_refused": self.counters["streams_refused"],
                "bytes_refused": self.counters["bytes_refused"],
                "streams_evicted": self.counters["streams_evicted"],
                "peers": {p: {"chunks": s.chunks, "bytes": s.bytes, "first_rx_s": s.first_rx_s,
                              "last_rx_s": s.last_rx_s} for p, s in self.peers.items()},
            },
            "decoders": {p: {**d.counters(), "sondes": list(self.stream_sondes[p])}
                         for p, d in self.streams.items()},
        }
