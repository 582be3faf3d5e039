"""Link faults in loopback flights: the real sonde emulator, ``protocol.impair`` in its
downlink, the station on the deliveries (tests/support/loopback.py).

The flight is the shipped ``shear`` scenario (C-9 scale sonde from 10,000 ft through 2 ->
30 m/s of directional shear, 2 Hz receiver) on a 38,400-baud radio, so each NMEA sentence or
MAVLink frame is its own radio packet. Baseline (no fault, measured by
benchmarks/bench_faults.py): wind error 0.035 m/s, impact error 14 m (NMEA) / 19 m (MAVLink)
- the GPS receiver's slow position error, integrated over a 450 s descent. The bounds
below are about twice the worst figure measured under each fault, so that a regression
shows and the seeds' luck does not.

What "graceful" means here, each asserted: the flight stays one sonde with one release
found in the data near the true one and a landing; estimates keep coming (no silence in
them longer than the link's); a gap is counted, warned about, and left out of the profile
(no invented bins) with the uncertainty grown across it; the wind and impact errors stay
bounded; and the damage is counted where it happened (decoder, track, impairment).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ground.products import build_summary
from tests.support.loopback import (
    Loopback,
    fly_loopback,
    impact_error_m,
    scenario_with,
    true_wind,
    wind_error_ms,
)

#: The radio: 38,400 baud, so every message is a packet of its own (docs/links.md).
RADIO = {"baud": 38400}


def _fly(tmp_path: Path, proto: str, *, predict: bool = False,
         **impairment: object) -> Loopback:
    tables = {"downlink": RADIO}
    if impairment:
        tables["downlink.impairment"] = impairment
    return fly_loopback(scenario_with("shear", **tables), tmp_path, proto=proto,
                        predict=predict)


def _release_error_s(lb: Loopback) -> float:
    tr = lb.station.sondes[lb.sonde_id].track
    assert tr.release is not None and tr.release.time_utc_s is not None
    return tr.release.time_utc_s - lb.scenario.release.time_utc_s


def _estimate_silences(lb: Loopback) -> np.ndarray:
    """Intervals (s, track time) between consecutive live estimates."""
    t = np.array([u.t_s for u in lb.of_kind("estimate")])
    return np.diff(t)


def _prediction_silences(lb: Loopback) -> np.ndarray:
    """Intervals (s, track time) between the live predictor's sonde impact predictions,
    from the release to the last one."""
    t = np.array([p.t_s for p in lb.predictions if p.kind == "sonde_impact"])
    assert len(t) > 20
    return np.diff(t)


def _sigma(u) -> float:  # noqa: ANN001 - an estimate Update
    return math.hypot(u.estimate.sigma_e_ms, u.estimate.sigma_n_ms) / math.sqrt(2.0)


def _assert_one_good_flight(lb: Loopback, release_within_s: float = 2.0) -> None:
    assert len(lb.station.sondes) == 1
    s = lb.station.sondes[lb.sonde_id]
    assert s.track.release is not None and s.track.release.detected_by == "data"
    assert abs(_release_error_s(lb)) <= release_within_s, _release_error_s(lb)
    assert s.track.landing is not None
    assert len(lb.of_kind("release")) == 1 and len(lb.of_kind("landing")) == 1
    assert s.smoothed is not None and len(s.smoothed) > 100


@pytest.mark.parametrize("proto, loss, max_err_ms", [
    ("nmea", 0.0, 0.06),
    ("nmea", 0.3, 0.08),
    ("nmea", 0.5, 0.09),
    ("mavlink", 0.3, 0.10),
    ("mavlink", 0.5, 0.11),
])
def test_random_loss_up_to_half(tmp_path: Path, proto: str, loss: float,
                                max_err_ms: float) -> None:
    lb = (_fly(tmp_path, proto, predict=True, loss=loss, seed=11) if loss
          else _fly(tmp_path, proto, predict=True))
    _assert_one_good_flight(lb)
    imp = lb.run.downlink.get("impairment", {})
    if loss:
        # the radio really lost about that share of the packets (binomial, 2000-4500 packets)
        share = imp["lost_random"] / imp["packets_in"]
        assert abs(share - loss) < 0.04, share
    err, bins = wind_error_ms(lb)
    assert bins >= 50 and err <= max_err_ms, err
    assert impact_error_m(lb) <= 30.0       # measured 9-19 m (bench_faults.py)
    # estimates keep coming: at 50 % loss of 2 Hz epochs, no silence longer than a few s
    assert _estimate_silences(lb).max() <= 8.0
    # and so do the live impact predictions (ground.predict.live)
    assert _prediction_silences(lb).max() <= 10.0
    summary = build_summary(lb.station)
    (sd,) = summary["sondes"]
    assert sd["landed"] is not None and sd["release"] is not None


@pytest.mark.parametrize("proto, loss, seed", [
    # before the fixes (docs/reliability.md, "release transient"): 58, 21, 68 m/s wrong in
    # the top bins, 1087, 602, 1282 m of impact error ...
    ("mavlink", 0.3, 11), ("mavlink", 0.3, 2), ("mavlink", 0.3, 4),
    # ... and with the release epoch still in the aircraft: 78 m/s, 576 m
    ("nmea", 0.5, 3), ("nmea", 0.0, None),
])
def test_release_transient_survives_loss(tmp_path: Path, proto: str, loss: float,
                                         seed: int | None) -> None:
    tables: dict = {"downlink": RADIO}
    if loss:
        tables["downlink.impairment"] = {"loss": loss, "seed": seed}
    else:
        tables["receiver"] = {"seed": 5}   # the release epoch at the aircraft's speed
    lb = fly_loopback(scenario_with("shear", **tables), tmp_path, proto=proto)
    rows = lb.station.profile(lb.sonde_id)
    top = [r for r in rows if r.alt_msl_m > lb.scenario.release.alt_msl_m - 300.0]
    assert len(top) >= 5
    te, tn = true_wind(lb.scenario, np.array([r.alt_msl_m for r in top]))
    worst = max(math.hypot(r.wind_e_ms - e, r.wind_n_ms - n)
                for r, e, n in zip(top, te, tn, strict=True))
    assert worst <= 1.0
    assert impact_error_m(lb) <= 30.0


def test_filter_step_linearised_about_its_own_wind() -> None:
    # the first step after release with the epoch 0.5 s after it lost (MAVLink, 30 % loss,
    # seed 11): 0.0 s at 3149.9 m, v = (-5.53, 3.16) m/s; 1.0 s at 3146.9 m, v = (10.79,
    # -6.20). The true wind there is (25.0, -14.4) m/s (shear scenario).
    from ground.wind import WindFilter

    f = WindFilter()
    f.update(0.0, 0.0, 0.0, 3149.9, -5.53, 3.16, 0.2)
    est = f.update(1.0, 2.6, -1.5, 3146.9, 10.79, -6.20, -0.77)
    assert est is not None
    # before the fix: (89.0, -51.1) +- 2.4 m/s; now a wind of the right size, honestly unsure
    assert abs(est.wind_e_ms - 25.0) < 3.0 * est.sigma_e_ms
    assert abs(est.wind_n_ms + 14.4) < 3.0 * est.sigma_n_ms
    assert est.wind_speed_ms < 40.0
    assert f.counters["drag_iterations"] == 1


def test_a_30_s_burst_is_a_marked_gap_with_grown_uncertainty(tmp_path: Path) -> None:
    # the radio loses everything from 120 s to 150 s after power-on: 60-90 s into the descent
    lb = _fly(tmp_path, "nmea", predict=True, outages=[[120.0, 30.0]], seed=1)
    _assert_one_good_flight(lb)
    s = lb.station.sondes[lb.sonde_id]
    snap = s.track.snapshot()
    assert snap["gaps"] == 1 and 30.0 <= snap["longest_gap_s"] <= 31.5
    warnings = build_summary(lb.station)["warnings"]
    assert any("1 gaps in the fixes, longest 30.5 s" in w for w in warnings), warnings
    # the estimates and the impact predictions stop with the data and resume with it
    assert _prediction_silences(lb).max() <= snap["longest_gap_s"] + 2.0
    silences = _estimate_silences(lb)
    assert silences.max() == pytest.approx(snap["longest_gap_s"], abs=0.6)
    assert np.sort(silences)[-2] <= 1.0          # nowhere else
    est = lb.of_kind("estimate")
    k = int(np.argmax(silences))
    before, after = est[k], est[k + 1]
    # recovery: the first estimate after the gap comes from the first data after it
    back = min(c.rx_time_s for c in lb.chunks if c.rx_time_s > before.rx_time_s + 20.0)
    assert after.rx_time_s - back <= 2.0
    # the filter's uncertainty grew across 30 s without measurements (process noise)
    typical = float(np.median([_sigma(u) for u in est]))
    assert _sigma(after) > 1.15 * _sigma(before) and _sigma(after) > 1.15 * typical
    # the profile has no rows for the altitudes flown blind: nothing invented there
    z0, z1 = after.epoch.alt_msl_m, before.epoch.alt_msl_m
    assert z1 - z0 > 150.0                        # ~7 m/s for 30 s
    inside = [r for r in lb.station.profile(lb.sonde_id)
              if z0 + 50.0 < r.alt_msl_m < z1 - 50.0]
    assert inside == []
    err, _ = wind_error_ms(lb)
    assert err <= 0.08


def test_gilbert_bursts_of_30_s(tmp_path: Path) -> None:
    # bursty radio: 15 % of the time in 30 s bursts (Gilbert), plus 5 % random loss
    lb = _fly(tmp_path, "mavlink", burst_loss=0.15, burst_len_s=30.0, loss=0.05, seed=5)
    imp = lb.run.downlink["impairment"]
    assert imp["bursts"] >= 1 and imp["lost_burst"] > 20
    s = lb.station.sondes[lb.sonde_id]
    assert s.track.release is not None and s.track.landing is not None
    snap = s.track.snapshot()
    assert snap["gaps"] >= imp["bursts"] - 1 and snap["longest_gap_s"] > 5.0
    assert wind_error_ms(lb)[0] <= 0.12


@pytest.mark.parametrize("proto", ["nmea", "mavlink"])
@pytest.mark.parametrize("fault, params", [
    ("reorder", {"reorder": 0.2}),
    ("duplicate", {"duplicate": 0.2}),
    ("bit_errors", {"ber": 1e-4}),
    ("latency_spikes", {"latency_s": 0.5, "jitter_s": 2.0}),
])
def test_each_fault_alone(tmp_path: Path, proto: str, fault: str, params: dict) -> None:
    lb = _fly(tmp_path, proto, seed=3, **params)
    _assert_one_good_flight(lb)
    imp = lb.run.downlink["impairment"]
    (stream,) = lb.station.ingest.streams.values()
    dec = stream.counters()
    track = lb.station.sondes[lb.sonde_id].track.snapshot()
    if fault == "reorder":
        assert imp["reordered"] > 200
        # late epochs are refused by the track (or the decoder), never put out of order
        late = track["rejected_by_reason"].get("time_backwards", 0) + dec.get(
            "late_sentences", 0) + dec.get("out_of_order", 0)
        assert late > 0
    elif fault == "duplicate":
        assert imp["duplicated"] > 200
        assert dec["duplicates"] + track["rejected_by_reason"].get("duplicate", 0) > 100
    elif fault == "bit_errors":
        assert imp["corrupted"] > 50
        # every corrupted sentence/frame is caught by its checksum/CRC: counted as damaged
        assert dec["rejected_frames"] > 30
        assert track["rejected_by_reason"] == {}
    else:
        assert imp["packets_in"] == imp["delivered"]
    assert wind_error_ms(lb)[0] <= 0.08
    assert _estimate_silences(lb).max() <= 8.0


def test_reordering_behind_latency_spikes_is_the_worst_case(tmp_path: Path) -> None:
    # 20 % of the packets held back 0.5 s *and* 2 s latency spikes: a held-back packet can
    # overtake a spike's backlog, arrive seconds ahead of it, and the backlog behind it is
    # then refused as time_backwards (the track keeps time order: the filter is sequential).
    # Measured: about half the NMEA epochs refused, the release found 9 s late after the
    # data's own gap; products still come and stay usable. A known limit (docs/reliability.md).
    lb = _fly(tmp_path, "nmea", reorder=0.2, duplicate=0.2, ber=1e-4, latency_s=0.5,
              jitter_s=2.0, seed=3)
    s = lb.station.sondes[lb.sonde_id]
    assert len(lb.station.sondes) == 1
    assert s.track.release is not None and abs(_release_error_s(lb)) <= 15.0
    assert s.track.landing is not None
    assert s.track.snapshot()["rejected_by_reason"]["time_backwards"] > 300
    err, bins = wind_error_ms(lb)
    assert bins >= 50 and err <= 0.15
