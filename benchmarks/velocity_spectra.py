"""The GPS velocity's spectrum of every real D-file, to look for a sonde swinging under its
canopy (a pendulum of 1-3 s puts a peak at 0.3-1 Hz into the velocity it reports).

Per D-file (``ground.wind.realdrops.drop_cases``: the 4 Hz RD41 and 2 Hz RSS903 records),
the file's own descent (``AvapsSounding.descent``), the velocity from its speed and course
per component on a regular grid at the record's rate; single records more than
``--glitch-ms`` off a 9-record running median replaced by that median (the raw records hold
lines 20-120 m/s off, whose white spectrum would bury everything); Welch's power spectral
density (scipy, 256-record Hann segments, linear detrend per segment), east plus north,
averaged over bands. Prints one row per drop (m^2/s^2/Hz) and the band with the highest
density above 0.2 Hz, and writes JSON (default ``benchmarks/results/velocity_spectra.json``)::

    .venv/bin/python benchmarks/velocity_spectra.py [--glitch-ms 2]

A pendulum shows as a band above its neighbours; a spectrum falling with frequency has none.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy.signal import medfilt, welch

from ground.sources.avaps import read_dfile
from ground.wind.realdrops import drop_cases

REPO = Path(__file__).resolve().parent.parent
#: Band edges, Hz.
BANDS_HZ = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.3, 1.6, 2.0)


def velocity_grid(path: Path) -> tuple[float, np.ndarray, np.ndarray]:
    """(record interval s, east m/s, north m/s) of a D-file's descent on a regular grid."""
    rows = {}
    for e in read_dfile(path).descent:
        if e.speed_ms is None or e.course_deg is None or e.time_utc_s is None:
            continue
        c = math.radians(e.course_deg)
        rows.setdefault(e.time_utc_s, (e.speed_ms * math.sin(c), e.speed_ms * math.cos(c)))
    t = np.array(sorted(rows))
    ve, vn = np.array([rows[x] for x in t]).T
    dt = float(np.median(np.diff(t)))
    grid = np.arange(t[0], t[-1], dt)
    return dt, np.interp(grid, t, ve), np.interp(grid, t, vn)


def band_densities(dt_s: float, east: np.ndarray, north: np.ndarray, glitch_ms: float
                   ) -> tuple[int, list[float | None]]:
    """(records replaced, the mean PSD of east plus north in each band of BANDS_HZ)."""
    psd, replaced = None, 0
    for v in (east, north):
        med = medfilt(v, 9)
        bad = np.abs(v - med) > glitch_ms
        replaced += int(bad.sum())
        f, p = welch(np.where(bad, med, v), fs=1.0 / dt_s, nperseg=min(256, len(v)),
                     detrend="linear")
        psd = p if psd is None else psd + p
    out: list[float | None] = []
    for lo, hi in zip(BANDS_HZ[:-1], BANDS_HZ[1:], strict=True):
        m = (f >= lo) & (f < hi)
        out.append(round(float(psd[m].mean()), 4) if m.any() else None)
    return replaced, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--glitch-ms", type=float, default=2.0)
    ap.add_argument("--json", default=str(REPO / "benchmarks" / "results"
                                          / "velocity_spectra.json"))
    args = ap.parse_args()
    bands = [f"{lo:g}-{hi:g}" for lo, hi in zip(BANDS_HZ[:-1], BANDS_HZ[1:], strict=True)]
    print(f"{'drop':28s} {'rate':>5s} {'fixed':>5s} " + " ".join(f"{b:>8s}" for b in bands)
          + "  highest above 0.2 Hz")
    out = []
    for case in drop_cases(REPO / "tests" / "data"):
        if case.dfile is None:
            continue
        dt, east, north = velocity_grid(case.dfile)
        replaced, dens = band_densities(dt, east, north, args.glitch_ms)
        above = [(d, b) for d, b, lo in zip(dens, bands, BANDS_HZ, strict=False)
                 if d is not None and lo >= 0.2]
        top = max(above)[1] if above else "-"
        print(f"{case.name:28s} {1 / dt:4.0f}Hz {replaced:5d} "
              + " ".join("       -" if d is None else f"{d:8.3f}" for d in dens)
              + f"  {top}", flush=True)
        out.append({"drop": case.name, "family": case.family, "rate_hz": round(1 / dt, 2),
                    "replaced": replaced, "bands_hz": bands, "psd_m2_s2_hz": dens,
                    "highest_above_0.2_hz": top})
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"glitch_ms": args.glitch_ms, "drops": out},
                                          indent=1) + "\n", encoding="utf-8")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
