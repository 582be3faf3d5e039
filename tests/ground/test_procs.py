"""Child processes kept from a terminal's Ctrl-C from their first instruction
(ground.viz.procs.stop_signals_ignored_by_children), as the hub starts its prediction and
smoothing processes, and helpers that never outlive the hub
(ground.viz.procs.helper_of_the_parent)."""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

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


def _alive(pid: int) -> bool:
    """``pid`` runs (a zombie waiting for its reaper counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_a_helper_whose_parent_died_while_it_started_ends_at_once(tmp_path):
    # a hub SIGKILLed in the second its prediction worker spends importing left the worker
    # running for ever (seen after tests/net/test_hubs.py's killed hub on a loaded host):
    # the parent-death signal is asked for only once the helper runs, too late
    repo = Path(__file__).resolve().parents[2]
    subprocess.run([sys.executable, "-m", "tests.support.orphan", str(tmp_path)], cwd=repo,
                   check=True, timeout=60)
    pid = int((tmp_path / "pid").read_text())
    deadline = time.monotonic() + 30.0
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    alive = _alive(pid)
    if alive:
        os.kill(pid, signal.SIGKILL)
    assert not alive and not (tmp_path / "survived").exists()
