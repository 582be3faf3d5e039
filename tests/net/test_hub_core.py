"""The hub's core without a broker: merging (duplicates, late and redelivered copies,
conflicts), gaps filled by the other stations, products that depend only on the receptions,
and a sonde handed from a dead hub to a live one."""

from __future__ import annotations

import dataclasses
import json
import random
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground.net.codec import (
    FixMessage,
    Kind,
    OnlineMessage,
    StatusMessage,
    encode,
    hub_presence_topic,
    sonde_topic,
)
from ground.net.hub import FILTER_SLICE, CoreSettings, HubCore, owner
from ground.net.merge import SondeMerge, Verdict
from ground.net.node import BEHIND_S, HUB_EXPIRY_S, HubNode, HubOptions
from ground.predict import LivePredictor, PredictConfig
from ground.products import json_text
from ground.sonde import DEFAULT_SONDE
from protocol.epoch import Epoch
from protocol.links.spec import parse_mqtt
from tests.support.net import T0_UTC_S, messages


def settings_core() -> CoreSettings:
    return CoreSettings(ground_msl_m=0.0, make_predictor=lambda: LivePredictor(
        DEFAULT_SONDE, ground_msl_m=0.0, config=PredictConfig(min_interval_s=10.0)))


def run_hub(msgs, name: str = "solo", hubs: dict[str, float] | None = None,
            die: tuple[int, str] | None = None) -> HubCore:
    """A core fed ``msgs`` (in that order); ``hubs`` the other live hubs (name -> since);
    ``die``: (at message i, the hub whose last will comes then)."""
    core = HubCore(name, "chutewind", settings_core())
    core.set_listening(T0_UTC_S - 100.0)
    for h, since in (hubs or {}).items():
        core.receive(hub_presence_topic("chutewind", h),
                     encode(OnlineMessage(online=True, since_s=since)))
    for i, (topic, payload) in enumerate(msgs):
        if die is not None and i == die[0]:
            core.receive(hub_presence_topic("chutewind", die[1]),
                         encode(OnlineMessage(online=False)))
        core.receive(topic, payload)
        while core.step():
            pass
        while core.predictions_due():
            core.predict_next()
    core.finish()
    return core


def products(core: HubCore) -> dict[str, tuple[str, str]]:
    """Per owned sonde: its summary JSON text and its profile rows."""
    return {s: (json_text(core.summary(s)), repr(core.profile(s))) for s in core.cores}


@pytest.fixture(scope="module")
def solo(recorded) -> HubCore:
    return run_hub(messages(recorded))


def test_the_same_fix_from_three_stations_counts_once_and_fills_each_ones_gaps(
        recorded, solo) -> None:
    assert sorted(solo.cores) == ["1", "2"]
    # the reference: the recorded messages themselves, fix times per sonde and station
    times: dict[str, dict[str, set]] = {}
    for r in recorded:
        _, station, sonde, _ = r.topic.split("/")
        t = json.loads(r.payload(r.t_s))["time_utc_s"]
        times.setdefault(sonde, {}).setdefault(station, set()).add(t)
    for sonde in ("1", "2"):
        m = solo.summary(sonde)["merge"]
        st = m["stations"]
        # east lost 30 s of the descent (its outage): its own fixes have a gap there, the
        # merged ones none
        assert st["east"]["gaps"] >= 1 and st["east"]["longest_gap_s"] >= 25.0
        assert m["gaps"] == 0
        # every fix counts once: the merged fixes are the union of the stations'
        assert m["fixes"] == len(set().union(*times[sonde].values()))
        assert {k: v["fixes"] for k, v in st.items()} == {
            k: len(v) for k, v in times[sonde].items()}
        assert m["copies"] == sum(len(v) for v in times[sonde].values())
        assert m["duplicates"] == m["copies"] - m["fixes"] - m["conflicts"]
        track = solo.summary(sonde)["sondes"][0]["track"]
        assert track["gaps"] == 0
        assert solo.summary(sonde)["sondes"][0]["landed"] is not None
    # south lags 3 s: many of its copies came after a newer fix had been read ...
    assert solo.counters["late"] > 0 or solo.counters["duplicate"] > 0
    # ... and its copies are duplicates of what north and east had already given
    assert solo.counters["duplicate"] > 0


