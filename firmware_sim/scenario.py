"""Scenario files (TOML): what the emulated sonde flies and how its parts behave.

A scenario is a TOML file of tables; every key is optional unless marked *required*. Shipped
scenarios live in ``firmware_sim/scenarios/`` and can be named (``c9_10k``); anything else is
a path. Times are seconds; "after release" times are relative to the release, the others to
the sonde's power-on. Full reference with defaults and ranges: ``docs/sonde.md``.

==================  =========================================================================
table               keys
==================  =========================================================================
(top level)         ``name``, ``description``, ``sonde_id`` (1-254, = MAVLink system id)
``[release]``       ``lat_deg``, ``lon_deg`` (*required*); the altitude as exactly one of
                    ``alt_msl_m``, ``alt_msl_ft``, ``alt_agl_m``, ``alt_agl_ft`` (*required*);
                    ``ground_msl_m``, ``airspeed_kias`` (60-350), ``heading_deg`` (true),
                    ``time_utc`` (TOML date-time or ISO string, UTC), ``delay_s`` (power-on to
                    release: the sonde rides the aircraft meanwhile)
``[system]``        the full-size system the sonde stands for: ``name`` (``C-9``, ``G-12`` or
                    ``custom``), ``payload_mass_kg``, ``scale_diameter_m`` (the scale canopy,
                    default 1 m); ``custom`` also takes ``diameter_m``, ``reference_area_m2``,
                    ``cd_vertical``, ``cd_horizontal``, ``horizontal_area_m2``
``[sonde]``         the scale sonde itself, the sonde-file keys (``mass_kg``,
                    ``canopy_diameter_m`` or ``reference_area_m2``, ``cd_vertical``,
                    ``cd_horizontal``, ``horizontal_area_m2``, ``name``) and
                    ``reynolds_drag`` (Re-dependent CD, physics.canopy); the geometry
                    rules are physics.canopy.sonde_geometry's, as for a sonde file
``[wind]``          ``model`` = ``constant`` | ``shear`` | ``sinusoidal`` | ``profile`` |
                    ``csv`` | ``sounding`` with its parameters (see :func:`_wind`);
                    ``csv = "file"`` (a profile CSV) and ``file = "..."`` (any profile or
                    sounding format of physics.profiles, ``index`` / ``station`` picking one
                    of several) are relative to the scenario file; ``drift_e_ms_per_s``,
                    ``drift_n_ms_per_s``, ``drift_start_s`` (after release) vary it in time
``[receiver]``      see :class:`firmware_sim.receiver.ReceiverParams`
``[downlink]``      ``proto`` (nmea | ubx | mavlink), ``baud``, ``tx_buffer_bytes``, ``sentences``,
                    ``status_period_s``; ``[downlink.impairment]`` as protocol.impair
``[firmware]``      see :class:`firmware_sim.firmware.config.FirmwareConfig`
``[run]``           ``after_impact_s`` (how long the receiver keeps going after impact at
                    most), ``truth_dt_s`` (physics step), ``linger_s``
==================  =========================================================================

Which sonde flies: ``[sonde]`` when given (``[system]`` then only labels what it stands for);
else the scale model of ``[system]`` (physics.canopy.scale_model, mass from the seed's
``A/m = A*/m*``); with neither, the default sonde (1 m C-9 model, 1.76 kg, docs/design.md) standing
for a 112 kg C-9 payload.
"""

from __future__ import annotations

import datetime as _dt
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from firmware_sim.errors import ScenarioError
from firmware_sim.firmware.config import FirmwareConfig, firmware_config, for_receiver
from firmware_sim.receiver import ReceiverParams, receiver_params
from firmware_sim.tables import REQUIRED, TableReader
from physics.canopy import (
    Canopy,
    GeometryMismatch,
    SondeGeometry,
    flat_area_m2,
    get_system,
    horizontal_area_m2,
    scale_model,
    sonde_geometry,
)
from physics.errors import PhysicsError
from physics.profiles import read_profile
from physics.trajectory import DescentBody
from physics.units import FT_M
from physics.wind import (
    ConstantWind,
    LinearShear,
    SinusoidalWind,
    TabulatedWind,
    TimeVaryingWind,
    WindField,
    wind_components,
)
from protocol.errors import ProtocolError
from protocol.impair import ImpairmentParams, parse_impairment

#: Where the shipped scenarios are (package data).
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
#: The scenario flown without ``--scenario``.
DEFAULT_SCENARIO = "c9_10k"

