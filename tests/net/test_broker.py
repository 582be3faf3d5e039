"""On a real Mosquitto (Debian's 2.0.11, started on a free loopback port - no mock broker):
a station's publisher across a broker killed and restarted, the secured deployment of
docs/network.md (its very script: TLS, a password per user, the ACL), and bad messages on
the hub's topics."""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import paho.mqtt.client as mqtt
import pytest
from paho.mqtt.packettypes import PacketTypes
from paho.mqtt.properties import Properties

from ground.net.codec import (
    FixMessage,
    Kind,
    decode,
    encode,
    hub_topic,
    sonde_topic,
)
from ground.net.hub import CoreSettings
from ground.net.loadgen import Replayer
from ground.net.node import HubNode, HubOptions
from ground.net.publish import Outgoing, Publisher
from ground.predict import PredictConfig
from ground.sonde import DEFAULT_SONDE
from protocol.epoch import Epoch
from protocol.links import parse_link
from protocol.links.mqtt import (
    BatchedClient,
    ClientConfig,
    ClientLoop,
    MqttAuth,
    MqttLink,
    new_client,
)
from protocol.links.spec import parse_mqtt
from tests.support.net import FAST, RADIOS, T0_UTC_S, SlowToSmooth, subscribed
from tools.broker import Broker

REPO = Path(__file__).resolve().parents[2]
def fix_out(station: str, seq: int, prefix: str = "chutewind") -> Outgoing:
    e = Epoch(time_utc_s=T0_UTC_S + 0.1 * seq, fix_mode=3, lat_deg=35.0, lon_deg=-79.0,
              alt_msl_m=1000.0 - seq)
    return Outgoing(sonde_topic(prefix, station, "1", Kind.FIX),
                    FixMessage.from_epoch(e, seq=seq, rx_s=time.time()), False)


def read_until(link: MqttLink, want: set[int], got: dict[int, int], timeout_s: float = 15.0
               ) -> None:
    """Read fix messages into ``got`` (seq -> times seen) until every one of ``want`` came."""
    end = time.monotonic() + timeout_s
    while not want <= set(got) and time.monotonic() < end:
        for ch in link.read(0.1):
            if ch.peer.endswith("/fix"):
                seq = decode(ch.data, Kind.FIX).seq
                got[seq] = got.get(seq, 0) + 1
    assert want <= set(got), f"missing {sorted(want - set(got))[:10]}"


def test_a_station_publishes_through_a_broker_killed_and_restarted(broker) -> None:
    spec = parse_mqtt(f"{broker.url}/chutewind")
    link = MqttLink(parse_mqtt(f"{broker.url}/chutewind/+/+/fix"), config=FAST)
    subscribed(link)
    pub = Publisher(spec, "hill", config=FAST)
    got: dict[int, int] = {}
    slowest = 0.0

    def offer(seqs: range) -> None:
        nonlocal slowest
        for seq in seqs:
            t = time.perf_counter()
            pub.offer(fix_out("hill", seq))
            slowest = max(slowest, time.perf_counter() - t)

    try:
        offer(range(1, 101))
        read_until(link, set(range(1, 101)), got)
        broker.kill()                        # SIGKILL: a crash, nothing saved
        time.sleep(0.3)
        offer(range(101, 201))               # the station goes on while the broker is down
        time.sleep(0.5)
        broker.start()                       # same port
        read_until(link, set(range(101, 201)), got)
        offer(range(201, 301))
        read_until(link, set(range(201, 301)), got)
    finally:
        stats = pub.close()
        link.close()
    assert set(got) == set(range(1, 301))    # nothing lost; QoS 1 may deliver twice
    assert stats["dropped"] == 0 and stats["refused"] == 0
    assert stats["connects"] >= 2 and stats["disconnects"] >= 1
    assert stats["published"] >= 300
    # every message accounted for, the station's presences (online on each connect,
    # offline at the end) with the rest
    assert stats["offered"] == 300 + stats["connects"] + 1
    assert stats["offered"] == sum(stats[k] for k in (
        "published", "refused", "dropped", "superseded", "queued", "unacked", "errors"))
    kinds = [e.kind for e in link.events]
    assert "lost" in kinds and "reopened" in kinds
    # offering never waited for the broker (its queue is a lock and a deque)
    assert slowest < 0.05, f"offer took {slowest * 1e3:.1f} ms"


