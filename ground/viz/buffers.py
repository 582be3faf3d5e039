"""Row buffers and per-sonde state of the Rerun logger (:mod:`ground.viz.logger`).

A :class:`Ctx` says where a row goes on the three timelines; :func:`index_groups` turns a
batch of them into ``send_columns`` index columns (rows without a UTC time get none on
``time_utc``); :class:`Rows` buffers one scalar entity; :class:`SondeView` is what the
logger keeps per sonde between flushes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr

from ground.geoexport import Ellipse
from ground.viz.style import TL_FIX, TL_RX, TL_UTC


@dataclass(frozen=True, slots=True)
class Ctx:
    """Where a row goes on the timelines: UTC (POSIX s or None), fix index, receive time
    (s since the first received data)."""

    utc: float | None
    seq: int
    rx: float


def index_groups(ctxs: list[Ctx]) -> list[tuple[np.ndarray, list[rr.TimeColumn]]]:
    """(row mask, time columns) for the rows with a UTC time and for those without (which
    get no ``time_utc``); empty groups are left out."""
    utc = np.array([math.nan if c.utc is None else c.utc for c in ctxs])
    seq = np.array([c.seq for c in ctxs], dtype=np.int64)
    rx = np.array([c.rx for c in ctxs], dtype=float)
    has = np.isfinite(utc)
    out = []
    for sel, with_utc in ((has, True), (~has, False)):
        if not sel.any():
            continue
        idx = [rr.TimeColumn(TL_FIX, sequence=seq[sel]),
               rr.TimeColumn(TL_RX, duration=rx[sel])]
        if with_utc:
            idx.append(rr.TimeColumn(TL_UTC, timestamp=utc[sel]))
        out.append((sel, idx))
    return out


class Rows:
    """Rows of one scalar entity waiting to be sent: ``width`` values per row."""

    __slots__ = ("width", "ctx", "vals")

    def __init__(self, width: int) -> None:
        self.width = width
        self.ctx: list[Ctx] = []
        self.vals: list[Any] = []

    def add(self, ctx: Ctx, vals: Any) -> None:
        self.ctx.append(ctx)
        self.vals.append(vals)

    def send(self, rec: rr.RecordingStream, path: str) -> int:
        """Send and clear; returns the number of rows sent."""
        n = len(self.ctx)
        if not n:
            return 0
        vals = np.asarray(self.vals, dtype=float).reshape(n, self.width)
        for sel, idx in index_groups(self.ctx):
            cols = rr.Scalars.columns(scalars=vals[sel].ravel())
            if self.width > 1:
                cols = cols.partition([self.width] * int(sel.sum()))
            rec.send_columns(path, indexes=idx, columns=cols)
        self.ctx.clear()
        self.vals.clear()
        return n


@dataclass(eq=False)
class SondeView:
    """What the logger keeps per sonde."""

    id: str
    paths: dict[str, str]
    # fixes waiting for the next flush: lat, lon, alt (m MSL), ctx, velocity (e, n, up)
    pending: list[tuple[float, float, float, Ctx, tuple[float, float, float] | None]] = \
        field(default_factory=list)
    # estimates waiting: lat, lon, alt (m MSL), wind e, wind n, ctx
    pending_winds: list[tuple[float, float, float, float, float, Ctx]] = \
        field(default_factory=list)
    last_alt: float | None = None
    last_t: float | None = None
    # every fix's time on the track axis, fix index and receive time (ascending)
    fix_t: list[float] = field(default_factory=list)
    fix_seq: list[int] = field(default_factory=list)
    fix_rx: list[float] = field(default_factory=list)
    landing_ctx: Ctx | None = None
    fixes: int = 0
    rejected: int = 0
    no_fix: int = 0
    in_fix_loss: bool = False
    reject_reasons: set[str] = field(default_factory=set)
    last_state: str = ""
    # the open track segment (world ENU and lat/lon) and its last point's time
    seg_index: int = -1
    seg_band: int | None = None
    seg_xyz: list[list[float]] = field(default_factory=list)       # [e, n, u] per point
    seg_ll: list[list[float]] = field(default_factory=list)        # [lat, lon] per point
    seg_ctx: Ctx | None = None
    seg_utc: list[float] = field(default_factory=list)  # per point (NaN: no UTC)
    # every segment logged: index -> (UTC, lat/lon, ENU of its points), how many of its
    # first points are hidden (before the release's run-in), and that run-in's start (UTC)
    segments: dict[int, tuple[list[float], list[list[float]], list[list[float]]]] = \
        field(default_factory=dict)
    hidden: dict[int, int] = field(default_factory=dict)
    run_in_utc: float | None = None
    pos_ctx: Ctx | None = None
    # winds: the latest estimate's time, one arrow per altitude band along the track
    est_ctx: Ctx | None = None
    band_arrows: dict[int, tuple[float, float, float, float, float]] = \
        field(default_factory=dict)     # band -> lat, lon, alt (m MSL), wind east, north
    bands_dirty: bool = False
    charts_dirty: bool = False
    chart_wall: float = -math.inf
    smoothed_drawn: bool = False
    # predictions: (lat, lon) of each, whether it had a wind to be confident in, the latest's
    # method and 90 % ellipse, the ellipses kept (one per km of height) and how many are drawn
    predictions: list[tuple[float, float]] = field(default_factory=list)
    prediction_confident: list[bool] = field(default_factory=list)
    prediction_method: str = ""
    methods_seen: list[str] = field(default_factory=list)
    prediction_ellipse: Ellipse | None = None
    ellipse_levels: set[int] = field(default_factory=set)
    ellipse_history: list[Ellipse] = field(default_factory=list)
    ellipses_drawn: int = 0
    prediction_ctx: Ctx | None = None
    predictions_dirty: bool = False
