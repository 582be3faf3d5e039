"""Impact prediction: the sonde's landing and the payload's impact (ground.predict)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground.carp import Approach, Payload, Target
from ground.geoexport import to_geojson, to_kml
from ground.predict import (
    CarpPlan,
    LivePredictor,
    PayloadPlan,
    PayloadRelease,
    PredictConfig,
    SondePredictor,
    long_baseline_drag,
)
from ground.products import build_summary
from ground.sonde import DEFAULT_SONDE
from ground.station import Station
from ground.synthetic import FlightPlan, fly, nmea_chunks
from physics.atmosphere import standard_table
from physics.geodesy import LocalChart, distance_m
from physics.profiles import WindProfile
from physics.trajectory import DescentBody, Release, fly_from, simulate
from physics.units import G0_MS2
from physics.wind import ConstantWind, LinearShear, TabulatedWind

BODY = DescentBody(DEFAULT_SONDE.mass_kg, DEFAULT_SONDE.cd_vertical,
                   DEFAULT_SONDE.reference_area_m2, DEFAULT_SONDE.cd_horizontal,
                   DEFAULT_SONDE.horizontal_area_m2)
CHART = LocalChart(35.1, -79.0)
GROUND = 100.0


def _truth(wind, alt=3148.0):
    return simulate(BODY, Release(alt_msl_m=alt, heading_deg=90.0, airspeed_kias=130.0), wind,
                    ground_msl_m=GROUND, dt_s=0.05, record_every=20)


def _measured(wind, lo: float, hi: float = 3148.0) -> WindProfile:
    """The true wind above the sonde in 50 m bins: what it has measured."""
    z = np.arange(lo + 25.0, max(hi, lo + 50.0), 50.0)
    we, wn = wind.components(z)
    return WindProfile(z, np.broadcast_to(we, z.shape).astype(float),
                       np.broadcast_to(wn, z.shape).astype(float), np.full(z.size, 0.1))


def _predict(pred: SondePredictor, tr, k: int, wind, *, sigma=0.1, t_offset=0.0):
    """Predict from the truth state at record k, the true wind there as the 'estimate' and
    above it as the measured profile."""
    p, v = tr.pos_m[k, 0], tr.vel_ms[k, 0]
    lat, lon = CHART.to_geodetic(p[0], p[1])
    we, wn = wind.components(np.array([p[2]]))
    return pred.predict(t_s=float(tr.t_s[k]) + t_offset, lat_deg=float(lat), lon_deg=float(lon),
                        alt_msl_m=float(p[2]), vel_e_ms=float(v[0]), vel_n_ms=float(v[1]),
                        climb_ms=float(v[2]), wind_e_ms=float(np.ravel(we)[0]),
                        wind_n_ms=float(np.ravel(wn)[0]), wind_sigma_ms=sigma,
                        measured=_measured(wind, float(p[2])))


def _miss(pred, tr) -> float:
    return math.hypot(pred.east_m - tr.impact_pos_m[0, 0], pred.north_m - tr.impact_pos_m[0, 1])


PERSIST = PredictConfig(below="persistence")


def test_prediction_from_the_truth_state_lands_on_the_truth() -> None:
    # persistence is exact in a constant wind
    tr = _truth(ConstantWind(10.0, 0.0))
    pred = SondePredictor(DEFAULT_SONDE, GROUND, CHART, config=PERSIST)
    for k in (0, 10, len(tr.t_s) // 2, len(tr.t_s) - 5):
        p = _predict(pred, tr, k, ConstantWind(10.0, 0.0))
        assert _miss(p, tr) < 1.0, k
        assert p.time_to_impact_s == pytest.approx(tr.impact_t_s[0] - tr.t_s[k], abs=0.5)


def test_template_reuse_agrees_with_fresh_flights() -> None:
    # the assumption below is exact when the prior is the true (sheared) profile, declared
    # all but exact
    shear = LinearShear.between(GROUND, (2.0, -3.0), 3148.0, (18.0, 12.0))
    z = np.arange(0.0, 3300.0, 25.0)
    se, sn = shear.components(z)
    prior = WindProfile(z, np.asarray(se), np.asarray(sn))
    tr = _truth(shear)
    cfg = PredictConfig(prior_sigma_ms=0.01)
    reuse = SondePredictor(DEFAULT_SONDE, GROUND, CHART, prior, cfg)
    fresh = SondePredictor(DEFAULT_SONDE, GROUND, CHART, prior, cfg)
    fresh.template_max_age_s = -1.0                    # every prediction flies
    ks = range(30, len(tr.t_s) - 2, 9)
    for k in ks:
        a, b = _predict(reuse, tr, k, shear), _predict(fresh, tr, k, shear)
        assert math.hypot(a.east_m - b.east_m, a.north_m - b.north_m) < 1.0
        assert _miss(a, tr) < 5.0
        assert a.cep50_m == pytest.approx(b.cep50_m, rel=0.05, abs=1.0)
    assert fresh.flights == len(ks)
    assert reuse.flights < len(ks) / 4


def test_uncertainty_shrinks_as_it_descends() -> None:
    tr = _truth(ConstantWind(8.0, 3.0))
    pred = SondePredictor(DEFAULT_SONDE, GROUND, CHART)
    n = len(tr.t_s)
    ceps = [_predict(pred, tr, k, ConstantWind(8.0, 3.0)).cep50_m
            for k in (n // 4, n // 2, 3 * n // 4, n - 3)]
    assert ceps == sorted(ceps, reverse=True) and ceps[-1] < 0.05 * ceps[0]


def test_the_spread_is_calibrated_for_the_assumed_atmosphere() -> None:
    # Draw true winds below from the assumption itself (ground.predict.below: the fitted
    # structure of the boundary_layer guess's errors) and fly them: the predicted 1-sigma
    # ellipse should match the spread of the actual misses (RMS radial miss /
    # sqrt(a^2 + b^2) near 1)
    rng = np.random.default_rng(11)
    z0, w0 = 1600.0, (6.0, -2.0)
    pos = np.array([0.0, 0.0, z0])
    vel = np.array([6.0, -2.0, -7.5])
    pred = SondePredictor(DEFAULT_SONDE, GROUND, CHART, None, PredictConfig(members=2000))
    lat, lon = CHART.to_geodetic(0.0, 0.0)
    p = pred.predict(t_s=0.0, lat_deg=float(lat), lon_deg=float(lon), alt_msl_m=z0,
                     vel_e_ms=6.0, vel_n_ms=-2.0, climb_ms=-7.5, wind_e_ms=w0[0],
                     wind_n_ms=w0[1], wind_sigma_ms=0.05,
                     measured=_measured(ConstantWind(*w0), z0))
    below = pred.last_below
    assert p.method == "boundary_layer" == below.method
    dev = below.deviations(rng, 60)
    de, dn = dev.at(below.alt_msl_m)
    sq = []
    for k in range(60):
        wk = TabulatedWind(below.alt_msl_m, below.east + de[:, k], below.north + dn[:, k])
        t = fly_from(pos, vel, 0.0, BODY, wk, ground_msl_m=GROUND, dt_s=0.5, record_every=None)
        sq.append((t.impact_pos_m[0, 0] - p.east_m) ** 2 + (t.impact_pos_m[0, 1] - p.north_m) ** 2)
    ratio = math.sqrt(np.mean(sq)) / math.hypot(p.sigma_major_m, p.sigma_minor_m)
    assert 0.7 < ratio < 1.4


def test_a_prior_corrects_the_unmeasured_shear() -> None:
    shear = LinearShear.between(GROUND, (0.0, 0.0), 3148.0, (25.0, 0.0))
    tr = _truth(shear)
    z = np.arange(0.0, 3300.0, 50.0)
    se, sn = shear.components(z)
    forecast = WindProfile(z, np.asarray(se) + 2.0, np.asarray(sn) - 1.0)   # a biased forecast
    k = len(tr.t_s) // 4
    plain = _predict(SondePredictor(DEFAULT_SONDE, GROUND, CHART, config=PERSIST), tr, k, shear)
    blended = _predict(SondePredictor(DEFAULT_SONDE, GROUND, CHART, forecast), tr, k, shear)
    assert _miss(plain, tr) > 1000.0                 # persistence of 25 m/s all the way down
    assert _miss(blended, tr) < 0.25 * _miss(plain, tr)
    assert blended.prior and not plain.prior


def test_long_baseline_drag_recovers_the_drag_scale() -> None:
    # a sonde with 5 % more drag than its file says (mass / 1.05): c = 1.05
    body = DescentBody(DEFAULT_SONDE.mass_kg / 1.05, DEFAULT_SONDE.cd_vertical,
                       DEFAULT_SONDE.reference_area_m2, DEFAULT_SONDE.cd_horizontal,
                       DEFAULT_SONDE.horizontal_area_m2)
    tr = simulate(body, Release(alt_msl_m=3148.0, heading_deg=90.0, airspeed_kias=130.0),
                  ConstantWind(10.0, 0.0), ground_msl_m=GROUND, dt_s=0.1,
                  record_every=10)
    t, z = tr.t_s, tr.pos_m[:, 0, 2]
    assert long_baseline_drag(t[:30], z[:30], DEFAULT_SONDE) is None   # not 300 m yet
    c, sig = long_baseline_drag(t[:-2], z[:-2], DEFAULT_SONDE)
    assert c == pytest.approx(1.05, rel=0.003)        # quasi-steady: the transient skipped
    assert sig == pytest.approx(2 * math.sqrt(2) * 4.0 / (z[30] - z[-3]), rel=0.05)
    # with a GPS altitude error (Gauss-Markov 4 m, 100 s) the error stays within 3 sigma
    rng = np.random.default_rng(2)
    noise = np.zeros(t.size)
    for i in range(1, t.size):
        noise[i] = noise[i - 1] * math.exp(-1 / 100) + rng.normal(0, 4 * math.sqrt(
            1 - math.exp(-2 / 100)))
    c2, sig2 = long_baseline_drag(t[:-2], z[:-2] + noise[:-2], DEFAULT_SONDE)
    assert abs(c2 / 1.05 - 1) < 3 * sig2



def _baseline_by_masks(t: np.ndarray, z: np.ndarray, *, skip_s: float, edge_s: float,
                       min_drop_m: float) -> tuple[float, float] | None:
    """The long-baseline drag as first written (boolean masks over whole arrays): the
    reference the bisection must reproduce float for float."""
    if t.size < 4:
        return None
    sel = t >= t[0] + skip_s
    if np.count_nonzero(sel) < 4:
        return None
    ts, zs = t[sel], z[sel]
    a, b = ts <= ts[0] + edge_s, ts >= ts[-1] - edge_s
    za, zb = float(zs[a].mean()), float(zs[b].mean())
    if za - zb < min_drop_m:
        return None
    dt = float(ts[b].mean() - ts[a].mean())
    grid = np.linspace(zb, za, 400)
    rho = standard_table().density_kgm3(grid)
    s = DEFAULT_SONDE
    inv_v = np.sqrt(0.5 * rho * s.cdz_az_m2 / (s.mass_kg * G0_MS2))
    t1 = float(np.sum(0.5 * (inv_v[1:] + inv_v[:-1]) * np.diff(grid)))
    if not (dt > 0 and t1 > 0):
        return None
    return (dt / t1) ** 2, 2.0 * math.sqrt(2.0) * 4.0 / (za - zb)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 5.0), min_size=1, max_size=120),
       st.floats(0.0, 40.0), st.floats(0.0, 12.0), st.integers(0, 2**31))
def test_long_baseline_drag_by_bisection_is_the_same_floats(steps: list[float], skip_s: float,
                                                            edge_s: float, seed: int) -> None:
    # the bisection over ascending times (repeated ones included; lists as the live
    # predictor keeps them, or arrays) gives exactly what masks over whole arrays give,
    # None included
    t = np.cumsum(np.array(steps)) + 1000.0
    z = 4000.0 - 7.0 * (t - t[0]) + np.random.default_rng(seed).normal(0.0, 3.0, t.size)
    kw = {"skip_s": skip_s, "edge_s": edge_s, "min_drop_m": 50.0}
    want = _baseline_by_masks(t, z, **kw)
    assert long_baseline_drag(t.tolist(), z.tolist(), DEFAULT_SONDE, **kw) == want
    assert long_baseline_drag(t, z, DEFAULT_SONDE, **kw) == want

# --- inside the station ---------------------------------------------------------------------
PLAN = FlightPlan(release_alt_msl_m=2100.0, ground_msl_m=GROUND, ref_lat_deg=35.1,
                  ref_lon_deg=-79.0)
WIND = ConstantWind(9.0, -2.0)
C9 = Payload.from_system("C-9", 112.0)


def _truth_latlon(flight, east: float, north: float) -> tuple[float, float]:
    ref = (PLAN.ref_lat_deg, PLAN.ref_lon_deg, PLAN.release_alt_msl_m)
    lat, lon, _ = pymap3d.enu2geodetic(east, north, GROUND - ref[2], *ref)
    return float(lat), float(lon)


def _run(payload=None, carp=None, ground=GROUND, seed=0, config=None):
    flight = fly(PLAN, WIND, rng=np.random.default_rng(seed))
    st = Station(ground_msl_m=ground)
    live = LivePredictor(st.sonde, ground_msl_m=ground, payload=payload, carp=carp,
                         config=config or PredictConfig())
    st.subscribe(live.observe)
    seen = []
    live.subscribe(seen.append)
    for c in nmea_chunks(flight):
        st.feed(c)
    st.finish()
    return flight, st, live, seen


@pytest.fixture(scope="module")
def flown():
    # a constant wind: persistence is then the exact assumption, so the figures below test
    # the machinery (the fitted guess is tested in test_predict_below.py and the benchmark)
    carp = CarpPlan(Target(35.1, -78.97, GROUND), Approach(70.0, 130.0, 2000.0), C9,
                    members=300)
    return _run(PayloadPlan(C9, delay_s=20.0), carp, config=PERSIST)


def test_live_predictions_converge_on_the_landing(flown) -> None:
    flight, st, live, seen = flown
    sid = next(iter(live.sondes))
    s = live.sondes[sid]
    ilat, ilon = _truth_latlon(flight, flight.pos_m[-1, 0], flight.pos_m[-1, 1])
    assert s.landed is not None
    assert distance_m(s.landed.lat_deg, s.landed.lon_deg, ilat, ilon) < 10.0  # GPS noise
    preds = s.predictions
    assert len(preds) > 50 and {u.kind for u in seen} >= {"sonde_impact", "payload_impact",
                                                           "carp"}
    # at release nothing is measured yet: said so, with the spread of real winds (the fitted
    # climate: 2 km of a 10 km fall in winds of ~7 m/s rms per component is kilometres)
    # (until the first converged bin, a few seconds), then the guess, and on the ground
    methods = [p.method for p in preds]
    assert preds[0].method == "no_wind_yet" and preds[0].cep90_m > 2000.0
    first = methods.index("persistence")
    assert first < 10 and set(methods[:first]) == {"no_wind_yet"}
    assert set(methods[first:]) <= {"persistence", "on_ground"}
    half = next(p for p in preds if p.from_alt_msl_m < GROUND + 0.5 * (2100 - GROUND))
    assert distance_m(half.lat_deg, half.lon_deg, ilat, ilon) < 30.0
    assert distance_m(half.lat_deg, half.lon_deg, ilat, ilon) < half.cep90_m
    assert preds[-1].cep50_m < half.cep50_m
    # near the ground what remains is the GPS altitude error (4 m: 5 m in this wind)
    low = [p for p in preds if GROUND + 5.0 < p.from_alt_msl_m < GROUND + 60.0]
    assert low and all(3.0 < p.sigma_major_m < 10.0 for p in low)
    # refresh interval: 1 s, or 1 % of the time to impact when that is longer
    gaps = np.diff([p.t_s for p in preds])
    assert gaps.min() >= 1.0 - 1e-9


def _later_release(delay_s: float) -> tuple[Release, tuple[float, float]]:
    """The release of a payload leaving the sonde's aircraft ``delay_s`` later (frame of the
    flight's release point), and the aircraft's ground velocity (m/s east, north)."""
    rel = Release(alt_msl_m=PLAN.release_alt_msl_m, heading_deg=PLAN.heading_deg,
                  airspeed_kias=PLAN.airspeed_kias)
    _, v0 = rel.initial_state(WIND)
    ve, vn = float(v0[0, 0]), float(v0[0, 1])
    return replace(rel, east_m=delay_s * ve, north_m=delay_s * vn), (ve, vn)


def test_payload_from_the_sonde_track(flown) -> None:
    # equal A/m: the payload leaving 20 s later from the same aircraft lands where the
    # sonde did, shifted by the aircraft's 20 s of flight - checked against the payload
    # flown by the physics from that later release point through the true wind
    flight, st, live, _ = flown
    s = live.sondes[next(iter(live.sondes))]
    p = s.payload
    assert p is not None and p.method == "sonde_track"
    rel, _ = _later_release(20.0)
    tr = simulate(C9.body(), rel, WIND, ground_msl_m=GROUND, record_every=None)
    lat, lon = _truth_latlon(flight, *tr.impact_pos_m[0, :2])
    assert distance_m(p.lat_deg, p.lon_deg, lat, lon) < 15.0


def test_the_payload_prediction_carries_the_payloads_own_spread(flown) -> None:
    # the sonde has landed, so the winds are measured, but the payload's own mass, drag,
    # area, horizontal drag and release timing still spread its impact: its CEPs must hold
    # payloads drawn with those errors (ErrorSources(), the CARP's: seed 2 here, the
    # prediction's Monte Carlo seed 0) as often as they say, like the CARP's dispersion
    from ground.carp import Drop, ErrorSources, fly_payload, monte_carlo

    flight, st, live, seen = flown
    s = live.sondes[next(iter(live.sondes))]
    p = s.payload
    rel, v0 = _later_release(20.0)
    drop = Drop(C9, rel, GROUND, fly_payload(C9, rel, WIND, GROUND), v0)
    own = monte_carlo(drop, WIND, None, ErrorSources(wind_sigma_scale=0.0), members=2000,
                      seed=2)
    ref = (PLAN.ref_lat_deg, PLAN.ref_lon_deg, PLAN.release_alt_msl_m)
    lat, lon, _ = pymap3d.enu2geodetic(own.east_m, own.north_m, GROUND - ref[2], *ref)
    e, n = LocalChart(p.lat_deg, p.lon_deg).to_enu(lat, lon)
    d = np.hypot(e, n)
    # binomial scatter of 2000 draws (1.1 % at 50 %) plus the 200-member estimate of the CEPs
    print(f"CEP50 {p.cep50_m:.0f} m holds {np.mean(d <= p.cep50_m):.1%}, CEP90 {p.cep90_m:.0f} m "
          f"{np.mean(d <= p.cep90_m):.1%}")
    assert abs(np.mean(d <= p.cep50_m) - 0.5) < 0.06
    assert abs(np.mean(d <= p.cep90_m) - 0.9) < 0.04
    assert p.cep90_m > 50.0          # 1 s of timing alone is 88 m along track
    # while the sonde still descended, the winds below it spread the payload's impact too
    before = [u.prediction for u in seen if u.kind == "payload_impact"
              and u.prediction.from_alt_msl_m > GROUND + 1000.0]
    assert before and all(q.cep90_m > p.cep90_m for q in before)


def test_payload_not_similar_adds_the_difference() -> None:
    heavy = Payload.from_system("C-9", 135.0)
    flight, st, live, _ = _run(PayloadPlan(heavy, delay_s=0.0))
    s = live.sondes[next(iter(live.sondes))]
    assert s.payload.method == "sonde_track+difference"
    tr = simulate(heavy.body(), Release(alt_msl_m=PLAN.release_alt_msl_m,
                                        heading_deg=PLAN.heading_deg,
                                        airspeed_kias=PLAN.airspeed_kias), WIND,
                  ground_msl_m=GROUND, record_every=None)
    lat, lon = _truth_latlon(flight, *tr.impact_pos_m[0, :2])
    sonde_lat, sonde_lon = s.landed.lat_deg, s.landed.lon_deg
    assert distance_m(s.payload.lat_deg, s.payload.lon_deg, lat, lon) < 15.0
    assert distance_m(sonde_lat, sonde_lon, lat, lon) > 60.0   # the difference matters


def test_payload_with_its_own_release() -> None:
    own = PayloadRelease(35.11, -79.0, 1800.0, 180.0, 140.0)
    flight, st, live, _ = _run(PayloadPlan(C9, delay_s=None, release=own),
                               config=PredictConfig(payload_interval_s=100.0))
    s = live.sondes[next(iter(live.sondes))]
    assert s.payload.method == "profile" and s.payload.cep50_m > 0
    c = LocalChart(35.11, -79.0)
    tr = simulate(C9.body(), Release(alt_msl_m=1800.0, heading_deg=180.0, airspeed_kias=140.0),
                  WIND, ground_msl_m=GROUND, record_every=None)
    lat, lon = c.to_geodetic(*tr.impact_pos_m[0, :2])
    assert distance_m(s.payload.lat_deg, s.payload.lon_deg, float(lat), float(lon)) < 15.0


def test_live_carp_puts_the_payload_on_the_target(flown) -> None:
    flight, st, live, _ = flown
    sol = live.carp_solution
    assert live.carp_final and sol is not None and live.carp_dispersion.east_m.size == 300
    # fly the payload from the CARP through the true wind (target chart: same frame)
    tr = simulate(C9.body(), sol.release(), WIND, ground_msl_m=GROUND, record_every=None)
    assert math.hypot(*tr.impact_pos_m[0, :2]) < 20.0


def test_summary_and_maps(flown) -> None:
    flight, st, live, _ = flown
    doc = live.apply_to_summary(build_summary(st))
    text = json.dumps(doc, allow_nan=False)
    entry = doc["sondes"][0]
    imp = entry["predicted_impacts"]
    assert len(imp) >= 10
    assert set(imp[0]) >= {"time_utc", "lat_deg", "lon_deg", "from_alt_msl_m", "cep50_m",
                           "cep90_m", "sigma_major_m", "method", "prior"}
    # every prediction says what made it: the first, at release, that no wind was known
    assert imp[0]["method"] == "no_wind_yet" and imp[-1]["method"] in ("persistence",
                                                                       "on_ground")
    assert doc["prediction"]["settings"]["below"] == "persistence"
    assert doc["prediction"]["wind_structure"].startswith("benchmarks/fit_wind_below.py")
    alts = [x["from_alt_msl_m"] for x in imp]
    assert alts == sorted(alts, reverse=True)
    assert doc["payload"]["predicted_impact"]["method"] == "sonde_track"
    assert doc["payload"]["similarity"]["same_trajectory"] is True
    assert doc["carp"]["status"] == "final" and doc["carp"]["release"]["lat_deg"]
    assert doc["prediction"]["counters"]["errors"] == 0
    m = live.drop_map()
    kinds = {p.kind for p in m.points}
    assert {"landing", "impact", "target", "release"} <= kinds
    assert to_geojson(m)["features"] and "<kml" in to_kml(m)
    assert "NaN" not in text


def test_replays_are_deterministic(flown) -> None:
    _, st, live, _ = flown
    _, st2, live2, _ = _run(PayloadPlan(C9, delay_s=20.0), CarpPlan(
        Target(35.1, -78.97, GROUND), Approach(70.0, 130.0, 2000.0), C9, members=300),
        config=PERSIST)
    a = live.apply_to_summary(build_summary(st))
    b = live2.apply_to_summary(build_summary(st2))
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_without_ground_elevation_no_predictions_and_a_warning() -> None:
    flight = fly(PLAN, WIND)
    st = Station()
    live = LivePredictor(st.sonde)
    st.subscribe(live.observe)
    for c in nmea_chunks(flight)[:200]:
        st.feed(c)
    doc = live.apply_to_summary(build_summary(st))
    assert doc["sondes"][0]["predicted_impacts"] == []
    assert any("ground elevation is unknown" in w for w in doc["warnings"])
    assert live.counters["no_ground"] > 0


def test_a_predictor_fed_the_sieved_updates_predicts_the_same() -> None:
    """:meth:`LivePredictor.sieve` (what a hub sends its prediction process): a predictor fed
    only the updates it passes makes the very predictions - sonde, payload, CARP - of one fed
    them all (the reference), while about half of the updates (a fix and an estimate per
    epoch; the fixes after the release) never go."""
    flight = fly(PLAN, WIND, rng=np.random.default_rng(3))
    carp = CarpPlan(Target(35.1, -78.97, GROUND), Approach(70.0, 130.0, 2000.0), C9,
                    members=100)
    st = Station(ground_msl_m=GROUND)
    lives, seen = [], []
    for _ in range(2):
        live = LivePredictor(st.sonde, ground_msl_m=GROUND, carp=carp, config=PERSIST,
                             payload=PayloadPlan(C9, delay_s=20.0))
        out: list = []
        live.subscribe(out.append)
        lives.append(live)
        seen.append(out)
    everything, sieve, passed = [], LivePredictor.sieve(), []
    st.subscribe(everything.append)
    st.subscribe(lives[0].observe)
    st.subscribe(lambda u: sieve(u) and (passed.append(u), lives[1].observe(u)))
    for c in nmea_chunks(flight):
        st.feed(c)
    st.finish()
    assert len(seen[0]) > 50 and {u.kind for u in seen[0]} >= {"sonde_impact", "payload_impact",
                                                                "carp"}
    assert [repr(u) for u in seen[1]] == [repr(u) for u in seen[0]]
    assert lives[1].counters == lives[0].counters
    assert json.dumps(lives[1].apply_to_summary(build_summary(st)), sort_keys=True) == \
        json.dumps(lives[0].apply_to_summary(build_summary(st)), sort_keys=True)
    assert 0.4 < len(passed) / len(everything) < 0.6
    kinds = {u.kind for u in passed}
    assert kinds == {"fix", "release", "estimate", "landing", "smoothed"}


def test_the_gps_altitude_error_spreads_the_landing_along_the_ground_wind() -> None:
    # ground.predict.sonde: an altitude error dz ends the fall dz / |vz| earlier or later at
    # the ground velocity (the wind there). 40 m (1 sigma) in a 10 m/s south wind, 300 m
    # above the ground: the landing's north variance grows by (40 / vz x 10)^2 with vz the
    # terminal rate at the ground, seed eq. 2: sqrt(2 m g / (rho CDz Az)) with ambiance's
    # density at 100 m; the east spread is unchanged and the major axis turns north.
    from physics.atmosphere import atmosphere

    wind = ConstantWind(0.0, 10.0)
    tr = _truth(wind, alt=GROUND + 400.0)
    k = len(tr.t_s) // 2
    p, v = tr.pos_m[k, 0], tr.vel_ms[k, 0]
    lat, lon = CHART.to_geodetic(p[0], p[1])
    out = []
    for sigma_alt in (0.0, 40.0):
        pred = SondePredictor(DEFAULT_SONDE, GROUND, CHART,
                              config=PredictConfig(below="persistence", members=4000))
        out.append(pred.predict(
            t_s=float(tr.t_s[k]), lat_deg=float(lat), lon_deg=float(lon), alt_msl_m=float(p[2]),
            vel_e_ms=float(v[0]), vel_n_ms=float(v[1]), climb_ms=float(v[2]), wind_e_ms=0.0,
            wind_n_ms=10.0, wind_sigma_ms=0.01, sigma_alt_m=sigma_alt,
            measured=_measured(wind, float(p[2]))))
    base, alt = out

    def variances(pr) -> tuple[float, float]:  # noqa: ANN001 - (east, north) of the ellipse
        th = math.radians(pr.orientation_deg)
        a2, b2 = pr.sigma_major_m ** 2, pr.sigma_minor_m ** 2
        return (a2 * math.sin(th) ** 2 + b2 * math.cos(th) ** 2,
                a2 * math.cos(th) ** 2 + b2 * math.sin(th) ** 2)

    rho = float(atmosphere(GROUND).density_kgm3)
    s = DEFAULT_SONDE
    vz = math.sqrt(2 * s.mass_kg * G0_MS2 / (rho * s.cd_vertical * s.reference_area_m2))
    (e0, n0), (e1, n1) = variances(base), variances(alt)
    assert n1 - n0 == pytest.approx((40.0 / vz * 10.0) ** 2, rel=0.06)
    assert e1 == pytest.approx(e0, rel=0.02)
    assert min(alt.orientation_deg, 180.0 - alt.orientation_deg) < 2.0
    assert (alt.east_m, alt.north_m) == (base.east_m, base.north_m)


@pytest.mark.parametrize(("mass_kg", "warned"), [(112.0, False), (90.0, False), (135.0, False),
                                                 (1.0e9, True), (60.0, True)])
def test_a_payload_outside_its_canopys_rating_is_warned_of_as_carp_does(mass_kg, warned) -> None:
    # the C-9's rated payload, 90-135 kg (the seed's "Typical Values of Area and mass",
    # physics.canopy.C9): the summary says so, as `chutewind carp` does for the same payload
    live = LivePredictor(DEFAULT_SONDE, ground_msl_m=0.0,
                         payload=PayloadPlan(Payload.from_system("C-9", mass_kg)))
    said = [w for w in live.apply_to_summary({"sondes": []}).get("warnings", [])
            if "outside the C-9's 90-135 kg" in w]
    assert bool(said) is warned
