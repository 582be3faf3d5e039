"""What the live-view options and child processes need without importing rerun (0.5 s): the
viewer's conventional ports, the parent-death signal for children, the stop signals kept
from a hub's helpers, and their stopping."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator

#: The native viewer's conventional gRPC port (rerun's default).
DEFAULT_VIEWER_PORT = 9876
#: Web viewer: HTTP port and the gRPC proxy port it serves.
DEFAULT_WEB_PORT = 9090
DEFAULT_WEB_GRPC_PORT = 9877


def die_with_parent(sig: int = signal.SIGTERM, parent_pid: int | None = None) -> None:
    """In the child (before exec, or first thing in a helper process): ask Linux to send
    ``sig`` when the parent dies (prctl PR_SET_PDEATHSIG; SIGKILL for a child that ignores
    SIGTERM); elsewhere nothing (the server is stopped by close).

    The request only covers a parent alive when it is made: a spawned helper makes it after
    its interpreter's start and imports (a second or more), and a parent killed in that
    window would leave it running for ever, reparented. So with ``parent_pid`` (the parent
    that started it) a child whose parent is no longer ``os.getppid()`` once the request is
    made sends itself ``sig`` at once."""
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, sig, 0, 0, 0)      # 1 = PR_SET_PDEATHSIG
    if parent_pid is not None and os.getppid() != parent_pid:
        os.kill(os.getpid(), sig)


#: What a terminal's Ctrl-C (SIGINT) and a service manager's stop (SIGTERM, ``kill --
#: -PGID``) send the whole process group: a hub's helper processes leave both to the hub.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Niceness a hub's helper process adds to itself (:func:`helper_of_the_parent`): its
#: predictions and smoothings wait, the hub's reading of the messages comes first.
HELPER_NICE = 10
#: The Linux scheduling policy a hub's helper process takes (:func:`helper_of_the_parent`;
#: None where the platform has none): ``SCHED_IDLE`` runs it only on a core nothing else
#: wants, and a waking hub takes the core from it at once. A niced process still gets a
#: share of a core against the hub: through the releases and landings of 100 sondes the
#: hub's thread waited for a core about a quarter of each second with niced helpers, a
#: sixth with these (``/proc/PID/schedstat``; docs/network.md).
HELPER_POLICY: int | None = getattr(os, "SCHED_IDLE", None)


@contextlib.contextmanager
def stop_signals_ignored_by_children() -> Iterator[None]:
    """Child processes started inside the block ignore :data:`STOP_SIGNALS` from their
    first instruction.

    A terminal's Ctrl-C goes to the whole process group. A child that sets SIG_IGN itself
    does so only after its imports, and a Ctrl-C before then interrupts it with a
    KeyboardInterrupt. Here the signals are ignored while the block runs. An ignored signal
    stays ignored across exec, and a Python child then keeps it ignored (its
    KeyboardInterrupt handler replaces only the default). A signal that comes during the
    block itself - the few milliseconds of a process start - is lost. Outside the main
    thread it does nothing (only the main thread may set signal handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, signal.SIG_IGN) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def helper_of_the_parent(nice: int = HELPER_NICE, policy: int | None = HELPER_POLICY
                         ) -> None:
    """In a helper process (a hub's prediction worker, its smoothing pool), first thing:
    ignore :data:`STOP_SIGNALS` - the parent handles them and then finishes with the
    helper's help - die with the parent (SIGKILL: SIGTERM is ignored; at once if the
    parent died while the helper started), add ``nice`` to its
    niceness (``os.nice``) and take the scheduling ``policy`` (:data:`HELPER_POLICY`;
    ``os.sched_setscheduler``, which needs no privilege to lower a process); where either is
    not allowed it keeps the parent's. It covers a start outside the main thread, where
    :func:`stop_signals_ignored_by_children` cannot be arranged."""
    for s in STOP_SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    import multiprocessing  # loaded already in a helper; 15 ms for the module's other users

    parent = multiprocessing.parent_process()
    die_with_parent(signal.SIGKILL, parent.pid if parent is not None else None)
    if nice:
        with contextlib.suppress(OSError):
            os.nice(nice)
    if policy is not None:
        with contextlib.suppress(OSError, AttributeError):
            os.sched_setscheduler(0, policy, os.sched_param(0))


def terminate(proc: subprocess.Popen, timeout_s: float = 5.0) -> None:
    """SIGTERM a process we started and wait for it; SIGKILL if it is still there after
    ``timeout_s``."""
    if proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5.0)


__all__ = ["DEFAULT_VIEWER_PORT", "DEFAULT_WEB_GRPC_PORT", "DEFAULT_WEB_PORT", "HELPER_NICE",
           "HELPER_POLICY",
           "STOP_SIGNALS", "die_with_parent", "helper_of_the_parent",
           "stop_signals_ignored_by_children", "terminate"]
