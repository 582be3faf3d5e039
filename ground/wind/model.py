"""The sonde's drag response (seed eq. 1) and its exact discretisation for the filters.

Horizontal, per axis (east or north), seed eq. 1 divided by the mass::

    dv/dt = -k (v - w),   k = 0.5 rho CDx Ax V / m   (1/s)

with V = |v - w| the 3-D airspeed (vertical wind neglected). Vertically::

    dvz/dt = -g - kz vz,  kz = 0.5 rho CDz Az V / m

so that at terminal descent ``kz = g / |vz|`` and, for the horizontal axes,
``k = (CDx Ax / CDz Az) g V / vz^2``: with the descent rate *measured*, k depends on the sonde
only through the drag-area ratio. The estimator uses this (a drag scale estimated from the
descent rate multiplies both k and kz; see :mod:`ground.wind.filter`).

Discretisation: over a step ``dt`` with k held constant and the wind moving at a constant rate
``a`` (``w(t) = w0 + a t``), the solution is exact::

    v(dt) = E v0 + (1 - E) w0 + a (dt - (1 - E)/k)
    p(dt) = p0 + v0 (1 - E)/k + w0 (dt - (1 - E)/k) + a (dt^2/2 - dt/k + (1 - E)/k^2)

with ``E = exp(-k dt)``. :func:`drag_transition` returns these coefficients, with series
expansions where ``k dt`` is small so no precision is lost to cancellation.
"""

from __future__ import annotations

import math

from ground.sonde import SondeParams


def drag_rate_hz(sonde: SondeParams, density_kgm3: float, airspeed_ms: float,
                 drag_scale: float = 1.0) -> float:
    """Horizontal drag rate k = drag_scale x 0.5 rho CDx Ax V / m (1/s), seed eq. 1."""
    return drag_scale * 0.5 * density_kgm3 * sonde.cdx_ax_m2 * airspeed_ms / sonde.mass_kg


def vertical_drag_rate_hz(sonde: SondeParams, density_kgm3: float, airspeed_ms: float,
                          drag_scale: float = 1.0) -> float:
    """Vertical drag rate kz = drag_scale x 0.5 rho CDz Az V / m (1/s), seed eq. 1."""
    return drag_scale * 0.5 * density_kgm3 * sonde.cdz_az_m2 * airspeed_ms / sonde.mass_kg


def drag_transition(k_hz: float, dt_s: float) -> tuple[float, float, float, float, float, float]:
    """Exact one-step coefficients of the drag response with a constant-rate wind.

    Returns ``(E, c_vw, c_va, c_pv, c_pw, c_pa)`` such that::

        v1 = E v0 + c_vw w0 + c_va a
        p1 = p0 + c_pv v0 + c_pw w0 + c_pa a

    (see the module docstring); ``k_hz`` >= 0, ``dt_s`` >= 0. For k -> 0 the sonde keeps its
    velocity (E = 1, c_pv = dt).
    """
    x = k_hz * dt_s
    e = math.exp(-x)
    if x < 1e-2:
        # series in x (truncation < 1e-14 relative): (1-E)/x, (x - (1-E))/x^2 and
        # (x^2/2 - x + 1 - E)/x^3 would lose digits to cancellation computed directly
        one_minus_e_over_x = 1.0 - x / 2 * (1.0 - x / 3 * (1.0 - x / 4 * (1.0 - x / 5)))
        g2 = 0.5 - x / 6.0 * (1.0 - x / 4 * (1.0 - x / 5 * (1.0 - x / 6)))
        g3 = 1.0 / 6.0 - x / 24.0 * (1.0 - x / 5 * (1.0 - x / 6 * (1.0 - x / 7)))
    else:
        one_minus_e = -math.expm1(-x)
        one_minus_e_over_x = one_minus_e / x
        g2 = (x - one_minus_e) / (x * x)
        g3 = (0.5 * x * x - x + one_minus_e) / (x * x * x)
    c_vw = -math.expm1(-x)  # 1 - E
    c_va = dt_s * x * g2            # dt - (1-E)/k
    c_pv = dt_s * one_minus_e_over_x  # (1-E)/k
    c_pw = dt_s * x * g2            # dt - (1-E)/k
    c_pa = dt_s * dt_s * x * g3     # dt^2/2 - dt/k + (1-E)/k^2
    return e, c_vw, c_va, c_pv, c_pw, c_pa
