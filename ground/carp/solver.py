"""The CARP solver: payloads, one flight through a wind, the release point (see
:mod:`ground.carp`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ground.errors import GroundError
from physics.canopy import Canopy, get_system, horizontal_area_m2
from physics.errors import PhysicsError
from physics.geodesy import LocalChart
from physics.profiles import WindProfile
from physics.trajectory import DescentBody, Release, Trajectory, simulate
from physics.units import FT_M
from physics.wind import WindField, components_of, wind_from_deg

if TYPE_CHECKING:
    from ground.carp.dispersion import Dispersion

#: Airdrop airspeeds accepted (KIAS): below 60 no transport aircraft flies, above 350 none
#: drops (C-130 drops at 130-150 KIAS, the seed's figures go to 250).
KIAS_RANGE = (60.0, 350.0)
#: Release points farther than this from the target are "unreachable" (m).
MAX_RELEASE_DISTANCE_M = 60_000.0
#: Trajectory step (s) of the solver's flights, and the recording interval (s). The
#: integrator sub-steps wherever the drag is stiff (physics.trajectory), so a 0.5 s step gives
#: the same impact as 0.1 s to centimetres with fewer steps in the steady descent.
DT_S = 0.5
RECORD_DT_S = 0.5


# --- payloads -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Payload:
    """A full-size parachute/payload system as a point mass (SI; the CARP keys of docs/design.md)."""

    system: str
    mass_kg: float
    cd_vertical: float
    reference_area_m2: float
    cd_horizontal: float
    horizontal_area_m2: float

    def __post_init__(self) -> None:
        for k in ("mass_kg", "cd_vertical", "reference_area_m2", "cd_horizontal",
                  "horizontal_area_m2"):
            v = getattr(self, k)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise GroundError(f"payload {k} must be a finite number > 0, got {v!r}", data=v)

    @classmethod
    def from_system(cls, name: str, mass_kg: float) -> Payload:
        """A catalogue system (C-9, G-12; physics.canopy) carrying ``mass_kg`` in total."""
        try:
            canopy: Canopy = get_system(name)
        except PhysicsError as exc:
            raise GroundError(str(exc), data=name) from exc
        return cls.from_canopy(canopy, mass_kg)

    @classmethod
    def from_canopy(cls, canopy: Canopy, mass_kg: float) -> Payload:
        assert canopy.horizontal_area_m2 is not None
        return cls(canopy.name, float(mass_kg), canopy.cd_vertical, canopy.reference_area_m2,
                   canopy.cd_horizontal, canopy.horizontal_area_m2)

    @classmethod
    def custom(cls, mass_kg: float, reference_area_m2: float, cd_vertical: float = 0.80,
               cd_horizontal: float = 0.30, horizontal_area_m2: float | None = None,
               name: str = "custom") -> Payload:
        """A custom system; the horizontal area defaults to the seed's 0.7 D sphere."""
        if horizontal_area_m2 is None:
            horizontal_area_m2 = horizontal_area_m2_of(reference_area_m2)
        return cls(name, mass_kg, cd_vertical, reference_area_m2, cd_horizontal,
                   horizontal_area_m2)

    def body(self) -> DescentBody:
        return DescentBody(self.mass_kg, self.cd_vertical, self.reference_area_m2,
                           self.cd_horizontal, self.horizontal_area_m2)

    @property
    def kz_m2kg(self) -> float:
        """0.5 CDz Az / m (m^2/kg): equal for systems on the same trajectory (seed A/m)."""
        return 0.5 * self.cd_vertical * self.reference_area_m2 / self.mass_kg

    @property
    def kx_m2kg(self) -> float:
        """0.5 CDx Ax / m (m^2/kg)."""
        return 0.5 * self.cd_horizontal * self.horizontal_area_m2 / self.mass_kg

    def as_json(self) -> dict[str, Any]:
        return {"system": self.system, "mass_kg": round(self.mass_kg, 3),
                "cd_vertical": self.cd_vertical,
                "reference_area_m2": round(self.reference_area_m2, 4),
                "cd_horizontal": self.cd_horizontal,
                "horizontal_area_m2": round(self.horizontal_area_m2, 4),
                "area_to_mass_m2kg": round(self.reference_area_m2 / self.mass_kg, 5)}


def horizontal_area_m2_of(reference_area_m2: float) -> float:
    """The seed's horizontal reference: a sphere of 0.7 x the canopy's nominal diameter."""
    return horizontal_area_m2(math.sqrt(4.0 * reference_area_m2 / math.pi))


def similarity(a: Payload, b: Payload) -> tuple[float, float]:
    """(kz ratio, kx ratio) of a over b: both 1 means the same trajectory (seed A/m)."""
    return a.kz_m2kg / b.kz_m2kg, a.kx_m2kg / b.kx_m2kg


