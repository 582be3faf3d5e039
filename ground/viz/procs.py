"""What the live-view options and child processes need without importing rerun (0.5 s): the
viewer's conventional ports, the parent-death signal for children, Ctrl-C kept from them,
and their stopping."""

from __future__ import annotations

import contextlib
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


def die_with_parent(sig: int = signal.SIGTERM) -> None:
    """In the child, before exec: ask Linux to send ``sig`` when the parent dies
    (prctl PR_SET_PDEATHSIG; SIGKILL for a child that ignores SIGTERM); elsewhere nothing
    (the server is stopped by close)."""
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, sig, 0, 0, 0)      # 1 = PR_SET_PDEATHSIG


@contextlib.contextmanager
def sigint_ignored_by_children(*, sigterm: bool = False) -> Iterator[None]:
    """Child processes started inside the block ignore SIGINT (and SIGTERM with
    ``sigterm``: what a service manager or ``kill -- -PGID`` sends the whole process group)
    from their first instruction.

    A terminal's Ctrl-C goes to the whole process group. A child that sets SIG_IGN itself
    does so only after its imports, and a Ctrl-C before then interrupts it with a
    KeyboardInterrupt. Here SIGINT is ignored while the block runs. An ignored signal stays
    ignored across exec, and a Python child then keeps it ignored (its KeyboardInterrupt
    handler replaces only the default). A Ctrl-C that comes during the block itself - the
    few milliseconds of a process start - is lost. Outside the main thread it does nothing
    (only the main thread may set signal handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    sigs = (signal.SIGINT, signal.SIGTERM) if sigterm else (signal.SIGINT,)
    old = {s: signal.signal(s, signal.SIG_IGN) for s in sigs}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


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


__all__ = ["DEFAULT_VIEWER_PORT", "DEFAULT_WEB_PORT", "DEFAULT_WEB_GRPC_PORT",
           "die_with_parent", "terminate"]
