"""A hub's impact predictors (and CARP) in a process of their own (the edge: a process and
its queues; the predictors themselves are the station's, :class:`ground.predict.LivePredictor`).

A prediction integrates a fall (tens of milliseconds); run in the hub's process - between two
reads, or in a thread - it takes the interpreter and the core from the reading of the fixes.
So the hub's cores are given :class:`RemotePredictor` proxies (:meth:`PredictionWorker.
new_predictor` is the :class:`ground.net.hub.CoreSettings` factory): a proxy's ``observe``
only queues the station update, and the node sends what was queued to the worker process in
batches (:meth:`PredictionWorker.flush`). The worker runs one real predictor per proxy
(``make_predictor()``, the same factory a station uses), at a lower OS priority
(``os.nice`` and Linux's ``SCHED_IDLE``: ``ground.viz.procs.helper_of_the_parent``), and
feeds it every update in the order the core published them - one queue, one process: the
same calls as in the hub's process, in the same order, so the same predictions, later. After each batch it sends back, per predictor that changed (a new
prediction, payload or CARP; a release, landing or smoothing), its state: the latest
prediction, the CARP section and the summary's prediction sections (:class:`PredictorState`),
and per predictor it touched how far it has read (:attr:`RemotePredictor.lag_s`). The
proxy answers ``latest``, ``carp_json`` and ``apply_to_summary`` from the last state it got.

Under overload the worker falls behind (its queue grows; nothing is dropped, nothing
reordered); :meth:`PredictionWorker.sync` - at the end - waits until it has read every
update sent and has sent every predictor's state fresh, so the final products are those
of predictors run in the hub's own process (tested).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import queue
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ground.station import Update, UpdateKind
from ground.viz.procs import HELPER_NICE, helper_of_the_parent, stop_signals_ignored_by_children

log = logging.getLogger(__name__)

#: Seconds the hub waits for the worker at the end (:meth:`PredictionWorker.sync`) while the
#: worker lives and answers: a worker that reads nothing for this long is taken as stuck.
SYNC_STALL_S = 120.0
#: Seconds between two calls of :meth:`PredictionWorker.sync`'s ``idle`` while it waits.
SYNC_IDLE_S = 0.2
#: Update kinds after which a predictor's state is sent even without a new prediction
#: (what ``latest`` and the summary show changes with them).
_STATE_KINDS = frozenset({UpdateKind.RELEASE, UpdateKind.LANDING, UpdateKind.SMOOTHED})


@dataclass(frozen=True, kw_only=True, slots=True)
class PredictorState:
    """A predictor's products as the worker last sent them: ``latest`` (its
    ``latest(sonde)``: an ``ImpactPrediction`` or None), ``carp`` (``carp_json()``) and
    ``summary`` (``apply_to_summary`` of a summary naming only its sondes: the sections it
    adds)."""

    latest: Any = None
    carp: dict[str, Any] | None = None
    summary: dict[str, Any] | None = None


class RemotePredictor:
    """The hub core's view of a predictor in the worker (module docstring): ``observe``
    queues, the products come from the last :class:`PredictorState` received."""

    def __init__(self, worker: PredictionWorker, pid: int) -> None:
        self._worker = worker
        self.pid = pid
        self.state = PredictorState()
        #: updates sent and read by the worker; the UTC of the newest of each with one (s)
        self.sent = 0
        self.seen = 0
        self.sent_utc_s: float | None = None
        self.seen_utc_s: float | None = None

    def observe(self, u: Update) -> None:
        """Queue a station update for the worker's predictor (the station observer)."""
        self.sent += 1
        if u.time_utc_s is not None:
            self.sent_utc_s = u.time_utc_s
        self._worker.send(self.pid, u)

    def lag_s(self) -> float | None:
        """How far (data s) the worker's predictor is behind the updates sent: the UTC of
        the newest update sent minus that of the newest it has read (0 when it read them
        all; None before it read one with a time)."""
        if self.seen >= self.sent:
            return 0.0
        if self.sent_utc_s is None or self.seen_utc_s is None:
            return None
        return max(0.0, self.sent_utc_s - self.seen_utc_s)

    def latest(self, sonde_id: str) -> Any:
        p = self.state.latest
        return p if p is not None and p.sonde == sonde_id else None

    def carp_json(self) -> dict[str, Any] | None:
        return self.state.carp

    def apply_to_summary(self, doc: dict[str, Any]) -> dict[str, Any]:
        """Fill the summary JSON with the predictor's sections as
        ``LivePredictor.apply_to_summary`` does (from the last state received)."""
        extra = self.state.summary
        if extra is None:
            return doc
        by_id = {e["id"]: e for e in extra.get("sondes", [])}
        for entry in doc.get("sondes", []):
            add = by_id.get(entry.get("id"))
            if add is not None:
                entry.update((k, v) for k, v in add.items() if k != "id")
        for k, v in extra.items():
            if k == "warnings":
                doc.setdefault("warnings", []).extend(v)
            elif k != "sondes":
                doc[k] = v
        return doc

    def close(self) -> None:
        """This core is gone (replaced or handed over): the worker forgets its predictor."""
        self._worker.drop(self.pid)


