"""A parent that dies while its spawned helper is still starting
(``tests/ground/test_procs.py``): ``python -m tests.support.orphan OUT_DIR`` starts a helper
that calls :func:`ground.viz.procs.helper_of_the_parent` one second late - as a hub's
prediction worker does after its imports - writes the helper's pid to OUT_DIR/pid and exits
at once, without waiting for it."""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from pathlib import Path

from ground.viz.procs import helper_of_the_parent


def late_helper(out_dir: str) -> None:
    time.sleep(1.0)                  # the parent is gone by now
    helper_of_the_parent(0, None)
    (Path(out_dir) / "survived").write_text("the helper outlived its parent\n")
    time.sleep(30.0)


def main() -> None:
    out = Path(sys.argv[1])
    p = multiprocessing.get_context("spawn").Process(target=late_helper, args=(str(out),))
    p.start()
    (out / "pid").write_text(str(p.pid))
    os._exit(0)                      # no join, no atexit: the parent simply dies


if __name__ == "__main__":
    main()
