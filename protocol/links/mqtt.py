"""MQTT: the paho-mqtt clients of the station network, and ``mqtt://`` as a link source.

The broker is Eclipse Mosquitto (or any MQTT 5 broker); the client is paho-mqtt 2.x, driven
by :class:`ClientLoop` from the thread that uses it (paho's external event loop): it
connects, reconnects with a doubling delay (``reconnect_min_s`` to ``reconnect_max_s``) and,
as paho does, resends unacknowledged QoS 1 messages after a reconnect. Every client here
speaks MQTT 5, so that a broker's refusal (an ACL denying a publish) comes back as a reason
code instead of silence (MQTT 3.1.1 acknowledges a denied publish like any other).

:func:`new_client` builds a configured client (TLS with a CA file, user name and password,
last will); :class:`MqttLink` subscribes to a topic filter and reads every message as one
:class:`~protocol.links.base.Chunk` whose ``peer`` is the message's topic, so a raw log of
the link keeps the topics and a replay sees the same streams. Like the other links it has no
thread: :meth:`MqttLink.read` drives the client.
"""

from __future__ import annotations

import contextlib
import logging
import os
import select
import socket
import ssl
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import paho.mqtt.client as mqtt
from paho.mqtt import _packet as paho_packet
from paho.mqtt.packettypes import PacketTypes
from paho.mqtt.properties import Properties

from protocol.clock import Clock
from protocol.errors import LinkError
from protocol.links.base import LOST, OPENED, REOPENED, Backoff, Chunk, EventCallback, Link
from protocol.links.spec import MqttSpec

log = logging.getLogger("protocol.links")

#: Packets :meth:`ClientLoop.run_once` reads at most: a backlog is read in slices, so that
#: the caller's other duties (a hub's heartbeat) still come round.
READ_BATCH = 256
#: Largest MQTT message a network client accepts (bytes): the broker's ``max_packet_size``
#: in docs/network.md is the same. Larger packets are refused by paho before they are read.
MAX_PACKET_BYTES = 262_144


@dataclass(frozen=True, kw_only=True)
class MqttAuth:
    """How to log in: a user name and password (the broker's ``password_file``), and for
    ``mqtts://`` the CA certificate that signed the broker's (None: the system's CAs)."""

    username: str | None = None
    password: str | None = None
    ca_file: Path | None = None


@dataclass(frozen=True, kw_only=True)
class ClientConfig:
    """The connection of one client: keepalive (s; a dead client's last will is sent after
    1.5 keepalives without a packet, at once when its connection breaks), the reconnect
    delay's range (s), and the MQTT 5 session kept by the broker across a reconnect
    (``session_expiry_s``; 0: none - the subscriptions are made again on every connect)."""

    keepalive_s: int = 10
    reconnect_min_s: float = 0.25
    reconnect_max_s: float = 4.0
    session_expiry_s: int = 0
    max_inflight: int = 100
    #: the socket read in large blocks and written once per pass of :class:`ClientLoop`
    #: (:class:`BatchedClient`: a client that reads and acknowledges thousands of messages
    #: a second); off, every packet is read with its own system calls and sent at once
    batched_io: bool = False


def client_id(role: str, name: str) -> str:
    """A client id that is unique per process (a broker drops the older of two clients with
    one id): ``chutewind-<role>-<name>-<8 hex>``, within MQTT's 23-character minimum where
    the name is short."""
    return f"chutewind-{role}-{name}-{uuid.uuid4().hex[:8]}"


