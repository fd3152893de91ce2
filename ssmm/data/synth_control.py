"""The synthetic logs' controllers (ssmm/data/synth.py), called by the simulator once per
control period: the wheel-speed PI towards the manoeuvre (ssmm/data/synth_manoeuvre.py),
the CAT 262C's arm PD and any machine's manipulator PD with gravity feed-forward."""
from __future__ import annotations

import functools
import math

import numpy as np
import sympy as sp

from derive import effects as fx
from derive import spatial as sv
from derive.model import DEFAULT_MODEL, build_tree, load_model

from ..sim.integrate import Program
from .geometry import geometry
from .kinematics import cross, manipulator_positions
from .synth_manoeuvre import _cycle_table, _reference, arm_reference, joint_reference

WHEEL_R = 0.45


class _Driver:
    """The controller (called by the simulator once per control period): wheel-speed PI
    towards the manoeuvre's left/right references (model.drive's sides; the references in m/s
    at the rim of the base model's wheels, ``_WheelPI``), the manipulator joints' PD with gravity
    feed-forward (``_ArmPD``; the CAT's arm: ``_CatArm``)."""

    def __init__(self, sc, plant, csim=None):
        self.sc = sc
        # where the wheels and the manipulator joints sit in tau, q and v (from the model)
        wheels = list(plant.drive.wheels)
        self.wheel_tau = np.array([plant.joint_index(w) for w in wheels])
        self.wheel_v = np.array([plant.v_index(w) for w in wheels])
        self.left = np.array([plant.drive.side(w) > 0 for w in wheels])
        self.table = _cycle_table(tuple(tuple(c) for c in sc.cycle))
        self.wheel = _WheelPI(load_model(sc.base_model))
        self.arm = _CatArm(sc, plant) if _CatArm.fits(plant) else _ArmPD(sc, plant, csim)
        self.arm_tau, self.arm_q, self.arm_v = self.arm.tau[0], self.arm.q[0], self.arm.v[0]
        self.ntau = len(plant.joints)
        self.integ = np.zeros(len(wheels))
        self.cmd = np.zeros(self.ntau)
        self.t_last = None

    def torque(self, t, q, v):
        sc = self.sc
        dt = sc.control_period if self.t_last is not None else 0.0
        self.t_last = t
        wl, wr = _reference(t, self.table, 4.0) if t > 0 else (0.0, 0.0)
        w = self.wheel
        err = np.where(self.left, wl, wr) * w.speed - v[self.wheel_v]
        self.integ += err * dt
        cmd = np.zeros(self.ntau)
        cmd[self.wheel_tau] = np.minimum(np.maximum(w.kp * err + w.ki * self.integ, -w.limit), w.limit)
        self.arm.command(cmd, t, q, v)
        self.cmd = cmd
        return cmd


@functools.lru_cache(maxsize=1)
def _cat_wheel_load() -> float:
    """The CAT 262C's (the built-in machine's) ``_wheel_load``: the reference of the wheel gains."""
    return _wheel_load(load_model(DEFAULT_MODEL))


def _wheel_load(model) -> float:
    """Mass times mean wheel radius per wheel [kg m]: what one wheel's torque drives."""
    radius = [r for _, r in fx.base.wheels(model)]
    mass = sum(float(np.asarray(I)[5, 5]) for I in build_tree(model).I)
    return mass * (sum(radius) / len(radius)) / len(radius)


class _WheelPI:
    """Wheel-speed PI gains and torque limit, the CAT's (3000 N m s/rad, 6000 N m/rad, ±6000 N m)
    scaled by the machine's mass times wheel radius per wheel, and the factor from the
    manoeuvre's wheel rates (rad/s of the CAT's 0.45 m wheels: WHEEL_R) to this machine's:
    the same rim speeds in m/s.  From the base model file (the nominal machine the operator
    drives, not the plant's payload or worn tyres)."""

    def __init__(self, nominal):
        k = _wheel_load(nominal) / _cat_wheel_load()
        self.kp, self.ki, self.limit = 3000.0 * k, 6000.0 * k, 6000.0 * k
        self.speed = np.array([WHEEL_R / nominal_r for nominal_r in _drive_radii(nominal)])


