"""Flight folders: where a run's raw log, products and recording go by default.

Standard library only, so that ``chutewind fly`` can name its folder before it imports the
station (0.15 s) and start the two processes sooner.
"""

from __future__ import annotations

import os
import time
from pathlib import Path


def default_flight_dir(root: str | os.PathLike = "flights", now_unix: float | None = None
                       ) -> Path:
    """``flights/<UTC timestamp>/`` (``20261207T153012Z``), made unique with a suffix."""
    t = time.time() if now_unix is None else now_unix
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(t))
    base = Path(root) / stamp
    p, k = base, 1
    while p.exists():
        k += 1
        p = base.with_name(f"{stamp}-{k}")
    return p


__all__ = ["default_flight_dir"]
