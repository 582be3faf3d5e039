"""The hub's core: every station's fixes merged per sonde, run through the station's own core,
the sondes shared among the live hubs (pure: messages in, products out; no I/O, no clock -
times come with the messages and the presences).

Each hub hears every fix message (``PREFIX/+/+/fix``) and keeps every copy, but merges them
(:class:`ground.net.merge.SondeMerge`) and runs the station's core - tracking, the wind
filter, its smoother at landing, the impact predictions and the CARP when configured - only
for the sondes it *owns*: a :class:`ground.station.Station` per owned sonde, fed the merged
fixes in time order through :meth:`~ground.station.Station.feed_items` (the same code a
station runs on its own receptions). The copies of another hub's sonde are *parked*: kept
as they came, only the head of each read (its ``seq`` and ``rx_s``,
:func:`ground.net.codec.fix_head`: the sonde's first reception, the data's clock); when
this hub takes the sonde they are merged in their order of arrival (:meth:`HubCore.step`,
a batch at a time), so its merge is the one it would have made live - and a hub pays for
the decoding and merging of its own share of the network only. A sonde's first message
is merged at once (its owner is decided then), and so is a copy whose head is not laid out
as the codec writes it (it may be malformed: it is judged, and counted, on arrival).

**Sharing.** A sonde belongs to one of the live hubs by rendezvous hashing (:func:`owner`:
the hub with the highest hash of its name and the sonde's; every hub computes the same
without talking to the others, and a hub that leaves moves only its own sondes). Hubs
announce themselves on ``PREFIX/hubs/NAME`` once subscribed, with the time they started
listening (``since_s``), and their last will takes them off; a hub only counts for a sonde if
it was listening before that sonde's first message (``since_s`` not after the earliest
receive time of a station's first fix of it, ``seq`` 1), so a hub that joins mid-flight - and
lacks the beginning - never takes a sonde over. When its owner dies, the next hub takes the
sonde: its parked copies are merged, then a new core reads the merged fixes from the first
one (:meth:`HubCore.step`, a batch at a time between live messages) and keeps up live.

**Products equal whatever the history.** A core that read its fixes in time order is
*canonical*; one that went past a fix that arrived later (inserted before its cursor) or
whose kept copy was replaced by a better one is not, and :meth:`HubCore.finish` runs that
sonde again from its merged fixes in order. So the final products of a sonde depend only on
the receptions, not on the order they came in, nor on which hub ended up with it (tested:
a hub killed mid-flight, the survivor's products byte-equal to a single hub's).

**Predictions off the fixes' path.** The impact predictor (and the CARP) of a sonde sees
every update of its station core, but later: the updates wait in a queue that the node
empties between reads (:meth:`HubCore.predict_next`), so that a prediction (milliseconds
of integration) never delays the wind estimate of the next fix of any sonde. The
predictor depends only on the updates it is given, in order - the same predictions,
later; the hub process gives its cores predictors that run in a process of their own
(:mod:`ground.net.predict_worker`), this core does not know the difference.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
from collections import Counter, deque
from collections.abc import Callable, Iterable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any

from ground.ingest import Item
from ground.net.codec import (
    HUBS_LEVEL,
    FixMessage,
    Kind,
    NetMessageError,
    OnlineMessage,
    OversizedMessageError,
    PredictionMessage,
    ProfileMessage,
    StatusMessage,
    Topic,
    decode,
    fix_head,
    parse_topic,
    split_fix,
)
from ground.net.merge import Reception, SondeMerge, Verdict
from ground.products import build_summary
from ground.sonde import DEFAULT_SONDE, SondeParams
from ground.station import Station, Update
from ground.wind.profile import ProfileRow

log = logging.getLogger(__name__)

#: The stream name of merged fixes in a hub's station core (its summary's ``streams``).
MERGED_PEER = "merged"
#: Fixes a catching-up core reads per :meth:`HubCore.step`.
CATCH_UP_BATCH = 50
#: Epochs of the releases' backlogs filtered per :meth:`HubCore.step` (about 2 ms: the wind
#: filter takes 0.1-0.2 ms an epoch just after a release; ``ground.station.Station``'s
#: ``filter_slice``).
FILTER_SLICE = 10
#: Fixes :meth:`HubCore.finish` reads between two calls of its ``idle``.
FINISH_SLICE = 2000
#: Topics whose parse a hub keeps (a station-sonde pair's fix topic comes 10 times a second).
TOPIC_CACHE = 4096


def owner(sonde: str, hubs: Iterable[str]) -> str | None:
    """The hub that owns ``sonde`` among ``hubs`` (rendezvous hashing, Thaler and Ravishankar
    1998: the highest SHA-1 of ``hub/sonde``); None without hubs."""
    best, best_h = None, b""
    for h in hubs:
        d = hashlib.sha1(f"{h}/{sonde}".encode()).digest()
        if best is None or d > best_h:
            best, best_h = h, d
    return best


@dataclass(frozen=True, kw_only=True)
class CoreSettings:
    """The station core a hub runs per sonde: the sonde's parachute, the ground elevation,
    profile bins, the altitude unit of its products, a factory of the impact predictor
    (``ground.predict.LivePredictor``; None: no predictions) and of a filter of the updates
    it can act on (``LivePredictor.sieve``; None: every update goes to it), where smoothings
    run, how much of a release's backlog the wind filter takes per :meth:`HubCore.step`
    (``filter_slice``, epochs; None: all of it at the release), and extra entries for the
    summaries' ``settings``."""

    sonde: SondeParams = DEFAULT_SONDE
    ground_msl_m: float | None = None
    bin_m: float = 50.0
    make_predictor: Callable[[], Any] | None = None
    predictor_sieve: Callable[[], Callable[[Update], bool]] | None = None
    executor: Executor | None = None
    filter_slice: int | None = FILTER_SLICE
    settings: dict[str, Any] = field(default_factory=dict)