def test_products_depend_on_the_receptions_not_their_order(recorded, solo) -> None:
    msgs = messages(recorded)
    random.Random(7).shuffle(msgs)
    shuffled = run_hub(msgs)
    assert shuffled.counters["reruns"] >= 1        # read out of order, then run again in order
    assert shuffled.behind() == 0
    assert products(shuffled) == products(solo)


def test_copies_taken_by_their_fields_text_merge_as_decoded_ones(recorded, solo) -> None:
    """The same receptions with every payload re-spaced (valid JSON that ``split_fix`` leaves
    to the full decoder): the same verdicts, merge and products as the hub that took the
    copies of merged fixes by their wire text."""
    slow = run_hub([(t, json.dumps(json.loads(p)).encode()) for t, p in messages(recorded)])
    assert solo.counters["duplicate"] > 0
    assert slow.counters == solo.counters
    assert products(slow) == products(solo)


def test_a_dead_hubs_sondes_go_to_the_live_one_and_end_the_same(recorded, solo) -> None:
    msgs = messages(recorded)
    hubs = {"hub-a": T0_UTC_S - 200.0, "hub-b": T0_UTC_S - 150.0}
    mine = {s: owner(s, hubs) for s in ("1", "2")}
    assert len(set(mine.values())) == 2, "the two sondes on two hubs (rendezvous hashing)"
    dead = mine["1"]
    live = mine["2"]
    half = len(msgs) // 2
    a = run_hub(msgs[:half], dead, {live: hubs[live]})
    assert sorted(a.cores) == ["1"]
    b = run_hub(msgs, live, {dead: hubs[dead]}, die=(half, dead))
    assert ("1", "taken") in b.takeovers
    assert sorted(b.cores) == ["1", "2"]
    # until then the live hub only kept sonde 1's copies (parked), merged when it took it
    assert b.counters["parked"] > 0 and b.behind() == 0
    assert b.counters["fixes_in"] == solo.counters["fixes_in"]
    assert products(b) == products(solo)


def test_a_release_backlog_is_filtered_between_the_messages_and_ends_the_same(
        recorded, solo) -> None:
    """The node calls ``step()`` once per pass of its loop. A release's backlog (the fixes
    since the release, waiting for the filter when the release is seen: 6 epochs of these
    drops) is taken ``filter_slice`` epochs a step between the messages (2 here; the hub's
    FILTER_SLICE is for 10 Hz sondes), not in the release's message. Reference: a core that
    filters it at once (``filter_slice=None``) - the same products."""
    msgs = messages(recorded)

    def drive(filter_slice):
        releases: list = []
        core = HubCore("solo", "chutewind",
                       dataclasses.replace(settings_core(), filter_slice=filter_slice),
                       on_core=lambda s, c: c.station.subscribe(
                           lambda u: releases.append(u) if u.kind == "release" else None))
        core.set_listening(T0_UTC_S - 100.0)
        at_release, held, slices = [], [], []
        for topic, payload in msgs:
            n = len(releases)
            got = core.receive(topic, payload)
            if len(releases) > n:
                at_release.append(got.estimates)
                # what the node reads fewer messages a pass for (BACKLOG_READ_BATCH)
                assert core.filters_behind() is (filter_slice is not None)
            if core.behind():
                slices.append(core.step())
            held += core.take_held()
            while core.predictions_due():
                core.predict_next()
        core.finish()
        return core, at_release, held, slices

    whole, at_once, none_held, _ = drive(None)
    sliced, at_release, held, slices = drive(2)
    assert len(at_once) == len(at_release) == 2          # the two drops
    assert min(at_once) > 2 and at_release == [0, 0]
    assert none_held == [] and max(slices) == 2
    assert not sliced.filters_behind() and not whole.filters_behind()
    # the live fixes that came while a backlog waited: told, by their receive times
    rx = {json.loads(p)["rx_s"] for _, p in msgs}
    assert held and set(held) <= rx
    assert products(sliced) == products(whole) == products(solo)
    assert CoreSettings().filter_slice == FILTER_SLICE       # the hub's default: sliced


