"""The ground station's prediction options (``chutewind ground``, ``hub``, ``replay``,
``review``): the arguments, the :class:`ground.predict.LivePredictor` they ask for, and their
record in a flight folder.

A predictor made here carries the options that made it (``LivePredictor.options``: the prior
as the file it was read from, ``--prior-from`` resolved to that file); the summary keeps them
as ``prediction.options`` and :func:`apply_recorded` gives them back to a replay or review of
the folder, group by group, where the command line gives none of a group. See docs/cli.md.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from physics.units import FT_M
from tools.cmd_carp import comma_floats
from tools.errors import UsageError

#: the choices of --below and the default --prior-sigma-ms, as ground.predict.below states
#: them (repeated here so that --help does not import the station; a test checks they agree)
BELOW_CHOICES = ("boundary_layer", "persistence")
PRIOR_SIGMA_DEFAULT = 2.744
#: The defaults of the options that have one (argparse names).
DEFAULTS: dict[str, object] = {"prior_index": 0, "below": BELOW_CHOICES[0],
                               "carp_members": 1000, "predict_every_s": 1.0}
#: The prediction options (argparse names) in the groups a flight folder's record gives back
#: together or not at all: a prior given again takes none of the recorded prior's station,
#: index or sigma; a payload given again none of the recorded mass.
OPTION_GROUPS: dict[str, tuple[str, ...]] = {
    "prior": ("prior", "prior_station", "prior_index", "prior_from", "prior_sigma_ms"),
    "payload": ("payload", "mass_kg", "payload_delay_s"),
    "carp": ("target", "heading", "kias", "altitude_ft", "carp_members"),
    "below": ("below",),
    "every": ("predict_every_s",),
}
#: The JSON type each recorded option must have (anything else: the group is not used).
_KINDS: dict[str, tuple[type, ...]] = {
    "prior": (str,), "prior_station": (str,), "prior_index": (int,), "prior_from": (str,),
    "prior_sigma_ms": (int, float), "payload": (str,), "mass_kg": (int, float),
    "payload_delay_s": (int, float), "target": (str,), "heading": (int, float),
    "kias": (int, float), "altitude_ft": (int, float), "carp_members": (int,),
    "below": (str,), "predict_every_s": (int, float)}


def add_prediction_arguments(p: argparse.ArgumentParser, *, from_folder: bool = False
                             ) -> None:
    """The station's prediction options (``chutewind ground``, ``hub``, ``replay``,
    ``review``). ``from_folder``: a command that reads a flight folder, whose recorded
    options stand where these are not given (their defaults are then None until
    :func:`apply_recorded` fills them)."""
    g = p.add_argument_group(
        "impact prediction and CARP",
        "the sonde's predicted landing is always computed when the ground elevation is "
        "known; give a payload to predict its impact, and a target for the live CARP")
    g.add_argument("--prior", metavar="FILE",
                   help="prior wind profile (a forecast or an earlier sounding: profile CSV, "
                        "UWyo, SHARPpy, IGRA 2, IEM JSON), blended below the sonde with what "
                        "it measures")
    g.add_argument("--prior-station", metavar="ID",
                   help="which station's sounding of a --prior file of several (IEM JSON)")
    g.add_argument("--prior-index", type=int, default=0, metavar="N",
                   help="which sounding of a --prior file of several (0 = first)")
    g.add_argument("--prior-from", metavar="FLIGHT_DIR",
                   help="the prior is an earlier sonde's measured profile: FLIGHT_DIR's "
                        "profile.csv, or the newest flight folder in FLIGHT_DIR that has one")
    g.add_argument("--prior-sigma-ms", type=float, default=None, metavar="MS",
                   help="the prior's 1-sigma error per component (default "
                        f"{PRIOR_SIGMA_DEFAULT} m/s, fitted on 12-h changes of real "
                        "soundings; checked in flight against the measured misfit)")
    g.add_argument("--below", choices=BELOW_CHOICES, default=BELOW_CHOICES[0],
                   help="guess of the winds below the sonde without a prior (default "
                        f"{BELOW_CHOICES[0]}: fitted on real soundings; persistence: the "
                        "wind at the sonde held to the ground)")
    g.add_argument("--payload", metavar="C-9|G-12", help="the full-size payload")
    g.add_argument("--mass-kg", type=float, metavar="KG", help="payload mass (kg)")
    g.add_argument("--payload-delay-s", type=float, default=None, metavar="S",
                   help="the payload leaves the same aircraft S s after the sonde (default 0 "
                        "when --payload is given)")
    g.add_argument("--target", metavar="LAT,LON[,ELEV_M]", help="CARP target")
    g.add_argument("--heading", type=float, metavar="DEG", help="CARP run-in heading")
    g.add_argument("--kias", type=float, metavar="KT", help="CARP airspeed")
    g.add_argument("--altitude-ft", type=float, metavar="FT", help="CARP release, ft AGL")
    g.add_argument("--carp-members", type=int, default=1000, metavar="N",
                   help="Monte Carlo members of the final CARP (default 1000)")
    g.add_argument("--predict-every-s", type=float, default=1.0, metavar="S",
                   help="seconds of data between sonde predictions (default 1)")
    g.add_argument("--no-predict", action="store_true", help="no impact predictions")
    if from_folder:
        p.set_defaults(**dict.fromkeys(DEFAULTS))


def live_predictor_from_args(args: argparse.Namespace, sonde: Any,
                             ground_msl_m: float | None, bin_m: float) -> Any:
    """The :class:`ground.predict.LivePredictor` the options ask for (None with
    ``--no-predict``). UsageError / GroundError for inconsistent options."""
    from ground.carp import Approach, Payload, Target
    from ground.predict import CarpPlan, LivePredictor, PayloadPlan, PredictConfig

    if getattr(args, "no_predict", False):
        given = [k for keys in OPTION_GROUPS.values() for k in keys
                 if getattr(args, k, None) not in (None, DEFAULTS.get(k))]
        if given:  # they would be ignored (a prior not even read)
            raise UsageError("--no-predict contradicts " + ", ".join(
                f"--{k.replace('_', '-')}" for k in given))
        return None
    prior = prior_from_args(args)
    payload = None
    if args.payload is not None:
        if args.mass_kg is None:
            raise UsageError("--payload needs --mass-kg")
        if not (math.isfinite(args.mass_kg) and args.mass_kg > 0):
            raise UsageError(f"--mass-kg must be > 0, got {args.mass_kg}")
        payload = Payload.from_system(args.payload, args.mass_kg)
    elif args.mass_kg is not None or args.payload_delay_s is not None:
        raise UsageError("--mass-kg and --payload-delay-s need --payload")
    carp = None
    carp_opts = (args.target, args.heading, args.kias, args.altitude_ft)
    if any(v is not None for v in carp_opts):
        if not all(v is not None for v in carp_opts) or payload is None:
            raise UsageError("a live CARP needs --target, --heading, --kias, --altitude-ft and "
                             "--payload/--mass-kg")
        lat, lon, *rest = comma_floats(args.target, "--target", (2, 3))
        elev = rest[0] if rest else (ground_msl_m if ground_msl_m is not None else 0.0)
        carp = CarpPlan(Target(lat, lon, elev),
                        Approach(args.heading, args.kias, args.altitude_ft * FT_M), payload,
                        members=args.carp_members)
    plan = None
    if payload is not None:
        plan = PayloadPlan(payload, delay_s=args.payload_delay_s or 0.0)
    if not (math.isfinite(args.predict_every_s) and args.predict_every_s > 0):
        raise UsageError(f"--predict-every-s must be > 0, got {args.predict_every_s}")
    sigma = args.prior_sigma_ms
    if sigma is not None and not (math.isfinite(sigma) and sigma > 0):
        raise UsageError(f"--prior-sigma-ms must be > 0, got {sigma}")
    if sigma is not None and prior is None:
        raise UsageError("--prior-sigma-ms needs --prior or --prior-from")
    return LivePredictor(sonde, ground_msl_m=ground_msl_m, prior=prior,
                         config=PredictConfig(min_interval_s=args.predict_every_s,
                                              below=args.below, prior_sigma_ms=sigma),
                         payload=plan, carp=carp, bin_m=bin_m,
                         options=recorded_options(args, prior))


def prior_from_args(args: argparse.Namespace) -> Any:
    """The prior profile ``--prior`` / ``--prior-from`` ask for, or None. UsageError for
    both at once or a flight folder without a measured profile; ProfileError and
    FileNotFoundError from the reader."""
    from physics.profiles import read_profile

    if args.prior and args.prior_from:
        raise UsageError("give --prior or --prior-from, not both")
    if args.prior_from:
        return read_profile(earlier_profile(args.prior_from))
    if args.prior:
        return read_profile(args.prior, index=args.prior_index, station=args.prior_station)
    if args.prior_station is not None or args.prior_index:
        raise UsageError("--prior-station and --prior-index need --prior")
    return None


def earlier_profile(folder: str) -> str:
    """The measured profile of an earlier sonde: ``folder/profile.csv``, else that of the
    newest flight folder inside ``folder`` (their names are UTC times) that has one with
    levels. UsageError if there is none."""
    from pathlib import Path

    from ground.folders import PROFILE_NAME

    d = Path(folder)
    if not d.is_dir():
        raise UsageError(f"--prior-from {folder}: not a folder")
    candidates = [d / PROFILE_NAME] + [p / PROFILE_NAME for p in
                                        sorted((q for q in d.iterdir() if q.is_dir()),
                                               reverse=True)]
    for c in candidates:
        if c.is_file() and _has_levels(c):
            return str(c)
    raise UsageError(f"--prior-from {folder}: no flight folder there with a measured "
                     f"{PROFILE_NAME}")


def _has_levels(path: Any) -> bool:
    """True when a profile CSV holds at least one level after its header."""
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8", errors="replace").splitlines()
                 if ln.strip() and not ln.lstrip().startswith("#")]
    except OSError:
        return False
    return len(lines) > 1


def recorded_options(args: argparse.Namespace, prior: Any) -> dict[str, Any]:
    """The options that made a predictor, as the summary records them: every option of
    :data:`OPTION_GROUPS` by its argparse name, the prior as the absolute path of the file
    read (``--prior-from`` resolved to it)."""
    doc = {k: getattr(args, k, None) for keys in OPTION_GROUPS.values() for k in keys}
    if prior is not None:
        doc["prior"] = str(Path(prior.source).resolve()) if prior.source else None
        doc["prior_from"] = None
        if args.prior_from:
            doc["prior_station"], doc["prior_index"] = None, 0
    return doc


def summary_hook(live: Any) -> Callable[[dict[str, Any]], dict[str, Any]]:
    """The session's summary hook for a predictor made here: its sections, or - with
    ``--no-predict`` (``live`` None) - the record that the flight ran without predictions
    (``prediction.options = {"no_predict": true}``), which a replay of the folder follows."""
    if live is not None:
        return live.apply_to_summary

    def without(doc: dict[str, Any]) -> dict[str, Any]:
        doc["prediction"] = {"options": {"no_predict": True}}
        return doc

    return without


def apply_recorded(args: argparse.Namespace, recorded: dict[str, Any] | None) -> list[str]:
    """Give a replay or review the prediction options its flight folder recorded
    (``recorded``: the summary's ``prediction.options``, ``{"no_predict": True}`` for a
    flight that ran without predictions; None: nothing recorded), group by group where the
    command line gives none of a group (:data:`OPTION_GROUPS`), then the defaults. Returns
    notes on what of the record could not be used (a prior file gone, a value of the wrong
    type): those groups are left out."""
    notes: list[str] = []
    given = {k for keys in OPTION_GROUPS.values() for k in keys
             if getattr(args, k, None) is not None}
    if recorded and not args.no_predict:
        if recorded.get("no_predict") is True:
            args.no_predict = not given
        else:
            _take_groups(args, recorded, given, notes)
    for k, v in DEFAULTS.items():
        if getattr(args, k, None) is None:
            setattr(args, k, v)
    return notes


def _take_groups(args: argparse.Namespace, recorded: dict[str, Any], given: set[str],
                 notes: list[str]) -> None:
    """The recorded options of every group none of whose options is ``given``, whose values
    have their JSON types and, for the prior, whose file is still there (that note last)."""
    gone: list[str] = []
    for group, keys in OPTION_GROUPS.items():
        if given.intersection(keys):
            continue
        bad = [k for k in keys if recorded.get(k) is not None
               and (isinstance(recorded[k], bool) or not isinstance(recorded[k], _KINDS[k]))]
        if bad:
            notes.append(f"the flight's recorded {group} options are unusable "
                         f"({', '.join(f'{k}={recorded[k]!r}' for k in bad)}): left out")
            continue
        for k in keys:
            setattr(args, k, recorded.get(k))
        if group == "prior" and args.prior is not None and not Path(args.prior).is_file():
            gone.append(f"the flight's prior {args.prior} is gone: replayed without it (give "
                        "--prior to use another)")
            for k in keys:
                setattr(args, k, None)
    notes += gone


__all__ = ["BELOW_CHOICES", "DEFAULTS", "OPTION_GROUPS", "PRIOR_SIGMA_DEFAULT",
           "add_prediction_arguments", "apply_recorded", "earlier_profile",
           "live_predictor_from_args", "prior_from_args", "recorded_options", "summary_hook"]