#: A station process: its publisher connected, then waiting to be killed.
STATION_SCRIPT = """
import sys, time
from ground.net.publish import Publisher
from protocol.links.mqtt import ClientConfig
from protocol.links.spec import parse_mqtt
pub = Publisher(parse_mqtt(sys.argv[1]), "ridge", config=ClientConfig(reconnect_min_s=0.1))
while not pub.connected:
    time.sleep(0.02)
print("connected", flush=True)
time.sleep(60)
"""


def online_states(url: str, n: int, timeout_s: float = 10.0) -> list[bool]:
    """The first ``n`` ``online`` flags of station ridge a new subscriber reads (a retained
    one first)."""
    link = MqttLink(parse_mqtt(f"{url}/chutewind/+/online"), config=FAST)
    got: list[bool] = []
    end = time.monotonic() + timeout_s
    try:
        while len(got) < n and time.monotonic() < end:
            got += [decode(ch.data, Kind.ONLINE).online for ch in link.read(0.05)
                    if ch.peer == "chutewind/ridge/online"]
    finally:
        link.close()
    return got


def test_a_killed_station_is_said_offline_by_its_last_will(broker) -> None:
    p = subprocess.Popen([sys.executable, "-c", STATION_SCRIPT, f"{broker.url}/chutewind"],
                         stdout=subprocess.PIPE, text=True, cwd=REPO,
                         env=dict(os.environ, PYTHONPATH=str(REPO)))
    try:
        assert p.stdout is not None and p.stdout.readline().strip() == "connected"
        assert online_states(broker.url, 1) == [True]     # retained: the station is up
        p.kill()                                          # SIGKILL: no goodbye sent
        p.wait(10)
    finally:
        if p.poll() is None:
            p.kill()
    # the broker sent the last will, retained: a viewer arriving later reads it too
    deadline = time.monotonic() + 10.0
    while (states := online_states(broker.url, 1, 2.0)) != [False]:
        assert time.monotonic() < deadline, states


def test_a_full_queue_drops_the_oldest_and_counts(tmp_path) -> None:
    # no broker at all: the queue fills, the station carries on
    from protocol.ports import free_port

    spec = parse_mqtt(f"mqtt://127.0.0.1:{free_port()}/chutewind")
    pub = Publisher(spec, "hill", queue_messages=50, config=FAST)
    t = time.perf_counter()
    for seq in range(1, 201):
        pub.offer(fix_out("hill", seq))
    elapsed = time.perf_counter() - t
    stats = pub.close(timeout_s=0.2)
    assert stats["dropped"] == 150 and stats["queued"] == 50 and stats["published"] == 0
    assert elapsed < 0.5


# --- the secured deployment ---------------------------------------------------------------------
def docs_block(name: str) -> str:
    """The shell block of docs/network.md marked ``<!-- tested: NAME -->``."""
    text = (REPO / "docs" / "network.md").read_text(encoding="utf-8")
    m = re.search(rf"<!-- tested: {name} -->\s*```sh\n(.*?)```", text, re.S)
    assert m, f"docs/network.md has no block {name}"
    return m.group(1)


@pytest.fixture(scope="module")
def secured():
    from protocol.ports import free_port

    # a folder the broker's user (mosquitto) can reach, as /etc/mosquitto/chutewind is
    # (pytest's own are private to root)
    d = Path(tempfile.mkdtemp(prefix="chutewind-secured-"))
    d.chmod(0o755)
    port = free_port()
    env = dict(os.environ, DIR=str(d), BROKER="localhost", PORT=str(port), LISTEN="127.0.0.1",
               STATIONS="station-1 station-2", HUBS="hub-1", VIEWERS="viewer")
    out = subprocess.run(["bash", "-c", docs_block("secure-setup")], env=env, check=True,
                         capture_output=True, text=True, timeout=60)
    assert "broker ready" in out.stdout
    b = Broker(d / "run", port, host="127.0.0.1", config=d / "mosquitto.conf", tls=True)
    b.start()
    try:
        yield d, port
    finally:
        b.stop()
        shutil.rmtree(d, ignore_errors=True)


def login(d: Path, user: str) -> MqttAuth:
    return MqttAuth(username=user, password=(d / "clients" / f"{user}.password")
                    .read_text().strip(), ca_file=d / "ca.crt")