def test_a_hub_that_joined_late_takes_no_sonde_it_heard_only_part_of(recorded) -> None:
    msgs = messages(recorded)
    late = HubCore("late", "chutewind", settings_core())
    late.receive(hub_presence_topic("chutewind", "early"),
                 encode(OnlineMessage(online=True, since_s=T0_UTC_S - 100.0)))
    late.set_listening(T0_UTC_S + 200.0)
    for topic, payload in msgs[len(msgs) // 3:]:
        late.receive(topic, payload)
    assert late.merges and not late.cores


def test_redelivered_messages_change_nothing(recorded, solo) -> None:
    msgs = messages(recorded)
    again = msgs + msgs[100:400]         # QoS 1 resends after a reconnect
    core = run_hub(again)
    assert core.counters["redelivered"] == 300
    assert products(core) == products(solo)


def fix(seq: int, t: float, lat: float = 35.0, **kw) -> FixMessage:
    e = Epoch(time_utc_s=t, fix_mode=3, lat_deg=lat, lon_deg=-79.0, alt_msl_m=500.0, **kw)
    return FixMessage.from_epoch(e, seq=seq, rx_s=t + 0.1)


def test_of_two_conflicting_copies_the_better_is_kept_whatever_the_order() -> None:
    t = T0_UTC_S
    good = fix(1, t, sats=9, hdop=0.8)
    bad = dataclasses.replace(fix(1, t, lat=35.001), fix_mode=2, alt_msl_m=None)
    for order in ((("a", good), ("b", bad)), (("b", bad), ("a", good))):
        m = SondeMerge("1")
        verdicts = [m.add(station, msg)[0] for station, msg in order]
        assert m.counters["conflicts"] == 1
        assert m.fixes[0].epoch.lat_deg == 35.0 and m.fixes[0].epoch.alt_msl_m == 500.0
        assert verdicts[1] in (Verdict.CONFLICT_KEPT, Verdict.CONFLICT_REPLACED)
    # equally good copies: a fixed order of their contents decides, not their arrival
    x, y = fix(1, t, lat=35.0), fix(1, t, lat=35.0000001)
    kept = set()
    for order in (((("a", x), ("b", y))), (("b", y), ("a", x))):
        m = SondeMerge("1")
        for station, msg in order:
            m.add(station, msg)
        kept.add(m.fixes[0].epoch.lat_deg)
    assert len(kept) == 1


@settings(max_examples=40, deadline=None)
@given(st.permutations(range(12)), st.sets(st.integers(0, 11), max_size=4))
def test_merging_is_order_free(order, dup) -> None:
    # 12 copies: 4 fixes from three stations, some twice (redeliveries)
    copies = [(s, fix(k + 1, T0_UTC_S + 0.5 * k)) for k in range(4) for s in ("a", "b", "c")]
    ref = SondeMerge("1")
    for c in copies:
        ref.add(*c)
    m = SondeMerge("1")
    for i in order:
        m.add(*copies[i])
        if i in dup:
            assert m.add(*copies[i])[0] is Verdict.REDELIVERED
    assert [r.epoch for r in m.fixes] == [r.epoch for r in ref.fixes]
    assert m.summary() == ref.summary()


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(["chutewind/a/1/fix", "chutewind/hubs/x", "chutewind/a/online",
                        "chutewind/a/1/wind", "elsewhere/a/1/fix", "chutewind/a//fix",
                        "chutewind/a/1/2/fix"]),
       st.binary(max_size=3000) | st.just(b'{"v":1,"k":"fix","seq":1,"rx_s":1e9,'
                                          b'"lat_deg":1e9}'))
def test_bad_messages_are_counted_never_raised(topic, payload) -> None:
    core = HubCore("h", "chutewind", CoreSettings())
    core.set_listening(0.0)
    core.receive(topic, payload)
    c = core.counters
    assert c["messages"] == 1
    # each message is exactly one of these
    assert sum(c[k] for k in ("malformed", "oversized", "foreign_topic", "other_kinds",
                              "fixes_in", "presences")) == 1


