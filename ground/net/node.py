"""The hub process: a :class:`~ground.net.hub.HubCore` on a broker (the edge: paho, files,
clocks).

One thread reads the broker and runs the cores (:class:`protocol.links.mqtt.ClientLoop`;
the smoothing at landing runs in the executor the core is given - ``chutewind hub`` gives
it a process, so that it takes no interpreter time from this thread). The impact
predictors and the CARP run in a process of their own at a lower OS priority
(:class:`ground.net.predict_worker.PredictionWorker`): the cores' updates are handed to it
in order, in batches, between two reads, and its predictions come back to be published;
a prediction - tens of milliseconds of integration - takes neither the interpreter nor,
when the machine is busy, the core from the reading of the fixes. Messages go to the core
as paho reads them, one at a time, in the order the broker delivered them; between two
reads of the socket the node does its *chores*, for about :data:`CHORES_BUSY_S` while
messages come and :data:`CHORES_IDLE_S` when none wait: a core that took a sonde over catches up, the
live products of the sondes this hub owns are published (retained, ``PREFIX/hub/SONDE/
status|profile|prediction|carp``, every ``live_interval_s`` while they change, at once on a
release, landing or smoothing) and their files written (``FLIGHT_DIR/SONDE/profile.csv``,
``summary.json`` every ``files_interval_s`` and at those moments; ``fixes.csv`` as the
fixes come). So a fix's wind estimate waits for no prediction and no file. The node keeps
the hub's presence alive (``PREFIX/hubs/NAME``, retained, every :data:`HEARTBEAT_S`; a hub
not heard for :data:`HUB_EXPIRY_S` of data counts as gone even when no last will came - a
broker restarted without persistence lost the wills).

Latency: for every fix that made a merged wind estimate, the time from its reception at the
station (the message's ``rx_s``; stations and hubs on one clock - one machine, or NTP) to the
end of its processing here. ``hub.json`` (in the flight folder) records it with the counters,
the takeovers and the CPU time the process used.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import paho.mqtt.client as mqtt

from ground.errors import GroundError
from ground.folders import FIXES_NAME, PROFILE_NAME, SUMMARY_NAME, make_folder
from ground.net.codec import (
    CarpMessage,
    Kind,
    Message,
    OnlineMessage,
    check_name,
    encode,
    hub_presence_topic,
    hub_topic,
    kind_of,
)
from ground.net.hub import HubCore, SondeCore
from ground.net.predict_worker import PredictionWorker, RemotePredictor
from ground.products import (
    FixesCsvWriter,
    iso_utc,
    sonde_file_tag,
    write_json,
    write_profile,
)
from ground.session import GcPacer, percentiles_ms
from ground.station import Update
from protocol.links.mqtt import (
    ClientConfig,
    ClientLoop,
    MqttAuth,
    client_id,
    new_client,
    reason_text,
)
from protocol.links.spec import MqttSpec

log = logging.getLogger(__name__)

#: Seconds between a hub's presence messages, and after which a silent hub counts as gone
#: (the fallback for a hub whose last will was lost with a broker; a dead hub's will - sent
#: by the broker as soon as its connection breaks, or 1.5 keepalives after it hangs - is
#: what hands its sondes over within seconds). Silent means on both clocks: the wall clock
#: and the data's (the stations' receive times of the fixes read meanwhile), so neither a
#: hub that reads its messages late - a busy machine - nor a burst of late data taken in
#: quickly makes the others' heartbeats look like silence.
HEARTBEAT_S = 1.0
HUB_EXPIRY_S = 10.0
#: A hub reading fixes later than this after their reception (s: the transit of the latest
#: fix read) is behind on its input: it reads the others' heartbeats as late as the fixes
#: around them, so it takes no hub as gone for silence until it has caught up (else a
#: starved hub takes the others' sondes and hands them back when it reads their next beat).
BEHIND_S = 2.0
#: Seconds of other work (predictions, products, files) between two reads of the socket,
#: while messages come and when none are waiting: a prediction or a file is never cut, so
#: one of them may take longer.
CHORES_BUSY_S = 0.002
CHORES_IDLE_S = 0.02
#: Messages read per pass of the loop while a release's backlog waits (else
#: ``protocol.links.mqtt.READ_BATCH``, 256): a slice of it (about 2 ms) after every 64
#: messages (about 13 ms of reading, at the hub's 0.2 ms a copy) when they keep the thread
#: busy.
BACKLOG_READ_BATCH = 64
#: Seconds between two looks at the owned sondes - finished background smoothings, live
#: products and files due (each goes over every owned sonde: done on every pass of the
#: loop, a hub that keeps up would pay it for every message).
LOOK_S = 0.05
#: Station updates queued for the prediction worker that are sent at once, without waiting
#: for the next look (:meth:`HubNode._feed_predictors`).
PREDICTION_BATCH = 512
#: Sondes whose live products are published in one round of chores, at most.
PRODUCTS_PER_CHORE = 8
#: Keepalive of a hub's connection (s): a hub that hangs is declared dead by the broker
#: (its last will) after 1.5 of them.
HUB_KEEPALIVE_S = 2
HUB_CLIENT = ClientConfig(keepalive_s=HUB_KEEPALIVE_S, session_expiry_s=60, batched_io=True)
#: The first seconds of merged estimates (from the first one's reception), reported apart in
#: ``hub.json``'s ``latency_by_phase``: where many sondes are released at once, their wind
#: filters start together then (each replays the seconds since its release).
FIRST_PHASE_S = 5.0


def latency_by_phase(rx_s: list[float], latency_s: list[float]) -> dict[str, Any]:
    """The latency percentiles (:func:`ground.session.percentiles_ms`) of the samples received
    within :data:`FIRST_PHASE_S` of the first one (``first``) and of the rest (``after``);
    ``rx_s`` the samples' receive times (POSIX s), in the order of ``latency_s``."""
    if not rx_s:
        return {"first_s": FIRST_PHASE_S, "first": percentiles_ms([]),
                "after": percentiles_ms([])}
    cut = min(rx_s) + FIRST_PHASE_S
    first = [v for t, v in zip(rx_s, latency_s, strict=True) if t < cut]
    after = [v for t, v in zip(rx_s, latency_s, strict=True) if t >= cut]
    return {"first_s": FIRST_PHASE_S, "first": percentiles_ms(first),
            "after": percentiles_ms(after)}


