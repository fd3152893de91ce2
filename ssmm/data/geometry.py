"""The machine's geometry in F1 from the model, as the residual channels use it: the wheels
(model.drive), their axles (axles.py), the manipulator's chain and its tip (kinematics.py
moves along it)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from derive import effects as fx
from derive import spatial as sv
from derive.model import Model, build_tree

from .axles import axles_of
from .channel_names import CHANNELS


@dataclass
class Geometry:
    """The machine's geometry in F1 at zero joint angles, from the model: the wheels in model
    order (model.drive.wheels), the manipulator joints (model.drive.manipulator, model order)
    as a chain of transforms for the tip kinematics, and where they sit in tau, q and v."""
    wheel_body: np.ndarray        # body indices of the wheels
    wheel_centre: np.ndarray      # (W, 3) in F1
    wheel_radius: np.ndarray      # (W,)
    wheel_axis: np.ndarray        # (W, 3) in F1
    contact: np.ndarray           # (W, 3) wheel contact points (below the axles) in F1
    corners: np.ndarray           # (k, 3) base contact points in F1
    total_mass: float
    wheel_tau: np.ndarray         # (W,) entries in tau
    wheel_v: np.ndarray           # (W,) entries in v
    left: np.ndarray              # (W,) the wheels on the left side (model.drive.left)
    joints: tuple = ()            # the manipulator joints' names: one residual channel each
    joint_tau: np.ndarray = None  # (M,) entries in tau
    joint_q: np.ndarray = None    # (M,) entries in q
    joint_v: np.ndarray = None    # (M,) entries in v
    joint_parent: tuple = ()      # (M,) the parent's position in ``joints``, -1 for the base
    joint_E: np.ndarray = None    # (M, 3, 3) fixed rotation of each joint frame (parent -> joint coordinates)
    joint_r: np.ndarray = None    # (M, 3) joint frame origin in the parent's frame
    joint_dir: np.ndarray = None  # (M, 3) unit axis in the joint frame (derive.joints.Joint.direction)
    prismatic: np.ndarray = None  # (M,) a prismatic joint
    tip_joint: int = 0            # position in ``joints`` of the body carrying the tip
    tip: np.ndarray = None        # (3,) tip point in that body's frame
    tip_chain: np.ndarray = None  # (M,) the joints that move the tip
    front: np.ndarray = None      # (W,) wheels ahead of the wheels' mean x (set by geometry)
    axle_x: np.ndarray = None     # (A,) the axles' x in F1, front to back (set by geometry)
    axle: np.ndarray = None       # (W,) each wheel's axle, an index into axle_x

    # the first manipulator joint: the CAT's arm (the single-joint names the effects' docs use)
    @property
    def arm_tau(self) -> int:
        return int(self.joint_tau[0])

    @property
    def arm_q(self) -> int:
        return int(self.joint_q[0])

    @property
    def arm_v(self) -> int:
        return int(self.joint_v[0])


def geometry(model: Model) -> Geometry:
    """Geometry of the model's machine (wheels from model.drive, axes from Joint.direction)."""
    tree = build_tree(model)
    names = [b.name for b in model.bodies]
    radius_of = dict(fx.base.wheels(model))
    wheels = list(model.drive.wheels)
    idx = np.array([names.index(n) for n in wheels])
    if not len(idx) or any(i not in radius_of for i in idx):
        raise ValueError(f"{model.path}: drive: the residual channels need wheels with a rim contact, "
                         f"found {', '.join(wheels) or 'none'}")
    radius = np.array([radius_of[i] for i in idx])
    X = [np.asarray(tree.Xtree[i], float) for i in range(len(names))]
    centre = np.array([sv.origin_axes(X[i])[0] for i in idx])
    axis = np.array([X[i][:3, :3].T @ np.asarray(model.bodies[i].joint.direction, float) for i in idx])
    contact = centre - radius[:, None] * np.array([0.0, 0.0, 1.0])
    corners = np.array(tree.contact_points[0], dtype=float).reshape(-1, 3) if tree.contact_points[0] else np.zeros((0, 3))
    mass = sum(float(np.asarray(I)[5, 5]) for I in tree.I)
    g = Geometry(idx, centre, radius, axis, contact, corners, mass,
                 wheel_tau=np.array([model.joint_index(n) for n in wheels]),
                 wheel_v=np.array([model.v_index(n) for n in wheels]),
                 left=np.array([model.drive.side(n) > 0 for n in wheels]))
    g.front = contact[:, 0] > contact[:, 0].mean()
    g.axle_x, g.axle = axles_of(contact)
    if [i for i, _ in fx.base.wheels(model)] != list(idx):
        raise ValueError(f"{model.path}: drive: every body with a rim contact must be a declared wheel")
    return _with_manipulator(g, model, tree, names, X)


def _with_manipulator(g: Geometry, model: Model, tree, names, X) -> Geometry:
    """The manipulator's chain (model.drive.manipulator) and its tip (fx.payload.tip)."""
    joints = tuple(model.drive.manipulator)
    if not joints:
        raise ValueError(f"{model.path}: drive.manipulator: the residual channels need at least one "
                         "manipulator joint, the model has none")
    clash = [j for j in joints if j in CHANNELS]
    if clash:
        raise ValueError(f"{model.path}: body {clash[0]!r}: a manipulator joint may not be named like the residual "
                         f"channel {clash[0]!r} (its own channel carries its name)")
    body = [names.index(j) for j in joints]
    parent = []
    for j, i in zip(joints, body):
        p = model.bodies[i].parent
        if p != 0 and p not in body:
            raise ValueError(f"{model.path}: body {j!r}: a manipulator joint must hang from the base or "
                             f"another manipulator joint, not from {names[p]!r}")
        parent.append(-1 if p == 0 else body.index(p))
    tip_body, tip_pos = fx.payload.tip(model)
    if tip_body not in body:
        raise ValueError(f"{model.path}: payload.body: the tip must be on a manipulator body, "
                         f"not on {names[tip_body]!r}")
    k = body.index(tip_body)
    chain = np.zeros(len(joints), bool)
    while k >= 0:
        chain[k] = True
        k = parent[k]
    vals = model.parameters
    g.joints = joints
    g.joint_tau = np.array([model.joint_index(j) for j in joints])
    g.joint_q = np.array([model.q_index(j) for j in joints])
    g.joint_v = np.array([model.v_index(j) for j in joints])
    g.joint_parent = tuple(parent)
    g.joint_E = np.array([X[i][:3, :3] for i in body])
    g.joint_r = np.array([sv.origin_axes(X[i])[0] for i in body])
    g.joint_dir = np.array([np.asarray(model.bodies[i].joint.direction, float) for i in body])
    g.prismatic = np.array([model.bodies[i].joint.kind == "prismatic" for i in body])
    g.tip_joint = body.index(tip_body)
    g.tip = np.array([float(sp.sympify(x).xreplace(vals)) for x in tip_pos])
    g.tip_chain = chain
    return g
