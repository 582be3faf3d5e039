"""Scoring real drops against ASPEN (ground.wind.realdrops): the score by hand, ASPEN's stated
uncertainty, and one real drop through the plain-GPS path end to end.

ASPEN's uncertainty is its wind-error acceptance threshold over sqrt(rows in the bin): the
thresholds are those its QC files record (``WindErrorLow`` 0.6 m/s below 10 km,
``WindErrorHigh`` 1.6 m/s above: the EUREC4A ASPEN 3.4 netCDF headers in tests/data).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from ground.wind.profile import ProfileRow
from ground.wind.realdrops import aspen_sigma_ms, drop_cases, run_drop, score_rows


def _row(alt: float, e: float, n: float, sigma: float) -> ProfileRow:
    return ProfileRow(alt_msl_m=alt, wind_e_ms=e, wind_n_ms=n, wind_speed_ms=math.hypot(e, n),
                      wind_from_deg=0.0, sigma_ms=sigma, samples=1)


def test_score_by_hand():
    rows = [_row(25.0, 3.0, 4.0, 0.3), _row(75.0, 1.0, 0.0, 0.1), _row(125.0, 9.0, 9.0, 1.0)]
    ref = {0: (3.0, 4.4), 1: (1.0, -0.5)}             # bin 2 has no reference: not scored
    sig = {0: 0.4, 1: 0.0}
    n, rms, within, zmax, worst = score_rows(rows, ref, sig, 50.0)
    # errors 0.4 and 0.5; combined sigmas hypot(0.3, 0.4) = 0.5 and 0.1: z 0.8 and 5
    assert n == 2
    assert rms == pytest.approx(math.sqrt((0.4 ** 2 + 0.5 ** 2) / 2))
    assert within == 0.5 and zmax == pytest.approx(5.0)
    assert worst[0][0] == 75.0 and worst[0][3] == pytest.approx(5.0)
    assert score_rows([], ref, 0.0, 50.0)[0] == 0


def test_aspen_uncertainty_is_its_threshold_over_the_rows():
    assert aspen_sigma_ms(5000.0, 16) == pytest.approx(0.6 / 4.0)
    assert aspen_sigma_ms(12000.0, 1) == pytest.approx(1.6)
    assert aspen_sigma_ms(5000.0, 0) == pytest.approx(0.6)          # never divided by zero
    assert aspen_sigma_ms(5000.0, 4, {"WindErrorLow": "1.0"}) == pytest.approx(0.5)
    assert aspen_sigma_ms(5000.0, 4, {"WindErrorLow": "n/a"}) == pytest.approx(0.3)


def test_a_real_drop_as_plain_gps_keeps_its_profile_and_an_honest_sigma(data_dir):
    # RSS903 (u-blox, 2008) drop 1 from 7.8 km, printed as GGA + RMC at 1 Hz, vs ASPEN's EOL
    # QC profile; benchmarks/bench_real_winds.py measures 0.14 m/s over 55 bins
    (case,) = drop_cases(data_dir, ["D20080815_172011_P.1.gz"])
    r = run_drop(case, "nmea1")
    assert r.released_by is not None and r.bins >= 50
    assert r.rms_ms <= 0.40
    assert r.rms_ms < r.gps_velocity_rms_ms                # the lag correction helps
    assert r.within_2sigma >= 0.85 and r.max_err_over_sigma < 5.0


def test_the_velocity_spectra_show_a_swing_and_not_a_glitch():
    """benchmarks/velocity_spectra.py, on velocities made here: a sonde swinging at 0.5 Hz
    (a 1 m pendulum: 2 pi sqrt(1 / 9.81) = 2.0 s) with 0.5 m/s of amplitude over white GPS
    noise of 0.1 m/s puts its band (0.5-0.6 Hz) above both neighbours by far more than the
    noise's scatter; the same noise with isolated 30 m/s glitches (lines a QC removes) has
    the glitches replaced, counted, and no band stands out."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    import velocity_spectra as vs

    rng = np.random.default_rng(3)
    dt = 0.25
    t = np.arange(0.0, 600.0, dt)
    noise = lambda: 0.1 * rng.standard_normal(t.size)  # noqa: E731
    swing = 0.5 * np.sin(2 * np.pi * 0.55 * t)
    n, dens = vs.band_densities(dt, 5.0 + swing + noise(), 2.0 + noise(), 2.0)
    i = vs.BANDS_HZ.index(0.5)
    assert n == 0
    assert dens[i] > 20 * dens[i - 1] and dens[i] > 20 * dens[i + 1]
    east = noise()
    east[::97] += 30.0
    n, dens = vs.band_densities(dt, east, noise(), 2.0)
    assert n == len(east[::97])
    # white noise of 0.1 m/s per component: 2 x 0.01 / (fs / 2) = 0.01 m^2/s^2/Hz, flat
    assert all(0.5 * 0.01 < d < 2 * 0.01 for d in dens)
