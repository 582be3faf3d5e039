"""In-process loopback flights through the link-impairment layer, and how good their products
are against the truth (shared by tests/reliability and benchmarks/bench_faults.py).

The sonde is the real emulator (:func:`firmware_sim.sonde.run_sonde`, virtual time) with the
scenario's ``[downlink.impairment]`` applied by ``protocol.impair`` inside it; the wire is a
raw-log sink (``*.rawlog``: each write one record stamped with the sonde's clock), so the
station (:class:`ground.station.Station`) reads exactly the deliveries the impaired radio
made, at their delivery times, as a live station would have received them.

Figures of merit:

- **wind error**: RMS vector difference between the station's profile (smoothed, 50 m bins)
  and the scenario's true wind at the bin centres, over the bins from 100 m above the ground
  to 200 m below the release (the range the station tests use: the top bins hold the
  canopy's acceleration from aircraft speed, the lowest ones the landing);
- **impact error**: the miss distance of a trajectory flown from the true release state
  through the *measured* profile (constant beyond its ends) against the true impact, the
  same sonde and physics on both sides - the error a release-point computation inherits
  from the wind the station measured.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from firmware_sim.scenario import Scenario, parse_scenario, shipped_scenarios
from firmware_sim.sonde import SondeRun, run_sonde
from firmware_sim.world import Truth, fly_truth
from ground.sonde import SondeParams
from ground.station import Station, Update
from physics.trajectory import fly_from
from physics.wind import TabulatedWind, components_of
from protocol.clock import VirtualClock
from protocol.links import open_link
from protocol.links.base import Chunk
from protocol.rawlog import read_rawlog


def scenario_with(base: str = "shear", **tables: dict[str, Any]) -> Scenario:
    """A shipped scenario with some tables' keys replaced (``downlink={"baud": 38400}``);
    nested tables as dotted names (``**{"downlink.impairment": {"loss": 0.3}}``)."""
    path = shipped_scenarios()[base]
    doc = copy.deepcopy(tomllib.loads(path.read_text()))
    for name, values in tables.items():
        node = doc
        for part in name.split("."):
            node = node.setdefault(part, {})
        node.update(values)
    return parse_scenario(doc, path)


def station_sonde(sc: Scenario) -> SondeParams:
    """The station's model of the scenario's sonde (the same parachute)."""
    s = sc.sonde
    return SondeParams(name=s.name, mass_kg=s.mass_kg, canopy_diameter_m=s.canopy_diameter_m,
                       reference_area_m2=s.reference_area_m2, cd_vertical=s.cd_vertical,
                       cd_horizontal=s.cd_horizontal, horizontal_area_m2=s.horizontal_area_m2)


@dataclass
class Loopback:
    """One flown loopback flight and what the station made of it."""

    scenario: Scenario
    run: SondeRun
    truth: Truth
    chunks: list[Chunk]
    station: Station
    updates: list[Update] = field(default_factory=list)
    #: the live impact predictor's outputs (ground.predict.live) when it was subscribed
    predictions: list[Any] = field(default_factory=list)

    @property
    def sonde_id(self) -> str:
        ids = list(self.station.sondes)
        assert len(ids) == 1, ids
        return ids[0]

    def of_kind(self, kind: str) -> list[Update]:
        return [u for u in self.updates if u.kind == kind]


def fly_loopback(sc: Scenario, tmp_path: Path, *, proto: str | None = None,
                 name: str = "wire", predict: bool = False, **station_kw: Any) -> Loopback:
    """Fly ``sc`` in virtual time through its impairment into a raw-log sink, then feed the
    recorded deliveries to a station (which also gets ``station_kw``); with ``predict`` the
    live impact predictor is subscribed to it and its outputs kept (a quarter of the work)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    wire = tmp_path / f"{name}.rawlog"
    clock = VirtualClock()
    truth = fly_truth(sc)
    link = open_link(str(wire), clock=clock)
    try:
        run = run_sonde(sc, link, proto=proto, clock=clock, truth=truth)
    finally:
        link.close()
    chunks = list(read_rawlog(wire))
    from ground.predict.live import LivePredictor

    st = Station(sonde=station_sonde(sc), ground_msl_m=sc.release.ground_msl_m, **station_kw)
    lb = Loopback(sc, run, truth, chunks, st)
    st.subscribe(lb.updates.append)
    if predict:
        live = LivePredictor(st.sonde, ground_msl_m=sc.release.ground_msl_m)
        st.subscribe(live.observe)
        live.subscribe(lb.predictions.append)
    st.feed_all(chunks)
    st.finish()
    return lb


def true_wind(sc: Scenario, alt_msl_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e, n = components_of(sc.wind.field, np.asarray(alt_msl_m, dtype=float), 0.0)
    return np.asarray(e, dtype=float), np.asarray(n, dtype=float)


def wind_error_ms(lb: Loopback, sonde: str | None = None) -> tuple[float, int]:
    """(RMS vector error m/s, bins compared) of the station's profile (module docstring)."""
    sid = sonde if sonde is not None else lb.sonde_id
    rows = lb.station.profile(sid)
    ground = lb.scenario.release.ground_msl_m
    top = lb.scenario.release.alt_msl_m - 200.0
    sel = [r for r in rows if ground + 100.0 <= r.alt_msl_m <= top]
    if not sel:
        return math.inf, 0
    alt = np.array([r.alt_msl_m for r in sel])
    te, tn = true_wind(lb.scenario, alt)
    de = np.array([r.wind_e_ms for r in sel]) - te
    dn = np.array([r.wind_n_ms for r in sel]) - tn
    return float(np.sqrt(np.mean(de ** 2 + dn ** 2))), len(sel)


def impact_error_m(lb: Loopback, sonde: str | None = None) -> float:
    """Miss distance (m) of the release flown through the measured profile (docstring)."""
    sid = sonde if sonde is not None else lb.sonde_id
    rows = lb.station.profile(sid)
    if len(rows) < 2:
        return math.inf
    alt = np.array([r.alt_msl_m for r in rows])
    wind = TabulatedWind(alt, [r.wind_e_ms for r in rows], [r.wind_n_ms for r in rows])
    tr = lb.truth
    body = lb.scenario.sonde.body()
    t0 = tr.release_t_s
    pos0, vel0 = tr.sample(np.array([t0 + 1e-6]))
    traj = fly_from(pos0, vel0, t0, body, wind, ground_msl_m=tr.ground_msl_m, dt_s=0.2)
    d = traj.impact_pos_m[0, :2] - tr.impact_pos_m[:2]
    return float(math.hypot(d[0], d[1]))


def reference_impact_error_m(lb: Loopback) -> float:
    """The same computation through the *true* wind: the floor of :func:`impact_error_m`
    (integration, no wind error at all)."""
    tr = lb.truth
    t0 = tr.release_t_s
    pos0, vel0 = tr.sample(np.array([t0 + 1e-6]))
    traj = fly_from(pos0, vel0, t0, lb.scenario.sonde.body(), lb.scenario.wind.field,
                    ground_msl_m=tr.ground_msl_m, dt_s=0.2)
    d = traj.impact_pos_m[0, :2] - tr.impact_pos_m[:2]
    return float(math.hypot(d[0], d[1]))
