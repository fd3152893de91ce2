"""The NMPC's layout for one machine and one task: which joints it moves, their
references and limits, the wheels' torque limits, the end-effector frame.

The state and the input come from the control model (derive/control_model.py, lumped
wheels): ``xc = [x, y, z, quaternion, q_j..., ω, v, dq_j...]`` for the manipulator
joints j (every joint that is not a wheel, model order), ``tau`` the plant's joint
torques in model order (one per wheel, one per manipulator joint).  The model's
declared drive layout (``model.drive``, derive/drive.py) names the same wheels and
joints; ``ControlModel`` checks that they agree.

Per manipulator joint (``JointSpec``), each value from the first that gives it:

    reference  start, target   [joints.<name>]; the lead joint: [arm]; else start 0
                               (clipped into the limits), target = start (held)
    limits     min, max, rate, torque
                               [joints.<name>]; the model's ``Joint.limits``; the lead
                               joint: [limits] arm_*; else no bound (torque: required)

The lead joint is ``arm.joint`` (default: the first manipulator joint).  Each wheel's
torque limit is the model's effort limit of its joint, else ``limits.wheel_torque``.

The end effector (``[end_effector] frame``): a body or frame of the model
(``model.frame(name)``), not on a wheel; the position of its origin in F1 as a function
of the joint positions (forward kinematics of the control model's tree, as CasADi SX;
its orientation is not tracked) moves along the manipulator's ramp, a straight line
from where the joints' start puts it to ``target``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy as sp

from derive import dynamics as dyn
from derive import spatial as sv

from .task import JointRef, JointSpec, Task, TaskError

UNITS = {"revolute": "rad", "continuous": "rad", "prismatic": "m"}


@dataclass(frozen=True)
class EndEffectorRef:
    frame: str
    position: ca.Function      # q (the manipulator joints) -> the frame's origin in F1
    start: np.ndarray          # (3,) at the joints' start
    target: np.ndarray         # (3,)


@dataclass(frozen=True)
class Layout:
    joints: tuple              # JointSpec per manipulator joint (control-model order)
    lead: int                  # index in joints of the [arm] joint
    tau_max: np.ndarray        # (nu,) torque limits in the control input's order
    end_effector: EndEffectorRef | None

    @property
    def nr(self) -> int:
        """Rows of the reference: path x, y, heading (cos, sin), speed, the joints, the frame."""
        return 5 + len(self.joints) + (3 if self.end_effector is not None else 0)

    def joint_array(self, key: str) -> np.ndarray:
        return np.array([getattr(j, key) for j in self.joints])

    def reference(self, task: Task, t) -> np.ndarray:
        """Rows [x, y, cos ψ, sin ψ, v, q_j..., (p_ee)] at the times t (n, nr)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = task.ramp(t)[:, None]
        q0, q1 = self.joint_array("start"), self.joint_array("target")
        cols = [task.reference(t)[:, :5], q0 + (q1 - q0) * s]
        ee = self.end_effector
        if ee is not None:
            cols.append(ee.start + (ee.target - ee.start) * s)
        return np.hstack(cols)


def bind(cm, task: Task) -> Layout:
    """The layout of the NMPC of ``task`` on the control model ``cm`` (ControlModel)."""
    names = cm.joints
    lead = task.arm.joint or names[0]
    if lead not in names:
        raise TaskError(f"arm.joint: {lead!r} is not a manipulator joint of {cm.model.name} "
                        f"(joints: {', '.join(names)})")
    refs = dict(task.joints)
    for name in refs:
        if name not in names:
            raise TaskError(f"joints.{name}: not a manipulator joint of {cm.model.name} "
                            f"(joints: {', '.join(names)})")
    specs = tuple(_joint_spec(cm.model, task, n, refs.get(n, JointRef()), n == lead) for n in names)
    if task.payload > 0 and cm.model.payload is None:
        raise TaskError(f"task.payload: {cm.model.name} has no [payload] table to carry "
                        f"{task.payload:g} kg (set task.payload = 0)")
    tau_max = np.zeros(cm.nu)
    tau_max[cm.wheel_u] = [_limit(cm.model, w, "effort", task.limits.wheel_torque) for w in cm.wheel_names]
    tau_max[cm.joint_u] = [j.torque for j in specs]
    ee = _end_effector(cm, task, specs) if task.end_effector.frame else None
    return Layout(specs, names.index(lead), tau_max, ee)