#: The latencies (ms) above which :func:`latency_by_second` counts the samples of each second.
LATENCY_STEPS_MS = (10, 20, 50, 100, 200, 500, 1000)


def latency_by_second(rx_s: list[float], latency_s: list[float]) -> dict[str, Any]:
    """The latency's p99 (:func:`ground.session.percentiles_ms`, ms; None for a second
    without samples), sample count and, per step of :data:`LATENCY_STEPS_MS`, the count of
    samples over it (``over_ms``: step -> counts), per second of receive time from the first
    sample (``t0_unix_s``, POSIX s): where in a run its tail was, to set beside what the
    machine did then (``benchmarks/bench_hub.py`` sets the CPU its host took beside it, and
    from the counts bounds the p99 of any set of seconds)."""
    steps = {str(s): [] for s in LATENCY_STEPS_MS}
    if not rx_s:
        return {"t0_unix_s": None, "p99_ms": [], "n": [], "over_ms": steps}
    t0 = min(rx_s)
    per: dict[int, list[float]] = {}
    for t, v in zip(rx_s, latency_s, strict=True):
        per.setdefault(int(t - t0), []).append(v)
    seconds = [per.get(i, []) for i in range(max(per) + 1)]
    stats = [percentiles_ms(v) for v in seconds]
    for s in LATENCY_STEPS_MS:
        steps[str(s)] = [sum(1 for x in v if x * 1000.0 > s) for v in seconds]
    return {"t0_unix_s": round(t0, 3), "p99_ms": [x["p99_ms"] for x in stats],
            "n": [x["n"] for x in stats], "over_ms": steps}


