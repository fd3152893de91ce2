"""Sensor frames: what a bag's data are expressed in, and the move into the model's base frame.

A robot publishes its odometry for ``base_footprint`` and its IMU in ``imu_link``; the log
(and the model) speak of the base frame F1.  The fixed transforms between them come from
the bag's /tf_static, from the topic map's ``[extrinsics.<frame>]`` tables and from the
model's own named frames on the base (derive/fixed.py), in that order of precedence.

* odometry of a child frame C: the pose of F1 is T_wC T_CF1; its twist (in C, REP-105)
  becomes ω_F1 = Rᵀ ω_C and v_F1 = Rᵀ (v_C + ω_C × p), with (R, p) the pose of F1 in C;
* an IMU in frame S at p_S (in F1): the specific force at the F1 origin is
  R_S f_S − (α × p_S + ω × (ω × p_S)) (rigid-body kinematics; α = dω/dt of the base).

Quaternions are (x, y, z, w) as in ROS; rotations are Hamilton, R maps the child frame's
coordinates into the parent's (derive/spatial.py ``quat_to_rot`` order w, x, y, z).
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from derive.spatial import quat_to_rot


def rot_xyzw(q) -> np.ndarray:
    x, y, z, w = (float(c) for c in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return np.asarray(quat_to_rot(w / n, x / n, y / n, z / n), dtype=float)


def rpy_rot(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


class FrameTree:
    """Fixed transforms between named frames; ``pose(a, b)`` = (R, p) of frame b in frame a."""

    def __init__(self):
        self.edges: dict = {}            # frame -> {neighbour: (R, p) of the neighbour in frame}
        self.source: dict = {}           # (parent, child) -> where the transform came from

    def add(self, parent: str, child: str, R: np.ndarray, p, source: str) -> None:
        if (parent, child) in self.source or (child, parent) in self.source:
            return                       # the first source wins (the bag's own over the map's ...)
        p = np.asarray(p, dtype=float)
        self.edges.setdefault(parent, {})[child] = (R, p)
        self.edges.setdefault(child, {})[parent] = (R.T, -R.T @ p)
        self.source[(parent, child)] = source

    def pose(self, a: str, b: str):
        """(R, p): b's axes and origin in a's coordinates; None when not connected."""
        if a == b:
            return np.eye(3), np.zeros(3)
        seen, todo = {a: (np.eye(3), np.zeros(3))}, deque([a])
        while todo:
            f = todo.popleft()
            Rf, pf = seen[f]
            for g, (R, p) in self.edges.get(f, {}).items():
                if g not in seen:
                    seen[g] = (Rf @ R, pf + Rf @ p)
                    if g == b:
                        return seen[g]
                    todo.append(g)
        return None


def odometry_in_base(quat_xyzw, pos, ang, lin, R, p):
    """Pose and body twist of F1 from those of a child frame C, (R, p) the pose of F1 in C."""
    x, y, z, w = quat_xyzw.T
    Rw = np.moveaxis(np.asarray(quat_to_rot(w, x, y, z), dtype=float), -1, 0)     # (M, 3, 3): C -> world
    pos_b = pos + np.einsum("mij,j->mi", Rw, p)
    Rb = Rw @ R
    quat_b = _quat_xyzw(Rb)
    ang_b = ang @ R                                    # Rᵀ ω
    lin_b = (lin + np.cross(ang, p)) @ R
    return quat_b, pos_b, ang_b, lin_b


def imu_in_base(f_s, R, p, omega, t):
    """Specific force at the F1 origin in F1 from an IMU at p (F1) with axes R (S -> F1)."""
    f = f_s @ R.T
    if not np.any(p):
        return f
    alpha = np.gradient(omega, t, axis=0) if len(t) > 2 else np.zeros_like(omega)
    return f - np.cross(alpha, p) - np.cross(omega, np.cross(omega, p))


def _quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (M, 3, 3) -> unit quaternions (M, 4) x, y, z, w, the sign kept
    continuous from sample to sample (w >= 0 at the first)."""
    from scipy.spatial.transform import Rotation  # lazy: SciPy only when a frame is moved
    q = Rotation.from_matrix(R).as_quat()
    if len(q) and q[0, 3] < 0:
        q[0] *= -1
    flip = np.cumsum(np.einsum("ij,ij->i", q[1:], q[:-1]) < 0) % 2 == 1
    q[1:][flip] *= -1
    return q
