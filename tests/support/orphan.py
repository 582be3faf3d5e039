"""A parent that dies while its spawned helper is still starting
(``tests/ground/test_procs.py``): ``python -m tests.support.orphan OUT_DIR`` starts a helper
that calls :func:`ground.viz.procs.helper_of_the_parent` only once its parent is gone - as a
hub's prediction worker does when the hub dies during its imports - writes the helper's pid
to OUT_DIR/pid and exits at once, without waiting for it."""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from pathlib import Path

from ground.viz.procs import helper_of_the_parent


def late_helper(out_dir: str, parent_pid: int) -> None:
    deadline = time.monotonic() + 30.0
    while os.getppid() == parent_pid and time.monotonic() < deadline:
        time.sleep(0.02)             # until the parent is gone (reparented)
    if os.getppid() == parent_pid:
        (Path(out_dir) / "survived").write_text("the parent never died\n")
        return
    helper_of_the_parent(0, None)
    (Path(out_dir) / "survived").write_text("the helper outlived its parent\n")
    time.sleep(30.0)


def main() -> None:
    out = Path(sys.argv[1])
    p = multiprocessing.get_context("spawn").Process(target=late_helper,
                                                     args=(str(out), os.getpid()))
    p.start()
    (out / "pid").write_text(str(p.pid))
    os._exit(0)                      # no join, no atexit: the parent simply dies


if __name__ == "__main__":
    main()
