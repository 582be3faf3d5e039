"""Indicated / calibrated airspeed <-> true airspeed through the standard atmosphere.

The aircraft's airspeed indicator measures the impact pressure ``qc = pt - p``; its dial is
calibrated so that CAS = TAS at ISA sea level (``p0 = 101,325 Pa``, ``a0 = 340.294 m/s``).
For subsonic compressible flow (isentropic, gamma = 1.4), with ``a`` and ``p`` the speed of
sound and static pressure at the aircraft's altitude:

    qc  = p0 * ((1 + 0.2 (CAS/a0)^2)^3.5 - 1)
    M   = sqrt(5 ((qc/p + 1)^(2/7) - 1))
    TAS = M a

(e.g. US Standard Atmosphere 1976 / ICAO Doc 7488 for p and a; the relations are the
St-Venant isentropic pitot formulae used by every air-data computer). We treat IAS = CAS: no
instrument or position error is modelled, so ``airspeed_kias`` here means calibrated knots.
Valid below Mach 1 (above it a normal shock stands in front of the pitot tube): supersonic
results raise :class:`PhysicsError`. All functions are vectorised (numpy broadcasting).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.atmosphere import atmosphere, standard_table
from physics.errors import PhysicsError
from physics.units import KT_MS

#: ISA sea-level static pressure (Pa) and speed of sound (m/s), ICAO Doc 7488.
P0_PA = 101325.0
A0_MS = 340.294


def _state(alt_msl_m: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Static pressure (Pa) and speed of sound (m/s): from the shared 1 m table inside its
    range (relative error about 1e-6: 1e-4 m/s of TAS; and no 0.4 s ambiance import for
    the sonde's one release airspeed), else from ambiance."""
    z = np.asarray(alt_msl_m, dtype=float)
    tab = standard_table()
    if z.size and np.all(np.isfinite(z)) and tab.alt_m[0] <= z.min() \
            and z.max() <= tab.alt_m[-1]:
        return tab.pressure_pa(z), tab.speed_of_sound_ms(z)
    atm = atmosphere(z)
    return atm.pressure_pa, atm.speed_of_sound_ms


def _pow_minus_one(x: NDArray[np.float64], k: float) -> NDArray[np.float64]:
    """(1 + x)^k - 1 without cancellation at small x."""
    return np.expm1(k * np.log1p(x))


def _check_speed(speed: NDArray[np.float64], what: str) -> None:
    if not np.all(np.isfinite(speed)) or np.any(speed < 0):
        bad = speed[~np.isfinite(speed) | (speed < 0)].flat[0]
        raise PhysicsError(f"{what} must be finite and >= 0, got {float(bad)!r}", value=float(bad))


def tas_from_cas(cas_ms: ArrayLike, alt_msl_m: ArrayLike) -> NDArray[np.float64]:
    """True airspeed (m/s) from calibrated airspeed (m/s) at geometric altitude MSL (m)."""
    cas = np.asarray(cas_ms, dtype=float)
    _check_speed(cas, "calibrated airspeed")
    p, a = _state(alt_msl_m)
    qc = P0_PA * _pow_minus_one(0.2 * (cas / A0_MS) ** 2, 3.5)
    mach = np.sqrt(5.0 * _pow_minus_one(qc / p, 2.0 / 7.0))
    if np.any(mach >= 1.0):
        raise PhysicsError(
            f"airspeed is supersonic at that altitude (Mach {float(np.max(mach)):.2f}); "
            "the subsonic CAS/TAS relation does not apply",
            value=float(np.max(mach)),
        )
    return mach * a


def cas_from_tas(tas_ms: ArrayLike, alt_msl_m: ArrayLike) -> NDArray[np.float64]:
    """Calibrated airspeed (m/s) from true airspeed (m/s) at geometric altitude MSL (m)."""
    tas = np.asarray(tas_ms, dtype=float)
    _check_speed(tas, "true airspeed")
    p, a = _state(alt_msl_m)
    mach = tas / a
    if np.any(mach >= 1.0):
        raise PhysicsError(
            f"true airspeed is supersonic (Mach {float(np.max(mach)):.2f})",
            value=float(np.max(mach)),
        )
    qc = p * _pow_minus_one(0.2 * mach**2, 3.5)
    return A0_MS * np.sqrt(5.0 * _pow_minus_one(qc / P0_PA, 2.0 / 7.0))


def tas_from_kias(airspeed_kias: ArrayLike, alt_msl_m: ArrayLike) -> NDArray[np.float64]:
    """True airspeed (m/s) from indicated airspeed (knots, taken as calibrated) at altitude (m)."""
    return tas_from_cas(np.asarray(airspeed_kias, dtype=float) * KT_MS, alt_msl_m)


def kias_from_tas(tas_ms: ArrayLike, alt_msl_m: ArrayLike) -> NDArray[np.float64]:
    """Indicated airspeed (knots, = calibrated) from true airspeed (m/s) at altitude MSL (m)."""
    return cas_from_tas(tas_ms, alt_msl_m) / KT_MS
