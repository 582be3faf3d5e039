"""What UBX's vertical velocity buys: descent-rate and wind error, NMEA vs UBX, same flights.

For every shipped scenario and a few receiver seeds, the emulator flies the same truth with
the same receiver errors twice (:func:`firmware_sim.sonde.run_sonde`, virtual time):

- **NMEA**: the receiver prints GGA+RMC+VTG+GSA, the sonde relays them (``--proto nmea``);
- **UBX**: the receiver is a u-blox (``[receiver] protocol = "ubx"``): the firmware configures
  it over UBX-CFG, it prints NAV-PVT - the same position and horizontal velocity errors (one
  seed, one stream of innovations), plus the vertical velocity NMEA has not (white noise,
  ``vel_sigma_v_ms``) and its accuracy estimates - and the sonde relays it (``--proto ubx``).

The station (:class:`ground.station.Station`, the scenario's sonde) reads each downlink.
Scored against the emulator's truth, per flight:

- **descent rate**: RMS of the station's live vertical-velocity estimate (the wind filter's
  state) minus the true vertical velocity at the same instant, from 10 s after release to
  5 s before impact;
- **wind**: RMS vector error of the smoothed profile (the product) and of the live estimates
  binned the same way, against the bin-averaged true wind (``bench_winds``' scoring: 50 m
  bins from 200 m below the release to 100 m above the ground);
- **the promise**: how often the true wind falls within the live estimates' own 1-sigma
  (per component, over the same span; 68 % if the sigmas are honest) - UBX hands the filter
  the receiver's velocity accuracy (``sAcc``), NMEA leaves it to the filter's default;
- **attribution**: the same UBX epochs through the batch filter (:func:`ground.wind.batch.
  estimate_winds`) with and without their vertical velocity (``use_climb``), so the share of
  the difference that is velD's, and not UBX's finer print or accuracy fields, is shown.

    .venv/bin/python benchmarks/bench_ubx.py [--seeds 3] [--rates 1,5] [--json PATH]

It measures; it has no target (docs/ubx.md quotes its numbers).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_winds import BIN_M, bin_rows, score, station_sonde
from harness import station_run


def variant(sc, protocol: str, rate_hz: int, seed: int):  # noqa: ANN001, ANN201
    """The scenario with its receiver speaking ``protocol`` at ``rate_hz`` (38,400 baud above
    1 Hz, as bench_winds), seed ``seed``, the downlink relaying it."""
    from firmware_sim.firmware.config import for_receiver

    rx = sc.receiver
    baud = rx.baud if rate_hz <= 1 else max(rx.baud, 38400)
    rx = dataclasses.replace(rx, rate_hz=rate_hz, baud=baud, seed=seed, protocol=protocol)
    return dataclasses.replace(sc, receiver=rx, firmware=for_receiver(sc.firmware, rx),
                               downlink=dataclasses.replace(sc.downlink, proto=protocol))


def fly(sc, truth, path: Path) -> list:  # noqa: ANN001
    """Fly ``sc`` into a raw log at ``path``; returns its chunks."""
    from firmware_sim.sonde import run_sonde
    from protocol.clock import VirtualClock
    from protocol.links import open_link
    from protocol.rawlog import read_rawlog

    clock = VirtualClock()
    link = open_link(str(path), clock=clock)
    try:
        run_sonde(sc, link, clock=clock, truth=truth)
    finally:
        link.close()
    return list(read_rawlog(path))


def station_scores(sc, truth, chunks: list) -> dict:  # noqa: ANN001
    """The station over ``chunks``: descent-rate RMS, smoothed and live wind RMS."""
    climbs: list[tuple[float, float]] = []  # (UTC of the estimate, estimated climb)

    def on_update(u) -> None:  # noqa: ANN001
        if u.kind == "estimate" and u.estimate is not None and u.time_utc_s is not None:
            climbs.append((u.time_utc_s, u.estimate.climb_ms))

    st, station_s = station_run(sc, chunks, sonde=station_sonde(sc), observers=(on_update,))
    (sid,) = st.sondes
    s = st.sondes[sid]
    lo = sc.release.ground_msl_m + 100.0
    hi = truth.release_pos_m[2] - 200.0
    smoothed = {r.alt_msl_m: (r.wind_e_ms, r.wind_n_ms) for r in st.profile(sid)}
    live = bin_rows(np.array([x.alt_msl_m for x in s.live]),
                    np.array([x.wind_e_ms for x in s.live]),
                    np.array([x.wind_n_ms for x in s.live]))
    out = {"descent_rate_rms_ms": round(climb_rms(climbs, truth), 4),
           "live_within_1sigma": round(coverage(s.live, sc, lo, hi), 4)}
    for name, binned in (("smoothed", smoothed), ("live", live)):
        rms, n, *_ = score(binned, sc, lo, hi)
        out[name] = {"rms_ms": round(rms, 4), "bins": n}
    out["station_s"] = round(station_s, 3)
    return out


def coverage(live: list, sc, lo: float, hi: float) -> float:  # noqa: ANN001
    """Fraction of live wind components within their 1-sigma of the true wind there."""
    from physics.wind import components_of

    est = [x for x in live if lo <= x.alt_msl_m <= hi]
    if not est:
        return math.nan
    alt = np.array([x.alt_msl_m for x in est])
    te, tn = (np.broadcast_to(np.asarray(x, dtype=float), alt.shape)
              for x in components_of(sc.wind.field, alt, 0.0))  # a constant field: scalars
    inside = [abs(x.wind_e_ms - e) <= x.sigma_e_ms for x, e in zip(est, te, strict=True)]
    inside += [abs(x.wind_n_ms - n) <= x.sigma_n_ms for x, n in zip(est, tn, strict=True)]
    return float(np.mean(inside))


def climb_rms(climbs: list[tuple[float, float]], truth) -> float:  # noqa: ANN001
    """RMS of estimated minus true vertical velocity, 10 s after release to 5 s before
    impact (UTC times of the estimates)."""
    if not climbs:
        return math.nan
    utc = np.array([c[0] for c in climbs])
    t = utc - truth.utc0_s
    sel = (t > truth.release_t_s + 10.0) & (t < truth.impact_t_s - 5.0)
    if not sel.any():
        return math.nan
    _, vel = truth.sample(t[sel])
    est = np.array([c[1] for c in climbs])[sel]
    return float(np.sqrt(np.mean((est - vel[:, 2]) ** 2)))


def batch_scores(sc, truth, chunks: list) -> dict:  # noqa: ANN001
    """The batch filter over the decoded UBX epochs after release, with and without velD."""
    from ground.wind.batch import estimate_winds
    from protocol.epoch import Epoch
    from protocol.ubx import UbxDecoder

    dec = UbxDecoder()
    items = [o for c in chunks for o in dec.feed(c.data, c.rx_time_s)] + dec.flush()
    epochs = [o for o in items if isinstance(o, Epoch) and o.has_position]
    start = truth.utc0_s + truth.release_t_s
    lo = sc.release.ground_msl_m + 100.0
    hi = truth.release_pos_m[2] - 200.0
    out = {}
    for use in (True, False):
        live, smoothed = estimate_winds(epochs, station_sonde(sc), start_time_s=start,
                                        use_climb=use)
        binned = bin_rows(np.array([x.alt_msl_m for x in smoothed]),
                          np.array([x.wind_e_ms for x in smoothed]),
                          np.array([x.wind_n_ms for x in smoothed]))
        rms, *_ = score(binned, sc, lo, hi)
        key = "with_vel_d" if use else "without_vel_d"
        out[key] = {"smoothed_rms_ms": round(rms, 4),
                    "descent_rate_rms_ms": round(climb_rms(
                        [(x.t_s, x.climb_ms) for x in live], truth), 4)}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3, help="receiver seeds per case (3)")
    ap.add_argument("--rates", default="1,5", help="receiver rates, Hz (1,5)")
    ap.add_argument("--scenarios", default="c9_10k,g12_25k,shear,sinusoid")
    ap.add_argument("--json", default=str(Path(__file__).parent / "results" /
                                          "bench_ubx.json"))
    args = ap.parse_args(argv)

    from firmware_sim.scenario import load_scenario
    from firmware_sim.world import fly_truth

    rates = [int(r) for r in args.rates.split(",")]
    results: dict = {"benchmark": "bench_ubx", "python": platform.python_version(),
                     "bin_m": BIN_M, "cases": []}
    print(f"{'scenario':10s} {'rate':>5s} {'seed':>4s} | descent rate RMS (m/s) NMEA  UBX | "
          "smoothed wind RMS (m/s) NMEA  UBX | UBX batch, without velD: descent  wind")
    wall0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_ubx_") as tmpdir:
        tmp = Path(tmpdir)
        for name in args.scenarios.split(","):
            base = load_scenario(name)
            truth = fly_truth(base)
            for rate in rates:
                rows = []
                for seed in range(1, args.seeds + 1):
                    row = {"seed": seed}
                    for proto in ("nmea", "ubx"):
                        sc = variant(base, proto, rate, seed)
                        chunks = fly(sc, truth, tmp / f"{name}_{rate}_{seed}_{proto}.rawlog")
                        row[proto] = station_scores(sc, truth, chunks)
                        if proto == "ubx":
                            row["ubx_batch"] = batch_scores(sc, truth, chunks)
                    rows.append(row)
                    n, u, b = row["nmea"], row["ubx"], row["ubx_batch"]["without_vel_d"]
                    print(f"{name:10s} {rate:4d}Hz {seed:4d} | "
                          f"{n['descent_rate_rms_ms']:27.3f} {u['descent_rate_rms_ms']:5.3f} | "
                          f"{n['smoothed']['rms_ms']:28.3f} {u['smoothed']['rms_ms']:5.3f} | "
                          f"{b['descent_rate_rms_ms']:31.3f} {b['smoothed_rms_ms']:6.3f}",
                          flush=True)
                med = {f"{p}_{k}": float(np.median([
                    r[p]["descent_rate_rms_ms"] if k == "descent" else
                    r[p]["live_within_1sigma"] if k == "coverage" else r[p][k]["rms_ms"]
                    for r in rows])) for p in ("nmea", "ubx")
                    for k in ("descent", "smoothed", "live", "coverage")}
                for use in ("with_vel_d", "without_vel_d"):
                    for k in ("descent_rate_rms_ms", "smoothed_rms_ms"):
                        med[f"ubx_batch_{use}_{k}"] = float(np.median(
                            [r["ubx_batch"][use][k] for r in rows]))
                results["cases"].append({"scenario": name, "rate_hz": rate, "runs": rows,
                                         "median": med})
    results["wall_s"] = round(time.perf_counter() - wall0, 1)
    print("\nmedians over seeds (m/s):   descent rate NMEA -> UBX | smoothed wind NMEA -> UBX"
          " | live wind NMEA -> UBX | UBX batch wind with / without velD | live within 1 sigma"
          " NMEA -> UBX")
    for c in results["cases"]:
        m = c["median"]
        print(f"  {c['scenario']:10s} {c['rate_hz']:2d} Hz  {m['nmea_descent']:.3f} -> "
              f"{m['ubx_descent']:.3f} | {m['nmea_smoothed']:.3f} -> {m['ubx_smoothed']:.3f} | "
              f"{m['nmea_live']:.3f} -> {m['ubx_live']:.3f} | "
              f"{m['ubx_batch_with_vel_d_smoothed_rms_ms']:.3f} / "
              f"{m['ubx_batch_without_vel_d_smoothed_rms_ms']:.3f} | "
              f"{100 * m['nmea_coverage']:.0f} % -> {100 * m['ubx_coverage']:.0f} %")
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {out} ({results['wall_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