class PredictionWorker:
    """The process that runs a hub's predictors (module docstring). ``make_predictor``: a
    picklable factory of the station's predictor (it is called in the worker)."""

    def __init__(self, make_predictor: Callable[[], Any], *, name: str = "predictions",
                 nice: int = HELPER_NICE) -> None:
        self._make = make_predictor
        self._name = name
        self._nice = nice
        self._ctx = multiprocessing.get_context("spawn")
        self._to: Any = None
        self._from: Any = None
        self._proc: Any = None
        self._out: list[tuple[Any, ...]] = []
        self._proxies: dict[int, RemotePredictor] = {}
        self._next = 0
        self._syncs = 0
        #: ``cpu_s``: the worker's own CPU time (s), as of the last :meth:`sync`
        self.counters: dict[str, float] = {"updates_sent": 0, "batches_sent": 0, "states": 0,
                                           "failures": 0, "cpu_s": 0.0}

    # --- the hub's side -----------------------------------------------------------------------
    def start(self) -> PredictionWorker:
        """Start the process (spawned: a fresh interpreter, dying with the hub)."""
        self._to, self._from = self._ctx.Queue(), self._ctx.Queue()
        self._proc = self._ctx.Process(target=_main, args=(self._make, self._to, self._from,
                                                           self._nice),
                                       name=self._name, daemon=True)
        with stop_signals_ignored_by_children():
            self._proc.start()
        return self

    def new_predictor(self) -> RemotePredictor:
        """A predictor for a new core (the ``CoreSettings.make_predictor`` of the hub)."""
        self._next += 1
        p = self._proxies[self._next] = RemotePredictor(self, self._next)
        self._out.append(("new", p.pid))
        return p

    def send(self, pid: int, u: Update) -> None:
        self._out.append(("u", pid, u))
        self.counters["updates_sent"] += 1

    def drop(self, pid: int) -> None:
        if self._proxies.pop(pid, None) is not None:
            self._out.append(("drop", pid))

    def queued(self) -> int:
        """Messages queued for the worker since the last :meth:`flush`."""
        return len(self._out)

    def behind(self) -> int:
        """Updates sent that the worker has not read yet."""
        return sum(p.sent - p.seen for p in self._proxies.values())

    def flush(self) -> None:
        """Send what was queued since the last flush (one batch; the queue's own thread
        writes it, so this never waits for the worker)."""
        if self._out and self._to is not None:
            self._to.put(self._out)
            self._out = []
            self.counters["batches_sent"] += 1

    def poll(self) -> int:
        """Take the states the worker sent, without waiting; returns how many batches."""
        n = 0
        while self._from is not None:
            try:
                batch = self._from.get_nowait()
            except queue.Empty:
                break
            self._apply(batch)
            n += 1
        return n

    def sync(self, idle: Callable[[], None] | None = None) -> bool:
        """Wait until the worker has read every update sent and sent every predictor's
        state fresh (the end: nothing left behind); ``idle`` is called every
        :data:`SYNC_IDLE_S` meanwhile (the hub keeps its broker connection alive). False when
        the worker died or stalled (logged; the products then have what it sent)."""
        if self._proc is None:
            return False
        self._syncs += 1
        token = self._syncs
        self._out.append(("sync", token))
        self.flush()
        last = time.monotonic()
        while True:
            if idle is not None:
                idle()
            try:
                batch = self._from.get(timeout=SYNC_IDLE_S)
            except queue.Empty:
                if not self._proc.is_alive() or time.monotonic() - last > SYNC_STALL_S:
                    log.error("the prediction worker %s; its last predictions are missing",
                              "died" if not self._proc.is_alive() else "stalled")
                    return False
                continue
            last = time.monotonic()
            if self._apply(batch) == token:
                return True

    def close(self) -> None:
        """Stop the worker (after :meth:`sync` for its last states)."""
        if self._proc is None:
            return
        with contextlib.suppress(OSError, ValueError):
            self._to.put(None)
        self._proc.join(5.0)
        if self._proc.is_alive():
            self._proc.kill()              # it ignores SIGTERM (_main)
            self._proc.join(5.0)
        for q in (self._to, self._from):
            q.close()
            q.cancel_join_thread()
        self._proc = None

    def _apply(self, batch: list[tuple[Any, ...]]) -> int | None:
        """Apply one batch of the worker's messages; the sync token it ends with, if any."""
        synced = None
        for msg in batch:
            what = msg[0]
            if what == "seen":
                _, pid, seen, utc, failures = msg
                p = self._proxies.get(pid)
                if p is not None:
                    p.seen = seen
                    if utc is not None:
                        p.seen_utc_s = utc
                self.counters["failures"] = failures
            elif what == "state":
                p = self._proxies.get(msg[1])
                if p is not None:
                    p.state = msg[2]
                    self.counters["states"] += 1
            elif what == "synced":
                synced = msg[1]
                self.counters["cpu_s"] = round(msg[2], 3)
        return synced