PROTOCOLS = ("nmea", "ubx", "mavlink")
#: The default C-9 payload (kg) the default sonde stands for (docs/design.md).
DEFAULT_C9_PAYLOAD_KG = 112.0
_DEFAULT_TIME_UTC = "2025-06-01T12:00:00Z"
_SENTENCE_TYPES = ("GGA", "RMC", "VTG", "GSA", "GSV", "ZDA", "GLL", "GNS", "GST", "TXT")


@dataclass(frozen=True)
class ReleaseSpec:
    """The release: geodetic point, altitude MSL (m), ground elevation (m MSL), airspeed
    (KIAS), true heading (deg), UTC (POSIX s) and the time from power-on to release (s)."""

    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    ground_msl_m: float = 0.0
    airspeed_kias: float = 130.0
    heading_deg: float = 0.0
    time_utc_s: float = 0.0
    delay_s: float = 60.0


@dataclass(frozen=True)
class SondeSpec:
    """The scale sonde as a point mass (the ``[sonde]`` keys of docs/sonde.md, SI); the
    defaults are the default scale sonde (1 m flat canopy, 1.76 kg, docs/design.md)."""

    mass_kg: float = 1.76
    canopy_diameter_m: float = 1.0
    reference_area_m2: float = flat_area_m2(1.0)
    cd_vertical: float = 0.80
    cd_horizontal: float = 0.30
    horizontal_area_m2: float = horizontal_area_m2(1.0)
    name: str = "default 1 m C-9 scale sonde"
    reynolds_drag: bool = False

    def body(self) -> DescentBody:
        """The physics body (Reynolds-dependent CD on the canopy diameter if asked)."""
        return DescentBody(self.mass_kg, self.cd_vertical, self.reference_area_m2,
                           self.cd_horizontal, self.horizontal_area_m2,
                           re_length_m=self.canopy_diameter_m if self.reynolds_drag else None)

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "mass_kg": self.mass_kg,
                "canopy_diameter_m": self.canopy_diameter_m,
                "reference_area_m2": self.reference_area_m2, "cd_vertical": self.cd_vertical,
                "cd_horizontal": self.cd_horizontal,
                "horizontal_area_m2": self.horizontal_area_m2,
                "reynolds_drag": self.reynolds_drag}


@dataclass(frozen=True)
class SystemSpec:
    """The full-size parachute system and payload the sonde represents."""

    name: str
    payload_mass_kg: float
    diameter_m: float
    reference_area_m2: float
    cd_vertical: float
    cd_horizontal: float
    horizontal_area_m2: float
    scale_diameter_m: float = 1.0

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "payload_mass_kg": self.payload_mass_kg,
                "diameter_m": self.diameter_m, "reference_area_m2": self.reference_area_m2,
                "cd_vertical": self.cd_vertical, "cd_horizontal": self.cd_horizontal,
                "horizontal_area_m2": self.horizontal_area_m2,
                "area_to_mass_m2kg": self.reference_area_m2 / self.payload_mass_kg}


@dataclass(frozen=True)
class WindSpec:
    """The scenario wind: a description (model and parameters, JSON-ready) and the field."""

    model: str
    params: dict[str, Any]
    field: WindField = field(compare=False, repr=False)


@dataclass(frozen=True)
class DownlinkSpec:
    """The telemetry radio: protocol, serial speed to the radio (None: no pacing, e.g. UDP),
    the firmware's TX ring size, the NMEA sentence types relayed (None: all), the status
    period and the link impairment."""

    proto: str = "nmea"
    baud: int | None = None
    tx_buffer_bytes: int = 4096
    sentences: tuple[str, ...] | None = None
    status_period_s: float = 1.0
    impairment: ImpairmentParams = field(default_factory=ImpairmentParams)


@dataclass(frozen=True)
class RunSpec:
    """Run limits: receiver time after impact (s), physics step (s), linger after landing."""

    after_impact_s: float = 120.0
    truth_dt_s: float = 0.2
    linger_s: float = 2.0


@dataclass(frozen=True)
class Scenario:
    """A whole scenario (see the module docstring)."""

    name: str
    description: str
    source: str
    sonde_id: int
    release: ReleaseSpec
    sonde: SondeSpec
    system: SystemSpec | None
    wind: WindSpec
    receiver: ReceiverParams
    downlink: DownlinkSpec
    firmware: FirmwareConfig
    run: RunSpec


