"""Contact points and the compliant contact law (paper section 1; Featherstone's
spatial_v2 ``gcontact``).

Contact points: 8 base-box corners, the bucket tip and, per wheel, either the
paper's 32 points on the rim (a polygon) or — with ``wheel_contact = "rim"`` —
one moving point at the lowest point of the wheel circle (after Azad and
Featherstone's rolling contact).  Points are listed body by body in model
order, per body in model-file order (a continuous rim contributes one point).
"""
from __future__ import annotations

import numpy as np

from . import scalar as sc
from . import spatial as sv
from .dynamics import _identity, _vec, link_transforms
from .joints import along
from .ground import FLAT, frame, height_and_slope
from .tree import Tree


def body_poses_and_velocities(tree: Tree, q, v, let=_identity):
    """Per body: ^iX_1 (base -> body coordinates) and the body's spatial velocity
    in its own coordinates."""
    q, v = _vec(q), _vec(v)
    Xup = link_transforms(tree, q, let)
    X1 = [np.eye(6)]
    vel = [v[:6]]
    for i in range(1, tree.nb):
        p = tree.parent[i]
        vJ = along(tree.joints[i], v[5 + i], v.dtype)
        X1.append(let(Xup[i] @ X1[p]))
        vel.append(let(Xup[i] @ vel[p] + vJ))
    return X1, vel


def contact_points(tree: Tree, q, v, ground=FLAT, let=_identity):
    """Every contact point as (body index, p_world, pdot_world, p_body, R_body)
    where R_body rotates body coordinates into world coordinates."""
    q, v = _vec(q), _vec(v)
    R = let(sv.quat_to_rot(q[3], q[4], q[5], q[6]))
    X1, vel = body_poses_and_velocities(tree, q, v, let)
    out = []
    for i in range(tree.nb):
        Rb = let(R @ X1[i][:3, :3].T)                          # body -> world
        o = q[:3] + R @ sv.transform_point(sv.inv_plux(X1[i]), [0, 0, 0])   # body origin, world
        w, u = vel[i][:3], vel[i][3:]
        pts = [sv.array(list(p)) for p in tree.contact_points[i]]
        rim = tree.rims[i] if tree.rims else None
        if rim is not None:
            pts.append(let(_lowest_rim_point(Rb, o, rim, tree.joints[i].direction, ground)))
        for pb in pts:
            out.append((i, let(o + Rb @ pb), let(Rb @ (u + np.cross(w, pb))), pb, Rb))
    return out


def _lowest_rim_point(Rb, o, radius, axle, ground):
    """Body coordinates of the point of the wheel circle (centre o, unit axle direction
    `axle` in body coordinates) deepest below the ground's tangent plane at the wheel centre."""
    _, hx, hy = height_and_slope(ground, o[0], o[1])
    n, _, _ = frame(hx, hy)
    nb = Rb.T @ n                       # ground normal in body coordinates
    d = nb.copy()
    k = [j for j in range(3) if axle[j] != 0]
    if len(k) == 1:
        d[k[0]] = 0                     # its projection onto the wheel plane
    else:
        d = d - sv.scale(sum(axle[j] * nb[j] for j in k), sv.array(list(axle)))
    return -radius * d / sc.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


def contact_kinematics(tree: Tree, q, v, ground=FLAT, let=_identity):
    """Positions (n, 3) and velocities (n, 3) of all contact points, world frame."""
    pts = contact_points(tree, q, v, ground, let)
    if not pts:
        return sv.array(np.zeros((0, 3))), sv.array(np.zeros((0, 3)))
    return sv.array([p for _, p, _, _, _ in pts]), sv.array([pd for _, _, pd, _, _ in pts])


def contact_gaps(tree: Tree, q, v, ground=FLAT, let=_identity):
    """Per contact point: its depth below the ground measured vertically, h(x, y) - z
    (positive: penetrating), and its velocity along the ground tangents t1, t2 of
    ``frame`` (the rate of a sticking point's tangential state u).  The simulator's loop
    uses these (divergence check, symplectic update of u)."""
    return gaps_of(*contact_kinematics(tree, q, v, ground, let), ground, let)


def gaps_of(p, pd, ground=FLAT, let=_identity):
    """contact_gaps from the contact points' positions p and velocities pd (n x 3)."""
    depth, vt = [], []
    for P, V in zip(p, pd):
        h, hx, hy = let(list(height_and_slope(ground, P[0], P[1])))
        _, t1, t2 = (let(x) for x in frame(hx, hy))
        depth.append(h - P[2])
        vt.append([t1 @ V, t2 @ V])
    if not depth:
        return sv.array(np.zeros(0)), sv.array(np.zeros((0, 2)))
    return sv.array(depth), sv.array(vt)


def static_sink(load, K):
    """The penetration at which the contact law carries ``load`` at rest: f_n = K δ^1.5, so
    δ = (f_n / K)^(2/3) (the Hertz static deflection; ~0.1 mm for the CAT 262C's wheels)."""
    return (load / K) ** (2.0 / 3.0)


def contact_law(p, pdot, u, K, D, mu, ground=FLAT, let=_identity):
    """Force on the machine at one point (world frame), du/dt (2), the normal
    force magnitude and the relaxation rate λ of u (0 while sticking, K/D while
    slipping or out of contact: there u̇ = -λ (u - u_eq), stiff, and an
    integrator should step u exponentially).

    With penetration δ along the ground normal n and u the tangential ground
    deformation (in the tangent basis t1, t2):
    * normal force f_n = √δ (K δ + D δ̇), never pulling;
    * sticking: f_t = -√δ (K u + D v_t), u̇ = v_t;
    * slipping (|f_t| > μ f_n): f_t scaled onto the cone, u̇ = -(f_t + K √δ u)/(D √δ);
    * out of contact: f = 0, u̇ = -(K/D) u.
    """
    h, hx, hy = let(list(height_and_slope(ground, p[0], p[1])))
    n, t1, t2 = (let(x) for x in frame(hx, hy))
    delta = let((h - p[2]) * n[2])                 # distance below the tangent plane
    delta_dot = let(-(n[0] * pdot[0] + n[1] * pdot[1] + n[2] * pdot[2]))
    vt = let([t1[0] * pdot[0] + t1[1] * pdot[1] + t1[2] * pdot[2],
              t2[0] * pdot[0] + t2[1] * pdot[1] + t2[2] * pdot[2]])
    sd = let(sc.sqrt(sc.maximum(delta, 0)))
    fn = let(sc.maximum(sd * (K * delta + D * delta_dot), 0))
    fx, fy = let([-sd * (K * u[0] + D * vt[0]), -sd * (K * u[1] + D * vt[1])])
    ft = let(sc.sqrt(fx * fx + fy * fy))
    slip = let(sc.greater(ft, mu * fn))
    scale = let(sc.where(slip, mu * fn / sc.maximum(ft, 1e-300), 1))
    fx, fy = let([fx * scale, fy * scale])
    in_contact = let(sc.greater(delta, 0))
    dsd = let(D * sc.maximum(sd, 1e-300))
    ux = sc.where(in_contact, sc.where(slip, -(fx + K * sd * u[0]) / dsd, vt[0]), -(K / D) * u[0])
    uy = sc.where(in_contact, sc.where(slip, -(fy + K * sd * u[1]) / dsd, vt[1]), -(K / D) * u[1])
    f = sv.array([fn * n[k] + fx * t1[k] + fy * t2[k] for k in range(3)])
    lam = sc.where(in_contact, sc.where(slip, K / D, 0), K / D)
    return f, sv.array([ux, uy]), fn, lam
