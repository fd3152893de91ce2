"""Synthetic measured logs: the full model simulated with effects the identified
model does not declare, an exciting manoeuvre and realistic sensor noise.

Used by the tests (tests/test_data_*.py) and the benchmark (bench/bench_identify.py).
The plant is the model file it is given (``Scenario.base_model``, default the
built-in machine: round tyres with tyre damping) with the parameter-change effects
as a model variant regenerated into the cache (``Scenario.plant_contact`` may
override the contact, visibly), stepped by the simulator's C loop (ssmm/sim/integrate.py, semi-implicit Euler,
1e-4 s) under a Python controller evaluated every control period:

* effects with a generalized-force or body-force term enter through their own
  term functions (derive/effects) as extra joint torques / external forces — the
  simulator's extra-force route — evaluated every control period with the normal
  forces of the previous period;
* ground_slope through the ground input; drive_lag by lagging the commanded
  torque (the log records the command); payload, friction_change and wheel_radius
  through a model variant (parameter change, regenerated); measurement effects
  (imu_bias, time_offset on the logged IMU stream, torque_time_offset on the
  logged torques);
* any machine (``Scenario.base_model``): the wheels and sides of its [drive], the
  manoeuvre's wheel rates as rim speeds in m/s, its manipulator joints driven inside their
  limits (``_Driver``); the CAT 262C's logs are what they were, bit for bit;
* ``outside``: effects that are in no library entry, to test that identification
  does not name a library effect for them: ``arm_disturbance`` (a periodic torque
  on the arm), ``arm_spring`` (a hose/gas spring on the arm joint), ``brake_drag``
  (one wheel's brake dragging: a viscous torque on that wheel) and the sensor
  artifact ``torque_gain`` (the arm's torque sensor reads a factor 1 + gain); ``arm_compliance``
  (``k`` N m/rad between the arm's actuator, where its angle is measured, and the arm: the
  logged angle leads the arm's by tau / k).
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sympy as sp

from derive import effects as fx
from derive.ground import FLAT, frame, ground_vector, parameter
from derive import spatial as sv
from derive.model import DEFAULT_MODEL, build_tree, load_model
from derive.validate import Fields

from .. import cache
from ..backends import cache_dir
from ..io import code_key
from ..sim.sensors import Noise, add_noise  # noqa: F401  (the sensor model; re-exported)
from ..sim.simulate import Simulator
from ..sim.variants import simulation_variant
from .logs import layout, sidecar_name, write_log
from .residual import geometry, manipulator_kinematics

WHEEL_R = 0.45
OUTSIDE = ("arm_disturbance", "arm_spring", "brake_drag", "torque_gain", "arm_compliance")


# --- the plant ---------------------------------------------------------------------------------
def plant_variant(sc: "Scenario"):
    """(generated folder, name, model file) of the plant: the base model file with its own
    contact (``plant_contact`` overrides it) and the parameter-change effects (payload,
    friction), through the simulator's variants (rendered into the cache once)."""
    contact = dict(sc.plant_contact)
    params = {}
    if "wheel_radius" in sc.effects:
        overrides_fx = {"wheel_radius": dict(sc.effects["wheel_radius"])}
    else:
        overrides_fx = {}
    if "payload" in sc.effects:
        params["payload"] = float(sc.effects["payload"]["mass"])
    if "friction_change" in sc.effects:
        contact["friction"] = float(sc.effects["friction_change"]["mu"])
    overrides = {"contact": contact} if contact else {}
    if params:
        overrides["parameters"] = params
    if overrides_fx:
        overrides["effects"] = overrides_fx
    return simulation_variant(sc.base_model, overrides)


# --- the manoeuvre ------------------------------------------------------------------------------
# (duration, left wheel speed, right wheel speed) [s, rad/s]: forward, turns both ways,
# reverse, spot turns both ways, several speeds
CYCLE = [(1.5, 0.0, 0.0), (3.0, 2.5, 2.5), (3.0, 1.0, 3.5), (2.5, 5.0, 5.0), (2.0, 7.0, 7.0), (1.5, 0.0, 0.0),
         (3.0, -3.0, -3.0), (3.0, 3.5, 1.0), (2.5, -2.0, 2.0), (2.5, 2.0, -2.0), (2.0, 1.5, 1.5),
         (2.5, -6.0, -6.0), (1.5, 0.0, 0.0)]


