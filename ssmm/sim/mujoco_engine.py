"""The same scenario files in MuJoCo: an independent engine for cross-checks and outside data.

    from ssmm.sim import scenario
    from ssmm.sim.simulate import run_scenario
    traj, sim = run_scenario(scenario.load("straight"), engine="mujoco")   # or engine="ssmm"
    traj.write("straight_mujoco.csv")                                      # the ssmm log schema

or ``ssmm simulate --engine mujoco --scenario straight --out LOG.csv``.

The machine is the MJCF of derive/mjcf.py built from the same model file (with the
scenario's ``[model]`` overrides applied to the file's text, as the ssmm simulator's
model variants do, without generating code).  What runs the same as in the ssmm
simulator:

* the control: the scenario's ``Program`` (ssmm/sim/integrate.py) evaluated with
  ``Program.evaluate`` once per control period and held (zero-order hold); the
  gravity compensation torque is MuJoCo's own (the bias force at zero velocity);
* ``[initial]``: x, y, yaw, arm, z (``"auto"``: the lowest contact geometry
  touching the ground), ``settle``: the program frozen at t = 0 plus a joint damping
  of ``SETTLE_RATE`` × diag(M(q0)) (MuJoCo integrates it implicitly) for that time;
* ``[ground]`` z0, slope_x, slope_y: the ground plane shifted and tilted; ``gravity``;
* ``[[disturbance]]``: the same wrench (ssmm/sim/disturbance.py's ``extra_forces``)
  applied through ``xfrc_applied`` at each body's centre of mass;
* ``duration``, ``control_period``, ``log_rate``, ``max_penetration`` (a contact
  deeper than it, a non-finite state or a MuJoCo bad-acceleration warning stop the
  run as ``SimulationDiverged``, the log kept).

Only here: ``tyre_stiffness`` (``--tyre-stiffness WHEEL=FACTOR``), a soft or under-inflated
tyre: the wheel's contact stiffness k' × FACTOR with its damping ratio kept (b' × √FACTOR),
on that wheel's contact geoms, which take priority over the ground's (MuJoCo mixes two
direct-form solrefs by their element-wise minimum: the stiffer would win).  The ssmm
simulator's contact stiffness is one constant of the generated contact law, not per wheel.
On a rigid chassis a softer tyre carries less of the load: the other diagonal takes it.

Not the same: the step.  MuJoCo runs its ``implicitfast`` integrator with step
``MAX_STEP`` (2 ms) or the control period when that is shorter (1 ms in every
scenario), not the scenario's ``dt`` (chosen for the ssmm C loop's explicit contact,
stable to 5e-4 s) and not its ``method``; ``dt=`` (``--dt``) sets the step (it must
divide the control period).  Cannot run (``ScenarioError`` naming the feature, exit
2, nothing written): a Gaussian bump in ``[ground]`` and a model MJCF cannot
express (derive/mjcf.py).

Log rows: the state at the start of each logged control period, the torques held
over it, the IMU (accelerometer at the F1 origin: specific force in F1) averaged over the
log interval centred on the row, as a real IMU's output filter does (an instantaneous
sample of MuJoCo's step aliases the ringing of its soft contact, which the logged states
do not follow, into the 100 Hz log), and the normal force per body (sum over its contacts)
of the first step of that period; the last row at t = duration from a forward evaluation.
"""
from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from derive import effects as effects_lib
from derive.ground import FLAT, parameter
from derive.mjcf import ground_plane, to_mjcf
from derive.model import DEFAULT_MODEL, ModelError, build_tree, load_model

from . import disturbance, tracking
from .control import joint_positions
from .errors import ScenarioError, SimulationDiverged
from .integrate import Program
from .scenario import check_run_options, wheel_groups
from .trajectory import Trajectory, rounded_steps, whole_steps
from .variants import apply_overrides

