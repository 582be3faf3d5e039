"""CARP (computed air release point) from a wind profile, and its Monte Carlo dispersion.

The solver (:func:`solve_carp`) flies the full-size payload forward through the wind profile
with the project's point-mass trajectory (seed eq. 1 in 3-D, :func:`physics.trajectory.
simulate`): it leaves the aircraft at the release altitude with the aircraft's ground velocity
(true airspeed from KIAS along the run-in heading, plus the wind there), decelerates through
the air (the *forward throw*, seed Figure 5) and is carried by the wind down to the target's
elevation (the *drift*). The release point is then corrected by the miss - a fixed-point
iteration ``x <- x + (target - impact(x))`` - until the impact is within ``tol_m`` of the
target. In a wind that depends on altitude (and time) only, the displacement from release to
impact does not depend on where the release is, so the first correction is exact and the
second flight confirms it (residual of centimetres); the loop guards the general case.

Frame: a local-level chart about the target (:class:`physics.geodesy.LocalChart`), east and
north metres, third component altitude MSL. Winds: toward (east, north), m/s.

Dispersion (:func:`monte_carlo`): an ensemble over the seed's error sources, vectorised -

- mass, CDz and Az: relative Gaussian errors (seed: 4 % in m/(CDz Az) moves the impact 100 m
  at 10,000 ft in 10 m/s); defaults 2 %, 3 %, 2 % (1 sigma);
- the horizontal CDx: uniform over the seed's 0.1-0.5 (it matters only while the aircraft's
  speed bleeds off, seed Figures 8 and 9);
- release timing: Gaussian (default 1 s), moving the release along the aircraft's ground
  velocity;
- the wind profile's own sigma (the profile CSV's ``sigma_ms``, per component), correlated in
  altitude as a first-order Gauss-Markov process (default correlation length 500 m), plus an
  optional floor (the wind's change between measurement and drop).

Members differing in mass, drag and release point are flown by the integrator as one ensemble
(per-member body and release arrays). The wind-profile errors enter by linear response: the
payload's horizontal velocity error ``u`` obeys ``du/dt = -k (u - dw(z(t)))`` (seed eq. 1
linearised, ``k = 0.5 rho CDx Ax V / m`` along the nominal trajectory), integrated exactly over
each recorded interval, and the impact moves by the integral of ``u``. The wind errors are a
few tenths of a m/s against airspeeds of 7-70 m/s, so the neglected second-order terms are
centimetres (tests compare it with members flown one by one through perturbed profiles).

Statistics (:func:`dispersion_stats`): CEP50 / CEP90 are the radii about the aim point (the
target) holding 50 % / 90 % of the impacts; the ellipse is the 1-sigma ellipse of the impacts'
covariance about their mean point of impact (MPI), its major axis as a compass bearing.
"""

from ground.carp.dispersion import (
    Deviations,
    Dispersion,
    ErrorSources,
    ResponseWeights,
    WindErrors,
    dispersion_budget,
    dispersion_stats,
    gauss_markov_paths,
    monte_carlo,
    wind_deviations,
    wind_response,
)
from ground.carp.solver import (
    DT_S,
    KIAS_RANGE,
    MAX_RELEASE_DISTANCE_M,
    RECORD_DT_S,
    Approach,
    CarpSolution,
    Drop,
    Fall,
    Payload,
    Target,
    carp_json,
    carp_warnings,
    fall_of,
    fly_payload,
    horizontal_area_m2_of,
    payload_warnings,
    record_every,
    similarity,
    solve_carp,
)

__all__ = ["DT_S", "KIAS_RANGE", "MAX_RELEASE_DISTANCE_M", "RECORD_DT_S", "Approach",
           "CarpSolution", "Deviations", "Dispersion", "Drop", "ErrorSources", "Fall",
           "Payload", "ResponseWeights", "Target", "WindErrors", "carp_json", "carp_warnings",
           "dispersion_budget", "dispersion_stats", "fall_of", "fly_payload",
           "gauss_markov_paths", "horizontal_area_m2_of", "monte_carlo", "payload_warnings",
           "record_every",
           "similarity", "solve_carp", "wind_deviations", "wind_response"]