def wheel_reference(t, cycle=CYCLE, ramp=4.0):
    """(left, right) wheel-speed references, rate limited to `ramp` rad/s^2 (exactly: the
    piecewise-constant profile convolved with a ramp)."""
    return _reference(t, _cycle_table(tuple(tuple(c) for c in cycle)), ramp)


def _reference(t, table, ramp):
    """wheel_reference on a cycle's table (``_cycle_table``)."""
    T, ts, sides = table
    tc = t % T
    out = []
    for vals in sides:
        prev = vals[-1]
        y = prev
        for k, v in enumerate(vals):
            if tc >= ts[k]:
                # value = prev + step clipped by ramp over elapsed time since the step
                step = v - (vals[k - 1] if k > 0 else prev)
                dur = abs(step) / ramp if step else 0.0
                frac = 1.0 if dur == 0 else min(1.0, (tc - ts[k]) / dur)
                y = (vals[k - 1] if k > 0 else prev) + step * frac
        out.append(y)
    return out


@functools.lru_cache(maxsize=16)
def _cycle_table(cycle: tuple) -> tuple:
    """(period, segment start times, (left values, right values)) of a manoeuvre cycle: what
    wheel_reference reads at every control period (computed once per cycle)."""
    return (sum(c[0] for c in cycle), tuple(np.cumsum([0.0] + [c[0] for c in cycle]).tolist()),
            tuple(tuple(c[side] for c in cycle) for side in (1, 2)))


def arm_reference(t, scale=1.0, profile="sines"):
    """q_arm reference (rad) and its rate.  "sines": two sines, speeds up to ~0.55 rad/s
    both ways (speeds vary: viscous and Coulomb friction separate); "triangle": between
    -0.5 and 0.1 rad at a constant 0.3 rad/s (|speed| constant: they do not)."""
    if profile == "triangle":
        T = 4.0
        ph = (t % T) / T
        if ph < 0.5:
            return -0.5 + 1.2 * ph * scale, 0.3 * scale
        return 0.1 - 1.2 * (ph - 0.5) * scale, -0.3 * scale
    w1, w2 = 2 * np.pi * 0.13, 2 * np.pi * 0.41
    q = -0.2 + scale * (0.3 * np.sin(w1 * t) + 0.12 * np.sin(w2 * t + 1.0))
    qd = scale * (0.3 * w1 * np.cos(w1 * t) + 0.12 * w2 * np.cos(w2 * t + 1.0))
    return q, qd


@dataclass
class Scenario:
    duration: float = 30.0
    rate: float = 100.0                  # log rate [Hz]
    effects: dict = field(default_factory=dict)   # id -> {param: value} (not declared to identification)
    disturbance: dict | None = None      # {"amplitude": N m, "period": s}: periodic arm torque (outside the library)
    outside: dict = field(default_factory=dict)   # effects in no library entry (OUTSIDE), id -> {param: value}
    noise: Noise = field(default_factory=Noise)
    seed: int = 0
    arm_scale: float = 1.0
    arm_profile: str = "sines"           # or "triangle" (constant arm speed: friction laws confounded)
    cycle: list = field(default_factory=lambda: list(CYCLE))
    dt: float = 1e-4
    control_period: float = 2e-3
    base_model: Path = DEFAULT_MODEL
    # overrides of the model file's [contact] for the plant (default none: the file's own)
    plant_contact: dict = field(default_factory=dict)


class _Driver:
    """The controller (called by the simulator once per control period): wheel-speed PI
    towards the manoeuvre's left/right references (model.drive's sides; the references in m/s
    at the rim of the base model's wheels, ``_WheelPI``), the manipulator joints' PD with gravity
    feed-forward (``_ArmPD``; the CAT's arm: ``_CatArm``)."""

    def __init__(self, sc, plant):
        self.sc = sc
        # where the wheels and the manipulator joints sit in tau, q and v (from the model)
        wheels = list(plant.drive.wheels)
        self.wheel_tau = np.array([plant.joint_index(w) for w in wheels])
        self.wheel_v = np.array([plant.v_index(w) for w in wheels])
        self.left = np.array([plant.drive.side(w) > 0 for w in wheels])
        self.table = _cycle_table(tuple(tuple(c) for c in sc.cycle))
        self.wheel = _WheelPI(load_model(sc.base_model))
        self.arm = _CatArm(sc, plant) if _CatArm.fits(plant) else _ArmPD(sc, plant)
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
        q_arm = q[self.q[0]]
        cmd[self.tau[0]] = (-self.arm_moment * 9.81 * math.cos(q_arm) + 1.5e6 * (qa - q_arm)
                            + 1.2e5 * (qad - v[self.v[0]]))


