"""The hub's client reads a PUBLISH itself (``protocol.links.mqtt.BatchedClient``): the same
messages and the same acknowledgements as paho's own reader, whatever the stream holds."""

from __future__ import annotations

import logging
from typing import Any

import paho.mqtt.client as mqtt
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from paho.mqtt.packettypes import PacketTypes
from paho.mqtt.properties import Properties

from protocol.links.mqtt import BatchedClient, ClientConfig, ClientLoop, new_client
from protocol.links.spec import parse_mqtt
from tests.support.net import Capture, connected

topics = st.text(st.characters(min_codepoint=33, max_codepoint=0x2FFF,
                               blacklist_characters="#+\x00"), min_size=1, max_size=60)

#: Odd PUBLISH packets (MQTT 5 section 3.3), each with whether paho 2.2 drops the connection
#: for it: a topic longer than the packet (a protocol error); packet identifier 0 at QoS 1,
#: an empty topic without a topic alias, a topic that is not UTF-8 (paho delivers them).
ODD = [(bytes((0x32, 6, 0, 9)) + b"ab" + bytes((0, 1)), True),
       (bytes((0x32, 7, 0, 1)) + b"a" + bytes((0, 0, 0)) + b"x", False),
       (bytes((0x30, 4, 0, 0, 0)) + b"x", False),
       (bytes((0x30, 5, 0, 2)) + b"\xff\xfe" + bytes((0,)), False)]


@st.composite
def publishes(draw: st.DrawFn) -> tuple[bytes, int, int]:
    """A PUBLISH as paho's own ``publish`` frames it (MQTT 5), whether paho must read it
    itself (QoS 2, or properties), and whether it is delivered on arrival (QoS 2 waits for
    its PUBREL); the DUP flag set on some."""
    qos = draw(st.sampled_from([0, 1, 1, 1, 2]))
    props = None
    if draw(st.booleans()) and draw(st.booleans()):
        props = Properties(PacketTypes.PUBLISH)
        props.UserProperty = ("station", draw(topics))
        if draw(st.booleans()):
            props.ContentType = "application/json"
    sock = Capture()
    pub = connected(mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5), sock)
    pub._last_mid = draw(st.integers(0, 65534))
    pub.publish(draw(topics), draw(st.binary(max_size=300) | st.binary(min_size=120,
                                                                        max_size=20_000)),
                qos=qos, retain=draw(st.booleans()), properties=props)
    pkt = bytearray(sock.sent)
    if qos and draw(st.booleans()):
        pkt[0] |= 0x08                                   # a redelivery
    return bytes(pkt), int(qos == 2 or props is not None), int(qos < 2)


def _read(client: mqtt.Client, data: bytes, segment: int) -> tuple[list, bytes, list]:
    """Everything ``client`` makes of ``data`` served ``segment`` bytes at a time: the
    messages, the bytes it sent back, the return codes of its reads."""
    got: list[tuple[Any, ...]] = []
    client.on_message = lambda c, u, m: got.append(
        (m._topic, bytes(m.payload), m.qos, m.mid, m.dup, m.retain,
         m.properties.json() if m.properties is not None else None))
    sock = Capture(data, segment=segment)
    connected(client, sock)
    rcs = []
    for _ in range(4 * len(data) + 10):
        if client._sock is None or sock.pos >= len(data) and not (
                isinstance(client, BatchedClient) and client.buffered()):
            break
        rcs.append(client.loop_read())
        if isinstance(client, BatchedClient):
            client.flush()
    return got, bytes(sock.sent), rcs


@settings(max_examples=80, deadline=None)
@given(packets=st.lists(publishes(), min_size=1, max_size=12),
       tail=st.sampled_from([None, *range(len(ODD))]),
       segment=st.sampled_from([1, 3, 7, 64, 1000, 65_536]))
@example(packets=[(bytes((0x30, 4, 0, 1)) + b"a" + bytes((0,)), 0, 1)], tail=None,
         segment=65_536)
def test_the_batched_client_reads_what_paho_reads(packets: list[tuple[bytes, int, int]],
                                                   tail: int | None, segment: int) -> None:
    """Reference: paho-mqtt 2.2's ``Client`` reading the same bytes (its ``_handle_publish``:
    the message to ``on_message``, a PUBACK at QoS 1, PUBREC at QoS 2): the same messages -
    topic, payload, QoS, packet identifier, DUP, RETAIN, properties - in the same order, the
    same bytes sent back, the same outcome of an odd packet at the end (:data:`ODD`: the
    connection dropped or the message delivered), however the stream is split. The batched
    client hands paho only the packets it must read itself (QoS 2, properties, the odd
    ones, and a packet split between two reads), so its own path is what ran."""
    odd, dropped = ODD[tail] if tail is not None else (b"", False)
    data = b"".join(p for p, _, _ in packets) + odd
    ref = _read(mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5), data,
                segment)
    batched = BatchedClient(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5)
    by_paho: list[int] = []
    own = batched._handle_publish

    def counted() -> mqtt.MQTTErrorCode:
        by_paho.append(1)
        return own()
    batched._handle_publish = counted                    # type: ignore[method-assign]
    got, sent, rcs = _read(batched, data, segment)
    assert got == ref[0]
    assert sent == ref[1]
    assert (batched._sock is None) == dropped
    assert [rc for rc in rcs if rc] == [rc for rc in ref[2] if rc]
    assert len(got) == sum(d for _, _, d in packets) + (tail is not None and not dropped)
    must = sum(m for _, m, _ in packets) + (tail is not None)
    if segment >= len(data):
        assert len(by_paho) == must
    else:                       # a packet split over two reads is paho's to put together
        assert must <= len(by_paho) <= len(packets) + (tail is not None)


