"""Standard atmosphere (ICAO 1993 = US 1976 below 32 km) with viscosity, and Reynolds number.

The values come from ``ambiance`` (a maintained implementation of the ICAO standard
atmosphere, Doc 7488/3), which takes *geometric* altitude above mean sea level in metres and is
valid from -5,004 m to 81,020 m. ``ambiance`` costs about 0.4 ms a call whatever the array size,
far too slow inside an integrator that calls it 10^5 times, so hot loops use
:class:`AtmosphereTable`: the same values tabulated once on a 1 m grid and interpolated
linearly (worst relative error in density about 1.3e-6 up to 39 km, see ``tests/physics``).

Importing ambiance costs about 0.4 s (it imports scipy.optimize), which every start of
``chutewind sonde`` and ``chutewind ground`` would pay for the shared table alone. So
``tools/install.sh`` stores that table, as ambiance computed it, in :data:`TABLE_CACHE`
(:func:`write_table_cache`); :func:`standard_table` loads it (10 ms) when it was written by the
installed ambiance version for the same grid, and otherwise computes it. The cache is a copy,
never a second model: ``tests/physics`` checks that it equals ambiance's values exactly.

All functions are vectorised: scalars in give 0-d arrays out, arrays in give arrays of the same
shape. Units are SI: kg/m^3, K, Pa, Pa s, m/s.
"""

from __future__ import annotations

import functools
import os
import zipfile
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.errors import PhysicsError

#: Validity range of the ICAO standard atmosphere as implemented by ambiance (geometric, m).
ALT_MIN_M = -5004.0
ALT_MAX_M = 81020.0
#: The default table as ambiance computed it, written by tools/install.sh (not in git).
TABLE_CACHE = Path(__file__).with_name("_isa_table.npz")
_QUANTITIES = ("density", "viscosity", "temperature", "pressure", "speed_of_sound")


class Atmosphere(NamedTuple):
    """Atmospheric state at geometric altitudes MSL (arrays of the input's shape)."""

    density_kgm3: NDArray[np.float64]
    temperature_k: NDArray[np.float64]
    pressure_pa: NDArray[np.float64]
    viscosity_pas: NDArray[np.float64]
    speed_of_sound_ms: NDArray[np.float64]


def _check_range(alt_m: NDArray[np.float64]) -> None:
    if alt_m.size and (not np.all(np.isfinite(alt_m)) or alt_m.min() < ALT_MIN_M
                       or alt_m.max() > ALT_MAX_M):
        bad = alt_m[~np.isfinite(alt_m) | (alt_m < ALT_MIN_M) | (alt_m > ALT_MAX_M)]
        raise PhysicsError(
            f"altitude {float(bad.flat[0])!r} m is outside the standard atmosphere "
            f"({ALT_MIN_M:.0f} to {ALT_MAX_M:.0f} m MSL)",
            value=float(bad.flat[0]),
        )


def atmosphere(alt_msl_m: ArrayLike) -> Atmosphere:
    """ICAO standard atmosphere at geometric altitude(s) ``alt_msl_m`` (m MSL), via ambiance.

    Raises :class:`PhysicsError` outside -5,004 to 81,020 m or for non-finite input.
    """
    import ambiance  # imported here: it pulls scipy (0.4 s) and is only needed off hot paths

    alt = np.asarray(alt_msl_m, dtype=float)
    _check_range(alt)
    flat = np.atleast_1d(alt).ravel()
    atm = ambiance.Atmosphere(flat)

    def shaped(values: ArrayLike) -> NDArray[np.float64]:
        return np.asarray(values, dtype=float).reshape(alt.shape)

    return Atmosphere(
        density_kgm3=shaped(atm.density),
        temperature_k=shaped(atm.temperature),
        pressure_pa=shaped(atm.pressure),
        viscosity_pas=shaped(atm.dynamic_viscosity),
        speed_of_sound_ms=shaped(atm.speed_of_sound),
    )


