"""Identification: which effect of the library explains the residual, if any.

Method (documented in docs/identification.md, "Decision"):

1. Residual channels (ssmm/data/channels.py) on the log; the final ``holdout``
   seconds are set aside and used only for the before/after error.
2. Every candidate effect (the library minus the model's active effects; the
   IMU effects only when the log has IMU columns) supplies regressors on the
   channels it shows in.  Linear effects are exactly linear in their parameters;
   a nonlinear one (drive_lag, time_offset) is fitted alone by bounded nonlinear
   least squares and then linearized at its estimate.  Channels are weighted by a
   robust noise scale so that one fit can span several channels.
3. Forward selection over the candidates on the training part.  A candidate
   enters only if all of these hold:
   * information criterion with effective sample sizes: ΔBIC_eff =
     Σ_c n_eff,c ln(SSE_c before / SSE_c after) − k ln(n_eff) > ``bic_min``, with
     n_eff,c of the channel's residual after the fit (Geyer's initial positive
     sequence: autocorrelated residuals count for fewer independent samples);
   * the equivalent likelihood-ratio test is significant after a Bonferroni
     correction over the candidates (p < ``alpha`` / m);
   * blocked cross-validation: fitted on all but one of ``folds`` contiguous time
     blocks and scored on the held-out block, the normalised error falls by more
     than ``cv_min``;
   * the estimate lies within the effect's physical bounds (within 2σ);
   * practical significance: it explains more than ``min_explained`` of the
     residual on the channels it shows in (long logs make negligible
     imperfections statistically significant).
   The best (largest ΔBIC_eff) eligible candidate enters; selection repeats until
   none is eligible, then each chosen effect must survive removal (backward check).
4. Moving-block bootstrap of the training data (blocks of ``block`` s): the
   selection is repeated on every replicate; inclusion probability = share of
   replicates that choose the effect; selected effects need ``inclusion_min``.
   Parameter uncertainty = bootstrap standard deviation.
5. Confounding: for every selected effect, the candidates whose regressors are
   correlated with it (|r| > ``confound_r``) and which alone explain nearly as much
   (ΔBIC_eff within ``confound_bic``) make the decision "confounded"; the report
   names the manoeuvre that separates them (each effect's ``excite``).
6. Whiteness of what remains: Ljung–Box on each channel's final residual
   decimated by the smoothing window (consecutive smoothed samples are correlated
   by construction).  A channel that stays structured — p < ``white_alpha`` /
   (number of channels) and an AR(10) one-step predictor of the decimated residual
   explains more than ``structure_min`` of its variance (white noise: ~10/n) — or
   whose robust scale (MAD) stays above ``excess_max`` times the sensors' noise floor
   (floor.py), or that a library effect explains significantly with a value its other
   channels contradict (a look-alike, see 7), is
   "unexplained" — so are the wheel loads when each sliding wheel's own friction shows the
   diagonals loaded otherwise than a rigid chassis on equal tyres does (a soft or smaller tyre:
   ``wheel_loads`` naming the lighter diagonal, ssmm/data/offsets.py); effects on it are not named, and the report describes what remains
   (spectrum peak, the signals it correlates with, the lag of the strongest
   cross-correlation) and why each library effect was rejected.
7. Channel consistency: an effect that shows in several channels must have one
   value in all of them (χ² test of the channel-wise estimates, p > ``consistency_alpha``):
   a payload explains the arm torque and the wheel loads with the same mass; a torque
   sensor's gain error explains the arm alone and is not named payload.
8. Confidence of every reported estimate: σ from the bootstrap; a systematic-bias
   check (the estimates from the log's halves and with the smoothing window halved
   and doubled); the detection limit of every candidate (the smallest magnitude the
   log would have revealed, from its standard error and the selection's thresholds).

Outcome: ``effect_found`` (physical effects), ``sensor_artifact`` (only
measurement effects, or a sensor's frame misplaced), ``confounded``, ``unexplained``,
``data_quality`` (a clipped or saturated sensor, nothing else found), ``inconclusive``
(nothing found, but effects of the library show only in channels left out),
``no_significant_effect`` (every effect of the library was observable and none is
there).  Sensor frames, limits and unobservable effects: evidence.py.

The stages, one module each: settings.py (the thresholds above), candidates.py (which
effects, and their design on the log), fit.py (the weighted regressors, block statistics and
least squares), selection.py (steps 3 and 7), confidence.py (4 and 8), decision.py (5, 6 and
the outcome), explain.py (what the report says of rejections and remaining structure).  The
statistics that judge a residual: ssmm/data/statistics.py.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from derive.model import Model

from .. import effects as fx
from .. import evidence, heap
from ..channels import channels_by_window
from ..floor import floor_of, noisy_channels
from ..logs import Log, check_duration
from .candidates import candidates, design, effect_id
from .confidence import window_checks
from .decision import decide
from .fit import Design, model_with
from .settings import Settings

__all__ = ["Design", "Settings", "candidates", "decide", "design", "effect_id", "identify", "public"]


def identify(log: Log, model: Model, st: Settings | None = None) -> dict:
    """The decision on the log (the method above), with the evidence of its sensors
    (evidence.py) concluded into it; ``public`` gives what ``ssmm identify --json`` prints."""
    st = st or Settings()
    hold = st.holdout_for(log.duration)
    check_duration(log, hold, st.min_fit)
    checks = evidence.sensor_checks(log, model)        # sensor frames and limits first (evidence.py)
    ids = st.candidates or tuple(fx.EFFECTS)
    D, sig = design(log, model, st, st.residual, ids, checks)
    sig.slim()              # (the design holds its columns: the decision reads the states and a few more)
    heap.trim()

    def floor_with(S, theta):
        """The sensors' floor of each channel for the model with the effects S at theta: what
        is left after them is judged against the machine they describe (a 600 kg payload
        carries the joint-acceleration noise into the arm torque through its inertia)."""
        m = model_with(D, model, S, theta)
        if m is None or not st.noise_floor:
            return {}
        declared = float(log.meta.get("payload", 0.0) or 0.0)
        noisy = noisy_channels(log, m, st.residual, declared)       # (its signals gone before the clean ones)
        return floor_of(channels_by_window(log, m, st.residual, declared, fields=("values", "mask")), noisy)

    def offsets_with(S, flagged, factor):
        """{channel: the residual's mean after the effects S refitted with the smoothing window
        × factor} for the channels `flagged` (offsets.stable: a pipeline bias moves with it)."""
        opts = dataclasses.replace(st.residual, window=st.residual.window * factor)
        try:
            Dw, _ = design(log, model, dataclasses.replace(st, noise_floor=False), opts, S, checks)
        except Exception:          # a window too long/short for this log: no check
            return {}
        if not all(e in Dw.cands for e in S):
            return {}
        th = Dw.solve(S, Dw.stats_for(np.ones(Dw.nblocks)))[0] if S else np.zeros(0)
        return {c: float(np.mean(Dw.residual(S, th, c, Dw.M[c] & (Dw.train | Dw.test)))) * Dw.scale[c]
                for c in flagged if c in Dw.names and (Dw.M[c] & (Dw.train | Dw.test)).any()}
    result = decide(D, sig, model, st, hold, floor_with, offsets_with)
    result["_checks"] = checks
    if st.bias_checks and result["_S"]:
        window_checks(log, model, st, result)
    result["notices"] = list(log.left_out)       # the samples left out: gaps, spikes (logs.py)
    left = {c: why for c, why in {**result["left_out"], **checks["drop"]}.items()
            if log.acc is not None or not c.startswith("imu_")}      # no IMU logged: no IMU to be wrong
    unseen = evidence.unobservable(model, sig.geom.joints, candidates(model, sig.geom.joints, ids), set(D.chans), left)
    evidence.conclude(result, checks, unseen)
    return result


def public(result: dict) -> dict:
    """The machine-readable decision (``ssmm identify --json``); ``notices`` (the log's notice
    lines of samples left out: gaps, isolated spikes) only when there are any."""
    def effect(e):
        out = {"id": e["id"], "parameters": e["parameters"], "uncertainty": e["uncertainty"]}
        for k in ("effect", "options", "systematic", "detection_limit", "halves", "window_halved", "window_doubled"):
            if k in e:
                out[k] = e[k]
        return out
    return {"outcome": result["outcome"],
            "effects": [effect(e) for e in result["effects"]],
            "unexplained": result["unexplained"],
            "rejected": result["rejected"],
            "detection_limits": {e: row["detection_limit"] for e, row in result["candidates"].items()
                                 if "detection_limit" in row},
            "rmse_before": result["rmse_before"], "rmse_after": result["rmse_after"],
            "left_out": result["left_out"], **({"notices": result["notices"]} if result.get("notices") else {}),
            **{k: result[k] for k in ("sensor_frames", "data_quality", "unobservable") if result.get(k)}}
