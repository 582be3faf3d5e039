"""The wind filter and smoother against synthetic truth (physics.trajectory + a GPS model).

Truth: the default sonde (``ground.sonde.DEFAULT_SONDE``) released at 130 KIAS from 10,000 ft
or 25,000 ft MSL (ground at sea level) through a strong linear shear (0.015 1/s) or a
sinusoidal wind (8 m/s amplitude, 1500 m wavelength), flown by ``physics.trajectory.simulate``
(dt 0.1 s). The receiver: Gauss-Markov position error 2 m horizontal / 4 m vertical with a
100 s correlation time, Doppler velocity noise 0.1 m/s, NMEA quantisation, no vertical velocity
(``ground.wind.evaluate.synthetic_epochs``). Score (benchmarks/bench_dropsonde.py): RMS vector error of the 50 m
profile from 200 m below release to 100 m above ground vs the true wind averaged over the
same bins, with the GPS-velocity-as-wind baseline computed in the same run.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground.errors import GroundError
from ground.sonde import DEFAULT_SONDE
from ground.wind import FilterConfig, WindFilter, bin_profile, estimate_winds, smooth
from ground.wind.evaluate import (
    profile_dict,
    raw_velocity_estimates,
    rms_vector_error,
    synthetic_epochs,
    truth_profile,
)
from physics.trajectory import DescentBody, Release, simulate
from physics.units import FT_M
from physics.wind import LinearShear, SinusoidalWind

REF = (35.0, -117.0, 0.0)
T0 = 1.7e9
WINDS = {
    "shear": LinearShear(0.0, 2.0, -1.0, 0.012, -0.009),
    "sine": SinusoidalWind(10.0, 8.0, 1500.0, 0.3, 250.0),
}


def _body(sonde=DEFAULT_SONDE, **over):
    kw = dict(mass_kg=sonde.mass_kg, cd_vertical=sonde.cd_vertical,
              area_vertical_m2=sonde.reference_area_m2, cd_horizontal=sonde.cd_horizontal,
              area_horizontal_m2=sonde.horizontal_area_m2)
    kw.update(over)
    return DescentBody(**kw)


@functools.cache
def _flight(alt_ft: int, wind: str, mass_kg: float = DEFAULT_SONDE.mass_kg):
    rel = Release(alt_msl_m=alt_ft * FT_M, heading_deg=30.0, airspeed_kias=130.0)
    tr = simulate(_body(mass_kg=mass_kg), rel, WINDS[wind], ground_msl_m=0.0, dt_s=0.1)
    return rel, tr.t_s, tr.pos_m[:, 0, :], tr.vel_ms[:, 0, :]


def _epochs(alt_ft, wind, hz, seed, **kw):
    rel, t, pos, vel = _flight(alt_ft, wind, **kw)
    step = int(round(10 / hz))
    return rel, synthetic_epochs(t[::step], pos[::step], vel[::step], REF,
                                 np.random.default_rng(seed), t0_utc_s=T0)


def _score(ests, wind, rel, bin_m=50.0):
    lo, hi = 100.0, rel.alt_msl_m - 200.0
    ours = profile_dict(bin_profile(ests, bin_m, lo, hi), bin_m)
    return rms_vector_error(ours, truth_profile(WINDS[wind], ours.keys(), bin_m, lo, hi))[0]


# measured (smoothed / live / GPS velocity as wind), seeds 1 and 2, these very flights:
#   10k shear 1 Hz  0.068-0.090 / 0.099-0.112 / 0.45-0.48
#   10k sine  5 Hz  0.088-0.149 / 0.121-0.141 / 0.58-0.72
#   25k shear 5 Hz  0.063       / 0.079-0.082 / 0.57-0.62
#   25k sine  1 Hz  0.110-0.121 / 0.163-0.174 / 0.85-0.87
# (the post-flight drag of these flights, measured from the release transient, comes out
# 2-4 % low even without GPS noise and in a constant wind: 10k sine 5 Hz seed 2 is the worst)
@pytest.mark.parametrize("alt_ft, wind, hz", [(10000, "shear", 1), (10000, "sine", 5),
                                              (25000, "shear", 5), (25000, "sine", 1)])
@pytest.mark.parametrize("seed", [1, 2])
def test_profile_accuracy_vs_truth(alt_ft, wind, hz, seed):
    rel, ep = _epochs(alt_ft, wind, hz, seed)
    live, smoothed = estimate_winds(ep, DEFAULT_SONDE)
    baseline = _score(raw_velocity_estimates(ep), wind, rel)
    ours = _score(smoothed, wind, rel)
    assert ours <= 0.15   # bench_dropsonde.py's target; measured <= 0.149 (table above)
    assert _score(live, wind, rel) <= 0.25   # live, no look-ahead; measured <= 0.174
    assert baseline >= 0.4       # the lag bias we remove: 0.45-0.87 measured
    assert ours < baseline / 3   # at least two thirds of it removed; measured 3.9-9.8x


def test_outliers_are_rejected_and_counted():
    rel, ep = _epochs(10000, "sine", 1, 3)
    bad = list(ep)
    n_pos = n_vel = n_alt = 0
    for i in range(60, len(bad) - 20, 23):   # multipath jumps, velocity glitches, bad altitude
        e = bad[i]
        kind = (i // 23) % 3
        if kind == 0:
            bad[i] = dataclasses.replace(e, lat_deg=e.lat_deg + 80.0 / 111e3)  # 80 m north
            n_pos += 1
        elif kind == 1:
            bad[i] = dataclasses.replace(e, speed_ms=e.speed_ms + 6.0)
            n_vel += 1
        else:
            bad[i] = dataclasses.replace(e, alt_msl_m=e.alt_msl_m - 150.0)
            n_alt += 1
    from ground.wind.batch import run_filter
    flt, live = run_filter(bad, DEFAULT_SONDE)
    c = flt.counters
    assert c["rejected_pos"] >= n_pos and c["rejected_vel"] >= n_vel
    assert c["rejected_alt"] >= n_alt
    assert c["resets"] == 0
    # false alarms on the clean epochs stay rare (< 1 %)
    assert c["rejected_pos"] + c["rejected_vel"] + c["rejected_alt"] \
        <= n_pos + n_vel + n_alt + 0.01 * len(bad)
    assert _score(smooth(flt.history()), "sine", rel) <= 0.15   # measured 0.10
    # the same glitches fed as truth would ruin the baseline
    assert _score(raw_velocity_estimates(bad), "sine", rel) > 0.6


def test_gap_is_predicted_through_with_growing_sigma():
    rel, ep = _epochs(10000, "shear", 1, 4)
    t = np.array([e.time_utc_s for e in ep]) - T0
    keep = [e for e, ti in zip(ep, t, strict=True) if not 200.0 <= ti < 230.0]
    # one altitude-only epoch at the end of the gap: it says nothing about the wind, so its
    # estimate shows the predicted uncertainty
    i = int(np.searchsorted(t, 229.0))
    probe = dataclasses.replace(ep[i], lat_deg=None, lon_deg=None, speed_ms=None,
                                course_deg=None)
    keep.insert(next(j for j, e in enumerate(keep) if e.time_utc_s > probe.time_utc_s), probe)
    from ground.wind.batch import run_filter
    flt, live = run_filter(keep, DEFAULT_SONDE)
    assert flt.counters["gaps"] == 1 and flt.counters.get("restarts", 0) == 0
    before = next(e for e in reversed(live) if e.t_s - T0 < 200.0)
    in_gap = next(e for e in live if e.t_s == probe.time_utc_s)
    after = next(e for e in live if e.t_s - T0 >= 230.0)
    assert in_gap.sigma_e_ms > 3.0 * before.sigma_e_ms   # measured 0.24 -> 3.98 m/s
    assert after.sigma_e_ms < 0.5 * in_gap.sigma_e_ms
    assert _score(smooth(flt.history()), "shear", rel) <= 0.15   # measured 0.08


def test_bad_time_and_missing_inputs():
    f = WindFilter(DEFAULT_SONDE)
    assert f.update(0.0, 0.0, 0.0, None, 1.0, 1.0) is None         # no altitude yet
    assert f.counters["waiting_for_altitude"] == 1
    e0 = f.update(1.0, 0.0, 0.0, 3000.0, 60.0, 0.0)
    assert e0 is not None and e0.t_s == 1.0
    assert f.update(1.0, 0.0, 0.0, 3000.0, 60.0, 0.0) is None      # duplicate
    assert f.update(0.5, 0.0, 0.0, 3000.0, 60.0, 0.0) is None      # time going backwards
    assert f.update(float("nan"), 0.0, 0.0, 3000.0, 60.0, 0.0) is None
    assert f.update(2.0) is None                                   # nothing given
    assert (f.counters["duplicates"], f.counters["time_backwards"], f.counters["bad_time"],
            f.counters["no_data"]) == (1, 1, 1, 1)
    # velocity only, position only: still an estimate at each fix time
    assert f.update(2.5, vel_e_ms=40.0, vel_n_ms=0.0).t_s == 2.5
    assert f.update(3.0, 50.0, 0.0, 2998.0).t_s == 3.0
    assert f.update(3.5, float("nan"), 1.0, 2997.0, None, 2.0) is not None  # half a pair
    assert len(f.history().records) == 4


def test_coasting_without_altitude_stops_estimates():
    f = WindFilter(DEFAULT_SONDE, FilterConfig(max_coast_s=10.0))
    f.update(0.0, 0.0, 0.0, 3000.0, 5.0, 0.0)
    out = [f.update(t, vel_e_ms=5.0, vel_n_ms=0.0) for t in np.arange(1.0, 20.0, 1.0)]
    assert all(e is not None for e in out[:10]) and all(e is None for e in out[10:])
    assert f.counters["coasting"] == 9
    assert f.update(20.0, 0.0, 0.0, 2870.0, 5.0, 0.0) is not None   # a fix: estimates again


def test_restart_after_a_long_gap_keeps_the_wind():
    rel, ep = _epochs(10000, "shear", 1, 5)
    t = np.array([e.time_utc_s for e in ep]) - T0
    keep = [e for e, ti in zip(ep, t, strict=True) if not 150.0 <= ti < 300.0]
    from ground.wind.batch import run_filter
    flt, live = run_filter(keep, DEFAULT_SONDE)
    assert flt.counters["restarts"] == 1
    first_after = next(e for e in live if e.t_s - T0 >= 300.0)
    assert first_after.sigma_e_ms < 5.0   # kept its wind (prior 20 m/s otherwise)
    sm = smooth(flt.history())
    assert [e.t_s for e in sm] == [e.t_s for e in live]


def test_smoother_shares_the_live_decisions_and_ends_on_the_filter():
    rel, ep = _epochs(10000, "sine", 1, 6)
    from ground.wind.batch import run_filter
    flt, live = run_filter(ep, DEFAULT_SONDE)
    sm = smooth(flt.history())
    assert [e.t_s for e in sm] == [e.t_s for e in live]
    # RTS: the last smoothed state is the last filtered state
    assert sm[-1].wind_e_ms == pytest.approx(live[-1].wind_e_ms, abs=1e-9)
    assert sm[-1].sigma_e_ms == pytest.approx(live[-1].sigma_e_ms, abs=1e-9)
    # smoothing never increases the uncertainty
    assert all(s.sigma_e_ms <= lv.sigma_e_ms + 1e-9 for s, lv in zip(sm, live, strict=True))


def test_sigma_is_not_overconfident():
    # normalised error of each estimate vs the true wind at the true altitude at that time,
    # below the release transient. Measured RMS(err/sigma): live 0.5-0.6, smoothed 0.33 (the
    # process noise is sized for a real, turbulent atmosphere: on the real dropsondes the
    # smoothed sigma ~0.15 m/s matches the differences to ASPEN, see test_wind_dropsonde)
    # A calibrated sigma gives RMS 1 (a normalised Gaussian error). This flight measures live
    # 0.55, smoothed 0.41; the bound 0.9 leaves 60 % above that, while a live sigma half its
    # size (RMS 1.1) fails - the former bound 1.2 let it through.
    rel, ep = _epochs(10000, "sine", 1, 7)
    rel, t, pos, _ = _flight(10000, "sine")
    live, sm = estimate_winds(ep, DEFAULT_SONDE)
    for ests in (live, sm):
        te = np.array([e.t_s for e in ests]) - T0
        z = np.interp(te, t, pos[:, 2])
        m = z < rel.alt_msl_m - 200.0
        w = WINDS["sine"](z)
        err = np.array([[e.wind_e_ms, e.wind_n_ms] for e in ests]) - w
        sig = np.array([[e.sigma_e_ms, e.sigma_n_ms] for e in ests])
        nrms = math.sqrt(float(np.mean((err[m] / sig[m]) ** 2)))
        assert 0.15 < nrms < 0.9


def test_drag_scale_calibrates_a_mass_error():
    # the sonde is 1.5 kg, the file says 1.76 kg: the observed descent rate calibrates the
    # drag scale c = g / (az vz^2) to 1.76 / 1.5 = 1.173 (both drag rates scale with 1/m)
    rel, t, pos, vel = _flight(25000, "shear", mass_kg=1.5)
    ep = synthetic_epochs(t[::10], pos[::10], vel[::10], REF, np.random.default_rng(8),
                          t0_utc_s=T0)
    live, sm = estimate_winds(ep, DEFAULT_SONDE)
    assert sm[len(sm) // 2].drag_scale == pytest.approx(1.76 / 1.5, rel=0.02)
    fixed = estimate_winds(ep, DEFAULT_SONDE, config=FilterConfig(adapt_drag=False))
    assert _score(sm, "shear", rel) <= 0.12   # measured 0.077
    # the live filter is what the calibration serves (post-flight, the release transient
    # measures the horizontal drag either way: 0.077 with or without it)
    ours, without = _score(live, "shear", rel), _score(fixed[0], "shear", rel)
    assert ours < without   # measured 0.104 vs 0.139


def test_release_transient_converges():
    # right after release the sonde still flies at the aircraft's 67 m/s (130 KIAS):
    # within 60 m of descent the live wind is within 1 m/s of the truth
    rel, ep = _epochs(10000, "shear", 5, 9)
    live, _ = estimate_winds(ep, DEFAULT_SONDE)
    assert live[0].airspeed_ms > 60.0
    later = [e for e in live if e.alt_msl_m < rel.alt_msl_m - 60.0][:50]
    w = WINDS["shear"](np.array([e.alt_msl_m for e in later]))
    err = np.hypot([e.wind_e_ms for e in later] - w[:, 0], [e.wind_n_ms for e in later] - w[:, 1])
    assert err.max() < 1.0   # measured 0.46


def test_bad_config_is_refused():
    with pytest.raises(GroundError, match="shear_psd"):
        FilterConfig(shear_psd=-1.0)
    with pytest.raises(GroundError, match="sigma_vel_ms"):
        FilterConfig(sigma_vel_ms=0.0)
    with pytest.raises(GroundError, match="keep_history"):
        WindFilter(keep_history=False).history()


_WILD = st.one_of(st.none(), st.sampled_from([float("nan"), float("inf"), -float("inf"), 0.0,
                                              1e300, -1e300, 1e6]),
                  st.floats(-200.0, 200.0))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([0.0, -1.0, 0.2, 1.0, 5.0, 200.0]), _WILD, _WILD,
                          st.one_of(_WILD, st.floats(0.0, 12000.0)), _WILD, _WILD, _WILD,
                          _WILD, _WILD), max_size=40))
def test_garbage_in_never_raises_nor_poisons(steps):
    # any input (None, NaN, inf, absurd values, time jumps either way): no exception, every
    # estimate finite, and the smoother copes with whatever history results
    f = WindFilter(DEFAULT_SONDE)
    t = 0.0
    for dt, *args in steps:
        t += dt
        est = f.update(t, *args)
        if est is not None:
            assert all(math.isfinite(x) for x in (est.wind_e_ms, est.wind_n_ms,
                                                  est.sigma_e_ms, est.alt_msl_m))
    for est in smooth(f.history()):
        assert math.isfinite(est.wind_e_ms) and math.isfinite(est.sigma_e_ms)


def test_the_drag_rate_is_seed_eq1_in_the_standard_atmosphere():
    # The horizontal drag rate the filter inverts (module docstring, seed eq. 1):
    # k = c x 0.5 rho CDx Ax V / m, rho of the ICAO standard atmosphere (ambiance) at the
    # estimate's altitude, V its 3-D airspeed. The truth is flown with the file's sonde, so
    # the drag scale c calibrates to 1; near the ground, in steady descent, V is the
    # terminal rate and 1/k is the response time 3.72 s that test_sonde_params derives by
    # hand at 1.225 kg/m^3 (k = 0.269 1/s, the module docstring's "about 0.27 1/s"); the
    # live airspeed follows the noisy descent rate (+-15 % at 1 Hz), hence the median.
    from physics.atmosphere import atmosphere

    rel, ep = _epochs(10000, "shear", 1, 4)
    live, _ = estimate_winds(ep, DEFAULT_SONDE)
    steady = [e for e in live if e.alt_msl_m < rel.alt_msl_m - 1000.0]
    assert len(steady) > 100
    s = DEFAULT_SONDE
    for e in steady[::20]:
        rho = float(atmosphere(e.alt_msl_m).density_kgm3)
        want = e.drag_scale * 0.5 * rho * s.cd_horizontal * s.horizontal_area_m2 \
            * e.airspeed_ms / s.mass_kg
        assert e.drag_rate_hz == pytest.approx(want, rel=2e-3), e.alt_msl_m
    assert np.median([e.drag_scale for e in steady]) == pytest.approx(1.0, abs=0.03)
    low = [1.0 / e.drag_rate_hz for e in steady if e.alt_msl_m < 150.0]
    assert len(low) > 10 and np.median(low) == pytest.approx(3.72, rel=0.04)


def _through_a_gap(cfg: FilterConfig, t: np.ndarray, pos: np.ndarray, vel: np.ndarray,
                   gap_s: float) -> tuple[WindFilter, list, list, float]:
    """A filter fed the first 200 s of a flight at 1 Hz (truth + GPS-like noise), then one
    altitude ``gap_s`` later: (the filter, its horizontal covariance before and after the
    gap, the time after it)."""
    f = WindFilter(DEFAULT_SONDE, cfg)
    rng = np.random.default_rng(5)
    for i in range(0, 2000, 10):
        f.update(float(t[i]), pos[i, 0] + rng.normal(0, 0.5), pos[i, 1] + rng.normal(0, 0.5),
                 pos[i, 2] + rng.normal(0, 0.5), vel[i, 0] + rng.normal(0, 0.1),
                 vel[i, 1] + rng.normal(0, 0.1))
    _, _, p0, _, _ = f.moments()
    t1 = float(t[1990]) + gap_s
    f.update(t1, alt_msl_m=float(np.interp(t1, t, pos[:, 2])))   # altitude only
    _, _, p1, _, _ = f.moments()
    return f, p0, p1, t1


def test_the_wind_process_noise_is_the_shear_spectrum_seen_in_descent():
    # Module docstring: the wind is an integrated random walk, [w, a = dw/dt] with d2w/dt2
    # white of density q = shear_psd |vz|^3 (a shear spectrum in altitude seen by a sonde
    # falling at vz), plus white wind change wind_psd. With no horizontal measurement for T
    # seconds that block's covariance grows as the white-noise-acceleration model's (e.g.
    # Bar-Shalom, Li & Kirubarajan 2001, sec. 6.2.2): P_ww + 2 P_wa T + P_aa T^2 + q T^3/3
    # + wind_psd T, P_wa + P_aa T + q T^2/2, P_aa + q T. (The [w, a] rows of the transition
    # do not involve the sonde's position or velocity, so this holds whatever the drag.)
    rel, t, pos, vel = _flight(10000, "shear")
    cfg = FilterConfig()
    gap = 10.0
    f, p0, p1, t1 = _through_a_gap(cfg, t, pos, vel, gap)
    assert f.counters["gaps"] == 1
    # the filter predicts through the gap at the steady descent rate: the truth's, 7.2 m/s
    # (its estimate before the gap, 6.9 m/s, still lags the data); q = 1.1e-3 m^2/s^5
    inside = (t >= t[1990]) & (t <= t1)
    q = cfg.shear_psd * float(np.mean(np.abs(vel[inside, 2]) ** 3))
    ww, wa, aa = p0[2][2], p0[2][3], p0[3][3]
    assert p1[3][3] == pytest.approx(aa + q * gap, rel=0.02)
    assert p1[2][3] == pytest.approx(wa + aa * gap + q * gap**2 / 2, rel=0.02)
    assert p1[2][2] == pytest.approx(ww + 2 * wa * gap + aa * gap**2 + q * gap**3 / 3
                                     + cfg.wind_psd * gap, rel=0.02)


@pytest.mark.parametrize("wind_psd", [1e-4, 3e-3])
def test_white_wind_change_adds_wind_psd_each_second(wind_psd: float):
    # The same covariance block with the shear spectrum off (shear_psd = 0: q = 0): over a
    # gap of T s without horizontal measurements the wind's variance grows by exactly
    # 2 P_wa T + P_aa T^2 + wind_psd T (Bar-Shalom, Li & Kirubarajan 2001, sec. 6.2.2, the
    # white-noise-acceleration model plus a white wind change), and the rest of the block by
    # P_aa T and nothing. In descent the wind_psd term is 1e-3 of the variance the shear
    # adds (the test above, which a wrong wind_psd passes): here alone, to 1e-6 (a 0.1 %
    # change of the term fails it).
    rel, t, pos, vel = _flight(10000, "shear")
    cfg = dataclasses.replace(FilterConfig(), shear_psd=0.0, wind_psd=wind_psd)
    gap = 10.0
    _, p0, p1, _ = _through_a_gap(cfg, t, pos, vel, gap)
    ww, wa, aa = p0[2][2], p0[2][3], p0[3][3]
    assert p1[3][3] == pytest.approx(aa, rel=1e-12)
    assert p1[2][3] == pytest.approx(wa + aa * gap, rel=1e-9)
    assert p1[2][2] - (ww + 2 * wa * gap + aa * gap**2) == pytest.approx(wind_psd * gap,
                                                                         rel=1e-6)