def new_client(spec: MqttSpec, auth: MqttAuth | None, cid: str, *,
               config: ClientConfig | None = None,
               will: tuple[str, bytes] | None = None,
               cls: type[mqtt.Client] | None = None) -> mqtt.Client:
    """A paho client for ``spec``'s broker, not yet connected (:func:`start`).

    ``cls``: the client class (default paho's, or :class:`BatchedClient` for
    ``config.batched_io``).

    ``will``: (topic, payload) published retained at QoS 1 by the broker when the client
    dies without disconnecting. LinkError for a CA file that cannot be read."""
    cfg = config if config is not None else ClientConfig()
    if cls is None:
        cls = BatchedClient if cfg.batched_io else mqtt.Client
    c = cls(mqtt.CallbackAPIVersion.VERSION2, client_id=cid, protocol=mqtt.MQTTv5)
    # an exception in one of our callbacks does not end the loop: ClientLoop logs it with
    # its traceback and counts it (paho itself would log it only to a logger of its own)
    c.suppress_exceptions = True
    c.reconnect_delay_set(cfg.reconnect_min_s, cfg.reconnect_max_s)  # type: ignore[arg-type]
    c.max_inflight_messages_set(cfg.max_inflight)
    c.on_socket_open = _no_delay
    username = spec.username or (auth.username if auth is not None else None)
    password = auth.password if auth is not None else None
    if username is not None or password is not None:
        c.username_pw_set(username, password)
    if spec.tls:
        ca = auth.ca_file if auth is not None else None
        if ca is not None and not Path(ca).is_file():
            raise LinkError(f"CA certificate {ca} not found", str(ca))
        try:
            c.tls_set(ca_certs=str(ca) if ca is not None else None,
                      cert_reqs=ssl.CERT_REQUIRED, tls_version=ssl.PROTOCOL_TLS_CLIENT)
        except (OSError, ssl.SSLError) as exc:
            raise LinkError(f"CA certificate {ca}: {exc}", str(ca)) from exc
    if will is not None:
        c.will_set(will[0], will[1], qos=1, retain=True)
    return c


#: Bytes a :class:`BatchedClient` asks the socket for at once (a few hundred messages).
RECV_BYTES = 65_536
#: MQTT control packet types (MQTT 5 section 2.1.2), in the high nibble of the first byte.
_PUBLISH = 0x30
_PUBACK = 0x40
#: Packets read between two writes of what they made (a :class:`BatchedClient`'s QoS 1
#: acknowledgements): well within the broker's window of unacknowledged messages per client
#: (``max_inflight_messages`` 100, tools/broker.py), so the broker never waits for them.
FLUSH_EVERY = 32


class _LeanProperties(Properties):
    """paho's MQTT 5 properties of a received packet, made without paho's per-instance
    tables: ``Properties.__init__`` builds its tables of every property name and type (two
    dictionaries of 27 entries, a list, 40 ``list.index`` calls), and ``clear`` (called by
    ``__init__`` and again by ``unpack``) tries to delete every one of the 27 names - together
    the largest part of paho's cost per received message (cProfile of a hub). Here the tables
    are read from one instance made once, and ``clear`` drops the values set (they are the
    instance's attributes; its packet type stays). The same class, methods and values."""

    _tables = Properties(PacketTypes.PUBLISH)
    types = _tables.types
    names = _tables.names
    properties = _tables.properties

    def __init__(self, packetType: int) -> None:  # noqa: N803 - paho's name
        object.__setattr__(self, "packetType", packetType)

    def clear(self) -> None:
        d = self.__dict__
        packet_type = d["packetType"]
        d.clear()
        d["packetType"] = packet_type


