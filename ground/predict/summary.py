"""The live predictor's part of the summary JSON: each sonde's predicted impacts and landing,
the payload, the CARP and the prediction's settings and counters (docs/ground.md)."""

from __future__ import annotations

from typing import Any

from ground.carp import Payload, carp_json, carp_warnings, payload_warnings, similarity
from ground.predict.below import BelowMethod
from ground.predict.sonde import iso_utc

#: What the summary says each guess of the winds below assumes.
ASSUMPTIONS = {
    BelowMethod.BOUNDARY_LAYER: "the mean wind below fitted on the measured wind (weaker and "
                                "backed towards the ground: ground.predict.below)",
    BelowMethod.PERSISTENCE: "persistence of the lowest measured wind",
}


def payload_json(live: Any) -> dict[str, Any] | None:
    """The payload section: the plan, its similarity to the sonde, its predicted impact."""
    plan = live.payload_plan
    if plan is None:
        return None
    s = live.sondes.get(live.primary) if live.primary else None
    p = s.payload if s is not None else None
    doc: dict[str, Any] = {**plan.payload.as_json()}
    if plan.release is not None:
        r = plan.release
        doc["release"] = {"lat_deg": r.lat_deg, "lon_deg": r.lon_deg,
                          "alt_msl_m": r.alt_msl_m, "heading_deg": r.heading_deg,
                          "airspeed_kias": r.airspeed_kias, "time_utc": iso_utc(r.time_utc_s)}
    else:
        doc["release"] = {"after_sonde_s": plan.delay_s, "sonde": live.primary,
                          "same_aircraft": True}
    sd = live.sonde
    kz, kx = similarity(plan.payload, Payload("sonde", sd.mass_kg, sd.cd_vertical,
                                              sd.reference_area_m2, sd.cd_horizontal,
                                              sd.horizontal_area_m2))
    doc["similarity"] = {"kz_ratio": round(kz, 4), "kx_ratio": round(kx, 4),
                         "same_trajectory": abs(kz - 1) <= live.cfg.similar_tolerance
                         and abs(kx - 1) <= 5 * live.cfg.similar_tolerance}
    doc["predicted_impact"] = None if p is None else p.as_json()
    doc["based_on"] = None if s is None else ("landing" if s.landed is not None else
                                              "live prediction")
    return doc

def carp_section(live: Any) -> dict[str, Any] | None:
    """The CARP section: the live or final solution and its dispersion, or what it waits for."""
    plan = live.carp_plan
    if plan is None:
        return None
    if live.carp_solution is None:
        return {"status": "waiting for measured winds", "target": {
            "lat_deg": plan.target.lat_deg, "lon_deg": plan.target.lon_deg,
            "elev_msl_m": plan.target.elev_msl_m}}
    warnings = carp_warnings(live.carp_solution)
    if not live.carp_final:
        warnings.append("live CARP: winds below the sonde are assumed, not yet measured")
    doc = carp_json(live.carp_solution, live.carp_dispersion, profile=live.carp_profile,
                    warnings=warnings)
    doc["status"] = "final" if live.carp_final else "live"
    return doc

def apply_to_summary(live: Any, summary: dict[str, Any]) -> dict[str, Any]:
    """Fill the summary JSON (ground.products.build_summary) from a
    :class:`ground.predict.LivePredictor`: each sonde's
    ``predicted_impacts`` and ``predicted_landing``, and top-level ``payload``, ``carp``
    (when asked for) and ``prediction`` (settings, counters). Returns ``summary``."""
    for entry in summary.get("sondes", []):
        sid = entry.get("id")
        entry["predicted_impacts"] = [p.as_json() for p in live.thinned(sid)]
        s = live.sondes.get(sid)
        last = s.predictions[-1] if s is not None and s.predictions else None
        entry["predicted_landing"] = None if last is None else last.as_json()
    if live.payload_plan is not None:
        summary["payload"] = payload_json(live)
        summary.setdefault("warnings", []).extend(payload_warnings(live.payload_plan.payload))
    if live.carp_plan is not None:
        summary["carp"] = carp_section(live)
    summary["prediction"] = {
        "ground_msl_m": live.ground_msl_m,
        "prior": None if live.prior is None else {
            "source": live.prior.source, "format": live.prior.fmt, "name": live.prior.name,
            "station": live.prior.station, "levels": live.prior.levels,
            "sigma_ms": (live.cfg.prior_sigma_ms if live.cfg.prior_sigma_ms is not None
                         else live.structure.prior_sigma_ms)},
        "assumption_below": ASSUMPTIONS[BelowMethod(live.cfg.below)] +
                            (", blended with the prior corrected by the measured misfit"
                             if live.prior is not None else ""),
        "below": below_json(live),
        "wind_structure": live.structure.source,
        "settings": live.cfg.as_json(), "options": live.options,
        "counters": dict(live.counters),
        "last_error": live.last_error,
    }
    if live.ground_msl_m is None:
        summary.setdefault("warnings", []).append(
            "no impact predictions: the ground elevation is unknown (give --ground-msl)")
    return summary

def below_json(live: Any) -> dict[str, Any] | None:
    """The primary sonde's latest belief about the winds below it (method, the sigma of
    its mean wind below, the prior's checked scale and weight), while it descends."""
    s = live.sondes.get(live.primary) if live.primary else None
    if s is None or not s.predictions:
        return None
    last = s.predictions[-1]
    doc: dict[str, Any] = {"method": last.method,
                           "from_alt_msl_m": round(last.from_alt_msl_m, 1)}
    if s.predictor is not None and s.predictor.last_below is not None:
        doc.update(s.predictor.last_below.describe())
    return doc