class Client:
    """A bare MQTT 5 client (for what no chutewind command does: publishing under another
    name), reporting every publish's reason code."""

    def __init__(self, url: str, auth: MqttAuth | None, wait_s: float = 5.0,
                 config: ClientConfig = FAST) -> None:
        self.codes: list[str] = []
        self.connected: str | None = None
        self.c = new_client(parse_mqtt(url), auth, f"test-{time.time_ns()}", config=config)
        self.c.on_connect = lambda c, u, f, rc, p: setattr(self, "connected", str(rc))
        self.c.on_publish = lambda c, u, mid, rc, p: self.codes.append(str(rc))
        self.loop = ClientLoop(self.c, parse_mqtt(url), config, connect_timeout_s=2.0)
        self.run(lambda: self.connected is not None, wait_s)

    def run(self, until, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while not until() and time.monotonic() < end:
            self.loop.run_once(0.02)

    def publish(self, topic: str, data: bytes, wait_s: float = 5.0) -> str:
        n = len(self.codes)
        self.c.publish(topic, data, qos=1)
        self.run(lambda: len(self.codes) > n, wait_s)
        return self.codes[n] if len(self.codes) > n else "no answer"

    def close(self) -> None:
        self.loop.close()


def test_the_documented_secured_broker_refuses_what_the_acl_forbids(secured) -> None:
    d, port = secured
    url = f"mqtts://localhost:{port}/chutewind"
    viewer = MqttLink(parse_mqtt(f"mqtts://localhost:{port}/chutewind/#"),
                      auth=login(d, "viewer"), config=FAST)
    st1 = Publisher(parse_mqtt(url), "station-1", auth=login(d, "station-1"), config=FAST)
    # station-1 logged in as itself but publishing as station-2: every message refused
    liar = Publisher(parse_mqtt(url), "station-2", auth=login(d, "station-1"), config=FAST)
    # the hub's own client (batched, over TLS): the broker's reason codes come through
    hub = Client(url, login(d, "hub-1"), config=dataclasses.replace(FAST, batched_io=True))
    assert isinstance(hub.c, BatchedClient)
    viewer_w = Client(url, login(d, "viewer"))
    try:
        topics: set[str] = set()
        end = time.monotonic() + 10
        while not any(e.kind == "opened" for e in viewer.events) and time.monotonic() < end:
            topics |= {c.peer for c in viewer.read(0.05)}
        assert any(e.kind == "opened" for e in viewer.events)
        st1.offer(fix_out("station-1", 1))
        liar.offer(fix_out("station-2", 1))
        end = time.monotonic() + 10
        while time.monotonic() < end and (st1.stats()["published"] < 2
                                          or liar.stats()["refused"] < 1):
            topics |= {c.peer for c in viewer.read(0.1)}
        assert hub.connected == "Success" and viewer_w.connected == "Success"
        # a hub writes its products; a viewer writes nothing; a hub cannot pose as a station
        assert hub.publish(hub_topic("chutewind", "1", Kind.STATUS), b"{}") == "Success"
        assert hub.publish(sonde_topic("chutewind", "station-1", "1", Kind.FIX),
                           encode(fix_out("x", 9).msg)) == "Not authorized"
        assert viewer_w.publish(sonde_topic("chutewind", "viewer", "1", Kind.FIX),
                                b"{}") == "Not authorized"
        end = time.monotonic() + 2
        while time.monotonic() < end:
            topics |= {c.peer for c in viewer.read(0.1)}
    finally:
        s1, sl = st1.close(), liar.close()
        hub.close()
        viewer_w.close()
        viewer.close()
    assert s1["refused"] == 0 and s1["published"] >= 2          # its fix and its presence
    assert sl["refused"] >= 1 and "Not authorized" in sl["last_error"]
    assert "chutewind/station-1/1/fix" in topics and "chutewind/station-1/online" in topics
    assert "chutewind/hub/1/status" in topics
    assert not any(t.startswith(("chutewind/station-2/", "chutewind/viewer/")) for t in topics)


def test_the_secured_broker_refuses_a_wrong_password_and_plain_tcp(secured) -> None:
    d, port = secured
    # the clients' passwords are in clear text: for the broker's administrator only
    modes = {p.name: p.stat().st_mode & 0o777 for p in (d / "clients").iterdir()}
    assert modes and set(modes.values()) == {0o600}, modes
    bad = Client(f"mqtts://localhost:{port}/chutewind",
                 MqttAuth(username="station-1", password="guess", ca_file=d / "ca.crt"))
    assert bad.connected in ("Not authorized", "Bad user name or password")
    bad.close()
    plain = Client(f"mqtt://localhost:{port}/chutewind", login(d, "station-1"), wait_s=1.5)
    assert plain.connected is None                 # no TLS, no MQTT session
    plain.close()


# --- bad messages at the hub --------------------------------------------------------------------
def test_the_hub_counts_malformed_and_oversized_messages_and_carries_on(broker, tmp_path
                                                                        ) -> None:
    url = f"{broker.url}/chutewind"
    node = HubNode(parse_mqtt(url), CoreSettings(), HubOptions(name="h", flight_dir=tmp_path))
    th = threading.Thread(target=node.run, daemon=True)
    th.start()
    try:
        c = Client(url, None)
        end = time.monotonic() + 10
        while node._since_s is None and time.monotonic() < end:
            time.sleep(0.02)
        topic = sonde_topic("chutewind", "x", "1", Kind.FIX)
        codes = [c.publish(topic, p) for p in (
            b"not json", b"\xff\xfe\x00", b'{"v":2,"k":"fix"}', b'{"v":1,"k":"fix","seq":1}',
            b"{" * 5000)]                     # over a fix's 1 KiB: oversized at the hub
        assert codes == ["Success"] * 5
        # over the broker's message_size_limit: refused there, forwarded to no one (paho 2.2
        # cannot parse Mosquitto 2.0.11's refusal and resends it for ever: its own client)
        big = Client(url, None)
        assert big.publish(topic, b"x" * 300_000, wait_s=1.0) != "Success"
        big.close()
        assert c.publish("chutewind/x/1/2/fix", b"{}") == "No matching subscribers"
        assert c.publish(topic, encode(fix_out("x", 1).msg)) == "Success"
        end = time.monotonic() + 10
        while node.core.counters["fixes_in"] < 1 and time.monotonic() < end:
            time.sleep(0.02)
        c.close()
    finally:
        node.request_stop()
        th.join(20)
    cnt = node.core.counters
    assert (cnt["malformed"], cnt["oversized"], cnt["fixes_in"]) == (4, 1, 1)
    assert node.core.merges["1"].counters["fixes"] == 1
    assert not th.is_alive() and node.result.stopped_by == "interrupted"


def run_hub_over(node: HubNode, url: str, part: list, *, speed: float) -> None:
    """Run ``node`` in a thread, replay ``part`` into the broker once it listens, wait until
    it has read every copy, stop it (its end: finishing the sondes) and wait for that."""
    th = threading.Thread(target=node.run, daemon=True)
    th.start()
    try:
        end = time.monotonic() + 20
        while node._since_s is None and time.monotonic() < end:
            time.sleep(0.02)
        rep = Replayer(parse_mqtt(url), sorted(RADIOS), speed=speed)
        assert rep.connect()
        assert rep.run(part, timeout_s=20.0).acked == len(part)
        rep.close()
        end = time.monotonic() + 20
        while node.core.counters["fixes_in"] < len(part) and time.monotonic() < end:
            time.sleep(0.02)
    finally:
        node.request_stop()
        th.join(60)
    assert not th.is_alive()


def test_a_hub_waiting_seconds_for_its_predictions_at_the_end_keeps_its_connection(
        broker, recorded, tmp_path, monkeypatch) -> None:
    """At its end a hub waits for its prediction worker (``PredictionWorker.sync``); a
    worker seconds behind - here 3 s over the smoothed estimates, twice the broker's 1.5
    keepalives of this hub - must not get the hub disconnected by the broker (which then
    sends its last will) and its final products lost: the retained profile is the smoothed
    one, the retained prediction the worker's last, and the broker dropped no one."""
    import ground.net.node as node_mod

    monkeypatch.setattr(node_mod, "HUB_CLIENT",
                        dataclasses.replace(node_mod.HUB_CLIENT, keepalive_s=1))
    url = f"{broker.url}/chutewind"
    make = functools.partial(SlowToSmooth, DEFAULT_SONDE, ground_msl_m=0.0,
                             config=PredictConfig(min_interval_s=10.0))
    node = HubNode(parse_mqtt(url), CoreSettings(ground_msl_m=0.0, make_predictor=make),
                   HubOptions(name="h", flight_dir=tmp_path))
    # the first sonde released and descending, not landed: smoothed at the hub's end
    part = [r for r in recorded if r.t_s < T0_UTC_S + 45.0 and r.topic.endswith("/1/fix")]
    run_hub_over(node, url, part, speed=100.0)
    assert "exceeded timeout" not in broker.log_path.read_text()
    final = json.loads((tmp_path / "1" / "summary.json").read_text())
    assert final["sondes"][0]["wind"]["smoothed"]
    got: dict[str, bytes] = {}
    watch = MqttLink(parse_mqtt(f"{url}/hub/1/+"), config=FAST)
    try:
        end = time.monotonic() + 10
        while len(got) < 3 and time.monotonic() < end:
            got.update((ch.peer.rsplit("/", 1)[1], ch.data) for ch in watch.read(0.1))
    finally:
        watch.close()
    assert decode(got["profile"], Kind.PROFILE).smoothed
    assert decode(got["prediction"], Kind.PREDICTION) == node.core.prediction_message("1")


def test_a_link_source_reads_stations_fixes_as_epochs(broker) -> None:
    from ground.station import Station

    pub = Publisher(parse_mqtt(f"{broker.url}/chutewind"), "hill", config=FAST)
    link = parse_link(f"{broker.url}/chutewind")          # a prefix: its +/+/fix
    src = MqttLink(link, config=FAST)
    st = Station(max_streams=4096)
    subscribed(src)
    try:
        for seq in range(1, 21):
            pub.offer(fix_out("hill", seq))
        end = time.monotonic() + 10
        while (not st.sondes or st.sondes["1"].track.counters["fixes"] < 20) \
                and time.monotonic() < end:
            for ch in src.read(0.1):
                st.feed(ch)
    finally:
        pub.close()
        src.close()
    s = st.sondes["1"]
    assert s.kind == "net" and s.track.counters["fixes"] == 20
    assert s.peers == ["chutewind/hill/1/fix"]


def test_a_client_whose_broker_is_not_there_says_so_once(caplog) -> None:
    """A wrong address or a broker not started: the link (as the station's publisher and
    the hub, one ClientLoop each) warns once that it cannot connect, and keeps trying."""
    from protocol.ports import free_port

    url = f"mqtt://127.0.0.1:{free_port()}/chutewind"          # nobody listens there
    caplog.set_level(logging.WARNING, logger="protocol.links")
    link = MqttLink(parse_mqtt(url), config=FAST)
    try:
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            assert not link.read(0.1)
        attempts = link._loop.attempts
    finally:
        link.close()
    said = [r.getMessage() for r in caplog.records if "cannot connect" in r.getMessage()]
    assert attempts >= 3 and len(said) == 1, (attempts, said)
    assert said[0].startswith(f"cannot connect to {url}: ") and "retrying" in said[0]


def test_mqtt_and_mqtts_urls() -> None:
    assert parse_link("mqtt://h/x").topic_filter == "x/+/+/fix"
    with pytest.raises(ValueError, match="no password in the URL"):
        parse_link("mqtts://user:secret@h:8883/chutewind")
    assert mqtt.MQTTv5 == 5


def test_a_batched_client_gets_every_message_and_paho_s_properties(broker) -> None:
    """The hub's client (:class:`BatchedClient`: block reads, acknowledgements held to the
    end of a batch, lean properties) on Mosquitto: 400 QoS 1 messages from a plain paho
    client all come, once and in order - more than the broker's window of 100
    unacknowledged messages, so its acknowledgements went out - and the MQTT 5 properties of
    one are what paho's own ``Properties`` makes of them (the reference)."""
    url = f"{broker.url}/t"
    spec = parse_mqtt(url)
    cfg = dataclasses.replace(FAST, batched_io=True)
    got: list[tuple[bytes, Properties]] = []
    ready: list[int] = []
    sub = new_client(spec, None, f"test-sub-{time.time_ns()}", config=cfg)
    assert isinstance(sub, BatchedClient)
    sub.on_connect = lambda c, u, f, rc, p: c.subscribe("t/#", qos=1)
    sub.on_subscribe = lambda *a: ready.append(1)
    sub.on_message = lambda c, u, m: got.append((m.payload, m.properties))
    loop = ClientLoop(sub, spec, cfg, connect_timeout_s=2.0)
    pub = Client(url, None)
    try:
        end = time.monotonic() + 10
        while not ready and time.monotonic() < end:
            loop.run_once(0.02)
        assert ready
        props = Properties(PacketTypes.PUBLISH)
        props.UserProperty = ("station", "north")
        props.UserProperty = ("v", "1")
        props.MessageExpiryInterval = 30
        props.ContentType = "application/json"
        pub.c.publish("t/first", b"first", qos=1, properties=props)
        for i in range(400):
            pub.c.publish("t/next", b"%d" % i, qos=1)
        end = time.monotonic() + 20
        while (len(got) < 401 or len(pub.codes) < 401) and time.monotonic() < end:
            pub.loop.run_once(0.0)
            loop.run_once(0.01)
        assert [p for p, _ in got] == [b"first"] + [b"%d" % i for i in range(400)]
        assert pub.codes == ["Success"] * 401
        reference = Properties(PacketTypes.PUBLISH)
        reference.unpack(props.pack())
        assert got[0][1].json() == reference.json() == props.json()
        assert got[1][1].json() == Properties(PacketTypes.PUBLISH).json() == {}
    finally:
        pub.close()
        loop.close()


def short_hub_keepalive(monkeypatch) -> None:
    """The hub's keepalive 2 s (Mosquitto drops it after more than 3 s of silence)."""
    import ground.net.node as node_mod

    monkeypatch.setattr(node_mod, "HUB_CLIENT",
                        dataclasses.replace(node_mod.HUB_CLIENT, keepalive_s=2))


def assert_kept_its_connection(node: HubNode, broker) -> None:
    """Both sondes served, and the broker never dropped the hub for its keepalive."""
    assert sorted(node.core.cores) == ["1", "2"]
    assert "exceeded timeout" not in broker.log_path.read_text()
    assert node.counters["disconnects"] <= 1          # its own at the very end


def test_a_hub_waiting_seconds_for_one_sonde_s_smoothing_keeps_its_connection(
        broker, recorded, tmp_path, monkeypatch) -> None:
    """One sonde's end can itself take longer than the broker's 1.5 keepalives of the hub:
    its smoothing (post-flight, in the hub's smoothing process) of a long flight, waited for
    at the end. Here each sonde's smoothing takes 4 s in the executor (a thread, so the
    test can slow it), more than the 3 s Mosquitto allows this hub (keepalive 2 s): the
    hub serves its connection while it waits, the broker drops no one, and both sondes end
    smoothed."""
    from concurrent.futures import ThreadPoolExecutor

    import ground.station as station_mod

    short_hub_keepalive(monkeypatch)
    real_job = station_mod._smooth_job

    def slow_job(*args: object) -> object:
        time.sleep(4.0)
        return real_job(*args)
    monkeypatch.setattr(station_mod, "_smooth_job", slow_job)
    url = f"{broker.url}/chutewind"
    with ThreadPoolExecutor(1) as pool:
        node = HubNode(parse_mqtt(url), CoreSettings(ground_msl_m=0.0, executor=pool),
                       HubOptions(name="h", flight_dir=tmp_path))
        run_hub_over(node, url, recorded, speed=200.0)
    assert_kept_its_connection(node, broker)
    for sonde in ("1", "2"):
        entry = json.loads((tmp_path / sonde / "summary.json").read_text())["sondes"][0]
        assert entry["wind"]["smoothed"], entry


def test_a_hub_finishing_its_sondes_for_seconds_keeps_its_connection(
        broker, recorded, tmp_path, monkeypatch) -> None:
    """At its end a hub finishes every sonde it serves (the smoother, the final products):
    in the 100-sonde benchmark that took seconds, and Mosquitto dropped the silent hub for
    its keepalive ('exceeded timeout') and sent its last will. Here each of the two sondes
    takes 2.4 s to finish, together longer than the broker's 1.5 keepalives of this hub (2 s;
    Mosquitto counts whole seconds: more than 3 s) and each shorter: the broker drops no
    one, and both sondes' final products are written and published."""
    from ground.station import Station

    short_hub_keepalive(monkeypatch)
    real_finish = Station.finish

    def slow_finish(self: Station, *args: object, **kwargs: object) -> object:
        time.sleep(2.4)
        return real_finish(self, *args, **kwargs)
    monkeypatch.setattr(Station, "finish", slow_finish)
    url = f"{broker.url}/chutewind"
    node = HubNode(parse_mqtt(url), CoreSettings(ground_msl_m=0.0),
                   HubOptions(name="h", flight_dir=tmp_path))
    run_hub_over(node, url, recorded, speed=200.0)
    assert_kept_its_connection(node, broker)
    for sonde in ("1", "2"):
        assert json.loads((tmp_path / sonde / "summary.json").read_text())["sondes"]
    got: dict[str, bytes] = {}
    watch = MqttLink(parse_mqtt(f"{url}/hub/+/profile"), config=FAST)
    try:
        end = time.monotonic() + 10
        while len(got) < 2 and time.monotonic() < end:
            got.update((ch.peer.split("/")[2], ch.data) for ch in watch.read(0.1))
    finally:
        watch.close()
    assert sorted(got) == ["1", "2"]
