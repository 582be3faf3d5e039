"""``chutewind carp``: the aircraft release point (CARP) from a wind profile, and its dispersion.

Thin front end over :mod:`ground.carp` (solver, Monte Carlo) and :mod:`ground.geoexport`
(maps): feet and knots in, the release point out as a table, docs/design.md's CARP JSON, GeoJSON
and KML. See docs/carp.md.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from physics.units import FT_M
from tools.errors import UsageError, check_outputs, check_writable

#: A custom system's drag coefficients unless given: vertical, and horizontal (the seed's).
CUSTOM_CD = 0.80
CUSTOM_CDX = 0.30
#: the choices of --profile-format: "auto" and physics.profiles.FORMATS (repeated here so that
#: --help does not import the station; a test checks they agree)
PROFILE_FORMATS = ("auto", "profile", "uwyo-csv", "uwyo-text", "sharppy", "igra2", "iem-json")

EPILOG = """\
the profile: chutewind's wind profile CSV (the ground station's profile.csv) or a sounding
(University of Wyoming CSV/text, SHARPpy, IGRA 2, IEM RAOB JSON); levels must run one way
without repeats, cover the drop (at most --max-extrapolation-m missing at either end) and have
no hole wider than --max-gap-m (500 m in a profile CSV, 2500 m between a sounding's levels).
example:
  chutewind carp --profile flights/X/profile.csv --target 35.1,-79.0,100 --heading 90 \\
      --kias 130 --altitude-ft 10000 --payload C-9 --mass-kg 112 --geojson drop.geojson
"""


def comma_floats(text: str, what: str, n: tuple[int, ...]) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if len(vals) not in n or not all(math.isfinite(v) for v in vals):
        raise UsageError(f"{what} takes {' or '.join(map(str, n))} finite numbers, "
                         f"got {text!r}")
    return vals


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "carp", help="release point (CARP) from a wind profile, a payload and a target",
        description="Compute the computed air release point: fly the full-size payload "
                    "through the wind profile from the run-in and correct the release point "
                    "until it lands on the target; then a Monte Carlo of the impacts.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--profile", required=True, metavar="CSV",
                   help="wind profile CSV or sounding file")
    p.add_argument("--profile-format", default="auto",
                   choices=PROFILE_FORMATS,
                   help="format of --profile (default: recognised from its content)")
    p.add_argument("--sounding-index", type=int, default=0, metavar="N",
                   help="which sounding of a file of several (IGRA 2, IEM JSON; 0 = first)")
    p.add_argument("--target", required=True, metavar="LAT,LON[,ELEV_M]",
                   help="target latitude, longitude (deg) and elevation (m MSL, default 0)")
    p.add_argument("--heading", required=True, type=float, metavar="DEG",
                   help="run-in true heading (deg)")
    p.add_argument("--kias", required=True, type=float, metavar="KT",
                   help="indicated airspeed at release (knots)")
    alt = p.add_mutually_exclusive_group(required=True)
    alt.add_argument("--altitude-ft", type=float, metavar="FT",
                     help="release altitude above the target (ft AGL)")
    alt.add_argument("--altitude-msl-ft", type=float, metavar="FT",
                     help="release altitude above mean sea level (ft MSL)")
    p.add_argument("--payload", required=True, metavar="C-9|G-12|custom",
                   help="parachute system (custom: give --area-m2)")
    p.add_argument("--mass-kg", required=True, type=float, metavar="KG",
                   help="total descending mass (payload and parachute), kg")
    p.add_argument("--area-m2", type=float, metavar="A", help="custom: vertical reference area")
    p.add_argument("--cd", type=float, metavar="CD",
                   help=f"custom: vertical drag coefficient (default {CUSTOM_CD:.2f})")
    p.add_argument("--cdx", type=float, metavar="CD",
                   help=f"custom: horizontal drag coefficient (default {CUSTOM_CDX:.2f}, seed)")
    p.add_argument("--members", type=int, default=1000, metavar="N",
                   help="Monte Carlo members (default 1000; 0: no dispersion)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="Monte Carlo seed")
    p.add_argument("--sigma-mass-pct", type=float, default=2.0, metavar="PCT",
                   help="mass error, 1 sigma (default 2 %%)")
    p.add_argument("--sigma-cd-pct", type=float, default=3.0, metavar="PCT",
                   help="vertical CD error, 1 sigma (default 3 %%)")
    p.add_argument("--sigma-area-pct", type=float, default=2.0, metavar="PCT",
                   help="reference area error, 1 sigma (default 2 %%)")
    p.add_argument("--cdx-range", default="0.1,0.5", metavar="LO,HI",
                   help="horizontal CD, uniform (default the seed's 0.1,0.5; 'none' fixes it)")
    p.add_argument("--sigma-timing-s", type=float, default=1.0, metavar="S",
                   help="release timing error, 1 sigma (default 1 s)")
    p.add_argument("--wind-sigma-floor-ms", type=float, default=0.0, metavar="MS",
                   help="wind error added to the profile's sigma_ms (per component)")
    p.add_argument("--wind-corr-m", type=float, default=500.0, metavar="M",
                   help="vertical correlation length of the wind errors (default 500 m)")
    p.add_argument("--budget", action="store_true",
                   help="also run each error source alone (the error budget)")
    p.add_argument("--max-gap-m", type=float, default=None, metavar="M",
                   help="widest hole allowed in the profile (default 500 m for a profile CSV, "
                        "2500 m for a sounding, whose significant levels are chosen so that "
                        "the wind is linear between them)")
    p.add_argument("--max-extrapolation-m", type=float, default=250.0, metavar="M",
                   help="most of the drop the profile may leave uncovered at either end "
                        "(default 250 m)")
    p.add_argument("--max-sigma-ms", type=float, default=1.0, metavar="MS",
                   help="ignore profile levels whose sigma_ms is above this (default 1 m/s: "
                        "e.g. the sonde's release transient); 'inf' keeps all")
    p.add_argument("--json", action="store_true", help="print docs/design.md's CARP JSON")
    p.add_argument("--geojson", metavar="F", help="write target, release, impacts, ellipses")
    p.add_argument("--kml", metavar="F", help="the same as KML (Google Earth)")
    return p


def _sources(args: argparse.Namespace) -> Any:
    from ground.carp import ErrorSources

    if args.cdx_range.strip().lower() == "none":
        cdx = None
    else:
        lo, hi = comma_floats(args.cdx_range, "--cdx-range", (2,))
        cdx = (lo, hi)
    return ErrorSources(mass_rel_sigma=args.sigma_mass_pct / 100.0,
                        cd_vertical_rel_sigma=args.sigma_cd_pct / 100.0,
                        area_rel_sigma=args.sigma_area_pct / 100.0, cd_horizontal_range=cdx,
                        timing_sigma_s=args.sigma_timing_s,
                        wind_sigma_floor_ms=args.wind_sigma_floor_ms,
                        wind_corr_length_m=args.wind_corr_m)


def _payload(args: argparse.Namespace) -> Any:
    from ground.carp import Payload

    if not (math.isfinite(args.mass_kg) and args.mass_kg > 0):
        raise UsageError(f"--mass-kg must be > 0, got {args.mass_kg}")
    if args.payload.strip().lower() == "custom":
        if args.area_m2 is None:
            raise UsageError("--payload custom needs --area-m2")
        if not (math.isfinite(args.area_m2) and args.area_m2 > 0):
            raise UsageError(f"--area-m2 must be > 0, got {args.area_m2}")
        return Payload.custom(args.mass_kg, args.area_m2,
                              CUSTOM_CD if args.cd is None else args.cd,
                              CUSTOM_CDX if args.cdx is None else args.cdx)
    for option, value in (("--area-m2", args.area_m2), ("--cd", args.cd), ("--cdx", args.cdx)):
        if value is not None:  # a catalogue system has its own
            raise UsageError(f"{option} is for --payload custom")
    return Payload.from_system(args.payload, args.mass_kg)


def _check_fall_time(payload: Any, release_msl_m: float, agl_m: float) -> None:
    """UsageError for a payload that cannot land within the trajectories' time limit even at
    its steady descent rate at the release (the fastest of its fall: the air is thinnest
    there): an absurd --area-m2 or --mass-kg, said at once rather than after minutes of
    integration."""
    from physics.sensitivity import descent_rate_ms
    from physics.trajectory import T_MAX_S

    fastest = float(descent_rate_ms(payload.mass_kg, payload.cd_vertical,
                                    payload.reference_area_m2, release_msl_m))
    if agl_m > fastest * T_MAX_S:
        raise UsageError(f"the payload would fall for more than {T_MAX_S:.0f} s (at most "
                         f"{fastest:.3g} m/s over {agl_m:.0f} m): check --area-m2 and "
                         "--mass-kg")


def table(doc: dict[str, Any]) -> str:
    """The human-readable CARP (what the command prints without --json)."""
    r, t, a, f, p = doc["release"], doc["target"], doc["aircraft"], doc["fall"], doc["payload"]
    imp = doc["predicted_impact"]
    lines = [
        f"CARP for {p['system']} {p['mass_kg']:g} kg (A/m {p['area_to_mass_m2kg']:.4f} m^2/kg)",
        f"target           {t['lat_deg']:.7f}, {t['lon_deg']:.7f} ({t['elev_msl_m']:.0f} m MSL)",
        f"run-in           {a['heading_deg']:05.1f} deg at {a['airspeed_kias']:g} KIAS "
        f"(TAS {a['tas_ms']:.1f} m/s, ground speed {a['ground_speed_ms']:.1f} m/s, track "
        f"{a['track_deg']:05.1f} deg)",
        f"RELEASE          {r['lat_deg']:.7f}, {r['lon_deg']:.7f} at {r['alt_agl_ft']:,.0f} ft "
        f"AGL ({r['alt_msl_m']:.0f} m MSL)",
        f"                 {r['distance_from_target_m']:,.0f} m from the target, bearing "
        f"{r['bearing_from_target_deg']:05.1f} deg",
        f"fall             {f['time_s']:.0f} s; forward throw {f['forward_throw_m']:,.0f} m, "
        f"wind drift {f['wind_drift_m']:,.0f} m; descends at {f['descent_rate_at_ground_ms']:.1f}"
        " m/s at the ground",
        f"predicted impact {imp['lat_deg']:.7f}, {imp['lon_deg']:.7f} (miss "
        f"{imp['miss_m']:.2f} m after {doc['solver']['iterations']} flights)",
    ]
    d = doc.get("dispersion")
    if d:
        lines.append(f"dispersion       CEP50 {d['cep50_m']:.0f} m, CEP90 {d['cep90_m']:.0f} m; "
                     f"1-sigma ellipse {d['semi_major_m']:.0f} x {d['semi_minor_m']:.0f} m, "
                     f"major axis {d['orientation_deg']:05.1f} deg; MPI {d['mpi_offset_m']:.0f}"
                     f" m off ({d['members']} members, seed {d['seed']})")
    b = doc.get("dispersion_budget")
    if b:
        lines.append("error budget     " + ", ".join(
            f"{k} CEP50 {v['cep50_m']:.0f} m" for k, v in b.items()))
    pr = doc.get("profile")
    if pr:
        lines.append(f"profile          {pr['source']} ({pr['format']}): {pr['levels']} levels "
                     f"{pr['alt_min_msl_m']:.0f}..{pr['alt_max_msl_m']:.0f} m MSL; at release "
                     f"{pr['wind_at_release_ms']:.1f} m/s from {pr['wind_at_release_from_deg']:03.0f}")
    for w in doc.get("warnings", []):
        lines.append(f"warning          {w}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from ground.carp import (
        Approach,
        Target,
        carp_json,
        carp_warnings,
        dispersion_budget,
        monte_carlo,
        solve_carp,
    )
    from ground.geoexport import DropMap, write_geojson, write_kml
    from ground.predict import add_carp_to_map
    from physics.profiles import read_profile

    check_writable("--geojson", args.geojson)
    check_writable("--kml", args.kml)
    check_outputs({"--geojson": args.geojson, "--kml": args.kml}, {"--profile": args.profile})
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    lat, lon, *rest = comma_floats(args.target, "--target", (2, 3))
    target = Target(lat, lon, rest[0] if rest else 0.0)
    if args.altitude_ft is not None:
        agl_m = args.altitude_ft * FT_M
    else:
        msl = args.altitude_msl_ft * FT_M
        if msl <= target.elev_msl_m:
            raise UsageError(f"target unreachable: the release at {args.altitude_msl_ft:,.0f} "
                             f"ft MSL is not above the target ({target.elev_msl_m / FT_M:,.0f}"
                             " ft MSL)")
        agl_m = msl - target.elev_msl_m
    if not math.isfinite(agl_m):
        raise UsageError("the release altitude must be a number")
    approach = Approach(args.heading, args.kias, agl_m)
    payload = _payload(args)
    _check_fall_time(payload, target.elev_msl_m + agl_m, agl_m)
    if args.members != 0 and not 2 <= args.members <= 100_000:
        raise UsageError(f"--members must be 0 or 2..100000, got {args.members}")
    for name in ("max_gap_m", "max_extrapolation_m"):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise UsageError(f"--{name.replace('_', '-')} must be >= 0, got {v}")
    sources = _sources(args)
    profile = read_profile(args.profile, args.profile_format, index=args.sounding_index,
                           strict_order=True)
    if not args.max_sigma_ms > 0:
        raise UsageError(f"--max-sigma-ms must be > 0, got {args.max_sigma_ms}")
    profile, dropped = profile.drop_uncertain(args.max_sigma_ms)
    max_gap = args.max_gap_m
    if max_gap is None:
        max_gap = 500.0 if profile.fmt == "profile" else 2500.0
    profile.check_span(target.elev_msl_m, target.elev_msl_m + agl_m, max_gap_m=max_gap,
                       max_extrapolation_m=args.max_extrapolation_m)
    wind = profile.field()
    sol = solve_carp(payload, target, approach, wind)
    disp = None
    budget = None
    if args.members:
        disp = monte_carlo(sol.drop(), wind, profile, sources, members=args.members,
                           seed=args.seed)
        if args.budget:
            budget = dispersion_budget(sol, wind, profile, sources, members=args.members,
                                       seed=args.seed)
    warnings = carp_warnings(sol)
    if dropped:
        warnings.append(f"{len(dropped)} profile level(s) with sigma above "
                        f"{args.max_sigma_ms:g} m/s ignored: "
                        + ", ".join(f"{z:.0f}" for z in dropped[:10]) + " m MSL")
    doc = carp_json(sol, disp, profile=profile, budget=budget, warnings=warnings)
    if args.geojson or args.kml:
        m = add_carp_to_map(DropMap(f"CARP {payload.system} {payload.mass_kg:g} kg"), sol, disp)
        if args.geojson:
            write_geojson(m, args.geojson)
        if args.kml:
            write_kml(m, args.kml)
    if args.json:
        sys.stdout.write(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    else:
        print(table(doc))
        for f in (args.geojson, args.kml):
            if f:
                print(f"wrote            {f}")
    return 0
