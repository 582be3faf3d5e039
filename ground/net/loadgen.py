"""Recorded receptions, replayed into a broker as the stations published them (for the hub's
benchmark and tests; a station never uses this).

:func:`record` runs the real station - :class:`ground.station.Station` and its
:class:`~ground.net.publish.StationFeed` - over each station's received chunks (for a test:
the synthetic telemetry of ``ground.synthetic`` through each station's own link impairment)
and keeps the fix messages it would have published, with their receive times.
:class:`Replayer` publishes them again at their recorded pace, one MQTT client per station
(QoS 1, like a station), each message stamped with the time it is really sent (``rx_s``:
the hub's latency is measured from there); it counts what the broker acknowledged. Its
clients batch their writes (:class:`protocol.links.mqtt.BatchedClient`): a message leaves
before the replay waits for the next one, and messages due together (a replay running late)
leave together, :data:`SERVICE_EVERY` at most.
"""

from __future__ import annotations

import contextlib
import select
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import paho.mqtt.client as mqtt

from ground.net.codec import Kind, OnlineMessage, encode, online_topic
from ground.net.publish import Outgoing, StationFeed
from ground.station import Station
from protocol.clock import VirtualClock
from protocol.links.base import Chunk
from protocol.links.mqtt import ClientConfig, ClientLoop, MqttAuth, client_id, new_client
from protocol.links.spec import MqttSpec

_RX_PLACEHOLDER = 0.0
#: Messages sent between two reads of the acknowledgements, at most.
SERVICE_EVERY = 20


@dataclass(frozen=True, slots=True)
class Recorded:
    """One published message: when (s, on the recording's time axis), by which station, on
    which topic; its payload is ``head + rx_s + tail`` (the receive time goes in at send)."""

    t_s: float
    station: str
    topic: str
    head: bytes
    tail: bytes

    def payload(self, rx_s: float) -> bytes:
        return self.head + f"{rx_s:.3f}".encode() + self.tail


def _split(data: bytes) -> tuple[bytes, bytes]:
    marker = b'"rx_s":0.0'
    i = data.index(marker) + len(b'"rx_s":')
    return data[:i], data[i + 3:]


def record(station_chunks: dict[str, Iterable[Chunk]], prefix: str, *,
           sonde_id: str | None = None, t0_s: float = 0.0) -> list[Recorded]:
    """The fix messages every station publishes for its chunks (station name -> chunks in
    arrival order), merged in time order; times relative to ``t0_s``."""
    out: list[Recorded] = []
    for name, chunks in station_chunks.items():
        st = Station(clock=VirtualClock())
        sink: list[Outgoing] = []
        # the fix messages carry the chunks' receive times (no conversion: rx_s is the
        # recording's own time axis)
        feed = StationFeed(st, sink.append, prefix=prefix, name=name, sonde_id=sonde_id)
        for ch in chunks:
            st.feed(ch)
        feed.close()
        st.finish()
        for o in sink:
            if o.topic.endswith("/" + Kind.FIX.value):
                head, tail = _split(encode(_with_rx(o.msg)))
                out.append(Recorded(o.msg.rx_s - t0_s, name, o.topic, head, tail))
    out.sort(key=lambda r: r.t_s)
    return out


def _with_rx(msg: Any) -> Any:
    import dataclasses

    return dataclasses.replace(msg, rx_s=_RX_PLACEHOLDER)


@dataclass
class ReplayStats:
    """What a replay sent: messages offered to paho, acknowledged by the broker, refused;
    how late the sends were against the recorded pace (s)."""

    sent: int = 0
    acked: int = 0
    refused: int = 0
    lateness_s: list[float] = field(default_factory=list)
    wall_s: float = 0.0