class BatchedClient(mqtt.Client):
    """paho's client with its socket I/O batched (:attr:`ClientConfig.batched_io`).

    paho 2.2 reads a packet with three system calls (its first byte, its length byte by
    byte, the rest) and writes every packet it makes at once - a subscriber at QoS 1 sends
    one acknowledgement per message, and on a busy machine every send is a point where the
    woken broker takes the processor. Here the socket is read :data:`RECV_BYTES` at a time
    and paho parses from that block; what paho writes is held and sent by :meth:`flush`,
    which :class:`ClientLoop` calls after every :data:`FLUSH_EVERY` packets read and at the
    end of each pass - so the acknowledgements of a batch leave in one write. A PUBLISH
    at QoS 0 or 1 without properties that lies whole in the block is read here
    (:meth:`_take_publish`: the message to ``on_message``, its PUBACK, as paho's
    ``_handle_publish`` does, without paho's packet bookkeeping - paho's work around each
    message was 29 % of a hub's busy time in the 100-sonde benchmark, by py-spy); paho
    reads every other packet. Nothing else changes: the same messages and packets, in the
    same order (a property test against paho's own reader,
    tests/net/test_batched_client.py), and what paho resends after a reconnect (held bytes
    of a broken connection are dropped with it, as the kernel's would be). A received
    packet's MQTT 5 properties are made as :class:`_LeanProperties`. It overrides paho's socket primitives ``_sock_recv``,
    ``_sock_send`` and ``_sock_close`` and its ``_packet_read``, and wraps
    ``_packet_handle`` (paho-mqtt 2.x; tests/net run it against Mosquitto)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._rbuf = b""
        self._rpos = 0
        self._wbuf = bytearray()

    def _packet_handle(self) -> Any:
        # paho's decoders (paho.mqtt._packet) make a packet's properties with their module's
        # Properties
        saved = paho_packet.Properties
        paho_packet.Properties = _LeanProperties
        try:
            return super()._packet_handle()
        finally:
            paho_packet.Properties = saved

    def buffered(self) -> int:
        """Bytes read from the socket that paho has yet to parse."""
        return len(self._rbuf) - self._rpos

    def _packet_read(self) -> mqtt.MQTTErrorCode:
        if self._in_packet["command"] == 0 and self._take_publish():
            return mqtt.MQTTErrorCode.MQTT_ERR_SUCCESS
        return super()._packet_read()

    def _take_publish(self) -> bool:
        """Take one PUBLISH already whole in the read block, as paho's ``_handle_publish``
        would (the message to ``on_message``, then its PUBACK at QoS 1), without paho's
        packet bookkeeping; False, having taken nothing, for anything else - another
        packet, one not yet whole, QoS 2, a PUBLISH with properties, lengths that do not
        fit (paho refuses it as malformed), an odd one paho delivers its own way (an empty
        topic, packet id 0, a topic that is not UTF-8), a client with manual
        acknowledgements or paho's logging on: paho reads those itself. MQTT 5 sections
        3.3 (PUBLISH) and 3.4 (PUBACK: Remaining Length 2, the reason code Success omitted -
        the packet paho sends). The message is
        paho's ``MQTTMessage`` without the ``info`` of an outgoing one (None here); with
        only ``on_message`` set it is called as paho calls it (under paho's callback lock;
        an exception raised, or only logged with ``suppress_exceptions``), with callbacks
        per topic filter paho dispatches."""
        if self._rpos >= len(self._rbuf) and not self._fill():
            return False
        buf, i = self._rbuf, self._rpos
        size = len(buf)
        if i + 4 > size or buf[i] & 0xF0 != _PUBLISH or self._manual_ack \
                or self._logger is not None or self.on_log is not None:
            return False
        flags = buf[i]
        qos = (flags >> 1) & 3
        if qos > 1:
            return False
        # the remaining length, a variable byte integer of 1-4 bytes
        n, mult, j = 0, 1, i + 1
        while True:
            if j >= size or j > i + 4:
                return False
            b = buf[j]
            n += (b & 0x7F) * mult
            mult <<= 7
            j += 1
            if not b & 0x80:
                break
        end = j + n
        if end > size or n < 2:
            return False
        tlen = (buf[j] << 8) | buf[j + 1]
        j += 2
        topic = buf[j:j + tlen]
        j += tlen
        mid = 0
        if qos:
            if j + 2 > end:
                return False
            mid = (buf[j] << 8) | buf[j + 1]
            j += 2
        v5 = self._protocol == mqtt.MQTTv5
        if v5:
            if j >= end or buf[j] != 0:
                return False           # properties (or no room for their length)
            j += 1
        if not tlen or (qos and not mid) or j > end:
            return False
        try:
            topic.decode("utf-8")
        except UnicodeDecodeError:
            return False
        self._rpos = end
        now = mqtt.time_func()
        self._last_bytes_received = now
        msg = mqtt.MQTTMessage.__new__(mqtt.MQTTMessage)
        msg.timestamp = now
        msg.state = mqtt.mqtt_ms_invalid
        msg.dup = bool(flags & 0x08)
        msg.mid = mid
        msg._topic = topic
        msg.payload = buf[j:end]
        msg.qos = qos
        msg.retain = bool(flags & 0x01)
        msg.info = None                 # received: nothing of ours to track
        msg.properties = _LeanProperties(PacketTypes.PUBLISH) if v5 else None
        cb = self.on_message
        if cb is None or self._on_message_filtered._root._children:
            self._handle_on_message(msg)           # callbacks per topic filter: paho's
        else:
            with self._in_callback_mutex:          # what paho's does for on_message alone
                try:
                    cb(self, self._userdata, msg)
                except Exception as err:
                    self._easy_log(mqtt.MQTT_LOG_ERR, "Caught exception in on_message: %s",
                                   err)
                    if not self.suppress_exceptions:
                        raise
        if qos:
            self._wbuf += bytes((_PUBACK, 2, mid >> 8, mid & 0xFF))
            self._last_msg_out = now
        return True

    def _fill(self) -> bool:
        """A new read block from the socket, if it has one now (errors and the end of the
        connection are left for paho's own read to find)."""
        try:
            data = super()._sock_recv(RECV_BYTES)
        except OSError:
            return False
        if not data:
            return False
        self._rbuf, self._rpos = data, 0
        return True

    def _sock_recv(self, bufsize: int) -> bytes:
        if self._rpos >= len(self._rbuf):
            data = super()._sock_recv(RECV_BYTES)
            if not data:
                return data
            self._rbuf, self._rpos = data, 0
        i = self._rpos
        out = self._rbuf[i:i + bufsize]
        self._rpos = i + len(out)
        return out

    def _sock_send(self, buf: bytes | bytearray) -> int:
        if self._sock is None:
            raise ConnectionError("self._sock is None")
        self._wbuf += buf
        return len(buf)

    def want_write(self) -> bool:
        return bool(self._wbuf) or super().want_write()

    def flush(self) -> None:
        """Send what paho wrote; what the socket does not take now stays for the next
        flush (``want_write`` says so). A broken connection is paho's to find (its next
        read or keepalive)."""
        while self._wbuf and self._sock is not None:
            try:
                n = super()._sock_send(self._wbuf)
            except BlockingIOError:
                return
            except OSError:
                self._wbuf.clear()
                return
            del self._wbuf[:n]

    def _sock_close(self) -> None:
        self.flush()                  # a DISCONNECT paho just wrote goes out first
        self._wbuf.clear()
        self._rbuf, self._rpos = b"", 0
        super()._sock_close()


def _no_delay(client: mqtt.Client, userdata: Any, sock: Any) -> None:
    """Small messages leave at once: Nagle's algorithm would hold one back while an earlier
    one is unacknowledged, and with the peer's delayed ACK that is up to 40 ms on Linux (paho
    leaves it on; the broker's ``set_tcp_nodelay`` does the same on its side)."""
    with contextlib.suppress(OSError, AttributeError):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


class ClientLoop:
    """A paho client driven from the calling thread: paho's external event loop
    (``loop_read`` / ``loop_write`` / ``loop_misc`` on ``select``), with reconnection.

    One thread does everything - publishing, reading, the callbacks - so there is no second
    thread to hand Python's interpreter lock to and back for every packet (with paho's own
    thread a busy process delays each packet by up to the interpreter's switch interval,
    measured: a station publishing from a file slowed 4x). :meth:`run_once` waits up to
    ``timeout_s`` for the socket (or :meth:`wake`), then reads every packet that came,
    writes what is queued and keeps the connection alive; while disconnected it reconnects
    with a doubling delay (``reconnect_min_s`` to ``reconnect_max_s``). ``connect_timeout_s``
    bounds one connection attempt (TCP and TLS), the only time :meth:`run_once` blocks on
    the network.
    """

    def __init__(self, client: mqtt.Client, spec: MqttSpec, config: ClientConfig | None = None,
                 *, connect_timeout_s: float = 5.0, read_batch: int = READ_BATCH) -> None:
        cfg = config if config is not None else ClientConfig()
        self.client = client
        self.spec = spec
        self.read_batch = int(read_batch)
        self._batched = isinstance(client, BatchedClient)
        self.backoff = Backoff(cfg.reconnect_min_s, cfg.reconnect_max_s)
        client.connect_timeout = connect_timeout_s
        props = Properties(PacketTypes.CONNECT)
        props.SessionExpiryInterval = int(cfg.session_expiry_s)
        props.MaximumPacketSize = MAX_PACKET_BYTES
        # parameters only: the connection is made by run_once
        client.connect_async(spec.host, spec.port, keepalive=int(cfg.keepalive_s),
                             clean_start=mqtt.MQTT_CLEAN_START_FIRST_ONLY, properties=props)
        # every packet read comes through one of these callbacks: counting them tells
        # whether a read found a packet (paho's loop_read says success either way)
        self.packets = 0
        #: exceptions raised by the callbacks (each logged with its traceback)
        self.callback_errors = 0
        for name in ("on_connect", "on_message", "on_publish", "on_subscribe",
                     "on_unsubscribe", "on_disconnect"):
            cb = getattr(client, name)
            if cb is not None:
                setattr(client, name, self._counting(cb, name))
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._woken = False
        self.attempts = 0
        self.last_error = ""
        self._closed = False
        #: a failure to connect is warned of once, and only before a connection was accepted
        self._warn_failure = True

    def _counting(self, cb: Callable[..., None], name: str) -> Callable[..., None]:
        def counted(*args: Any) -> None:
            self.packets += 1
            try:
                cb(*args)
            except Exception:
                # paho then swallows it (suppress_exceptions, new_client) and logs it only
                # to a logger of its own: said here, and counted
                self.callback_errors += 1
                log.exception("%s: error in %s", self.spec.url, name)
                raise
        return counted

    def wake(self) -> None:
        """End the current wait early (any thread; one pipe write per wait at most)."""
        if not self._woken and not self._closed:
            self._woken = True
            with contextlib.suppress(OSError):
                os.write(self._wake_w, b"w")

    def connected_ok(self) -> None:
        """The broker accepted the connection (call from ``on_connect``): the next reconnect
        starts from the shortest delay again."""
        self.backoff.succeeded()
        self._warn_failure = False

    def run_once(self, timeout_s: float) -> int:
        """Wait, read, write, keep alive (class docstring); returns the packets read."""
        c = self.client
        sock = c.socket()
        if sock is None:
            if self.backoff.ready():
                self.attempts += 1
                try:
                    c.reconnect()
                except (OSError, ssl.SSLError, ValueError) as exc:
                    self.last_error = f"cannot connect to {self.spec.url}: {exc}"
                    if self._warn_failure:
                        # said once: a wrong address or a broker not started would
                        # otherwise look like a network with nothing to say
                        self._warn_failure = False
                        log.warning("%s; retrying in the background", self.last_error)
                    else:
                        log.debug(self.last_error)
                    self.backoff.failed()
                    return 0
                self.backoff.failed()      # until on_connect says it was accepted
                sock = c.socket()
            if sock is None:
                self._wait([], min(timeout_s, self.backoff.wait_s()))
                return 0
        pending = sock.pending() if hasattr(sock, "pending") else 0
        if self._batched:
            pending += c.buffered()  # type: ignore[attr-defined]
        ready_r, ready_w = self._wait([sock], 0.0 if pending else timeout_s,
                                      write=[sock] if c.want_write() else [])
        n = self._read_all(sock, self.read_batch) if sock in ready_r or pending else 0
        if c.socket() is not None and (sock in ready_w or c.want_write()):
            c.loop_write()
        if c.socket() is not None:
            c.loop_misc()
        self.flush()
        return n

    def flush(self) -> None:
        """Send what the client holds (a :class:`BatchedClient`; nothing to do otherwise:
        paho wrote it at once)."""
        if self._batched:
            self.client.flush()  # type: ignore[attr-defined]

    def _wait(self, read: list, timeout_s: float, write: list | None = None
              ) -> tuple[list, list]:
        try:
            r, w, _ = select.select([*read, self._wake_r], write or [], [], max(0.0, timeout_s))
        except (OSError, ValueError):        # the socket was closed meanwhile
            return [], []
        if self._wake_r in r:
            with contextlib.suppress(OSError):
                os.read(self._wake_r, 4096)
            self._woken = False
        return r, w

    def _read_all(self, sock: Any, limit: int) -> int:
        """The packets the socket holds now, up to ``limit`` (paho reads one per call, and
        says success whether it found one or not: a read that called no callback found
        none - or a packet without one, a ping's answer, and the next wait picks up the
        rest); how many read."""
        c = self.client
        n = 0
        for _ in range(limit):
            before = self.packets
            if c.socket() is not sock or c.loop_read() != mqtt.MQTT_ERR_SUCCESS:
                return n
            if self.packets == before:
                return n
            n += 1
            if self._batched and n % FLUSH_EVERY == 0:
                c.flush()  # type: ignore[attr-defined]
        return n

    def close(self, settle_s: float = 0.5) -> None:
        """Disconnect cleanly (the last will is not sent) and free the wake pipe.

        First what is queued is written and what came is read, for up to ``settle_s``
        (until 50 ms pass without a packet): a socket closed with unread data (the broker's
        last acknowledgements) is reset, and the broker then discards what it had not read
        yet - measured: the messages published just before a disconnect were lost."""
        c = self.client
        end = time.monotonic() + settle_s
        quiet_since = time.monotonic()
        while c.socket() is not None and time.monotonic() < end:
            if self.run_once(0.01) or c.want_write():
                quiet_since = time.monotonic()
            elif time.monotonic() - quiet_since >= 0.05:
                break
        if c.socket() is not None:
            with contextlib.suppress(OSError, ValueError):
                c.disconnect()
                for _ in range(20):
                    if c.socket() is None or not c.want_write():
                        break
                    c.loop_write()
        self._closed = True
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)


