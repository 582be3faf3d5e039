"""A station on the network: what it publishes, and a publisher that never holds it up.

:class:`StationFeed` watches a :class:`ground.station.Station` (an observer, in the station's
thread) and turns its updates into messages (:mod:`ground.net.codec`): every accepted fix
with its receive time, every live wind estimate, and - when the station's live products are
rebuilt (every 2 s while data come, and at the end: the session's summary hook) - the
retained profile, status and latest prediction of each sonde. It only builds small records
and hands them to the :class:`Publisher`; encoding and the broker are the publisher's.

**Sonde names on the network.** Two stations hearing one sonde must name it alike. MAVLink
carries the system id (``"1"``), the emulator's ``$PCWS`` status its sonde id, AVAPS its
serial; a plain NMEA or UBX stream carries nothing, and a station names it after its peer
(``127.0.0.1:40001``), which another station cannot know - ``--sonde-id`` names it. Without
one, an NMEA or UBX sonde's first fixes are held until its first ``$PCWS`` with an id (up to
:data:`NAMING_WAIT_S` of receive time, :data:`NAMING_HOLD` fixes) and then published under
that id, else under its peer name made topic-safe (:func:`ground.net.codec.topic_name`).

**The publisher** (:class:`Publisher`) runs paho's client in a thread of its own:
``offer`` never blocks and never waits for the broker - it puts the record in a bounded
queue (fixes and winds in order; a retained kind keeps only the latest per topic, the older
one counted ``superseded``) and returns. The thread encodes and publishes at QoS 1 while the
broker is connected; paho reconnects in the background and resends what was not
acknowledged. When the queue is full the oldest fix or wind is dropped and counted
(``dropped``): the station's raw log keeps every byte anyway. A publish the broker refuses
(an ACL: MQTT 5 reason code "Not authorized") is counted ``refused``. The station's presence
``PREFIX/STATION/online`` is retained: ``online: true`` on every connect, ``false`` when the
publisher closes, and the same ``false`` as the broker's last will if the station dies.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import paho.mqtt.client as mqtt

from ground.net.codec import (
    KINDS,
    FixMessage,
    Kind,
    Message,
    NetMessageError,
    OnlineMessage,
    ProfileMessage,
    WindMessage,
    check_name,
    check_station,
    encode,
    kind_of,
    online_topic,
    sonde_topic,
    topic_name,
)
from ground.net.hub import prediction_message, profile_rows, status_message
from ground.station import Station, Update
from protocol.autodetect import GNSS_KINDS
from protocol.links.mqtt import (
    ClientConfig,
    ClientLoop,
    MqttAuth,
    client_id,
    new_client,
    reason_text,
)
from protocol.links.spec import MqttSpec
from protocol.telemetry import SondeStatus

log = logging.getLogger(__name__)

#: Longest an NMEA sonde's fixes wait for its ``$PCWS`` id (s of receive time) ...
NAMING_WAIT_S = 3.0
#: ... and how many are held meanwhile.
NAMING_HOLD = 200
#: Fixes and winds queued for the broker at most (about 40 minutes of two 10 Hz sondes).
QUEUE_MESSAGES = 50_000
#: Messages handed to paho and not yet acknowledged, at most.
MAX_UNACKED = 1000


@dataclass(frozen=True, slots=True)
class Outgoing:
    """One message to publish: its topic, record and whether the broker retains it."""

    topic: str
    msg: Message
    retain: bool


class Publisher:
    """The broker side (module docstring): ``offer`` from any thread, never blocking; the
    client runs in the publisher's own thread (:class:`protocol.links.mqtt.ClientLoop`)."""

    def __init__(self, spec: MqttSpec, station: str, *, auth: MqttAuth | None = None,
                 queue_messages: int = QUEUE_MESSAGES, config: ClientConfig | None = None,
                 time_fn: Callable[[], float] = time.time) -> None:
        self.spec = spec
        self.prefix = spec.prefix
        self.station = check_station(station)
        self.queue_messages = int(queue_messages)
        self._time = time_fn
        self._lock = threading.Lock()
        self._queue: deque[Outgoing] = deque()
        self._retained: dict[str, Outgoing] = {}
        self._unacked = 0
        self._closing = False
        self._deadline = math.inf
        self.connected = False
        self.counters: Counter[str] = Counter()
        self.last_error = ""
        self._started_s = time_fn()
        offline = encode(OnlineMessage(online=False, since_s=None))
        self._cfg = config if config is not None else ClientConfig()
        self._client = new_client(spec, auth, client_id("station", station),
                                  config=self._cfg,
                                  will=(online_topic(self.prefix, station), offline))
        self._client.on_connect = self._on_connect
        self._client.on_disconnect = self._on_disconnect
        self._client.on_publish = self._on_publish
        self._loop = ClientLoop(self._client, spec, self._cfg)
        self._thread = threading.Thread(target=self._run, name="mqtt-publisher", daemon=True)
        self._thread.start()

    # --- any thread ------------------------------------------------------------------------
    def offer(self, out: Outgoing) -> None:
        """Queue one message (module docstring); never blocks."""
        with self._lock:
            c = self.counters
            c["offered"] += 1
            if self._closing:
                c["dropped"] += 1
                return
            if out.retain:
                if out.topic in self._retained:
                    c["superseded"] += 1
                self._retained[out.topic] = out
            else:
                if len(self._queue) >= self.queue_messages:
                    self._queue.popleft()
                    c["dropped"] += 1
                    if c["dropped"] == 1 or c["dropped"] % 1000 == 0:
                        log.warning("publisher: queue full, %d messages dropped so far "
                                    "(the raw log keeps everything)", c["dropped"])
                self._queue.append(out)
        if self.connected:
            self._loop.wake()

    def stats(self) -> dict[str, Any]:
        """Counters as JSON-ready data: offered (the station's presences included),
        published (acknowledged by the broker), refused, dropped, superseded, queued now,
        unacked, connects, disconnects, errors; offered is the sum of published, refused,
        dropped, superseded, queued, unacked and errors."""
        with self._lock:
            c = dict(self.counters)
            queued = len(self._queue) + len(self._retained)
            unacked = self._unacked
        keys = ("offered", "published", "refused", "dropped", "superseded", "connects",
                "disconnects", "errors")
        return {**{k: int(c.get(k, 0)) for k in keys}, "queued": queued, "unacked": unacked,
                "connect_attempts": self._loop.attempts, "last_error": self.last_error,
                "broker": self.spec.url, "station": self.station}

    # --- callbacks (in the publisher's thread) ---------------------------------------------------
    def _on_connect(self, client: mqtt.Client, userdata: Any, flags: Any, reason_code: Any,
                    properties: Any) -> None:
        if reason_code.is_failure:
            self.counters["errors"] += 1
            self.last_error = f"broker refused the connection: {reason_text(reason_code)}"
            log.warning("publisher: %s", self.last_error)
            return
        self._loop.connected_ok()
        self.connected = True
        with self._lock:
            self.counters["connects"] += 1
            self.counters["offered"] += 1
        self._send(online_topic(self.prefix, self.station),
                   OnlineMessage(online=True, since_s=round(self._started_s, 3)), True)
        log.info("publisher: connected to %s as station %s", self.spec.url, self.station)

    def _on_disconnect(self, client: mqtt.Client, userdata: Any, flags: Any, reason_code: Any,
                       properties: Any) -> None:
        if self.connected:
            self.counters["disconnects"] += 1
            if not self._closing:
                log.warning("publisher: broker connection lost (%s); reconnecting in the "
                            "background", reason_text(reason_code))
        self.connected = False

    def _on_publish(self, client: mqtt.Client, userdata: Any, mid: int, reason_code: Any,
                    properties: Any) -> None:
        with self._lock:
            self._unacked = max(0, self._unacked - 1)
            if reason_code.is_failure:
                self.counters["refused"] += 1
                self.last_error = f"broker refused a message: {reason_text(reason_code)}"
            else:
                self.counters["published"] += 1

    # --- the publisher's thread -------------------------------------------------------------------
    def _send(self, topic: str, msg: Message, retain: bool) -> bool:
        try:
            data = encode(msg)
        except NetMessageError as exc:
            self.counters["errors"] += 1
            self.last_error = str(exc)
            log.warning("publisher: %s not sent: %s", topic, exc)
            return True
        with self._lock:
            self._unacked += 1
        info = self._client.publish(topic, data, qos=1, retain=retain)
        # NO_CONN: paho keeps a QoS 1 message and sends it after the reconnect
        return info.rc in (mqtt.MQTT_ERR_SUCCESS, mqtt.MQTT_ERR_NO_CONN)

    def _take(self) -> list[Outgoing]:
        """What may be sent now: retained products first, then fixes and winds in order,
        within the window of unacknowledged messages."""
        with self._lock:
            room = MAX_UNACKED - self._unacked
            out: list[Outgoing] = []
            while self._retained and len(out) < room:
                out.append(self._retained.pop(next(iter(self._retained))))
            while self._queue and len(out) < room:
                out.append(self._queue.popleft())
            return out

    def _drained(self) -> bool:
        with self._lock:
            return not self._queue and not self._retained and not self._unacked

    def _run(self) -> None:
        try:
            while True:
                self._loop.run_once(0.2 if not self.connected else 0.05)
                if self._closing and (self._drained() or not self.connected
                                      or time.monotonic() >= self._deadline):
                    break
                if not self.connected:
                    continue
                for out in self._take():
                    if not self._send(out.topic, out.msg, out.retain):
                        # paho's own bound: back in front, sent once acknowledgements come
                        with self._lock:
                            self._unacked -= 1
                            self.counters["requeued"] += 1
                            if out.retain:
                                self._retained.setdefault(out.topic, out)
                            else:
                                self._queue.appendleft(out)
                        break
            if self.connected:
                with self._lock:
                    self.counters["offered"] += 1
                self._send(online_topic(self.prefix, self.station),
                           OnlineMessage(online=False, since_s=None), True)
                end = time.monotonic() + 1.0
                while self.connected and self._unacked and time.monotonic() < end:
                    self._loop.run_once(0.05)
        finally:
            self._loop.close()

    def close(self, timeout_s: float = 5.0) -> dict[str, Any]:
        """Send what is queued (up to ``timeout_s`` while connected), announce the station
        offline, disconnect. Returns :meth:`stats`; what could not be sent is ``queued``."""
        self._deadline = time.monotonic() + timeout_s
        with self._lock:
            self._closing = True
        self._loop.wake()
        self._thread.join(timeout_s + 2.0)
        return self.stats()


