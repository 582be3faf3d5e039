"""The hub's predictors in a process of their own (``ground.net.predict_worker``): fed the
cores' updates in batches while the hub reads on, they must end with the very products of
predictors run in the hub's own process - every update read, in order - whatever the
order the receptions came in (a core run again in order drops its old predictor)."""

from __future__ import annotations

import functools
import json
import os
import random

from ground.net.hub import CoreSettings, HubCore
from ground.net.predict_worker import PredictionWorker, RemotePredictor
from ground.predict import LivePredictor, PredictConfig
from ground.products import json_text
from ground.sonde import DEFAULT_SONDE
from ground.viz.procs import HELPER_NICE, HELPER_POLICY
from tests.support.net import T0_UTC_S, messages

#: the predictor of tests/net/test_hub_core.py, as a picklable factory (it is made in the
#: worker process)
MAKE = functools.partial(LivePredictor, DEFAULT_SONDE, ground_msl_m=0.0,
                         config=PredictConfig(min_interval_s=10.0))


def run_core(msgs, make, worker: PredictionWorker | None = None, sieve=None) -> HubCore:
    """A hub core fed ``msgs``; its predictors' updates handed over after every message
    (to the worker: flushed every 25 messages, its states taken as they come), all of them
    or those ``sieve`` passes (``CoreSettings.predictor_sieve``)."""
    core = HubCore("solo", "chutewind", CoreSettings(ground_msl_m=0.0, make_predictor=make,
                                                     predictor_sieve=sieve))
    core.set_listening(T0_UTC_S - 100.0)
    for i, (topic, payload) in enumerate(msgs):
        core.receive(topic, payload)
        while core.step():
            pass
        while core.predictions_due():
            core.predict_next()
        if worker is not None and i % 25 == 0:
            worker.flush()
            worker.poll()
    core.finish()
    if worker is not None:
        assert worker.sync()
    return core


def products(core: HubCore) -> dict[str, tuple[str, str]]:
    return {s: (json_text(core.summary(s)), repr(core.prediction_message(s)))
            for s in core.cores}


def test_predictions_in_a_worker_process_end_equal_to_in_process_ones(recorded) -> None:
    """The reference: predictors in the core's own process fed every update; the worker's
    are fed the updates :meth:`LivePredictor.sieve` passes (as the hub's are), in a shuffled
    order of receptions."""
    reference = run_core(messages(recorded), MAKE)
    shuffled = messages(recorded)
    random.Random(7).shuffle(shuffled)
    w = PredictionWorker(MAKE).start()
    try:
        got = run_core(shuffled, w.new_predictor, w, sieve=LivePredictor.sieve)
        # the worker runs below the hub's priority, under the idle policy (Linux)
        assert os.getpriority(os.PRIO_PROCESS, w._proc.pid) == min(
            os.getpriority(os.PRIO_PROCESS, 0) + HELPER_NICE, 19)
        assert os.sched_getscheduler(w._proc.pid) == os.SCHED_IDLE == HELPER_POLICY
        proxies = [c.predictor for c in got.cores.values()]
        assert all(isinstance(p, RemotePredictor) for p in proxies)
        # every update sent was read, none is waiting, nothing failed
        assert all(p.sent > 0 and p.seen == p.sent and p.lag_s() == 0.0 for p in proxies)
        assert w.behind() == 0 and w.counters["failures"] == 0
    finally:
        w.close()
    assert got.counters["reruns"] >= 1        # read out of order: cores made again, in order
    ref = products(reference)
    assert sorted(ref) == ["1", "2"]
    for summary, _ in ref.values():
        # the reference has predictions to compare (sonde predictions, then its landing)
        entry = json.loads(summary)["sondes"][0]
        assert entry["predicted_impacts"] and entry["predicted_landing"] is not None
        assert json.loads(summary)["prediction"]["counters"]["sonde_predictions"] >= 2
    assert products(got) == ref


def test_the_hubs_smoothing_pool_runs_below_its_priority() -> None:
    """The smoothings of sondes landing together must not take the cores from the hub's
    reading (docs/network.md): the pool's process runs HELPER_NICE below the hub, under
    SCHED_IDLE (Linux: a core only when nothing else wants it), while the hub keeps its
    own policy."""
    from tools.cmd_hub import smoothing_pool

    pool = smoothing_pool()
    try:
        got = pool.submit(os.getpriority, os.PRIO_PROCESS, 0).result(timeout=60)
        policy = pool.submit(os.sched_getscheduler, 0).result(timeout=60)
    finally:
        pool.shutdown()
    assert got == min(os.getpriority(os.PRIO_PROCESS, 0) + HELPER_NICE, 19)
    assert policy == os.SCHED_IDLE == HELPER_POLICY
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