def reason_text(reason_code: Any) -> str:
    """A paho reason code as text (``Not authorized``)."""
    return str(getattr(reason_code, "getName", lambda: reason_code)())


class MqttLink(Link):
    """``mqtt://HOST:PORT/FILTER`` as a source: every message on the topic filter is a chunk
    (module docstring). The link only reads: writes are dropped and counted. The broker
    keeps its session ``session_expiry_s`` (300 s) across a reconnect, so messages that
    came while the link was away are delivered when it is back (not across a broker
    restart without persistence)."""

    kind = "mqtt"

    def __init__(self, spec: MqttSpec, *, auth: MqttAuth | None = None,
                 clock: Clock | None = None, on_event: EventCallback | None = None,
                 name: str | None = None, config: ClientConfig | None = None) -> None:
        super().__init__(name or spec.url, clock, on_event)
        self.spec = spec
        self.topic_filter = spec.topic_filter
        self._cfg = config if config is not None else ClientConfig(session_expiry_s=300)
        self._chunks: list[Chunk] = []
        self._closing = False
        self._ever_connected = False
        self.connected = False
        self._client = new_client(spec, auth, client_id("link", "source"), config=self._cfg)
        self._client.on_connect = self._on_connect
        self._client.on_disconnect = self._on_disconnect
        self._client.on_message = self._on_message
        self._client.on_subscribe = self._on_subscribe
        self._loop = ClientLoop(self._client, spec, self._cfg)
        self._loop.run_once(0.0)            # connect now: the broker queues from here on

    # -- callbacks (inside read) -----------------------------------------------------------------
    def _on_connect(self, client: mqtt.Client, userdata: Any, flags: Any, reason_code: Any,
                    properties: Any) -> None:
        if reason_code.is_failure:
            self._record_error("broker refused the connection", reason_text(reason_code))
            return
        self._loop.connected_ok()
        client.subscribe(self.topic_filter, qos=1)
        self.connected = True

    def _on_subscribe(self, client: mqtt.Client, userdata: Any, mid: int, reason_codes: Any,
                      properties: Any) -> None:
        refused = [reason_text(rc) for rc in reason_codes if rc.is_failure]
        if refused:
            self._record_error(f"subscription to {self.topic_filter} refused", refused[0])
            return
        if self._ever_connected:
            self.stats.reopens += 1
            self._emit(REOPENED, f"subscribed to {self.topic_filter} again")
        else:
            self._ever_connected = True
            self._emit(OPENED, f"subscribed to {self.topic_filter}")

    def _on_disconnect(self, client: mqtt.Client, userdata: Any, flags: Any, reason_code: Any,
                       properties: Any) -> None:
        if self.connected and not self._closing:
            self._emit(LOST, f"broker connection lost: {reason_text(reason_code)}")
        self.connected = False

    def _on_message(self, client: mqtt.Client, userdata: Any, msg: mqtt.MQTTMessage) -> None:
        self._chunks.append(self._received(bytes(msg.payload), msg.topic))

    # -- the link ----------------------------------------------------------------------------------
    def read(self, timeout_s: float = 0.1) -> list[Chunk]:
        self._check_open()
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            self._loop.run_once(max(0.0, deadline - time.monotonic()))
            if self._chunks or time.monotonic() >= deadline:
                break
        out, self._chunks = self._chunks, []
        return out

    def write(self, data: bytes, peer: str | None = None) -> int:
        self._check_open()
        return self._drop(len(data), "an mqtt source does not publish")

    def _close(self) -> None:
        self._closing = True
        self._loop.close()
