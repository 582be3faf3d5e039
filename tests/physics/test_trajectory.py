"""Point-mass trajectories: physics invariants, accuracy against a reference, API contract."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from physics.atmosphere import standard_table
from physics.canopy import C9, G12, scale_model
from physics.errors import PhysicsError
from physics.trajectory import (
    DescentBody,
    Release,
    acceleration,
    fly_from,
    simulate,
    step,
)
from physics.units import FT_M, G0_MS2, KT_MS
from physics.wind import (
    ConstantWind,
    LinearShear,
    SinusoidalWind,
    TabulatedWind,
    TimeVaryingWind,
    components_of,
)

C9_112 = DescentBody.from_canopy(C9, 112.0)


def reference_impact(body: DescentBody, release: Release, wind, ground: float = 0.0):
    """Independent reference: the same equations (seed eq. 1 in 3-D) integrated by scipy's
    DOP853 at rtol 1e-11 with a terminal ground event, one member, scalar code."""
    atm = standard_table()
    (p0,), (v0,) = release.initial_state(wind, 1)
    kz, kx, _ = body.drag_factors(1)

    def rhs(t: float, y: np.ndarray) -> list[float]:
        rho = float(atm.density_kgm3(y[2]))
        we, wn = components_of(wind, np.array(y[2]), t)
        rx, ry, rz = y[3] - float(we), y[4] - float(wn), y[5]
        s = math.sqrt(rx * rx + ry * ry + rz * rz)
        return [y[3], y[4], y[5], -rho * s * kx[0] * rx, -rho * s * kx[0] * ry,
                -rho * s * kz[0] * rz - G0_MS2]

    def ground_event(t: float, y: np.ndarray) -> float:
        return y[2] - ground

    ground_event.terminal = True  # type: ignore[attr-defined]
    ground_event.direction = -1  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (release.t_s, release.t_s + 7200.0), np.r_[p0, v0], method="DOP853",
                    rtol=1e-11, atol=1e-9, events=ground_event)
    return sol.t_events[0][0], sol.y_events[0][0]


@pytest.mark.parametrize(("alt_ft", "kias", "wind"), [
    (25000, 250.0, ConstantWind(10.0, 0.0)),
    (10000, 150.0, SinusoidalWind(10.0, 5.0, 3000.0, from_deg=250.0)),
])
def test_matches_tight_reference(alt_ft: float, kias: float, wind) -> None:
    # bench_trajectory.py's target: impacts within 1 m of the reference at dt = 0.1 s.
    release = Release(alt_msl_m=alt_ft * FT_M, heading_deg=90.0, airspeed_kias=kias)
    body = DescentBody.from_canopy(C9, 90.0)
    t_ref, y_ref = reference_impact(body, release, wind)
    tr = simulate(body, release, wind, dt_s=0.1, record_every=None)
    assert np.hypot(*(tr.impact_pos_m[0, :2] - y_ref[:2])) < 0.2  # measured 0.07-0.09 m
    assert tr.impact_t_s[0] == pytest.approx(t_ref, abs=0.01)
    assert tr.impact_vel_ms[0] == pytest.approx(y_ref[3:], abs=0.01)


@settings(max_examples=25, deadline=None)
@given(mass=st.floats(0.3, 1000.0), cd=st.floats(0.5, 1.2),
       area_to_mass=st.floats(0.2, 0.7), alt=st.floats(200.0, 8000.0),
       ground=st.floats(-300.0, 150.0))
def test_zero_wind_zero_airspeed_falls_straight_down(mass: float, cd: float,
                                                     area_to_mass: float, alt: float,
                                                     ground: float) -> None:
    area = mass * area_to_mass  # A/m of real systems (seed: 0.32-0.57 m^2/kg)
    body = DescentBody(mass, cd, area, 0.3, 0.4 * area)
    tr = simulate(body, Release(alt_msl_m=alt), ConstantWind(), ground_msl_m=ground,
                  record_every=50)
    assert tr.landed[0]
    assert np.all(tr.pos_m[:, 0, :2] == 0.0)
    assert np.all(tr.impact_pos_m[0] == [0.0, 0.0, ground])
    assert np.all(np.diff(tr.pos_m[:, 0, 2]) <= 0)


def test_steady_descent_matches_eq2() -> None:
    # Seed eq. 2: Zdot = (m g / (0.5 rho CDz Az))^1/2 once the release transient is gone.
    tr = simulate(C9_112, Release(alt_msl_m=7620.0, heading_deg=45.0, airspeed_kias=150.0),
                  ConstantWind(8.0, 3.0), dt_s=0.1, record_every=10)
    late = tr.t_s > 60.0
    z = tr.pos_m[late, 0, 2]
    vz = tr.vel_ms[late, 0, 2]
    flying = z > 0
    rho = standard_table().density_kgm3(z[flying])
    eq2 = np.sqrt(112.0 * G0_MS2 / (0.5 * rho * C9.cd_vertical * C9.reference_area_m2))
    # The residual is the deceleration as the air thickens (~2e-4 of g): well below 0.2 %.
    assert np.max(np.abs(-vz[flying] / eq2 - 1)) < 2e-3
    # And it is a good wind sensor: horizontal velocity = wind after the transient.
    assert tr.vel_ms[late, 0, 0][flying] == pytest.approx(8.0, abs=0.01)


wind_fields = st.one_of(
    st.builds(ConstantWind, st.floats(-25, 25), st.floats(-25, 25)),
    st.builds(LinearShear, st.just(0.0), st.floats(-10, 10), st.floats(-10, 10),
              st.floats(-0.004, 0.004), st.floats(-0.004, 0.004)),
    st.builds(SinusoidalWind, st.floats(-15, 15), st.floats(0, 10), st.floats(500, 8000),
              st.floats(0, 6.28), st.floats(0, 360)),
)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(wind=wind_fields, mass=st.floats(90.0, 135.0), alt=st.floats(1000.0, 7620.0),
       kias=st.floats(0.0, 250.0), heading=st.floats(0.0, 360.0),
       model=st.sampled_from([(1.0, True), (0.5, False)]))
def test_equal_area_to_mass_follows_same_trajectory(wind, mass: float, alt: float,
                                                    kias: float, heading: float,
                                                    model: tuple[float, bool]) -> None:
    # Seed: A/m = A*/m* with proportional geometry -> the same trajectory. The 1 m model is
    # flown with the Reynolds-dependent CD on (seed: its Re stays above 2e5, no CD change);
    # the 0.5 m one with constant CD (its high-altitude CD loss is the seed's known
    # exception, tested in test_scaling). Tolerance 0.5 % of the drift, plus 5 cm for
    # drifts near zero (the integrator's own error).
    diameter, reynolds = model
    model_canopy = scale_model(C9, diameter)
    model_mass = mass * model_canopy.reference_area_m2 / C9.reference_area_m2
    # Both systems flown side by side as a two-member ensemble (same steps for both).
    both = DescentBody(mass_kg=np.array([mass, model_mass]),
                       cd_vertical=np.array([C9.cd_vertical, model_canopy.cd_vertical]),
                       area_vertical_m2=np.array([C9.reference_area_m2,
                                                  model_canopy.reference_area_m2]),
                       cd_horizontal=np.array([C9.cd_horizontal, model_canopy.cd_horizontal]),
                       area_horizontal_m2=np.array([C9.horizontal_area_m2,
                                                    model_canopy.horizontal_area_m2]),
                       re_length_m=(np.array([C9.diameter_m, diameter]) if reynolds
                                    else None))
    release = Release(alt_msl_m=alt, heading_deg=heading, airspeed_kias=kias)
    tr = simulate(both, release, wind, record_every=None)
    drift = np.hypot(*tr.impact_pos_m[0, :2])
    miss = np.hypot(*(tr.impact_pos_m[0, :2] - tr.impact_pos_m[1, :2]))
    assert miss <= 0.005 * drift + 0.05


def test_ensemble_equals_one_by_one() -> None:
    # Members share the step (a stiff member makes all take its substeps), so an ensemble
    # member and the same member alone agree to the integrator's error (cm), not bitwise.
    masses = np.array([90.0, 112.0, 135.0])
    grounds = np.array([0.0, 250.0, -50.0])
    body = DescentBody.from_canopy(C9, masses)
    release = Release(alt_msl_m=3048.0, heading_deg=300.0, airspeed_kias=130.0)
    wind = SinusoidalWind(6.0, 4.0, 2500.0, from_deg=200.0)
    ens = simulate(body, release, wind, ground_msl_m=grounds, record_every=None)
    for i in range(3):
        one = simulate(DescentBody.from_canopy(C9, masses[i]), release, wind,
                       ground_msl_m=grounds[i], record_every=None)
        assert ens.impact_pos_m[i] == pytest.approx(one.impact_pos_m[0], abs=0.05)
        assert ens.impact_t_s[i] == pytest.approx(one.impact_t_s[0], abs=1e-3)
    assert np.all(ens.impact_pos_m[:, 2] == grounds)


def test_records_freeze_landed_members() -> None:
    body = DescentBody.from_canopy(C9, np.array([90.0, 135.0]))
    tr = simulate(body, Release(alt_msl_m=1000.0), ConstantWind(5.0, 0.0), record_every=5)
    assert tr.pos_m.shape == (tr.t_s.size, 2, 3) and tr.vel_ms.shape == tr.pos_m.shape
    assert tr.t_s[0] == 0.0 and tr.t_s[-1] >= tr.impact_t_s.max() - 1e-9
    heavy_down = tr.t_s > tr.impact_t_s[1]
    assert np.all(tr.pos_m[heavy_down, 1] == tr.impact_pos_m[1])
    assert np.all(tr.vel_ms[heavy_down, 1] == 0.0)
    assert tr.impact_t_s[1] < tr.impact_t_s[0]  # the heavier one falls faster
    none = simulate(body, Release(alt_msl_m=1000.0), ConstantWind(5.0, 0.0), record_every=None)
    assert none.pos_m.shape == (0, 2, 3)
    assert none.impact_pos_m == pytest.approx(tr.impact_pos_m)


def test_impact_is_step_size_independent() -> None:
    release = Release(alt_msl_m=1500.0, heading_deg=90.0, airspeed_kias=120.0)
    wind = ConstantWind(7.0, -2.0)
    fine = simulate(C9_112, release, wind, dt_s=0.01, record_every=None)
    coarse = simulate(C9_112, release, wind, dt_s=0.1, record_every=None)
    assert coarse.impact_t_s[0] == pytest.approx(fine.impact_t_s[0], abs=2e-3)
    assert coarse.impact_pos_m[0] == pytest.approx(fine.impact_pos_m[0], abs=0.05)


def test_fly_from_continues_the_same_flight() -> None:
    # The live predictor restarts from mid-flight states: it must reproduce the full run.
    release = Release(alt_msl_m=3000.0, heading_deg=10.0, airspeed_kias=140.0)
    wind = LinearShear(0.0, 2.0, 1.0, 0.002, -0.001)
    full = simulate(C9_112, release, wind, record_every=100)
    k = 3
    rest = fly_from(full.pos_m[k], full.vel_ms[k], full.t_s[k], C9_112, wind, record_every=None)
    assert rest.impact_pos_m[0] == pytest.approx(full.impact_pos_m[0], abs=1e-6)
    assert rest.impact_t_s[0] == pytest.approx(full.impact_t_s[0], abs=1e-6)


def test_step_and_acceleration_contract() -> None:
    pos = np.array([[0.0, 0.0, 2000.0], [10.0, 5.0, 1500.0]])
    vel = np.array([[60.0, 0.0, 0.0], [5.0, 0.0, -7.0]])
    wind = ConstantWind(5.0, 0.0)
    acc = acceleration(pos, vel, 0.0, C9_112, wind)
    assert acc.shape == (2, 3)
    # Seed eq. 1 by hand for member 0: V = 55 m/s relative, only horizontal airspeed.
    rho = float(standard_table().density_kgm3(2000.0))
    kx = 0.5 * 0.3 * C9.horizontal_area_m2 / 112.0
    assert acc[0] == pytest.approx([-rho * 55.0 * kx * 55.0, 0.0, -G0_MS2])
    p1, v1 = step(pos, vel, 0.0, 0.1, C9_112, wind)
    assert p1.shape == v1.shape == (2, 3)
    # Consistent with the acceleration: a short step's velocity change is a dt (to O(dt^2)).
    p2, v2 = step(pos, vel, 0.0, 1e-4, C9_112, wind)
    assert (v2 - vel) / 1e-4 == pytest.approx(acc, rel=1e-3)
    assert (p2 - pos) / 1e-4 == pytest.approx(vel, rel=1e-3, abs=1e-3)
    assert pos.tolist() == [[0.0, 0.0, 2000.0], [10.0, 5.0, 1500.0]]  # inputs untouched
    with pytest.raises(PhysicsError):
        step(pos, vel, 0.0, 0.0, C9_112, wind)
    with pytest.raises(PhysicsError):
        step(pos[:, :2], vel, 0.0, 0.1, C9_112, wind)


def test_release_initial_state() -> None:
    wind = ConstantWind(3.0, -4.0)
    rel = Release(alt_msl_m=3048.0, heading_deg=90.0, airspeed_kias=150.0, east_m=100.0,
                  north_m=-20.0)
    pos, vel = rel.initial_state(wind, 2)
    tas = rel.true_airspeed_ms()
    assert tas == pytest.approx(174.0 * KT_MS, rel=2e-3)  # test_airspeed's formula
    assert pos == pytest.approx(np.array([[100.0, -20.0, 3048.0]] * 2))
    assert vel[0] == pytest.approx([tas + 3.0, -4.0, 0.0])
    still = Release(alt_msl_m=500.0).initial_state(wind)[1]
    assert still[0] == pytest.approx([3.0, -4.0, 0.0])
    assert Release.from_agl(300.0, 1200.0).alt_msl_m == 1500.0
    with pytest.raises(PhysicsError, match="not both"):
        Release(alt_msl_m=1.0, airspeed_kias=1.0, tas_ms=1.0)
    with pytest.raises(PhysicsError):
        Release(alt_msl_m=1000.0, tas_ms=-1.0)


def test_time_varying_wind_uses_release_time() -> None:
    wind = TimeVaryingWind(ConstantWind(0.0, 0.0), ConstantWind(10.0, 0.0), t0_s=0.0,
                           t1_s=1.0)
    early = simulate(C9_112, Release(alt_msl_m=500.0, t_s=-1000.0), wind, record_every=None)
    late = simulate(C9_112, Release(alt_msl_m=500.0, t_s=1.0), wind, record_every=None)
    assert late.impact_pos_m[0, 0] == pytest.approx(10.0 * late.impact_t_s[0] - 10.0,
                                                    rel=1e-3)
    assert early.impact_pos_m[0, 0] == 0.0
    assert late.impact_t_s[0] > 1.0


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"alt": 100.0, "ground": 100.0}, "release below ground"),
    ({"alt": 50.0, "ground": 300.0}, "release below ground"),
    ({"alt": 50000.0, "ground": 0.0}, "outside the atmosphere"),
    ({"alt": 1000.0, "ground": -5000.0}, "outside the atmosphere"),
])
def test_bad_releases(kwargs: dict, message: str) -> None:
    with pytest.raises(PhysicsError, match=message):
        simulate(C9_112, Release(alt_msl_m=kwargs["alt"]), ConstantWind(),
                 ground_msl_m=kwargs["ground"])


@pytest.mark.parametrize("kwargs", [
    {"mass_kg": -1.0}, {"mass_kg": 0.0}, {"cd_vertical": 0.0}, {"area_vertical_m2": -2.0},
    {"area_horizontal_m2": float("inf")}, {"mass_kg": np.array([1.0, 2.0]),
                                          "cd_vertical": np.array([1.0, 1.0, 1.0])},
    {"mass_kg": np.array([[1.0]])},
])
def test_bad_bodies(kwargs: dict) -> None:
    base = {"mass_kg": 1.0, "cd_vertical": 0.8, "area_vertical_m2": 0.78,
            "cd_horizontal": 0.3, "area_horizontal_m2": 0.38}
    with pytest.raises(PhysicsError):
        DescentBody(**{**base, **kwargs})


def test_bad_run_options() -> None:
    rel = Release(alt_msl_m=1000.0)
    for kwargs in ({"dt_s": 0.0}, {"dt_s": -0.1}, {"t_max_s": 0.0}, {"record_every": 0},
                   {"record_every": 1.5}):
        with pytest.raises(PhysicsError):
            simulate(C9_112, rel, ConstantWind(), **kwargs)


def test_not_landed_by_t_max() -> None:
    tr = simulate(C9_112, Release(alt_msl_m=3000.0), ConstantWind(), t_max_s=30.0,
                  record_every=None)
    assert not tr.landed[0] and np.isnan(tr.impact_t_s[0])
    assert np.all(np.isnan(tr.impact_pos_m[0]))


def test_stiff_fast_release_is_stable() -> None:
    # 300 KIAS at 30,000 ft: drag rate x dt ~ 3 at release -> automatic substeps.
    body = DescentBody.from_canopy(G12, 550.0)
    tr = simulate(body, Release(alt_msl_m=30000 * FT_M, heading_deg=0.0, airspeed_kias=300.0),
                  ConstantWind(), record_every=1)
    assert tr.landed[0] and np.all(np.isfinite(tr.pos_m))
    # The aircraft's momentum is bled off within a few hundred feet of fall (seed).
    fall = tr.pos_m[0, 0, 2] - tr.pos_m[:, 0, 2]
    slow = np.hypot(tr.vel_ms[:, 0, 0], tr.vel_ms[:, 0, 1]) < 1.0
    assert fall[np.argmax(slow)] < 500 * FT_M
    flying = tr.t_s < tr.impact_t_s[0]
    assert np.max(np.abs(np.diff(tr.vel_ms[flying, 0, 2]))) < 5.0  # no oscillation



@pytest.mark.parametrize(("alt_ft", "kias"), [(11000, 130.0), (10000, 0.0)])
def test_a_coarser_stiff_limit_moves_the_impact_by_centimetres(alt_ft: float,
                                                               kias: float) -> None:
    # the impact predictions fly at dt 1 s with stiff_limit 1.0 (ground.predict
    # PredictConfig): half the substeps of the default 0.5. Measured against the scipy
    # DOP853 reference above: from an aircraft at 130 kt 4 cm (0.5) and 17 cm (1.0), the two
    # 13 cm apart; from rest both 0.94 m off (that is the 1 s step, not the split), 2 cm apart
    wind = SinusoidalWind(8.0, 4.0, 2500.0, from_deg=240.0)
    rel = Release(alt_msl_m=alt_ft * FT_M, heading_deg=90.0, airspeed_kias=kias)
    t_ref, y_ref = reference_impact(C9_112, rel, wind)
    (p0,), (v0,) = rel.initial_state(wind, 1)
    impacts = {}
    for lim in (0.5, 1.0):
        tr = fly_from(p0, v0, rel.t_s, C9_112, wind, dt_s=1.0, record_every=None,
                      stiff_limit=lim)
        impacts[lim] = tr.impact_pos_m[0, :2]
        assert math.hypot(*(impacts[lim] - y_ref[:2])) < (0.3 if kias else 1.2)
        assert abs(tr.impact_t_s[0] - t_ref) < 0.1
    assert math.hypot(*(impacts[1.0] - impacts[0.5])) < 0.15
    for bad in (0.0, 2.0, math.nan):
        with pytest.raises(PhysicsError, match="stiff_limit"):
            fly_from(p0, v0, rel.t_s, C9_112, wind, stiff_limit=bad)

def test_real_sounding_good_wind_sensor(oun_wind: TabulatedWind) -> None:
    # A real radiosonde wind profile (OUN 2023-05-22 12Z): after release at zero airspeed a
    # C-9 drifts with the wind (seed conclusion: good wind sensors): its drift equals the
    # wind integrated along its own descent to within the lag (tau ~ 5 s x wind change).
    wind = oun_wind
    tr = simulate(C9_112, Release(alt_msl_m=8000.0), wind, ground_msl_m=345.0, record_every=1)
    z = tr.pos_m[:-1, 0, 2]
    dt = np.diff(tr.t_s)
    w = wind(z)
    integral = (w * dt[:, None]).sum(axis=0)
    drift = tr.impact_pos_m[0, :2]
    assert np.hypot(*drift) > 3000.0  # measured 3.3 km
    assert np.hypot(*(drift - integral)) < 60.0  # measured 34 m
    assert isinstance(wind, TabulatedWind)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mass=st.floats(60.0, 180.0), alt=st.floats(300.0, 2500.0),
       heading=st.floats(0.0, 360.0), kias=st.floats(0.0, 160.0),
       amp=st.floats(0.0, 15.0), reynolds=st.booleans(), dt=st.sampled_from([0.1, 0.5]))
def test_one_member_steps_on_floats_as_members_step_on_arrays(mass, alt, heading, kias, amp,
                                                              reynolds, dt) -> None:
    # _Kernel.advance_one (K = 1, floats) is advance's arithmetic in its order: the member
    # flown alone lands where it lands as one of two identical members (the array path),
    # to the rounding of the 3-term dot product (numpy's einsum may sum it in another order)
    body1 = DescentBody.from_canopy(C9, mass, reynolds_drag=reynolds)
    body2 = DescentBody.from_canopy(C9, np.array([mass, mass]), reynolds_drag=reynolds)
    release = Release(alt_msl_m=alt, heading_deg=heading, airspeed_kias=kias)
    wind = SinusoidalWind(amp, 0.5 * amp, 1500.0, from_deg=heading + 40.0)
    one = simulate(body1, release, wind, ground_msl_m=50.0, dt_s=dt, record_every=None)
    two = simulate(body2, release, wind, ground_msl_m=50.0, dt_s=dt, record_every=None)
    assert one.impact_pos_m[0] == pytest.approx(two.impact_pos_m[0], abs=1e-6)
    assert one.impact_t_s[0] == pytest.approx(two.impact_t_s[0], abs=1e-9)
    assert np.array_equal(two.impact_pos_m[0], two.impact_pos_m[1])
