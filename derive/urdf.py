"""The model as URDF, for Pinocchio, RViz and MuJoCo.

Root link ``base`` (the floating base: URDF has no free joint, loaders add it);
one joint per body, named after the body (``wheel_fl`` ... ``arm``); each link
frame is its joint frame, inertial data at the centre of mass.
"""
from __future__ import annotations

import math

import numpy as np

from .model import Model, build_tree


def link_name(model: Model, i: int) -> str:
    return "base" if i == 0 else f"{model.bodies[i].name}_link"


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Roll-pitch-yaw (URDF: R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(pitch)) < 1e-12:
        return math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def _f(x: float) -> str:
    return repr(float(x))


def to_urdf(model: Model, values: dict | None = None) -> str:
    tree = build_tree(model, values=values)
    out = ['<?xml version="1.0"?>', f'<robot name="{model.name}">']
    for i, body in enumerate(model.bodies):
        I = tree.I[i]
        m = I[3, 3]
        c = np.array([I[2, 4], I[0, 5], I[1, 3]]) / m       # from m*skew(c) block
        Ic = I[:3, :3] - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        out += [f'  <link name="{link_name(model, i)}">', '    <inertial>',
                f'      <origin xyz="{_f(c[0])} {_f(c[1])} {_f(c[2])}" rpy="0 0 0"/>',
                f'      <mass value="{_f(m)}"/>',
                f'      <inertia ixx="{_f(Ic[0, 0])}" ixy="{_f(Ic[0, 1])}" ixz="{_f(Ic[0, 2])}" '
                f'iyy="{_f(Ic[1, 1])}" iyz="{_f(Ic[1, 2])}" izz="{_f(Ic[2, 2])}"/>',
                '    </inertial>', '  </link>']
    for i, body in enumerate(model.bodies):
        if i == 0:
            continue
        X = tree.Xtree[i]
        E = X[:3, :3]
        r = -E.T @ X[3:, :3]
        origin = np.array([r[2, 1], r[0, 2], r[1, 0]])
        rpy = _rpy(E.T)
        axis = ["0", "0", "0"]
        axis[body.joint.axis] = "1"
        out += [f'  <joint name="{body.name}" type="revolute">',
                f'    <parent link="{link_name(model, body.parent)}"/>',
                f'    <child link="{link_name(model, i)}"/>',
                f'    <origin xyz="{_f(origin[0])} {_f(origin[1])} {_f(origin[2])}" '
                f'rpy="{_f(rpy[0])} {_f(rpy[1])} {_f(rpy[2])}"/>',
                f'    <axis xyz="{" ".join(axis)}"/>',
                # revolute with wide limits rather than "continuous", so that
                # loaders keep one angle per joint (Pinocchio makes nq = 2 of it)
                '    <limit lower="-1000000.0" upper="1000000.0" effort="1000000.0" velocity="1000.0"/>',
                '  </joint>']
    out.append('</robot>')
    return "\n".join(out) + "\n"
