"""The standard atmosphere, its fast table and the Reynolds number."""

from __future__ import annotations

import math

import numpy as np
import pytest

from physics.atmosphere import (
    TABLE_CACHE,
    AtmosphereTable,
    atmosphere,
    density_kgm3,
    reynolds_number,
    standard_table,
    viscosity_pas,
    write_table_cache,
)
from physics.errors import PhysicsError

# U.S. Standard Atmosphere 1976 (NOAA/NASA/USAF), Table I, geometric altitude: Z (m),
# T (K), p (Pa), rho (kg/m^3), mu (Pa s), a (m/s). ICAO Doc 7488 agrees below 32 km.
US1976 = [
    (0.0, 288.150, 1.01325e5, 1.2250, 1.7894e-5, 340.29),
    (5000.0, 255.676, 5.4048e4, 7.3643e-1, 1.6282e-5, 320.55),
    (10000.0, 223.252, 2.6500e4, 4.1351e-1, 1.4577e-5, 299.53),
    (11000.0, 216.774, 2.2700e4, 3.6480e-1, 1.4223e-5, 295.15),
    (20000.0, 216.650, 5.5293e3, 8.8910e-2, 1.4216e-5, 295.07),
]


@pytest.mark.parametrize(("z", "t", "p", "rho", "mu", "a"), US1976)
def test_matches_us1976_table(z: float, t: float, p: float, rho: float, mu: float,
                              a: float) -> None:
    atm = atmosphere(z)
    assert atm.temperature_k == pytest.approx(t, rel=2e-5)
    assert atm.pressure_pa == pytest.approx(p, rel=2e-4)
    assert atm.density_kgm3 == pytest.approx(rho, rel=2e-4)
    assert atm.viscosity_pas == pytest.approx(mu, rel=2e-4)
    assert atm.speed_of_sound_ms == pytest.approx(a, rel=1e-4)


def test_table_matches_ambiance_closely() -> None:
    # The table's own claim (module docstring): relative density error ~1e-6 up to 39 km.
    z = np.random.default_rng(3).uniform(-900.0, 39000.0, 5000)
    exact = atmosphere(z)
    table = standard_table()
    assert np.max(np.abs(table.density_kgm3(z) / exact.density_kgm3 - 1)) < 2e-6
    assert np.max(np.abs(table.viscosity_pas(z) / exact.viscosity_pas - 1)) < 1e-7
    assert np.allclose(density_kgm3(z), table.density_kgm3(z))
    assert np.allclose(viscosity_pas(z), table.viscosity_pas(z))


def test_linear_table_reproduces_lookup() -> None:
    table = standard_table()
    values, slope = table.linear_table("density")
    z = np.array([0.0, 1234.5, 7620.25])
    x = (z - table.alt_min_m) / table.step_m
    i = x.astype(int)
    assert np.allclose(values[i] + (x - i) * slope[i], table.density_kgm3(z), rtol=1e-12)
    with pytest.raises(PhysicsError, match="unknown atmosphere quantity"):
        table.linear_table("humidity")


def test_out_of_range_raises() -> None:
    with pytest.raises(PhysicsError, match="outside the standard atmosphere"):
        atmosphere(90000.0)
    with pytest.raises(PhysicsError):
        atmosphere(float("nan"))
    with pytest.raises(PhysicsError):
        AtmosphereTable(1000.0, 0.0)


def test_reynolds_number_seed_c9_values() -> None:
    # Seed, "Reynolds Number": C-9, d = 8 m, V = 8 m/s at 25,000 ft -> 2.2e6 and V = 7 m/s
    # at the surface -> 3.8e6. 25,000 ft = 7620 m.
    up = atmosphere(7620.0)
    sl = atmosphere(0.0)
    re_up = reynolds_number(up.density_kgm3, 8.0, 8.0, up.viscosity_pas)
    re_sl = reynolds_number(sl.density_kgm3, 7.0, 8.0, sl.viscosity_pas)
    assert re_up == pytest.approx(2.2e6, rel=0.05)
    assert re_sl == pytest.approx(3.8e6, rel=0.05)
    with pytest.raises(PhysicsError):
        reynolds_number(1.0, 1.0, 1.0, 0.0)


# --- the table cache tools/install.sh writes (physics.atmosphere.TABLE_CACHE) -------------------
QUANTITIES = ("density", "viscosity", "temperature", "pressure", "speed_of_sound")


def _same_values(a: AtmosphereTable, b: AtmosphereTable) -> bool:
    return all(np.array_equal(a.linear_table(q)[0], b.linear_table(q)[0]) for q in QUANTITIES)


