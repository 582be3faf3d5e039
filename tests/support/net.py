"""Shared material of the network tests: synthetic drops heard by three stations, each through
its own seeded radio, recorded through the real station (``ground.net.loadgen.record``), """

from __future__ import annotations

import time

import numpy as np
import paho.mqtt.client as mqtt

from ground.net.loadgen import Recorded
from ground.predict import LivePredictor
from ground.station import Update, UpdateKind
from ground.synthetic import FlightPlan, fly, mavlink_chunks
from physics.wind import LinearShear
from protocol.impair import ImpairmentParams, impair_stream
from protocol.links.base import Chunk
from protocol.links.mqtt import ClientConfig, MqttLink

T0_UTC_S = 1_750_000_000.0
WIND = LinearShear(0.0, 4.0, -2.0, 0.006, 0.003)
#: north hears everything but 2 %; east loses the sondes for 30 s of their descent (a hill);
#: south's link lags 3 s (its copies reach the hub after the others' newer fixes)
RADIOS = {
    "north": ImpairmentParams(loss=0.02, latency_s=0.05, seed=11),
    "east": ImpairmentParams(loss=0.01, latency_s=0.10, outages=((T0_UTC_S + 40.0, 30.0),),
                             seed=12),
    "south": ImpairmentParams(loss=0.05, latency_s=3.0, jitter_s=0.2, seed=13),
}


def drops(n: int = 2, rate_hz: float = 1.0) -> list:
    """``n`` sondes released from 500-700 m MSL 15 s apart (synthetic, physics.trajectory)."""
    out = []
    for k in range(n):
        plan = FlightPlan(release_alt_msl_m=700.0 - 200.0 * (k % 2), heading_deg=90.0 * k,
                          pre_release_s=20.0, on_ground_s=10.0, rate_hz=rate_hz,
                          ref_lat_deg=35.1, ref_lon_deg=-79.0 + 0.01 * k,
                          t_release_utc_s=T0_UTC_S + 20.0 + 15.0 * k)
        out.append(fly(plan, WIND, rng=np.random.default_rng(100 + k)))
    return out


def station_streams(flights: list, radios: dict[str, ImpairmentParams] = RADIOS
                    ) -> dict[str, list[Chunk]]:
    """What each station's receiver got: every sonde (MAVLink, its system id) on one radio."""
    packets = sorted(((c.rx_time_s, c.data) for k, f in enumerate(flights)
                      for c in mavlink_chunks(f, system_id=k + 1, latency_s=0.0)),
                     key=lambda p: p[0])
    return {name: [Chunk(d, t, f"radio-{name}") for t, d in impair_stream(p, packets)]
            for name, p in radios.items()}


def messages(recs: list[Recorded], prefix: str = "chutewind") -> list[tuple[str, bytes]]:
    """(topic, payload) of recorded messages, stamped with their recorded receive times."""
    out = []
    for r in recs:
        topic = r.topic if prefix == "chutewind" else prefix + r.topic[len("chutewind"):]
        out.append((topic, r.payload(r.t_s)))
    return out


class Capture:
    """A connected socket that keeps what is sent and serves what it is given to read, at
    most ``segment`` bytes per ``recv`` (None: as much as asked), as TCP may split it."""

    def __init__(self, data: bytes = b"", segment: int | None = None) -> None:
        self.sent = bytearray()
        self.data, self.pos = data, 0
        self.segment = segment

    def send(self, b: bytes) -> int:
        self.sent += b
        return len(b)

    def recv(self, n: int) -> bytes:
        if self.segment is not None:
            n = min(n, self.segment)
        out = self.data[self.pos:self.pos + n]
        self.pos += len(out)
        if not out:
            raise BlockingIOError
        return out

    def pending(self) -> int:
        return 0

    def fileno(self) -> int:
        return -1

    def close(self) -> None:
        pass

    def setblocking(self, flag: bool) -> None:
        pass


def connected(client: mqtt.Client, sock: Capture) -> mqtt.Client:
    """``client`` as paho holds a live connection, on ``sock``."""
    client._sock = sock                          # paho's state of a live connection
    client._state = mqtt._ConnectionState.MQTT_CS_CONNECTED
    return client



FAST = ClientConfig(reconnect_min_s=0.1, reconnect_max_s=0.5)


def subscribed(link: MqttLink, timeout_s: float = 10.0) -> None:
    """Read until the link's subscription is acknowledged (its ``opened`` event)."""
    end = time.monotonic() + timeout_s
    while not any(e.kind == "opened" for e in link.events) and time.monotonic() < end:
        assert not link.read(0.05)
    assert any(e.kind == "opened" for e in link.events)


#: What :class:`SlowToSmooth` takes over the smoothed estimates (s).
SLOW_SMOOTHED_S = 7.0


class SlowToSmooth(LivePredictor):
    """The station's predictor, taking :data:`SLOW_SMOOTHED_S` over the post-flight smoothed
    estimates: a prediction worker that is seconds behind at the hub's end (a busy machine,
    a CARP per sonde)."""

    def observe(self, u: Update) -> None:
        super().observe(u)
        if u.kind == UpdateKind.SMOOTHED:
            time.sleep(SLOW_SMOOTHED_S)
