"""Running simulations: the ``Simulator``, scenarios, the ``ssmm simulate`` command, the demo.

Python use::

    from ssmm.sim.simulate import Simulator, TorqueTable
    sim = Simulator()                                  # built-in CAT 262C, generated/
    x0 = sim.initial_state(arm=0.0)                    # wheels at their static sink
    ctl = sim.program()                                # or a callable tau(t, q, v), an object
    ctl.set(4, kp=2e5, kd=5e4, gravity_compensation=1, qref=0.0)   # with .torque(t, q, v),
    ctl.set(0, kd=2000, vref=([0, 1], [0, 4.4]), limit=3000)      # or a TorqueTable
    sim.settle(x0, ctl)                                # damped settling into equilibrium
    traj = sim.run(x0, 5.0, ctl, extra_forces=None)    # extra_forces(t, q, v) -> fext (36), Q (nv) or both
    traj.write("out.csv")
    step = sim.advance(x, tau, 160)                    # or step x in place with tau held (an
                                                       # outside controller's loop): .fn_mean, .diverged

Inputs are held over each control period (zero-order hold).  A ``Program``
(per-joint PD / speed / torque tables, also what scenario files describe) is
evaluated in C and the whole run stays in C; Python controllers and
``extra_forces`` are called once per control period, with the C loop running
the steps in between.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from derive.contact import static_sink
from derive.emit.targets import TARGETS
from derive.ground import FLAT
from derive.model import DEFAULT_MODEL
from derive.validate import Fields

from ..backends import GENERATED
from . import disturbance, log as simlog, size, tracking
from .control import joint_positions
from .errors import ScenarioError, SimulationDiverged
from .integrate import DEFAULT_FLAGS, METHODS, CSim, Program, as_table, header_parameter_names, simulator_set
from .models import load_tree  # noqa: F401  (also part of this module's interface)
from .mujoco_engine import run_scenario as run_mujoco
from .scenario import check_run_options, wheel_groups
from .trajectory import Trajectory, rounded_steps, whole_steps
from .variants import numeric_names, runtime_variant, shared_runtime

SETTLE_RATE = 350.0      # 1/s: settling damping c = SETTLE_RATE * diag(H(q0))


class TorqueTable:
    """Joint torques piecewise linear in time: t (N,) sorted, tau (N, ntau), no NaN."""

    def __init__(self, t, tau):
        t = np.asarray(t, dtype=float)
        tau = np.asarray(tau, dtype=float)
        if tau.ndim != 2 or tau.shape[0] != t.shape[0]:
            raise ScenarioError(f"torque table: tau must have shape (len(t), joints), got {tau.shape} "
                                f"for {t.shape[0]} times")
        for j in range(tau.shape[1]):
            as_table(f"torque table column {j}", t, tau[:, j])
        self.t, self.tau = t, tau

    def program(self, ntau: int) -> Program:
        if self.tau.shape[1] != ntau:
            raise ScenarioError(f"torque table: expected {ntau} joint columns, got {self.tau.shape[1]}")
        p = Program(ntau)
        for j in range(ntau):
            p.set(j, ff=(self.t, self.tau[:, j]), field=f"torque table column {j}")
        return p


@dataclass
class Advance:
    """What ``Simulator.advance`` reports."""
    steps: int                       # steps done (fewer if it diverged)
    fn: np.ndarray                   # normal force per body at the first step
    imu: np.ndarray                  # IMU specific force at the first step
    fn_mean: np.ndarray              # normal force per body, mean over the steps done
    diverged: SimulationDiverged | None = None


class Simulator:
    """The simulator of one generated model (see the module docstring)."""

    def __init__(self, generated: Path | str = GENERATED, name: str = "cat262c", model_path=None, *,
                 gravity=None, ground=FLAT, dt: float = 2.5e-4, method: str = "euler",
                 control_period: float = 1e-3, max_penetration: float = 0.05, flags=DEFAULT_FLAGS,
                 params=None):
        self.model, tree = load_tree(model_path if model_path is not None else DEFAULT_MODEL)
        self.tree = tree
        self.generated, self.name = Path(generated), name     # the generated code it runs
        # params: the values of the code's run-time parameters ([parameters] runtime); None:
        # the model file's (model_path: the values this simulator's numbers use too)
        if params is None:                   # the code's run-time parameters: the model file's values
            names = header_parameter_names((Path(generated) / TARGETS["c"].path(name, "header")).read_text(), name)
            params = [self.model.value_of(n) for n in names] or None
        implicit = method == "implicit"      # the library with the implicit step only when it is used
        self.c = CSim(generated, name, flags, params, implicit)
        self.nq, self.nv, self.nb, self.nc = self.c.nq, self.c.nv, self.c.nb, self.c.nc
        if self.model.nq != self.nq or self.model.nv != self.nv:
            raise ScenarioError(f"model file {self.model.path} does not match the generated code in {generated}")
        self.body_names = tree.names
        self.joint_names = self.model.joint_names            # the order of tau, q[7:], v[6:]
        self.point_body = [i for i in range(tree.nb)
                           for _ in range(len(tree.contact_points[i]) + (tree.rims[i] is not None))]
        if len(self.point_body) != self.nc:
            raise ScenarioError(f"model file {self.model.path}: {len(self.point_body)} contact points, "
                                f"generated code {self.nc}")
        self.wheel_names = self.model.drive.wheels             # the log's fn_* columns (ssmm/sim/log.py)
        self.wheel_bodies = tuple(self.body_names.index(n) for n in self.wheel_names)
        self.gravity = np.array(self.model.gravity if gravity is None else gravity, dtype=float)
        self.ground = np.array(ground, dtype=float)
        Fields(ScenarioError).choice("method", method, METHODS)
        self.dt, self.method, self.control_period = float(dt), method, float(control_period)
        self.max_penetration = float(max_penetration)
        self.spp = whole_steps(self.control_period, self.dt)
        self.zero_fext = np.zeros(6 * self.nb)

    # --- states and inputs ------------------------------------------------------------
    def program(self) -> Program:
        return Program(self.nv - 6)

    def initial_state(self, x=0.0, y=0.0, yaw=0.0, z="auto", joints=None, orientation=None,
                      **positions) -> np.ndarray:
        """A state at rest: base at (x, y) with heading yaw, level (or with the unit
        quaternion ``orientation`` [qw, qx, qy, qz], e.g. tilted with a slope); joint
        positions all of ``joints`` (model order), or by joint name (``arm=0.3``; others 0);
        ``z="auto"`` puts the deepest contact point at the static sink of an even load on the wheels."""
        s = np.zeros(self.c.nx)
        s[0], s[1] = x, y
        s[3], s[6] = math.cos(yaw / 2), math.sin(yaw / 2)
        if orientation is not None:
            o = np.asarray(orientation, dtype=float)
            if o.shape != (4,) or not np.all(np.isfinite(o)) or abs(np.linalg.norm(o) - 1) > 1e-9:
                raise ScenarioError(f"initial_state: orientation must be a unit quaternion, got {orientation!r}")
            s[3:7] = o
        if joints is not None:
            s[7:self.nq] = joints
        s[7:self.nq] = joint_positions(self.joint_names, s[7:self.nq], positions)
        if z == "auto":
            s[2] = 0.0
            d0, _ = self.c.max_penetration(s, self.ground)      # depth of the lowest point at z = 0
            mass = self.c.mass_matrix(s[:self.nq])[3, 3]
            n = max(len(self.wheel_bodies), 1)
            load = mass * float(np.linalg.norm(self.gravity)) / n
            s[2] = d0 - static_sink(load, self.model.contact.stiffness)
        else:
            s[2] = float(z)
        return s

    def _route(self, controller):
        """('program', packed) or ('python', f(t, q, v) -> tau)."""
        ntau = self.nv - 6
        if controller is None:
            controller = Program(ntau)
        if isinstance(controller, TorqueTable):
            controller = controller.program(ntau)
        if isinstance(controller, Program):
            packed = controller.pack()
            return "program", packed
        f = getattr(controller, "torque", None) or controller
        if not callable(f):
            raise ScenarioError("controller: expected a Program, a TorqueTable, a callable tau(t, q, v) "
                                "or an object with a method torque(t, q, v)")

        def tau_of(t, q, v):
            tau = np.asarray(f(t, q, v), dtype=float)
            if tau.shape != (ntau,) or not np.isfinite(tau).all():
                raise ScenarioError(f"controller: at t = {t:g} s returned {tau!r}; expected {ntau} finite torques")
            return tau
        return "python", tau_of

    def _extra(self, extra_forces, t, q, v, tau):
        """(fext, tau) with the hook's forces added: a wrench per body in body coordinates
        (6 nb), generalized forces (nv: the base rows are the wrench on the base in F1), or a
        pair of the two."""
        if extra_forces is None:
            return self.zero_fext, tau
        e = extra_forces(t, q, v)
        fext = self.zero_fext
        for part in (e if isinstance(e, tuple) and len(e) == 2 else (e,)):
            a = np.asarray(part, dtype=float)
            if not np.isfinite(a).all():
                raise ScenarioError(f"extra_forces: at t = {t:g} s returned a non-finite value")
            if a.shape == (6 * self.nb,):
                fext = fext + a
            elif a.shape == (self.nv,):
                fext = fext.copy()
                fext[:6] += a[:6]
                tau = tau + a[6:]
            else:
                raise ScenarioError(f"extra_forces: expected {6 * self.nb} (fext) or {self.nv} (generalized "
                                    f"forces) values or a pair of them, got shape {a.shape}")
        return fext, tau

    # --- settling ---------------------------------------------------------------------
    def settle(self, x: np.ndarray, controller=None, duration: float = 0.5, rate: float = SETTLE_RATE,
               extra_forces=None) -> np.ndarray:
        """Damped settling in place: the controller at t = 0 (time frozen) plus a
        generalized damping -rate diag(H(q0)) v, for `duration` seconds."""
        if duration <= 0:
            return x
        damping = rate * np.diag(self.c.mass_matrix(x[:self.nq])).copy()
        nper = max(int(round(duration / self.control_period)), 1)
        kind, ctl = self._route(controller)
        if kind == "program" and extra_forces is None:
            frozen = _freeze(ctl, self.c, x, self.gravity)
            k = 0
            while k < nper:                   # the C loop hands control back every WALL_BUDGET s
                done, _, info = self.c.run(x, k, nper - k, self.spp, self.dt, frozen, self.zero_fext,
                                           self.gravity, self.ground, self.method, damping, self.max_penetration)
                if info[0]:
                    raise self._diverged(info, 0.0, during="settling")
                k += done
            return x
        for _ in range(nper):
            q, v = x[:self.nq].copy(), x[self.nq:self.nq + self.nv].copy()
            tau = (self.c.control(0.0, x, ctl, self.gravity) if kind == "program" else ctl(0.0, q, v))
            fext, tau = self._extra(extra_forces, 0.0, q, v, tau)
            done, _, _, info = self.c.integrate(x, self.spp, self.dt, tau, fext, self.gravity, self.ground,
                                                self.method, damping, self.max_penetration)
            if info[0]:
                raise self._diverged(info, 0.0, during="settling")
        return x

    # --- the run ----------------------------------------------------------------------
    def run(self, x0: np.ndarray, duration: float, controller=None, extra_forces=None,
            log_rate: float = 100.0, progress=None, stats_after: float | None = None,
            chunk: float | None = None) -> Trajectory:
        """Simulate from x0 (copied) for `duration` s; log rows every 1/log_rate s,
        t = 0 and t = duration included.  A divergence ends the run early: the
        trajectory holds the rows up to it and ``diverged`` the exception.
        stats_after: accumulate per-step statistics (no-load share per body,
        vertical acceleration mean/std) from that time on.  chunk: simulated seconds
        per call into the C loop (default 0.1 s with a progress callback, else 1 s: each
        call has a fixed Python cost, which short calls would multiply at large implicit steps)."""
        Fields(ScenarioError).number("duration", duration, positive=True)
        every = whole_steps(1.0 / log_rate, self.control_period, "log_rate", "control period")
        x = np.array(x0, dtype=float)
        nper = rounded_steps(duration, self.control_period)
        kind, ctl = self._route(controller)
        stats = np.zeros(self.c.nstats)
        k_stats = None if stats_after is None else int(math.ceil(stats_after / self.control_period - 1e-9))
        rows, diverged = [], None
        chunk = (0.1 if progress else 1.0) if chunk is None else chunk
        per_chunk = max(int(round(chunk / self.control_period)), 1)
        if k_stats is not None:
            per_chunk = math.gcd(per_chunk, k_stats) if k_stats > 0 else per_chunk
        if progress:
            progress(0.0, 0.0, duration)
        c0, w0 = time.thread_time(), time.perf_counter()
        step = self.c.stepper(x, self.gravity, self.ground, self.method, None, self.max_penetration, stats)
        k = 0
        while k < nper and diverged is None:
            n = min(per_chunk, nper - k)
            if k_stats is not None and k < k_stats:        # a call that returned early: realign
                n = min(n, k_stats - k)
            st = stats if (k_stats is not None and k >= k_stats) else None
            if kind == "program" and extra_forces is None:
                done, r, info = self.c.run(x, k, n, self.spp, self.dt, ctl, self.zero_fext, self.gravity,
                                           self.ground, self.method, None, self.max_penetration, every, st)
                rows.append(r)
            else:
                done, info = 0, step.info
                for p in range(n):
                    kk = k + p
                    t = kk * self.spp * self.dt
                    q, v = x[:self.nq].copy(), x[self.nq:self.nq + self.nv].copy()
                    tau = (self.c.control(t, x, ctl, self.gravity) if kind == "program" else ctl(t, q, v))
                    fext, tau_all = self._extra(extra_forces, t, q, v, tau)
                    logged = kk % every == 0
                    if logged:
                        before = x[:self.nq + self.nv].copy()
                    nd = step(self.spp, self.dt, tau_all, fext, st is not None)
                    if logged:
                        rows.append(np.concatenate([[t], before, tau, step.imu, step.fn])[None, :])
                    if info[0]:
                        info[3] = kk * self.spp + nd
                        break
                    done += 1
            if info[0]:
                diverged = self._diverged(info, None)
            k += done if diverged is None else n
            if progress:
                progress(min(k, nper) / nper, min(k, nper) * self.control_period, duration)
        if diverged is None and nper % every == 0:
            t = nper * self.spp * self.dt
            q, v = x[:self.nq].copy(), x[self.nq:self.nq + self.nv].copy()
            tau = (self.c.control(t, x, ctl, self.gravity) if kind == "program" else ctl(t, q, v))
            fext, tau_all = self._extra(extra_forces, t, q, v, tau)
            _, fnb, imu, _ = self.c.rhs(x, tau_all, fext, self.gravity, self.ground)
            rows.append(np.concatenate([[t], x[:self.nq + self.nv], tau, imu, fnb])[None, :])
        cpu, wall = time.thread_time() - c0, time.perf_counter() - w0
        rows = np.vstack(rows) if rows else np.zeros((0, self.c.log_width))
        return Trajectory(rows, self.nq, self.nv, self.joint_names, self.wheel_bodies, self.wheel_names,
                          diverged, _stats(stats, self.nb, self.body_names), wall, cpu, x,
                          wheel_groups=wheel_groups(self.model))

    # --- stepping for outside controllers -------------------------------------------
    def advance(self, x: np.ndarray, tau, steps: int, fext=None, t0: float = 0.0) -> "Advance":
        """Step x (the full state [q, v, u, effect states], float64, modified in place) `steps` times
        with tau (and fext, a wrench per body in body coordinates, 6 nb) held: the loop
        for a controller that runs outside the simulator (e.g. the NMPC's plant).  t0,
        the time of x, only dates a divergence."""
        if not isinstance(x, np.ndarray) or x.dtype != np.float64 or x.shape != (self.c.nx,) \
                or not x.flags.c_contiguous:
            raise ScenarioError(f"advance: x must be a contiguous float64 array of {self.c.nx} values")
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
            raise ScenarioError(f"advance: steps must be a whole number >= 1, got {steps!r}")
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.nv - 6,) or not np.all(np.isfinite(tau)):
            raise ScenarioError(f"advance: tau must be {self.nv - 6} finite torques, got {tau!r}")
        fext = self.zero_fext if fext is None else np.asarray(fext, dtype=float)
        if fext.shape != (6 * self.nb,) or not np.all(np.isfinite(fext)):
            raise ScenarioError(f"advance: fext must be {6 * self.nb} finite values (a wrench per body)")
        stats = np.zeros(self.c.nstats)
        done, fn, imu, info = self.c.integrate(x, steps, self.dt, tau, fext, self.gravity, self.ground,
                                               self.method, None, self.max_penetration, stats)
        err = self._diverged(info, t0 + done * self.dt) if info[0] else None
        return Advance(int(done), fn, imu, _fn_mean(stats, self.nb), err)

    def forces(self, x: np.ndarray, tau=None, fext=None) -> tuple[np.ndarray, np.ndarray]:
        """(normal force per body, IMU specific force) at the state x."""
        tau = np.zeros(self.nv - 6) if tau is None else tau
        _, fn, imu, _ = self.c.rhs(x, tau, self.zero_fext if fext is None else fext, self.gravity, self.ground)
        return fn, imu

    def _diverged(self, info, t, during=None) -> SimulationDiverged:
        status, idx, val, step = int(info[0]), int(info[1]), float(info[2]), int(info[3])
        if t is None:
            t = step * self.dt
        if status == 2:
            body = self.body_names[self.point_body[idx]] if 0 <= idx < len(self.point_body) else "?"
            quantity = (f"penetration of contact point {idx} ({body}) {val:.4g} m exceeds the limit "
                        f"{self.max_penetration:g} m")
        else:
            quantity = f"state {self.state_name(idx)} is {val!r}"
        where = f" during settling" if during else ""
        return SimulationDiverged(f"simulation diverged{where} at t = {t:.6g} s: {quantity}", t, quantity)

    def state_name(self, i: int) -> str:
        nq, nv = self.nq, self.nv
        qn = ["x", "y", "z", "qw", "qx", "qy", "qz"] + [f"q_{simlog.short(j)}" for j in self.joint_names]
        vn = ["wx", "wy", "wz", "vx", "vy", "vz"] + [f"dq_{simlog.short(j)}" for j in self.joint_names]
        if i < nq:
            return qn[i]
        if i < nq + nv:
            return vn[i - nq]
        k = (i - nq - nv) // 2
        body = self.body_names[self.point_body[k]] if k < len(self.point_body) else "?"
        return f"u[{i - nq - nv}] (tangential state of contact point {k}, {body})"


def _freeze(packed, c: CSim, x, gravity):
    """The program with every table held at its t = 0 value."""
    gains, tabs, tt, ty = packed
    ty = ty.copy()
    for j in range(len(tabs) // 6):
        for m in range(3):
            off, n = tabs[6 * j + 2 * m], tabs[6 * j + 2 * m + 1]
            if n:
                ty[off:off + n] = ty[off]
    return gains, tabs, tt, ty


def _fn_mean(s: np.ndarray, nb: int) -> np.ndarray:
    """Mean normal force per body over the steps the C loop's statistics counted."""
    return s[7 + nb:7 + 2 * nb] / max(s[0], 1)


def _stats(s: np.ndarray, nb: int, names) -> dict:
    n = s[0]
    if n == 0:
        return {}
    mean = s[1 + nb:4 + nb] / n
    var = np.maximum(s[4 + nb:7 + nb] / n - mean ** 2, 0)
    return {"steps": int(n), "no_load_share": {names[b]: s[1 + b] / n for b in range(nb)},
            "imu_mean": mean, "imu_std": np.sqrt(var),
            "fn_mean": dict(zip(names, _fn_mean(s, nb)))}


# --- scenarios ----------------------------------------------------------------------------
def simulator_for(scn, model_path=None, dt=None, progress_msg=None, runtime=None) -> Simulator:
    """The simulator of a scenario: its model variant ([model] overrides), with the
    parameters named in ``runtime`` read at run time (default: the numeric overrides; one
    compiled library for all their values; ssmm/sim/variants.py runtime_variant)."""
    if runtime is None:
        runtime = numeric_names(scn.model)
    try:
        runtime = shared_runtime(model_path, list(runtime), scn.model)
        gen, name, mpath, _ = runtime_variant(model_path, scn.model, runtime, progress=progress_msg,
                                             subset=simulator_set(scn.method))
    except ScenarioError as exc:          # [model] overrides: name the scenario file
        where = str(getattr(scn, "path", "") or "")
        if where and str(exc).startswith("model"):
            raise ScenarioError(f"{where}: {exc}") from None
        raise
    return Simulator(gen, name, mpath, gravity=scn.gravity, ground=scn.ground,
                     dt=scn.dt if dt is None else dt, method=scn.method,
                     control_period=scn.control_period, max_penetration=scn.max_penetration)


ENGINES = ("ssmm", "mujoco")


def check_engine(engine: str) -> str:
    if engine not in ENGINES:
        raise ScenarioError(f"--engine: unknown engine {engine!r} (available: {', '.join(ENGINES)})")
    return engine


def run_scenario(scn, *, model_path=None, duration=None, dt=None, progress=None, progress_msg=None,
                 stats_after=None, sim: Simulator | None = None, engine: str = "ssmm",
                 tyre_stiffness: dict | None = None) -> tuple[Trajectory, Simulator]:
    """Simulate a loaded scenario (ssmm.sim.scenario.load).  Returns the trajectory
    (check ``.diverged``) and the simulator.  ``engine="mujoco"`` runs the same
    scenario in MuJoCo (ssmm/sim/mujoco_engine.py; the simulator returned is then a
    ``MujocoSimulator``, the trajectory has the same layout and log schema);
    ``tyre_stiffness`` {wheel: factor}, MuJoCo only: a softer (or stiffer) tyre."""
    check_engine(engine)
    check_run_options(duration, dt)
    if tyre_stiffness and engine != "mujoco":
        raise ScenarioError("--tyre-stiffness: only for --engine mujoco (the ssmm contact stiffness is one "
                            "constant of the generated contact law)")
    model = sim.model if sim is not None else load_tree(model_path if model_path is not None else DEFAULT_MODEL)[0]
    if sim is None:                       # the scenario's names, before a model variant is rendered
        scn.bind(model)
    size.check(scn, model, duration, dt)  # steps, rows, memory: before any work
    if engine == "mujoco":
        return run_mujoco(scn, model_path=model_path, duration=duration, dt=dt, progress=progress,
                          progress_msg=progress_msg, stats_after=stats_after, sim=sim,
                          tyre_stiffness=tyre_stiffness)
    if dt is not None:
        whole_steps(scn.control_period, dt, "--dt: control_period", "--dt")
    sim = sim or simulator_for(scn, model_path, dt, progress_msg)
    ini = scn.initial
    x0 = sim.initial_state(x=ini.get("x", 0.0), y=ini.get("y", 0.0), yaw=ini.get("yaw", 0.0),
                           z=ini.get("z", "auto"), **scn.initial_joints(sim.model))
    prog = scn.program(sim)
    push = None
    if scn.disturbances:
        push = disturbance.extra_forces(scn.disturbances, sim.tree, where=f"{scn.path}: disturbance")
    sim.settle(x0, prog, ini.get("settle", 0.5))          # settling (before t = 0): no disturbances
    traj = sim.run(x0, scn.duration if duration is None else duration, prog, extra_forces=push,
                   log_rate=scn.log_rate, progress=progress, stats_after=stats_after)
    traj.control_check = tracking.check(prog, traj, sim.joint_names)
    return traj, sim
