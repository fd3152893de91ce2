"""What a log can and cannot be evidence of, checked around the identification.

Before the fit (``sensor_checks``):

* sensor frames (frames_check.py): an IMU whose axes are rotated against the base, an
  odometry of another frame (base_footprint below the base) — the sensor's channels are
  left out (the IMU's ``imu_*``; the odometry's height: ``contact_height``) and the
  finding is a sensor-frame artifact with its estimated rotation or offset, never a
  physical effect (not ``ground_slope`` for a 0.65 m offset, not ``unexplained imu_x``);
* sensor limits and lost rows (quality.py): a clipped IMU axis leaves its channel out
  (its samples at the limit are censored: the rest is biased, so no sample of it is
  evidence); a torque stream pinned at a constant extreme removes those samples (and a
  smoothing window around them) from the channels built on the torques; a torque at the
  joint's effort limit is reported (the actuator saturated: the logged torque is what it
  delivered, the samples stay); dropped rows are counted
  and reported (the residual resamples over them by linear interpolation, never silently).

After the fit (``conclude``):

* unobservable effects: a library effect whose channels are all left out (the model's
  own geometry, ``channels.unusable``, or a check above) cannot be cleared by the
  others: ``no_significant_effect`` becomes ``inconclusive`` naming the effects and the
  channels that would show them;
* the outcome when nothing physical was found: a sensor-frame artifact →
  ``sensor_artifact``; a clipped IMU axis → ``data_quality`` (a pinned torque stream is
  reported, its samples left out: a noise-free log's steady torque repeats one value too); unobservable
  effects → ``inconclusive``.  An effect found on the channels that remain is reported as
  usual, with the findings beside it.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from derive import effects as fx
from derive.ground import FLAT

from . import quality
from .frames_check import frame_findings
from .smoothing import sg_window

IMU_CHANNELS = ("imu_x", "imu_y", "imu_z")


def _ground(log, model):
    return tuple(float(x) for x in fx.ground(model, list(tuple(log.meta.get("ground", FLAT)))))


def sensor_checks(log, model) -> dict:
    """{"sensor_frames", "data_quality": findings; "drop": {channel: reason}; "saturated":
    (n,) bool over the log's rows (torques at a limit) or None}."""
    frames = frame_findings(log, model, _ground(log, model))
    found = quality.findings(log, model)
    drop: dict[str, str] = {}
    for f in frames:
        if f["sensor"] == "imu":
            for c in IMU_CHANNELS:
                drop[c] = f"sensor frame: {f['why']}"
        else:
            drop["contact_height"] = f"sensor frame: {f['why']}"
    saturated = None
    names = list(model.joint_names)
    for f in found:
        if f["id"] == "clipping" and f["column"].startswith("acc_"):
            drop.setdefault("imu_" + f["column"][4:], "data quality: " + quality.describe(f))
        elif f["id"] == "saturated_torque" and not f.get("effort_limit"):
            k = names.index(f["column"][4:])
            at = quality.clipped_mask(log.tau[:, k], {"limit": f["limit"]})
            at |= quality.clipped_mask(log.tau[:, k], {"limit": -f["limit"]})
            saturated = at if saturated is None else saturated | at
    return {"sensor_frames": frames, "data_quality": found, "drop": drop, "saturated": saturated}


def apply_checks(checks: dict | None, log, sig, chans: dict) -> dict:
    """The channels without the ones ``sensor_checks`` leaves out, and without the samples
    within a smoothing window of a saturated torque in the channels built on torques
    (every channel but the IMU's)."""
    if not checks:
        return chans
    out = {c: ch for c, ch in chans.items() if c not in checks["drop"]}
    sat = checks.get("saturated")
    if sat is not None and sat.any():
        half = sg_window(sig.dt, sig.opts) * sig.dt
        ts = log.t[sat]
        k = np.searchsorted(ts, sig.t)
        near = np.full(len(sig.t), np.inf)
        for j in (k - 1, k):
            ok = (j >= 0) & (j < len(ts))
            near[ok] = np.minimum(near[ok], np.abs(sig.t[ok] - ts[j[ok]]))
        bad = near <= half
        out = {c: (ch if c in IMU_CHANNELS else replace(ch, mask=ch.mask & ~bad)) for c, ch in out.items()}
    return out


def unobservable(model, joints, cands, present: set, left_out: dict) -> dict:
    """{effect key: the left-out channels it would show in} for every candidate of the
    library (``cands``: identify.candidates, less the model's own effects) none of whose fitting
    channels remain while some were left out (a log without IMU columns has no IMU to be
    wrong: not counted)."""
    out = {}
    for key, eff, const in cands:
        if eff.id in model.effects:
            continue
        chs = [c for c in eff.channels_on(joints, const) if eff.fits_on(c)]
        if any(c in present for c in chs):
            continue
        lost = [c for c in chs if c in left_out]
        if lost:
            out[key] = lost
    return out


def conclude(result: dict, checks: dict | None, unseen: dict) -> dict:
    """The findings and unobservable effects into the result; the outcome when nothing
    physical was found (module docstring)."""
    checks = checks or {"sensor_frames": [], "data_quality": [], "drop": {}}
    result["sensor_frames"] = checks["sensor_frames"]
    result["data_quality"] = checks["data_quality"]
    result["left_out"] = {**result.get("left_out", {}), **checks["drop"]}
    result["unobservable"] = unseen
    if result["outcome"] == "no_significant_effect":
        limits = [f for f in checks["data_quality"] if f["id"] == "clipping"]
        if checks["sensor_frames"]:
            result["outcome"] = "sensor_artifact"
        elif limits:
            result["outcome"] = "data_quality"
        elif unseen:
            result["outcome"] = "inconclusive"
    return result


def lines(result: dict) -> list:
    """One line per finding and for the unobservable effects (CLI, report, fleet)."""
    out = [f"sensor frame ({f['sensor']}): {f['why']}" for f in result.get("sensor_frames", [])]
    out += [f"data quality: {quality.describe(f)}" for f in result.get("data_quality", [])]
    unseen = result.get("unobservable") or {}
    if unseen:
        chans = sorted({c for v in unseen.values() for c in v})
        out.append(f"not checked: {', '.join(sorted(unseen))} (they show only in {', '.join(chans)}, left out)")
    return out
