"""The control model around the generated CasADi ``control_dynamics`` / ``wheel_loads``
(derive/control_model.py): its state and input layout, the numeric helpers the NMPC
needs of it (RK4, wheel loads, holding torques, the rest pose) and the base quaternion's
heading, pitch, roll and yaw."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

import ssmm
from derive import control_model as ctl
from derive.emit import registry
from derive import dynamics as dyn
from derive.ground import FLAT, height_and_slope
from derive.model import DEFAULT_MODEL, ModelError, Tree, load_model
from ssmm.sim.variants import variant


def quaternion_heading(q):
    """The F1 x axis in the world (x, y components) of quaternion [qw, qx, qy, qz]."""
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    return 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz)


def pitch_roll(q):
    """(pitch, roll) of the base from its quaternion (ZYX Euler angles)."""
    qw, qx, qy, qz = (float(a) for a in q)
    pitch = math.asin(max(-1.0, min(1.0, 2 * (qw * qy - qz * qx))))
    roll = math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
    return pitch, roll


def yaw(q):
    qw, qx, qy, qz = (float(a) for a in q)
    return math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))


# what the NMPC calls of a model's generated code (CasADi, the NumPy module's sparsity
# patterns, the C shooting step): a model file of its own renders just these, not every
# function of the model
CONTROLLER = (registry.subset(registry.CONTROLLER), registry.TARGETS_OF[registry.CONTROLLER])


class ControlModel:
    """The generated control model (CasADi) and what the controller needs around it."""

    def __init__(self, model_path=None, progress=None):
        """The control model of a model file (default: the built-in CAT 262C, whose
        generated code is generated/; any other file is regenerated into the cache
        on first use).  Any number of wheels and at least one manipulator joint
        (``model.drive``); anything else is a ``ModelError`` naming the file."""
        self.model = load_model(model_path if model_path is not None else DEFAULT_MODEL)
        try:
            self.layout = ctl.layout(self.model)
        except ValueError as exc:
            raise ModelError(f"{self.model.path}: {exc}") from None
        self.joints = tuple(self.layout.tree.names[1:])          # the manipulator, control-model order
        self.wheel_names = tuple(self.model.bodies[w.body].name for w in self.layout.wheels)
        _check_layout(self.model, self.layout, self.wheel_names, self.joints)
        self.model_path = self.model.path
        gen, name, _ = variant(self.model_path, progress=progress, subset=CONTROLLER)
        self.generated, self.name = gen, name
        gm = ssmm.load_model(name, backend="casadi", generated=gen)
        self.f = gm.casadi_function("control_dynamics")
        self.loads = gm.casadi_function("wheel_loads")
        self.radius = np.array([w.radius for w in self.layout.wheels])
        self.contact_height = float(min(w.hub[2] - w.radius for w in self.layout.wheels))   # wheel bottoms, F1
        self.gravity = np.array(self.model.gravity, dtype=float)
        self._equilibrium_solvers = {}
        # the state and input layout, from the derivation (derive/control_model.py)
        self.nx, self.nu = self.layout.nx, self.layout.ntau
        self.ix = {n: i for i, n in enumerate(self.layout.state_names)}
        self.quat = slice(self.ix["qw"], self.ix["qz"] + 1)   # the base quaternion [qw, qx, qy, qz]
        self.nw, self.nj = len(self.layout.wheels), len(self.joints)
        self.wheel_u = [w.tau_index for w in self.layout.wheels]   # the control input (tau): wheels' entries
        self.joint_u = list(self.layout.joint_tau)                   # and the manipulator's
        self.iq = [self.ix[n] for n in self.joints]                  # the joints' positions in xc
        self.iv = [self.ix["d" + n] for n in self.joints]            # and their rates
        assert self.f.size1_in(0) == self.nx and self.f.size1_in(1) == self.nu

    # --- numeric helpers (floats) ------------------------------------------------
    def rk4(self, x, tau, payload, dt, fext=np.zeros(6), ground=FLAT, substeps=1):
        h = dt / substeps
        x = np.asarray(x, dtype=float)
        for _ in range(substeps):
            def fx(z):
                return np.asarray(self.f(z, tau, payload, fext, self.gravity, ground)[0]).ravel()
            k1 = fx(x)
            k2 = fx(x + h / 2 * k1)
            k3 = fx(x + h / 2 * k2)
            k4 = fx(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            x[self.quat] /= np.linalg.norm(x[self.quat])
        return x

    def wheel_loads(self, x, ground=FLAT):
        return np.asarray(self.loads(x, ground)).ravel()

    def tree_with_payload(self, payload: float) -> Tree:
        return ctl.with_payload(self.layout, float(payload))

    def hold_torque(self, x, payload: float) -> np.ndarray:
        """The joint torques (nj) that hold the manipulator still relative to a base at rest (RNEA)."""
        tree = self.tree_with_payload(payload)
        nv = 6 + self.layout.nj
        q = np.asarray(x, dtype=float)[:nv + 1]
        return np.array(dyn.rnea(tree, q, np.zeros(nv), np.zeros(nv), None, self.gravity)[6:], dtype=float)

    def equilibrium(self, q, payload: float, ground=FLAT, x=0.0, y=0.0, psi=0.0):
        """The control model at rest with the joints at q (nj; a number for one joint):
        (xc, joint torques (nj), loads).  Newton on (z, roll, pitch, joint torques, wheel
        torque) with the base's x, y, yaw given: the same torque on every wheel holds the
        machine against the slope ahead (zero on level ground), so the loads include the
        traction's load transfer."""
        q = np.atleast_1d(np.asarray(q, dtype=float))
        if q.shape != (self.nj,):
            raise ValueError(f"equilibrium: expected {self.nj} joint positions ({', '.join(self.joints)}), "
                             f"got {q.size}")
        ground = np.asarray(ground, dtype=float)
        rf, state = self._equilibrium_solver(float(payload), ground)
        h, hx, hy = (float(v) for v in height_and_slope(ground, x, y))
        s_f = hx * math.cos(psi) + hy * math.sin(psi)                   # slope ahead and to the left
        s_l = -hx * math.sin(psi) + hy * math.cos(psi)
        p = ca.DM([x, y, psi, *q, -self.contact_height + h])            # F1 over the ground (no sink)
        # start from the ground's tilt (roll atan s_l, pitch -atan s_f: half-angles in the quaternion)
        zs = rf(ca.DM([-ctl.NOMINAL_DEFLECTION, math.atan(s_l) / 2, 0.02 - math.atan(s_f) / 2,
                       *([-1e4] * self.nj), 0.0]), p)
        xe = np.asarray(state(zs, p)).ravel()
        zs = np.asarray(zs).ravel()
        return xe, zs[3:3 + self.nj], self.wheel_loads(xe, ground)

    def _equilibrium_solver(self, payload: float, ground: np.ndarray):
        """(Newton rootfinder rf(z0, p) -> z, state(z, p) -> xc), built once per payload and
        ground; p = (x, y, psi, q_j..., z_ref), z = (dz, roll, pitch, joint torques..., wheel torque)."""
        key = (payload, tuple(ground))
        if key not in self._equilibrium_solvers:
            nj = self.nj
            z, p = ca.SX.sym("z", 4 + nj), ca.SX.sym("p", 4 + nj)
            cz, sz = ca.cos(p[2] / 2), ca.sin(p[2] / 2)
            w_, a_, b_ = ca.sqrt(1 - z[1] ** 2 - z[2] ** 2), z[1], z[2]          # roll/pitch quaternion
            quat = ca.vertcat(cz * w_, cz * a_ - sz * b_, cz * b_ + sz * a_, w_ * sz)   # yaw ⊗ roll/pitch
            ix, rest = self.ix, [ca.SX(0)] * self.nx                        # at rest: every rate zero
            for name, value in (("x", p[0]), ("y", p[1]), ("z", p[3 + nj] + z[0])):
                rest[ix[name]] = value
            for i, k in enumerate(self.iq):
                rest[k] = p[3 + i]
            rest[ix["qw"]:ix["qz"] + 1] = ca.vertsplit(quat)
            xs = ca.vertcat(*rest)
            u = [ca.SX(0)] * self.nu
            for k in self.wheel_u:
                u[k] = z[3 + nj]                                             # one torque on every wheel
            for i, k in enumerate(self.joint_u):
                u[k] = z[3 + i]
            u = ca.vertcat(*u)
            r = self.f(xs, u, payload, ca.DM.zeros(6), self.gravity, ground)[0]
            still = [ix[n] for n in ("wx", "wy", "vx", "vz")] + self.iv      # rates whose derivatives vanish
            g = ca.Function("g", [z, p], [ca.vertcat(*[r[i] for i in still])])
            rf = ca.rootfinder("rf", "newton", g, {"abstol": 1e-9, "max_iter": 50, "error_on_fail": False})
            self._equilibrium_solvers[key] = (rf, ca.Function("state", [z, p], [xs]))
        return self._equilibrium_solvers[key]


def _check_layout(model, layout, wheels: tuple, joints: tuple):
    """The control model's wheels and joints are the model's declared drive layout, there is
    a manipulator, and no joint's name is one of the base's state names."""
    d = model.drive
    if set(d.wheels) != set(wheels) or set(d.manipulator) != set(joints):
        raise ModelError(f"{model.path}: drive: the control model's wheels ({', '.join(wheels)}: rim-contact "
                         f"leaves on the base) and joints ({', '.join(joints)}) are not the declared "
                         f"wheels ({', '.join(d.wheels)}) and manipulator ({', '.join(d.manipulator)})")
    if not joints:
        raise ModelError(f"{model.path}: ssmm mpc needs at least one manipulator joint; the model has none")
    names = layout.state_names
    for n in joints:
        if names.count(n) > 1 or names.count("d" + n) > 1:
            raise ModelError(f"{model.path}: joint {n!r}: its name (or 'd' + it) is a control-state name "
                             f"of the base ({', '.join(names[:7] + names[7 + len(joints):13 + len(joints)])})")