# --- shipped scenarios -----------------------------------------------------------------------
def shipped_scenarios() -> dict[str, Path]:
    """Shipped scenario names -> files, sorted by name."""
    return {p.stem: p for p in sorted(SCENARIO_DIR.glob("*.toml"))}


def describe_shipped() -> list[tuple[str, str]]:
    """(name, description) of every shipped scenario."""
    out = []
    for name, path in shipped_scenarios().items():
        try:
            desc = str(tomllib.loads(path.read_text(encoding="utf-8")).get("description", ""))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            desc = f"(unreadable: {exc})"
        out.append((name, desc))
    return out


def resolve_scenario(name_or_path: str | Path | None) -> Path:
    """The file of a shipped scenario name, or the path itself (default: c9_10k)."""
    if name_or_path is None:
        name_or_path = DEFAULT_SCENARIO
    text = str(name_or_path)
    shipped = shipped_scenarios()
    if text in shipped:
        return shipped[text]
    path = Path(text)
    if path.is_file():
        return path
    if path.suffix != ".toml" and "/" not in text:
        raise ScenarioError(f"no scenario {text!r}: not a shipped scenario "
                            f"({', '.join(shipped)}) and no such file", text)
    if path.is_dir():
        raise ScenarioError(f"scenario {text} is a folder, not a scenario file", text)
    raise ScenarioError(f"scenario file {text} does not exist", text)


def load_scenario(name_or_path: str | Path | None = None) -> Scenario:
    """Read and validate a scenario (a shipped name or a path; None: the default).

    Raises :class:`ScenarioError` with a one-line message ``FILE: key: problem``.
    """
    path = resolve_scenario(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"cannot read scenario {path}: {exc}", str(path)) from exc
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}", str(path)) from exc
    try:
        return parse_scenario(doc, path)
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}", exc.data) from None


def parse_scenario(doc: dict[str, Any], path: Path | None = None) -> Scenario:
    """A :class:`Scenario` from a parsed TOML document (``path`` resolves relative files)."""
    top = TableReader(doc, "")
    base = path.parent if path is not None else Path.cwd()
    name = top.string("name", path.stem if path is not None else "scenario")
    description = top.string("description", "")
    sonde_id = top.integer("sonde_id", 1, lo=1, hi=254)
    release = _release(top.sub("release"))
    system = _system(top.sub("system")) if top.has("system") else None
    if top.has("sonde"):
        sonde = _sonde(top.sub("sonde"))
    elif system is not None:
        sonde = _scaled_sonde(system)
    else:
        sonde = SondeSpec()
        c9 = get_system("C-9")
        system = SystemSpec("C-9", DEFAULT_C9_PAYLOAD_KG, c9.diameter_m, c9.reference_area_m2,
                            c9.cd_vertical, c9.cd_horizontal,
                            float(c9.horizontal_area_m2), 1.0)  # type: ignore[arg-type]
    wind = _wind(top.sub("wind"), base, release)
    receiver = receiver_params(top.sub("receiver"))
    downlink = _downlink(top.sub("downlink"))
    firmware = for_receiver(firmware_config(top.sub("firmware"),
                                            ground_msl_m=release.ground_msl_m), receiver)
    run = _run(top.sub("run"))
    top.finish()
    return Scenario(name=name, description=description, source=str(path or ""),
                    sonde_id=sonde_id, release=release, sonde=sonde, system=system, wind=wind,
                    receiver=receiver, downlink=downlink, firmware=firmware, run=run)


# --- tables ----------------------------------------------------------------------------------
def parse_utc(value: object, r: TableReader, key: str) -> float:
    """POSIX seconds of a TOML date-time or ISO 8601 string, which must be UTC."""
    if isinstance(value, str):
        try:
            value = _dt.datetime.fromisoformat(value.strip().replace("Z", "+00:00"))
        except ValueError:
            raise r.fail(key, "must be an ISO 8601 UTC time like 2025-06-01T12:00:00Z",
                         value) from None
    if not isinstance(value, _dt.datetime):
        raise r.fail(key, "must be a date-time like 2025-06-01T12:00:00Z", value)
    if value.tzinfo is None or value.utcoffset() != _dt.timedelta(0):
        raise r.fail(key, "must be UTC (end it with Z)", value.isoformat())
    t = value.timestamp()
    if not 1_000_000_000 <= t <= 4_000_000_000:  # 2001-09-09 .. 2096: MAVLink's UNIX range
        raise r.fail(key, "must be between 2001-09-09 and 2096", value.isoformat())
    return t


