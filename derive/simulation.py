"""The simulator's right-hand side: the full model with its ground contact.

State x = [q (nq), v (nv), u (2 per contact point)] — base pose (quaternion),
velocities in the generated-code conventions and the tangential ground
deformation of every contact point.  One function gives ẋ, so that the whole
right-hand side is one generated C function:

    state_derivative(x, tau, fext, gravity, ground) -> xdot, fn, imu, lam

fn: total normal contact force on each body; imu: specific force (classical
acceleration minus gravity) of the F1 origin in F1 coordinates; lam: per contact
point the relaxation rate of its tangential state (see contact.contact_law).

The tree's force elements (derive/forces.py: the model's active effects) add their extra
states after u, their rates (``state_rates``) and their forces (``applied``, with the
contact's normal forces); ``model`` gives the effective ground (derive/effects ``ground``:
a ground slope).
"""
from __future__ import annotations

import numpy as np

from . import effects as fx
from . import forces
from . import spatial as sv
from .contact import contact_law, contact_points
from .dynamics import _identity, _vec, aba
from .machine import ContactParams
from .tree import Tree


def quaternion_rate(qw, qx, qy, qz, w):
    """d/dt of the unit quaternion for a body angular velocity w (body frame)."""
    wx, wy, wz = w
    return sv.array([-(qx * wx + qy * wy + qz * wz) / 2, (qw * wx + qy * wz - qz * wy) / 2,
                     (qw * wy - qx * wz + qz * wx) / 2, (qw * wz + qx * wy - qy * wx) / 2])


def state_derivative(tree: Tree, contact: ContactParams, x, tau, fext, gravity, ground, let=_identity,
                     model=None):
    x, tau, fext = _vec(x), _vec(tau), _vec(fext)
    nv = 5 + tree.nb
    nq = nv + 1
    q, v, u = x[:nq], x[nq:nq + nv], x[nq + nv:]
    if model is not None:   # the model's active effects (derive/effects): the ground
        ground = fx.ground(model, ground)
    nz = forces.n_states(tree)          # the force elements' extra states, after u
    z = []
    if nz:
        u, z = u[:len(u) - nz], list(u[len(u) - nz:])
    wrench = [fext[6 * i:6 * i + 6] for i in range(tree.nb)]
    fn_body = [0] * tree.nb
    udot, lam = [], []
    for k, (i, p, pd, pb, Rb) in enumerate(contact_points(tree, q, v, ground, let)):
        f, ud, fn, rate = contact_law(p, pd, u[2 * k:2 * k + 2], contact.stiffness, contact.damping,
                                      contact.friction, ground, let)
        lam.append(rate)
        f = let(Rb.T @ f)                                   # force in body coordinates
        wrench[i] = wrench[i] + np.concatenate([np.cross(pb, f), f])
        fn_body[i] = fn_body[i] + fn
        udot.extend(let(ud))
    zdot, fext = [], np.concatenate(wrench)
    if z:                   # the force elements' states: applied torques, their rates
        tau, zdot = forces.state_rates(tree, q, v, z, list(tau), let)
        tau = sv.array(tau)
    tau, fext = forces.applied(tree, q, v, tau, fext, fn_body, let)   # and their forces
    vdot = aba(tree, q, v, tau, fext, gravity, let)
    R = sv.quat_to_rot(q[3], q[4], q[5], q[6])
    w, vl = v[:3], v[3:6]
    imu = vdot[3:6] + np.cross(w, vl) - R.T @ sv.array(list(gravity))
    xdot = np.concatenate([configuration_rate(q, v), vdot, sv.array(udot) if udot else np.zeros(0)]
                          + ([sv.array(zdot)] if zdot else []))
    return xdot, sv.array(fn_body), imu, sv.array(lam) if lam else np.zeros(0)


def configuration_rate(q, v):
    """dq/dt: F1-origin velocity in the world frame, quaternion rate, joint rates."""
    q, v = _vec(q), _vec(v)
    R = sv.quat_to_rot(q[3], q[4], q[5], q[6])
    return np.concatenate([R @ v[3:6], quaternion_rate(q[3], q[4], q[5], q[6], v[:3]), v[6:]])
