"""Recorded receptions, replayed into a broker as the stations published them (for the hub's
benchmark and tests; a station never uses this).

:func:`record` runs the real station - :class:`ground.station.Station` and its
:class:`~ground.net.publish.StationFeed` - over each station's received chunks (for a test:
the synthetic telemetry of ``ground.synthetic`` through each station's own link impairment)
and keeps the fix messages it would have published, with their receive times.
:class:`Replayer` publishes them again at their recorded pace, one MQTT client per station
(QoS 1, like a station), each message stamped with the time it is really sent (``rx_s``:
the hub's latency is measured from there); it counts what the broker acknowledged.

The load generator stands for many stations on other machines, so its own processor time is
not what the hub's benchmark measures, and it is kept small: its clients are paho's
(:class:`ReplayClient`: the connection, the session, keepalive, the last will and the
presences, with the batched I/O of :class:`protocol.links.mqtt.BatchedClient`), but a fix
message is framed here - an MQTT 5 PUBLISH at QoS 1 without properties, the packet paho
makes for it, byte for byte (tested) - and its PUBACK is taken without paho's per-message
bookkeeping: 38-45 us of CPU per message in the hub benchmark's full load, where paho's
``publish`` took 92-124 us (132 against 55 us with two plain subscribers and nothing else
running). The replay runs in passes at most :data:`TICK_S` apart: the messages due by a
pass leave in one write per client (as a station's publisher writes once per pass of its
loop), :data:`SERVICE_EVERY` at most between two reads of the acknowledgements; no more
than the broker's receive maximum (its CONNACK) are unacknowledged at once - the rest wait,
in order.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import paho.mqtt.client as mqtt
from paho.mqtt.packettypes import PacketTypes
from paho.mqtt.reasoncodes import ReasonCode

from ground.net.codec import Kind, OnlineMessage, encode, online_topic
from ground.net.publish import Outgoing, StationFeed
from ground.station import Station
from protocol.clock import VirtualClock
from protocol.links.base import Chunk
from protocol.links.mqtt import (
    BatchedClient,
    ClientConfig,
    ClientLoop,
    MqttAuth,
    client_id,
    new_client,
)
from protocol.links.spec import MqttSpec

_RX_PLACEHOLDER = 0.0
#: Messages sent between two reads of the acknowledgements, at most.
SERVICE_EVERY = 20
#: The shortest time between two passes of the replay (s): the messages that fall due
#: within it leave together, one write per client (lateness: up to this much).
TICK_S = 0.002
#: Unacknowledged messages per client when the broker states no receive maximum.
MAX_INFLIGHT = 1000
#: PUBLISH at QoS 1 (MQTT 5, section 3.3.1: packet type 3, QoS bits 01).
_PUBLISH_QOS1 = 0x32
#: PUBACK (section 3.4.1).
_PUBACK = 0x40
_PUBACK_CODES: dict[int, ReasonCode] = {}


def _puback_code(code: int) -> ReasonCode:
    rc = _PUBACK_CODES.get(code)
    if rc is None:
        rc = _PUBACK_CODES[code] = ReasonCode(PacketTypes.PUBACK, identifier=code)
    return rc


def publish_packet(topic: bytes, mid: int, payload: bytes) -> bytes:
    """An MQTT 5 PUBLISH at QoS 1, not retained, without properties (sections 3.3.1-3.3.3:
    fixed header, remaining length as a variable byte integer, topic as a UTF-8 string,
    packet identifier, property length 0, payload)."""
    n = 2 + len(topic) + 3 + len(payload)
    head = bytearray((_PUBLISH_QOS1,))
    while True:
        n, b = divmod(n, 128)
        head.append(b | 0x80 if n else b)
        if not n:
            break
    return b"".join((head, len(topic).to_bytes(2, "big"), topic, mid.to_bytes(2, "big"),
                     b"\x00", payload))


class ReplayClient(BatchedClient):
    """A replayed station's client (module docstring): :meth:`publish_fix` frames and
    sends a QoS 1 message, its PUBACK calls ``on_publish`` as paho's would (mid, reason
    code); everything else is paho's. What was unacknowledged when a connection broke is
    not resent (a replay that lost its connection is a failed replay: its messages stay
    unacknowledged in the counts)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.inflight: set[int] = set()
        self.held: deque[tuple[bytes, bytes]] = deque()
        #: the broker's receive maximum (:meth:`connected`)
        self.receive_max = MAX_INFLIGHT

    def connected(self, properties: Any) -> None:
        """A connection was accepted (``on_connect``'s CONNACK properties): its receive
        maximum; what the last connection left unacknowledged is forgotten."""
        self.receive_max = int(getattr(properties, "ReceiveMaximum", MAX_INFLIGHT))
        self.inflight.clear()
        self._send_held()

    def publish_fix(self, topic: bytes, payload: bytes) -> None:
        """Send (or hold, at the receive maximum) one QoS 1 message."""
        if self._sock is None or self.held or len(self.inflight) >= self.receive_max:
            self.held.append((topic, payload))
            return
        self._send_fix(topic, payload)

    def _send_fix(self, topic: bytes, payload: bytes) -> None:
        mid = self._mid_generate()
        while mid in self.inflight or mid in self._out_messages:
            mid = self._mid_generate()
        self.inflight.add(mid)
        self._sock_send(publish_packet(topic, mid, payload))
        self._last_msg_out = mqtt.time_func()        # paho's keepalive: a packet went out

    def _packet_read(self) -> mqtt.MQTTErrorCode:
        # the PUBACKs of our messages already read from the socket, taken at once; any
        # other packet (or one not yet whole) is paho's to read
        buf, i = self._rbuf, self._rpos
        took = 0
        while self._in_packet["command"] == 0 and i + 4 <= len(buf) and buf[i] == _PUBACK \
                and buf[i + 1] < 128 and i + 2 + buf[i + 1] <= len(buf):
            n = buf[i + 1]
            mid = int.from_bytes(buf[i + 2:i + 4], "big")
            if mid not in self.inflight:
                break
            self._acked(mid, buf[i + 4] if n >= 3 else 0)
            i += 2 + n
            self._rpos = i
            took += 1
        if took:
            self._last_bytes_received = mqtt.time_func()
            return mqtt.MQTTErrorCode.MQTT_ERR_SUCCESS
        return super()._packet_read()

    def _handle_pubackcomp(self, cmd: Any) -> mqtt.MQTTErrorCode:
        pkt = self._in_packet["packet"]
        mid = int.from_bytes(pkt[:2], "big") if len(pkt) >= 2 else -1
        if cmd != "PUBACK" or mid not in self.inflight:
            return super()._handle_pubackcomp(cmd)     # paho's own (the presences)
        self._acked(mid, pkt[2] if len(pkt) >= 3 else 0)
        return mqtt.MQTTErrorCode.MQTT_ERR_SUCCESS

    def _acked(self, mid: int, code: int) -> None:
        """Our message ``mid`` acknowledged with reason ``code`` (0: success): paho's
        ``on_publish``, and what was held goes."""
        self.inflight.discard(mid)
        if self.on_publish is not None:
            self.on_publish(self, self._userdata, mid, _puback_code(code), None)
        self._send_held()

    def _send_held(self) -> None:
        """What was held, in order, as far as the receive maximum allows."""
        while self.held and len(self.inflight) < self.receive_max:
            self._send_fix(*self.held.popleft())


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
                           config=cfg, will=(online_topic(self.prefixes[0], name), offline),
                           cls=ReplayClient)
            c.max_inflight_messages_set(MAX_INFLIGHT)
            c.on_connect = self._on_connect(name)
            c.on_publish = self._on_publish
            self.loops[name] = ClientLoop(c, spec, cfg)

    def _on_connect(self, name: str) -> Any:
        def cb(client: mqtt.Client, userdata: Any, flags: Any, rc: Any, props: Any) -> None:
            if not rc.is_failure:
                client.connected(props)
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
        topics: dict[str, bytes] = {}
        todo = [m for m in messages if (start_s is None or m.t_s >= start_s)
                and (stop_after_s is None or m.t_s < stop_after_s)]
        t0 = start_s if start_s is not None else (todo[0].t_s if todo else 0.0)
        # when each message is due (monotonic s); the sockets are not watched between
        # passes: the acknowledgements are read once per pass
        due = [wall0 + (m.t_s - t0) / self.speed for m in todo]
        i, n = 0, len(todo)
        while i < n:
            now = time.monotonic()
            if now < due[i]:
                time.sleep(due[i] - now)
                continue
            # every message due now (SERVICE_EVERY at most), then one write per client and
            # the acknowledgements
            sent_here = 0
            while i < n and sent_here < SERVICE_EVERY and due[i] <= now:
                m = todo[i]
                st.lateness_s.append(time.monotonic() - due[i])
                topic = topics.get(m.topic)
                if topic is None:
                    topic = topics[m.topic] = m.topic.encode()
                clients[m.station].publish_fix(topic, m.payload(time.time()))
                i += 1
                sent_here += 1
            st.sent += sent_here
            self._service()
            # the next pass a tick after this one at the earliest, unless running late
            rest = now + TICK_S - time.monotonic()
            if i < n and rest > 0 and due[i] > time.monotonic():
                time.sleep(rest)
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