MAX_STEP = 2e-3            # s: MuJoCo's step (at most; it must divide the control period)
SETTLE_RATE = 350.0        # 1/s: as ssmm/sim/simulate.py's settling
TYRE_FACTOR = (1e-3, 1e3)  # the range of a tyre's stiffness factor (beyond: not a tyre of the machine)


def _mujoco():
    try:
        import mujoco  # lazy: MuJoCo, an optional engine
    except ImportError as exc:          # pragma: no cover - a regular dependency
        raise ScenarioError(f"--engine mujoco: the mujoco package is not installed ({exc})") from None
    return mujoco


def unsupported(scn) -> str | None:
    """The scenario feature the MuJoCo route cannot run, named, or None."""
    if parameter(scn.ground, "bump_height") != 0.0:
        return (f"{scn.path}: ground.bump: the MuJoCo engine runs plane ground only "
                "(z0, slope_x, slope_y), not a Gaussian bump")
    return None


def model_for(model_path=None, overrides: dict | None = None):
    """The Model of a model file with a scenario's [model] overrides applied (no code generated)."""
    path = Path(model_path) if model_path is not None else DEFAULT_MODEL
    if not path.is_file():
        raise ScenarioError(f"--model: no such model file: {path}")
    if not overrides:
        return load_model(path)
    text = apply_overrides(path.read_text(encoding="utf-8"), overrides)
    with tempfile.TemporaryDirectory(prefix="ssmm_mjcf_") as tmp:
        p = Path(tmp) / path.name
        p.write_text(text, encoding="utf-8")
        try:
            return load_model(p)
        except ModelError as exc:
            raise ScenarioError(f"model: the overridden model is invalid: {exc}") from None


def check_tyre_stiffness(factors, wheels) -> dict:
    """{wheel: factor} validated against the model's wheels (ScenarioError naming the field)."""
    out = {}
    for name, f in dict(factors or {}).items():
        field = f"tyre_stiffness.{name}"
        if name not in wheels:
            raise ScenarioError(f"{field}: not a wheel of the model (its wheels: {', '.join(wheels)})")
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) \
                or not TYRE_FACTOR[0] <= f <= TYRE_FACTOR[1]:
            raise ScenarioError(f"{field}: {f!r}: expected a stiffness factor {TYRE_FACTOR[0]:g} .. {TYRE_FACTOR[1]:g}")
        out[name] = float(f)
    return out


def interval_mean(samples: np.ndarray, h: float, t: np.ndarray, period: float, fallback: np.ndarray) -> np.ndarray:
    """The mean of ``samples`` (one per step of h s, from t = 0) over [t - period/2,
    t + period/2) for every time in ``t``; ``fallback``'s row where the window holds none."""
    ts = np.arange(len(samples)) * h
    csum = np.vstack([np.zeros((1, samples.shape[1])), np.cumsum(samples, axis=0)])
    tol = 1e-9 * h
    lo = np.searchsorted(ts, t - period / 2 - tol)
    hi = np.searchsorted(ts, t + period / 2 - tol)
    n = (hi - lo)[:, None]
    return np.where(n > 0, (csum[hi] - csum[lo]) / np.maximum(n, 1), fallback)