@dataclass(frozen=True, kw_only=True)
class HubOptions:
    """``name`` this hub (unique among the hubs); ``flight_dir`` where its products go
    (None: published only); ``units`` of the profile CSV altitudes; intervals (wall s)."""

    name: str
    flight_dir: Path | None = None
    units: str = "m"
    live_interval_s: float = 2.0
    files_interval_s: float = 30.0


@dataclass(eq=False)
class _Owned:
    """What the node keeps for one owned sonde."""

    sonde: str
    fixes: FixesCsvWriter | None = None
    dirty: bool = True
    urgent: bool = False
    files_dirty: bool = True
    next_live_s: float = 0.0
    next_files_s: float = 0.0
    last_prediction: Any = None
    last_carp: Any = None
    served: bool = False
    predictor: Any = None
    unsubscribe: Callable[[], None] | None = None


@dataclass
class HubResult:
    """How the run went (``hub.json``)."""

    stopped_by: str = ""
    wall_s: float = 0.0
    cpu_s: float = 0.0
    #: of which the end: the sondes finished, run again in order where needed, their final
    #: products written (the rest is the live reading, merging and chores)
    cpu_finish_s: float = 0.0
    latency_s: list[float] = field(default_factory=list)
    #: the receive time (POSIX s) of each latency sample, in order
    latency_rx_s: list[float] = field(default_factory=list)
    transit_s: list[float] = field(default_factory=list)
    #: updates the prediction worker had yet to read, at most (sampled at every chore)
    predictions_behind_max: int = 0
    #: at every publication of a sonde's products: how far its predictor was behind its core
    #: (data s, :meth:`~ground.net.predict_worker.RemotePredictor.lag_s`), and the age of
    #: its newest sonde prediction against its newest fix (data s: the lag plus the time
    #: between predictions)
    prediction_lag_s: list[float] = field(default_factory=list)
    prediction_age_s: list[float] = field(default_factory=list)
    #: sondes taken over and handed over, when (the core's takeovers, timed), and when a
    #: sonde taken over was first served (its products published)
    moves: list[dict[str, Any]] = field(default_factory=list)
    written: list[Path] = field(default_factory=list)