ARM_OMEGA, ARM_ZETA = 20.0, 0.8      # rad/s, -: the CAT arm's closed loop (1.5e6, 1.2e5 on ~3750 kg m^2)


class _ArmPD:
    """Any machine's manipulator: each joint (model.drive.manipulator) a PD about
    ``joint_reference`` with gains from its reflected inertia I (the bodies it carries, about
    its axis, or their mass for a prismatic joint, at the reference's centre): kp = I ω²,
    kd = 2 ζ ω I (ARM_OMEGA, ARM_ZETA: the CAT arm's loop), plus the gravity torque of the
    bodies it carries and of the payload (J_jᵀ m g at each centre of mass, the base held level)
    fed forward."""

    def __init__(self, sc, plant):
        self.sc, self.g = sc, geometry(plant)     # (the manipulator's chain: residual.py's kinematics)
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
        self.kp = inertia * ARM_OMEGA ** 2
        self.kd = 2 * ARM_ZETA * ARM_OMEGA * inertia

    def _kin(self, q):
        g = self.g
        v = np.zeros((len(q), 6 + len(q[0]) - 7))
        return manipulator_kinematics(g, q, v, v)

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
        return a if self.g.prismatic[k] else np.cross(a, x - o)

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
        """(M,) the joint torques that hold the carried masses against gravity at q: -Σ m J_jᵀ g."""
        kin, out = self._kin(q), np.zeros(len(self.g.joints))
        for k in range(len(out)):
            for b, m, c, _ in self.masses:
                if self._carried(k, b):
                    x = kin["p"][0, b] + kin["R"][0, b] @ c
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
        ff = self.gravity_torque(np.asarray(q, float)[None, :])
        cmd[g.joint_tau] = ff + self.kp * (qr - q[g.joint_q]) + self.kd * (qdr - v[g.joint_v])


def joint_reference(t, k: int, limits, prismatic: bool, sc) -> tuple:
    """(q, q̇) reference of manipulator joint k: the first joint follows ``arm_reference``'s
    profile (sines or triangle) about the centre of its limits, the others sines at their own
    frequencies (incommensurate, so that every joint's speed varies on its own); amplitudes a
    fraction of the limits' range (0.42 rad or 0.2 m without limits)."""
    lo, hi = limits.lower, limits.upper
    full = 0.2 if prismatic else 0.42
    if lo is not None and hi is not None:
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        amp = min(full, 0.6 * half)
    else:
        centre, amp = 0.0, full
    if k == 0:
        qa, qad = arm_reference(t, sc.arm_scale, sc.arm_profile)
        return centre + amp / 0.42 * (qa + 0.2), amp / 0.42 * qad
    w1, w2 = 2 * np.pi * 0.13 * (1 + 0.37 * k), 2 * np.pi * 0.41 * (1 + 0.23 * k)
    a1, a2 = amp * 0.3 / 0.42, amp * 0.12 / 0.42
    return (centre + sc.arm_scale * (a1 * np.sin(w1 * t + k) + a2 * np.sin(w2 * t + 1.0 + k)),
            sc.arm_scale * (a1 * w1 * np.cos(w1 * t + k) + a2 * w2 * np.cos(w2 * t + 1.0 + k)))