def _limit(model, joint: str, key: str, default):
    """The model's limit ``key`` of a joint, else default."""
    value = getattr(model.bodies[model.joint_index(joint) + 1].joint.limits, key)
    return default if value is None else value


def _first(*values):
    """The first value that is not None (None when all are)."""
    return next((float(v) for v in values if v is not None), None)


def _joint_spec(model, task: Task, name: str, ref: JointRef, lead: bool) -> JointSpec:
    """One joint's reference and limits (the module docstring's order)."""
    L, key = task.limits, f"joints.{name}"
    mine = model.bodies[model.joint_index(name) + 1].joint
    ml = mine.limits
    lower = _first(ref.min, ml.lower, L.arm_min if lead else None, -math.inf)
    upper = _first(ref.max, ml.upper, L.arm_max if lead else None, math.inf)
    rate = _first(ref.rate, ml.velocity, L.arm_rate if lead else None, math.inf)
    torque = _first(ref.torque, ml.effort, L.arm_torque if lead else None)
    if torque is None:
        raise TaskError(f"{key}.torque: {model.name} gives no effort limit for {name}: set one")
    if not lower < upper:
        raise TaskError(f"{key}.min: must be below the upper limit ({lower:g} >= {upper:g})")
    rate_key = (f"{key}.rate" if ref.rate is not None else
                f"{model.name}'s {name} velocity limit" if ml.velocity is not None else "limits.arm_rate")
    start = _first(ref.start, task.arm.start if lead else None, min(max(0.0, lower), upper))
    target = _first(ref.target, task.arm.target if lead else None, start)
    table = "arm" if lead and ref.start is None and ref.target is None else key
    return JointSpec(name, UNITS.get(mine.kind, "rad"), table, start, target, lower, upper, rate, torque, rate_key)


def _end_effector(cm, task: Task, specs) -> EndEffectorRef:
    """The end-effector frame's forward kinematics and its reference's end points."""
    model, name = cm.model, task.end_effector.frame
    try:
        fr = model.frame(name)
    except KeyError:
        known = [b.name for b in model.bodies] + [f.name for f in model.frames]
        raise TaskError(f"end_effector.frame: {model.name} has no body or frame {name!r} "
                        f"(known: {', '.join(known)})") from None
    kept = cm.layout.kept
    if fr.body not in kept:
        raise TaskError(f"end_effector.frame: {name!r} is on a wheel (the control model locks the wheels)")
    vals = {model.symbol(k): v for k, v in model.values().items()}
    point = [float(sp.sympify(e).subs(vals)) for e in fr.origin]
    q = ca.SX.sym("q", len(specs))
    p = frame_position(cm.layout.tree, kept.index(fr.body), point, q)
    fk = ca.Function("end_effector", [q], [p], ["q"], ["p"])
    start = np.asarray(fk([j.start for j in specs])).ravel()
    target = np.array(task.end_effector.target, dtype=float) if task.end_effector.target else start
    return EndEffectorRef(name, fk, start, target)


def frame_position(tree, body: int, point, q):
    """The position in F1 (the base frame) of ``point`` (body coordinates) on ``body`` of
    the tree at joint positions q (numbers or CasADi SX): ^iX_0 (base -> body coordinates)
    composed along the parent chain from the joint transforms (derive/dynamics.py's
    link_transforms), its origin and axes in F1 (Featherstone, RBDA section 2.8)."""
    Xup = dyn.link_transforms(tree, [0] * 7 + [q[i] for i in range(tree.nb - 1)])
    r, axes = sv.origin_axes(_chain(Xup, tree.parent, body))
    return ca.vertcat(*[r[k] + sum(axes[k, c] * point[c] for c in range(3)) for k in range(3)])


def _chain(Xup, parent, body):
    """^iX_0 = ^iX_λ(i) ... ^jX_0 for body i."""
    X = np.eye(6)
    i = body
    while i > 0:
        X = X @ Xup[i]
        i = parent[i]
    return X
