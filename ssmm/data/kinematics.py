"""The manipulator's forward kinematics along its chain (geometry.py ``Geometry``): each
joint's axis and origin in F1 and the tip's position, velocity and acceleration relative to
the base (Featherstone, RBDA section 2.9)."""
from __future__ import annotations

import numpy as np

from derive import spatial as sv
from derive.joints import basis as joint_basis

from .geometry import Geometry


def cross(a, b):
    """a × b over the last axis (length 3), broadcast: numpy.cross's own products and
    differences written out (the same numbers), without its axis handling, which costs more
    than the arithmetic on a few rows (the synthetic logs' controllers call this per step)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    x = a1 * b2 - a2 * b1
    out = np.empty(np.shape(x) + (3,))
    out[..., 0], out[..., 1], out[..., 2] = x, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    return out


def _rot(axis: int, t):
    """Featherstone's coordinate rotation about an axis (sv.rx/ry/rz), batched: (N, 3, 3);
    the transpose of the rotation by the quaternion [cos t/2, sin t/2 e_axis] (derive's
    quat_to_rot: one home for the rotation formulae)."""
    t = np.asarray(t, dtype=float)
    q = np.zeros(t.shape + (4,))
    q[..., 0], q[..., 1 + axis] = np.cos(t / 2), np.sin(t / 2)
    return np.swapaxes(sv.rotations(q), -1, -2)


def _joint_E(direction, t):
    """E (parent -> child coordinates) of a rotation by t about the unit vector `direction`,
    batched (N, 3, 3): derive.joints.axis_rotation (Rodrigues' formula transposed), through
    ``_rot`` for the coordinate axes."""
    b = joint_basis(tuple(float(x) for x in direction))
    if b is not None:
        return _rot(b[0], t if b[1] > 0 else -np.asarray(t, float))
    A = sv.skew([float(x) for x in direction])
    s, c = np.sin(t)[:, None, None], np.cos(t)[:, None, None]
    return np.eye(3) - s * A + (1 - c) * (A @ A)


def manipulator_positions(g: Geometry, q) -> dict:
    """The positions half of ``manipulator_kinematics``: each manipulator joint's axis and
    origin in F1 and each joint body's frame, R (N, M, 3, 3) body -> F1 and p (N, M, 3) its
    origin (the base held still), for q (N, nq).  The synthetic logs' controllers need only
    these, once per control period."""
    n, M = len(q), len(g.joints)
    R = np.empty((n, M, 3, 3))                     # body -> F1
    p = np.empty((n, M, 3))
    axis, origin = np.empty((n, M, 3)), np.empty((n, M, 3))
    zero, eye = np.zeros((n, 3)), np.broadcast_to(np.eye(3), (n, 3, 3))
    for k in range(M):
        par = g.joint_parent[k]
        Rp, pp = (eye, zero) if par < 0 else (R[:, par], p[:, par])
        th = q[:, g.joint_q[k]]
        R0 = Rp @ g.joint_E[k].T                  # the joint frame at zero, in F1
        a = R0 @ g.joint_dir[k]
        o = pp + Rp @ g.joint_r[k]
        axis[:, k], origin[:, k] = a, o
        if g.prismatic[k]:
            R[:, k] = R0
            p[:, k] = o + th[:, None] * a
        else:
            R[:, k] = R0 @ np.swapaxes(_joint_E(g.joint_dir[k], th), -1, -2)
            p[:, k] = o
    return {"axis": axis, "origin": origin, "R": R, "p": p}


def manipulator_kinematics(g: Geometry, q, v, vd) -> dict:
    """Each manipulator joint's axis and origin in F1 and the tip's position, velocity and
    acceleration relative to F1 (the base held still): forward kinematics
    (``manipulator_positions``) with the velocity and acceleration recursion along the chain
    (Featherstone, RBDA section 2.9, for points and free vectors).  Revolute joint i with axis a_i:
    ω_i = ω_p + q̇_i a_i, α_i = α_p + q̈_i a_i + q̇_i ω_p × a_i; prismatic: the origin moves
    by q̇_i a_i, accelerates by q̈_i a_i + 2 q̇_i ω_p × a_i.
    Returns axis (N, M, 3), origin (N, M, 3), tip, tip_d, tip_dd (N, 3) and each joint body's
    frame, R (N, M, 3, 3) body -> F1 and p (N, M, 3) its origin."""
    pos = manipulator_positions(g, q)
    axis, origin, R, p = pos["axis"], pos["origin"], pos["R"], pos["p"]
    n, M = len(q), len(g.joints)
    w, al = np.empty((n, M, 3)), np.empty((n, M, 3))
    pv, pa = np.empty((n, M, 3)), np.empty((n, M, 3))
    zero = np.zeros((n, 3))
    for k in range(M):
        par = g.joint_parent[k]
        pp, wp, ap, vp, acp = ((zero, zero, zero, zero, zero) if par < 0 else
                               (p[:, par], w[:, par], al[:, par], pv[:, par], pa[:, par]))
        th, thd, thdd = q[:, g.joint_q[k]], v[:, g.joint_v[k]], vd[:, g.joint_v[k]]
        a, o = axis[:, k], origin[:, k]
        d = o - pp
        ov = vp + cross(wp, d)
        oa = acp + cross(ap, d) + cross(wp, cross(wp, d))
        if g.prismatic[k]:
            w[:, k], al[:, k] = wp, ap
            pv[:, k] = ov + cross(wp, th[:, None] * a) + thd[:, None] * a
            e = th[:, None] * a
            pa[:, k] = (oa + cross(ap, e) + cross(wp, cross(wp, e)) + thdd[:, None] * a
                        + 2 * thd[:, None] * cross(wp, a))
        else:
            pv[:, k], pa[:, k] = ov, oa
            w[:, k] = wp + thd[:, None] * a
            al[:, k] = ap + thdd[:, None] * a + thd[:, None] * cross(wp, a)
    k = g.tip_joint
    rho = R[:, k] @ g.tip
    tip = p[:, k] + rho
    tip_d = pv[:, k] + cross(w[:, k], rho)
    tip_dd = pa[:, k] + cross(al[:, k], rho) + cross(w[:, k], cross(w[:, k], rho))
    return {"axis": axis, "origin": origin, "tip": tip, "tip_d": tip_d, "tip_dd": tip_dd, "R": R, "p": p}
