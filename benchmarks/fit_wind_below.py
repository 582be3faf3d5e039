"""Fit the model of the winds below the sonde (``ground.predict.below``) on real soundings.

    .venv/bin/python benchmarks/fit_wind_below.py          # fit on every sounding, print FITTED
    .venv/bin/python benchmarks/fit_wind_below.py --cv     # and the 2-fold cross-validation
    .venv/bin/python benchmarks/fit_wind_below.py --regressors   # and other regressors' miss

Data (``tests/data/soundings``, sources in tests/data/SOURCES.md):

- the bank: the 56 IEM soundings of 1999-05-04 00Z, less those whose winds do not cover a
  10,000 ft drop above their surface (the CARP's own check: 250 m extrapolation, 2,500 m
  holes; CYZS's first wind is 1,744 m up): 55;
- the other days' soundings (OUN 2011 and 2018, OAX and BNA 2014, BOI 2010, Utqiagvik 2010
  and 2014 from IGRA 2), always in the training set and never scored; left out: the UWyo copy
  of the bank's OUN sounding and OUN 2023-05-22 12Z, the wind of the ``g12_25k`` scenario
  that bench_predict.py scores;
- the prior's errors: the changes between consecutive soundings 12 h apart at one station
  (IGRA 2, USM00070026 on 2010-06-01 and 2014-09-10): an earlier sonde as the prior.

What is fitted (module docstring of ``ground.predict.below``): per sounding, for every height
``h0`` still to fall (50 m steps, up to 8 km AGL), the time-weighted mean wind below ``M``, the
wind at ``h0`` and the mean of the 500 m above; then

1. the ``boundary_layer`` gains ``a(h0)``, ``b(h0)`` (complex, linear between the knots) by
   least squares of ``M - a w0 - b (wbar - w0)`` over all soundings and heights;
2. the spread of each method's error of ``M`` at each knot: an isotropic 2-D Student-t
   (scale and degrees of freedom, maximum likelihood with the knots' hat functions as
   weights: the errors near the ground are heavy-tailed); for ``boundary_layer`` the errors
   come from gains fitted on the other half of the training soundings (cross-fitted), so that
   the spread is that of soundings the gains have not seen; ``sigma_climate_ms``, the spread
   of ``M`` itself (no wind measured), Gaussian;
3. the vector structure function ``D(d)`` of the winds (all pairs d apart below 8 km) and its
   fit ``2 s^2 (1 - m32(d / l)) + (t d)^2``; it also measures each sample's roughness (the
   measured structure function at 300 m over the 1,500 m above h0 against the fitted one),
   by which the spread of step 2 scales as ``rough^(gamma / 2)``, gamma fitted with it;
4. the prior's errors from the 12-h changes: their bias (the RMS of each change's mean over
   0-8 km) and the part varying with height (the RMS of the rest, and an exponential
   correlation length fitted to its autocorrelation).

``--cv``: the bank split in two by station (alternate stations in name order); each half is
scored with the model fitted on the other half (plus the other days): the median miss (the
remaining steady-descent time of the default sonde times the error of the mean wind below)
and how often the truth falls inside the CEP50/CEP90 of the fitted spread, at 25, 50,
75 and 90 % of a 10,000 ft descent. That is the sounding's own wind at ``h0`` - no sonde, no
estimator; bench_predict.py flies the same soundings through the whole pipeline.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares, minimize, nnls

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from ground.predict.below import (  # noqa: E402
    BelowMethod,
    WindStructure,
    exponential,
    matern32,
    roughness_of,
    time_weights,
)
from ground.sonde import DEFAULT_SONDE  # noqa: E402
from physics.errors import PhysicsError  # noqa: E402
from physics.profiles import WindProfile, read_profiles  # noqa: E402
from physics.units import FT_M, G0_MS2  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SOUNDINGS = REPO / "tests" / "data" / "soundings"
BANK = SOUNDINGS / "iem" / "raob_1999-05-04_00Z_56stations.json"
OTHER_DAYS = ("metpy/20110522_OUN_12Z.txt", "sharppy/14061619.OAX", "sharppy/14072800.BNA",
              "sharppy/oun_uwyo.html", "siphon_fixtures/uwyo_BOI_2010-12-09_12Z.csv",
              "siphon_fixtures/igra2_USM00070026-data_2010-06-01to02.txt",
              "siphon_fixtures/igra2_USM00070026-drvd_2014-09-10.txt")
PAIRS = ("siphon_fixtures/igra2_USM00070026-data_2010-06-01to02.txt",
         "siphon_fixtures/igra2_USM00070026-drvd_2014-09-10.txt")
KNOTS_AGL_M = (0.0, 250.0, 500.0, 750.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0, 4000.0,
               5000.0, 6500.0, 8000.0)
LAYER_M = 500.0
TOP_AGL_M = 8000.0
STEP_M = 10.0          # the soundings on a 10 m grid (linear between their levels)
H0_STEP_M = 50.0
DROP_M = 10000.0 * FT_M
FRACTIONS = (0.25, 0.50, 0.75, 0.90)
PRIOR_DOF = 20.0       # the stated prior sigma weighs as much as 1 km of measured misfit
ONES = (1.0,) * len(KNOTS_AGL_M)
ZEROS = (0.0,) * len(KNOTS_AGL_M)
ONES_DOF = (100.0,) * len(KNOTS_AGL_M)


@dataclass(frozen=True)
class Sounding:
    """A sounding on the AGL grid ``h_m`` (from its surface): ``w`` complex (east + i north),
    ``tw`` the time weights, ``name``."""

    name: str
    surface_msl_m: float
    h_m: NDArray[np.float64]
    w: NDArray[np.complex128]
    tw: NDArray[np.float64]


def surface_of(p: WindProfile) -> float:
    return p.surface_msl_m if p.surface_msl_m is not None else p.alt_min_m


def covers_a_drop(p: WindProfile) -> bool:
    """Winds over 10,000 ft above the surface (the CARP's check for soundings)."""
    g = surface_of(p)
    try:
        p.check_span(g, g + DROP_M, max_gap_m=2500.0, max_extrapolation_m=250.0)
    except PhysicsError:
        return False
    return True


def gridded(p: WindProfile) -> Sounding:
    g = surface_of(p)
    top = min(TOP_AGL_M + LAYER_M, p.alt_max_m - g)
    h = np.arange(0.0, top + 1e-6, STEP_M)
    e, n = p.components(g + h)
    return Sounding(p.station or p.name, g, h, e + 1j * n, time_weights(g + h))


def bank() -> list[WindProfile]:
    """The IEM soundings that cover a 10,000 ft drop (55 of 56), in file (name) order."""
    return [p for p in read_profiles(BANK) if covers_a_drop(p)]


def other_days() -> list[WindProfile]:
    out = []
    for rel in OTHER_DAYS:
        out += [p for p in read_profiles(SOUNDINGS / rel) if covers_a_drop(p)]
    return out


def prior_pairs() -> list[tuple[WindProfile, WindProfile]]:
    out = []
    for rel in PAIRS:
        ps = read_profiles(SOUNDINGS / rel)
        out += list(zip(ps[:-1], ps[1:], strict=True))
    return out


# --- samples -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Samples:
    """Per (sounding, h0): the sounding's index, h0, M, w0, wbar."""

    sounding: NDArray[np.int64]
    h0: NDArray[np.float64]
    m: NDArray[np.complex128]
    w0: NDArray[np.complex128]
    wbar: NDArray[np.complex128]

    def take(self, mask: NDArray[np.bool_]) -> Samples:
        return Samples(self.sounding[mask], self.h0[mask], self.m[mask], self.w0[mask],
                       self.wbar[mask])


def samples(soundings: list[Sounding], h0s: NDArray[np.float64] | None = None) -> Samples:
    rows: list[tuple[int, float, complex, complex, complex]] = []
    k = int(round(LAYER_M / STEP_M))
    for i, s in enumerate(soundings):
        top = s.h_m[-1] - LAYER_M
        hs = np.arange(H0_STEP_M, min(TOP_AGL_M, top) + 1e-6, H0_STEP_M) if h0s is None \
            else np.asarray(h0s)[np.asarray(h0s) <= top]
        csum_w = np.concatenate([[0.0], np.cumsum(0.5 * (s.tw[1:] + s.tw[:-1]))])
        csum_ww = np.concatenate([[0.0], np.cumsum(0.5 * (s.tw[1:] * s.w[1:]
                                                          + s.tw[:-1] * s.w[:-1]))])
        for h0 in hs:
            j = int(round(h0 / STEP_M))
            m = csum_ww[j] / csum_w[j]
            rows.append((i, float(h0), complex(m), complex(s.w[j]),
                         complex(s.w[j:j + k + 1].mean())))
    a = list(zip(*rows, strict=True))
    return Samples(np.array(a[0]), np.array(a[1]), np.array(a[2]), np.array(a[3]),
                   np.array(a[4]))


def hats(h0: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, K) hat functions of the knots at ``h0`` (linear interpolation weights)."""
    k = np.asarray(KNOTS_AGL_M)
    eye = np.eye(k.size)
    return np.stack([np.interp(h0, k, eye[j]) for j in range(k.size)], axis=1)


def fit_gains(s: Samples) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Least-squares complex gains (a_k, b_k) of ``M ~ a w0 + b (wbar - w0)``."""
    phi = hats(s.h0)
    x = np.concatenate([phi * s.w0[:, None], phi * (s.wbar - s.w0)[:, None]], axis=1)
    c = np.linalg.lstsq(x, s.m, rcond=None)[0]
    k = phi.shape[1]
    return c[:k], c[k:]


def guess(s: Samples, a: NDArray[np.complex128], b: NDArray[np.complex128]
          ) -> NDArray[np.complex128]:
    phi = hats(s.h0)
    return (phi @ a) * s.w0 + (phi @ b) * (s.wbar - s.w0)


def knot_sigma(h0: NDArray[np.float64], err: NDArray[np.complex128]) -> tuple[float, ...]:
    """The sigma per component of ``err`` at each knot: the variance linear between knots,
    fitted to ``|err|^2 / 2`` by non-negative least squares."""
    var = nnls(hats(h0), np.abs(err) ** 2 / 2.0)[0]
    return tuple(round(float(math.sqrt(v)), 3) for v in var)


def t_nll(x: NDArray[np.float64], r2: NDArray[np.float64], log_r: NDArray[np.float64],
          w: NDArray[np.float64]) -> float:
    """Weighted negative log-likelihood of squared radii ``r2`` under isotropic 2-D
    Student-t laws of scale ``exp(x0) * rough^(x1 / 2)`` (``log_r`` = log rough) and
    ``exp(x2) + 2`` degrees of freedom."""
    sc2 = np.exp(2.0 * x[0] + x[1] * log_r)
    nu = 2.0 + math.exp(x[2])
    return float(-np.sum(w * (-np.log(2.0 * math.pi * sc2)
                              - 0.5 * (nu + 2.0) * np.log1p(r2 / (nu * sc2)))))


def knot_spread(h0: NDArray[np.float64], err: NDArray[np.complex128],
                log_r: NDArray[np.float64]
                ) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """(scale, roughness exponent, degrees of freedom) per knot of the isotropic 2-D
    Student-t of ``err``, scale ``s * rough^(gamma / 2)``: maximum likelihood with the knots'
    hat functions as weights; gamma within [0, 1.5], dof within [2.5, 100] (100: Gaussian for
    all purposes)."""
    phi = hats(h0)
    r2 = np.abs(err) ** 2
    scales, gammas, dofs = [], [], []
    bounds = [(-10.0, 5.0), (0.0, 1.5), (math.log(0.5), math.log(98.0))]
    for k in range(phi.shape[1]):
        w = phi[:, k]
        x0 = [0.5 * math.log(max(float(np.sum(w * r2) / w.sum()) / 2.0, 1e-6)), 0.0,
              math.log(3.0)]
        r = minimize(t_nll, x0, args=(r2, log_r, w), method="L-BFGS-B", bounds=bounds)
        scales.append(round(math.exp(r.x[0]), 3))
        gammas.append(round(float(r.x[1]), 3))
        dofs.append(round(2.0 + math.exp(r.x[2]), 2))
    return tuple(scales), tuple(gammas), tuple(dofs)


def log_roughness(soundings: list[Sounding], s: Samples, st: WindStructure
                  ) -> NDArray[np.float64]:
    """log of each sample's roughness (``ground.predict.below.roughness``) from the
    sounding's winds on 50 m levels above h0, as a sonde would have binned them."""
    out = np.empty(s.h0.size)
    for i, (k, h0) in enumerate(zip(s.sounding, s.h0, strict=True)):
        g = soundings[k]
        j = int(round(h0 / STEP_M))
        top = min(j + int(round(st.rough_span_m / STEP_M)), g.h_m.size - 1)
        idx = np.arange(j, top + 1, 5)
        out[i] = math.log(roughness_of(g.h_m[idx], g.w[idx], st))
    return out


def structure_function(soundings: list[Sounding], d_m: NDArray[np.float64]
                       ) -> NDArray[np.float64]:
    """The measured vector structure function: mean |w(h - d) - w(h)|^2 over soundings and
    heights h <= 8 km (50 m steps)."""
    out = []
    for d in d_m:
        k = int(round(d / STEP_M))
        acc, n = 0.0, 0
        for s in soundings:
            j = np.arange(k, min(s.h_m.size, int(TOP_AGL_M / STEP_M) + 1), 5)
            acc += float(np.sum(np.abs(s.w[j] - s.w[j - k]) ** 2))
            n += j.size
        out.append(acc / n)
    return np.array(out)


def fit_structure_function(soundings: list[Sounding]) -> tuple[float, float, float]:
    """(s, l, t) of D(d) = 2 s^2 (1 - m32(d/l)) + (t d / 1 km)^2, relative least squares."""
    d = np.arange(50.0, 6000.0 + 1e-6, 50.0)
    dm = structure_function(soundings, d)

    def model(x: NDArray[np.float64]) -> NDArray[np.float64]:
        s, ln, t = np.exp(x)
        return 2 * s * s * (1 - matern32(d, ln)) + (t * d / 1000.0) ** 2

    r = least_squares(lambda x: np.log(model(x)) - np.log(dm), np.log([4.0, 1000.0, 1.0]))
    s, ln, t = np.exp(r.x)
    return float(s), float(ln), float(t)


def fit_prior(pairs: list[tuple[WindProfile, WindProfile]]) -> tuple[float, float, float]:
    """(bias sigma, varying sigma, exponential correlation length) per component of the
    changes between the pairs: the RMS of each change's mean over 0-8 km AGL, the RMS of
    what is left, and the length fitted to the autocorrelation of what is left."""
    step = 50.0
    means, rest = [], []
    for a, b in pairs:
        h = np.arange(0.0, TOP_AGL_M + 1e-6, step)
        ea, na = a.components(surface_of(a) + h)
        eb, nb = b.components(surface_of(b) + h)
        for x in (eb - ea, nb - na):
            means.append(float(x.mean()))
            rest.append(x - x.mean())
    bias = float(np.sqrt(np.mean(np.square(means))))
    sigma = float(np.sqrt(np.mean(np.concatenate(rest) ** 2)))
    lags = np.arange(0, 61)
    acf = np.array([np.mean(np.concatenate([x[k:] * x[:x.size - k] for x in rest]))
                    for k in lags]) / sigma ** 2
    r = least_squares(lambda x: exponential(lags * step, math.exp(x[0])) - acf,
                      [math.log(1000.0)])
    return bias, sigma, float(math.exp(r.x[0]))


# --- the fit -------------------------------------------------------------------------------------
def fit_structure(train: list[WindProfile], pairs: list[tuple[WindProfile, WindProfile]],
                  source: str = "") -> WindStructure:
    """The model fitted on ``train`` (soundings) and ``pairs`` (the prior's errors)."""
    sg = [gridded(p) for p in train]
    s = samples(sg)
    a, b = fit_gains(s)
    # cross-fitted errors for the sigma: gains from the other half of the training soundings
    half = s.sounding % 2 == 0
    err = np.empty(s.m.size, dtype=complex)
    for part in (half, ~half):
        ak, bk = fit_gains(s.take(~part))
        err[part] = s.m[part] - guess(s.take(part), ak, bk)
    sf_s, sf_l, sf_t = fit_structure_function(sg)
    p_bias, p_sigma, p_len = fit_prior(pairs)
    partial = WindStructure(
        knots_agl_m=KNOTS_AGL_M, gain_wind=tuple(a), gain_layer=tuple(b), layer_m=LAYER_M,
        sigma_persistence_ms=ONES, gamma_persistence=ZEROS, dof_persistence=ONES_DOF,
        sigma_boundary_layer_ms=ONES, gamma_boundary_layer=ZEROS, dof_boundary_layer=ONES_DOF,
        sigma_climate_ms=ONES, sf_sigma_ms=round(sf_s, 3), sf_length_m=round(sf_l, 1),
        sf_trend_ms_per_km=round(sf_t, 3), prior_sigma_ms=1.0, prior_length_m=1000.0,
        prior_dof=PRIOR_DOF, prior_bias_ms=1.0)
    log_r = log_roughness(sg, s, partial)
    p_scale, p_gamma, p_dof = knot_spread(s.h0, s.m - s.w0, log_r)
    b_scale, b_gamma, b_dof = knot_spread(s.h0, err, log_r)
    return WindStructure(
        knots_agl_m=KNOTS_AGL_M,
        gain_wind=tuple(complex(round(z.real, 4), round(z.imag, 4)) for z in a),
        gain_layer=tuple(complex(round(z.real, 4), round(z.imag, 4)) for z in b),
        layer_m=LAYER_M,
        sigma_persistence_ms=p_scale, gamma_persistence=p_gamma, dof_persistence=p_dof,
        sigma_boundary_layer_ms=b_scale, gamma_boundary_layer=b_gamma,
        dof_boundary_layer=b_dof,
        sigma_climate_ms=knot_sigma(s.h0, s.m),
        sf_sigma_ms=round(sf_s, 3), sf_length_m=round(sf_l, 1),
        sf_trend_ms_per_km=round(sf_t, 3),
        prior_sigma_ms=round(p_sigma, 3), prior_length_m=round(p_len, 1),
        prior_dof=PRIOR_DOF, prior_bias_ms=round(p_bias, 3), source=source)


def folds(profiles: list[WindProfile]) -> list[int]:
    """Alternate stations in file (name) order."""
    return [i % 2 for i in range(len(profiles))]


def fold_structures(profiles: list[WindProfile]) -> dict[int, WindStructure]:
    """For each fold, the model fitted on the other fold and the other days."""
    extra = other_days()
    pairs = prior_pairs()
    f = folds(profiles)
    return {k: fit_structure([p for p, g in zip(profiles, f, strict=True) if g != k] + extra,
                             pairs, source=f"benchmarks/fit_wind_below.py, fold {k} left out")
            for k in (0, 1)}


# --- the cross-validation ------------------------------------------------------------------------
def descent_time_s(s: Sounding, h0: float) -> float:
    """Steady-descent time of the default sonde from h0 AGL (seed eq. 2, standard air)."""
    h = s.h_m[s.h_m <= h0 + 1e-6]
    from physics.atmosphere import standard_table

    rho = standard_table().density_kgm3(s.surface_msl_m + h)
    v = np.sqrt(2 * DEFAULT_SONDE.mass_kg * G0_MS2 / (rho * DEFAULT_SONDE.cdz_az_m2))
    return float(np.sum(0.5 * (1 / v[1:] + 1 / v[:-1]) * np.diff(h)))


def cross_validate(profiles: list[WindProfile]) -> dict[str, dict[str, dict[str, float]]]:
    structures = fold_structures(profiles)
    f = folds(profiles)
    h0s = np.array([DROP_M * (1 - x) for x in FRACTIONS])
    out: dict[str, dict[str, dict[str, float]]] = {}
    for method in (BelowMethod.PERSISTENCE, BelowMethod.BOUNDARY_LAYER):
        rows: dict[float, list[tuple[float, float, float]]] = {x: [] for x in FRACTIONS}
        for k, st in structures.items():
            sg = [gridded(p) for p, g in zip(profiles, f, strict=True) if g == k]
            s = samples(sg, h0s)
            if method is BelowMethod.PERSISTENCE:
                est = s.w0
            else:
                est = guess(s, np.array(st.gain_wind), np.array(st.gain_layer))
            rough = np.exp(log_roughness(sg, s, st))
            for i in range(s.m.size):
                x = FRACTIONS[int(np.argmin(np.abs(h0s - s.h0[i])))]
                t = descent_time_s(sg[s.sounding[i]], s.h0[i])
                rows[x].append((abs(s.m[i] - est[i]) * t,
                                st.radius_ms(method, s.h0[i], 0.5, rough[i]) * t,
                                st.radius_ms(method, s.h0[i], 0.9, rough[i]) * t))
        out[str(method)] = {f"{x:.2f}": {
            "miss_median_m": round(float(np.median([r[0] for r in v])), 1),
            "within_cep50": round(float(np.mean([r[0] <= r[1] for r in v])), 3),
            "within_cep90": round(float(np.mean([r[0] <= r[2] for r in v])), 3),
            "cep50_median_m": round(float(np.median([r[1] for r in v])), 1),
            "n": len(v)} for x, v in rows.items()}
    return out


def _regressors(s: Sounding, j: int, extra: str) -> list[complex]:
    """The columns of a regression of the mean wind below at grid index ``j`` (h0): the
    wind there, the mean of the 500 m above minus it, and ``extra``: ``intercept`` (a
    constant), ``far`` (the mean of the 1,500 m above, minus it), ``speed`` (``|w0| w0``),
    ``mirror`` (``conj w0``: a gain and turn differing by direction), ``levels`` (the
    winds 250 and 750 m up, minus it), ``elevation`` (the first two times the surface's
    elevation in km: a boundary layer over the high plains is not one over the coast)."""
    k = int(round(LAYER_M / STEP_M))
    w0 = complex(s.w[j])
    cols = [w0, complex(s.w[j:j + k + 1].mean()) - w0]
    z_km = s.surface_msl_m / 1000.0
    up = min(j + int(round(1500.0 / STEP_M)), s.w.size - 1)
    cols += {"base": [], "intercept": [1.0 + 0.0j],
             "far": [complex(s.w[j:up + 1].mean()) - w0],
             "speed": [abs(w0) * w0 / 10.0], "mirror": [w0.conjugate()],
             "levels": [complex(s.w[min(j + int(round(d / STEP_M)), s.w.size - 1)]) - w0
                        for d in (250.0, 750.0)],
             "elevation": [c * z_km for c in cols]}[extra]
    return cols


def compare_regressors(profiles: list[WindProfile]) -> dict[str, list[float]]:
    """The 2-fold cross-validated median miss (as :func:`cross_validate`) at the four
    quarters of the guess's regression with each of :func:`_regressors`' extra columns,
    complex gains per knot as ``fit_gains``; and persistence's."""
    f = folds(profiles)
    extra = [gridded(p) for p in other_days()]
    sg = [gridded(p) for p in profiles]
    h0s = [DROP_M * (1 - x) for x in FRACTIONS]
    out: dict[str, list[float]] = {}
    for name in ("base", "intercept", "far", "speed", "mirror", "levels", "elevation",
                 "persistence"):
        miss: list[list[float]] = [[] for _ in h0s]
        for k in (0, 1):
            train = [g for g, i in zip(sg, f, strict=True) if i != k] + extra
            x, y, h = [], [], []
            for g in train:
                top = min(TOP_AGL_M, g.h_m[-1] - 1500.0)
                for h0 in np.arange(H0_STEP_M, top + 1e-6, H0_STEP_M):
                    j = int(round(h0 / STEP_M))
                    x.append(_regressors(g, j, "base" if name == "persistence" else name))
                    y.append(_mean_below(g, j))
                    h.append(h0)
            phi = hats(np.array(h))
            xa = np.array(x)
            design = np.concatenate([phi * xa[:, [c]] for c in range(xa.shape[1])], axis=1)
            coef = np.linalg.lstsq(design, np.array(y), rcond=None)[0]
            for g in (g for g, i in zip(sg, f, strict=True) if i == k):
                for q, h0 in enumerate(h0s):
                    j = int(round(h0 / STEP_M))
                    cols = np.array(_regressors(g, j, "base" if name == "persistence"
                                                else name))
                    est = complex(g.w[j]) if name == "persistence" else complex(
                        np.concatenate([hats(np.array([h0]))[0] * c for c in cols]) @ coef)
                    miss[q].append(abs(_mean_below(g, j) - est) * descent_time_s(g, h0))
        out[name] = [round(float(np.median(m)), 1) for m in miss]
    return out


def _mean_below(s: Sounding, j: int) -> complex:
    """The time-weighted mean wind below grid index ``j`` (trapezoids)."""
    tw, w = s.tw[:j + 1], s.w[:j + 1]
    return complex(np.sum(0.5 * (tw[1:] * w[1:] + tw[:-1] * w[:-1]))
                   / np.sum(0.5 * (tw[1:] + tw[:-1])))


def as_source(st: WindStructure) -> str:
    """The constants as the Python of ``ground.predict.below.FITTED`` (lines within 99)."""
    import textwrap

    def value(v: object) -> str:
        if isinstance(v, tuple) and v and isinstance(v[0], complex):
            return "(" + ", ".join(f"complex({z.real:.4f}, {z.imag:.4f})" for z in v) + ")"
        return repr(v)

    lines = ["FITTED = WindStructure("]
    for k in ("knots_agl_m", "gain_wind", "gain_layer", "layer_m", "sigma_persistence_ms",
              "gamma_persistence", "dof_persistence", "sigma_boundary_layer_ms",
              "gamma_boundary_layer", "dof_boundary_layer", "sigma_climate_ms", "sf_sigma_ms",
              "sf_length_m", "sf_trend_ms_per_km", "prior_sigma_ms", "prior_length_m",
              "prior_dof", "prior_bias_ms"):
        lines += textwrap.wrap(f"{k}={value(getattr(st, k))},", 95, initial_indent="    ",
                               subsequent_indent="        ", break_on_hyphens=False)
    parts = textwrap.wrap(st.source, 80, drop_whitespace=False, break_on_hyphens=False)
    lines.append("    source=(" + "\n            ".join(repr(p) for p in parts) + "))")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cv", action="store_true", help="also the 2-fold cross-validation")
    ap.add_argument("--regressors", action="store_true",
                    help="also the cross-validated miss of the guess with other regressors")
    args = ap.parse_args(argv)
    profiles = bank()
    extra = other_days()
    print(f"{len(profiles)} bank soundings, {len(extra)} of other days, "
          f"{len(prior_pairs())} 12-h pairs")
    st = fit_structure(profiles + extra, prior_pairs(),
                       source="benchmarks/fit_wind_below.py: the 55 IEM soundings of "
                              "1999-05-04 00Z and 9 of other days (tests/data/soundings)")
    print(as_source(st))
    if args.cv:
        cv = cross_validate(profiles)
        print("2-fold cross-validation on the bank (each half scored with the model fitted "
              "on the other): at 25/50/75/90 % of a 10,000 ft descent")
        for method, res in cv.items():
            cells = "  ".join(f"{k}: miss {v['miss_median_m']:6.0f} m, CEP50 "
                              f"{v['cep50_median_m']:5.0f} m, in50 {v['within_cep50']:.0%}, "
                              f"in90 {v['within_cep90']:.0%} (n={v['n']})"
                              for k, v in res.items())
            print(f"  {method:15s} {cells}")
    if args.regressors:
        print("2-fold cross-validated median miss (m) at 25/50/75/90 % of a 10,000 ft "
              "descent, the guess with other regressors (_regressors):")
        for name, miss in compare_regressors(profiles).items():
            print(f"  {name:12s} " + " ".join(f"{m:6.0f}" for m in miss))
    return 0


if __name__ == "__main__":
    sys.exit(main())