# --- one fall -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Fall:
    """One member's flight: ``t_s`` (T,), ``pos_m`` / ``vel_ms`` (T, 3) from the start to
    the impact (the last sample is the interpolated ground crossing); ``throw_m`` the
    displacement through the air (the integral of v - W: forward throw), ``drift_m`` the
    displacement by the wind (the integral of W), east and north; they sum to the impact's."""

    t_s: NDArray[np.float64]
    pos_m: NDArray[np.float64]
    vel_ms: NDArray[np.float64]
    throw_m: tuple[float, float]
    drift_m: tuple[float, float]

    @property
    def impact_m(self) -> NDArray[np.float64]:
        return self.pos_m[-1]

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])


def fall_of(traj: Trajectory, wind: WindField, member: int = 0) -> Fall:
    """The :class:`Fall` of one member of a recorded trajectory."""
    if not traj.landed[member]:
        raise GroundError("the payload did not reach the ground within the time limit")
    t_imp = float(traj.impact_t_s[member])
    keep = traj.t_s < t_imp - 1e-9
    t = np.append(traj.t_s[keep], t_imp)
    pos = np.vstack([traj.pos_m[keep, member, :], traj.impact_pos_m[member]])
    vel = np.vstack([traj.vel_ms[keep, member, :], traj.impact_vel_ms[member]])
    we, wn = components_of(wind, pos[:, 2].copy(), t)
    we = np.broadcast_to(np.asarray(we, dtype=float), t.shape)
    wn = np.broadcast_to(np.asarray(wn, dtype=float), t.shape)
    dt = np.diff(t)
    drift = (float(np.sum(0.5 * (we[1:] + we[:-1]) * dt)),
             float(np.sum(0.5 * (wn[1:] + wn[:-1]) * dt)))
    total = pos[-1, :2] - pos[0, :2]
    return Fall(t, pos, vel, (float(total[0] - drift[0]), float(total[1] - drift[1])), drift)


def record_every(dt_s: float, record_dt_s: float = RECORD_DT_S) -> int:
    return max(1, round(record_dt_s / dt_s))


# --- the solver -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Target:
    """The point of impact wanted: WGS84 latitude/longitude (deg), elevation (m MSL)."""

    lat_deg: float
    lon_deg: float
    elev_msl_m: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat_deg) and -89.0 <= self.lat_deg <= 89.0):
            raise GroundError(f"target latitude must be within +-89 deg, got {self.lat_deg}")
        if not (math.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 360.0):
            raise GroundError(f"target longitude must be in [-180, 360], got {self.lon_deg}")
        if not (math.isfinite(self.elev_msl_m) and -400.0 <= self.elev_msl_m <= 8000.0):
            raise GroundError(f"target elevation must be -400..8000 m MSL, got "
                              f"{self.elev_msl_m}")

    @property
    def chart(self) -> LocalChart:
        return LocalChart(self.lat_deg, self.lon_deg)


@dataclass(frozen=True)
class Approach:
    """How the aircraft arrives: true heading of the run-in (deg), indicated airspeed (KIAS),
    release altitude above the target (m AGL)."""

    heading_deg: float
    airspeed_kias: float
    release_alt_agl_m: float

    def __post_init__(self) -> None:
        if not math.isfinite(self.heading_deg):
            raise GroundError(f"heading must be a number of degrees, got {self.heading_deg}")
        object.__setattr__(self, "heading_deg", self.heading_deg % 360.0)
        lo, hi = KIAS_RANGE
        if not (math.isfinite(self.airspeed_kias) and lo <= self.airspeed_kias <= hi):
            raise GroundError(f"airspeed {self.airspeed_kias} KIAS is not an airdrop speed "
                              f"({lo:.0f}-{hi:.0f} KIAS)", data=self.airspeed_kias)
        if not math.isfinite(self.release_alt_agl_m):
            raise GroundError("release altitude must be a number")
        if self.release_alt_agl_m <= 0:
            raise GroundError(f"release below the ground: {self.release_alt_agl_m / FT_M:.0f} "
                              "ft above the target", data=self.release_alt_agl_m)


