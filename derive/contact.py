"""Contact-point kinematics: world positions and velocities of every contact
point (paper section 1: 8 base corners, the bucket tip, 32 points per wheel).

Points are listed body by body, in model order, each body's points in the order
of the model file.
"""
from __future__ import annotations

import numpy as np

from . import scalar as sc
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


def contact_law(p, pdot, u, K, D, mu):
    """Compliant point contact with the ground plane z = 0 (paper section 1,
    Featherstone's spatial_v2 ``gcontact``).

    p, pdot: point position and velocity (world); u: tangential ground
    deformation (2).  Returns the force on the machine (3, world) and du/dt (2):

    * penetration δ = -z, normal force f_n = √δ (K δ + D δ̇), never pulling;
    * sticking: f_t = -√δ (K u + D v_t), u̇ = v_t;
    * slipping (|f_t| > μ f_n): f_t scaled onto the cone, u̇ = -(f_t + K √δ u)/(D √δ);
    * out of contact: f = 0, u̇ = -(K/D) u.
    """
    delta, delta_dot = -p[2], -pdot[2]
    vt = (pdot[0], pdot[1])
    sd = sc.sqrt(sc.maximum(delta, 0))
    fn = sc.maximum(sd * (K * delta + D * delta_dot), 0)
    fx, fy = -sd * (K * u[0] + D * vt[0]), -sd * (K * u[1] + D * vt[1])
    ft = sc.sqrt(fx * fx + fy * fy)
    slip = sc.greater(ft, mu * fn)
    scale = sc.where(slip, mu * fn / sc.maximum(ft, 1e-300), 1)
    fx, fy = fx * scale, fy * scale
    in_contact = sc.greater(delta, 0)
    dsd = D * sc.maximum(sd, 1e-300)
    ux = sc.where(in_contact, sc.where(slip, -(fx + K * sd * u[0]) / dsd, vt[0]), -(K / D) * u[0])
    uy = sc.where(in_contact, sc.where(slip, -(fy + K * sd * u[1]) / dsd, vt[1]), -(K / D) * u[1])
    return sv.array([fx, fy, fn]), sv.array([ux, uy])
