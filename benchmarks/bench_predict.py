"""Benchmark: live impact prediction scored against the emulator's truth - how close the
predicted landing is, and how often the truth falls inside the CEP it claims.

    .venv/bin/python benchmarks/bench_predict.py [--soundings N] [--seeds 3] [--g12-seeds 1]
                                                 [--payload-seeds 4] [--no-carp] [--jobs N]
                                                 [--sonde-only | --payload-only] [--json PATH]

A line per flight on stderr as it lands (its ``boundary_layer`` misses at the quarters), the
tables on stdout at the end; the JSON keeps every scored prediction (``scored``) beside the
summaries. Timed on 2026-12-20 with ``--jobs 2`` on a 2-core machine shared with two other
benchmarks: 36 min (``--sonde-only --no-carp --seeds 1``: 22 min).

Every flight is the real pipeline: a scenario flown by the sonde emulator in-process
(``firmware_sim``: truth flight, GPS receiver model, firmware, downlink bytes on a virtual
clock), the bytes fed to the ground station (``ground.station.Station``) with the live
predictors subscribed (``ground.predict.LivePredictor``, one per method, all on the same
flight); scores against the emulator's truth (``firmware_sim.world.Truth``, its chart for
lat/lon). ``benchmarks/harness.py`` flies them.

Flights (``sonde``):

- the real soundings: the 55 IEM soundings of 1999-05-04 00Z whose winds cover the drop
  (``benchmarks/fit_wind_below.py``), the default sonde released 10,000 ft above each
  sounding's surface, 1 Hz receiver (``harness.sounding_scenario``, receiver seed 1).
  **Cross-validated**: the model of the winds below (``ground.predict.below``) is fitted
  (``fit_wind_below.fold_structures``) on half of the stations (alternate stations in name
  order) plus the soundings of other days, and scores the other half; then the halves swap.
  No sounding is scored by a model that saw it;
- the shipped scenarios ``shear`` (a veering, strengthening wind with a sharp shear),
  ``sinusoid`` (10 +- 6 m/s over 1.5 km), ``g12_25k`` (25,000 ft MSL through the OUN
  sounding of 2023-05-22 12Z, not in the fit) and ``c9_10k`` (constant 10 m/s), receiver
  seeds 1..N, with the model as shipped (``FITTED``, fitted on every sounding).

Methods (``METHODS``), all on the same flights:

- ``persistence``: the wind at the sonde held to the ground;
- ``boundary_layer``: the fitted mean wind below (the default);
- ``prior_1ms``, ``prior_2ms``, ``prior_4ms``: a prior profile = the true wind plus an error
  of 1, 2, 4 m/s per component correlated over 3 km (Gauss-Markov, drawn from the flight's
  seed), its sigma stated (``--prior-sigma-ms``);
- ``prior_10ms_off``: a prior 10 m/s off (the true wind plus a constant 10 m/s in a random
  direction), its sigma not stated (the fitted default) - the badly wrong forecast.

Per method and quarter of the descent (25/50/75/90 %: the first prediction below that
altitude) the median miss, the median predicted CEP50, and how often the truth fell inside
the predicted CEP50 and CEP90 and inside the predicted 1-sigma ellipse (nominal 39.3 % for a
Gaussian) and the 90 % ellipse (2.146 times it), with the number of predictions (one per
flight per quarter).
Also the first prediction of each flight (at release: ``no_wind_yet``, or the prior).

``carp`` (real soundings): the live CARP of a C-9 112 kg aimed at the sonde's true landing
point, on the scenario's run-in from its release altitude, with only the wind errors in its
Monte Carlo (the payload's own are checked in bench_carp.py); at each quarter of the sonde's
descent the payload is dropped from that CARP through the true wind: the miss against the
CARP's CEP50/CEP90. ``payload`` and ``cost`` as below.

- ``payload``: the full-size payload (C-9, 112 kg: the default sonde's A/m) leaving the same
  aircraft ``delay`` s after the sonde, predicted from the sonde (``PayloadPlan(delay_s)``), vs
  the payload flown by the physics from the aircraft's position then through the scenario wind
  (steady, and drifting 1.8 m/s per hour), at three moments: when the payload leaves, when the
  sonde is half-way down, and when the sonde has landed (target: median < 30 m at 10,000 ft);
  and how often payloads drawn with their own errors (``ErrorSources()``: mass, drag, area,
  horizontal drag, release timing; ``PAYLOAD_TRUTHS`` per case) land inside the predicted
  CEP50 and CEP90. ``--payload-only``: this part alone.
- ``cost``: prediction time per update, and the station's wall time on one flight with and
  without the predictor (baseline: the same flight, same run) and with a fresh flight of the
  remaining fall at every prediction (the template reuse switched off).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fit_wind_below  # noqa: E402
import harness  # noqa: E402
from harness import emulate, sonde_of, with_seed  # noqa: E402

from firmware_sim.scenario import Scenario, load_scenario  # noqa: E402
from firmware_sim.world import Truth  # noqa: E402
from ground.carp import (
    Approach,
    Drop,
    ErrorSources,
    Payload,
    Target,
    fly_payload,
    gauss_markov_paths,
    monte_carlo,
)
from ground.predict import (
    CarpPlan,
    LivePredictor,
    PayloadPlan,
    PredictConfig,
    PredictionUpdate,
    SondePredictor,
    WindStructure,
)
from ground.station import Station
from physics.geodesy import LocalChart, distance_m
from physics.profiles import WindProfile
from physics.trajectory import Release, simulate
from physics.wind import components_of
from protocol.links.base import Chunk

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = ("shear", "sinusoid", "g12_25k", "c9_10k")
FRACTIONS = (0.25, 0.50, 0.75, 0.90)
PRIOR_LENGTH_M = 3000.0
METHODS = ("persistence", "boundary_layer", "prior_1ms", "prior_2ms", "prior_4ms",
           "prior_10ms_off")
#: the benchmark's targets (docs/carp.md): CEP90 and CEP50 coverage windows at every quarter;
#: the no-prior median misses at 50 % and 25 %; the priors' gain at 25 % and 50 %
CEP90_WINDOW = (0.85, 0.95)
CEP50_WINDOW = (0.40, 0.60)
MISS_TARGETS_M = {"0.50": 520.0, "0.25": 850.0}
#: payloads per payload case drawn with their own errors (ErrorSources()) to score the
#: predicted impact's CEPs
PAYLOAD_TRUTHS = 200
PRIOR_GAIN = 0.30
MEASURED_BEFORE_M = 1000.0
#: the live CARP's Monte Carlo with the wind errors only
WIND_ONLY = ErrorSources(mass_rel_sigma=0.0, cd_vertical_rel_sigma=0.0, area_rel_sigma=0.0,
                         cd_horizontal_range=None, timing_sigma_s=0.0)


def station_run(scn: Scenario, chunks: list[Chunk], **live_kw: object
                ) -> tuple[Station, LivePredictor, float]:
    """The ground station over the chunks with a live predictor; wall seconds."""
    sonde = sonde_of(scn)
    live = LivePredictor(sonde, ground_msl_m=scn.release.ground_msl_m, **live_kw)
    st, wall_s = harness.station_run(scn, chunks, sonde=sonde, observers=(live.observe,))
    return st, live, wall_s


def truth_impact(truth: Truth) -> tuple[float, float]:
    lat, lon = truth.chart.to_geodetic(truth.impact_pos_m[0], truth.impact_pos_m[1])
    return float(lat), float(lon)


def _levels(scn: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    z = np.arange(scn.release.ground_msl_m - 200.0, scn.release.alt_msl_m + 600.0, 50.0)
    we, wn = components_of(scn.wind.field, z, scn.release.delay_s)
    return (z, np.broadcast_to(np.asarray(we, dtype=float), z.shape),
            np.broadcast_to(np.asarray(wn, dtype=float), z.shape))


def forecast(scn: Scenario, seed: int, bias_ms: float = 1.5, noise_ms: float = 1.0,
             length_m: float = 1500.0, sigma_ms: float = 1.5) -> WindProfile:
    """A synthetic forecast: the true wind at release time plus a bias and correlated noise
    (bench_carp.py's forecast)."""
    rng = np.random.default_rng(1000 + seed)
    z, we, wn = _levels(scn)
    b = rng.normal(0.0, bias_ms, 2)
    ne = gauss_markov_paths(rng, z, 1, length_m)[:, 0] * noise_ms
    nn = gauss_markov_paths(rng, z, 1, length_m)[:, 0] * noise_ms
    return WindProfile(z, we + b[0] + ne, wn + b[1] + nn, np.full(z.size, sigma_ms),
                       source=f"forecast (truth + {bias_ms} m/s bias + {noise_ms} m/s noise)",
                       fmt="synthetic")


def prior_with_error(scn: Scenario, seed: int, sigma_ms: float,
                     length_m: float = PRIOR_LENGTH_M) -> WindProfile:
    """The true wind plus an error of ``sigma_ms`` per component, Gauss-Markov over
    ``length_m`` (seeded per flight and sigma); no sigma column (it is stated instead)."""
    rng = np.random.default_rng([seed, int(round(sigma_ms * 10))])
    z, we, wn = _levels(scn)
    ee = gauss_markov_paths(rng, z, 1, length_m)[:, 0] * sigma_ms
    en = gauss_markov_paths(rng, z, 1, length_m)[:, 0] * sigma_ms
    return WindProfile(z, we + ee, wn + en, source=f"truth + {sigma_ms} m/s errors",
                       fmt="synthetic")


def prior_off(scn: Scenario, seed: int, off_ms: float = 10.0) -> WindProfile:
    """The true wind plus a constant ``off_ms`` in a random direction (seeded)."""
    a = np.random.default_rng([seed, 99]).uniform(0.0, 2.0 * math.pi)
    z, we, wn = _levels(scn)
    return WindProfile(z, we + off_ms * math.sin(a), wn + off_ms * math.cos(a),
                       source=f"truth + {off_ms} m/s off", fmt="synthetic")


def method_kwargs(method: str, scn: Scenario, seed: int) -> dict[str, object]:
    """The LivePredictor settings of a benchmark method (module docstring)."""
    if method in ("persistence", "boundary_layer"):
        return {"config": PredictConfig(below=method)}
    if method == "prior_10ms_off":
        return {"prior": prior_off(scn, seed)}
    sigma = float(method.removeprefix("prior_").removesuffix("ms"))
    return {"prior": prior_with_error(scn, seed, sigma),
            "config": PredictConfig(prior_sigma_ms=sigma)}


def at_fraction(preds: list, scn: Scenario, frac: float) -> object | None:
    top, g = scn.release.alt_msl_m, scn.release.ground_msl_m
    z = top - frac * (top - g)
    return next((p for p in preds if p.from_alt_msl_m <= z), None)


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


# --- the sonde ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scored:
    """One prediction scored: the flight, the quarter, miss and CEPs (m), its method, and
    ``ellipse_r``: the truth's distance from the prediction in units of its 1-sigma ellipse
    (the Mahalanobis distance; inf for a degenerate ellipse)."""

    flight: str
    fraction: float
    descended_m: float
    miss_m: float
    cep50_m: float
    cep90_m: float
    method: str
    ellipse_r: float


#: the 2-D Gaussian's shares inside its 1-sigma ellipse and the radius of its 90 % ellipse:
#: P(r <= k) = 1 - exp(-k^2 / 2)
ELLIPSE_1SIGMA_SHARE = 1.0 - math.exp(-0.5)
ELLIPSE90_K = math.sqrt(-2.0 * math.log(0.1))


def ellipse_r(de_m: float, dn_m: float, major_m: float, minor_m: float,
              orientation_deg: float) -> float:
    """Mahalanobis distance of the offset (east, north, m) under the 1-sigma ellipse whose
    major axis has the compass bearing ``orientation_deg``."""
    if not (major_m > 0 and minor_m > 0):
        return math.inf
    th = math.radians(orientation_deg)
    a = (de_m * math.sin(th) + dn_m * math.cos(th)) / major_m
    b = (de_m * math.cos(th) - dn_m * math.sin(th)) / minor_m
    return math.hypot(a, b)


def carp_plan(scn: Scenario, truth: Truth) -> CarpPlan:
    lat, lon = truth_impact(truth)
    rel = scn.release
    return CarpPlan(Target(lat, lon, rel.ground_msl_m),
                    Approach(rel.heading_deg, rel.airspeed_kias,
                             rel.alt_msl_m - rel.ground_msl_m),
                    Payload.from_system("C-9", 112.0), sources=WIND_ONLY, members=1000)


def fly(name: str, scn: Scenario, structure: WindStructure | None, prior_seed: int, *,
        methods: tuple[str, ...] = METHODS, carp: bool = False) -> dict:
    """One flight, every method's live predictor on it (the priors' errors drawn from
    ``prior_seed``, one per flight): the scored predictions per method, the first
    prediction, and (``carp``) the live CARP's drops."""
    truth, chunks = emulate(scn)
    sonde = sonde_of(scn)
    lives = {m: LivePredictor(sonde, ground_msl_m=scn.release.ground_msl_m,
                              structure=structure, **method_kwargs(m, scn, prior_seed))
             for m in methods}
    carps: list[PredictionUpdate] = []
    if carp:
        lives["carp"] = LivePredictor(sonde, ground_msl_m=scn.release.ground_msl_m,
                                      structure=structure, carp=carp_plan(scn, truth))
        lives["carp"].subscribe(lambda u: carps.append(u) if u.kind == "carp" else None)
    harness.station_run(scn, chunks, sonde=sonde, observers=tuple(v.observe for v in
                                                                  lives.values()))
    ilat, ilon = truth_impact(truth)
    top = scn.release.alt_msl_m
    out: dict = {"scored": {}, "first": {}}
    for m in methods:
        preds = next(iter(lives[m].sondes.values())).predictions
        rows = []
        for f in FRACTIONS:
            p = at_fraction(preds, scn, f)
            if p is not None:
                de, dn = LocalChart(p.lat_deg, p.lon_deg).to_enu(ilat, ilon)
                rows.append(Scored(name, f, top - p.from_alt_msl_m,
                                   distance_m(p.lat_deg, p.lon_deg, ilat, ilon), p.cep50_m,
                                   p.cep90_m, p.method,
                                   ellipse_r(float(de), float(dn), p.sigma_major_m,
                                             p.sigma_minor_m, p.orientation_deg)))
        out["scored"][m] = rows
        first = preds[0]
        out["first"][m] = {"method": first.method, "cep90_m": round(first.cep90_m, 1),
                           "miss_m": round(distance_m(first.lat_deg, first.lon_deg, ilat,
                                                      ilon), 1)}
    if carp:
        out["carp"] = carp_drops(name, scn, truth, lives["carp"], carps)
    return out


def carp_drops(name: str, scn: Scenario, truth: Truth, live: LivePredictor,
               carps: list[PredictionUpdate]) -> list[Scored]:
    """At each quarter of the sonde's descent, the first live CARP made from below that
    altitude, its payload dropped through the true wind: miss from the target vs its CEPs."""
    preds = next(iter(live.sondes.values())).predictions
    alt_at = {p.t_s: p.from_alt_msl_m for p in preds}
    rel = scn.release
    rows = []
    for f in FRACTIONS[:3]:
        z = rel.alt_msl_m - f * (rel.alt_msl_m - rel.ground_msl_m)
        u = next((c for c in carps if c.t_s in alt_at and alt_at[c.t_s] <= z
                  and c.solution is not None and c.dispersion is not None), None)
        if u is None:
            continue
        sol = u.solution
        tr = simulate(live.carp_plan.payload.body(), sol.release(), scn.wind.field,
                      ground_msl_m=rel.ground_msl_m, record_every=None)
        tgt = sol.target
        e, n = tr.impact_pos_m[0, 0], tr.impact_pos_m[0, 1]
        lat, lon = tgt.chart.to_geodetic(e, n)
        miss = distance_m(float(lat), float(lon), tgt.lat_deg, tgt.lon_deg)
        de, dn = LocalChart(tgt.lat_deg, tgt.lon_deg).to_enu(lat, lon)
        st = u.dispersion.stats
        rows.append(Scored(name, f, rel.alt_msl_m - alt_at[u.t_s], miss, u.dispersion.cep50_m,
                           u.dispersion.cep90_m, "carp",
                           ellipse_r(float(de), float(dn), st["semi_major_m"],
                                     st["semi_minor_m"], st["orientation_deg"])))
    return rows


def row_json(x: Scored) -> dict[str, float | str]:
    """One scored prediction as JSON (m, rounded)."""
    return {"flight": x.flight, "fraction": x.fraction, "descended_m": round(x.descended_m, 1),
            "miss_m": round(x.miss_m, 1), "cep50_m": round(x.cep50_m, 1),
            "cep90_m": round(x.cep90_m, 1), "method": x.method,
            "ellipse_r": round(x.ellipse_r, 3) if math.isfinite(x.ellipse_r) else None}


def summarize(rows: list[Scored]) -> dict[str, dict[str, float | int | None]]:
    """Per quarter: n, median miss, median CEP50, CEP50/CEP90 coverage, and the coverage
    of the 1-sigma ellipse (nominal 39.3 % for a Gaussian) and of the 90 % ellipse (the
    1-sigma one times 2.146)."""
    out: dict[str, dict[str, float | int | None]] = {}
    for f in FRACTIONS:
        r = [x for x in rows if x.fraction == f]
        if not r:
            continue
        out[f"{f:.2f}"] = {
            "n": len(r), "miss_median_m": round(pct([x.miss_m for x in r], 50), 1),
            "cep50_median_m": round(pct([x.cep50_m for x in r], 50), 1),
            "within_cep50": round(float(np.mean([x.miss_m <= x.cep50_m for x in r])), 3),
            "within_cep90": round(float(np.mean([x.miss_m <= x.cep90_m for x in r])), 3),
            "within_ellipse_1sigma": round(float(np.mean([x.ellipse_r <= 1.0 for x in r])), 3),
            "within_ellipse90": round(float(np.mean([x.ellipse_r <= ELLIPSE90_K
                                                     for x in r])), 3)}
    return out


def _fly_task(task: tuple) -> dict:
    name, scn, structure, prior_seed, carp = task
    return fly(name, scn, structure, prior_seed, carp=carp)


def fly_all(tasks: list[tuple], jobs: int) -> list[dict]:
    """:func:`fly` over ``(name, scenario, structure, prior_seed, carp)`` tasks, in order, in
    ``jobs`` worker processes (each flight depends on its task only: the same results)."""
    import multiprocessing

    t0 = time.perf_counter()
    out: list[dict] = []

    def progress(i: int, res: dict) -> None:
        bl = {r.fraction: r.miss_m for r in res["scored"].get("boundary_layer", [])}
        print(f"  flight {i + 1}/{len(tasks)} {tasks[i][0]:10s} "
              + " ".join(f"{bl.get(f, math.nan):6.0f}" for f in FRACTIONS)
              + f" m (boundary_layer)  {time.perf_counter() - t0:6.0f} s",
              file=sys.stderr, flush=True)

    if jobs <= 1:
        for i, t in enumerate(tasks):
            out.append(_fly_task(t))
            progress(i, out[-1])
        return out
    with multiprocessing.get_context("fork").Pool(jobs) as pool:
        for i, res in enumerate(pool.imap(_fly_task, tasks, chunksize=1)):
            out.append(res)
            progress(i, res)
    return out


def bench_sonde(n_soundings: int | None, seeds: int, g12_seeds: int, carp: bool,
                flights: dict, jobs: int = 1) -> dict:
    """The real soundings (cross-validated) and the shipped scenarios (module docstring)."""
    profiles = fit_wind_below.bank()
    structures = fit_wind_below.fold_structures(profiles)
    folds = fit_wind_below.folds(profiles)
    chosen = list(range(len(profiles)))
    if n_soundings is not None:
        chosen = chosen[:n_soundings]
    bank: dict[str, list[Scored]] = {m: [] for m in METHODS}
    carp_rows: list[Scored] = []
    firsts: dict[str, list[dict]] = {m: [] for m in METHODS}
    # the shipped scenarios first (the 25,000 ft flights are the longest)
    shipped_keys = [(name, seed) for name in SCENARIOS
                    for seed in range(1, (g12_seeds if name == "g12_25k" else seeds) + 1)]
    tasks = [(name, with_seed(load_scenario(name), seed), None,
              100 * SCENARIOS.index(name) + seed, False) for name, seed in shipped_keys]
    tasks += [(profiles[i].station, harness.sounding_scenario(profiles[i], rate_hz=1, seed=1),
               structures[folds[i]], i + 1, carp) for i in chosen]
    results = fly_all(tasks, jobs)
    for res in results[len(shipped_keys):]:
        for m in METHODS:
            bank[m] += res["scored"][m]
            firsts[m].append(res["first"][m])
        carp_rows += res.get("carp", [])
    out: dict = {"soundings": {
        "flights": len(chosen), "cross_validated": True,
        "methods": {m: summarize(v) for m, v in bank.items()},
        "scored": {m: [row_json(x) for x in v] for m, v in bank.items()},
        "first_prediction": {m: {"methods": sorted({x["method"] for x in v}),
                                 "cep90_median_m": round(pct([x["cep90_m"] for x in v], 50), 1),
                                 "miss_median_m": round(pct([x["miss_m"] for x in v], 50), 1)}
                             for m, v in firsts.items()},
        "after_1000m": after_measured(bank)}}
    if carp:
        out["soundings"]["carp"] = summarize(carp_rows)
    shipped: dict = {}
    by_key = dict(zip(shipped_keys, results[:len(shipped_keys)], strict=True))
    for name in SCENARIOS:
        n = g12_seeds if name == "g12_25k" else seeds
        rows: dict[str, list[Scored]] = {m: [] for m in METHODS}
        for seed in range(1, n + 1):
            for m in METHODS:
                rows[m] += by_key[(name, seed)]["scored"][m]
        shipped[name] = {"seeds": n, "methods": {m: summarize(v) for m, v in rows.items()},
                         "scored": {m: [row_json(x) for x in v] for m, v in rows.items()}}
    scn = with_seed(load_scenario("c9_10k"), 1)
    flights[("c9_10k", 1)] = (scn, *emulate(scn))
    out["scenarios"] = shipped
    out["targets"] = check_targets(out["soundings"])
    return out


def after_measured(bank: dict[str, list[Scored]]) -> dict[str, dict[str, float]]:
    """The badly wrong prior against no prior, at the quarters after the first 1000 m of
    measured descent: median misses and the share of flights where it is no worse."""
    out = {}
    for f in FRACTIONS:
        bad = {x.flight: x for x in bank["prior_10ms_off"] if x.fraction == f
               and x.descended_m >= MEASURED_BEFORE_M}
        ref = {x.flight: x for x in bank["boundary_layer"] if x.fraction == f}
        both = sorted(set(bad) & set(ref))
        if not both:
            continue
        out[f"{f:.2f}"] = {
            "n": len(both),
            "prior_10ms_off_miss_median_m": round(pct([bad[k].miss_m for k in both], 50), 1),
            "no_prior_miss_median_m": round(pct([ref[k].miss_m for k in both], 50), 1)}
    return out


def check_targets(res: dict) -> dict[str, bool]:
    """The benchmark's targets (module constants) on the real soundings."""
    m = res["methods"]
    ok: dict[str, bool] = {}
    for method in METHODS:
        q = m[method]
        ok[f"{method} calibrated at every quarter"] = all(
            CEP90_WINDOW[0] <= v["within_cep90"] <= CEP90_WINDOW[1]
            and CEP50_WINDOW[0] <= v["within_cep50"] <= CEP50_WINDOW[1] for v in q.values())
    for k, lim in MISS_TARGETS_M.items():
        ok[f"no prior median miss at {float(k):.0%} <= {lim:.0f} m"] = \
            m["boundary_layer"][k]["miss_median_m"] <= lim
    for method in ("prior_1ms", "prior_2ms", "prior_4ms"):
        ok[f"{method} >= {PRIOR_GAIN:.0%} better at 25 % and 50 %"] = all(
            m[method][k]["miss_median_m"] <= (1 - PRIOR_GAIN)
            * m["boundary_layer"][k]["miss_median_m"] for k in ("0.25", "0.50"))
    ok["prior 10 m/s off no worse after 1000 m"] = all(
        v["prior_10ms_off_miss_median_m"] <= v["no_prior_miss_median_m"]
        for v in res["after_1000m"].values())
    return ok


# --- the payload -------------------------------------------------------------------------------
def payload_truth(scn: Scenario, truth: Truth, payload: Payload, delay_s: float, *,
                  members: int = 0, seed: int = 0
                  ) -> tuple[tuple[float, float], np.ndarray, np.ndarray]:
    """The payload leaving the aircraft ``delay_s`` after the sonde, flown by the physics in
    the scenario's wind (its time-varying part included): its nominal impact (lat, lon), and
    ``members`` payloads whose own mass, drag, area, horizontal drag and release timing are
    drawn from ``ErrorSources()`` (the CARP's, seed ``seed``; no wind errors: each flies
    through the true wind) as (lat, lon) arrays."""
    rel = scn.release
    p0 = truth.release_pos_m + truth.v_aircraft_ms * delay_s
    r = Release(alt_msl_m=rel.alt_msl_m, heading_deg=rel.heading_deg,
                airspeed_kias=rel.airspeed_kias, east_m=float(p0[0]), north_m=float(p0[1]),
                t_s=rel.delay_s + delay_s)
    tr = simulate(payload.body(), r, scn.wind.field, ground_msl_m=rel.ground_msl_m,
                  record_every=None)
    lat, lon = truth.chart.to_geodetic(tr.impact_pos_m[0, 0], tr.impact_pos_m[0, 1])
    if members < 2:
        return (float(lat), float(lon)), np.empty(0), np.empty(0)
    drop = Drop(payload, r, rel.ground_msl_m, fly_payload(payload, r, scn.wind.field,
                                                         rel.ground_msl_m),
                (float(truth.v_aircraft_ms[0]), float(truth.v_aircraft_ms[1])))
    own = replace(ErrorSources(), wind_sigma_scale=0.0)
    disp = monte_carlo(drop, scn.wind.field, None, own, members=members, seed=seed)
    mlat, mlon = truth.chart.to_geodetic(disp.east_m, disp.north_m)
    return (float(lat), float(lon)), np.asarray(mlat), np.asarray(mlon)


def drifting(scn_path: Path, drift_ms_per_s: float, tmp: Path) -> Path:
    """A copy of a scenario file whose wind drifts (docs/sonde.md: [wind] drift_*_ms_per_s)."""
    text = scn_path.read_text()
    text = text.replace("[wind]\n", f"[wind]\ndrift_n_ms_per_s = {drift_ms_per_s}\n", 1)
    out = tmp / f"drift_{scn_path.name}"
    out.write_text(text)
    return out


def bench_payload(seeds: int, delays: tuple[float, ...]) -> dict:
    from firmware_sim.scenario import SCENARIO_DIR

    payload = Payload.from_system("C-9", 112.0)
    out: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmpd:
        cases = {"steady": SCENARIO_DIR / "c9_10k.toml",
                 "drift_1.8ms_per_h": drifting(SCENARIO_DIR / "c9_10k.toml", 0.0005,
                                               Path(tmpd))}
        for label, path in cases.items():
            stages = ("at_payload_release", "sonde_half_way", "sonde_landed")
            err: dict[str, list[float]] = {k: [] for k in stages}
            inside: dict[str, list[tuple[float, float]]] = {k: [] for k in stages}
            for seed in range(1, seeds + 1):
                scn = with_seed(load_scenario(path), seed)
                truth, chunks = emulate(scn)
                for delay in delays:
                    (tlat, tlon), mlat, mlon = payload_truth(
                        scn, truth, payload, delay, members=PAYLOAD_TRUTHS,
                        seed=1000 * seed + int(delay))
                    seen: list = []
                    sonde = sonde_of(scn)
                    st = Station(sonde, ground_msl_m=scn.release.ground_msl_m)
                    live = LivePredictor(sonde, ground_msl_m=scn.release.ground_msl_m,
                                         payload=PayloadPlan(payload, delay_s=delay))
                    st.subscribe(live.observe)
                    live.subscribe(lambda u, seen=seen: seen.append(u)
                                   if u.kind == "payload_impact" else None)
                    for c in chunks:
                        st.feed(c)
                    st.finish()
                    s = next(iter(live.sondes.values()))
                    t_rel = s.release_t_s
                    half = scn.release.alt_msl_m - 0.5 * (scn.release.alt_msl_m
                                                          - scn.release.ground_msl_m)
                    first = next((u.prediction for u in seen
                                  if u.t_s is not None and u.t_s >= t_rel + delay), None)
                    mid = next((u.prediction for u in seen
                                if u.prediction.from_alt_msl_m <= half), None)
                    for k, p in zip(stages, (first, mid, s.payload), strict=True):
                        if p is not None:
                            err[k].append(distance_m(p.lat_deg, p.lon_deg, tlat, tlon))
                            e, n = LocalChart(p.lat_deg, p.lon_deg).to_enu(mlat, mlon)
                            d = np.hypot(e, n)
                            inside[k].append((float(np.mean(d <= p.cep50_m)),
                                              float(np.mean(d <= p.cep90_m))))
            out[label] = {k: {"median_m": round(pct(v, 50), 1), "p90_m": round(pct(v, 90), 1),
                              "max_m": round(max(v), 1), "cases": len(v),
                              "own_errors_within_cep50": round(float(np.mean(
                                  [x[0] for x in inside[k]])), 3),
                              "own_errors_within_cep90": round(float(np.mean(
                                  [x[1] for x in inside[k]])), 3)}
                          for k, v in err.items()}
    out["delays_s"] = list(delays)
    out["truths_per_case"] = PAYLOAD_TRUTHS
    out["payload"] = payload.as_json()
    return out


# --- cost ----------------------------------------------------------------------------------------
def bench_cost(flights: dict) -> dict:
    scn, truth, chunks = flights[("c9_10k", 1)]
    sonde = sonde_of(scn)
    st0 = Station(sonde, ground_msl_m=scn.release.ground_msl_m)
    t0 = time.perf_counter()
    for c in chunks:
        st0.feed(c)
    st0.finish()
    bare = time.perf_counter() - t0
    _, live, with_pred = station_run(scn, chunks)
    s = next(iter(live.sondes.values()))
    n = len(s.predictions)
    flown = s.predictor.flights
    # fresh flights at every prediction (template reuse off)
    orig = SondePredictor.template_max_age_s
    SondePredictor.template_max_age_s = -1.0
    try:
        _, live2, fresh = station_run(scn, chunks)
    finally:
        SondePredictor.template_max_age_s = orig
    # agreement of the two along the flight
    a = next(iter(live.sondes.values())).predictions
    b = next(iter(live2.sondes.values())).predictions
    diff = [distance_m(x.lat_deg, x.lon_deg, y.lat_deg, y.lon_deg) for x, y in zip(a, b,
                                                                                  strict=False)]
    descent = truth.impact_t_s - truth.release_t_s
    return {"scenario": "c9_10k", "station_s": round(bare, 3),
            "station_with_predictor_s": round(with_pred, 3),
            "predictor_ms_per_prediction": round(1e3 * (with_pred - bare) / max(n, 1), 2),
            "predictions": n, "full_flights": flown,
            "fresh_flights_s": round(fresh, 3),
            "ratio_fresh_over_template": round((fresh - bare) / max(with_pred - bare, 1e-9), 1),
            "template_vs_fresh_max_m": round(max(diff), 3) if diff else None,
            "predictor_share_of_one_core_live": round((with_pred - bare) / descent, 4),
            "descent_s": round(descent, 1)}


def table(title: str, methods: dict[str, dict], indent: str = "  ") -> list[str]:
    """The per-method, per-quarter lines of a result."""
    lines = [title, f"{indent}{'method':15s} " + "   ".join(
        f"{int(100 * f):>2d} %: miss  CEP50  in50  in90  el1s  el90   n" for f in FRACTIONS)]
    for m, q in methods.items():
        cells = []
        for f in FRACTIONS:
            v = q.get(f"{f:.2f}")
            cells.append("" if v is None else
                         f"{v['miss_median_m']:9.0f} {v['cep50_median_m']:6.0f} "
                         f"{v['within_cep50']:5.0%} {v['within_cep90']:5.0%} "
                         f"{v['within_ellipse_1sigma']:5.0%} {v['within_ellipse90']:5.0%} "
                         f"{v['n']:3d}")
        lines.append(f"{indent}{m:15s} " + "   ".join(f"{c:>46s}" for c in cells))
    return lines


def report_sonde(sonde: dict) -> list[str]:
    b = sonde["soundings"]
    lines = table(f"sonde landing prediction through {b['flights']} real soundings "
                  "(2-fold cross-validated; miss and CEP50 medians in m, coverage of the "
                  "predicted CEP50/CEP90, of the 1-sigma ellipse (nominal "
                  f"{ELLIPSE_1SIGMA_SHARE:.0%}) and of the 90 % ellipse; n predictions per "
                  "quarter)", b["methods"])
    for m, v in b["first_prediction"].items():
        lines.append(f"  first prediction {m:15s} method {'/'.join(v['methods'])}, "
                     f"CEP90 median {v['cep90_median_m']:.0f} m (miss {v['miss_median_m']:.0f}"
                     " m)")
    for k, v in b["after_1000m"].items():
        lines.append(f"  after 1000 m measured, {float(k):.0%}: prior 10 m/s off "
                     f"{v['prior_10ms_off_miss_median_m']:.0f} m, no prior "
                     f"{v['no_prior_miss_median_m']:.0f} m (n={v['n']})")
    if "carp" in b:
        lines += table("  live CARP (C-9 112 kg at the true landing point, wind errors "
                       "only), the payload dropped through the true wind:",
                       {"carp": b["carp"]}, "    ")
    for name, res in sonde["scenarios"].items():
        lines += table(f"scenario {name} ({res['seeds']} seeds, the model as shipped)",
                       res["methods"])
    n = min(v["n"] for q in b["methods"].values() for v in q.values())
    lines.append(f"targets on the real soundings (with {n} predictions per quarter a calibrated "
                 f"model's coverage scatters by {math.sqrt(0.25 / n):.1%} at CEP50 and "
                 f"{math.sqrt(0.09 / n):.1%} at CEP90, 1 sigma):")
    lines += [f"  {'met    ' if v else 'NOT MET'} {k}" for k, v in sonde["targets"].items()]
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--soundings", type=int, default=None, metavar="N",
                   help="fly only the first N real soundings (default all)")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--g12-seeds", type=int, default=1)
    ap.add_argument("--payload-seeds", type=int, default=4)
    ap.add_argument("--no-carp", action="store_true", help="skip the live CARP drops")
    ap.add_argument("--sonde-only", action="store_true",
                    help="only the sonde's landing predictions (no payload, no cost)")
    ap.add_argument("--payload-only", action="store_true",
                    help="only the payload released after the sonde (1-2 minutes)")
    ap.add_argument("--jobs", type=int, default=1,
                    help="worker processes for the flights (the same results)")
    ap.add_argument("--json", default=str(REPO / "benchmarks/results/bench_predict.json"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.payload_only:
        doc = {"benchmark": "bench_predict", "python": sys.version.split()[0],
               "machine": platform.machine(), "payload": report_payload(args.payload_seeds)}
        return write_doc(doc, args.json, t0)
    flights: dict = {}
    sonde = bench_sonde(args.soundings, args.seeds, args.g12_seeds, not args.no_carp, flights,
                        args.jobs)
    print("\n".join(report_sonde(sonde)), flush=True)
    doc = {"benchmark": "bench_predict", "python": sys.version.split()[0],
           "machine": platform.machine(), "sonde": sonde,
           "priors": "prior_Xms: truth + X m/s per component, Gauss-Markov over "
                     f"{PRIOR_LENGTH_M:.0f} m, sigma stated; prior_10ms_off: truth + 10 m/s "
                     "constant, sigma the fitted default"}
    if not args.sonde_only:
        doc["payload"] = report_payload(args.payload_seeds)
        doc["cost"] = report_cost(flights)
    return write_doc(doc, args.json, t0)


def write_doc(doc: dict, path: str, t0: float) -> int:
    doc["wall_s"] = round(time.perf_counter() - t0, 1)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {path} ({doc['wall_s']} s)")
    return 0


def report_payload(payload_seeds: int) -> dict:
    """The payload part, printed; its results."""
    payload = bench_payload(payload_seeds, (10.0, 30.0, 60.0))
    print(f"payload (C-9 112 kg, same aircraft {payload['delays_s']} s after the sonde), "
          "c9_10k, error of the predicted impact:")
    for label in ("steady", "drift_1.8ms_per_h"):
        for k, v in payload[label].items():
            print(f"  {label:18s} {k:19s} median {v['median_m']:7.1f} m  p90 {v['p90_m']:7.1f}"
                  f"  max {v['max_m']:7.1f}  ({v['cases']} cases); payloads with their own "
                  f"errors inside CEP50 {v['own_errors_within_cep50']:.0%}, CEP90 "
                  f"{v['own_errors_within_cep90']:.0%}")
    return payload


def report_cost(flights: dict) -> dict:
    """The cost part, printed; its results."""
    cost = bench_cost(flights)
    print(f"cost: {cost['predictor_ms_per_prediction']} ms per prediction "
          f"({cost['predictions']} predictions, {cost['full_flights']} full flights); station "
          f"{cost['station_s']} s, with predictor {cost['station_with_predictor_s']} s, fresh "
          f"flight every time {cost['fresh_flights_s']} s (x{cost['ratio_fresh_over_template']}"
          f" the predictor's cost; template vs fresh <= {cost['template_vs_fresh_max_m']} m); "
          f"live share of one core {cost['predictor_share_of_one_core_live']:.2%}")
    return cost


if __name__ == "__main__":
    sys.exit(main())