class _Effects:
    """The simulator's extra-force hook: the undeclared effects' terms, from the effects' own
    term functions (derive/effects), as body wrenches (fext) and generalized forces (nv)."""

    def __init__(self, sc, sim, driver):
        self.sc, self.sim, self.driver = sc, sim, driver
        plant = sim.model
        forces = {e.id for e in fx.FORCES}
        terms = {k: fx.validate({k: v}, Fields(source="synthetic log"))[k] for k, v in sc.effects.items()
                 if k in forces}
        self.model = dataclasses.replace(plant, effects=terms)
        self.tree = build_tree(plant)
        self.needs_fn = "rolling_resistance" in terms
        self.lag_T = sc.effects.get("drive_lag", {}).get("T", 0.0)
        self.applied = None
        self.t_last = None
        self.normal = sim.c.evaluator(sim.gravity, sim.ground) if self.needs_fn else None

    def __call__(self, t, q, v):
        sim = self.sim
        Q = np.zeros(sim.nv)
        fext = sim.zero_fext
        if self.model.effects:
            fn = None
            if self.needs_fn:                # the plant's normal forces (they do not depend on u)
                ev = self.normal
                ev.x[:sim.nq], ev.x[sim.nq:sim.nq + sim.nv] = q, v          # u = 0
                ev(ev.x, self.driver.cmd, sim.zero_fext)
                fn = list(ev.fn)
            tq = fx.joint_force(self.model, self.tree, q, v)
            fb = fx.body_force(self.model, self.tree, q, v, fn)
            if tq is not None:
                Q[6:] += np.asarray(tq, dtype=float)
            if fb is not None:               # body wrenches: the simulator applies them (fext)
                fext = np.asarray(fb, dtype=float)
        if self.lag_T > 0:                   # applied wheel torque lags the (logged) command
            cmd = self.driver.cmd[self.driver.wheel_tau]
            if self.applied is None or self.t_last is None or t <= 0:
                self.applied = cmd.copy()
            else:
                a = math.exp(-self.sc.control_period / self.lag_T)
                self.applied = a * self.applied + (1 - a) * cmd
            self.t_last = t
            Q[self.driver.wheel_v] += self.applied - cmd
        out = self.sc.outside
        d = self.sc.disturbance or out.get("arm_disturbance")
        arm_v = self.driver.arm_v
        if d:
            Q[arm_v] += d["amplitude"] * math.sin(2 * math.pi * t / d["period"])
        if "arm_spring" in out:
            a = out["arm_spring"]
            Q[arm_v] += -a["k"] * (q[self.driver.arm_q] - a.get("q0", 0.0))
        if "brake_drag" in out:
            b = out["brake_drag"]
            iv = self.driver.wheel_v[int(b.get("wheel", 0))]
            Q[iv] += -b["b"] * v[iv]
        return Q if fext is sim.zero_fext else (fext, Q)


def simulate(sc: Scenario):
    """(t, q, v, tau_logged, imu, fn per body) noiseless at the log rate, and the plant model."""
    gen, name, src = plant_variant(sc)
    ground = list(FLAT)
    if "ground_slope" in sc.effects:
        g = sc.effects["ground_slope"]
        ground = list(ground_vector(z0=g.get("z0", 0.0), slope_x=g["slope_x"], slope_y=g["slope_y"]))
    sim = Simulator(gen, name, src, ground=ground, dt=sc.dt, control_period=sc.control_period)
    plant = sim.model
    driver = _Driver(sc, plant)
    hook = _Effects(sc, sim, driver)
    x0 = initial_state(sim.c, plant, ground, sc)
    sim.settle(x0, driver, duration=1.0, extra_forces=hook)
    driver.integ[:] = 0.0
    traj = sim.run(x0, sc.duration, driver, extra_forces=hook, log_rate=sc.rate)
    if traj.diverged is not None:
        raise RuntimeError(f"synthetic log: the simulation diverged: {traj.diverged}")
    return traj.t, traj.q, traj.v, traj.tau, traj.imu, traj.fn, plant


def initial_state(sim, plant, ground, sc):
    """At rest on the ground plane (tilted onto it), wheels at their static sink."""
    x = np.zeros(sim.nx)
    g = geometry(load_model(sc.base_model))         # the nominal tyres (a worn one settles onto the ground)
    below = -float(g.contact[:, 2].min())           # the wheels' lowest rim points below F1 (d + r)
    m = sum(float(np.asarray(I)[5, 5]) for I in build_tree(plant).I)
    delta = (m * 9.81 / len(g.wheel_radius) / plant.contact.stiffness) ** (2 / 3)
    sx, sy = parameter(ground, "slope_x"), parameter(ground, "slope_y")
    pitch, roll = -math.atan(sx), math.atan(sy)
    cy, sy_, cr, sr = math.cos(pitch / 2), math.sin(pitch / 2), math.cos(roll / 2), math.sin(roll / 2)
    quat = np.array([cr * cy, sr * cy, cr * sy_, -sr * sy_])
    quat /= np.linalg.norm(quat)
    n = np.array(frame(sx, sy)[0], dtype=float)                 # the plane's normal
    x[:3] = np.array([0.0, 0.0, parameter(ground, "z0")]) + n * (below - delta)
    x[3:7] = quat
    arm = _CatArm(sc, plant) if _CatArm.fits(plant) else _ArmPD(sc, plant)
    x[arm.q] = arm.reference(0.0)[0]
    return x