def test_oversized_and_malformed_fixes_are_told_apart() -> None:
    core = HubCore("h", "chutewind", CoreSettings())
    core.set_listening(0.0)
    core.receive(sonde_topic("chutewind", "a", "1", Kind.FIX), b"x" * 5000)
    core.receive(sonde_topic("chutewind", "a", "1", Kind.FIX), b"{not json")
    core.receive(sonde_topic("chutewind", "a", "1", Kind.FIX), encode(fix(1, T0_UTC_S)))
    assert (core.counters["oversized"], core.counters["malformed"]) == (1, 1)
    assert core.merges["1"].counters["fixes"] == 1
    assert json.loads(json_text(core.merges["1"].summary()))["fixes"] == 1


def test_a_hub_reading_its_input_late_takes_no_other_hub_as_gone() -> None:
    """Silence is judged on the data's clock and the wall's (``HUB_EXPIRY_S`` on both), and
    only while this hub reads its fixes within ``BEHIND_S`` of their reception: a starved
    hub reads the others' heartbeats as late as its fixes."""
    def silent_peer(transit_s: float) -> HubNode:
        node = HubNode(parse_mqtt("mqtt://127.0.0.1:9/chutewind"), CoreSettings(),
                       HubOptions(name="me"))       # never connected: no broker needed
        node._since_s = T0_UTC_S
        node.core.set_listening(T0_UTC_S)
        node.core.hubs["peer"] = T0_UTC_S
        # the peer's last heartbeat: 2 expiries ago on the data clock and the wall clock
        node._hub_seen["peer"] = (T0_UTC_S, time.monotonic() - 2 * HUB_EXPIRY_S)
        node._data_clock = T0_UTC_S + 2 * HUB_EXPIRY_S
        node._transit_s = transit_s
        node._beat()
        return node

    assert "peer" in silent_peer(BEHIND_S + 1.0).core.hubs      # behind: not judged
    assert "peer" not in silent_peer(BEHIND_S / 4).core.hubs    # caught up: gone


def test_latency_by_phase_splits_the_first_seconds_of_estimates_off() -> None:
    """``hub.json``'s ``latency_by_phase``: the samples received within FIRST_PHASE_S of the
    first one, and the rest (nearest-rank percentiles, as ``latency``); nothing: empty."""
    from ground.net.node import FIRST_PHASE_S, latency_by_phase

    assert FIRST_PHASE_S == 5.0
    rx = [100.0, 100.5, 104.9, 105.0, 106.0, 130.0]
    lat = [0.200, 0.100, 0.300, 0.010, 0.020, 0.030]
    got = latency_by_phase(rx, lat)
    assert got["first"] == {"n": 3, "p50_ms": 200.0, "p99_ms": 300.0, "max_ms": 300.0}
    assert got["after"] == {"n": 3, "p50_ms": 20.0, "p99_ms": 30.0, "max_ms": 30.0}
    assert latency_by_phase([], [])["first"]["n"] == 0


def test_latency_by_second_gives_each_second_its_own_p99() -> None:
    """``hub.json``'s ``latency_by_second``: per whole second of receive time from the first
    sample, the nearest-rank p99 (of 100 samples: the 99th smallest) and the count; a second
    without samples has none (None, 0)."""
    from ground.net.node import latency_by_second

    rx = [50.0 + i / 100 for i in range(100)] + [52.2, 52.9]
    lat = [i / 1000 for i in range(1, 101)] + [0.5, 0.004]
    got = latency_by_second(rx, lat)
    over = got.pop("over_ms")
    assert got == {"t0_unix_s": 50.0, "p99_ms": [99.0, None, 500.0], "n": [100, 0, 2]}
    # samples strictly over each step: 1..100 ms in the first second, 500 and 4 ms in the third
    assert over == {"10": [90, 0, 1], "20": [80, 0, 1], "50": [50, 0, 1], "100": [0, 0, 1],
                    "200": [0, 0, 1], "500": [0, 0, 0], "1000": [0, 0, 0]}
    empty = latency_by_second([], [])
    assert empty == {"t0_unix_s": None, "p99_ms": [], "n": [],
                     "over_ms": {k: [] for k in over}}


