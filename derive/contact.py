"""Contact-point kinematics: world positions and velocities of every contact
point (paper section 1: 8 base corners, the bucket tip, 32 points per wheel).

Points are listed body by body, in model order, each body's points in the order
of the model file.
"""
from __future__ import annotations

import numpy as np

from . import spatial as sv
from .dynamics import _identity, _vec, link_transforms
from .model import Tree


def body_poses_and_velocities(tree: Tree, q, v, let=_identity):
    """Per body: ^iX_1 (base -> body coordinates) and the body's spatial velocity
    in its own coordinates."""
    q, v = _vec(q), _vec(v)
    Xup = link_transforms(tree, q, let)
    X1 = [np.eye(6)]
    vel = [v[:6]]
    for i in range(1, tree.nb):
        p = tree.parent[i]
        k = tree.joints[i].axis
        vJ = np.zeros(6, dtype=v.dtype)
        vJ[k] = v[5 + i]
        X1.append(let(Xup[i] @ X1[p]))
        vel.append(let(Xup[i] @ vel[p] + vJ))
    return X1, vel


def contact_kinematics(tree: Tree, q, v, let=_identity):
    """Positions (n, 3) and velocities (n, 3) of all contact points, world frame."""
    q, v = _vec(q), _vec(v)
    R = let(sv.quat_to_rot(q[3], q[4], q[5], q[6]))
    X1, vel = body_poses_and_velocities(tree, q, v, let)
    pos, vels = [], []
    for i in range(tree.nb):
        E = X1[i][:3, :3]                       # base -> body rotation
        Rb = let(R @ E.T)                       # body -> world
        o = sv.transform_point(sv.inv_plux(X1[i]), [0, 0, 0])   # body origin in F1
        w, u = vel[i][:3], vel[i][3:]
        for p in tree.contact_points[i]:
            p = sv.array(list(p))
            pos.append(q[:3] + R @ o + Rb @ p)
            vels.append(Rb @ (u + np.cross(w, p)))
    if not pos:
        return sv.array(np.zeros((0, 3))), sv.array(np.zeros((0, 3)))
    return sv.array(pos), sv.array(vels)