def test_a_written_cache_gives_ambiances_values_exactly(tmp_path) -> None:
    path = write_table_cache(tmp_path / "isa.npz")
    cached = AtmosphereTable(cache=path)
    computed = AtmosphereTable()
    assert cached.source == "cache"
    assert computed.source == "ambiance (no cache)"
    assert _same_values(cached, computed)
    assert not list(tmp_path.glob("*.tmp*"))            # written through a renamed file


def test_a_cache_that_does_not_fit_is_not_used(tmp_path) -> None:
    path = write_table_cache(tmp_path / "isa.npz")
    with np.load(path) as z:
        doc = {k: z[k] for k in z.files}
    # another ambiance version wrote it
    np.savez(tmp_path / "old.npz", **{**doc, "ambiance_version": np.array("0.0.1")})
    t = AtmosphereTable(cache=tmp_path / "old.npz")
    assert t.source == "ambiance (cache written by ambiance 0.0.1)"
    # another grid
    assert AtmosphereTable(alt_min_m=0.0, cache=path).source.startswith(
        "ambiance (cache holds another grid")
    # truncated, garbage, missing
    (tmp_path / "cut.npz").write_bytes(path.read_bytes()[:5000])
    assert AtmosphereTable(cache=tmp_path / "cut.npz").source.startswith(
        "ambiance (cache unreadable")
    (tmp_path / "junk.npz").write_bytes(b"not a table")
    assert AtmosphereTable(cache=tmp_path / "junk.npz").source.startswith(
        "ambiance (cache unreadable")
    assert AtmosphereTable(cache=tmp_path / "none.npz").source == "ambiance (no cache)"
    for name in ("old", "cut", "junk", "none"):
        assert _same_values(AtmosphereTable(cache=tmp_path / f"{name}.npz"), AtmosphereTable())


def test_the_installed_cache_is_used_and_is_ambiances() -> None:
    # tools/install.sh writes it (the README's test command runs the install first): every
    # sonde and station start loads it instead of importing ambiance and scipy.optimize
    assert TABLE_CACHE.is_file(), f"{TABLE_CACHE} missing: run bash tools/install.sh --test"
    assert standard_table().source == "cache"
    assert _same_values(standard_table(), AtmosphereTable())


@pytest.mark.parametrize("z", [0.0, 5000.0, 10000.0, 11000.0, 20000.0])
def test_one_altitude_lookups_are_the_standard_atmosphere(z: float) -> None:
    # The table has a separate code path for a single Python float (the live filter, the
    # station's terminal rate, the emulator's temperature) that must give the same numbers as
    # the array path. Reference: US 1976 Table I (US1976 above) at the grid points and
    # ambiance between them; a one-cell (1 m) index slip moves density by ~1e-4 relative.
    table = standard_table()
    row = dict(zip(("z", "t", "p", "rho", "mu", "a"),
                   next(r for r in US1976 if r[0] == z), strict=True))
    for alt in (z, int(z), np.float64(z)):
        assert float(table.density_kgm3(alt)) == pytest.approx(row["rho"], rel=2e-4)
        assert float(table.temperature_k(alt)) == pytest.approx(row["t"], rel=2e-5)
        assert float(table.pressure_pa(alt)) == pytest.approx(row["p"], rel=2e-4)
    for alt in (z + 0.25, z + 123.75):
        exact = atmosphere(alt)
        for got, want in ((table.density_kgm3(alt), exact.density_kgm3),
                          (table.temperature_k(alt), exact.temperature_k),
                          (table.pressure_pa(alt), exact.pressure_pa)):
            assert float(got) == pytest.approx(float(want), rel=2e-6)
        assert float(table.density_kgm3(alt)) == float(table.density_kgm3(np.array([alt]))[0])


def test_a_nan_altitude_looks_up_nan_and_spoils_no_other() -> None:
    # np.interp's rule: NaN in, NaN out, the other altitudes untouched (it once raised
    # IndexError: NaN cast to an index)
    table = standard_table()
    assert math.isnan(float(table.density_kgm3(math.nan)))
    got = table.density_kgm3(np.array([0.0, math.nan, 11000.0]))
    assert math.isnan(got[1])
    assert got[0] == pytest.approx(1.225, rel=2e-4)                  # US 1976 Table I
    assert got[2] == pytest.approx(0.36480, rel=2e-4)                 # geometric 11 km
    assert math.isnan(float(table.temperature_k(np.float64(math.nan))))
