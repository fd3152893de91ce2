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
* ``outside``: effects that are in no library entry, to test that identification
  does not name a library effect for them: ``arm_disturbance`` (a periodic torque
  on the arm), ``arm_spring`` (a hose/gas spring on the arm joint), ``brake_drag``
  (one wheel's brake dragging: a viscous torque on that wheel) and the sensor
  artifact ``torque_gain`` (the arm's torque sensor reads a factor 1 + gain).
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

from derive import effects as fx
from derive.ground import FLAT, frame, ground_vector, parameter
from derive.model import DEFAULT_MODEL, build_tree, load_model
from derive.validate import Fields

from .. import cache
from ..backends import cache_dir
from ..io import code_key
from ..sim.sensors import Noise, add_noise  # noqa: F401  (the sensor model; re-exported)
from ..sim.simulate import Simulator
from ..sim.variants import simulation_variant
from .logs import write_log

WHEEL_R = 0.45
OUTSIDE = ("arm_disturbance", "arm_spring", "brake_drag", "torque_gain")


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
    towards the manoeuvre's left/right references, arm PD with gravity feed-forward."""

    def __init__(self, sc, plant):
        self.sc = sc
        vals = plant.values()
        self.arm_moment = vals["m6"] * vals["l6"] / 2 + vals.get("payload", 0.0) * vals["l6"]
        # where the wheels and the arm sit in tau, q and v (from the model)
        wheels = [plant.bodies[i].name for i, _ in fx.base.wheels(plant)]
        self.wheel_tau = np.array([plant.joint_index(w) for w in wheels])
        self.wheel_v = np.array([plant.v_index(w) for w in wheels])
        self.table = _cycle_table(tuple(tuple(c) for c in sc.cycle))
        self.arm_tau, self.arm_q, self.arm_v = plant.joint_index("arm"), plant.q_index("arm"), plant.v_index("arm")
        self.ntau = len(plant.joints)
        self.integ = np.zeros(len(wheels))
        self.cmd = np.zeros(self.ntau)
        self.t_last = None

    def torque(self, t, q, v):
        sc = self.sc
        dt = sc.control_period if self.t_last is not None else 0.0
        self.t_last = t
        wl, wr = _reference(t, self.table, 4.0) if t > 0 else (0.0, 0.0)
        err = np.array([wl, wr, wl, wr]) - v[self.wheel_v]
        self.integ += err * dt
        cmd = np.zeros(self.ntau)
        cmd[self.wheel_tau] = np.minimum(np.maximum(3000.0 * err + 6000.0 * self.integ, -6000.0), 6000.0)
        qa, qad = arm_reference(t, sc.arm_scale, sc.arm_profile)
        q_arm = q[self.arm_q]
        cmd[self.arm_tau] = (-self.arm_moment * 9.81 * math.cos(q_arm) + 1.5e6 * (qa - q_arm)
                             + 1.2e5 * (qad - v[self.arm_v]))
        self.cmd = cmd
        return cmd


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
    vals = plant.values()
    d, r = vals["d"], vals["r"]
    m = sum(float(np.asarray(I)[5, 5]) for I in build_tree(plant).I)
    delta = (m * 9.81 / 4 / plant.contact.stiffness) ** (2 / 3)
    sx, sy = parameter(ground, "slope_x"), parameter(ground, "slope_y")
    pitch, roll = -math.atan(sx), math.atan(sy)
    cy, sy_, cr, sr = math.cos(pitch / 2), math.sin(pitch / 2), math.cos(roll / 2), math.sin(roll / 2)
    quat = np.array([cr * cy, sr * cy, cr * sy_, -sr * sy_])
    quat /= np.linalg.norm(quat)
    n = np.array(frame(sx, sy)[0], dtype=float)                 # the plane's normal
    x[:3] = np.array([0.0, 0.0, parameter(ground, "z0")]) + n * (d + r - delta)
    x[3:7] = quat
    x[plant.q_index("arm")] = arm_reference(0.0, sc.arm_scale, sc.arm_profile)[0]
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
    entry = (cached, cached.with_suffix(".json"))
    if not cache.usable(entry, f"synthetic log {cached.name}"):
        with cache.lock(cached):         # one simulation at a time: a concurrent run waits, then finds it
            if any(cache.problem(p) for p in entry):                # (its notice given above)
                _simulate_into(sc, cached, imu)
    if path is None:
        return cached
    path = Path(path)
    shutil.copyfile(cached, path)
    shutil.copyfile(cached.with_suffix(".json"), path.with_suffix(".json"))
    return path


def _simulate_into(sc: Scenario, cached: Path, imu: bool) -> None:
    """make_log's simulation, noise and measurement effects, written to the cache entry."""
    t, q, v, tau, acc, fn, plant = simulate(sc)
    rng = np.random.default_rng(sc.seed)
    q, v, tau, acc = add_noise(t, q, v, tau, acc, sc.noise, rng)
    eff = sc.effects
    if "time_offset" in eff:            # IMU samples late by dt: acc_logged(t) = acc(t - dt)
        d = eff["time_offset"]["dt"]
        acc = np.column_stack([np.interp(t - d, t, acc[:, k]) for k in range(3)])
    if "torque_time_offset" in eff:     # torque samples late by dt: tau_logged(t) = tau(t - dt)
        d = eff["torque_time_offset"]["dt"]
        tau = np.column_stack([np.interp(t - d, t, tau[:, k]) for k in range(tau.shape[1])])
    if "torque_gain" in sc.outside:     # the arm's torque sensor misreads by a factor
        tau[:, 4] = tau[:, 4] * (1.0 + sc.outside["torque_gain"]["gain"])
    if "imu_bias" in eff:
        b = eff["imu_bias"]
        acc = acc + np.array([b.get("bx", 0.0), b.get("by", 0.0), b.get("bz", 0.0)])
    meta = {"source": "ssmm.data.synth",
            "truth": {"effects": eff, "disturbance": sc.disturbance, "outside": sc.outside,
                      "noise": sc.noise.__dict__,
                      "seed": sc.seed}}
    extra = {f"fn_{n}": fn[:, i] for i, n in enumerate(["base", "fl", "fr", "rl", "rr", "arm"])}
    write_log(cached, t, q, v, tau, acc if imu else None, meta=meta, extra=extra)
    cache.record(cached), cache.record(cached.with_suffix(".json"))      # verified on every use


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