def _release(r: TableReader) -> ReleaseSpec:
    lat = r.number("lat_deg", lo=-85.0, hi=85.0)
    lon = r.number("lon_deg", lo=-180.0, hi=180.0)
    ground = r.number("ground_msl_m", 0.0, lo=-430.0, hi=6000.0)
    given = [k for k in ("alt_msl_m", "alt_msl_ft", "alt_agl_m", "alt_agl_ft") if r.has(k)]
    if len(given) != 1:
        raise ScenarioError(
            f"{r.key('alt_msl_m')}: give the release altitude as exactly one of alt_msl_m, "
            f"alt_msl_ft, alt_agl_m, alt_agl_ft (got {', '.join(given) or 'none'})")
    key = given[0]
    scale = FT_M if key.endswith("_ft") else 1.0
    value = r.number(key, lo=-1.0e9) * scale
    alt = value + ground if "_agl_" in key else value
    if not ground + 100.0 <= alt <= 15000.0:
        raise r.fail(key, f"must put the release 100 m above the ground ({ground:g} m MSL) "
                          "and at most 15000 m MSL", r.table[key])
    kias = r.number("airspeed_kias", 130.0, lo=60.0, hi=350.0)
    heading = r.number("heading_deg", 0.0, lo=0.0, hi=360.0)
    t_utc = parse_utc(r.raw("time_utc", _DEFAULT_TIME_UTC), r, "time_utc")
    delay = r.number("delay_s", 60.0, lo=0.0, hi=7200.0)
    r.finish()
    return ReleaseSpec(lat, lon, alt, ground, kias, heading % 360.0, t_utc, delay)


def _system(r: TableReader) -> SystemSpec:
    name = r.string("name", "C-9")
    if name.strip().lower() == "custom":
        d = r.number("diameter_m", lo=0.1, hi=100.0, open_lo=True)
        area = r.number("reference_area_m2", flat_area_m2(d), lo=0.0, hi=10000.0,
                        open_lo=True)
        cdv = r.number("cd_vertical", 0.80, lo=0.1, hi=3.0)
        cdh = r.number("cd_horizontal", 0.30, lo=0.01, hi=3.0)
        ax = r.number("horizontal_area_m2", horizontal_area_m2(d), lo=0.0, hi=10000.0,
                      open_lo=True)
        mass = r.number("payload_mass_kg", lo=0.0, hi=20000.0, open_lo=True)
        scale_d = r.number("scale_diameter_m", 1.0, lo=0.2, hi=5.0)
        r.finish()
        return SystemSpec("custom", mass, d, area, cdv, cdh, ax, scale_d)
    try:
        canopy = get_system(name)
    except PhysicsError as exc:
        raise r.fail("name", str(exc)) from None
    lo, hi = canopy.payload_mass_range_kg
    default = DEFAULT_C9_PAYLOAD_KG if canopy.name == "C-9" else REQUIRED
    mass = r.number("payload_mass_kg", default, lo=0.5 * lo, hi=2.0 * hi)
    scale_d = r.number("scale_diameter_m", 1.0, lo=0.2, hi=5.0)
    r.finish()
    assert canopy.horizontal_area_m2 is not None
    return SystemSpec(canopy.name, mass, canopy.diameter_m, canopy.reference_area_m2,
                      canopy.cd_vertical, canopy.cd_horizontal, canopy.horizontal_area_m2,
                      scale_d)


def _scaled_sonde(system: SystemSpec) -> SondeSpec:
    """The geometrically similar scale model of ``system`` with the same A/m (seed)."""
    d = system.scale_diameter_m
    full = Canopy(system.name, system.diameter_m, system.reference_area_m2,
                  system.cd_vertical, system.cd_horizontal, system.horizontal_area_m2)
    model = scale_model(full, d)
    mass = system.payload_mass_kg * model.reference_area_m2 / system.reference_area_m2
    assert model.horizontal_area_m2 is not None
    return SondeSpec(mass, d, model.reference_area_m2, model.cd_vertical, model.cd_horizontal,
                     model.horizontal_area_m2, model.name)


