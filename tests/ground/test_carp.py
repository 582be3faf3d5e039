"""The CARP solver and its Monte Carlo dispersion (ground.carp)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ground.carp import (
    Approach,
    Drop,
    ErrorSources,
    Payload,
    ResponseWeights,
    Target,
    carp_json,
    carp_warnings,
    dispersion_budget,
    dispersion_stats,
    fly_payload,
    gauss_markov_paths,
    monte_carlo,
    solve_carp,
    wind_deviations,
    wind_response,
)
from ground.errors import GroundError
from physics.profiles import WindProfile
from physics.sensitivity import miss_from_change
from physics.trajectory import Release, simulate
from physics.units import FT_M
from physics.wind import ConstantWind, LinearShear, SinusoidalWind, TabulatedWind

C9 = Payload.from_system("C-9", 112.0)
TARGET = Target(35.1, -79.0, 100.0)
RUN_IN = Approach(90.0, 130.0, 10000 * FT_M)
WEST10 = ConstantWind(10.0, 0.0)        # 10 m/s from 270: the seed's sensitivity wind


@pytest.fixture(scope="module")
def sol10():
    return solve_carp(C9, TARGET, RUN_IN, WEST10)


def test_release_is_upwind_by_drift_and_throw(sol10) -> None:
    s = sol10
    assert s.residual_m < 1.0 and s.iterations <= 3
    # release + throw + drift = target (0, 0): the decomposition is exact by construction
    assert s.release_east_m + s.fall.throw_m[0] + s.fall.drift_m[0] == pytest.approx(0.0,
                                                                                  abs=1.0)
    # drift: the wind times the fall (10 m/s, every second of the fall)
    assert s.fall.drift_m[0] == pytest.approx(10.0 * s.fall_time_s, rel=1e-6)
    assert abs(s.release_north_m) < 1.0 and s.release_lon_deg < TARGET.lon_deg
    assert s.release_bearing_deg == pytest.approx(270.0, abs=0.1)
    lat, lon = s.impact_latlon()
    assert (lat, lon) == pytest.approx((TARGET.lat_deg, TARGET.lon_deg), abs=1e-7)


def test_the_airspeed_matters_little_seed_figure5() -> None:
    # seed, Figure 5: 150 vs 250 KIAS from 10,000 ft moves the impact by less than 100 ft
    calm = ConstantWind(0.0, 0.0)
    a = solve_carp(C9, TARGET, Approach(90.0, 150.0, RUN_IN.release_alt_agl_m), calm)
    b = solve_carp(C9, TARGET, Approach(90.0, 250.0, RUN_IN.release_alt_agl_m), calm)
    assert 0 < b.fall.throw_m[0] - a.fall.throw_m[0] < 100 * FT_M
    assert a.release_east_m == pytest.approx(-a.fall.throw_m[0], abs=0.5)  # calm: throw only


def test_the_solution_does_not_depend_on_the_heading_in_calm_air() -> None:
    calm = ConstantWind(0.0, 0.0)
    a = solve_carp(C9, TARGET, Approach(0.0, 130.0, 1000.0), calm)
    b = solve_carp(C9, TARGET, Approach(180.0, 130.0, 1000.0), calm)
    assert a.release_north_m == pytest.approx(-b.release_north_m, abs=0.01)
    assert a.release_distance_m == pytest.approx(b.release_distance_m, abs=0.01)


def test_solution_flown_forward_hits_the_target_in_shear() -> None:
    shear = LinearShear.between(100.0, (2.0, 5.0), 3148.0, (-15.0, 20.0))
    s = solve_carp(C9, TARGET, Approach(300.0, 130.0, 3048.0), shear)
    tr = simulate(C9.body(), s.release(), shear, ground_msl_m=100.0, dt_s=0.05,
                  record_every=None)        # an independent flight at a finer step
    assert math.hypot(*tr.impact_pos_m[0, :2]) < 1.0


def test_mass_sensitivity_against_seed_eq2(sol10) -> None:
    # seed, "Mass, CD and A vs miss distance": a 10 % heavier payload falls faster and lands
    # short by W dT; eq. 2 (physics.sensitivity) with our own descent time is the reference.
    for rel in (0.10, -0.10):
        tr = simulate(Payload.from_system("C-9", 112.0 * (1 + rel)).body(), sol10.release(),
                      WEST10, ground_msl_m=100.0, record_every=None)
        moved = tr.impact_pos_m[0, 0]
        eq2 = miss_from_change(sol10.fall_time_s, 10.0, rel).miss_m
        assert np.sign(moved) == -np.sign(rel)           # heavier lands short
        # the full trajectory's time saving is a little less than eq. 2's (the release
        # transient and the changing density): within 8 %
        assert abs(moved) == pytest.approx(abs(eq2), rel=0.08)


def test_linear_wind_response_matches_flights_in_perturbed_profiles(sol10) -> None:
    # the Monte Carlo's wind errors act by linear response: check against members flown
    # one by one through the perturbed profiles (independent nonlinear integrations)
    z = np.arange(0.0, 3400.0, 25.0)
    base = SinusoidalWind(10.0, 6.0, 1500.0)
    be, _ = base.components(z)
    prof = WindProfile(z, np.asarray(be), np.zeros(z.size), np.full(z.size, 0.5))
    w = prof.field()
    s = solve_carp(C9, TARGET, RUN_IN, w)
    dev = wind_deviations(np.random.default_rng(3), prof, 100.0, s.release_alt_msl_m,
                          ErrorSources().only("wind"), 4)
    u0e, u0n = dev.at(np.array([s.release_alt_msl_m]))
    dx, dy = wind_response(s.fall, C9.kx_m2kg, w, dev, u0_e=u0e[0], u0_n=u0n[0])
    weights = ResponseWeights.of(s.fall, C9.kx_m2kg, w)
    de, _ = dev.at(weights.alt_mid_m)
    assert np.allclose(weights.start[0] * u0e[0] + weights.interval @ de, dx, atol=1e-9)
    for k in range(4):
        pe = np.interp(z, dev.alt_msl_m, dev.east_ms[:, k])
        pn = np.interp(z, dev.alt_msl_m, dev.north_ms[:, k])
        tr = simulate(C9.body(), s.release(), TabulatedWind(z, np.asarray(be) + pe, pn),
                      ground_msl_m=100.0, dt_s=0.1, record_every=None)
        exact = tr.impact_pos_m[0, :2] - np.array([s.impact_east_m, s.impact_north_m])
        assert math.hypot(exact[0] - dx[k], exact[1] - dy[k]) < 1.0
        assert math.hypot(*exact) > 10.0                   # the test has teeth


def test_response_weights_carry_a_uniform_wind_exactly(sol10) -> None:
    w = ResponseWeights.of(sol10.fall, C9.kx_m2kg, WEST10)
    # a uniform 3 m/s wind with the body already moving with it: 3 m/s x the remaining time
    for alt in (3000.0, 1500.0, 400.0):
        m, s0, wm, t_rem = w.suffix(alt)
        x = s0 * 3.0 + wm * 3.0 + float(np.sum(w.interval[m + 1:])) * 3.0
        assert x == pytest.approx(3.0 * t_rem, rel=1e-9)


def test_gauss_markov_paths_have_the_stated_statistics() -> None:
    d = np.arange(0.0, 5000.0, 50.0)
    x = gauss_markov_paths(np.random.default_rng(0), d, 4000, 500.0)
    assert np.std(x, axis=1).mean() == pytest.approx(1.0, rel=0.03)
    lag = 10                                            # 500 m: correlation exp(-1)
    c = np.mean(x[:-lag] * x[lag:]) / np.mean(x * x)
    assert c == pytest.approx(math.exp(-1.0), abs=0.03)
    y = gauss_markov_paths(np.random.default_rng(0), d, 4000, 500.0, start_zero=True)
    assert np.all(y[0] == 0.0)
    assert np.var(y[10]) == pytest.approx(1 - math.exp(-2.0), rel=0.08)


def test_dispersion_stats_of_a_known_gaussian() -> None:
    rng = np.random.default_rng(1)
    a, b, th = 100.0, 30.0, math.radians(30.0)        # major axis toward bearing 030
    u = rng.standard_normal((2, 20000))
    east = a * u[0] * math.sin(th) - b * u[1] * math.cos(th)
    north = a * u[0] * math.cos(th) + b * u[1] * math.sin(th)
    st = dispersion_stats(east, north)
    assert st["semi_major_m"] == pytest.approx(a, rel=0.03)
    assert st["semi_minor_m"] == pytest.approx(b, rel=0.03)
    assert st["orientation_deg"] == pytest.approx(30.0, abs=1.0)
    # CEP of an isotropic 2-D normal: sigma sqrt(2 ln 2) (Rayleigh median)
    iso = dispersion_stats(50 * rng.standard_normal(20000), 50 * rng.standard_normal(20000))
    assert iso["cep50_m"] == pytest.approx(50 * math.sqrt(2 * math.log(2)), rel=0.03)
    assert iso["cep90_m"] == pytest.approx(50 * math.sqrt(2 * math.log(10)), rel=0.03)


def test_monte_carlo_sources_one_at_a_time(sol10) -> None:
    # timing alone: the release moves along the ground velocity; 1-D normal, median |x| =
    # 0.6745 sigma, sigma = 1 s x ground speed
    gs = math.hypot(*sol10.ground_velocity_ms)
    t = monte_carlo(sol10, WEST10, None, ErrorSources().only("timing"), members=2000, seed=2)
    assert t.cep50_m == pytest.approx(0.6745 * gs, rel=0.06)
    assert t.stats["orientation_deg"] == pytest.approx(90.0, abs=1.0)
    # mass alone: sigma of the along-wind miss = |d impact / d mass| x 2 %
    m = monte_carlo(sol10, WEST10, None, ErrorSources().only("mass"), members=2000, seed=2)
    heavy = fly_payload(Payload.from_system("C-9", 112.0 * 1.02), sol10.release(), WEST10,
                        100.0)
    assert m.stats["semi_major_m"] == pytest.approx(abs(heavy.impact_m[0]), rel=0.08)
    # everything together is larger than any one source, and reproducible from the seed
    allsrc = monte_carlo(sol10, WEST10, None, ErrorSources(), members=500, seed=5)
    again = monte_carlo(sol10, WEST10, None, ErrorSources(), members=500, seed=5)
    assert np.array_equal(allsrc.east_m, again.east_m)
    assert allsrc.cep90_m > max(t.cep90_m, m.cep90_m)
    assert allsrc.landed == 500


def test_profile_sigma_enters_the_dispersion(sol10) -> None:
    z = np.arange(0.0, 3400.0, 50.0)
    quiet = WindProfile(z, np.full(z.size, 10.0), np.zeros(z.size), np.full(z.size, 0.05))
    noisy = WindProfile(z, np.full(z.size, 10.0), np.zeros(z.size), np.full(z.size, 0.5))
    only = ErrorSources().only("wind")
    a = monte_carlo(sol10, WEST10, quiet, only, members=400, seed=1)
    b = monte_carlo(sol10, WEST10, noisy, only, members=400, seed=1)
    assert b.cep50_m == pytest.approx(10 * a.cep50_m, rel=0.01)   # linear in sigma
    budget = dispersion_budget(sol10, WEST10, noisy, ErrorSources(), members=200, seed=1)
    assert set(budget) == set(ErrorSources.SOURCES)
    assert budget["wind"]["cep50_m"] == pytest.approx(
        monte_carlo(sol10, WEST10, noisy, only, members=200, seed=1).cep50_m, abs=0.01)


def test_other_wind_errors_enter_by_the_same_response(sol10) -> None:
    # wind errors of another origin (the winds still below a descending sonde): a 1 m/s
    # northward change of the wind below 1,500 m AGL, the same for every member, moves every
    # impact as flying the payload through that changed wind does (the physics, reference)
    from ground.carp import Deviations

    lo = 100.0 + 1500.0
    z = np.array([0.0, lo, lo + 1.0])

    def below(rng, n):
        north = np.zeros((3, n))
        north[:2] = 1.0
        return Deviations(z, np.zeros((3, n)), north)

    none = ErrorSources(mass_rel_sigma=0.0, cd_vertical_rel_sigma=0.0, area_rel_sigma=0.0,
                        cd_horizontal_range=None, timing_sigma_s=0.0, wind_sigma_scale=0.0)
    d = monte_carlo(sol10, WEST10, None, none, members=20, seed=3, wind_errors=below)
    zz = np.array([0.0, lo, lo + 1.0, 5000.0])
    changed = TabulatedWind(zz, np.full(4, 10.0), np.array([1.0, 1.0, 0.0, 0.0]))
    flown = fly_payload(C9, sol10.release(), changed, 100.0)
    assert d.north_m == pytest.approx(np.full(20, flown.impact_m[1]), abs=0.5)
    assert d.east_m == pytest.approx(np.full(20, flown.impact_m[0]), abs=0.5)
    assert abs(flown.impact_m[1]) > 150.0                 # about 1 m/s x 250 s
    # it belongs to the wind in the budget
    budget = dispersion_budget(sol10, WEST10, None, none, members=20, seed=3,
                               wind_errors=below)
    assert budget["wind"]["cep50_m"] == pytest.approx(abs(flown.impact_m[1]), abs=1.0)
    assert budget["mass"]["cep50_m"] == 0.0


def test_a_drop_with_its_own_aim_point() -> None:
    rel = Release(alt_msl_m=1100.0, heading_deg=0.0, airspeed_kias=130.0, east_m=50.0)
    fall = fly_payload(C9, rel, WEST10, 100.0)
    d = Drop(C9, rel, 100.0, fall, (0.0, 70.0), (float(fall.impact_m[0]),
                                                 float(fall.impact_m[1])))
    disp = monte_carlo(d, WEST10, None, ErrorSources().only("mass"), members=300, seed=0)
    assert abs(disp.stats["mpi_east_m"]) < 5.0 and abs(disp.stats["mpi_north_m"]) < 5.0


@pytest.mark.parametrize("kwargs,match", [
    ({"airspeed_kias": 20.0}, "not an airdrop speed"),
    ({"airspeed_kias": 1000.0}, "not an airdrop speed"),
    ({"airspeed_kias": math.nan}, "not an airdrop speed"),
    ({"release_alt_agl_m": 0.0}, "release below the ground"),
    ({"release_alt_agl_m": -300.0}, "release below the ground"),
])
def test_bad_approach(kwargs, match) -> None:
    args = {"heading_deg": 90.0, "airspeed_kias": 130.0, "release_alt_agl_m": 1000.0, **kwargs}
    with pytest.raises(GroundError, match=match):
        Approach(**args)


def test_unreachable_target() -> None:
    g12 = Payload.from_system("G-12", 800.0)
    with pytest.raises(GroundError, match="target unreachable from 25000 ft"):
        solve_carp(g12, TARGET, Approach(90.0, 140.0, 25000 * FT_M), ConstantWind(80.0, 0.0))


def test_bad_targets_and_payloads() -> None:
    with pytest.raises(GroundError, match="latitude"):
        Target(95.0, 0.0)
    with pytest.raises(GroundError, match="elevation"):
        Target(35.0, 0.0, 9000.0)
    with pytest.raises(GroundError, match="unknown parachute system"):
        Payload.from_system("T-11", 100.0)
    with pytest.raises(GroundError, match="mass_kg"):
        Payload.from_system("C-9", -5.0)


def test_carp_json_has_the_design_keys(sol10) -> None:
    disp = monte_carlo(sol10, WEST10, None, members=50, seed=0)
    doc = carp_json(sol10, disp, warnings=carp_warnings(sol10))
    assert set(doc["release"]) >= {"lat_deg", "lon_deg", "alt_msl_m"}
    assert set(doc["payload"]) >= {"system", "mass_kg", "cd_vertical", "reference_area_m2",
                                   "cd_horizontal", "horizontal_area_m2"}
    assert set(doc["predicted_impact"]) >= {"lat_deg", "lon_deg"}
    assert set(doc["dispersion"]) >= {"cep50_m", "cep90_m", "semi_major_m", "semi_minor_m",
                                      "orientation_deg"}
    assert doc["warnings"] == []
    heavy = solve_carp(Payload.from_system("C-9", 200.0), TARGET, RUN_IN, WEST10)
    assert "outside the C-9's 90-135 kg" in carp_warnings(heavy)[0]


def test_cep_and_mpi_are_about_the_aim_point() -> None:
    # impacts of an isotropic 2-D normal (sigma 50 m) centred 300 m east, 200 m south: about
    # that aim the CEPs are the Rayleigh quantiles sigma sqrt(2 ln 2) and sigma sqrt(2 ln 10)
    # and the MPI offset is nil; about the origin they are those of a point 360.6 m away.
    rng = np.random.default_rng(4)
    e = 300.0 + 50.0 * rng.standard_normal(20000)
    n = -200.0 + 50.0 * rng.standard_normal(20000)
    st = dispersion_stats(e, n, (300.0, -200.0))
    assert st["cep50_m"] == pytest.approx(50 * math.sqrt(2 * math.log(2)), rel=0.03)
    assert st["cep90_m"] == pytest.approx(50 * math.sqrt(2 * math.log(10)), rel=0.03)
    assert math.hypot(st["mpi_east_m"], st["mpi_north_m"]) < 2.0
    far = dispersion_stats(e, n)
    assert far["cep50_m"] == pytest.approx(math.hypot(300.0, 200.0), rel=0.03)
    assert (far["mpi_east_m"], far["mpi_north_m"]) == pytest.approx((300.0, -200.0), abs=2.0)


def test_drift_and_throw_in_a_shear_against_scipy() -> None:
    # Fall.drift_m is the integral of the wind along the fall, throw_m the rest of the
    # displacement. Reference: seed eq. 1 in 3-D with the drift integral as two extra states,
    # integrated by scipy's DOP853 at rtol 1e-10 (as tests/physics/test_trajectory's
    # reference_impact), not by the solver's recorded samples.
    from scipy.integrate import solve_ivp

    from physics.atmosphere import standard_table
    from physics.units import G0_MS2

    shear = LinearShear.between(100.0, (2.0, 5.0), 3148.0, (-15.0, 20.0))
    rel = Release(alt_msl_m=3148.0, heading_deg=300.0, airspeed_kias=130.0)
    fall = fly_payload(C9, rel, shear, 100.0)
    atm = standard_table()
    body = C9.body()
    kz, kx, _ = body.drag_factors(1)
    (p0,), (v0,) = rel.initial_state(shear, 1)

    def rhs(t: float, y: np.ndarray) -> list[float]:
        rho = float(atm.density_kgm3(y[2]))
        we, wn = (float(c) for c in shear(np.array([y[2]]))[0])
        rx, ry, rz = y[3] - we, y[4] - wn, y[5]
        s = math.sqrt(rx * rx + ry * ry + rz * rz)
        return [y[3], y[4], y[5], -rho * s * kx[0] * rx, -rho * s * kx[0] * ry,
                -rho * s * kz[0] * rz - G0_MS2, we, wn]

    def ground(t: float, y: np.ndarray) -> float:
        return y[2] - 100.0

    ground.terminal = True  # type: ignore[attr-defined]
    ground.direction = -1  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, 3600.0), np.r_[p0, v0, 0.0, 0.0], method="DOP853",
                    rtol=1e-10, atol=1e-9, events=ground)
    y = sol.y_events[0][0]
    assert fall.duration_s == pytest.approx(sol.t_events[0][0], abs=0.01)
    assert fall.drift_m == pytest.approx((y[6], y[7]), abs=0.3)
    assert fall.throw_m == pytest.approx((y[0] - y[6], y[1] - y[7]), abs=0.3)


def test_a_custom_payloads_horizontal_area_is_the_seeds_sphere() -> None:
    # seed, "TRAJECTORY SIMULATIONS": horizontal drag on the cross-section of a sphere of
    # 0.7 x the canopy diameter; for a custom canopy of reference area A that diameter is the
    # nominal D0 = sqrt(4 A / pi): A = 50 m^2 -> D0 = 7.979 m -> pi (0.35 D0)^2 = 24.50 m^2
    # (= 0.49 A exactly), and kx = 0.5 x 0.30 x 24.50 / 112 = 0.03281 m^2/kg.
    p = Payload.custom(112.0, 50.0)
    assert p.horizontal_area_m2 == pytest.approx(24.50, abs=0.005)
    assert p.horizontal_area_m2 == pytest.approx(0.49 * 50.0, rel=1e-12)
    assert p.kx_m2kg == pytest.approx(0.5 * 0.30 * 24.50 / 112.0, rel=2e-4)
    assert Payload.custom(112.0, 50.0, horizontal_area_m2=10.0).horizontal_area_m2 == 10.0
