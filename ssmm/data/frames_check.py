"""Sensor frames checked against the model before any physics is fitted: a misplaced frame
is a sensor-frame artifact (with its estimated rotation or offset), never a physical effect.

* IMU axes: the specific force the odometry implies at the base origin, f = dv/dt + ω × v
  − Rᵀ g (in F1), against the measured one; the rotation that best maps the one onto the
  other (Kabsch / Wahba's problem, by SVD) — gravity shows a tilt at rest, the
  accelerations of driving show a yaw.  A rotation beyond ``IMU_ANGLE`` that explains the
  misfit is the IMU's frame, not the base's.
* Odometry height: the base frame's height above the ground against the model's standing
  height (derive/mjcf.py ``standing_height``: the lowest contact on a flat ground); a
  constant offset beyond ``ODOM_OFFSET`` at the odometry's origin (a plane through the
  heights along the path: an undeclared slope tilts them, it does not offset them there)
  is the pose of another frame (a base_footprint below the base), not a ground offset.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import savgol_filter

from derive.ground import FLAT, height_and_slope
from derive.spatial import rotations

IMU_ANGLE = math.radians(3.0)    # a rotation above this is a frame error (mounting tolerance below)
IMU_GAIN = 0.5                   # ... and it removes at least this share of the misfit
ODOM_OFFSET = 0.1                # m: beyond tyre sink and deflection, a constant height error is a frame's
PLANE_SPAN = 2.0                 # m: a path spanning this in x and y fixes a ground plane
SMOOTH = 0.41                    # s: the differentiation window (ssmm/data/log_format.py SMOOTH_WINDOW)


def expected_specific_force(log, gravity) -> np.ndarray:
    """(N, 3) specific force at the F1 origin in F1 that the logged motion implies."""
    out = np.full((log.n, 3), np.nan)
    R = rotations(log.q[:, 3:7])
    g1 = np.einsum("nji,j->ni", R, np.asarray(gravity, dtype=float))       # Rᵀ g
    for lo, hi in log.stretches:
        n = hi - lo
        win = int(round(SMOOTH / max(log.dt, 1e-9))) | 1
        if n < max(win, 7):
            continue
        w, v = log.v[lo:hi, :3], log.v[lo:hi, 3:6]
        dv = savgol_filter(v, win, 3, deriv=1, delta=log.dt, axis=0)
        out[lo:hi] = dv + np.cross(w, v) - g1[lo:hi]
    return out


def kabsch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation R minimising Σ |b_k − R a_k|² (Wahba's problem, SVD)."""
    U, _, Vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(U @ Vt))
    return U @ np.diag([1.0, 1.0, d]) @ Vt


def _rpy(R) -> list:
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    return [math.degrees(math.atan2(R[2, 1], R[2, 2])), math.degrees(pitch), math.degrees(math.atan2(R[1, 0], R[0, 0]))]


def imu_frame(log, model) -> dict | None:
    """The IMU's axes rotated against the base's, or None."""
    if log.acc is None:
        return None
    f = expected_specific_force(log, model.gravity)
    ok = np.isfinite(f).all(axis=1) & np.isfinite(log.acc).all(axis=1)
    if ok.sum() < 20:
        return None
    a, b = f[ok], log.acc[ok]
    R = kabsch(a, b)
    angle = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1) / 2)))
    before = float(np.sqrt(np.mean(np.sum((b - a) ** 2, axis=1))))
    after = float(np.sqrt(np.mean(np.sum((b - a @ R.T) ** 2, axis=1))))
    if angle < IMU_ANGLE or after > (1 - IMU_GAIN) * before:
        return None
    rpy = _rpy(R.T)        # R maps base components onto the IMU's: the IMU frame in the base frame is R^T
    return {"id": "sensor_frame", "sensor": "imu", "angle_deg": math.degrees(angle), "rpy_deg": rpy,
            "misfit_before": before, "misfit_after": after,
            "why": (f"the IMU's axes are rotated {math.degrees(angle):.1f} deg against the base frame "
                    f"(the IMU frame in the base frame: roll, pitch, yaw {', '.join(f'{x:.1f}' for x in rpy)} deg, "
                    "as [extrinsics] takes them): its specific force misfits "
                    f"the odometry's by {before:.3g} m/s^2 RMS, {after:.3g} once rotated; give the IMU's "
                    "extrinsics (/tf_static or the map's [extrinsics])")}


def _offset(xy, h) -> float:
    """The height offset at the odometry's origin: a plane h = a + b x + c y fitted through the
    heights (an undeclared ground slope tilts them along the path; ground_slope's plane), its a;
    the median when the path spans too little ground to fix a plane."""
    h = np.asarray(h, dtype=float)
    if np.min(np.ptp(xy, axis=0)) < PLANE_SPAN:
        return float(np.median(h))
    A = np.column_stack([np.ones(len(h)), xy])
    a, *_ = np.linalg.lstsq(A, h, rcond=None)[0]
    return float(a)


def odometry_frame(log, model, ground=FLAT) -> dict | None:
    """The odometry's pose a constant height away from the base frame's, or None."""
    from derive.mjcf import standing_height  # lazy: the model's geometry
    from derive.model import build_tree  # lazy: the model's geometry
    h0 = standing_height(model, build_tree(model))
    R = rotations(log.q[:, 3:7])
    level = R[:, 2, 2] > math.cos(math.radians(10.0))             # base within 10 deg of level
    if level.sum() < 20:
        return None
    xy = log.q[level, :2]
    z0, sx, sy, bump = ground[0], ground[1], ground[2], ground[3]
    gz = (z0 + sx * xy[:, 0] + sy * xy[:, 1] if bump == 0 else         # a plane: at once
          np.array([float(height_and_slope(ground, x, y)[0]) for x, y in xy]))
    dz = _offset(xy, log.q[level, 2] - gz - h0)
    if abs(dz) < ODOM_OFFSET:
        return None
    return {"id": "sensor_frame", "sensor": "odometry", "offset_z": dz,
            "why": (f"the odometry's pose is {abs(dz):.3g} m {'below' if dz < 0 else 'above'} the base frame "
                    f"(its height above the ground {h0 + dz:.3g} m against the model's {h0:.3g} m standing): "
                    "the pose of another frame (e.g. base_footprint); give its transform (/tf_static or "
                    "[extrinsics]) or the base frame's name ([frames] base)")}


def frame_findings(log, model, ground=FLAT) -> list:
    """The sensor-frame artifacts of a log (an empty list when the frames agree)."""
    return [f for f in (imu_frame(log, model), odometry_frame(log, model, ground)) if f is not None]