def _drive_radii(model) -> list:
    """The rim radius of every wheel of model.drive.wheels (model order)."""
    radius = {model.bodies[i].name: r for i, r in fx.base.wheels(model)}
    return [radius[w] for w in model.drive.wheels]


class _CatArm:
    """The CAT 262C's arm: PD (1.5e6 N m/rad, 1.2e5 N m s/rad) about ``arm_reference`` with the
    beam's and the payload's gravity torque fed forward (its logs are the tests' references:
    kept as they were)."""

    @staticmethod
    def fits(plant) -> bool:
        return len(plant.drive.manipulator) == 1 and {"m6", "l6"} <= set(plant.values())     # the CAT's arm beam

    def __init__(self, sc, plant):
        vals = plant.values()
        self.sc = sc
        self.arm_moment = vals["m6"] * vals["l6"] / 2 + vals.get("payload", 0.0) * vals["l6"]
        (arm,) = plant.drive.manipulator
        self.tau, self.q, self.v = [plant.joint_index(arm)], [plant.q_index(arm)], [plant.v_index(arm)]

    def reference(self, t):
        qa, qad = arm_reference(t, self.sc.arm_scale, self.sc.arm_profile)
        return [qa], [qad]

    def command(self, cmd, t, q, v):
        qa, qad = arm_reference(t, self.sc.arm_scale, self.sc.arm_profile)
        angle = q[self.q[0]]
        cmd[self.tau[0]] = (-self.arm_moment * 9.81 * math.cos(angle) + 1.5e6 * (qa - angle)
                            + 1.2e5 * (qad - v[self.v[0]]))


ARM_OMEGA, ARM_ZETA = 20.0, 0.8      # rad/s, -: the CAT arm's closed loop (1.5e6, 1.2e5 on ~3750 kg m^2)