def test_the_benchmark_bounds_the_tail_of_the_seconds_the_host_left_alone() -> None:
    """benchmarks/bench_hub.py: a second counts as left alone when the host took less than
    0.2 CPU s in it and in the 2 before it. Four seconds of 100 fixes: 5 ms each but one of
    30 ms, 5 ms, 300 ms (the host took 0.5 s in that second), 5 ms. Left alone are the
    first two: 200 fixes, none over 50 ms, 1 over 10 ms (<= 1 %: p99 at most 10 ms); the
    others 200, half over 50 ms, none over 500 ms (p99 at most 500 ms). The third second's
    p99 is the only one over the target, and it is a disturbed one."""
    import sys
    from pathlib import Path

    from ground.net.node import latency_by_second

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import bench_hub

    t0 = 1000.0
    rx = [t0 + k + i / 100 for k in range(4) for i in range(100)]
    lat = ([0.030] + [0.005] * 99) + [0.005] * 100 + [0.300] * 100 + [0.005] * 100
    steal = bench_hub.StealSampler()
    steal.samples = [(t0 - 1.0, 0.0), (t0 + 2.0, 0.0), (t0 + 3.0, 0.5), (t0 + 9.0, 0.5)]
    got = bench_hub.disturbed(latency_by_second(rx, lat), steal)
    assert got["seconds"] == 4 and got["seconds_left_alone"] == 2
    assert got["seconds_over_target"] == 1 and got["seconds_over_target_disturbed"] == 1
    assert got["left_alone"] == {"n": 200, "over_target": 0.0, "p99_at_most_ms": 10.0}
    assert got["not_left_alone"] == {"n": 200, "over_target": 0.5, "p99_at_most_ms": 500.0}
    # the run's verdict: over the target overall, within it where the host left it alone
    run = {"unique_fixes_sent": 400, "fixes_merged": 400,
           "replay": {"sent": 1200, "acked": 1200}, "latency_worst_hub_p99_ms": 300.0,
           "per_hub": [{"seconds": got}]}
    assert bench_hub.verdict(run) == ("MISSED: the worse hub's p99 300 ms; in the seconds "
                                      "the host left alone within the target (p99 at most "
                                      "10 ms)")
    assert bench_hub.verdict({**run, "latency_worst_hub_p99_ms": 12.4}).startswith("met:")
    assert bench_hub.verdict({**run, "fixes_merged": 399}).startswith("MISSED: 1 unique")


def test_the_hub_counts_the_broker_s_answers_to_what_it_published() -> None:
    """``hub.json``'s ``published`` is what was handed to paho; ``acknowledged`` and
    ``refused`` are the broker's answers to the QoS 1 ones, per kind (MQTT 5 PUBACK reason
    codes: 0x00 Success, 0x87 Not authorized - an ACL). A QoS 0 message (the heartbeat) gets
    no answer and is counted in neither."""
    from paho.mqtt.packettypes import PacketTypes
    from paho.mqtt.reasoncodes import ReasonCode

    node = HubNode(parse_mqtt("mqtt://127.0.0.1:9/chutewind"), CoreSettings(),
                   HubOptions(name="me"))           # never connected: no broker needed
    try:
        status = StatusMessage(state="descent", fixes=1)
        mids = []
        for _ in range(3):
            node._publish("chutewind/hub/1/status", status)
            mids.append(max(node._awaiting_ack))
        node._publish("chutewind/hubs/me", OnlineMessage(online=True, since_s=1.0), qos=0)
        assert len(node._awaiting_ack) == 3
        ok, denied = ReasonCode(PacketTypes.PUBACK, identifier=0), ReasonCode(
            PacketTypes.PUBACK, identifier=0x87)
        node._on_publish(None, None, mids[0], ok, None)
        node._on_publish(None, None, mids[1], denied, None)
        node._on_publish(None, None, mids[2], ok, None)
        node._on_publish(None, None, mids[2] + 1, ok, None)     # the QoS 0 one: no answer due
        rec = node.run_record()
        assert rec["published"] == {"online": 1, "status": 3}
        assert rec["acknowledged"] == {"status": 2} and rec["refused"] == {"status": 1}
        assert not node._awaiting_ack
    finally:
        node._loop.close(settle_s=0.0)