def _sonde(r: TableReader) -> SondeSpec:
    base = SondeSpec()
    mass = r.number("mass_kg", base.mass_kg, lo=0.05, hi=50.0)
    d = r.number("canopy_diameter_m", None, lo=0.1, hi=10.0)
    a = r.number("reference_area_m2", None, lo=0.005, hi=100.0)
    try:
        geo = sonde_geometry(canopy_diameter_m=d, reference_area_m2=a, horizontal_area_m2=None,
                             base=SondeGeometry(canopy_diameter_m=base.canopy_diameter_m,
                                                reference_area_m2=base.reference_area_m2,
                                                horizontal_area_m2=base.horizontal_area_m2))
    except GeometryMismatch as exc:
        raise r.fail("reference_area_m2", f"disagrees with canopy_diameter_m = {d:g} m "
                     f"(pi D^2/4 = {exc.flat_area_m2:.4f} m^2)", a) from None
    d, a = geo.canopy_diameter_m, geo.reference_area_m2
    cdv = r.number("cd_vertical", base.cd_vertical, lo=0.1, hi=3.0)
    cdh = r.number("cd_horizontal", base.cd_horizontal, lo=0.01, hi=3.0)
    ax = r.number("horizontal_area_m2", geo.horizontal_area_m2, lo=0.001, hi=100.0)
    name = r.string("name", "scenario sonde")
    re_drag = r.boolean("reynolds_drag", False)
    r.finish()
    return SondeSpec(mass, d, a, cdv, cdh, ax, name, re_drag)


def _wind(r: TableReader, base: Path, release: ReleaseSpec) -> WindSpec:
    default_model = "csv" if r.has("csv") else "sounding" if r.has("file") else "constant"
    model = r.string("model", default_model,
                     choices=("constant", "shear", "sinusoidal", "profile", "csv", "sounding"))
    params: dict[str, Any] = {"model": model}
    try:
        if model == "constant":
            if r.has("east_ms") or r.has("north_ms"):
                e = r.number("east_ms", 0.0, lo=-100.0, hi=100.0)
                n = r.number("north_ms", 0.0, lo=-100.0, hi=100.0)
            else:
                speed = r.number("speed_ms", 10.0, lo=0.0, hi=100.0)
                frm = r.number("from_deg", 270.0, lo=0.0, hi=360.0)
                e, n = (float(x) for x in wind_components(speed, frm))
                params.update(speed_ms=speed, from_deg=frm)
            params.update(east_ms=e, north_ms=n)
            wf: WindField = ConstantWind(e, n)
        elif model == "shear":
            lo_alt = r.number("alt_lo_msl_m", lo=-500.0, hi=30000.0)
            hi_alt = r.number("alt_hi_msl_m", lo=-500.0, hi=30000.0)
            if not hi_alt > lo_alt:
                raise r.fail("alt_hi_msl_m", f"must be above alt_lo_msl_m ({lo_alt:g})",
                             hi_alt)
            s_lo = r.number("speed_lo_ms", lo=0.0, hi=100.0)
            d_lo = r.number("from_lo_deg", lo=0.0, hi=360.0)
            s_hi = r.number("speed_hi_ms", lo=0.0, hi=100.0)
            d_hi = r.number("from_hi_deg", lo=0.0, hi=360.0)
            w_lo = tuple(float(x) for x in wind_components(s_lo, d_lo))
            w_hi = tuple(float(x) for x in wind_components(s_hi, d_hi))
            wf = LinearShear.between(lo_alt, w_lo, hi_alt, w_hi)  # type: ignore[arg-type]
            params.update(alt_lo_msl_m=lo_alt, speed_lo_ms=s_lo, from_lo_deg=d_lo,
                          alt_hi_msl_m=hi_alt, speed_hi_ms=s_hi, from_hi_deg=d_hi)
        elif model == "sinusoidal":
            mean = r.number("mean_ms", 10.0, lo=-100.0, hi=100.0)
            amp = r.number("amplitude_ms", 5.0, lo=0.0, hi=100.0)
            wl = r.number("wavelength_m", 2000.0, lo=10.0, hi=100000.0)
            phase = r.number("phase_deg", 0.0, lo=-360.0, hi=360.0)
            frm = r.number("from_deg", 270.0, lo=0.0, hi=360.0)
            wf = SinusoidalWind(mean, amp, wl, math.radians(phase), frm)
            params.update(mean_ms=mean, amplitude_ms=amp, wavelength_m=wl, phase_deg=phase,
                          from_deg=frm)
        elif model == "profile":
            alt = r.number_list("alt_msl_m", min_len=2)
            if r.has("east_ms") or r.has("north_ms"):
                e_l = r.number_list("east_ms", min_len=2)
                n_l = r.number_list("north_ms", min_len=2)
                _same_len(r, alt, ("east_ms", e_l), ("north_ms", n_l))
                wf = TabulatedWind(alt, e_l, n_l)
                params.update(alt_msl_m=list(alt), east_ms=list(e_l), north_ms=list(n_l))
            else:
                s_l = r.number_list("speed_ms", min_len=2)
                d_l = r.number_list("from_deg", min_len=2)
                _same_len(r, alt, ("speed_ms", s_l), ("from_deg", d_l))
                if min(s_l) < 0:
                    raise r.fail("speed_ms", "must be >= 0", list(s_l))
                wf = TabulatedWind.from_speed_dir(alt, s_l, d_l)
                params.update(alt_msl_m=list(alt), speed_ms=list(s_l), from_deg=list(d_l))
        else:
            key = "csv" if model == "csv" else "file"
            rel = r.string(key)
            path = (base / rel) if not Path(rel).is_absolute() else Path(rel)
            if not path.is_file():
                raise r.fail(key, f"no such file {path}", rel)
            index = r.integer("index", 0, lo=0, hi=100_000) if model == "sounding" else 0
            station = r.string("station", None) if model == "sounding" else None
            try:
                prof = read_profile(path, "profile" if model == "csv" else "auto",
                                    index=index, station=station)
            except PhysicsError as exc:
                raise r.fail(key, str(exc)) from None
            wf = prof.field()
            params.update({key: str(path)})
            if model == "sounding":
                params.update(index=index, station=prof.station, name=prof.name,
                              surface_msl_m=prof.surface_msl_m)
    except PhysicsError as exc:  # a model that physics refuses (e.g. unsorted profile)
        raise ScenarioError(f"{r.where}: {exc}") from None
    de = r.number("drift_e_ms_per_s", 0.0, lo=-1.0, hi=1.0)
    dn = r.number("drift_n_ms_per_s", 0.0, lo=-1.0, hi=1.0)
    d0 = r.number("drift_start_s", 0.0, lo=-7200.0, hi=7200.0)
    if de or dn:
        wf = TimeVaryingWind(wf, t0_s=release.delay_s + d0, drift_e_ms_per_s=de,
                             drift_n_ms_per_s=dn)
        params.update(drift_e_ms_per_s=de, drift_n_ms_per_s=dn, drift_start_s=d0)
    r.finish()
    return WindSpec(model, params, wf)