@dataclass(frozen=True)
class CarpSolution:
    """The release point (module docstring). Positions east/north (m) about the target."""

    target: Target
    approach: Approach
    payload: Payload
    release_east_m: float
    release_north_m: float
    release_lat_deg: float
    release_lon_deg: float
    release_alt_msl_m: float
    impact_east_m: float
    impact_north_m: float
    tas_ms: float
    ground_velocity_ms: tuple[float, float]
    fall: Fall
    iterations: int
    residual_m: float
    release_t_s: float = 0.0

    @property
    def fall_time_s(self) -> float:
        return self.fall.duration_s

    @property
    def release_distance_m(self) -> float:
        return math.hypot(self.release_east_m, self.release_north_m)

    @property
    def release_bearing_deg(self) -> float:
        """Compass bearing from the target to the release point (deg)."""
        return math.degrees(math.atan2(self.release_east_m, self.release_north_m)) % 360.0

    def drop(self) -> Drop:
        """The drop this solution describes (for :func:`monte_carlo`), aimed at the target."""
        return Drop(self.payload, self.release(), self.target.elev_msl_m, self.fall,
                    self.ground_velocity_ms, (0.0, 0.0))

    def impact_latlon(self) -> tuple[float, float]:
        lat, lon = self.target.chart.to_geodetic(self.impact_east_m, self.impact_north_m)
        return float(lat), float(lon)

    def release(self, *, east_m: Any = None, north_m: Any = None) -> Release:
        return Release(alt_msl_m=self.release_alt_msl_m, heading_deg=self.approach.heading_deg,
                       airspeed_kias=self.approach.airspeed_kias,
                       east_m=self.release_east_m if east_m is None else east_m,
                       north_m=self.release_north_m if north_m is None else north_m,
                       t_s=self.release_t_s)


def _fly(payload: Payload, release: Release, wind: WindField, ground_msl_m: float,
         dt_s: float) -> Fall:
    try:
        tr = simulate(payload.body(), release, wind, ground_msl_m=ground_msl_m, dt_s=dt_s,
                      record_every=record_every(dt_s))
    except PhysicsError as exc:
        raise GroundError(str(exc), data=exc.args) from exc
    return fall_of(tr, wind)


def fly_payload(payload: Payload, release: Release, wind: WindField, ground_msl_m: float,
                dt_s: float = DT_S) -> Fall:
    """Fly one payload from ``release`` (ENU about any reference) to ``ground_msl_m``."""
    return _fly(payload, release, wind, ground_msl_m, dt_s)


def solve_carp(payload: Payload, target: Target, approach: Approach, wind: WindField, *,
               release_t_s: float = 0.0, dt_s: float = DT_S, tol_m: float = 1.0,
               max_iter: int = 8,
               max_release_distance_m: float = MAX_RELEASE_DISTANCE_M) -> CarpSolution:
    """The release point putting ``payload`` on ``target`` (module docstring).

    GroundError (one line) for a release the atmosphere model cannot fly, a release farther
    than ``max_release_distance_m`` from the target ("unreachable"), or no convergence.
    """
    alt = target.elev_msl_m + approach.release_alt_agl_m
    x = np.zeros(2)
    rel = Release(alt_msl_m=alt, heading_deg=approach.heading_deg,
                  airspeed_kias=approach.airspeed_kias, east_m=0.0, north_m=0.0, t_s=release_t_s)
    try:
        tas = float(rel.true_airspeed_ms())
    except PhysicsError as exc:
        raise GroundError(str(exc)) from exc
    fall = None
    residual = math.inf
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported
        rel = replace(rel, east_m=float(x[0]), north_m=float(x[1]))
        fall = _fly(payload, rel, wind, target.elev_msl_m, dt_s)
        miss = -fall.impact_m[:2]  # target (0, 0) minus impact
        residual = float(np.hypot(*miss))
        if residual <= tol_m:
            break
        x = x + miss
        if float(np.hypot(*x)) > max_release_distance_m:
            raise GroundError(
                f"target unreachable from {approach.release_alt_agl_m / FT_M:.0f} ft: the "
                f"release point would be {np.hypot(*x) / 1000:.1f} km from the target (the "
                f"payload travels that far in its {fall.duration_s:.0f} s fall; at most "
                f"{max_release_distance_m / 1000:.0f} km)", data=float(np.hypot(*x)))
    assert fall is not None
    if residual > tol_m:
        raise GroundError(f"no release point found: still {residual:.1f} m off after "
                          f"{max_iter} iterations", data=residual)
    v0 = rel.initial_state(wind, 1)[1][0]
    lat, lon = target.chart.to_geodetic(x[0], x[1])
    imp = fall.impact_m
    return CarpSolution(target, approach, payload, float(x[0]), float(x[1]), float(lat),
                        float(lon), alt, float(imp[0]), float(imp[1]), tas,
                        (float(v0[0]), float(v0[1])), fall, it, residual, release_t_s)



