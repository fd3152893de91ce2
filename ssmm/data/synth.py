"""Synthetic measured logs: the full model simulated with effects the identified
model does not declare, an exciting manoeuvre and realistic sensor noise.

Used by the tests (tests/test_data_*.py) and the benchmark (bench/bench_identify.py).
The plant is the model file it is given (``Scenario.base_model``, default the
built-in machine: round tyres with tyre damping) with the parameter-change effects
as a model variant regenerated into the cache (``Scenario.plant_contact`` may
override the contact, visibly), stepped by the simulator's C loop (ssmm/sim/integrate.py, semi-implicit Euler,
1e-4 s) under a Python controller evaluated every control period:

* effects with a generalized-force or body-force term enter as the force elements of
  the plant's tree (derive/forces.py applied): extra joint torques / external forces — the
  simulator's extra-force route — evaluated every control period with the normal
  forces of the previous period;
* ground_slope through the ground input; drive_lag by lagging the commanded
  torque (the log records the command); payload, friction_change and wheel_radius
  through a model variant (parameter change, regenerated); measurement effects
  (imu_bias, time_offset on the logged IMU stream, torque_time_offset on the
  logged torques);
* any machine (``Scenario.base_model``): the wheels and sides of its [drive], the
  manoeuvre's wheel rates as rim speeds in m/s, its manipulator joints driven inside their
  limits (``_Driver``, ssmm/data/synth_control.py; the manoeuvre: ssmm/data/synth_manoeuvre.py);
  the CAT 262C's logs are what they were, bit for bit;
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
import hashlib
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from derive import effects as fx
from derive import forces
from derive.ground import FLAT, frame, ground_vector, parameter
from derive.model import DEFAULT_MODEL, build_tree, load_model
from derive.validate import Fields

from .. import cache
from ..backends import cache_dir
from ..io import code_key
from ..sim.sensors import Noise, add_noise  # noqa: F401  (the sensor model; re-exported)
from ..sim.simulate import Simulator
from ..sim.variants import simulation_variant
from .logs import layout, sidecar_name, write_log
from .geometry import geometry
from .synth_control import ARM_OMEGA, ARM_ZETA, WHEEL_R, _ArmPD, _CatArm, _Driver  # noqa: F401  (re-exported)
from .synth_manoeuvre import CYCLE, arm_reference, joint_reference, wheel_reference  # noqa: F401  (re-exported)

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


class _Effects:
    """The simulator's extra-force hook: the undeclared effects' terms, as the force elements of
    the plant's tree with them (derive/forces.py), as body wrenches (fext) and generalized
    forces (nv)."""

    def __init__(self, sc, sim, driver):
        self.sc, self.sim, self.driver = sc, sim, driver
        plant = sim.model
        terms = {k: fx.validate({k: v}, Fields(source="synthetic log"))[k] for k, v in sc.effects.items()
                 if k in fx.EFFECTS and fx.EFFECTS[k].has_force()}
        self.model = dataclasses.replace(plant, effects=terms)
        self.tree = build_tree(self.model)           # the terms as its force elements (derive/forces.py)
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
            tq, fext = forces.applied(self.tree, q, v, Q[6:], sim.zero_fext, fn)
            Q[6:] = tq                       # body wrenches: the simulator applies them (fext)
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
    driver = _Driver(sc, plant, sim.c)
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
    sources), the simulator's sources and the synthetic logs' own (this module, its
    controllers and manoeuvre, and the manipulator kinematics and geometry the controllers
    use), so that a cached log is never reused after either changes."""
    here = Path(__file__).resolve().parent
    sim_dir = here.parent / "sim"
    own = [here / f for f in ("synth.py", "synth_control.py", "synth_manoeuvre.py", "kinematics.py", "geometry.py")]
    h = hashlib.sha256(code_key(load_model(base_model)).encode())
    for f in sorted(sim_dir.glob("*.py")) + sorted(sim_dir.glob("*.c")) + own:
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()
