"""Pinocchio as an independent reference for derive.dynamics (a test helper, not a test).

Conventions mapped here:

* our q = [x, y, z, qw, qx, qy, qz, joints (body order)];
  Pinocchio q = [x, y, z, qx, qy, qz, qw, joints (Pinocchio's order)];
* our motion/force vectors are [angular; linear], Pinocchio's [linear; angular];
  the same map serves v, vdot and generalized forces;
* joints are matched by name (the URDF joint of body i is named after it);
* our fext: one [moment; force] per body in its own frame; Pinocchio: a
  ``pin.Force(linear, angular)`` per joint, in the joint (= our body) frame.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from derive.urdf import to_urdf


@dataclass
class PinModel:
    model: "pin.Model"
    data: "pin.Data"
    jid: list          # Pinocchio joint id of each of our bodies (root_joint for body 0)
    iq: np.ndarray     # Pinocchio q index of each of our revolute joints
    iv: np.ndarray     # Pinocchio v index of each of our revolute joints
    P: np.ndarray      # to_pin_v(x) == P @ x


def pin_model(model, values=None) -> PinModel:
    """Pinocchio model of ``model`` (with parameter overrides ``values``), via URDF."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"{model.name}.urdf"
        path.write_text(to_urdf(model, values))
        pm = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    pm.gravity.linear = np.array(model.gravity, dtype=float)
    jid = [pm.getJointId("root_joint")] + [pm.getJointId(b.name) for b in model.bodies[1:]]
    if any(j >= pm.njoints for j in jid) or pm.nv != model.nv or pm.nq != model.nq:
        raise AssertionError(f"URDF does not match the model: {list(pm.names)}")
    iq = np.array([pm.joints[j].idx_q for j in jid[1:]], dtype=int)
    iv = np.array([pm.joints[j].idx_v for j in jid[1:]], dtype=int)
    out = PinModel(pm, pm.createData(), jid, iq, iv, np.zeros((model.nv, model.nv)))
    out.P = np.column_stack([to_pin_v(out, e) for e in np.eye(model.nv)])
    return out


def to_pin_q(pm: PinModel, q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    y = np.zeros(pm.model.nq)
    y[:3], y[3:6], y[6] = q[:3], q[4:7], q[3]
    y[pm.iq] = q[7:]
    return y


def to_pin_v(pm: PinModel, x) -> np.ndarray:
    """v, vdot or a generalized force, ours -> Pinocchio's."""
    x = np.asarray(x, dtype=float)
    y = np.zeros(pm.model.nv)
    y[:3], y[3:6] = x[3:6], x[:3]
    y[pm.iv] = x[6:]
    return y


def from_pin_v(pm: PinModel, y) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    return np.concatenate([y[3:6], y[:3], y[pm.iv]])


def pin_fext(pm: PinModel, fext) -> list:
    """Our stacked per-body [moment; force] -> Pinocchio's per-joint forces."""
    out = [pin.Force.Zero() for _ in range(pm.model.njoints)]
    if fext is not None:
        fext = np.asarray(fext, dtype=float)
        for i, j in enumerate(pm.jid):
            out[j] = pin.Force(fext[6 * i + 3:6 * i + 6], fext[6 * i:6 * i + 3])
    return out


def pin_tau(pm: PinModel, tau_joints) -> np.ndarray:
    """Joint torques (ours, body order) -> Pinocchio's full tau with a zero base wrench."""
    return to_pin_v(pm, np.concatenate([np.zeros(6), np.asarray(tau_joints, dtype=float)]))


def aba(pm, q, v, tau_joints, fext=None):
    """Pinocchio's forward dynamics in our convention."""
    return from_pin_v(pm, pin.aba(pm.model, pm.data, to_pin_q(pm, q), to_pin_v(pm, v),
                                  pin_tau(pm, tau_joints), pin_fext(pm, fext)))


def rnea(pm, q, v, vdot, fext=None):
    """Pinocchio's inverse dynamics in our convention (base part: the base wrench)."""
    return from_pin_v(pm, pin.rnea(pm.model, pm.data, to_pin_q(pm, q), to_pin_v(pm, v),
                                   to_pin_v(pm, vdot), pin_fext(pm, fext)))


def crba(pm, q):
    """Pinocchio's mass matrix (upper triangle symmetrised) in our convention."""
    H = pin.crba(pm.model, pm.data, to_pin_q(pm, q))
    H = np.triu(H) + np.triu(H, 1).T
    return pm.P.T @ H @ pm.P