# --- the station side --------------------------------------------------------------------------
@dataclass(eq=False)
class _Naming:
    local: str
    kind: str
    name: str | None = None
    first_rx_s: float | None = None
    held: list | None = None
    seq: int = 0
    last_prediction: Any = None


class StationFeed:
    """Station updates -> messages for a :class:`Publisher` (module docstring).

    ``sink(outgoing)`` receives each message (the publisher's ``offer``); ``prefix`` and
    ``station`` make the topics; ``sonde_id`` names the station's NMEA sonde; ``rx_to_posix``
    turns a chunk's receive time (the link clock) into POSIX seconds.
    """

    def __init__(self, station: Station, sink: Callable[[Outgoing], None], *, prefix: str,
                 name: str, sonde_id: str | None = None,
                 rx_to_posix: Callable[[float], float] | None = None,
                 predictor: Any = None) -> None:
        self.station = station
        self.sink = sink
        self.prefix = prefix
        self.name = check_station(name)
        self.sonde_id = check_name(sonde_id, "sonde") if sonde_id is not None else None
        self.rx_to_posix = rx_to_posix if rx_to_posix is not None else (lambda t: t)
        self.predictor = predictor
        self._sondes: dict[str, _Naming] = {}
        self._sonde_id_used = False
        self.counters: Counter[str] = Counter()
        self._unsubscribe = station.subscribe(self.observe)

    def close(self) -> None:
        """Publish what is still held for naming, and stop watching the station."""
        for n in self._sondes.values():
            if n.name is None:
                self._settle(n, topic_name(n.local))
        self._unsubscribe()

    # --- naming ------------------------------------------------------------------------------
    def _naming(self, u: Update) -> _Naming:
        n = self._sondes.get(u.sonde)
        if n is None:
            s = self.station.sondes.get(u.sonde)
            kind = s.kind if s is not None else ""
            n = self._sondes[u.sonde] = _Naming(u.sonde, kind)
            if kind in GNSS_KINDS:         # NMEA and UBX carry no sonde id
                if self.sonde_id is not None and not self._sonde_id_used:
                    self._sonde_id_used = True
                    n.name = self.sonde_id
                else:
                    n.held = []
            else:       # MAVLink system id, AVAPS serial, a network sonde's id
                n.name = topic_name(u.sonde)
        return n

    def _settle(self, n: _Naming, name: str) -> None:
        n.name = name
        held, n.held = n.held or [], None
        log.info("network name of sonde %s: %s", n.local, name)
        for out in held:
            self._fix_out(n, *out)

    # --- updates -------------------------------------------------------------------------------
    def observe(self, u: Update) -> None:
        if u.kind == "fix" and u.epoch is not None:
            n = self._naming(u)
            rx = self.rx_to_posix(u.rx_time_s)
            if n.name is None:
                if n.first_rx_s is None:
                    n.first_rx_s = u.rx_time_s
                if len(n.held) < NAMING_HOLD:         # type: ignore[arg-type]
                    n.held.append((u.epoch, rx))      # type: ignore[union-attr]
                else:
                    self.counters["naming_overflow"] += 1
                if u.rx_time_s - n.first_rx_s >= NAMING_WAIT_S:
                    self._settle(n, topic_name(n.local))
                return
            self._fix_out(n, u.epoch, rx)
        elif u.kind == "status" and isinstance(u.obj, SondeStatus):
            n = self._naming(u)
            if n.name is None and u.obj.sonde_id is not None:
                self._settle(n, str(u.obj.sonde_id))
        elif u.kind == "estimate" and u.estimate is not None:
            n = self._naming(u)
            if n.name is not None:
                est = u.estimate
                self._send(n, Kind.WIND, WindMessage(
                    time_utc_s=u.time_utc_s, alt_msl_m=est.alt_msl_m, wind_e_ms=est.wind_e_ms,
                    wind_n_ms=est.wind_n_ms, sigma_e_ms=est.sigma_e_ms,
                    sigma_n_ms=est.sigma_n_ms))

    def _fix_out(self, n: _Naming, e: Any, rx_s: float) -> None:
        n.seq += 1
        self._send(n, Kind.FIX, FixMessage.from_epoch(e, seq=n.seq, rx_s=rx_s, proto=n.kind))

    def _send(self, n: _Naming, kind: Kind, msg: Message) -> None:
        assert n.name is not None
        self.counters[kind.value] += 1
        self.sink(Outgoing(sonde_topic(self.prefix, self.name, n.name, kind), msg,
                           KINDS[kind_of(msg)].retained))

    def products(self, doc: dict[str, Any] | None = None) -> dict[str, Any] | None:
        """Publish every named sonde's retained profile, status and latest prediction. As a
        session's ``summary_hook`` (the live products are rebuilt: every 2 s, and at the end)
        it returns the summary unchanged."""
        st = self.station
        for local, n in self._sondes.items():
            if n.name is None or local not in st.sondes:
                continue
            s = st.sondes[local]
            self._send(n, Kind.STATUS, status_message(st, local))
            if s.estimates():
                self._send(n, Kind.PROFILE, ProfileMessage(
                    bin_m=st.bin_m, smoothed=s.smoothed is not None,
                    rows=profile_rows(st.profile(local))))
            pred = self.predictor.latest(local) if self.predictor is not None else None
            if pred is not None and pred is not n.last_prediction:
                n.last_prediction = pred
                msg = prediction_message(pred)
                if msg is not None:
                    self._send(n, Kind.PREDICTION, msg)
        return doc
