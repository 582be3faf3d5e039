"""What the live predictor is asked to keep up to date - the payload and the CARP - and what
it publishes (:class:`PredictionUpdate`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ground.carp import Approach, CarpSolution, Dispersion, ErrorSources, Payload, Target
from ground.errors import GroundError
from ground.predict.sonde import ImpactPrediction


@dataclass(frozen=True)
class PayloadRelease:
    """A payload's own release: WGS84 point, altitude MSL (m), heading (deg), KIAS, UTC."""

    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    heading_deg: float
    airspeed_kias: float
    time_utc_s: float | None = None


@dataclass(frozen=True)
class PayloadPlan:
    """The full-size payload: released ``delay_s`` after the sonde from the same aircraft on
    the same run-in (the similarity case, module docstring), or at its own ``release``;
    ``sources`` its own errors (mass, drag, area, horizontal drag, release timing), which
    its predicted impact's spread carries as the CARP's does."""

    payload: Payload
    delay_s: float | None = 0.0
    release: PayloadRelease | None = None
    sources: ErrorSources = ErrorSources()

    def __post_init__(self) -> None:
        if (self.delay_s is None) == (self.release is None):
            raise GroundError("a payload is released either delay_s after the sonde or at its "
                              "own release point, not both")
        if self.delay_s is not None and not (math.isfinite(self.delay_s)
                                             and abs(self.delay_s) <= 3600):
            raise GroundError(f"payload delay must be within an hour, got {self.delay_s} s")


@dataclass(frozen=True)
class CarpPlan:
    """A CARP to keep up to date from the live profile."""

    target: Target
    approach: Approach
    payload: Payload
    sources: ErrorSources = ErrorSources()
    members: int = 1000
    seed: int = 0


@dataclass(frozen=True)
class PredictionUpdate:
    """What the live predictor published: ``kind`` ``sonde_impact`` (``prediction``),
    ``payload_impact`` (``prediction``), ``carp`` (``solution``, ``dispersion``)."""

    kind: str
    sonde: str
    t_s: float | None
    prediction: ImpactPrediction | None = None
    solution: CarpSolution | None = None
    dispersion: Dispersion | None = None
