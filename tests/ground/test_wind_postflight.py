"""The post-flight estimator (ground.wind.postflight) against the truth of simulated descents.

Truth: ``physics.trajectory.simulate`` (seed eq. 1, the default sonde (docs/design.md) released at
130 KIAS from 1000 m into a shear), sampled as a GPS receiver reports it and as NMEA quantises it
(``ground.wind.evaluate.synthetic_epochs``). What is checked is what the estimator claims:
the drag it measures (the truth's CDx), the GPS noise it learns (the noise put in), and the
sigma it gives (how often the truth lies within 2 sigma; Rayleigh: 86 % for a calibrated 2-D
error, and never beyond 5 sigma).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ground.sonde import DEFAULT_SONDE
from ground.wind import bin_profile
from ground.wind.batch import run_filter
from ground.wind.evaluate import GpsErrorModel, synthetic_epochs, truth_profile
from ground.wind.postflight import post_flight
from ground.wind.realdrops import score_rows
from physics.trajectory import DescentBody, Release, simulate
from physics.wind import LinearShear, TabulatedWind

REF = (35.0, -117.0, 0.0)
WIND = LinearShear(0.0, 2.0, -1.0, 0.012, -0.009)
REL_M = 1000.0


def _flight(cd_horizontal: float = 0.30, rate_hz: int = 1, seed: int = 1,
            errors: GpsErrorModel | None = None) -> list:
    s = DEFAULT_SONDE
    body = DescentBody(s.mass_kg, s.cd_vertical, s.reference_area_m2, cd_horizontal,
                       s.horizontal_area_m2)
    tr = simulate(body, Release(alt_msl_m=REL_M, heading_deg=30.0, airspeed_kias=130.0), WIND,
                  ground_msl_m=0.0, dt_s=0.1)
    step = 10 // rate_hz
    return synthetic_epochs(tr.t_s[::step], tr.pos_m[::step, 0], tr.vel_ms[::step, 0], REF,
                            np.random.default_rng(seed), errors or GpsErrorModel())


def _score(estimates) -> tuple[int, float, float, float]:  # noqa: ANN001
    rows = [r for r in bin_profile(estimates, 50.0) if 100.0 <= r.alt_msl_m <= REL_M - 200.0]
    truth = truth_profile(WIND, [math.floor(r.alt_msl_m / 50.0) for r in rows], 50.0, -1e9, 1e9)
    n, rms, within, zmax, _ = score_rows(rows, truth, 0.0, 50.0)
    return n, rms, within, zmax


def _post(epochs, sonde=DEFAULT_SONDE):  # noqa: ANN001, ANN202
    flt, _ = run_filter(epochs, sonde)
    return post_flight(flt.history()), flt


_CACHE: dict = {}


def _case(key: tuple) -> tuple:
    """(epochs, post-flight result, filter) of a named flight, computed once per session."""
    if key not in _CACHE:
        kind, value = key
        if kind == "cd":
            ep = _flight(value)
        elif kind == "late":
            ep = _flight(value)[60:]      # the station joined a minute after the release
        elif kind == "noise":
            ep = _flight(errors=GpsErrorModel(velocity_ms=value), rate_hz=2)
        else:
            ep = _flight(seed=value)
        pf, flt = _post(ep)
        _CACHE[key] = (ep, pf, flt)
    return _CACHE[key]


@pytest.mark.parametrize("true_cd", [0.1, 0.5])
def test_the_release_transient_measures_the_horizontal_drag(true_cd):
    # the sonde file says 0.30 (DEFAULT_SONDE); the flight's canopy is 0.1 or 0.5
    _, pf, _ = _case(("cd", true_cd))
    d = pf.drag
    assert d.observed and d.initial_airspeed_ms > 8.0
    assert abs(d.cd_horizontal - true_cd) <= 0.08          # measured: within 0.01
    assert abs(d.cd_horizontal - true_cd) <= 3.0 * d.cd_horizontal_sigma
    n, rms, within, zmax = _score(pf.estimates)
    assert n >= 10 and rms <= 0.15                         # measured 0.03-0.05
    assert pf.history.sonde.cd_horizontal == pytest.approx(DEFAULT_SONDE.cd_horizontal * d.ratio)
    # the GPS of these flights (GpsErrorModel: 0.1 m/s per component) as learnt
    assert pf.noise.sigma["velocity"] == pytest.approx(0.1, rel=0.25)



@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_drag_is_measured_through_a_shear_layer_below_the_release(seed):
    # the wind turns 120 m below the release (0.05 1/s of shear above it, a real sounding's
    # strength): within the fitted window the sonde falls from 0 to 6 m/s, so the wind it
    # crosses is linear in height, not in time, and bends at the layer's edge.
    # Truth: physics.trajectory.simulate with the file's CDx 0.30; 27 such flights
    # (3 layer depths, 3 turns, 3 seeds) measured 0.27-0.31
    s = DEFAULT_SONDE
    wind = TabulatedWind([0.0, 880.0, REL_M], [2.0, 0.0, -4.0], [-1.0, 2.0, 8.0])
    body = DescentBody(s.mass_kg, s.cd_vertical, s.reference_area_m2, s.cd_horizontal,
                       s.horizontal_area_m2)
    tr = simulate(body, Release(alt_msl_m=REL_M, heading_deg=30.0, airspeed_kias=130.0), wind,
                  ground_msl_m=0.0, dt_s=0.1)
    ep = synthetic_epochs(tr.t_s[::10], tr.pos_m[::10, 0], tr.vel_ms[::10, 0], REF,
                          np.random.default_rng(seed), GpsErrorModel())
    d = _post(ep)[0].drag
    assert d.observed
    assert abs(d.cd_horizontal - s.cd_horizontal) <= 0.04
    assert abs(d.cd_horizontal - s.cd_horizontal) <= 3.0 * d.cd_horizontal_sigma

def test_without_a_transient_the_file_drag_stands_with_its_uncertainty():
    # the data begin in steady descent; the true drag 0.45 is within the file's factor of 2
    _, pf, _ = _case(("late", 0.45))
    d = pf.drag
    assert not d.observed and "no release transient" in d.reason
    assert d.cd_horizontal == DEFAULT_SONDE.cd_horizontal
    assert d.cd_horizontal_sigma == pytest.approx(DEFAULT_SONDE.cd_horizontal * math.log(2))


def test_the_gps_velocity_noise_is_learnt_from_the_data():
    # NMEA says nothing of its accuracy; the filter assumes 0.1 m/s, the GPS gives 0.3
    _, pf, _ = _case(("noise", 0.3))
    assert pf.noise.sigma["velocity"] == pytest.approx(0.3, rel=0.25)
    assert _score(pf.estimates)[1] <= 0.15


def test_isolated_glitches_do_not_make_a_confident_wrong_bin():
    ep, clean, _ = _case(("seed", 2))
    # one velocity 4 m/s off and an altitude 60 m off, mid-descent (a multipath fix)
    i = len(ep) // 2
    bad = list(ep)
    bad[i] = dataclasses.replace(bad[i], speed_ms=bad[i].speed_ms + 4.0)
    bad[i + 3] = dataclasses.replace(bad[i + 3], alt_msl_m=bad[i + 3].alt_msl_m + 60.0)
    glitched, flt = _post(bad)
    rms0 = _score(clean.estimates)[1]
    n1, rms1, within, zmax = _score(glitched.estimates)
    assert rms1 <= rms0 + 0.03 and zmax < 5.0
    assert glitched.noise.downweighted["velocity"] > 0.0    # the glitch was seen as one


def test_sigma_is_honest_against_the_truth():
    # every flight above: >= 85 % of the bins within 2 sigma, none beyond 5 sigma
    keys = [("cd", 0.1), ("cd", 0.5), ("late", 0.45), ("noise", 0.3), ("seed", 2)]
    n_all = within_all = 0.0
    for key in keys:
        n, rms, within, zmax = _score(_case(key)[1].estimates)
        assert zmax < 5.0, key
        n_all += n
        within_all += within * n
    assert within_all / n_all >= 0.85


def test_a_measured_drag_is_trusted_in_steady_descent():
    # post-flight, once the release transient measured the drag, the drag law's model error
    # covers only the airspeed beyond MEASURED_DRAG_SLACK_MS; with the file's drag it stays
    from ground.wind.postflight import MEASURED_DRAG_SLACK_MS

    _, pf, flt = _case(("cd", 0.1))
    assert pf.drag.observed and flt.history().config.drag_model_error_above_ms == 0.0
    assert pf.history.config.drag_model_error_above_ms == MEASURED_DRAG_SLACK_MS == 2.0
    _, late, _ = _case(("late", 0.45))
    assert not late.drag.observed and late.history.config.drag_model_error_above_ms == 0.0


@pytest.mark.parametrize(("station", "seed", "bound"), [("KDRA", 2, 0.085), ("CYRB", 1, 0.10)])
def test_a_real_soundings_sharp_layers(station, seed, bound):
    # the default sonde through a real sounding (IEM RAOB 1999-05-04 00Z, tests/data/
    # SOURCES.md) by the emulator, its NMEA read by the station, the profile scored against
    # the sounding itself (the truth: linear between its levels) as bench_real_winds does.
    # KDRA: 300 m below the release the wind turns by 5 m/s within 30 m; CYRB: 0.042 1/s of
    # shear at 1.5-1.8 km. Measured 0.068 and 0.090 m/s; with the drag law's model error
    # applied in steady descent too (before MEASURED_DRAG_SLACK_MS) 0.116 and 0.097
    from benchmarks.harness import emulate, sonde_of, sounding_bank, sounding_scenario
    from ground.station import Station

    prof = next(p for p in sounding_bank() if p.station == station)
    scn = sounding_scenario(prof, rate_hz=1, seed=seed)
    truth, chunks = emulate(scn)
    st = Station(sonde_of(scn), ground_msl_m=scn.release.ground_msl_m)
    for c in chunks:
        st.feed(c)
    st.finish()
    (sid,) = st.sondes
    assert st.sondes[sid].drag.observed
    lo = scn.release.ground_msl_m + 100.0
    hi = float(truth.release_pos_m[2]) - 200.0
    rows = [r for r in st.profile(sid) if lo <= r.alt_msl_m <= hi]
    ref = truth_profile(scn.wind.field, [math.floor(r.alt_msl_m / 50.0) for r in rows], 50.0,
                        -1e9, 1e9)
    n, rms, within, zmax, _ = score_rows(rows, ref, 0.0, 50.0)
    assert n >= 50 and rms <= bound
    assert within >= 0.85 and zmax <= 5.0


def test_honest_sigma_adds_its_three_parts_in_quadrature():
    # The module docstring's sigma per component, worked by hand for one smoothed step:
    # P_ww = 0.1^2 (m/s)^2; wind rate (east, north) = (0.03, -0.012) m/s^2 at a descent
    # rate of 6 m/s: dw/dz = (0.005, -0.002) 1/s, times the altitude sigma 4 m = (0.02,
    # 0.008) m/s; lag w - v = (0.5, -0.2) m/s times (e^ln2 - 1) = 1 for a drag known to a
    # factor of two: (0.5, 0.2) m/s. sigma_e = sqrt(0.01 + 0.0004 + 0.25) = 0.510294,
    # sigma_n = sqrt(0.01 + 0.000064 + 0.04) = 0.223750.
    from ground.wind.postflight import honest_sigmas
    from ground.wind.smoother import SmoothedSegment

    n = 2
    xh = np.zeros((n, 5, 2))
    xh[:, 1] = (10.0, -4.0)          # sonde velocity
    xh[:, 2] = (10.5, -4.2)          # wind
    xh[:, 3] = (0.03, -0.012)        # wind rate
    ph = np.zeros((n, 5, 5))
    ph[:, 2, 2] = 0.01
    xv = np.zeros((n, 4))
    xv[:, 1] = -6.0
    pv = np.zeros((n, 4, 4))
    pv[:, 0, 0] = 16.0
    seg = SmoothedSegment(np.arange(n, dtype=float), np.array([True, False]),
                          np.arange(n), xh, ph, np.zeros((n - 1, 5, 5)), xv, pv,
                          np.zeros((n - 1, 4, 4)))
    (se,), (sn,) = honest_sigmas([seg], math.log(2.0))
    assert se.shape == sn.shape == (1,)                   # emitted steps only
    assert se[0] == pytest.approx(0.510294, abs=1e-6)
    assert sn[0] == pytest.approx(0.223750, abs=1e-6)
    # a drag known exactly leaves the smoother's and the altitude's parts
    (se0,), (sn0,) = honest_sigmas([seg], 0.0)
    assert se0[0] == pytest.approx(math.sqrt(0.01 + 0.0004), abs=1e-9)
    assert sn0[0] == pytest.approx(math.sqrt(0.01 + 0.000064), abs=1e-9)


def test_sigma_is_not_grossly_inflated_either():
    # the other side of test_sigma_is_honest_against_the_truth: a calibrated sigma gives a
    # per-component RMS(|err| / sigma) / sqrt(2) of 1 (chi-square, 2 degrees of freedom).
    # These flights measure 0.57 (the sigma is conservative, the smoother's process noise
    # being sized for a real atmosphere); a sigma twice the size (0.28) is not an honest one,
    # and every bin within 2 sigma would then say nothing.
    keys = [("cd", 0.1), ("cd", 0.5), ("late", 0.45), ("noise", 0.3), ("seed", 2)]
    z = []
    for key in keys:
        rows = [r for r in bin_profile(_case(key)[1].estimates, 50.0)
                if 100.0 <= r.alt_msl_m <= REL_M - 200.0]
        bins = [math.floor(r.alt_msl_m / 50.0) for r in rows]
        truth = truth_profile(WIND, bins, 50.0, -1e9, 1e9)
        z += [math.hypot(r.wind_e_ms - truth[b][0], r.wind_n_ms - truth[b][1]) / r.sigma_ms
              for r, b in zip(rows, bins, strict=True)]
    assert len(z) >= 50
    assert 0.4 <= math.sqrt(float(np.mean(np.square(z))) / 2.0) <= 1.2