class MujocoSimulator:
    """One model in MuJoCo with the ssmm simulator's interface for scenarios
    (``initial_state``, ``settle``, ``run`` -> ssmm.sim.trajectory.Trajectory)."""

    engine = "mujoco"
    method = "implicitfast"

    def __init__(self, model=None, model_path=None, *, gravity=None, ground=FLAT, dt: float | None = None,
                 control_period: float = 1e-3, max_penetration: float = 0.05, tyre_stiffness: dict | None = None):
        mujoco = self.mj = _mujoco()
        self.model = model if model is not None else load_model(model_path)
        self.tyre_stiffness = check_tyre_stiffness(tyre_stiffness, self.model.drive.wheels)
        self.tree = build_tree(self.model)
        self.control_period = float(control_period)
        if dt is None:
            n = max(int(math.ceil(self.control_period / MAX_STEP - 1e-9)), 1)
            dt = self.control_period / n
        self.spp = whole_steps(self.control_period, float(dt), "control_period", "MuJoCo step")
        self.dt = float(dt)
        self.max_penetration = float(max_penetration)
        self.gravity = np.array(self.model.gravity if gravity is None else gravity, dtype=float)
        self.ground = np.array(effects_lib.ground(self.model, tuple(ground)), dtype=float)
        if parameter(self.ground, "bump_height") != 0.0:
            raise ScenarioError("ground: the MuJoCo engine runs plane ground only, not a Gaussian bump")
        self.xml = to_mjcf(self.model, timestep=self.dt, ground=self.ground)
        self.m = mujoco.MjModel.from_xml_string(self.xml)
        self.d = mujoco.MjData(self.m)
        self._d0 = mujoco.MjData(self.m)           # scratch: gravity torque at zero velocity
        self.m.opt.gravity[:] = self.gravity
        gid = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
        self.plane_point, self.normal = ground_plane(self.ground)
        self.ground_geom = gid
        # layout: ssmm's q = [x, y, z, qw..qz, joints], v = [w (F1), v_O (F1), joint rates]
        self.body_names = self.tree.names
        self.joint_names = self.model.joint_names            # the order of tau, q[7:], v[6:]
        self.nq, self.nv, self.nb = self.model.nq, self.model.nv, len(self.body_names)
        self.ntau = self.nv - 6
        jid = [mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, n_) for n_ in self.joint_names]
        self.qadr = np.array([self.m.jnt_qposadr[j] for j in jid])
        self.vadr = np.array([self.m.jnt_dofadr[j] for j in jid])
        self.act = np.array([mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_ACTUATOR, n_)
                             for n_ in self.joint_names])
        self.body_id = np.array([mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_BODY, n_)
                                 for n_ in self.body_names])
        self.geom_to_body = np.full(self.m.ngeom, -1)
        mj_to_ours = {int(b): i for i, b in enumerate(self.body_id)}
        for g in range(self.m.ngeom):
            self.geom_to_body[g] = mj_to_ours.get(int(self.m.geom_bodyid[g]), -1)
        self.wheel_names = self.model.drive.wheels             # the log's fn_* columns (ssmm/sim/log.py)
        self.wheel_bodies = tuple(self.body_names.index(n) for n in self.wheel_names)
        self.imu_adr = self.m.sensor_adr[mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_SENSOR, "imu")]
        self.contact_geoms = [g for g in range(self.m.ngeom)
                              if self.m.geom_contype[g] and g != gid]
        for name, f in self.tyre_stiffness.items():
            self.soften(name, f)
        self._f6 = np.zeros(6)
        self._R = np.empty(9)
        self.zero_fext = np.zeros(6 * self.nb)

    def soften(self, wheel: str, factor: float) -> None:
        """The wheel's contact stiffness × factor, its damping ratio kept (module docstring)."""
        b = self.body_names.index(wheel)
        for g in self.contact_geoms:
            if self.geom_to_body[g] == b:
                self.m.geom_solref[g, 0] *= factor
                self.m.geom_solref[g, 1] *= math.sqrt(factor)
                self.m.geom_priority[g] = 1

    # --- state in ssmm's layout ---------------------------------------------------------
    def q_v(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.d
        q = np.empty(self.nq)
        q[:7] = d.qpos[:7]
        q[7:] = d.qpos[self.qadr]
        R = self._R
        self.mj.mju_quat2Mat(R, d.qpos[3:7])
        v = np.empty(self.nv)
        v[:3] = d.qvel[3:6]                                 # body angular velocity (local)
        self.mj.mju_mulMatTVec(v[3:6], R.reshape(3, 3), d.qvel[:3])       # world linear velocity -> F1
        v[6:] = d.qvel[self.vadr]
        return q, v

    def set_q_v(self, q, v=None) -> None:
        d = self.d
        d.qpos[:7] = q[:7]
        d.qpos[self.qadr] = q[7:]
        d.qvel[:] = 0.0
        if v is not None:
            R = np.empty(9)
            self.mj.mju_quat2Mat(R, np.asarray(q[3:7], dtype=float))
            d.qvel[:3] = R.reshape(3, 3) @ v[3:6]
            d.qvel[3:6] = v[:3]
            d.qvel[self.vadr] = v[6:]

    def program(self) -> Program:
        return Program(self.ntau)

    def initial_state(self, x=0.0, y=0.0, yaw=0.0, z="auto", joints=None, **positions) -> np.ndarray:
        """Set and return a state at rest (ssmm layout [q, v]): level base at (x, y), heading
        yaw; joint positions all of ``joints`` or by name (``arm=0.3``); z="auto": the lowest
        contact geometry touching the ground."""
        q = np.zeros(self.nq)
        q[0], q[1] = x, y
        q[3], q[6] = math.cos(yaw / 2), math.sin(yaw / 2)
        if joints is not None:
            q[7:] = joints
        q[7:] = joint_positions(self.joint_names, q[7:], positions)
        if z == "auto":
            q[2] = 0.0
            self.set_q_v(q)
            self.mj.mj_kinematics(self.m, self.d)
            q[2] = self._depth() / self.normal[2]
        else:
            q[2] = float(z)
        self.set_q_v(q)
        self.mj.mj_forward(self.m, self.d)
        return np.concatenate([q, np.zeros(self.nv)])

    def _depth(self) -> float:
        """Largest depth of a contact geometry below the ground plane (after mj_kinematics)."""
        m, d, n = self.m, self.d, self.normal
        worst = -np.inf
        for g in self.contact_geoms:
            c, R = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)
            s = m.geom_size[g]
            t = m.geom_type[g]
            if t == self.mj.mjtGeom.mjGEOM_SPHERE:
                low = float(n @ c) - s[0]
            elif t == self.mj.mjtGeom.mjGEOM_BOX:
                low = float(n @ c) - float(np.abs(R.T @ n) @ s[:3])
            elif t == self.mj.mjtGeom.mjGEOM_CYLINDER:
                a = R[:, 2]
                radial = n - (n @ a) * a
                low = float(n @ c) - s[0] * float(np.linalg.norm(radial)) - s[1] * abs(float(n @ a))
            else:                                           # pragma: no cover - mjcf emits only these
                low = float(n @ c)
            worst = max(worst, float(n @ self.plane_point) - low)
        return worst

    # --- inputs -------------------------------------------------------------------------
    def gravity_torque(self) -> np.ndarray:
        """Static gravity torque in ssmm's v layout (MuJoCo's bias force at v = 0)."""
        mj, d0 = self.mj, self._d0
        d0.qpos[:] = self.d.qpos
        d0.qvel[:] = 0.0
        mj.mj_kinematics(self.m, d0)
        mj.mj_comPos(self.m, d0)
        mj.mj_comVel(self.m, d0)
        res = np.zeros(self.m.nv)
        mj.mj_rne(self.m, d0, 0, res)
        g = np.zeros(self.nv)
        g[6:] = res[self.vadr]
        return g

    def _torque(self, prog: Program, t: float, q=None, v=None) -> np.ndarray:
        if q is None:
            q, v = self.q_v()
        need_g = bool(np.any(prog.gains[:, 3] != 0))
        return prog.evaluate(t, q, v, self.gravity_torque() if need_g else None)

    def _apply_fext(self, fext) -> None:
        """fext (6 nb: [moment; force] per body at its origin, body coordinates) -> xfrc_applied."""
        d = self.d
        d.xfrc_applied[:] = 0.0
        if fext is None:
            return
        for i in range(self.nb):
            w = fext[6 * i:6 * i + 6]
            if not np.any(w):
                continue
            b = self.body_id[i]
            R = d.xmat[b].reshape(3, 3)
            f, n_o = R @ w[3:], R @ w[:3]
            d.xfrc_applied[b, :3] = f
            d.xfrc_applied[b, 3:] = n_o + np.cross(d.xpos[b] - d.xipos[b], f)

    def normal_forces(self) -> np.ndarray:
        """Normal force per body (sum over its contacts with the ground) of the last forward pass."""
        fn = np.zeros(self.nb)
        d, f6 = self.d, self._f6
        for k in range(d.ncon):
            c = d.contact[k]
            self.mj.mj_contactForce(self.m, d, k, f6)
            for g in (c.geom1, c.geom2):
                b = self.geom_to_body[g]
                if b >= 0:
                    fn[b] += f6[0]
        return fn

    def _check(self, t: float) -> SimulationDiverged | None:
        d = self.d
        if not (math.isfinite(float(d.qpos.sum())) and math.isfinite(float(d.qvel.sum()))):
            return SimulationDiverged(f"simulation diverged at t = {t:.6g} s: the MuJoCo state is not finite",
                                      t, "state not finite")
        if d.warning[self.mj.mjtWarning.mjWARN_BADQACC].number > 0:
            return SimulationDiverged(f"simulation diverged at t = {t:.6g} s: MuJoCo reports a bad "
                                      "acceleration (mjWARN_BADQACC)", t, "bad acceleration")
        if d.ncon:
            dist = float(d.contact.dist[:d.ncon].min())
            if -dist > self.max_penetration:
                q = (f"penetration {-dist:.4g} m exceeds the limit {self.max_penetration:g} m")
                return SimulationDiverged(f"simulation diverged at t = {t:.6g} s: {q}", t, q)
        return None

    # --- settling and the run -------------------------------------------------------------
    def settle(self, prog: Program, duration: float = 0.5, rate: float = SETTLE_RATE) -> None:
        """The program at t = 0 plus a damping rate diag(M(q0)) on every DOF, for `duration` s."""
        if duration <= 0:
            return
        mj, m, d = self.mj, self.m, self.d
        mj.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mj.mj_fullM(m, d, M)
        diag = np.diag(M).copy()
        saved = m.dof_damping.copy()
        m.dof_damping[:] = rate * diag
        try:
            for k in range(max(int(round(duration / self.control_period)), 1)):
                d.ctrl[self.act] = self._torque(prog, 0.0)
                for _ in range(self.spp):
                    mj.mj_step(m, d)
                err = self._check(0.0)
                if err is not None:
                    raise SimulationDiverged(f"{err} (during settling)", 0.0, err.quantity)
        finally:
            m.dof_damping[:] = saved
        d.time = 0.0

    def run(self, duration: float, prog: Program, extra_forces=None, log_rate: float = 100.0, progress=None):
        """Simulate `duration` s from the current state; a Trajectory (ssmm.sim.trajectory)."""
        mj, m, d = self.mj, self.m, self.d
        every = whole_steps(1.0 / log_rate, self.control_period, "log_rate", "control period")
        nper = rounded_steps(duration, self.control_period)
        rows, diverged = [], None
        if progress:
            progress(0.0, 0.0, duration)
        c0, w0 = time.thread_time(), time.perf_counter()
        d.time = 0.0
        report = max(nper // 100, 1)
        imu = np.zeros((nper * self.spp + 1, 3))        # the accelerometer at every step
        j = 0
        for k in range(nper):
            t = k * self.control_period
            q, v = self.q_v()
            tau = self._torque(prog, t, q, v)
            d.ctrl[self.act] = tau
            if extra_forces is not None:
                mj.mj_kinematics(m, d)
                self._apply_fext(extra_forces(t, q, v))      # held over the period, like the torques
            for s in range(self.spp):
                mj.mj_step(m, d)
                imu[j] = d.sensordata[self.imu_adr:self.imu_adr + 3]
                j += 1
                if s == 0 and k % every == 0:
                    rows.append(np.concatenate([[t], q, v, tau, d.sensordata[self.imu_adr:self.imu_adr + 3],
                                                self.normal_forces()]))
            if (k + 1) % every == 0 or k + 1 == nper or not math.isfinite(float(d.qvel.sum())):
                diverged = self._check(t + self.control_period)      # once per log row (and at the end)
                if diverged is not None:
                    break
            if progress and (k + 1) % report == 0:
                progress((k + 1) / nper, (k + 1) * self.control_period, duration)
        if diverged is None and nper % every == 0:
            t = nper * self.control_period
            q, v = self.q_v()
            tau = self._torque(prog, t)
            d.ctrl[self.act] = tau
            mj.mj_forward(m, d)
            rows.append(np.concatenate([[t], q, v, tau, d.sensordata[self.imu_adr:self.imu_adr + 3],
                                        self.normal_forces()]))
            imu[j] = d.sensordata[self.imu_adr:self.imu_adr + 3]
            j += 1
        d.xfrc_applied[:] = 0.0
        cpu, wall = time.thread_time() - c0, time.perf_counter() - w0
        width = 1 + self.nq + self.nv + self.ntau + 3 + self.nb
        rows = np.vstack(rows) if rows else np.zeros((0, width))
        a = 1 + self.nq + self.nv + self.ntau                # the IMU columns
        rows[:, a:a + 3] = interval_mean(imu[:j], self.control_period / self.spp, rows[:, 0], 1.0 / log_rate,
                                         rows[:, a:a + 3])
        q, v = self.q_v()
        return Trajectory(rows, self.nq, self.nv, self.joint_names, self.wheel_bodies, self.wheel_names,
                          diverged, {}, wall, cpu, np.concatenate([q, v]), wheel_groups=wheel_groups(self.model))


def run_scenario(scn, *, model_path=None, duration=None, dt=None, progress=None, progress_msg=None,
                 stats_after=None, sim: MujocoSimulator | None = None, tyre_stiffness: dict | None = None):
    """A loaded scenario in MuJoCo: (Trajectory, MujocoSimulator); see the module docstring."""
    check_run_options(duration, dt)
    why = unsupported(scn)
    if why:
        raise ScenarioError(why)
    if sim is None:
        model = model_for(model_path, scn.model)
        try:
            sim = MujocoSimulator(model, gravity=scn.gravity, ground=scn.ground, dt=dt,
                                  control_period=scn.control_period, max_penetration=scn.max_penetration,
                                  tyre_stiffness=tyre_stiffness)
        except ModelError as exc:
            raise ScenarioError(f"--engine mujoco: {exc}") from None
    ini = scn.initial
    sim.initial_state(x=ini.get("x", 0.0), y=ini.get("y", 0.0), yaw=ini.get("yaw", 0.0),
                      z=ini.get("z", "auto"), **scn.initial_joints(sim.model))
    prog = scn.program(sim)
    push = None
    if scn.disturbances:
        push = disturbance.extra_forces(scn.disturbances, sim.tree, where=f"{scn.path}: disturbance")
    sim.settle(prog, ini.get("settle", 0.5))
    traj = sim.run(scn.duration if duration is None else duration, prog, extra_forces=push,
                   log_rate=scn.log_rate, progress=progress)
    if stats_after is not None:
        traj.stats = statistics(traj, stats_after, sim.body_names)
    traj.control_check = tracking.check(prog, traj, sim.joint_names)
    return traj, sim


def statistics(traj, after: float, body_names=None) -> dict:
    """Per logged sample from `after` on: no-load share per body (by ``body_names``, the model's,
    root first), IMU mean and std, mean normal force."""
    sel = traj.t >= after - 1e-12
    if not np.any(sel):
        return {}
    fn = traj.fn[sel]
    imu = traj.imu[sel]
    bodies = tuple(body_names) if body_names is not None and len(body_names) == fn.shape[1] \
        else tuple(range(fn.shape[1]))
    return {"steps": int(sel.sum()),
            "no_load_share": {bodies[b]: float(np.mean(~(fn[:, b] > 0))) for b in range(fn.shape[1])},
            "imu_mean": imu.mean(axis=0), "imu_std": imu.std(axis=0),
            "fn_mean": dict(zip(bodies, fn.mean(axis=0)))}