def make_log(sc: Scenario, path=None, imu: bool = True) -> Path:
    """Simulate the scenario, add noise and the measurement effects, write the log (CSV +
    JSON sidecar with the truth) into the cache (keyed by the scenario; concurrent runs
    simulate it once) and copy it to `path` when given.  Returns the log's path."""
    key = hashlib.sha256(repr((sc.duration, sc.rate, sorted((k, sorted(v.items())) for k, v in sc.effects.items()),
                               sc.disturbance, sorted((k, sorted(v.items())) for k, v in sc.outside.items()),
                               sc.noise, sc.seed, sc.arm_scale, sc.arm_profile, sc.cycle, sc.dt,
                               sc.control_period, Path(sc.base_model).read_bytes(), imu,
                               sorted(sc.plant_contact.items()),
                               _SYNTH_VERSION, _code_fingerprint(sc.base_model))).encode()).hexdigest()[:16]
    cached = cache_dir() / "data" / "logs" / f"log_{key}.csv"
    entry = (cached, sidecar_name(cached))
    if not cache.usable(entry, f"synthetic log {cached.name}"):
        with cache.lock(cached):         # one simulation at a time: a concurrent run waits, then finds it
            if any(cache.problem(p) for p in entry):                # (its notice given above)
                _simulate_into(sc, cached, imu)
    if path is None:
        return cached
    path = Path(path)
    shutil.copyfile(cached, path)
    shutil.copyfile(sidecar_name(cached), sidecar_name(path))
    return path


def _simulate_into(sc: Scenario, cached: Path, imu: bool) -> None:
    """make_log's simulation, noise and measurement effects, written to the cache entry."""
    t, q, v, tau, acc, fn, plant = simulate(sc)
    if "arm_compliance" in sc.outside:  # the arm's angle measured at its actuator, a spring k to the arm:
        k = plant.joint_index(plant.drive.manipulator[0])      # the actuator leads the arm by tau / k
        stiff = float(sc.outside["arm_compliance"]["k"])
        q, v = q.copy(), v.copy()
        q[:, 7 + k] += tau[:, k] / stiff
        v[:, 6 + k] += np.gradient(tau[:, k], t) / stiff
    rng = np.random.default_rng(sc.seed)
    q, v, tau, acc = add_noise(t, q, v, tau, acc, sc.noise, rng)
    eff = sc.effects
    if "time_offset" in eff:            # IMU samples late by dt: acc_logged(t) = acc(t - dt)
        d = eff["time_offset"]["dt"]
        acc = np.column_stack([np.interp(t - d, t, acc[:, k]) for k in range(3)])
    if "torque_time_offset" in eff:     # torque samples late by dt: tau_logged(t) = tau(t - dt)
        d = eff["torque_time_offset"]["dt"]
        tau = np.column_stack([np.interp(t - d, t, tau[:, k]) for k in range(tau.shape[1])])
    arm = plant.joint_index(plant.drive.manipulator[0])        # the first manipulator joint (the CAT's arm)
    if "torque_gain" in sc.outside:     # the arm's torque sensor misreads by a factor
        tau[:, arm] = tau[:, arm] * (1.0 + sc.outside["torque_gain"]["gain"])
    if "imu_bias" in eff:
        b = eff["imu_bias"]
        acc = acc + np.array([b.get("bx", 0.0), b.get("by", 0.0), b.get("bz", 0.0)])
    meta = {"source": "ssmm.data.synth",
            "truth": {"effects": eff, "disturbance": sc.disturbance, "outside": sc.outside,
                      "noise": sc.noise.__dict__,
                      "seed": sc.seed}}
    cols = layout(plant)
    extra = {f"fn_{n}": fn[:, i] for i, n in enumerate(("base",) + cols.joints)}
    write_log(cached, t, q, v, tau, acc if imu else None, meta=meta, extra=extra, layout=cols)
    cache.record(cached), cache.record(sidecar_name(cached))      # verified on every use


_SYNTH_VERSION = 3


def _code_fingerprint(base_model) -> str:
    """What a cached log depends on besides the scenario: the model's generated code
    (ssmm.io.code_key: its content hash when generated/ is current, else the hash of its
    sources) and the simulator's sources, so that a cached log is never reused after
    either changes."""
    sim_dir = Path(__file__).resolve().parents[1] / "sim"
    h = hashlib.sha256(code_key(load_model(base_model)).encode())
    for f in sorted(sim_dir.glob("*.py")) + sorted(sim_dir.glob("*.c")) + [Path(__file__).resolve()]:
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()