def _same_len(r: TableReader, alt: tuple[float, ...], *others: tuple[str, tuple[float, ...]]
              ) -> None:
    for key, values in others:
        if len(values) != len(alt):
            raise r.fail(key, f"must have as many values as alt_msl_m ({len(alt)})",
                         list(values))


def _downlink(r: TableReader) -> DownlinkSpec:
    proto = r.string("proto", "nmea", choices=PROTOCOLS)
    baud = r.integer("baud", None, lo=300, hi=10_000_000)
    tx = r.integer("tx_buffer_bytes", 4096, lo=280, hi=1_000_000)
    sentences = r.raw("sentences", "all")
    if sentences == "all":
        kinds = None
    elif isinstance(sentences, list) and sentences and all(
            isinstance(s, str) for s in sentences):
        kinds = tuple(s.strip().upper() for s in sentences)
        bad = [s for s in kinds if len(s) != 3 or not s.isalpha()]
        if bad:
            raise r.fail("sentences", "must be \"all\" or a list of 3-letter sentence types "
                         f"like {', '.join(_SENTENCE_TYPES[:4])}", sentences)
    else:
        raise r.fail("sentences", "must be \"all\" or a list of sentence types", sentences)
    period = r.number("status_period_s", 1.0, lo=0.1, hi=60.0)
    imp_table = r.raw("impairment", None)
    try:
        impairment = parse_impairment(imp_table, where=r.key("impairment"))
    except ProtocolError as exc:
        raise ScenarioError(str(exc), exc.data) from None
    r.finish()
    return DownlinkSpec(proto, baud, tx, kinds, period, impairment)


def _run(r: TableReader) -> RunSpec:
    after = r.number("after_impact_s", 120.0, lo=5.0, hi=7200.0)
    dt = r.number("truth_dt_s", 0.2, lo=0.01, hi=0.5)
    linger = r.number("linger_s", 2.0, lo=0.0, hi=60.0)
    r.finish()
    return RunSpec(after, dt, linger)
