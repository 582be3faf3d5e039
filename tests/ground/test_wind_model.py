"""The drag model's exact discretisation and the plain-Python Kalman kernels."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from ground.sonde import DEFAULT_SONDE
from ground.wind import kalman
from ground.wind.model import (
    drag_rate_hz,
    drag_transition,
    vertical_drag_rate_hz,
)


@pytest.mark.parametrize("k", [0.0, 1e-9, 1e-6, 1e-4, 0.01, 0.27, 1.0, 4.0, 30.0])
@pytest.mark.parametrize("dt", [0.01, 0.2, 1.0, 5.0])
def test_transition_is_the_matrix_exponential(k, dt):
    # independent computation: expm of the continuous system p' = v, v' = -k (v - w),
    # w' = a, a' = 0 (seed eq. 1 with a constant-rate wind)
    a = np.array([[0, 1, 0, 0], [0, -k, k, 0], [0, 0, 0, 1], [0, 0, 0, 0]], dtype=float)
    phi = scipy.linalg.expm(a * dt)
    e, c_vw, c_va, c_pv, c_pw, c_pa = drag_transition(k, dt)
    got = np.array([[1, c_pv, c_pw, c_pa], [0, e, c_vw, c_va]])
    np.testing.assert_allclose(got, phi[:2], rtol=1e-9, atol=1e-12)


def test_drag_rates_and_terminal_descent():
    # seed eq. 1 and eq. 2 with the default sonde at sea level (rho 1.225, ICAO)
    rho = 1.225
    vt = DEFAULT_SONDE.descent_rate_ms(rho)
    kz = vertical_drag_rate_hz(DEFAULT_SONDE, rho, vt)
    assert kz * vt == pytest.approx(9.80665)            # drag balances gravity: kz = g/V
    k = drag_rate_hz(DEFAULT_SONDE, rho, vt)
    assert 1.0 / k == pytest.approx(DEFAULT_SONDE.response_time_s(rho))
    assert k / kz == pytest.approx(DEFAULT_SONDE.drag_area_ratio)
    assert drag_rate_hz(DEFAULT_SONDE, rho, vt, drag_scale=2.0) == pytest.approx(2 * k)
    # eq. 2 by hand: sqrt(1.76 x 9.80665 / (0.5 x 1.225 x 0.80 x 0.7854)) = 6.70 m/s
    # (test_sonde_params' hand value); kz = g / V at the terminal rate, scaled by c
    assert vt == pytest.approx(6.70, abs=0.01)
    assert vertical_drag_rate_hz(DEFAULT_SONDE, rho, vt, drag_scale=2.0) == pytest.approx(2 * kz)


def _spd(rng, n):
    m = rng.normal(size=(n, n))
    return m @ m.T + n * np.eye(n)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.integers(3, 6))
def test_kernels_match_dense_numpy(seed, n):
    rng = np.random.default_rng(seed)
    p = _spd(rng, n)
    q = _spd(rng, n) * 0.01
    f = rng.normal(size=(n, n)) * (rng.random((n, n)) < 0.5) + np.eye(n)
    xs = [rng.normal(size=n), rng.normal(size=n)]
    sparse = [[(j, float(f[i, j])) for j in range(n) if f[i, j] != 0.0] for i in range(n)]
    pp, xp = kalman.predict(p.tolist(), sparse, q.tolist(), [x.tolist() for x in xs])
    np.testing.assert_allclose(pp, f @ p @ f.T + q, rtol=1e-10, atol=1e-10)
    for x, y in zip(xp, xs, strict=True):
        np.testing.assert_allclose(x, f @ y, rtol=1e-10, atol=1e-10)
    # scalar measurement on two columns
    h = np.zeros(n)
    h[0], h[n - 1] = 1.0, 0.5
    hs = [(0, 1.0), (n - 1, 0.5)]
    r = 0.3
    zs = [1.0, -2.0]
    pl = [list(row) for row in pp]
    xl = [list(x) for x in xp]
    ph, s, ys = kalman.innovation(pl, hs, r, xl, zs)
    pn = np.array(pp)
    s_ref = h @ pn @ h + r
    k_ref = pn @ h / s_ref
    assert s == pytest.approx(s_ref)
    kalman.apply_update(pl, ph, s, xl, ys)
    np.testing.assert_allclose(pl, pn - np.outer(k_ref, k_ref) * s_ref, rtol=1e-9, atol=1e-9)
    for x, x0, z in zip(xl, xp, zs, strict=True):
        x0 = np.array(x0)
        np.testing.assert_allclose(x, x0 + k_ref * (z - h @ x0), rtol=1e-9, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2 ** 32 - 1))
def test_specialised_kernels_equal_the_general_ones_bit_for_bit(seed):
    # ground.wind.kalman: predict_drag5/predict_drag4/innovation_unit/updated are the general
    # predict/innovation/apply_update with the wind filter's sparse rows written out, the
    # same operations in the same order: equal, not just close
    rng = np.random.default_rng(seed)
    a, b, c, e, g, d, h, phi = (float(v) for v in rng.normal(size=8))
    q00, q01, q11, q22, q23, q33, q44 = (float(v) for v in rng.random(7))
    p5 = _spd(rng, 5).tolist()
    xs = [rng.normal(size=5).tolist(), rng.normal(size=5).tolist()]
    f5 = [[(0, 1.0), (1, a), (2, b), (3, c)], [(1, e), (2, g), (3, d)], [(2, 1.0), (3, h)],
          [(3, 1.0)], [(4, phi)]]
    q5 = [[q00, q01, 0.0, 0.0, 0.0], [q01, q11, 0.0, 0.0, 0.0], [0.0, 0.0, q22, q23, 0.0],
          [0.0, 0.0, q23, q33, 0.0], [0.0, 0.0, 0.0, 0.0, q44]]
    ref_p, ref_x = kalman.predict(p5, f5, q5, xs)
    got_p, got_x = kalman.predict_drag5(p5, a, b, c, e, g, d, h, phi, q00, q01, q11, q22, q23,
                                        q33, q44, xs)
    assert got_p == ref_p and got_x == ref_x
    p4 = _spd(rng, 4).tolist()
    f4 = [[(0, 1.0), (1, a), (3, c)], [(1, e), (3, d)], [(2, phi)], [(3, 1.0)]]
    q4 = [[q00, q01, 0.0, 0.0], [q01, q11, 0.0, 0.0], [0.0, 0.0, q22, 0.0],
          [0.0, 0.0, 0.0, q33]]
    assert kalman.predict_drag4(p4, a, c, e, d, phi, q00, q01, q11, q22, q33) \
        == kalman.predict(p4, f4, q4, [])[0]
    # measurements of one state (GPS velocity) and of a sum of two (position + its error)
    for p, cols, idx in ((ref_p, ref_x, (1,)), (ref_p, ref_x, (0, 4)), (p4, [xs[0][:4]], (0, 2))):
        zs = rng.normal(size=len(cols)).tolist()
        ref = kalman.innovation(p, [(i, 1.0) for i in idx], 0.3, cols, zs)
        got = kalman.innovation_unit(p, idx, 0.3, cols, zs)
        assert got == ref
        ph, s, ys = ref
        p_ref, x_ref = [row[:] for row in p], [x[:] for x in cols]
        kalman.apply_update(p_ref, ph, s, x_ref, ys)
        p_got, x_got = kalman.updated(p, ph, s, cols, ys)
        assert p_got == p_ref and x_got == x_ref


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 7))
def test_rts_smoother_is_the_gaussian_conditional(seed, n):
    # The Rauch-Tung-Striebel pass (ground.wind.smoother._rts) must give, for a linear
    # Gaussian state-space model, the mean and covariance of each state given *all* the
    # measurements. Reference: that conditional computed directly, by stacking the states'
    # joint prior covariance with the measurements and conditioning once (Gaussian
    # conditioning, e.g. Sarkka, "Bayesian Filtering and Smoothing", 2013, Thm A.1 and
    # ch. 8) - no recursion shared with the code under test.
    from ground.wind.smoother import _rts

    rng = np.random.default_rng(seed)
    d = 3
    x0 = rng.normal(size=d)
    p0 = np.diag(rng.uniform(0.5, 2.0, d))
    fs = [np.eye(d) + 0.3 * rng.normal(size=(d, d)) for _ in range(n)]
    qs = [np.diag(rng.uniform(0.05, 0.5, d)) for _ in range(n)]
    h = rng.normal(size=d)
    r = 0.2
    ys = rng.normal(size=n)
    # forward Kalman filter (textbook form) for the moments _rts takes
    xf, pf, xp, pp = [], [], [], []
    x, p = x0, p0
    for i in range(n):
        if i:
            x, p = fs[i] @ x, fs[i] @ p @ fs[i].T + qs[i]
        xp.append(x.copy())
        pp.append(p.copy())
        s = h @ p @ h + r
        k = p @ h / s
        x = x + k * (ys[i] - h @ x)
        p = p - np.outer(k, h @ p)
        xf.append(x.copy())
        pf.append(p.copy())
    xs, ps, _ = _rts(np.array(xf)[:, :, None], np.array(pf), np.array(xp)[:, :, None],
                     np.array(pp), np.array(fs))
    # batch: X = A w, w = (x_0 deviation, process noises), prior mean m
    a = np.zeros((n * d, n * d))
    cov_w = scipy.linalg.block_diag(p0, *qs[1:])
    m = np.zeros(n * d)
    mean = x0
    for i in range(n):
        if i:
            mean = fs[i] @ mean
        m[i * d:(i + 1) * d] = mean
        for j in range(i + 1):
            trans_ij = np.eye(d)
            for k_ in range(j + 1, i + 1):
                trans_ij = fs[k_] @ trans_ij
            a[i * d:(i + 1) * d, j * d:(j + 1) * d] = trans_ij
    cx = a @ cov_w @ a.T
    hh = np.kron(np.eye(n), h[None, :])
    sy = hh @ cx @ hh.T + r * np.eye(n)
    gain = cx @ hh.T @ np.linalg.inv(sy)
    mean_post = m + gain @ (ys - hh @ m)
    cov_post = cx - gain @ hh @ cx
    for i in range(n):
        sl = slice(i * d, (i + 1) * d)
        np.testing.assert_allclose(xs[i, :, 0], mean_post[sl], rtol=1e-7, atol=1e-8)
        np.testing.assert_allclose(ps[i], cov_post[sl, sl], rtol=1e-7, atol=1e-8)