# --- the worker's side ----------------------------------------------------------------------------
@dataclass(eq=False)
class _Run:
    """One predictor in the worker, and what it has read."""

    predictor: Any
    sondes: dict[str, None]
    seen: int = 0
    utc_s: float | None = None
    changed: bool = True


def _main(make: Callable[[], Any], inbox: Any, outbox: Any, nice: int) -> None:
    """The worker process: batches in, states out, until None (or the hub dies). Ctrl-C
    (the terminal's SIGINT, sent to the whole process group) and a SIGTERM to the group (a
    service manager's stop) are the hub's to handle: it stops reading and then waits here
    for the last predictions. The worker is started with both ignored already
    (:meth:`PredictionWorker.start`); ignoring them here too covers a start outside the
    main thread, where that cannot be arranged. It is killed when the hub dies."""
    helper_of_the_parent(nice)
    runs: dict[int, _Run] = {}
    failures = 0
    while True:
        batch = inbox.get()
        if batch is None:
            return
        touched: dict[int, _Run] = {}
        out: list[tuple[Any, ...]] = []
        for msg in batch:
            what = msg[0]
            if what == "u":
                r = runs.get(msg[1])
                if r is None:
                    continue
                u: Update = msg[2]
                r.sondes.setdefault(u.sonde, None)
                try:
                    r.predictor.observe(u)
                except Exception:     # noqa: BLE001 - counted and logged, never fatal
                    failures += 1
                    log.exception("a prediction failed")
                r.seen += 1
                if u.time_utc_s is not None:
                    r.utc_s = u.time_utc_s
                if u.kind in _STATE_KINDS:
                    r.changed = True
                touched[msg[1]] = r
            elif what == "new":
                r = runs[msg[1]] = _Run(make(), {})
                sub = getattr(r.predictor, "subscribe", None)
                if sub is not None:
                    sub(lambda _pu, r=r: setattr(r, "changed", True))
            elif what == "drop":
                runs.pop(msg[1], None)
                touched.pop(msg[1], None)
            elif what == "sync":
                for pid, r in runs.items():
                    out.append(("seen", pid, r.seen, r.utc_s, failures))
                    out.append(("state", pid, _state(r)))
                    r.changed = False
                touched.clear()
                out.append(("synced", msg[1], time.process_time()))
        for pid, r in touched.items():
            out.append(("seen", pid, r.seen, r.utc_s, failures))
            if r.changed:
                out.append(("state", pid, _state(r)))
                r.changed = False
        if out:
            outbox.put(out)


def _state(r: _Run) -> PredictorState:
    p = r.predictor
    first = next(iter(r.sondes), None)
    return PredictorState(
        latest=p.latest(first) if first is not None else None, carp=p.carp_json(),
        summary=p.apply_to_summary({"sondes": [{"id": s} for s in r.sondes]}))