def reynolds_number(
    density_kgm3: ArrayLike, speed_ms: ArrayLike, length_m: ArrayLike, viscosity_pas: ArrayLike
) -> NDArray[np.float64]:
    """Reynolds number ``rho V d / mu`` (dimensionless); seed report, 'Reynolds Number'."""
    rho = np.asarray(density_kgm3, dtype=float)
    mu = np.asarray(viscosity_pas, dtype=float)
    if np.any(mu <= 0):
        raise PhysicsError("viscosity must be positive", value=mu)
    return rho * np.asarray(speed_ms, dtype=float) * np.asarray(length_m, dtype=float) / mu


class AtmosphereTable:
    """The standard atmosphere tabulated on a uniform grid, for hot loops.

    Lookups are linear interpolation by direct indexing (no search), about 20x cheaper than
    ``np.interp`` and 10^3x cheaper than calling ambiance. Altitudes outside the table are
    clamped to its ends (the integrators never go there: they stop at the ground); a NaN
    altitude gives NaN.
    """

    def __init__(self, alt_min_m: float = -1000.0, alt_max_m: float = 40000.0,
                 step_m: float = 1.0, *, cache: str | os.PathLike | None = None) -> None:
        if not (ALT_MIN_M <= alt_min_m < alt_max_m <= ALT_MAX_M) or step_m <= 0:
            raise PhysicsError(
                f"bad atmosphere table range {alt_min_m}..{alt_max_m} m step {step_m} m"
            )
        self.alt_min_m = float(alt_min_m)
        self.step_m = float(step_m)
        self.alt_m = np.arange(alt_min_m, alt_max_m + 0.5 * step_m, step_m)
        values, why = (None, "no cache") if cache is None else _load_cache(cache, self.alt_m)
        #: where the values came from: "cache" or "ambiance (<why the cache was not used>)"
        self.source = "cache" if values is not None else f"ambiance ({why})"
        if values is None:
            values = _ambiance_values(self.alt_m)
        (self._density, self._viscosity, self._temperature, self._pressure,
         self._sound) = (values[q] for q in _QUANTITIES)
        self._last = len(self.alt_m) - 2

    def _index(self, alt_msl_m: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
        if isinstance(alt_msl_m, float | int) and alt_msl_m == alt_msl_m:  # not NaN
            # one altitude (a live filter's step): the same arithmetic without numpy's
            # per-call overhead on a scalar (about 20x cheaper), the same float64 results
            xs = min(max((alt_msl_m - self.alt_min_m) / self.step_m, 0.0), self._last + 1.0)
            i_s = min(int(xs), self._last)
            return i_s, xs - i_s  # type: ignore[return-value]
        x = (np.asarray(alt_msl_m, dtype=float) - self.alt_min_m) / self.step_m
        nan = np.isnan(x)
        x = np.clip(np.where(nan, 0.0, x), 0.0, self._last + 1.0)
        i = np.minimum(x.astype(np.intp), self._last)
        # a NaN altitude looks up NaN (its weight NaN), as np.interp would
        return i, np.where(nan, np.nan, x - i)

    def _lookup(self, table: NDArray[np.float64], alt_msl_m: ArrayLike) -> NDArray[np.float64]:
        i, f = self._index(alt_msl_m)
        lo = table[i]
        return lo + f * (table[i + 1] - lo)

    def linear_table(self, quantity: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(values, slope per cell) of ``quantity`` on the grid, for inlined hot-loop lookups.

        ``quantity`` is one of density, viscosity, temperature, pressure, speed_of_sound.
        With ``x = (alt - alt_min_m) / step_m``, ``i = int(x)``, ``f = x - i`` the value is
        ``values[i] + f * slope[i]`` (the caller keeps ``alt`` inside the table). Read-only.
        """
        tables = {"density": self._density, "viscosity": self._viscosity,
                  "temperature": self._temperature, "pressure": self._pressure,
                  "speed_of_sound": self._sound}
        if quantity not in tables:
            raise PhysicsError(f"unknown atmosphere quantity {quantity!r}; "
                               f"known: {', '.join(tables)}")
        values = tables[quantity]
        slope = np.append(np.diff(values), 0.0)
        values = values.copy()
        values.setflags(write=False)
        slope.setflags(write=False)
        return values, slope

    def density_kgm3(self, alt_msl_m: ArrayLike) -> NDArray[np.float64]:
        """Air density (kg/m^3) at geometric altitude MSL (m)."""
        return self._lookup(self._density, alt_msl_m)

    def viscosity_pas(self, alt_msl_m: ArrayLike) -> NDArray[np.float64]:
        """Dynamic viscosity (Pa s), Sutherland's law as in the standard."""
        return self._lookup(self._viscosity, alt_msl_m)

    def temperature_k(self, alt_msl_m: ArrayLike) -> NDArray[np.float64]:
        """Temperature (K)."""
        return self._lookup(self._temperature, alt_msl_m)

    def pressure_pa(self, alt_msl_m: ArrayLike) -> NDArray[np.float64]:
        """Static pressure (Pa)."""
        return self._lookup(self._pressure, alt_msl_m)

    def speed_of_sound_ms(self, alt_msl_m: ArrayLike) -> NDArray[np.float64]:
        """Speed of sound (m/s)."""
        return self._lookup(self._sound, alt_msl_m)


def _ambiance_version() -> str:
    from importlib.metadata import version

    return version("ambiance")


def _ambiance_values(alt_m: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    atm = atmosphere(alt_m)
    return dict(zip(_QUANTITIES, (atm.density_kgm3, atm.viscosity_pas, atm.temperature_k,
                                  atm.pressure_pa, atm.speed_of_sound_ms), strict=True))


def _load_cache(path: str | os.PathLike, alt_m: NDArray[np.float64]
                ) -> tuple[dict[str, NDArray[np.float64]] | None, str]:
    """The cached values for grid ``alt_m``, or (None, why not)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["ambiance_version"]) != _ambiance_version():
                return None, f"cache written by ambiance {z['ambiance_version']}"
            if not np.array_equal(z["alt_m"], alt_m):
                return None, "cache holds another grid"
            values = {q: np.array(z[q], dtype=np.float64) for q in _QUANTITIES}
    except FileNotFoundError:
        return None, "no cache"
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        # unreadable, truncated, or not ours
        return None, f"cache unreadable: {exc}"
    if any(v.shape != alt_m.shape for v in values.values()):
        return None, "cache arrays have the wrong shape"
    return values, ""


def write_table_cache(path: str | os.PathLike = TABLE_CACHE) -> Path:
    """Compute the default table with ambiance and store it in ``path`` (atomically: a
    temporary file renamed). Run by tools/install.sh; returns the path."""
    table = AtmosphereTable()
    out = Path(path)
    tmp = out.with_name(out.name + ".tmp.npz")
    np.savez(tmp, ambiance_version=np.array(_ambiance_version()), alt_m=table.alt_m,
             **{q: table.linear_table(q)[0] for q in _QUANTITIES})
    os.replace(tmp, out)
    return out


@functools.cache
def standard_table() -> AtmosphereTable:
    """The shared default table (-1 km to 40 km, 1 m), built on first use: from
    :data:`TABLE_CACHE` when tools/install.sh wrote it (10 ms), else by ambiance (0.4 s)."""
    return AtmosphereTable(cache=TABLE_CACHE)


def density_kgm3(alt_msl_m: ArrayLike) -> NDArray[np.float64]:
    """Standard-atmosphere density (kg/m^3) at geometric altitude MSL (m), tabulated."""
    return standard_table().density_kgm3(alt_msl_m)


def viscosity_pas(alt_msl_m: ArrayLike) -> NDArray[np.float64]:
    """Standard-atmosphere dynamic viscosity (Pa s) at geometric altitude MSL (m), tabulated."""
    return standard_table().viscosity_pas(alt_msl_m)