class _ArmPD:
    """Any machine's manipulator: each joint (model.drive.manipulator) a PD about
    ``joint_reference`` with gains from its reflected inertia I (the bodies it carries, about
    its axis, or their mass for a prismatic joint, at the reference's centre): kp = I ω²,
    kd = 2 ζ ω I (ARM_OMEGA, ARM_ZETA: the CAT arm's loop), plus the gravity torque of the
    bodies it carries and of the payload (J_jᵀ m g at each centre of mass, the base held level)
    fed forward.  Given the plant's compiled simulator (``csim``, ssmm/sim/integrate.py CSim),
    the feed-forward is its inverse dynamics at rest (``_StaticGravity``); without it, the
    same torque from the chain's kinematics (``gravity_torque``)."""

    def __init__(self, sc, plant, csim=None):
        self.sc, self.g = sc, geometry(plant)     # (the manipulator's chain: kinematics.py)
        g = self.g
        self.tau, self.q, self.v = list(g.joint_tau), list(g.joint_q), list(g.joint_v)
        tree = build_tree(plant)
        names = [b.name for b in plant.bodies]
        self.masses = []                     # (joint position, mass, com in its frame, rotational inertia about the com)
        for k, j in enumerate(g.joints):
            I = np.asarray(tree.I[names.index(j)], float)
            m = I[5, 5]
            c = np.array([I[2, 4], I[0, 5], I[1, 3]]) / m if m > 0 else np.zeros(3)
            cx = sv.skew(list(c))
            self.masses.append((k, m, c, I[:3, :3] - m * cx @ cx.T))
        if plant.payload is not None and plant.payload[0] in [names.index(j) for j in g.joints]:
            vals = plant.parameters
            mp = float(sp.sympify(plant.payload[1]).xreplace(vals))
            pos = np.array([float(sp.sympify(x).xreplace(vals)) for x in plant.payload[2]])
            self.masses.append((g.joints.index(names[plant.payload[0]]), mp, pos, np.zeros((3, 3))))
        self.gravity = np.asarray(plant.gravity, float)
        self.lim = [plant.bodies[names.index(j)].joint.limits for j in g.joints]
        q0 = np.zeros((1, plant.nq))
        q0[0, g.joint_q] = [joint_reference(0.0, k, self.lim[k], g.prismatic[k], sc)[0] for k in range(len(g.joints))]
        inertia = self.reflected_inertia(q0)
        self.static = None if csim is None else _StaticGravity(csim, self.gravity, g.joint_tau)
        self.kp = inertia * ARM_OMEGA ** 2
        self.kd = 2 * ARM_ZETA * ARM_OMEGA * inertia

    def _kin(self, q):
        return manipulator_positions(self.g, q)

    def _carried(self, k, b) -> bool:
        """Whether joint k carries body b (b is k or one of its descendants)."""
        par = self.g.joint_parent
        while b >= 0:
            if b == k:
                return True
            b = par[b]
        return False

    def _jacobian(self, kin, k, x):
        """J_k(x): the motion of point x (F1, (3,)) per unit rate of joint k."""
        a, o = kin["axis"][0, k], kin["origin"][0, k]
        return a if self.g.prismatic[k] else cross(a, x - o)

    def reflected_inertia(self, q) -> np.ndarray:
        """(M,) each joint's inertia about its axis (mass along it) of what it carries, at q."""
        kin, out = self._kin(q), np.zeros(len(self.g.joints))
        for k in range(len(out)):
            for b, m, c, Ic in self.masses:
                if not self._carried(k, b):
                    continue
                R = kin["R"][0, b]
                x = kin["p"][0, b] + R @ c
                J = self._jacobian(kin, k, x)
                out[k] += m * J @ J
                if not self.g.prismatic[k]:
                    a = kin["axis"][0, k]
                    out[k] += a @ (R @ Ic @ R.T) @ a
        return out

    def gravity_torque(self, q) -> np.ndarray:
        """(M,) the joint torques that hold the carried masses against gravity at q: -Σ m J_jᵀ g
        (each centre of mass placed once, then taken by every joint that carries it)."""
        kin, out = self._kin(q), np.zeros(len(self.g.joints))
        centres = [kin["p"][0, b] + kin["R"][0, b] @ c for b, _, c, _ in self.masses]
        for k in range(len(out)):
            for (b, m, _, _), x in zip(self.masses, centres):
                if self._carried(k, b):
                    out[k] -= m * self._jacobian(kin, k, x) @ self.gravity
        return out

    def reference(self, t):
        """(q, q̇) references of the joints (``joint_reference``)."""
        g = self.g
        ref = [joint_reference(t, k, self.lim[k], g.prismatic[k], self.sc) for k in range(len(g.joints))]
        return np.array([r[0] for r in ref]), np.array([r[1] for r in ref])

    def command(self, cmd, t, q, v):
        g = self.g
        qr, qdr = self.reference(t)
        ff = self.gravity_torque(np.asarray(q, float)[None, :]) if self.static is None else self.static(q)
        cmd[g.joint_tau] = ff + self.kp * (qr - q[g.joint_q]) + self.kd * (qdr - v[g.joint_v])



class _StaticGravity:
    """The manipulator joints' static gravity torque g(q) from the compiled plant: a control
    program (ssmm/sim/integrate.py Program, evaluated by CSim.control) with only the joints'
    gravity gains set, i.e. the inverse dynamics at v = 0, vdot = 0, no external force (RNEA,
    Featherstone RBDA 5.3), the base at the origin and level (_ArmPD.gravity_torque's
    convention); the joint angles of q."""

    def __init__(self, csim, gravity, joint_tau):
        self.c, self.gravity, self.joint_tau = csim, gravity, np.asarray(joint_tau)
        program = Program(csim.ntau)
        for j in self.joint_tau:
            program.set(int(j), gravity_compensation=1.0)
        self.packed = program.pack()
        self.x = np.zeros(csim.nx)
        self.x[3] = 1.0                                   # the identity quaternion [w, x, y, z]

    def __call__(self, q) -> np.ndarray:
        nq = self.c.nq
        self.x[7:nq] = q[7:nq]
        return self.c.control(0.0, self.x, self.packed, self.gravity)[self.joint_tau]
