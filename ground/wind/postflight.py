"""The post-flight wind profile: drag from the release transient, noise from the data, and a
sigma that says what the profile does not know.

:func:`post_flight` runs on a wind filter's recorded descent (at landing, at the end of the
data, in a replay):

1. the smoother over the live run (:func:`ground.wind.smoother.smoothed_segments`), thinned
   to at most 2 Hz (:func:`ground.wind.adaptive.decimate`) for this and the EM's E-steps;
2. the horizontal drag from the release transient (:func:`ground.wind.dragfit.fit_transient`),
   which replaces the sonde file's when a transient was seen (and then the drag law is
   trusted in steady descent: :data:`MEASURED_DRAG_SLACK_MS`);
3. the measurement and wind noise the data show, by EM over the smoother
   (:func:`ground.wind.adaptive.learn_noise`), with that drag;
4. each estimate's 1-sigma per component from three independent parts::

       sigma^2 = P_ww                              (the smoother's, under the learned noise)
               + (dw/dz)^2 sigma_z^2               (the altitude it is placed at: the GPS
                                                    altitude error no filter can see)
               + (w - v)^2 (e^sigma_ln_r - 1)^2    (the drag: the lag correction w - v scales
                                                    as 1/k, so one sigma of ln r moves it by
                                                    the factor e^-+sigma_ln_r; the larger side)

   with ``dw/dz = (dw/dt) / (dz/dt)`` the smoothed wind rate over the descent rate.

The estimates keep the :class:`~ground.wind.filter.WindEstimate` fields (``sigma_e_ms`` and
``sigma_n_ms`` now differ).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ground.wind.adaptive import AdaptiveConfig, NoiseFit, decimate, learn_noise
from ground.wind.dragfit import DragEstimate, DragFitConfig, fit_transient
from ground.wind.filter import FilterHistory, WindEstimate
from ground.wind.smoother import SmoothedSegment, segment_estimates, smoothed_segments

#: Once the release transient has measured the horizontal drag (step 2), the drag law is
#: trusted in steady descent: its model error (``FilterConfig.drag_model_error``, sized for
#: canopy inflation and a drag known to a factor of two) then covers only the part of the
#: sonde's horizontal airspeed beyond this, m/s. The lag in steady descent is tau x shear x
#: descent rate: 3.7 s x 0.042 1/s x 7 m/s = 1.1 m/s in the sharpest layer of the real
#: soundings (CYRB, docs/winds.md). Measured: the 112 sounding flights' worst profile 0.124 ->
#: 0.109 m/s (KDRA 0.116 -> 0.068), median unchanged. The real drops show no transient the
#: law follows and keep the file's drag, so they are unchanged; applied to them too (live and
#: post-flight) it made them worse: D-file median 0.15 -> 0.17 m/s, 1 Hz worst 0.47 -> 0.61.
MEASURED_DRAG_SLACK_MS = 2.0


@dataclass(frozen=True)
class PostFlight:
    """The post-flight result: ``estimates`` (one per live estimate, same times), the drag
    measured (``drag``), the noise learnt (``noise``) and the history they come from (the
    sonde with the measured drag, the records with the learned noise)."""

    estimates: list[WindEstimate]
    drag: DragEstimate
    noise: NoiseFit
    history: FilterHistory


def honest_sigmas(segments: list[SmoothedSegment], ln_sigma: float
                  ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per segment, over its emitted steps, the east and north 1-sigma of the module
    docstring (smoother, altitude placement, drag)."""
    out_e, out_n = [], []
    for seg in segments:
        m = seg.emit
        xh, ph, xv, pv = seg.xh[m], seg.ph[m], seg.xv[m], seg.pv[m]
        pww = np.maximum(ph[:, 2, 2], 0.0)
        vz = np.maximum(np.abs(xv[:, 1]), 1.0)
        sz2 = np.maximum(pv[:, 0, 0], 0.0)
        # the lag correction scales as 1/k: one sigma of ln r moves it by a factor
        # e^(+-sigma); the larger side (e^sigma - 1) is the 1-sigma bound
        drag = np.expm1(ln_sigma)
        cols = []
        for c in (0, 1):
            shear = xh[:, 3, c] / vz
            lag = xh[:, 2, c] - xh[:, 1, c]
            cols.append(np.sqrt(pww + shear * shear * sz2 + (lag * drag) ** 2))
        out_e.append(cols[0])
        out_n.append(cols[1])
    return out_e, out_n


def _drag_scale_ln_sigma(segments: list[SmoothedSegment]) -> float:
    """The relative 1-sigma of the smoothed drag scale at the start of the descent."""
    if not segments or not len(segments[0].t):
        return 0.0
    xv, pv = segments[0].xv[0], segments[0].pv[0]
    return float(np.sqrt(max(pv[3, 3], 0.0)) / max(abs(xv[3]), 1e-3))


def post_flight(history: FilterHistory, *, drag_config: DragFitConfig | None = None,
                noise_config: AdaptiveConfig | None = None) -> PostFlight:
    """The post-flight profile of one descent (module docstring)."""
    ncfg = noise_config if noise_config is not None else AdaptiveConfig()
    sub = decimate(history, ncfg.max_rate_hz)
    first = smoothed_segments(sub)
    drag = fit_transient(sub, segment_estimates(sub, first), drag_config,
                         drag_scale_ln_sigma=_drag_scale_ln_sigma(first))
    hist = history
    if drag.observed:
        hist = dataclasses.replace(
            history, sonde=dataclasses.replace(
                history.sonde, cd_horizontal=history.sonde.cd_horizontal * drag.ratio),
            config=dataclasses.replace(history.config,
                                       drag_model_error_above_ms=MEASURED_DRAG_SLACK_MS))
    noise = learn_noise(hist, ncfg, initial=first)
    se, sn = honest_sigmas(noise.segments, drag.ln_sigma)
    est = segment_estimates(noise.history, noise.segments, se, sn)
    return PostFlight(est, drag, noise, noise.history)


__all__ = ["MEASURED_DRAG_SLACK_MS", "PostFlight", "honest_sigmas", "post_flight"]