def test_a_client_with_paho_s_logging_or_manual_acks_is_read_by_paho() -> None:
    """What the batched client's own path does not do - paho's debug log of every packet,
    acknowledgements left to the application - it leaves to paho: the message still comes,
    and with manual acknowledgements no PUBACK goes out until ``ack``."""
    pkt = bytes((0x32, 8, 0, 1)) + b"a" + bytes((0, 7, 0)) + b"xy"
    logged: list[str] = []
    for setup in ("log", "manual"):
        c = BatchedClient(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5)
        if setup == "log":
            c.on_log = lambda cl, u, level, buf: logged.append(buf)
        else:
            c.manual_ack_set(True)
        got, sent, _ = _read(c, pkt, 65_536)
        assert [(t, p, q, mid) for t, p, q, mid, *_ in got] == [(b"a", b"xy", 1, 7)]
        if setup == "log":
            assert sent == bytes((0x40, 2, 0, 7))
            assert any("Received PUBLISH" in line for line in logged)
        else:
            assert sent == b""
            c.ack(7, 1)
            c.flush()
            assert c._sock.sent == bytes((0x40, 2, 0, 7))


def test_callbacks_per_topic_filter_and_swallowed_exceptions_stay_paho_s() -> None:
    """``message_callback_add`` (paho's callbacks per topic filter) and
    ``suppress_exceptions`` through the batched client's own reading: a message on a
    filtered topic goes to its callback, another to ``on_message``; an exception of a
    callback is raised (paho's default) or swallowed (``suppress_exceptions``)."""
    a = bytes((0x32, 8, 0, 1)) + b"a" + bytes((0, 7, 0)) + b"xy"
    b = bytes((0x32, 8, 0, 1)) + b"b" + bytes((0, 8, 0)) + b"zz"
    c = BatchedClient(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5)
    filtered: list[bytes] = []
    c.message_callback_add("a", lambda cl, u, m: filtered.append(m.payload))
    got, sent, _ = _read(c, a + b, 65_536)
    assert filtered == [b"xy"] and [m[1] for m in got] == [b"zz"]
    assert sent == bytes((0x40, 2, 0, 7, 0x40, 2, 0, 8))

    def fail(cl: Any, u: Any, m: Any) -> None:
        raise RuntimeError(m.payload)
    for suppress in (False, True):
        c = BatchedClient(mqtt.CallbackAPIVersion.VERSION2, protocol=mqtt.MQTTv5)
        c.suppress_exceptions = suppress
        c.on_message = fail
        connected(c, Capture(a))
        if suppress:
            assert c.loop_read() == mqtt.MQTTErrorCode.MQTT_ERR_SUCCESS
        else:
            with pytest.raises(RuntimeError, match="xy"):
                c.loop_read()


def test_an_error_in_a_callback_is_logged_and_counted_not_lost(caplog) -> None:
    """paho swallows a callback's exception under ``suppress_exceptions`` (as every client
    of ``new_client`` is set) and logs it only to a logger of its own, none by default: the
    loop logs it with its traceback and counts it, and the next message is still read."""
    spec = parse_mqtt("mqtt://127.0.0.1:1/t")
    c = new_client(spec, None, "test-errors", config=ClientConfig(batched_io=True))
    assert isinstance(c, BatchedClient) and c.suppress_exceptions
    seen: list[bytes] = []

    def on_message(cl: Any, u: Any, m: Any) -> None:
        if m.payload == b"bad":
            raise ValueError("a bug in the application")
        seen.append(m.payload)
    c.on_message = on_message
    loop = ClientLoop(c, spec)
    try:
        bad = bytes((0x32, 9, 0, 1)) + b"a" + bytes((0, 7, 0)) + b"bad"
        good = bytes((0x32, 10, 0, 1)) + b"a" + bytes((0, 8, 0)) + b"good"
        connected(c, Capture(bad + good))
        with caplog.at_level(logging.ERROR, logger="protocol.links"):
            for _ in range(2):
                assert c.loop_read() == mqtt.MQTTErrorCode.MQTT_ERR_SUCCESS
        assert seen == [b"good"] and loop.callback_errors == 1
        assert "error in on_message" in caplog.text and "a bug in the application" in caplog.text
        c.flush()
        assert c._sock.sent == bytes((0x40, 2, 0, 7, 0x40, 2, 0, 8))   # both acknowledged
    finally:
        c._sock = None
        loop.close()