@dataclass(frozen=True)
class Drop:
    """One payload drop to disperse: the payload, its ``release`` (ENU about the frame's
    origin), the ground elevation (m MSL), the nominal ``fall`` through the mean wind, the
    aircraft's ground velocity (m/s, east/north: release timing errors move along it) and the
    aim point (m) the dispersion is measured about."""

    payload: Payload
    release: Release
    ground_msl_m: float
    fall: Fall
    ground_velocity_ms: tuple[float, float]
    aim_m: tuple[float, float] = (0.0, 0.0)



# --- the CARP document ------------------------------------------------------------------------
def carp_json(sol: CarpSolution, disp: Dispersion | None = None, *,
              profile: WindProfile | None = None, budget: dict | None = None,
              warnings: list[str] | None = None) -> dict[str, Any]:
    """The CARP JSON (``chutewind carp --json``, docs/design.md and docs/carp.md)."""
    ilat, ilon = sol.impact_latlon()
    ap = sol.approach
    ge, gn = sol.ground_velocity_ms
    doc: dict[str, Any] = {
        "release": {"lat_deg": round(sol.release_lat_deg, 7),
                    "lon_deg": round(sol.release_lon_deg, 7),
                    "alt_msl_m": round(sol.release_alt_msl_m, 2),
                    "alt_agl_m": round(ap.release_alt_agl_m, 2),
                    "alt_agl_ft": round(ap.release_alt_agl_m / FT_M, 1),
                    "distance_from_target_m": round(sol.release_distance_m, 1),
                    "bearing_from_target_deg": round(sol.release_bearing_deg, 2)},
        "payload": sol.payload.as_json(),
        "predicted_impact": {"lat_deg": round(ilat, 7), "lon_deg": round(ilon, 7),
                             "miss_m": round(sol.residual_m, 3)},
        "dispersion": disp.as_json() if disp is not None else None,
        "target": {"lat_deg": sol.target.lat_deg, "lon_deg": sol.target.lon_deg,
                   "elev_msl_m": sol.target.elev_msl_m},
        "aircraft": {"heading_deg": round(ap.heading_deg, 2),
                     "airspeed_kias": ap.airspeed_kias, "tas_ms": round(sol.tas_ms, 3),
                     "ground_speed_ms": round(math.hypot(ge, gn), 3),
                     "track_deg": round(math.degrees(math.atan2(ge, gn)) % 360.0, 2)},
        "fall": {"time_s": round(sol.fall_time_s, 2),
                 "forward_throw_m": round(math.hypot(*sol.fall.throw_m), 1),
                 "forward_throw_east_m": round(sol.fall.throw_m[0], 1),
                 "forward_throw_north_m": round(sol.fall.throw_m[1], 1),
                 "wind_drift_m": round(math.hypot(*sol.fall.drift_m), 1),
                 "wind_drift_east_m": round(sol.fall.drift_m[0], 1),
                 "wind_drift_north_m": round(sol.fall.drift_m[1], 1),
                 "descent_rate_at_ground_ms": round(abs(float(sol.fall.vel_ms[-1, 2])), 2)},
        "solver": {"iterations": sol.iterations, "residual_m": round(sol.residual_m, 4),
                   "method": "fixed-point on the release point, full point-mass trajectory"},
    }
    if profile is not None:
        w_rel = profile.components(np.array([sol.release_alt_msl_m]))
        doc["profile"] = {"source": profile.source, "format": profile.fmt,
                          "name": profile.name, "levels": profile.levels,
                          "alt_min_msl_m": round(profile.alt_min_m, 1),
                          "alt_max_msl_m": round(profile.alt_max_m, 1),
                          "wind_at_release_from_deg": round(float(wind_from_deg(
                              w_rel[0][0], w_rel[1][0])), 1),
                          "wind_at_release_ms": round(float(np.hypot(w_rel[0][0],
                                                                     w_rel[1][0])), 2)}
    if budget is not None:
        doc["dispersion_budget"] = budget
    doc["warnings"] = list(warnings or [])
    return doc


def payload_warnings(payload: Payload) -> list[str]:
    """Plain-language cautions about a payload: a catalogue system's payload outside its
    rated mass range (a custom payload has none)."""
    try:
        canopy = get_system(payload.system)
    except PhysicsError:
        return []
    lo, hi = canopy.payload_mass_range_kg
    m = payload.mass_kg
    if lo <= m <= hi:
        return []
    return [f"payload mass {m:g} kg is outside the {canopy.name}'s {lo:g}-{hi:g} kg"]


def carp_warnings(sol: CarpSolution) -> list[str]:
    """Plain-language cautions about a solution (payload outside its rating, low release)."""
    out = payload_warnings(sol.payload)
    if sol.approach.release_alt_agl_m < 150.0:
        out.append("release below 500 ft AGL: the model takes the canopy as open at release")
    return out


