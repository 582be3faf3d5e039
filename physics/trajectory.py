"""Vectorised point-mass parachute trajectories (the seed's equations of motion, eq. 1, in 3-D).

Frame and units: local ENU metres about a named reference (the release reference point), the
third component being altitude MSL (m); velocities m/s in the same axes; time s. Arrays of
members have shape (N, 3). Wind vectors are where the air moves *toward* (physics.wind).

Equations (seed, "Diameter of Scale Model Parachute", eq. 1, with the y axis added)::

    dv_z/dt = -0.5 rho CDz Az V v_z / m - g
    dv_h/dt = -0.5 rho CDx Ax V (v_h - W(z, t)) / m
    V       = |v - (W, 0)|  (the full 3-D airspeed)

rho from the ICAO standard atmosphere (a tabulated :class:`~physics.atmosphere.AtmosphereTable`
in the loop), g = 9.80665 m/s^2, constant. The point-mass model ignores payload/canopy relative
motion, opening dynamics (the canopy is taken as open at release, as in the seed's code) and
vertical air motion.

Integrator (:func:`step`)
-------------------------
Explicit midpoint (2nd-order Runge-Kutta) in which the air (density and wind) is sampled once
per step, at the half-step altitude ``z + v_z dt/2`` and time ``t + dt/2``: one atmosphere and
one wind lookup per step, two drag evaluations. Sampling the air at the half step instead of
at each stage changes the stage-1 slope by O(dt), which enters the update multiplied by dt, so
the scheme stays second order. Quadratic drag is stiff right after release (the linearised
rate ``2 rho V 0.5 CD A / m`` reaches 20-30 1/s at aircraft speed): a step whose rate times dt
exceeds :data:`STIFF_LIMIT` is split into equal substeps, so the step is stable and accurate
at any dt. At dt = 0.1 s the impact of a 25,000 ft C-9 descent agrees with a tight-tolerance
solve_ivp reference to centimetres (benchmarks/bench_trajectory.py; tests/physics).

Ground crossing: the step that takes a member to or below its ground elevation is interpolated
with the cubic Hermite polynomial of its end positions and velocities (Newton on the altitude),
giving the impact time, position and velocity; landed members stop (frozen at the ground) and
drop out of the computation while the others continue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.airspeed import tas_from_kias
from physics.atmosphere import AtmosphereTable, standard_table
from physics.canopy import RE_CRIT, RE_EXPONENT, RE_FLOOR, Canopy
from physics.errors import PhysicsError
from physics.units import G0_MS2
from physics.wind import WindField, components_of

#: Largest (linearised drag rate x dt) taken in one explicit-midpoint substep.
STIFF_LIMIT = 0.5
#: Default longest flight (s) simulated before members are reported as not landed.
T_MAX_S = 7200.0
#: Members must stay this far (m) inside the atmosphere table's range.
_TABLE_MARGIN_M = 200.0
#: Landed members are dropped from the arrays at most this late (s; batching, see fly_from).
_MAX_PENDING_S = 2.0

Float = float | NDArray[np.float64]


def _as_param(name: str, value: ArrayLike, *, allow_none: bool = False) -> Any:
    if value is None:
        if allow_none:
            return None
        raise PhysicsError(f"{name} is required")
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1:
        raise PhysicsError(f"{name} must be a number or a 1-D array, got shape {arr.shape}")
    if arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        bad = arr[~np.isfinite(arr) | (arr <= 0)] if arr.size else arr
        shown = float(bad.flat[0]) if bad.size else value
        raise PhysicsError(f"{name} must be finite and > 0, got {shown!r}", value=shown)
    if arr.ndim == 0:
        return float(arr)
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class DescentBody:
    """A parachute/payload system as a point mass (SI). Each field a float or an (N,) array.

    ``area_vertical_m2`` is the vertical drag reference area Az, ``area_horizontal_m2`` the
    horizontal one Ax. When ``re_length_m`` (the canopy diameter) is set, the vertical CD
    follows :func:`physics.canopy.cd_flat_circular` at the instantaneous Reynolds number
    ``rho V re_length / mu`` with ``cd_vertical`` as its high-Reynolds value.
    Invalid values (<= 0, non-finite, arrays of different lengths) raise PhysicsError.
    """

    mass_kg: Float
    cd_vertical: Float
    area_vertical_m2: Float
    cd_horizontal: Float
    area_horizontal_m2: Float
    re_length_m: Float | None = None

    def __post_init__(self) -> None:
        lengths = set()
        for name in ("mass_kg", "cd_vertical", "area_vertical_m2", "cd_horizontal",
                     "area_horizontal_m2", "re_length_m"):
            value = _as_param(name, getattr(self, name), allow_none=name == "re_length_m")
            object.__setattr__(self, name, value)
            if isinstance(value, np.ndarray):
                lengths.add(value.size)
        if len(lengths) > 1:
            raise PhysicsError(f"descent body arrays have different lengths {sorted(lengths)}")

    @classmethod
    def from_canopy(cls, canopy: Canopy, mass_kg: Float, *, reynolds_drag: bool = False
                    ) -> DescentBody:
        """The body of ``canopy`` carrying total mass ``mass_kg`` (kg, float or (N,))."""
        return cls(mass_kg=mass_kg, cd_vertical=canopy.cd_vertical,
                   area_vertical_m2=canopy.reference_area_m2,
                   cd_horizontal=canopy.cd_horizontal,
                   area_horizontal_m2=canopy.horizontal_area_m2,  # type: ignore[arg-type]
                   re_length_m=canopy.diameter_m if reynolds_drag else None)

    @property
    def n_members(self) -> int | None:
        """The ensemble size the arrays imply, or None if every field is a float."""
        for name in ("mass_kg", "cd_vertical", "area_vertical_m2", "cd_horizontal",
                     "area_horizontal_m2", "re_length_m"):
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                return int(value.size)
        return None

    def drag_factors(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                            NDArray[np.float64] | None]:
        """(kz, kx, re_length) as (n,) arrays: k = 0.5 CD A / m (m^2/kg), drag accel = k rho V v."""
        size = self.n_members
        if size is not None and size != n:
            raise PhysicsError(f"descent body has {size} members, asked for {n}")
        kz = np.broadcast_to(0.5 * np.asarray(self.cd_vertical) * self.area_vertical_m2
                             / self.mass_kg, (n,)).astype(float)
        kx = np.broadcast_to(0.5 * np.asarray(self.cd_horizontal) * self.area_horizontal_m2
                             / self.mass_kg, (n,)).astype(float)
        rl = (None if self.re_length_m is None
              else np.broadcast_to(np.asarray(self.re_length_m, dtype=float), (n,)).astype(float))
        return kz, kx, rl


@dataclass(frozen=True)
class Release:
    """Where and how the payload leaves the aircraft.

    ``alt_msl_m`` geometric altitude MSL (m); ``heading_deg`` the aircraft's true heading
    (compass, 0 = north, 90 = east); its speed through the air as ``airspeed_kias`` (indicated
    = calibrated knots, converted through the standard atmosphere, physics.airspeed) or
    ``tas_ms`` (true airspeed, m/s), or neither for a release at zero airspeed (the payload
    then starts moving with the wind). ``east_m``/``north_m`` the release point in the ENU
    frame, ``t_s`` the release time (s; time-varying winds use it). Every field but ``t_s`` may
    also be an (N,) array (an ensemble of releases).
    """

    alt_msl_m: Float
    heading_deg: Float = 0.0
    airspeed_kias: Float | None = None
    tas_ms: Float | None = None
    east_m: Float = 0.0
    north_m: Float = 0.0
    t_s: float = 0.0

    def __post_init__(self) -> None:
        if self.airspeed_kias is not None and self.tas_ms is not None:
            raise PhysicsError("give the release airspeed as KIAS or as TAS, not both")
        for name in ("alt_msl_m", "heading_deg", "airspeed_kias", "tas_ms", "east_m",
                     "north_m", "t_s"):
            value = getattr(self, name)
            if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=float))):
                raise PhysicsError(f"release {name} must be finite, got {value!r}", value=value)
        for name in ("airspeed_kias", "tas_ms"):
            value = getattr(self, name)
            if value is not None and np.any(np.asarray(value, dtype=float) < 0):
                raise PhysicsError(f"release {name} must be >= 0, got {value!r}", value=value)

    @classmethod
    def from_agl(cls, alt_agl_m: Float, ground_msl_m: Float, **kwargs: Any) -> Release:
        """A release ``alt_agl_m`` above ground elevation ``ground_msl_m`` (both m)."""
        return cls(alt_msl_m=np.asarray(alt_agl_m) + np.asarray(ground_msl_m), **kwargs)

    def true_airspeed_ms(self) -> NDArray[np.float64]:
        """The aircraft's true airspeed at release (m/s)."""
        if self.tas_ms is not None:
            return np.asarray(self.tas_ms, dtype=float)
        if self.airspeed_kias is not None:
            return tas_from_kias(self.airspeed_kias, self.alt_msl_m)
        return np.zeros(np.shape(self.alt_msl_m))

    def initial_state(self, wind: WindField, n: int = 1
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(pos (n,3), vel (n,3)) at release.

        The payload leaves with the aircraft's ground velocity: the true airspeed along the
        heading plus the wind at release altitude and time; its vertical velocity is zero
        (level flight, no ejection impulse).
        """
        alt = np.broadcast_to(np.asarray(self.alt_msl_m, dtype=float), (n,))
        pos = np.empty((n, 3))
        pos[:, 0] = self.east_m
        pos[:, 1] = self.north_m
        pos[:, 2] = alt
        tas = np.broadcast_to(self.true_airspeed_ms(), (n,))
        hdg = np.radians(np.broadcast_to(np.asarray(self.heading_deg, dtype=float), (n,)))
        we, wn = components_of(wind, alt.copy(), self.t_s)
        vel = np.zeros((n, 3))
        vel[:, 0] = tas * np.sin(hdg) + we
        vel[:, 1] = tas * np.cos(hdg) + wn
        return pos, vel


@dataclass
class Trajectory:
    """The result of :func:`simulate` / :func:`fly_from`.

    ``t_s`` (T,) the recorded times; ``pos_m`` / ``vel_ms`` (T, N, 3) the recorded states
    (landed members frozen at their impact point with zero velocity; empty (0, N, 3) when
    recording was off); ``impact_t_s`` (N,), ``impact_pos_m`` (N, 3), ``impact_vel_ms`` (N, 3)
    the interpolated ground crossing (NaN for members that had not landed by ``t_max_s``);
    ``landed`` (N,) bool; ``ground_msl_m`` (N,) the ground elevation each member flew to.
    """

    t_s: NDArray[np.float64]
    pos_m: NDArray[np.float64]
    vel_ms: NDArray[np.float64]
    impact_t_s: NDArray[np.float64]
    impact_pos_m: NDArray[np.float64]
    impact_vel_ms: NDArray[np.float64]
    landed: NDArray[np.bool_]
    ground_msl_m: NDArray[np.float64]

    @property
    def n_members(self) -> int:
        """N, the ensemble size."""
        return int(self.landed.size)


class _Kernel:
    """The per-step arithmetic on (3, K) state arrays for the K members still flying."""

    def __init__(self, body: DescentBody, wind: WindField, atm: AtmosphereTable, n: int,
                 stiff_limit: float = STIFF_LIMIT):
        self.kz, self.kx, self.re_len = body.drag_factors(n)
        self.stiff_limit = float(stiff_limit)
        self.atm = atm
        self.z0 = atm.alt_min_m
        self.inv_step = 1.0 / atm.step_m
        self.rho_tab, self.rho_slope = atm.linear_table("density")
        if self.re_len is not None:
            self.mu_tab, self.mu_slope = atm.linear_table("viscosity")
        fast = getattr(wind, "components", None)
        self.wind = fast if fast is not None else (lambda z, t: components_of(wind, z, t))
        self._update_stiffness()

    def _update_stiffness(self) -> None:
        # The linearised rate of quadratic drag along the airspeed is 2 k rho V.
        self.k2max = 2.0 * float(max(self.kz.max(initial=0.0), self.kx.max(initial=0.0)))
        self.k3 = np.stack([self.kx, self.kx, self.kz])
        self._k3_h = math.nan  # k3 x dt/2 and k3 x dt, cached for the current dt
        self._k3_half = self._k3_full = self.k3

    def keep(self, mask: NDArray[np.bool_]) -> None:
        """Drop the members where ``mask`` is False (they landed)."""
        self.kz = self.kz[mask]
        self.kx = self.kx[mask]
        if self.re_len is not None:
            self.re_len = self.re_len[mask]
        self._update_stiffness()

    def check_altitudes(self, z: NDArray[np.float64], what: str) -> None:
        lo = self.atm.alt_min_m + _TABLE_MARGIN_M
        hi = float(self.atm.alt_m[-1]) - _TABLE_MARGIN_M
        if z.size and (not np.all(np.isfinite(z)) or z.min() < lo or z.max() > hi):
            bad = z[~np.isfinite(z) | (z < lo) | (z > hi)]
            raise PhysicsError(
                f"{what} {float(bad.flat[0]):.1f} m MSL is outside the atmosphere model "
                f"({lo:.0f} to {hi:.0f} m)", value=float(bad.flat[0]))

    def air(self, z: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.intp],
                                                   NDArray[np.float64]]:
        x = z - self.z0
        if self.inv_step != 1.0:
            x *= self.inv_step
        i = x.astype(np.intp)
        f = x - i
        rho = self.rho_tab.take(i)
        rho += f * self.rho_slope.take(i)
        return rho, i, f

    def kz_eff(self, s: NDArray[np.float64], rho: NDArray[np.float64],
               i: NDArray[np.intp], f: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.re_len is None:
            return self.kz
        mu = self.mu_tab.take(i)
        mu += f * self.mu_slope.take(i)
        re = rho * s * self.re_len / mu
        ratio = np.clip(re, RE_FLOOR, RE_CRIT) * (1.0 / RE_CRIT)
        return self.kz * ratio**RE_EXPONENT

    def advance(self, P: NDArray[np.float64], V: NDArray[np.float64], t: float, h: float
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One step of length h (s) from (P, V) (3, K) at time t: new (P, V) as new arrays.

        With the air sampled once (W, rho at the half-step altitude), the airspeed at the
        midpoint is R2 = R1 - dt/2 a1 (no second wind lookup), and positions advance with
        the midpoint ground velocity R2 + W. One member (K = 1: a sonde's prediction, the
        CARP's solver, a truth flight) goes through :meth:`advance_one`, the same arithmetic
        on floats (numpy's per-call cost was 5 times the step's).
        """
        if P.shape[1] == 1:
            p, v = self.advance_one(P[:, 0].tolist(), V[:, 0].tolist(), t, h)
            return np.array(p).reshape(3, 1), np.array(v).reshape(3, 1)
        zm = P[2] + (0.5 * h) * V[2]
        rho, i, f = self.air(zm)
        we, wn = self.wind(zm, t + 0.5 * h)
        R = np.empty_like(V)
        np.subtract(V[0], we, out=R[0])
        np.subtract(V[1], wn, out=R[1])
        R[2] = V[2]
        s = np.sqrt(np.einsum("ij,ij->j", R, R))
        c = rho * s
        if c.size:
            n_sub = self._substeps(float(c.max()), h)
            if n_sub:
                hs = h / n_sub
                for k in range(n_sub):
                    P, V = self.advance(P, V, t + k * hs, hs)
                return P, V
        if h != self._k3_h:
            self._k3_h, self._k3_half, self._k3_full = h, self.k3 * (0.5 * h), self.k3 * h
        D = self._k3_half * c
        if self.re_len is not None:
            D[2] = self.kz_eff(s, rho, i, f) * c * (0.5 * h)
        D *= R
        R -= D  # now the midpoint airspeed R2
        R[2] -= 0.5 * h * G0_MS2
        s = np.sqrt(np.einsum("ij,ij->j", R, R))
        c = rho * s
        D = self._k3_full * c
        if self.re_len is not None:
            D[2] = self.kz_eff(s, rho, i, f) * c * h
        D *= R
        Vn = V - D
        Vn[2] -= h * G0_MS2
        Pn = R * h
        Pn += P
        Pn[0] += h * we
        Pn[1] += h * wn
        return Pn, Vn

    def _substeps(self, c_max: float, h: float) -> int:
        """How many substeps a step of ``h`` s takes when its largest ``rho V`` is ``c_max``
        (the linearised drag rate times the step over the stiff limit); 0: none."""
        stiff = c_max * self.k2max * h
        return math.ceil(stiff / self.stiff_limit) if stiff > self.stiff_limit else 0

    def advance_one(self, p: list[float], v: list[float], t: float, h: float
                    ) -> tuple[list[float], list[float]]:
        """:meth:`advance` of one member, state and result as [east, north, up] floats (its
        arithmetic, in its order; the substeps when stiff alike)."""
        zm = p[2] + (0.5 * h) * v[2]
        x = zm - self.z0
        if self.inv_step != 1.0:
            x *= self.inv_step
        i = int(x)
        f = x - i
        rho = float(self.rho_tab[i]) + f * float(self.rho_slope[i])
        we_a, wn_a = self.wind(np.array([zm]), t + 0.5 * h)
        we = float(np.asarray(we_a).reshape(-1)[0])
        wn = float(np.asarray(wn_a).reshape(-1)[0])
        r0, r1, r2 = v[0] - we, v[1] - wn, v[2]
        sp = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        c = rho * sp
        n_sub = self._substeps(c, h)
        if n_sub:
            hs = h / n_sub
            for k in range(n_sub):
                p, v = self.advance_one(p, v, t + k * hs, hs)
            return p, v
        kx, kz, re = float(self.kx[0]), float(self.kz[0]), self.re_len is not None
        d0 = kx * (0.5 * h) * c * r0
        d1 = kx * (0.5 * h) * c * r1
        d2 = (self._kz_eff_one(sp, rho, i, f) * c * (0.5 * h) if re else kz * (0.5 * h) * c) * r2
        r0, r1, r2 = r0 - d0, r1 - d1, r2 - d2 - 0.5 * h * G0_MS2  # the midpoint airspeed
        sp = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        c = rho * sp
        d0 = kx * h * c * r0
        d1 = kx * h * c * r1
        d2 = (self._kz_eff_one(sp, rho, i, f) * c * h if re else kz * h * c) * r2
        vn = [v[0] - d0, v[1] - d1, v[2] - d2 - h * G0_MS2]
        pn = [r0 * h + p[0] + h * we, r1 * h + p[1] + h * wn, r2 * h + p[2]]
        return pn, vn

    def _kz_eff_one(self, sp: float, rho: float, i: int, f: float) -> float:
        """:meth:`kz_eff` of the one member."""
        mu = float(self.mu_tab[i]) + f * float(self.mu_slope[i])
        re = rho * sp * float(self.re_len[0]) / mu  # type: ignore[index]
        ratio = min(max(re, RE_FLOOR), RE_CRIT) * (1.0 / RE_CRIT)
        return float(self.kz[0]) * ratio**RE_EXPONENT


def _state_in(pos: ArrayLike, vel: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    p = np.asarray(pos, dtype=float)
    v = np.asarray(vel, dtype=float)
    if p.ndim == 1:
        p = p[None, :]
    if v.ndim == 1:
        v = v[None, :]
    if p.shape != v.shape or p.ndim != 2 or p.shape[1] != 3:
        raise PhysicsError(f"positions and velocities must both be (N, 3), got {p.shape} "
                           f"and {v.shape}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
        raise PhysicsError("state contains non-finite values")
    return np.ascontiguousarray(p.T), np.ascontiguousarray(v.T)


def acceleration(pos: ArrayLike, vel: ArrayLike, t_s: float, body: DescentBody,
                 wind: WindField, atm: AtmosphereTable | None = None) -> NDArray[np.float64]:
    """The seed's eq. 1 in 3-D: acceleration (N, 3) m/s^2 of members at ``pos``/``vel`` (N, 3).

    Vertical ``-0.5 rho CDz Az V v_z / m - g``; horizontal ``-0.5 rho CDx Ax V (v_h - W) / m``;
    V the 3-D airspeed ``|v - (W, 0)|``; W and rho at each member's altitude and time ``t_s``.
    """
    atm = atm or standard_table()
    P, V = _state_in(pos, vel)
    kern = _Kernel(body, wind, atm, P.shape[1])
    kern.check_altitudes(P[2], "altitude")
    rho, i, f = kern.air(P[2])
    we, wn = kern.wind(P[2], t_s)
    r = np.stack(np.broadcast_arrays(V[0] - we, V[1] - wn, V[2]))
    s = np.sqrt(np.sum(r * r, axis=0))
    kz = kern.kz_eff(s, rho, i, f)
    q = rho * s
    acc = np.empty_like(V)
    acc[0] = -q * kern.kx * r[0]
    acc[1] = -q * kern.kx * r[1]
    acc[2] = -q * kz * r[2] - G0_MS2
    return np.ascontiguousarray(acc.T)


def step(pos: ArrayLike, vel: ArrayLike, t_s: float, dt_s: float, body: DescentBody,
         wind: WindField, atm: AtmosphereTable | None = None
         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One integrator step of ``dt_s`` seconds from (pos, vel) (N, 3) at ``t_s``: new arrays.

    Pure: no ground handling (the caller decides what landing means). The same step as
    :func:`simulate` uses (module docs), including the automatic substeps when stiff.
    """
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise PhysicsError(f"time step must be > 0 s, got {dt_s!r}", value=dt_s)
    atm = atm or standard_table()
    P, V = _state_in(pos, vel)
    kern = _Kernel(body, wind, atm, P.shape[1])
    kern.check_altitudes(P[2], "altitude")
    Pn, Vn = kern.advance(P, V, float(t_s), float(dt_s))
    return np.ascontiguousarray(Pn.T), np.ascontiguousarray(Vn.T)


def _hermite_crossing(z0: NDArray[np.float64], z1: NDArray[np.float64],
                      vz0: NDArray[np.float64], vz1: NDArray[np.float64], h: float,
                      g: NDArray[np.float64]) -> NDArray[np.float64]:
    """Fraction s in [0, 1] of the step where the cubic Hermite altitude equals ``g``."""
    denom = z0 - z1
    s = np.where(denom > 0, (z0 - g) / np.where(denom > 0, denom, 1.0), 1.0)
    s = np.clip(s, 0.0, 1.0)
    m0 = h * vz0
    m1 = h * vz1
    for _ in range(6):
        s2 = s * s
        s3 = s2 * s
        val = ((2 * s3 - 3 * s2 + 1) * z0 + (s3 - 2 * s2 + s) * m0
               + (-2 * s3 + 3 * s2) * z1 + (s3 - s2) * m1 - g)
        der = ((6 * s2 - 6 * s) * z0 + (3 * s2 - 4 * s + 1) * m0
               + (-6 * s2 + 6 * s) * z1 + (3 * s2 - 2 * s) * m1)
        s = np.clip(s - val / np.where(der < 0, der, -1e-12), 0.0, 1.0)
    return s


def _hermite_point(s: NDArray[np.float64], p0: NDArray[np.float64], p1: NDArray[np.float64],
                   v0: NDArray[np.float64], v1: NDArray[np.float64], h: float
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Position and velocity (3, M) at fraction s of a step, cubic Hermite on the ends."""
    s2 = s * s
    s3 = s2 * s
    pos = ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0
           + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * v1)
    vel = ((6 * s2 - 6 * s) * p0 / h + (3 * s2 - 4 * s + 1) * v0
           + (-6 * s2 + 6 * s) * p1 / h + (3 * s2 - 2 * s) * v1)
    return pos, vel


class _Fall:
    """The members of one :func:`fly_from` call on their way down: the state of the active
    ones (P, V: (3, active)), the crossings waiting to be resolved, the impacts and the
    records.

    Members that crossed the ground are resolved (Hermite) and dropped in batches: while
    pending they ride along in the arrays (their values unused), at most ``max_delay`` steps
    (:data:`_MAX_PENDING_S`), or not at all when recording (records must show them frozen at
    once).
    """

    def __init__(self, P: NDArray[np.float64], V: NDArray[np.float64],
                 ground: NDArray[np.float64], kern: _Kernel, dt_s: float,
                 recording: bool) -> None:
        n = P.shape[1]
        self.n = n
        self.P, self.V = P, V
        self.kern = kern
        self.dt_s = dt_s
        self.impact_t = np.full(n, np.nan)
        self.impact_p = np.full((3, n), np.nan)
        self.impact_v = np.full((3, n), np.nan)
        self.landed = np.zeros(n, dtype=bool)
        self.active = np.arange(n)
        self.g_act = ground.copy()
        self.g_max = float(self.g_act.max()) if n else 0.0
        self.max_delay = 0 if recording else int(_MAX_PENDING_S // dt_s)
        self.crossings: list[tuple[NDArray[np.intp], float, NDArray[np.float64],
                                   NDArray[np.float64], NDArray[np.float64],
                                   NDArray[np.float64], NDArray[np.float64]]] = []
        self.pending = np.zeros(n, dtype=bool)
        self.n_pending = 0
        self.first_pending = 0
        self.rec_t: list[float] = []
        self.rec_p: list[NDArray[np.float64]] = []
        self.rec_v: list[NDArray[np.float64]] = []

    def step(self, k: int, t_prev: float) -> None:
        """Advance the active members by one step from ``t_prev`` (step number ``k``), note
        the ones that crossed their ground, and drop a batch of them when it is due."""
        P, V = self.P, self.V
        Pn, Vn = self.kern.advance(P, V, t_prev, self.dt_s)
        if float(Pn[2].min()) <= self.g_max:
            down = Pn[2] <= self.g_act
            if self.n_pending:
                down &= ~self.pending
            if down.any():
                self.crossings.append((self.active[down], t_prev, P[:, down], Pn[:, down],
                                       V[:, down], Vn[:, down], self.g_act[down]))
                if not self.n_pending:
                    self.first_pending = k
                self.pending |= down
                self.n_pending = int(np.count_nonzero(self.pending))
        self.P, self.V = Pn, Vn
        n_pending, n_active = self.n_pending, self.active.size
        if n_pending and (k - self.first_pending >= self.max_delay or n_pending == n_active
                          or 16 * n_pending >= n_active):
            self.resolve()
            self._drop_pending()

    def resolve(self) -> None:
        """The exact (cubic-Hermite) ground crossings of the pending members."""
        cr = self.crossings
        ids = np.concatenate([c[0] for c in cr])
        t_prev = np.concatenate([np.full(c[0].size, c[1]) for c in cr])
        p0, p1, v0, v1 = (np.concatenate([c[j] for c in cr], axis=1) for j in (2, 3, 4, 5))
        g = np.concatenate([c[6] for c in cr])
        dt_s = self.dt_s
        s = _hermite_crossing(p0[2], p1[2], v0[2], v1[2], dt_s, g)
        ip, iv = _hermite_point(s, p0, p1, v0, v1, dt_s)
        ip[2] = g  # exactly on the ground, not a Newton residual off it
        self.impact_t[ids] = t_prev + s * dt_s
        self.impact_p[:, ids] = ip
        self.impact_v[:, ids] = iv
        self.landed[ids] = True
        cr.clear()

    def _drop_pending(self) -> None:
        keep = ~self.pending
        self.active = self.active[keep]
        self.g_act = self.g_act[keep]
        self.g_max = float(self.g_act.max()) if self.g_act.size else 0.0
        self.kern.keep(keep)
        self.P = self.P[:, keep]
        self.V = self.V[:, keep]
        self.pending = np.zeros(self.active.size, dtype=bool)
        self.n_pending = 0

    def record(self, t: float) -> None:
        """Keep the state of every member at ``t`` (landed ones frozen at their impact)."""
        p_full = self.impact_p.copy()
        v_full = np.zeros((3, self.n))
        p_full[:, self.active] = self.P
        v_full[:, self.active] = self.V
        self.rec_t.append(t)
        self.rec_p.append(p_full.T)
        self.rec_v.append(v_full.T)

    def trajectory(self, ground: NDArray[np.float64]) -> Trajectory:
        """The records and the impacts as a :class:`Trajectory`."""
        n = self.n
        if self.rec_t:
            t_arr = np.array(self.rec_t)
            pos_arr = np.stack(self.rec_p)
            vel_arr = np.stack(self.rec_v)
        else:
            t_arr = np.empty(0)
            pos_arr = np.empty((0, n, 3))
            vel_arr = np.empty((0, n, 3))
        return Trajectory(t_s=t_arr, pos_m=pos_arr, vel_ms=vel_arr, impact_t_s=self.impact_t,
                          impact_pos_m=np.ascontiguousarray(self.impact_p.T),
                          impact_vel_ms=np.ascontiguousarray(self.impact_v.T),
                          landed=self.landed, ground_msl_m=ground)


def _check_fly_args(dt_s: float, record_every: int | None, t_max_s: float,
                    stiff_limit: float) -> None:
    if not (math.isfinite(stiff_limit) and 0 < stiff_limit < 2):
        raise PhysicsError(f"stiff_limit must be in (0, 2) for a stable step, got "
                           f"{stiff_limit!r}", value=stiff_limit)
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise PhysicsError(f"time step must be > 0 s, got {dt_s!r}", value=dt_s)
    if not (math.isfinite(t_max_s) and t_max_s > 0):
        raise PhysicsError(f"t_max_s must be > 0 s, got {t_max_s!r}", value=t_max_s)
    if record_every is not None and (int(record_every) != record_every or record_every < 1):
        raise PhysicsError(f"record_every must be an integer >= 1 or None, got {record_every!r}")


def fly_from(pos: ArrayLike, vel: ArrayLike, t0_s: float, body: DescentBody, wind: WindField,
             *, ground_msl_m: ArrayLike = 0.0, dt_s: float = 0.1,
             record_every: int | None = 1, t_max_s: float = T_MAX_S,
             atm: AtmosphereTable | None = None, stiff_limit: float = STIFF_LIMIT
             ) -> Trajectory:
    """Integrate members from state (pos, vel) (N, 3) at time ``t0_s`` down to the ground.

    ``ground_msl_m`` scalar or (N,); ``dt_s`` the step (s); ``record_every`` k records every
    k-th step (plus the first and the final state), None records nothing but the impacts;
    ``t_max_s`` the longest flight time (s) after ``t0_s``; ``stiff_limit`` the largest
    linearised drag rate times step before a step is split (:data:`STIFF_LIMIT`; up to 2 the
    step stays stable, a larger one is cheaper and less accurate: against a 0.1 reference, 1.0
    moves the impact of a 7 km G-12 scale-sonde fall by 7 mm (0.5: 2 mm) and of a C-9 leaving
    an aircraft at 130 kt from 3 km by 11 cm (0.5: 3 cm); tests/physics). Members at or
    below their ground at the start raise PhysicsError, as do states outside the atmosphere
    model.
    """
    _check_fly_args(dt_s, record_every, t_max_s, stiff_limit)
    atm = atm or standard_table()
    P, V = _state_in(pos, vel)
    n = P.shape[1]
    ground = np.broadcast_to(np.asarray(ground_msl_m, dtype=float), (n,)).copy()
    kern = _Kernel(body, wind, atm, n, stiff_limit)
    kern.check_altitudes(ground, "ground elevation")
    kern.check_altitudes(P[2], "altitude")
    if np.any(P[2] <= ground):
        k = int(np.argmax(P[2] <= ground))
        raise PhysicsError(
            f"release below ground: altitude {P[2, k]:.1f} m MSL is at or below the ground "
            f"({ground[k]:.1f} m MSL)", value=float(P[2, k]))

    recording = record_every is not None
    fall = _Fall(P, V, ground, kern, dt_s, recording)
    t0 = float(t0_s)
    n_steps = math.ceil(t_max_s / dt_s - 1e-9)
    if recording:
        fall.record(t0)
    t = t0
    for k in range(1, n_steps + 1):
        t_prev = t
        t = t0 + k * dt_s
        fall.step(k, t_prev)
        if not fall.active.size:
            break
        if recording and k % record_every == 0:  # type: ignore[operator]
            fall.record(t)
    if fall.crossings:
        fall.resolve()
    if recording and (not fall.rec_t or fall.rec_t[-1] != t):
        fall.record(t)
    return fall.trajectory(ground)


def simulate(body: DescentBody, release: Release, wind: WindField, *,
             ground_msl_m: ArrayLike = 0.0, dt_s: float = 0.1, t_max_s: float = T_MAX_S,
             record_every: int | None = 1, n: int | None = None,
             atm: AtmosphereTable | None = None) -> Trajectory:
    """Fly ``body`` from ``release`` through ``wind`` to the ground (see :func:`fly_from`).

    The ensemble size is ``n`` if given, else the length of the body's or the release's
    arrays, else 1. A release at or below the ground raises PhysicsError.
    """
    sizes = {s for s in (body.n_members,
                         *(np.size(getattr(release, f)) for f in
                           ("alt_msl_m", "heading_deg", "airspeed_kias", "tas_ms", "east_m",
                            "north_m") if getattr(release, f) is not None),
                         np.size(ground_msl_m)) if s is not None and s != 1}
    if n is None:
        if len(sizes) > 1:
            raise PhysicsError(f"ensemble arrays have different lengths {sorted(sizes)}")
        n = sizes.pop() if sizes else 1
    atm = atm or standard_table()
    alt = np.asarray(release.alt_msl_m, dtype=float)
    g = np.asarray(ground_msl_m, dtype=float)
    if np.any(alt <= g):
        raise PhysicsError(
            f"release below ground: release altitude {float(np.min(alt)):.1f} m MSL is at or "
            f"below the ground ({float(np.max(g)):.1f} m MSL)", value=float(np.min(alt)))
    lo = atm.alt_min_m + _TABLE_MARGIN_M
    hi = float(atm.alt_m[-1]) - _TABLE_MARGIN_M
    if np.any(alt > hi) or np.any(alt < lo):
        raise PhysicsError(f"release altitude {float(np.max(alt)):.0f} m MSL is outside the "
                           f"atmosphere model ({lo:.0f} to {hi:.0f} m)", value=float(np.max(alt)))
    pos, vel = release.initial_state(wind, n)
    return fly_from(pos, vel, release.t_s, body, wind, ground_msl_m=ground_msl_m, dt_s=dt_s,
                    record_every=record_every, t_max_s=t_max_s, atm=atm)
