"""The load generator's own framing of a fix message (``ground.net.loadgen``): the packet
paho makes, read back by paho, and a replay through a real Mosquitto that loses nothing and
never has more unacknowledged than the broker allows."""

from __future__ import annotations

import time
from typing import Any

import paho.mqtt.client as mqtt
from hypothesis import given, settings
from hypothesis import strategies as st

from ground.net.loadgen import ReplayClient, Replayer, publish_packet
from protocol.links.mqtt import MqttLink
from protocol.links.spec import parse_mqtt
from tests.support.net import FAST, RADIOS, Capture, connected, subscribed

topics = st.text(st.characters(min_codepoint=33, max_codepoint=0x2FFF,
                               blacklist_characters="#+\x00"), min_size=1, max_size=300)


@settings(max_examples=60, deadline=None)
@given(topic=topics, payload=st.binary(max_size=20_000) | st.binary(min_size=16_380,
                                                                   max_size=16_400),
       mid=st.integers(1, 65535))
def test_a_fix_message_is_the_packet_paho_makes_and_paho_reads_it_back(
        topic: str, payload: bytes, mid: int) -> None:
    """Reference: paho-mqtt 2.2's own ``publish`` (MQTT 5, QoS 1, no properties) of the same
    topic and payload with the same packet identifier, byte for byte - remaining lengths of
    one to three bytes (16,383 is the largest of two) - and paho's reader gives back the
    topic, payload, QoS, identifier and no properties."""
    ours = publish_packet(topic.encode(), mid, payload)
    sock = Capture()
    paho = connected(mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5),
                      sock)
    paho._last_mid = mid - 1
    assert paho.publish(topic, payload, qos=1).mid == mid
    assert bytes(sock.sent) == ours
    got: list[mqtt.MQTTMessage] = []
    reader = connected(mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5),
                        Capture(ours))
    reader.on_message = lambda c, u, m: got.append(m)
    reader.loop_read()
    (m,) = got
    assert (m.topic, m.payload, m.qos, m.mid, m.retain) == (topic, payload, 1, mid, False)
    assert m.properties.json() == {}


def test_our_acknowledgements_call_on_publish_and_paho_keeps_its_own() -> None:
    """PUBACKs read as paho would report them: ours (a success, and 0x10 'no matching
    subscribers', MQTT 5 table 3-4) to ``on_publish`` with their reason code and out of the
    window; one for a message paho sent itself (a presence) is paho's to report."""
    sock = Capture()
    c = connected(ReplayClient(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5), sock)
    seen: list[tuple[int, str]] = []
    c.on_publish = lambda cl, u, mid, rc, p: seen.append((mid, str(rc)))
    c.publish_fix(b"t/a", b"1")
    c.publish_fix(b"t/b", b"2")
    own = c.publish("t/presence", b"p", qos=1).mid
    c.flush()
    ours = sorted(c.inflight)
    assert len(ours) == 2 and own not in ours
    sock.data = (bytes((0x40, 2)) + ours[0].to_bytes(2, "big")
                 + bytes((0x40, 3)) + ours[1].to_bytes(2, "big") + b"\x10"
                 + bytes((0x40, 2)) + own.to_bytes(2, "big"))
    for _ in range(3):
        c.loop_read()
    assert seen == [(ours[0], "Success"), (ours[1], "No matching subscribers"),
                    (own, "Success")]
    assert not c.inflight


def test_a_replay_through_mosquitto_loses_nothing_within_the_receive_maximum(
        broker, recorded, monkeypatch) -> None:
    """Every recorded message of three stations reaches a subscriber once, its payload the
    recording's with the send time in it, in each station's order; the broker acknowledged
    every one, and with a receive maximum of 5 (as a broker's CONNACK may say) no client ever
    had more than 5 unacknowledged - the rest waited and went as acknowledgements came."""
    url = f"{broker.url}/chutewind"
    part = recorded[:600]
    watch = MqttLink(parse_mqtt(f"{url}/+/+/fix"), config=FAST)
    peak: list[int] = []
    real_send = ReplayClient._send_fix

    def counted(self: ReplayClient, topic: bytes, payload: bytes) -> Any:
        real_send(self, topic, payload)
        peak.append(len(self.inflight))
    monkeypatch.setattr(ReplayClient, "_send_fix", counted)
    try:
        subscribed(watch)
        rep = Replayer(parse_mqtt(url), sorted(RADIOS), speed=1e6)    # all due at once
        assert rep.connect()
        for lp in rep.loops.values():
            lp.client.receive_max = 5
        stats = rep.run(part, timeout_s=20.0)
        rep.close()
        got = []
        end = time.monotonic() + 20
        while len(got) < len(part) and time.monotonic() < end:
            got += watch.read(0.1)
    finally:
        watch.close()
    assert (stats.sent, stats.acked, stats.refused) == (len(part), len(part), 0)
    assert len(peak) == len(part) and max(peak) == 5
    assert len(got) == len(part)
    for name in RADIOS:
        sent = [r for r in part if r.station == name]
        heard = [ch for ch in got if ch.peer.split("/")[1] == name]
        assert [ch.peer for ch in heard] == [r.topic for r in sent]
        for r, ch in zip(sent, heard, strict=True):
            assert ch.data.startswith(r.head) and ch.data.endswith(r.tail)
            float(ch.data[len(r.head):len(ch.data) - len(r.tail)])     # the send time
