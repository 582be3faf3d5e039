"""The model of the winds below the sonde (ground.predict.below) and its fit
(benchmarks/fit_wind_below.py)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from ground.carp import ResponseWeights, fall_of
from ground.predict import FITTED, BelowMethod, WindBelow
from ground.predict.below import layer_weights, roughness_of, t_radius, t_scales
from ground.sonde import DEFAULT_SONDE
from physics.profiles import WindProfile
from physics.trajectory import DescentBody, fly_from

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import fit_wind_below as fit  # noqa: E402

GROUND = 100.0
Z0 = 1600.0


def _measured(z0: float, top: float, east, north, sigma: float = 0.1) -> WindProfile:
    z = np.arange(z0 + 25.0, top, 50.0)
    return WindProfile(z, np.broadcast_to(east(z), z.shape).astype(float),
                       np.broadcast_to(north(z), z.shape).astype(float),
                       np.full(z.size, sigma))


def test_student_t_radii_are_the_bivariate_t_quantiles() -> None:
    # |x|^2 / 2 of an isotropic bivariate t (unit scale, nu dof) is F(2, nu) distributed
    # (the ratio of chi2_2/2 to chi2_nu/nu); as nu grows, the Rayleigh sqrt(-2 ln(1 - p))
    for nu in (2.5, 4.0, 12.0):
        for p in (0.5, 0.9):
            assert t_radius(p, nu) == pytest.approx(math.sqrt(2 * stats.f.ppf(p, 2, nu)),
                                                    rel=1e-9)
    assert t_radius(0.5, math.inf) == pytest.approx(1.1774100225, rel=1e-9)
    assert t_radius(0.9, 1e9) == pytest.approx(t_radius(0.9, math.inf), rel=1e-6)
    # and the members t_scales makes follow that law
    rng = np.random.default_rng(3)
    x = rng.standard_normal((2, 40000)) * t_scales(rng, 4.0, 40000)
    r = np.hypot(*x)
    assert np.mean(r <= t_radius(0.9, 4.0)) == pytest.approx(0.9, abs=0.006)
    assert np.mean(r <= t_radius(0.5, 4.0)) == pytest.approx(0.5, abs=0.008)


def test_increments_follow_the_fitted_structure_function() -> None:
    d = np.array([0.0, 100.0, 400.0, 1500.0, 3000.0])
    c = FITTED.increment_covariance(d)
    # var of w(h0 - d) - w(h0) per component is D(d) / 2 (D is the vector mean square)
    assert np.diag(c) == pytest.approx(FITTED.structure_function(d) / 2)
    assert np.all(np.linalg.eigvalsh(c) > -1e-9)                   # a covariance
    # the Matern-3/2 part saturates at 2 s^2, the random shear keeps growing
    assert FITTED.structure_function(np.array([0.0]))[0] == 0.0
    big = FITTED.structure_function(np.array([20000.0]))[0]
    assert big == pytest.approx(2 * FITTED.sf_sigma_ms ** 2
                                + (20 * FITTED.sf_trend_ms_per_km) ** 2, rel=1e-3)


def test_the_guesses() -> None:
    meas = _measured(Z0, 3200.0, lambda z: 8.0 + 0.004 * (z - Z0), lambda z: 0.0 * z)
    w0 = (8.0, 0.0)
    pers = WindBelow(Z0, w0, 0.2, GROUND, measured=meas, method=BelowMethod.PERSISTENCE)
    assert pers.method == "persistence"
    assert np.all(pers.east == 8.0) and np.all(pers.north == 0.0)
    bl = WindBelow(Z0, w0, 0.2, GROUND, measured=meas)
    assert bl.method == "boundary_layer"
    # its time-weighted mean below is the fitted regression a w0 + b (wbar - w0), wbar the
    # mean measured wind of the layer above (module docstring)
    h0 = Z0 - GROUND
    a, b = FITTED.gains(h0)
    near = meas.alt_msl_m <= Z0 + FITTED.layer_m
    wbar = complex(meas.wind_e_ms[near].mean(), 0.0)
    want = a * complex(*w0) + b * (wbar - complex(*w0))
    w = layer_weights(bl.alt_msl_m, GROUND, Z0)
    assert complex(w @ bl.east, w @ bl.north) == pytest.approx(want, abs=1e-9)
    assert bl.east[-1] == pytest.approx(8.0) and bl.north[-1] == pytest.approx(0.0)
    # real winds weaken and back (turn counter-clockwise) towards the ground
    assert abs(a) < 1 and np.angle(a) > 0
    # nothing measured yet: no wind assumed, with the spread of real winds
    none = WindBelow(Z0, w0, 5.0, GROUND, measured=None)
    assert none.method == "no_wind_yet" and np.all(none.east == 0.0)
    assert none.sigma_mean_ms == pytest.approx(FITTED.spread(BelowMethod.NO_WIND_YET, h0)[0])
    assert none.sigma_mean_ms > 3 * bl.sigma_mean_ms


def test_spread_of_the_mean_below_is_the_fitted_one() -> None:
    meas = _measured(Z0, 3200.0, lambda z: 6.0 + 0.0 * z, lambda z: -2.0 + 0.0 * z)
    bl = WindBelow(Z0, (6.0, -2.0), 0.0, GROUND, measured=meas)
    h0 = Z0 - GROUND
    assert bl.roughness == pytest.approx(FITTED.rough_range[0])       # a uniform wind
    # the fitted spread of the guess, plus the live estimate's own error (at least the
    # measurement floor, fading with depth)
    fitted = FITTED.sigma_mean_ms(BelowMethod.BOUNDARY_LAYER, h0, bl.roughness)
    assert fitted < bl.sigma_mean_ms < math.hypot(fitted, FITTED.measurement_floor_ms)
    # a rougher atmosphere measured above: a wider spread (rough^(gamma/2))
    wavy = _measured(Z0, 3200.0, lambda z: 6.0 + 4.0 * np.sin(z / 200.0), lambda z: 0.0 * z)
    rough = WindBelow(Z0, (6.0, -2.0), 0.0, GROUND, measured=wavy)
    assert rough.roughness > 2.0 and rough.sigma_mean_ms > bl.sigma_mean_ms


def test_roughness_of_a_linear_shear() -> None:
    # a constant shear s: every difference over the lag is s * lag
    z = np.arange(0.0, 1500.0, 50.0)
    s = 0.006
    w = (5.0 + s * z) + 0j
    lag = FITTED.rough_lag_m
    want = (s * lag) ** 2 / FITTED.structure_function(np.array([lag]))[0]
    assert roughness_of(z, w, FITTED) == pytest.approx(want, rel=1e-9)
    assert roughness_of(z[:10], w[:10], FITTED) == 1.0                # too short to tell


def test_response_sigmas_are_those_of_the_members() -> None:
    # a fall flown through the guess; the displacement's spread from response_sigmas (exact)
    # against members drawn by deviations() through the same linear response
    meas = _measured(Z0, 3200.0, lambda z: 7.0 + 0.003 * (z - Z0), lambda z: 1.0 + 0.0 * z)
    prior_z = np.arange(0.0, 3500.0, 50.0)
    prior = WindProfile(prior_z, 5.0 + 0.002 * prior_z, np.full(prior_z.size, 2.0))
    bel = WindBelow(Z0, (7.0, 1.0), 0.3, GROUND, measured=meas, prior=prior)
    assert bel.method == "prior" and len(bel.parts) == 3
    body = DescentBody(DEFAULT_SONDE.mass_kg, DEFAULT_SONDE.cd_vertical,
                       DEFAULT_SONDE.reference_area_m2, DEFAULT_SONDE.cd_horizontal,
                       DEFAULT_SONDE.horizontal_area_m2)
    wind = bel.field()
    tr = fly_from(np.array([0.0, 0.0, Z0]), np.array([7.0, 1.0, -7.0]), 0.0, body, wind,
                  ground_msl_m=GROUND, dt_s=1.0, record_every=1)
    rw = ResponseWeights.of(fall_of(tr, wind, 0), 0.5 * DEFAULT_SONDE.cd_horizontal
                            * DEFAULT_SONDE.horizontal_area_m2 / DEFAULT_SONDE.mass_kg, wind)
    parts = bel.response_sigmas(rw.alt_mid_m, rw.interval)
    var = sum(sd * sd * (dof / (dof - 2) if math.isfinite(dof) else 1.0) for sd, dof in parts)
    dev = bel.deviations(np.random.default_rng(5), 20000)
    de, _ = dev.at(rw.alt_mid_m)
    x = rw.interval @ de
    assert np.std(x) == pytest.approx(math.sqrt(var), rel=0.03)


def test_a_prior_is_corrected_by_the_measured_misfit_and_checked() -> None:
    truth = lambda z: 4.0 + 0.004 * z                                      # noqa: E731
    meas = _measured(Z0, 3200.0, truth, lambda z: 0.0 * z)
    pz = np.arange(0.0, 3600.0, 50.0)
    w0 = (truth(Z0), 0.0)
    for off, stated in ((2.0, 2.0), (10.0, 1.0), (10.0, None)):
        prior = WindProfile(pz, truth(pz) + off, np.zeros(pz.size))        # a biased forecast
        bel = WindBelow(Z0, w0, 0.1, GROUND, measured=meas, prior=prior,
                        prior_sigma_ms=stated)
        # the measured bias is carried below the sonde: the blend starts from the measured
        # wind and its mean below is the truth's, not the raw prior's
        assert bel.east[-1] == pytest.approx(truth(Z0), abs=0.02)
        w = layer_weights(bel.alt_msl_m, GROUND, Z0)
        assert abs(w @ (bel.east - truth(bel.alt_msl_m))) < 0.1 * off
        assert 0.0 < bel.blend_weight < 1.0 and bel.prior_scale == 1.0
    # a misfit that varies far more than the stated sigma: the prior's scale is raised
    wavy = WindProfile(pz, truth(pz) + 5.0 * np.sin(pz / 300.0), np.zeros(pz.size))
    bel = WindBelow(Z0, w0, 0.1, GROUND, measured=meas, prior=wavy, prior_sigma_ms=0.5)
    assert bel.prior_scale > 1.5
    # the prior alone before anything is measured
    alone = WindBelow(Z0, w0, 5.0, GROUND, prior=prior, prior_sigma_ms=1.0)
    assert alone.method == "prior" and alone.east == pytest.approx(
        np.interp(alone.alt_msl_m, pz, truth(pz) + 10.0))


# --- the fit -------------------------------------------------------------------------------
def test_fit_gains_recover_a_known_regression() -> None:
    rng = np.random.default_rng(1)
    n = 4000
    h0 = rng.uniform(50.0, 8000.0, n)
    w0 = rng.normal(0, 8, n) + 1j * rng.normal(0, 8, n)
    wbar = w0 + rng.normal(0, 2, n) + 1j * rng.normal(0, 2, n)
    phi = fit.hats(h0)
    a_true = np.linspace(1.0, 0.5, len(fit.KNOTS_AGL_M)) * np.exp(1j * 0.2)
    b_true = np.linspace(-0.2, -1.0, len(fit.KNOTS_AGL_M)) + 0j
    m = (phi @ a_true) * w0 + (phi @ b_true) * (wbar - w0)
    s = fit.Samples(np.zeros(n, dtype=int), h0, m, w0, wbar)
    a, b = fit.fit_gains(s)
    assert a == pytest.approx(a_true, abs=1e-9) and b == pytest.approx(b_true, abs=1e-9)


def test_knot_spread_recovers_a_student_t() -> None:
    rng = np.random.default_rng(2)
    n = 6000
    h0 = rng.uniform(0.0, 8000.0, n)
    scale = 0.5 + h0 / 2000.0
    err = (rng.standard_normal(n) + 1j * rng.standard_normal(n)) * scale \
        * t_scales(rng, 5.0, n)
    s, g, dof = fit.knot_spread(h0, err, np.zeros(n))
    assert np.array(s) == pytest.approx(0.5 + np.array(fit.KNOTS_AGL_M) / 2000.0, rel=0.15)
    assert np.median(dof) == pytest.approx(5.0, rel=0.4)


def test_the_stored_fit_is_the_scripts_on_its_data() -> None:
    # FITTED states its source; its gains are those of the script's least squares on the
    # soundings it names (the gains alone: the spreads take the script a minute)
    assert "fit_wind_below.py" in FITTED.source
    profiles = fit.bank() + fit.other_days()
    assert len(profiles) == 64
    a, b = fit.fit_gains(fit.samples([fit.gridded(p) for p in profiles]))
    assert np.array(FITTED.gain_wind) == pytest.approx(a, abs=1e-4)
    assert np.array(FITTED.gain_layer) == pytest.approx(b, abs=1e-4)
    sf = fit.fit_structure_function([fit.gridded(p) for p in profiles])
    assert (FITTED.sf_sigma_ms, FITTED.sf_length_m, FITTED.sf_trend_ms_per_km) == \
        pytest.approx(sf, rel=1e-3)
    assert (FITTED.prior_bias_ms, FITTED.prior_sigma_ms, FITTED.prior_length_m) == \
        pytest.approx(fit.fit_prior(fit.prior_pairs()), rel=1e-3)


def test_student_t_variance_factor_is_scipys() -> None:
    # the variance of a unit-scale Student-t, nu / (nu - 2) (scipy.stats.t.var), 1 for a
    # Gaussian; ErrorPart.total and WindStructure.sigma_mean_ms scale by it
    from ground.predict.below import t_variance_factor

    for nu in (2.5, 4.0, 12.0):
        assert t_variance_factor(nu) == pytest.approx(float(stats.t.var(nu)), rel=1e-12)
    assert t_variance_factor(math.inf) == 1.0


def test_layer_weights_are_the_time_weighted_mean_by_quadrature() -> None:
    # layer_weights @ f is the mean of f over [lo, hi] weighted by the time spent per metre,
    # 1 / V with V ~ rho^-1/2 (seed eq. 2): int f sqrt(rho) dz / int sqrt(rho) dz. Reference:
    # scipy.integrate.quad with ambiance's density (not the tabulated one); the trapezoid on a
    # 50 m grid agrees to ~1e-4 relative for these smooth integrands (measured 0.02 m on the
    # mean altitude 1515 m; one end weighted in full instead of half moves it by 13 m).
    from scipy.integrate import quad

    from physics.atmosphere import atmosphere

    def w(z: float) -> float:
        return math.sqrt(float(atmosphere(z).density_kgm3))

    z = np.arange(0.0, 4001.0, 50.0)
    lo, hi = 100.0, 3000.0
    lw = layer_weights(z, lo, hi)
    assert lw.sum() == pytest.approx(1.0) and np.all(lw[(z < lo) | (z > hi)] == 0.0)
    norm = quad(w, lo, hi)[0]
    for f in (lambda x: x, lambda x: x * x / 1000.0, lambda x: math.sin(x / 500.0)):
        want = quad(lambda x, f=f: f(x) * w(x), lo, hi, limit=200)[0] / norm
        got = float(lw @ np.array([f(x) for x in z]))
        assert got == pytest.approx(want, abs=1e-3 * max(1.0, abs(want)))