class HubNode:
    """A hub on a broker (module docstring)."""

    def __init__(self, spec: MqttSpec, core_settings: Any, options: HubOptions, *,
                 auth: MqttAuth | None = None,
                 progress: Callable[[HubNode], None] | None = None,
                 progress_interval_s: float = 5.0,
                 on_listening: Callable[[HubNode], None] | None = None) -> None:
        self.spec = spec
        self.prefix = spec.prefix
        self.opts = options
        self.name = check_name(options.name, "hub")
        self.progress = progress
        self.progress_interval_s = float(progress_interval_s)
        self.on_listening = on_listening
        #: the predictors run in a process of their own (module docstring)
        self._worker: PredictionWorker | None = None
        if core_settings is not None and getattr(core_settings, "make_predictor",
                                                 None) is not None:
            self._worker = PredictionWorker(core_settings.make_predictor,
                                            name=f"hub-{self.name}-predictions")
            core_settings = dataclasses.replace(core_settings,
                                                make_predictor=self._worker.new_predictor)
        self.core = HubCore(self.name, self.prefix, core_settings, on_core=self._on_core,
                            on_release=self._on_release)
        self.owned: dict[str, _Owned] = {}
        self.result = HubResult()
        self._stop = False
        self._closing = False
        #: the end's work has begun: messages are no longer taken (:meth:`_finish`)
        self._finishing = False
        #: when our presence is due next (monotonic s)
        self._next_beat = 0.0
        self._end_when_offline = False
        self._since_s: float | None = None
        #: per other hub, when its presence last came: the data clock (None: before any
        #: data) and the wall clock (monotonic s)
        self._hub_seen: dict[str, tuple[float | None, float]] = {}
        #: the latest station receive time among the fixes read (the data's own clock)
        self._data_clock: float | None = None
        #: how late the latest fix was read after its reception (s; :data:`BEHIND_S`)
        self._transit_s = 0.0
        self.started_unix = time.time()
        will = (hub_presence_topic(self.prefix, self.name),
                encode(OnlineMessage(online=False, since_s=None)))
        self._client = new_client(spec, auth, client_id("hub", self.name), config=HUB_CLIENT,
                                  will=will)
        self._client.on_connect = self._on_connect
        self._client.on_disconnect = self._on_disconnect
        self._client.on_subscribe = self._on_subscribe
        self._client.on_message = self._on_message
        self._client.on_publish = self._on_publish
        self._loop = ClientLoop(self._client, spec, HUB_CLIENT)
        self._read_batch = self._loop.read_batch
        #: ``after_end``: messages that came while the hub finished its sondes (not taken)
        self.counters: dict[str, int] = {"connects": 0, "disconnects": 0, "refused": 0,
                                         "after_end": 0}
        #: the merged products handed to paho, per kind; of those at QoS 1, the broker's
        #: answers per kind: acknowledged, refused (a failure reason code: an ACL, a quota);
        #: those the encoder refused (a message breaking its kind's rules: a bug of ours,
        #: logged) and the last reason
        self.published: dict[str, int] = {}
        self.acknowledged: dict[str, int] = {}
        self.refused: dict[str, int] = {}
        self._awaiting_ack: dict[int, str] = {}
        self.unpublishable = 0
        self.last_publish_error = ""

    # --- callbacks (inside the loop) ------------------------------------------------------------
    def _on_connect(self, client: mqtt.Client, userdata: Any, flags: Any, reason_code: Any,
                    properties: Any) -> None:
        if reason_code.is_failure:
            self.counters["refused"] += 1
            log.warning("hub %s: broker refused the connection: %s", self.name,
                        reason_text(reason_code))
            return
        self._loop.connected_ok()
        self.counters["connects"] += 1
        p = self.prefix
        client.subscribe([(f"{p}/+/+/fix", 1), (f"{p}/+/online", 1), (f"{p}/hubs/+", 1)])

    def _on_subscribe(self, client: mqtt.Client, userdata: Any, mid: int, reason_codes: Any,
                      properties: Any) -> None:
        if any(rc.is_failure for rc in reason_codes):
            log.warning("hub %s: subscriptions refused: %s", self.name,
                        ", ".join(reason_text(rc) for rc in reason_codes))
        if self._since_s is None:
            self._since_s = time.time()
            self.core.set_listening(self._since_s)
            log.info("hub %s listening on %s", self.name, self.spec.url)
            if self.on_listening is not None:
                self.on_listening(self)
        self._beat()

    def _on_disconnect(self, client: mqtt.Client, userdata: Any, flags: Any, reason_code: Any,
                       properties: Any) -> None:
        self.counters["disconnects"] += 1
        if not self._closing:
            log.warning("hub %s: broker connection lost (%s); reconnecting", self.name,
                        reason_text(reason_code))

    def _on_message(self, client: mqtt.Client, userdata: Any, msg: mqtt.MQTTMessage) -> None:
        self._message(msg.topic, msg.payload)

    def _on_publish(self, client: mqtt.Client, userdata: Any, mid: int, reason_code: Any,
                    properties: Any) -> None:
        kind = self._awaiting_ack.pop(mid, None)
        if kind is None:
            return                  # QoS 0 (written, no answer), or not ours to count
        into = self.refused if getattr(reason_code, "is_failure", False) else self.acknowledged
        into[kind] = into.get(kind, 0) + 1
        if into is self.refused:
            log.warning("hub %s: the broker refused a %s message (%s)", self.name, kind,
                        reason_text(reason_code))

    # --- control ---------------------------------------------------------------------------------
    def request_stop(self) -> None:
        """Stop after the message being processed (safe from a signal handler)."""
        self._stop = True

    def end_of_data(self) -> None:
        """The stations are ending: stop once every station heard has gone offline and
        everything was read (a station's last messages come before its offline presence;
        safe from any thread)."""
        self._end_when_offline = True

    # --- the loop ----------------------------------------------------------------------------------
    def make_flight_dir(self) -> None:
        """Create the products' folder (``opts.flight_dir``; nothing without one); GroundError
        naming it when it cannot be made. :meth:`run` calls it first; the command line calls
        it before it says anything, so that a bad folder is its one line."""
        if self.opts.flight_dir is not None:
            make_folder(self.opts.flight_dir)

    def run(self) -> HubResult:
        res = self.result
        self.make_flight_dir()
        pacer = GcPacer()
        wall0, cpu0 = time.perf_counter(), time.process_time()
        if self._worker is not None:
            self._worker.start()
        next_look = 0.0
        next_progress = time.monotonic() + self.progress_interval_s
        try:
            while not self._stop:
                self._loop.read_batch = BACKLOG_READ_BATCH if self.core.filters_behind() \
                    else self._read_batch
                read = self._loop.run_once(0.0 if self._chores_waiting() else 0.05)
                now = time.monotonic()
                pacer.tick()
                look = now >= next_look
                if look:
                    self.core.poll()
                    next_look = now + LOOK_S
                self._beat_if_due(now)
                self._chores(now, CHORES_BUSY_S if read else CHORES_IDLE_S, look)
                if self.progress is not None and now >= next_progress:
                    self.progress(self)
                    next_progress = now + self.progress_interval_s
                if self._end_when_offline and self._all_offline():
                    res.stopped_by = "stations_offline"
                    break
            else:
                res.stopped_by = res.stopped_by or "interrupted"
        except KeyboardInterrupt:
            res.stopped_by = "interrupted"
        finally:
            cpu_end = time.process_time()
            try:
                self._finish()
            finally:
                if self._worker is not None:
                    self._worker.close()
                res.cpu_finish_s = time.process_time() - cpu_end
                res.wall_s = time.perf_counter() - wall0
                res.cpu_s = time.process_time() - cpu0
                pacer.close()
                self._close_client()
                if self.opts.flight_dir is not None:
                    path = self.opts.flight_dir / "hub.json"
                    write_json(self.run_record(), path)
                    res.written.append(path)
        if self.progress is not None:
            self.progress(self)
        return res

    def _chores_waiting(self) -> bool:
        return bool(self.core.behind() or self.core.predictions_due())

    def _chores(self, now: float, slice_s: float, look: bool = True) -> None:
        """Everything but the messages, for about ``slice_s`` (module docstring): a core
        catching up (one step: a takeover's batch of fixes, or a slice of a release's
        backlog, ``ground.net.hub.FILTER_SLICE`` epochs, about 2 ms), the live products and
        files due (when ``look``: :data:`LOOK_S`), the predictors' updates."""
        end = time.perf_counter() + slice_s
        if self.core.behind():
            self.core.step()
            held = self.core.take_held()
            if held:
                now_s = time.time()
                self.result.latency_s += [now_s - rx for rx in held]
                self.result.latency_rx_s += held
        self._feed_predictors(end, look)
        if look:
            self._products_due(now)

    def _feed_predictors(self, end: float, look: bool = True) -> None:
        """The cores' waiting updates to their predictors: to the worker (queued; sent in
        one batch, and what the worker sent back taken, when ``look`` - every
        :data:`LOOK_S` - or :data:`PREDICTION_BATCH` updates wait: a send wakes the queue's
        writing thread, once per pass of the loop it would cost the reading more than the
        pickling); without a worker (predictors in this process), until ``end``
        (perf_counter s)."""
        core, w = self.core, self._worker
        if w is None:
            while core.predictions_due() and time.perf_counter() < end:
                core.predict_next()
            return
        while core.predictions_due():
            core.predict_next()
        if not look and w.queued() < PREDICTION_BATCH:
            return
        w.flush()
        w.poll()
        self.result.predictions_behind_max = max(self.result.predictions_behind_max,
                                                 w.behind())

    def _products_due(self, now: float) -> None:
        """The live products of the owned sondes that are due, and one sonde's files (before
        the predictions: a backlog of them must not keep a sonde from being shown; one file
        write per call, so that many sondes due at once do not stall the reading)."""
        published = 0
        files_written = False
        for o in self.owned.values():
            core = self.core.cores.get(o.sonde)
            if core is None or core.cursor < len(self.core.merges[o.sonde].fixes) - 1:
                continue          # catching up: nothing to show yet
            if published < PRODUCTS_PER_CHORE and ((o.dirty and now >= o.next_live_s)
                                                   or o.urgent):
                self.publish_products(o)
                published += 1
                if o.urgent:
                    o.next_files_s = 0.0        # a release, landing or smoothing: files too
                o.dirty = o.urgent = False
                o.next_live_s = now + self.opts.live_interval_s
            if not files_written and o.files_dirty and now >= o.next_files_s \
                    and self.opts.flight_dir is not None:
                self._write_files(o)
                files_written = True
                o.next_files_s = now + self.opts.files_interval_s

    def _message(self, topic: str, payload: bytes) -> None:
        if self._finishing:
            self.counters["after_end"] += 1
            return
        t_in = time.time()
        n_moves = len(self.core.takeovers)
        got = self.core.receive(topic, payload)
        for sonde, what in self.core.takeovers[n_moves:]:
            self.result.moves.append({"sonde": sonde, "what": what, "at_utc": iso_utc(t_in)})
        if got.rx_s is not None:
            self._transit_s = t_in - got.rx_s
            if self._data_clock is None or got.rx_s > self._data_clock:
                self._data_clock = got.rx_s
        if got.topic_kind is Kind.ONLINE and topic.startswith(f"{self.prefix}/hubs/"):
            self._hub_seen[topic.rsplit("/", 1)[1]] = (self._data_clock, time.monotonic())
        if got.estimates and got.rx_s is not None:
            self.result.latency_s.append(time.time() - got.rx_s)
            self.result.latency_rx_s.append(got.rx_s)
            self.result.transit_s.append(t_in - got.rx_s)
        if got.sonde is not None and got.sonde in self.owned:
            self.owned[got.sonde].dirty = True
            self.owned[got.sonde].files_dirty = True

    def _beat(self) -> None:
        """Our presence again, and forget hubs silent for HUB_EXPIRY_S."""
        assert self._since_s is not None
        # at QoS 0: a heartbeat goes out at once, not behind the products waiting for their
        # acknowledgements (the next one replaces a lost one; the last will stays QoS 1)
        self._publish(hub_presence_topic(self.prefix, self.name),
                      OnlineMessage(online=True, since_s=round(self._since_s, 3)), qos=0)
        clock, now = self._data_clock, time.monotonic()
        if clock is None or self._transit_s > BEHIND_S:
            return
        gone = []
        for h in self.core.hubs:
            if h == self.name:
                continue
            data_t, wall_t = self._hub_seen.get(h, (None, now))
            if data_t is None:
                self._hub_seen[h] = data_t, wall_t = clock, wall_t
            if clock - data_t > HUB_EXPIRY_S and now - wall_t > HUB_EXPIRY_S:
                gone.append(h)
        for h in gone:
            log.warning("hub %s: hub %s silent for %.1f s: taken as gone", self.name, h,
                        HUB_EXPIRY_S)
            self.core.hubs.pop(h, None)
            self._hub_seen.pop(h, None)
        if gone:
            self.core.rebalance()

    def _all_offline(self) -> bool:
        st = self.core.stations
        return bool(st) and not any(st.values()) and not self.core.behind()

    # --- owned sondes ------------------------------------------------------------------------------
    def _on_core(self, sonde: str, core: SondeCore) -> None:
        old = self.owned.pop(sonde, None)
        if old is not None:
            self._drop_owned(old)
        o = self.owned[sonde] = _Owned(sonde, predictor=core.predictor)
        if self.opts.flight_dir is not None:
            d = self.opts.flight_dir / sonde_file_tag(sonde)
            d.mkdir(parents=True, exist_ok=True)
            o.fixes = FixesCsvWriter(d / FIXES_NAME)

        def observe(u: Update, o: _Owned = o) -> None:
            if u.kind == "fix" and o.fixes is not None and u.epoch is not None \
                    and u.epoch.has_position:
                o.fixes.write(u.sonde, u.epoch, u.time_utc_s, u.rx_time_s)
            elif u.kind in ("release", "landing", "smoothed"):
                o.urgent = True

        o.unsubscribe = core.station.subscribe(observe)

    def _on_release(self, sonde: str) -> None:
        o = self.owned.pop(sonde, None)
        if o is not None:
            self._drop_owned(o)

    def _drop_owned(self, o: _Owned) -> None:
        if o.unsubscribe is not None:
            o.unsubscribe()
        if isinstance(o.predictor, RemotePredictor):
            o.predictor.close()
        if o.fixes is not None:
            with contextlib.suppress(GroundError):
                o.fixes.close()

    def publish_products(self, o: _Owned) -> None:
        """Retained ``PREFIX/hub/SONDE/status|profile|prediction|carp``."""
        c, s = self.core, o.sonde
        if s not in c.cores or s not in c.cores[s].station.sondes:
            return
        if not o.served:
            o.served = True
            if any(m["sonde"] == s and m["what"] == "taken" for m in self.result.moves):
                self.result.moves.append({"sonde": s, "what": "served",
                                          "at_utc": iso_utc(time.time())})
        self._publish(hub_topic(self.prefix, s, Kind.STATUS), c.status_message(s))
        if c.cores[s].station.sondes[s].estimates():
            self._publish(hub_topic(self.prefix, s, Kind.PROFILE), c.profile_message(s))
        pred = c.prediction_message(s)
        self._prediction_lag(o, pred)
        if pred is not None and pred != o.last_prediction:
            o.last_prediction = pred
            self._publish(hub_topic(self.prefix, s, Kind.PREDICTION), pred)
        carp = c.carp_doc(s)
        if carp is not None and carp != o.last_carp:
            o.last_carp = carp
            self._publish(hub_topic(self.prefix, s, Kind.CARP), CarpMessage(carp=carp))

    def _prediction_lag(self, o: _Owned, pred: Any) -> None:
        """Record how far the sonde's predictions are behind its fixes (HubResult), while
        it descends (a landed sonde's prediction is its landing)."""
        p = o.predictor
        if not isinstance(p, RemotePredictor):
            return
        tr = self.core.cores[o.sonde].station.sondes[o.sonde].track
        if tr.landing is not None or tr.release is None:
            return
        lag = p.lag_s()
        if lag is not None:
            self.result.prediction_lag_s.append(lag)
        if pred is not None and pred.kind == "sonde" and pred.time_utc_s is not None \
                and tr.last_t_s is not None:
            newest = tr.utc_of(tr.last_t_s)
            if newest is not None:
                self.result.prediction_age_s.append(max(0.0, newest - pred.time_utc_s))

    def _publish(self, topic: str, msg: Message, qos: int = 1) -> None:
        try:
            data = encode(msg)
        except GroundError as exc:
            self.unpublishable += 1
            self.last_publish_error = str(exc)
            log.warning("hub %s: %s not published: %s", self.name, topic, exc)
            return
        kind = kind_of(msg).value
        self.published[kind] = self.published.get(kind, 0) + 1
        info = self._client.publish(topic, data, qos=qos, retain=True)
        if qos > 0:
            self._awaiting_ack[info.mid] = kind

    def _write_files(self, o: _Owned) -> list[Path]:
        """``SONDE/profile.csv`` and ``summary.json``, replaced atomically."""
        assert self.opts.flight_dir is not None
        c, s = self.core, o.sonde
        if s not in c.cores:
            return []
        d = self.opts.flight_dir / sonde_file_tag(s)
        paths = [d / PROFILE_NAME, d / SUMMARY_NAME]
        write_profile(c.profile(s), paths[0], self.opts.units)
        write_json(c.summary(s, units=self.opts.units), paths[1])
        o.files_dirty = False
        return paths

    def _finish(self) -> None:
        """Every owned sonde finished (run again in order where needed), its final products
        written and published (after the prediction worker has read every update). The
        connection is kept alive throughout - between two sondes finished, while the worker
        is waited for, between two sondes' products (:meth:`_keep_connection`): finishing
        58 sondes took seconds in the benchmark, and a hub silent that long was dropped."""
        self._finishing = True
        done = self.core.finish(idle=self._keep_connection)
        if self._worker is not None:
            self._feed_predictors(time.perf_counter())
            self._worker.sync(idle=self._keep_connection)
        for s in done:
            o = self.owned.get(s)
            if o is None:
                continue
            if o.fixes is not None:
                o.fixes.close()
            self.publish_products(o)
            if self.opts.flight_dir is not None:
                d = self.opts.flight_dir / sonde_file_tag(s)
                self.result.written += [d / FIXES_NAME, *self._write_files(o)]
            self._keep_connection()

    def _keep_connection(self) -> None:
        """Serve the broker connection while the end's work waits (its keepalive, and our
        presence every :data:`HEARTBEAT_S`): a hub silent for its keepalive is dropped by
        the broker, which then sends its last will - the other hubs take its sondes - and
        the final products published after would be lost. What comes meanwhile is counted
        and not taken (:meth:`_message`)."""
        self._loop.run_once(0.0)
        self._beat_if_due(time.monotonic())

    def _beat_if_due(self, now: float) -> None:
        """Our presence, every :data:`HEARTBEAT_S` (``now`` monotonic s) once listening."""
        if self._since_s is not None and now >= self._next_beat:
            self._beat()
            self._next_beat = now + HEARTBEAT_S

    def _close_client(self) -> None:
        self._closing = True
        if self._since_s is not None and self._client.socket() is not None:
            self._publish(hub_presence_topic(self.prefix, self.name),
                          OnlineMessage(online=False, since_s=None))
        self._loop.close(settle_s=2.0)

    # --- the record ----------------------------------------------------------------------------------
    def run_record(self) -> dict[str, Any]:
        """``hub.json``: counters, latency, takeovers, CPU."""
        res = self.result
        c = self.core
        merged = {k: int(v) for k, v in sorted(c.counters.items())}
        return {
            "hub": self.name, "broker": self.spec.url, "prefix": self.prefix,
            "started_utc": iso_utc(self.started_unix), "ended_utc": iso_utc(time.time()),
            "wall_s": round(res.wall_s, 3), "cpu_s": round(res.cpu_s, 3),
            "cpu_finish_s": round(res.cpu_finish_s, 3),
            "cpu_fraction": round(res.cpu_s / res.wall_s, 4) if res.wall_s > 0 else None,
            "stopped_by": res.stopped_by, "pid": os.getpid(),
            "latency": percentiles_ms(res.latency_s),
            "latency_by_phase": latency_by_phase(res.latency_rx_s, res.latency_s),
            "latency_by_second": latency_by_second(res.latency_rx_s, res.latency_s),
            "latency_to_arrival": percentiles_ms(res.transit_s),
            "predictions_behind_max": res.predictions_behind_max,
            "prediction_lag": percentiles_ms(res.prediction_lag_s),
            "prediction_age": percentiles_ms(res.prediction_age_s),
            "prediction_worker": (dict(self._worker.counters) if self._worker is not None
                                  else None),
            "messages": merged, "connection": dict(self.counters),
            "published": dict(sorted(self.published.items())),
            "acknowledged": dict(sorted(self.acknowledged.items())),
            "refused": dict(sorted(self.refused.items())),
            "unpublishable": self.unpublishable, "last_publish_error": self.last_publish_error,
            "sondes_heard": sorted(c.merges), "sondes_owned": sorted(c.cores),
            "takeovers": [{"sonde": s, "what": w} for s, w in c.takeovers],
            "moves": res.moves,
            "stations": dict(sorted(c.stations.items())),
            "hubs": sorted(c.hubs),
            "products": [str(p) for p in res.written],
        }