class Replayer:
    """Publish :class:`Recorded` messages into a broker at their pace (``speed`` x), one
    client per station; :meth:`run` returns once every message was acknowledged (or
    ``timeout_s`` after the last was sent)."""

    def __init__(self, spec: MqttSpec, stations: Iterable[str], *,
                 auth: dict[str, MqttAuth] | None = None, speed: float = 1.0,
                 prefixes: tuple[str, ...] | None = None) -> None:
        """``prefixes``: where the stations announce themselves (default the URL's)."""
        self.spec = spec
        self.prefixes = prefixes if prefixes is not None else (spec.prefix,)
        self.speed = float(speed)
        self.stats = ReplayStats()
        self.loops: dict[str, ClientLoop] = {}
        self._connected: set[str] = set()
        self._presence: set[tuple[int, int]] = set()
        cfg = ClientConfig(max_inflight=1000, batched_io=True)
        offline = encode(OnlineMessage(online=False, since_s=None))
        for name in stations:
            c = new_client(spec, (auth or {}).get(name), client_id("replay", name),
                           config=cfg, will=(online_topic(self.prefixes[0], name), offline))
            c.max_inflight_messages_set(1000)
            c.on_connect = self._on_connect(name)
            c.on_publish = self._on_publish
            self.loops[name] = ClientLoop(c, spec, cfg)

    def _on_connect(self, name: str) -> Any:
        def cb(client: mqtt.Client, userdata: Any, flags: Any, rc: Any, props: Any) -> None:
            if not rc.is_failure:
                self._connected.add(name)
                self.loops[name].connected_ok()
                for prefix in self.prefixes:
                    info = client.publish(online_topic(prefix, name), encode(
                        OnlineMessage(online=True, since_s=time.time())), qos=1, retain=True)
                    self._presence.add((id(client), info.mid))
        return cb

    def _on_publish(self, client: mqtt.Client, userdata: Any, mid: int, rc: Any,
                    props: Any) -> None:
        if (id(client), mid) in self._presence:
            self._presence.discard((id(client), mid))
            return
        if rc.is_failure:
            self.stats.refused += 1
        else:
            self.stats.acked += 1

    def connect(self, timeout_s: float = 10.0) -> bool:
        """Connect every client; True when all are."""
        end = time.monotonic() + timeout_s
        while len(self._connected) < len(self.loops) and time.monotonic() < end:
            for lp in self.loops.values():
                lp.run_once(0.01)
        return len(self._connected) == len(self.loops)

    def _wait_any(self, timeout_s: float) -> None:
        """Until a client's socket has something to read, or ``timeout_s`` (the next
        message's moment) - without spinning, so that the replay's CPU is its messages'."""
        socks = [s for s in (lp.client.socket() for lp in self.loops.values())
                 if s is not None]
        with contextlib.suppress(OSError, ValueError):
            select.select(socks, [], [], max(0.0, timeout_s))

    def _service(self) -> None:
        for lp in self.loops.values():
            lp.run_once(0.0)

    def run(self, messages: list[Recorded], *, timeout_s: float = 30.0,
            start_s: float | None = None, stop_after_s: float | None = None) -> ReplayStats:
        """Send ``messages`` at their pace, from ``start_s`` (default the first's time, sent
        at once) to ``stop_after_s`` (recording time); returns the stats."""
        st = self.stats
        wall0 = time.monotonic()
        clients = {n: lp.client for n, lp in self.loops.items()}
        todo = [m for m in messages if (start_s is None or m.t_s >= start_s)
                and (stop_after_s is None or m.t_s < stop_after_s)]
        t0 = start_s if start_s is not None else (todo[0].t_s if todo else 0.0)
        for i, m in enumerate(todo):
            due = wall0 + (m.t_s - t0) / self.speed
            while True:
                now = time.monotonic()
                if now >= due:
                    break
                self._wait_any(due - now)
                self._service()
            st.lateness_s.append(time.monotonic() - due)
            clients[m.station].publish(m.topic, m.payload(time.time()), qos=1)
            st.sent += 1
            if i + 1 == len(todo) or wall0 + (todo[i + 1].t_s - t0) / self.speed > \
                    time.monotonic():
                # the next one is not due yet: what is held goes now (messages due together
                # - a replay running late - leave in one write)
                for lp in self.loops.values():
                    lp.flush()
            if st.sent % SERVICE_EVERY == 0:
                # late or not, the acknowledgements are read: paho holds back what exceeds
                # its window of unacknowledged messages until they come
                self._service()
        end = time.monotonic() + timeout_s
        while st.acked + st.refused < st.sent and time.monotonic() < end:
            for lp in self.loops.values():
                lp.run_once(0.005)
        st.wall_s = time.monotonic() - wall0
        return st

    def close(self, *, offline: bool = True) -> None:
        """Announce every station offline (as a station closing does), disconnect."""
        if offline:
            data = encode(OnlineMessage(online=False, since_s=None))
            for name, lp in self.loops.items():
                for prefix in self.prefixes:
                    if lp.client.socket() is not None:
                        info = lp.client.publish(online_topic(prefix, name), data, qos=1,
                                                 retain=True)
                        self._presence.add((id(lp.client), info.mid))
            end = time.monotonic() + 2.0
            while self._presence and time.monotonic() < end:    # acknowledged
                for lp in self.loops.values():
                    lp.run_once(0.005)
        for lp in self.loops.values():
            lp.close()
