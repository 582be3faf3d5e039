"""Flight folders: where a run's raw log, products and recording go by default.

Standard library only, so that ``chutewind fly`` can name its folder before it imports the
station (0.15 s) and start the two processes sooner.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

#: The files of a flight folder (docs/ground.md): the station's raw log, fixes, binned
#: profile, summary and run record, the emulator's truth and run summary (``chutewind fly``),
#: the review recording (``chutewind review``).
RAWLOG_NAME = "raw.cwlog"
FIXES_NAME = "fixes.csv"
PROFILE_NAME = "profile.csv"
SUMMARY_NAME = "summary.json"
RUN_NAME = "run.json"
TRUTH_NAME = "truth.json"
SONDE_RUN_NAME = "sonde.json"
REVIEW_NAME = "review.rrd"


def make_folder(path: str | os.PathLike) -> Path:
    """Create the folder ``path`` and its parents (nothing if it is one already); returns it.
    GroundError naming it and why it cannot be made - a file in its place or above it,
    permissions."""
    from ground.errors import GroundError

    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as exc:
        q = p
        while not q.exists() and q != q.parent:
            q = q.parent
        raise GroundError(f"cannot create folder {p}: {q} is a file, not a folder",
                          data=str(p)) from exc
    except OSError as exc:
        raise GroundError(f"cannot create folder {p}: {exc.strerror or exc}",
                          data=str(p)) from exc
    return p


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


__all__ = ["FIXES_NAME", "PROFILE_NAME", "RAWLOG_NAME", "REVIEW_NAME", "RUN_NAME",
           "SONDE_RUN_NAME", "SUMMARY_NAME", "TRUTH_NAME", "default_flight_dir", "make_folder"]