@dataclass(eq=False)
class SondeCore:
    """The station's core on one owned sonde: its Station, predictor, and the cursor into
    the sonde's merged fixes (the next one to read)."""

    sonde: str
    station: Station
    predictor: Any = None
    cursor: int = 0
    canonical: bool = True
    finished: bool = False


@dataclass(frozen=True, slots=True)
class Received:
    """What one message did: the sonde it was about (None for other messages), the merge's
    verdict, the estimates it produced, and the receive time of the copy (POSIX s)."""

    sonde: str | None
    verdict: Verdict | None = None
    estimates: int = 0
    rx_s: float | None = None
    topic_kind: Kind | None = None


class HubCore:
    """A hub's core (module docstring). ``name`` this hub; ``prefix`` the topic prefix;
    ``on_core(sonde, core)`` is called when a core is made (taken, or run again), so the edge
    can attach its product writers; ``on_release(sonde)`` when a sonde goes to another hub."""

    def __init__(self, name: str, prefix: str, settings: CoreSettings | None = None, *,
                 on_core: Callable[[str, SondeCore], None] | None = None,
                 on_release: Callable[[str], None] | None = None) -> None:
        self.name = name
        self.prefix = prefix
        self.settings = settings if settings is not None else CoreSettings()
        self.on_core = on_core
        self.on_release = on_release
        self.merges: dict[str, SondeMerge] = {}
        self.cores: dict[str, SondeCore] = {}
        #: live hubs: name -> since_s (when they started listening, POSIX s)
        self.hubs: dict[str, float] = {}
        #: stations heard: name -> online (their retained presence)
        self.stations: dict[str, bool] = {}
        self.counters: Counter[str] = Counter()
        self.takeovers: list[tuple[str, str]] = []
        #: station updates waiting for their sonde's impact predictor (module docstring)
        self._for_predictors: deque[tuple[SondeCore, Update]] = deque()
        #: owned sondes whose core may have merged fixes yet to read (:meth:`behind`)
        self._lagging: set[str] = set()
        #: owned sondes whose wind filter has a release's backlog to take, oldest first
        self._holding: dict[str, None] = {}
        #: receive times (POSIX s) of fixes whose estimates waited behind a backlog, for
        #: the edge's latency (:meth:`take_held`)
        self._held_rx_s: list[float] = []
        #: copies of the fixes of sondes other hubs own, kept as they came (station, payload)
        #: until this hub takes the sonde (module docstring: *parked*)
        self._parked: dict[str, deque[tuple[str, bytes]]] = {}
        #: owned sondes whose parked copies are being merged (:meth:`step`)
        self._unparking: set[str] = set()
        self._topics: dict[str, Topic] = {}
        #: every owned sonde finished (:meth:`finish`): no sonde is taken or handed over
        self.ended = False

    # --- messages -----------------------------------------------------------------------------
    def receive(self, topic: str, payload: bytes) -> Received:
        """Take one message from the broker. Never raises on input: what cannot be used is
        counted (``malformed``, ``oversized``, ``foreign_topic``).

        A copy of a fix already merged - its fields byte for byte those of the kept copy
        (:func:`ground.net.codec.split_fix`) - costs a dictionary look-up: only its
        ``seq`` and ``rx_s`` are read (:meth:`ground.net.merge.SondeMerge.add_same`)."""
        c = self.counters
        c["messages"] += 1
        t = self._topics.get(topic)
        if t is None:
            try:
                t = parse_topic(topic, self.prefix)
            except NetMessageError:
                c["foreign_topic"] += 1
                return Received(None)
            if len(self._topics) >= TOPIC_CACHE:
                self._topics.clear()
            self._topics[topic] = t
        if t.kind is Kind.FIX and t.sonde is not None and t.sonde in self.merges and (
                t.sonde not in self.cores or t.sonde in self._parked):
            head = fix_head(payload)
            if head is not None:
                return self._park(t.station, t.sonde, payload, head)
        return self._take(t, payload)

    def _park(self, station: str, sonde: str, payload: bytes, head: tuple[int, float]
              ) -> Received:
        """Keep a copy of a fix of a sonde this hub does not run (module docstring)."""
        c = self.counters
        c["fixes_in"] += 1
        c["parked"] += 1
        self.stations.setdefault(station, True)
        q = self._parked.get(sonde)
        if q is None:
            q = self._parked[sonde] = deque()
        q.append((station, payload))
        seq, rx_s = head
        m = self.merges[sonde]
        if seq == 1 and (m.first_rx_s is None or rx_s < m.first_rx_s):
            m.first_rx_s = rx_s
        return Received(sonde, None, 0, rx_s, Kind.FIX)

    def _unpark(self, sonde: str, limit: int | None = None) -> int:
        """Merge up to ``limit`` (None: all) of an owned sonde's parked copies, in the order
        they came; returns how many."""
        q = self._parked.get(sonde)
        n = 0
        while q and (limit is None or n < limit):
            station, payload = q.popleft()
            t = self._topics.get(f"{self.prefix}/{station}/{sonde}/{Kind.FIX.value}")
            self._take(t if t is not None else Topic(station=station, sonde=sonde,
                                                     kind=Kind.FIX), payload, counted=True)
            n += 1
        if not q:
            self._parked.pop(sonde, None)
            self._unparking.discard(sonde)
        return n

    def _take(self, t: Topic, payload: bytes, *, counted: bool = False) -> Received:
        """Decode and merge one message; ``counted``: a parked copy, already counted in
        ``fixes_in``."""
        c = self.counters
        split = split_fix(payload) if t.kind is Kind.FIX and t.sonde is not None else None
        if split is not None:
            m = self.merges.get(t.sonde)  # type: ignore[arg-type]
            rec = m.same_as(split[2]) if m is not None else None
            if m is not None and rec is not None:
                c["fixes_in"] += not counted
                self.stations.setdefault(t.station, True)
                verdict, _ = m.add_same(t.station, split[0], split[1], rec)
                c[verdict.value] += 1
                return Received(m.sonde, verdict, 0, split[1], Kind.FIX)
        try:
            msg = decode(payload, t.kind)
        except NetMessageError as exc:
            c["oversized" if isinstance(exc, OversizedMessageError) else "malformed"] += 1
            log.debug("%s/%s: %s", t.station, t.sonde, exc)
            return Received(None, topic_kind=t.kind)
        if isinstance(msg, OnlineMessage):
            c["presences"] += 1
            self._presence(t.station, t.sonde, msg)
            return Received(None, topic_kind=t.kind)
        if not isinstance(msg, FixMessage) or t.sonde is None:
            c["other_kinds"] += 1
            return Received(None, topic_kind=t.kind)
        c["fixes_in"] += not counted
        return self._fix(t.station, t.sonde, msg, split[2] if split is not None else None)

    def _presence(self, station: str, hub: str | None, msg: OnlineMessage) -> None:
        if station == HUBS_LEVEL and hub is not None:
            if hub == self.name:
                return
            if msg.online and msg.since_s is not None:
                self.hubs[hub] = msg.since_s
            else:
                self.hubs.pop(hub, None)
            self.rebalance()
        else:
            self.stations[station] = msg.online

    def _fix(self, station: str, sonde: str, msg: FixMessage, fields: bytes | None
             ) -> Received:
        c = self.counters
        self.stations.setdefault(station, True)
        m = self.merges.get(sonde)
        new_sonde = m is None
        if m is None:
            m = self.merges[sonde] = SondeMerge(sonde)
        verdict, rec = m.add(station, msg, fields)
        c[verdict.value] += 1
        if new_sonde:
            self._place(sonde)
        core = self.cores.get(sonde)
        n_est = 0
        if core is not None and not core.finished:
            i = m.index_of(rec)
            if verdict is Verdict.NEW and core.cursor == i:
                n_est = self._read(core, m, 1)
            elif verdict in (Verdict.LATE, Verdict.CONFLICT_REPLACED) and i < core.cursor:
                # the core went past this fix's place: it is not read now (the track would
                # call it backwards), and the sonde is run again in order at the end
                if verdict is Verdict.LATE:
                    core.cursor += 1          # the fixes after it moved up by one
                core.canonical = False
                c["reruns_due"] += 1
            if core.cursor < len(m.fixes):
                self._lagging.add(sonde)
        return Received(sonde, verdict, n_est, msg.rx_s, Kind.FIX)

    # --- cores --------------------------------------------------------------------------------
    def _read(self, core: SondeCore, m: SondeMerge, n: int) -> int:
        """Feed the core its next ``n`` merged fixes; returns the estimates they made."""
        recs = m.fixes[core.cursor:core.cursor + n]
        core.cursor += len(recs)
        updates = core.station.feed_items(self._item(m.sonde, r) for r in recs)
        if core.station.behind():
            self._holding[m.sonde] = None
        return sum(1 for u in updates if u.kind == "estimate")

    @staticmethod
    def _item(sonde: str, r: Reception) -> Item:
        e = r.epoch
        return Item(sonde, e, MERGED_PEER, MERGED_PEER, r.rx_s)

    def _new_core(self, sonde: str) -> SondeCore:
        s = self.settings
        st = Station(s.sonde, s.ground_msl_m, bin_m=s.bin_m, executor=s.executor,
                     filter_slice=s.filter_slice)
        pred = s.make_predictor() if s.make_predictor is not None else None
        core = SondeCore(sonde, st, pred)
        if pred is not None:
            passes = s.predictor_sieve() if s.predictor_sieve is not None else None
            waiting = self._for_predictors

            def for_predictor(u: Update) -> None:
                if passes is None or passes(u):
                    waiting.append((core, u))
            st.subscribe(for_predictor)
        self.cores[sonde] = core
        self._lagging.add(sonde)
        if sonde in self._parked:
            self._unparking.add(sonde)
        if self.on_core is not None:
            self.on_core(sonde, core)
        return core

    def eligible(self, sonde: str) -> list[str]:
        """The live hubs (this one included, once listening) that may own ``sonde``: those
        listening since before its first message (module docstring)."""
        m = self.merges.get(sonde)
        first = m.first_rx_s if m is not None else None
        if first is not None:
            hubs = [h for h, since in self.hubs.items() if since <= first]
        else:
            # without its first messages this hub missed them: only hubs older than itself
            mine = self.hubs.get(self.name)
            hubs = [] if mine is None else [h for h, since in self.hubs.items()
                                            if since < mine]
        return hubs or list(self.hubs)

    def _place(self, sonde: str) -> None:
        if self.ended:
            return
        own = owner(sonde, self.eligible(sonde)) == self.name
        if own and sonde not in self.cores:
            self._new_core(sonde)
            parked = len(self._parked.get(sonde, ()))
            if len(self.merges[sonde].fixes) > 1 or parked:  # not its first fix: a takeover
                self.takeovers.append((sonde, "taken"))
                log.info("hub %s takes sonde %s (%d merged fixes and %d parked copies to "
                         "read)", self.name, sonde, len(self.merges[sonde].fixes), parked)
        elif not own and sonde in self.cores:
            core = self.cores.pop(sonde)
            self._unparking.discard(sonde)
            if core.station.executor is not None:
                for s in core.station.sondes.values():
                    if s.smoothing is not None:
                        s.smoothing.cancel()
            self.takeovers.append((sonde, "released"))
            log.info("hub %s hands sonde %s over", self.name, sonde)
            if self.on_release is not None:
                self.on_release(sonde)

    def set_listening(self, since_s: float) -> None:
        """This hub is subscribed since ``since_s`` (POSIX s): it counts among the live hubs."""
        self.hubs[self.name] = since_s
        self.rebalance()

    def rebalance(self) -> None:
        """Take and hand over sondes after the live hubs changed."""
        for sonde in list(self.merges):
            self._place(sonde)

    def owned(self) -> list[str]:
        return list(self.cores)

    def behind(self) -> int:
        """Merged fixes the owned cores have yet to read (catching up after a takeover),
        and epochs their wind filters have yet to take (a release's backlog)."""
        n = sum(len(self._parked[s]) for s in self._unparking)
        for s in list(self._holding):
            c = self.cores.get(s)
            k = c.station.behind() if c is not None else 0
            if k > 0:
                n += k
            else:
                del self._holding[s]
        for s in list(self._lagging):
            if s in self._unparking:
                continue
            c = self.cores.get(s)
            k = len(self.merges[s].fixes) - c.cursor if c is not None and not c.finished else 0
            if k > 0:
                n += k
            else:
                self._lagging.discard(s)
        return n

    def step(self, batch: int = CATCH_UP_BATCH) -> int:
        """Let cores that are behind read up to ``batch`` fixes in all (one core after the
        other: a takeover of many sondes must not keep the node from its socket - its
        acknowledgements and keepalive - for seconds); returns how many fixes were read
        (0: every core is caught up). A release's backlog comes first, ``filter_slice``
        epochs a call (the receive times of the live fixes whose estimates it held back:
        :meth:`take_held`)."""
        if self._holding:
            return self._catch_up_filters()
        n = 0
        for sonde in list(self._unparking):
            n += self._unpark(sonde, batch - n)
            if n >= batch:
                return n
        for sonde in list(self._lagging):
            if sonde in self._unparking:
                continue
            core = self.cores.get(sonde)
            m = self.merges[sonde]
            if core is None or core.finished or core.cursor >= len(m.fixes):
                self._lagging.discard(sonde)
                continue
            k = min(batch - n, len(m.fixes) - core.cursor)
            self._read(core, m, k)
            n += k
            if n >= batch:
                break
        return n

    def filters_behind(self) -> bool:
        """Whether a release's backlog waits for an owned sonde's wind filter."""
        return bool(self._holding)

    def _catch_up_filters(self) -> int:
        budget = self.settings.filter_slice
        n = 0
        for sonde in list(self._holding):
            core = self.cores.get(sonde)
            if core is None or core.finished:
                del self._holding[sonde]
                continue
            got = core.station.catch_up(None if budget is None else budget - n)
            self._held_rx_s += got.held_rx_s
            n += got.filtered
            if not core.station.behind():
                del self._holding[sonde]
            if budget is not None and n >= budget:
                break
        return n

    def take_held(self) -> list[float]:
        """The receive times (POSIX s) of the fixes whose estimates came out of a
        release's backlog since the last call (they waited behind it: their latency)."""
        out, self._held_rx_s = self._held_rx_s, []
        return out

    def poll(self) -> None:
        """Adopt finished background smoothings."""
        for core in self.cores.values():
            core.station.poll()

    def predictions_due(self) -> int:
        """Station updates the predictors have yet to see."""
        return len(self._for_predictors)

    def predict_next(self) -> None:
        """Hand the oldest waiting update to its sonde's predictor (an update of a core
        since replaced is dropped)."""
        core, u = self._for_predictors.popleft()
        if self.cores.get(core.sonde) is core:
            core.predictor.observe(u)

    def _drain_predictions(self) -> None:
        while self._for_predictors:
            self.predict_next()

    def finish(self, sondes: Iterable[str] | None = None, *,
               idle: Callable[[], None] | None = None) -> list[str]:
        """End of input for the owned sondes (or the ones given): a core that is not
        canonical is made again from the merged fixes in order; every core reads what is
        left and finishes (smoothing what was released), ``idle()`` called after each, every
        :data:`FINISH_SLICE` fixes read and while a smoothing is waited for (the node serves
        its connection there). Returns the sondes finished.
        Finishing them all ends the hub's share: it takes no sonde after (a hub that leaves
        later would otherwise hand it sondes that nobody finishes here)."""
        done = []
        if sondes is None:
            self.ended = True
        for sonde in list(sondes if sondes is not None else self.cores):
            core = self.cores.get(sonde)
            if core is None or core.finished:
                continue
            self._unpark(sonde)
            if not core.canonical:
                self.counters["reruns"] += 1
                log.info("hub %s: sonde %s run again from its merged fixes in order",
                         self.name, sonde)
                core = self._new_core(sonde)
            m = self.merges[sonde]
            while core.cursor < len(m.fixes):       # a long flight run again: in slices
                self._read(core, m, min(FINISH_SLICE, len(m.fixes) - core.cursor))
                if idle is not None:
                    idle()
            core.station.finish(idle=idle)
            core.finished = True
            done.append(sonde)
            if idle is not None:
                idle()
        self._drain_predictions()
        return done

    # --- products -----------------------------------------------------------------------------
    def profile(self, sonde: str) -> list[ProfileRow]:
        st = self.cores[sonde].station
        return st.profile(sonde) if sonde in st.sondes else []

    def summary(self, sonde: str, *, units: str = "m") -> dict[str, Any]:
        """The sonde's summary JSON (``ground.products.build_summary`` of its core, the
        predictions, and ``merge``: what was merged from which station)."""
        core = self.cores[sonde]
        doc = build_summary(core.station, {"units": units, **self.settings.settings})
        if core.predictor is not None:
            doc = core.predictor.apply_to_summary(doc)
        doc["merge"] = self.merges[sonde].summary()
        return doc

    def profile_message(self, sonde: str) -> ProfileMessage:
        core = self.cores[sonde]
        s = core.station.sondes.get(sonde)
        return ProfileMessage(bin_m=core.station.bin_m,
                              smoothed=s is not None and s.smoothed is not None,
                              rows=profile_rows(self.profile(sonde)))

    def status_message(self, sonde: str) -> StatusMessage:
        core = self.cores[sonde]
        return dataclasses.replace(
            status_message(core.station, sonde, stations=self.merges[sonde].stations),
            hub=self.name)

    def prediction_message(self, sonde: str) -> PredictionMessage | None:
        pred = self.cores[sonde].predictor
        return prediction_message(pred.latest(sonde)) if pred is not None else None

    def carp_doc(self, sonde: str) -> dict[str, Any] | None:
        pred = self.cores[sonde].predictor
        return pred.carp_json() if pred is not None else None


