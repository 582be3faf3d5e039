"""Child processes kept from a terminal's Ctrl-C from their first instruction
(ground.viz.procs.stop_signals_ignored_by_children), as the hub starts its prediction and
smoothing processes."""

from __future__ import annotations

import multiprocessing
import os
import signal
import time

from ground.viz.procs import stop_signals_ignored_by_children


def _nap() -> None:
    time.sleep(1.0)


def _spawn_and_interrupt(ignored: bool) -> int:
    """Start a spawned child and SIGINT it at once (during its interpreter's start-up and
    imports); its exit code."""
    p = multiprocessing.get_context("spawn").Process(target=_nap)
    if ignored:
        with stop_signals_ignored_by_children():
            p.start()
    else:
        p.start()
    time.sleep(0.05)
    os.kill(p.pid, signal.SIGINT)
    p.join(30)
    return p.exitcode


def test_a_child_started_inside_ignores_sigint_during_its_start_up():
    before = signal.getsignal(signal.SIGINT)
    assert _spawn_and_interrupt(ignored=True) == 0
    # the parent's own handler is back once the block ends
    assert signal.getsignal(signal.SIGINT) is before


def test_a_child_started_outside_is_interrupted_by_sigint():
    # the reference: without the block, the same SIGINT ends the child with an error
    assert _spawn_and_interrupt(ignored=False) != 0