# --- messages of a station core's state (shared with the station's publisher) ------------------
def profile_rows(rows: list[ProfileRow]) -> list[list[float]]:
    """Profile rows as a profile message's :data:`~ground.net.codec.PROFILE_COLUMNS`."""
    return [[r.alt_msl_m, round(r.wind_e_ms, 3), round(r.wind_n_ms, 3), round(r.sigma_ms, 3),
             r.samples] for r in rows]


def status_message(station: Station, sonde: str,
                   stations: list[str] | None = None) -> StatusMessage:
    """The sonde's :class:`~ground.net.codec.StatusMessage` from a station core."""
    s = station.sondes.get(sonde)
    if s is None:
        return StatusMessage(state="unknown", fixes=0, stations=stations)
    tr = s.track
    last = tr.last_fix
    st = s.last_status
    return StatusMessage(
        state=tr.state, fixes=tr.counters["fixes"],
        last_time_utc_s=tr.utc_of(tr.last_t_s) if last is not None else None,
        last_lat_deg=last.lat_deg if last is not None else None,
        last_lon_deg=last.lon_deg if last is not None else None,
        last_alt_msl_m=last.alt_msl_m if last is not None else None,
        release_utc_s=tr.release.time_utc_s if tr.release is not None else None,
        landing_utc_s=tr.landing.time_utc_s if tr.landing is not None else None,
        gaps=tr.counters["gaps"], longest_gap_s=round(tr.longest_gap_s, 3),
        reported_state=st.state if st is not None and st.state else None,
        battery_v=st.battery_v if st is not None else None, stations=stations)


def prediction_message(p: Any) -> PredictionMessage | None:
    """An ``ImpactPrediction`` as a message (None for None); its ``ImpactKind`` as the plain
    text the wire carries."""
    if p is None:
        return None
    return PredictionMessage(
        kind=str(p.kind), time_utc_s=p.time_utc_s, from_alt_msl_m=p.from_alt_msl_m,
        lat_deg=p.lat_deg, lon_deg=p.lon_deg, time_to_impact_s=max(0.0, p.time_to_impact_s),
        cep50_m=p.cep50_m, cep90_m=p.cep90_m, sigma_major_m=p.sigma_major_m,
        sigma_minor_m=p.sigma_minor_m, orientation_deg=p.orientation_deg)

