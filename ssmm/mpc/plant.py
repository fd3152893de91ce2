"""Plants the NMPC runs against.

* ``SimPlant`` — the full simulator (ssmm.sim): the generated full model with its
  stiff compliant contact as the model file gives it (``kind="file"``, default; the
  built-in machine: round tyres with tyre damping), or with that file's wheel contact
  replaced by the continuous rim (``kind="rim"``) or by its polygon of rim points
  (``kind="points"``, the paper's 32-gon), payload as a model variant
  regenerated into the cache, fixed-step C integration with the torque held over
  each MPC sample.
* ``ModelPlant`` — the control model itself, integrated finely (RK4, 2.5 ms);
  only for checks and when the simulator is not available — it is not a test of
  model mismatch.

Both log rows in the simulator's schema (ssmm/sim/log.py): [t, q, v, tau, imu (3),
fn per body] of the full model (the CAT 262C: q 12, v 11, tau 5, 6 bodies), wheel
angles included, and give the controller its measurement ``xc`` (the control state).

The measurement map (SimPlant): the plant's contact is ~300 times stiffer than
the control model's, so its base sits δ_nom ≈ 3 cm higher and nearly level.
Handing the raw pose to the control model would start each prediction with
unloaded springs.  ``measure`` therefore puts height and tilt on the control
model's static equilibrium (at the plant's x, y, heading and joint positions, on the
ground the controller assumes; on level ground with one manipulator joint a table
over its position) plus
the plant's own deviation from its rest pose on its ground (orientation relative
to the ground normal and the heading, height along the normal), keeping the
plant's position, heading and joint positions.  A controller that assumes level ground
on a slope therefore sees a level machine pulled by a force: what the
disturbance estimator picks up.  Velocities are
the means over the last MPC sample (samples every 2.5 ms): the plant's contact
rings near 55 Hz and a 25 Hz sampler would alias it.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from scipy.spatial.transform import Rotation

from derive import control_model as ctl
from derive import spatial as sv
from derive.ground import FLAT, frame, height_and_slope, is_flat, parameter

from ..sim.log import RowLayout
from ..sim.models import load_tree
from ..sim.simulate import Simulator
from ..sim.variants import simulation_variant
from .controller import ControlModel, pitch_roll, yaw
from .layout import bind
from .task import Task, TaskError

AVERAGE_EVERY = 2.5e-3     # s: velocity samples averaged over each MPC sample


def quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def quat_from_euler(yaw_, pitch, roll):
    cy, sy = math.cos(yaw_ / 2), math.sin(yaw_ / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


class EquilibriumTable:
    """Control-model rest pose (z, pitch, roll) against the position of a one-joint
    manipulator, for one payload."""

    def __init__(self, cm: ControlModel, payload: float, lo: float, hi: float, n: int = 33, ground=FLAT):
        self.q = np.linspace(lo, hi, n)
        rows = []
        for qa in self.q:
            xe, _, _ = cm.equilibrium(float(qa), payload, ground)
            p, r = pitch_roll(xe[cm.quat])
            rows.append((xe[cm.ix["z"]], p, r))
        self.z, self.pitch, self.roll = np.array(rows).T

    def __call__(self, q):
        q = float(np.asarray(q, dtype=float).reshape(-1)[0])
        return (float(np.interp(q, self.q, self.z)), float(np.interp(q, self.q, self.pitch)),
                float(np.interp(q, self.q, self.roll)))


def rest_rotation(ground, x: float, y: float, psi: float) -> np.ndarray:
    """Body -> world rotation of the machine at rest on the ground at (x, y) with heading
    psi: body z along the ground normal there, body x along the heading projected onto
    the tangent plane."""
    _, hx, hy = height_and_slope(ground, x, y)
    n = np.array(frame(hx, hy)[0], dtype=float)
    h = np.array([math.cos(psi), math.sin(psi), 0.0])
    xb = h - (h @ n) * n
    xb /= np.linalg.norm(xb)
    return np.column_stack([xb, np.cross(n, xb), n])


def rot_to_quat(R) -> np.ndarray:
    """[qw, qx, qy, qz] (qw >= 0) of a rotation matrix."""
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


def row_layout(cm) -> RowLayout:
    """The columns of the plants' log rows for the control model's machine: the full
    model's q, v, tau, and the normal forces of the control model's wheels."""
    return RowLayout.of(cm.model, [w.body for w in cm.layout.wheels])


def full_to_control(cm, q, v):
    """xc from the full model's q, v: the derivation's map (drops wheel angles and rates)."""
    return ctl.plant_to_control(cm.layout, len(q), np.concatenate([q, v]))


def start_joints(cm, lay) -> np.ndarray:
    """The start position of every joint of the full model (tau order): wheels at 0, the
    manipulator at its reference's start."""
    q = np.zeros(cm.nu)
    q[cm.joint_u] = lay.joint_array("start")
    return q


def payload_overrides(cm, task: Task) -> dict:
    """The plant model's payload as a parameter override (the model's [payload] mass, when
    it is a parameter; none for a machine without a payload)."""
    if cm.model.payload is None:
        return {}
    name = str(cm.model.payload[1])
    if name not in {str(k) for k in cm.model.parameters}:
        raise TaskError(f"task.payload: the payload mass of {cm.model.name} is {name}, not a parameter")
    return {"parameters": {name: float(task.payload)}}


class ModelPlant:
    """The control model as the plant (RK4 at dt)."""
    kind = "model"

    def __init__(self, task: Task, cm: ControlModel, dt: float = 2.5e-3, ground=FLAT):
        self.task, self.cm, self.dt = task, cm, dt if dt > 0 else 2.5e-3
        self.log_layout = row_layout(cm)
        self.ground = np.asarray(ground, dtype=float)
        self.description = (f"control model integrated by RK4 at {self.dt * 1e3:g} ms "
                            "(NOT the full simulator)")
        self.lay = bind(cm, task)
        self.wheel_angles = np.zeros(cm.nw)
        self.wheel_rates = np.zeros(cm.nw)
        self.fext = np.zeros(6)        # a wrench on the base (F1, [moment; force]): a disturbance to inject

    def reset(self):
        xe, _, _ = self.cm.equilibrium(self.lay.joint_array("start"), self.task.payload, self.ground)
        self.x = xe
        self.t = 0.0
        return self.x.copy()

    def measure(self):
        return self.x.copy()

    def _row(self, tau):
        x = self.x
        fn = self.cm.wheel_loads(x, self.ground)
        q, v = ctl.control_to_plant(self.cm.layout, x, self.wheel_angles, self.wheel_rates)
        xd = np.asarray(self.cm.f(x, tau, self.task.payload, self.fext, self.cm.gravity, self.ground)[0]).ravel()
        R = np.array(sv.quat_to_rot(*x[self.cm.quat]), dtype=float)
        iw, iv = self.cm.ix["wx"], self.cm.ix["vx"]
        imu = xd[iv:iv + 3] + np.cross(x[iw:iw + 3], x[iv:iv + 3]) - R.T @ self.cm.gravity
        fnb = np.zeros(self.log_layout.nb)
        fnb[list(self.log_layout.wheel_bodies)] = fn
        return np.concatenate([[self.t], q, v, tau, imu, fnb])

    def advance(self, tau, T: float, log_every: float, delay: float = 0.0, before=None):
        """Hold tau for T seconds (``before`` for its first ``delay`` seconds, rounded up to plant
        steps: the controller's latency); rows logged every log_every s (the first at the start)."""
        rows = []
        n = max(int(round(T / self.dt)), 1)
        k_log = max(int(round(log_every / self.dt)), 1)
        late = delayed_steps(delay, self.dt, n, before)
        for k in range(n):
            tk = before if k < late else tau
            if k % k_log == 0:
                rows.append(self._row(tk))
            self._wheels(self.dt)
            self.x = self.cm.rk4(self.x, tk, self.task.payload, self.dt, fext=self.fext, ground=self.ground)
            self.t += self.dt
        self.avg_fn = np.array(rows)[:, self.log_layout.wheel_fn].mean(axis=0)
        return np.array(rows), None

    def _wheels(self, dt):
        for i, wh in enumerate(self.cm.layout.wheels):
            iw, iv = self.cm.ix["wx"], self.cm.ix["vx"]
            vh = self.x[iv:iv + 3] + np.cross(self.x[iw:iw + 3], wh.hub)
            self.wheel_rates[i] = vh[0] / wh.radius
        self.wheel_angles += self.wheel_rates * dt

    def loads(self):
        return self.cm.wheel_loads(self.x, self.ground)


class SimPlant:
    """The full simulator (ssmm.sim) with the torque held over each MPC sample."""

    def __init__(self, task: Task, cm: ControlModel, kind: str = "file", dt: float = 0.0, ground=FLAT,
                 progress=None, model_ground=None):
        """ground: the plant's; model_ground: the ground the controller assumes (default:
        the same — the terrain is known; FLAT for a slope the controller is not told of)."""
        self.lay = bind(cm, task)
        overrides = payload_overrides(cm, task)
        if kind in ("rim", "points"):        # else ("file") the model file's own wheel contact
            overrides.setdefault("contact", {})["wheel_contact"] = kind
        if task.plant.contact_damping > 0:
            overrides.setdefault("contact", {})["damping"] = float(task.plant.contact_damping)
        plant_model = task.plant.model_file() or cm.model_path
        nv = load_tree(plant_model)[0].nv
        if nv != cm.model.nv:                 # checked before anything is rendered
            raise TaskError(f"plant.model: {Path(plant_model).name} has {nv - 6} joints, the "
                            f"controller's model {cm.model.nv - 6}")
        gen, name, mpath = simulation_variant(plant_model, overrides, progress=progress)
        self.kind = kind
        self.task, self.cm = task, cm
        self.ground = np.asarray(ground, dtype=float)
        self.sim = Simulator(gen, name, mpath, ground=self.ground, dt=dt if dt > 0 else 2.5e-4,
                             control_period=dt if dt > 0 else 2.5e-4)
        self.dt = self.sim.dt
        wheels = ("continuous rim contact" if self.sim.model.contact.wheel_contact == "rim" else
                  f"{self.sim.model.contact.wheel_points}-point polygon wheels")
        self.contact_damping = float(self.sim.model.contact.damping)
        self.description = (f"full simulator ({f'model {name}, ' if task.plant.model else ''}"
                            f"{wheels}, {self.sim.nc} contact points, contact damping "
                            f"D = {self.contact_damping:g} N s/m^1.5, {self.sim.method} at {self.dt * 1e6:g} us, "
                            f"payload {task.payload:g} kg"
                            + ("" if is_flat(self.ground) else
                               f", ground slope ({parameter(self.ground, 'slope_x'):g}, "
                               f"{parameter(self.ground, 'slope_y'):g})") + ")")
        self.model_ground = self.ground if model_ground is None else np.asarray(model_ground, dtype=float)
        lead = self.lay.joints[0]
        self.table = (EquilibriumTable(cm, task.payload, lead.lower, lead.upper, ground=self.model_ground)
                      if is_flat(self.model_ground) and cm.nj == 1 else None)
        self.rest_height = -cm.contact_height                  # F1 above the ground at rest (no sink)
        self.fext = np.zeros(6 * self.sim.nb)

    def reset(self):
        sim = self.sim
        x = sim.initial_state(joints=start_joints(self.cm, self.lay),
                              orientation=rot_to_quat(rest_rotation(self.ground, 0.0, 0.0, 0.0)))
        self.settle(x, 0.5)
        self.x = x
        self.t = 0.0
        self.v_avg = None
        return self.measure()

    def settle(self, x, T: float):
        """Let the plant come to rest over T seconds: the joints held at their start by PD with
        gravity compensation (per unit of the torque limit: 10/3 per rad or m, 5/6 s), the
        wheels braked (2/3 of the torque limit per rad/s)."""
        cm, tmax = self.cm, self.lay.tau_max
        prog = self.sim.program()
        for k, j in zip(cm.joint_u, self.lay.joints):
            prog.set(k, kp=10 * tmax[k] / 3, kd=5 * tmax[k] / 6, gravity_compensation=1, qref=j.start,
                     limit=tmax[k])
        for k in cm.wheel_u:
            prog.set(k, kd=2 * tmax[k] / 3, vref=0.0, limit=tmax[k])
        self.sim.settle(x, prog, T)

    def full_qv(self):
        return self.x[:self.sim.nq].copy(), self.x[self.sim.nq:self.sim.nq + self.sim.nv].copy()

    def measure(self):
        q, v = self.full_qv()
        if getattr(self, "v_avg", None) is not None:
            v = self.v_avg          # anti-aliasing: the plant rings near 55 Hz, the MPC samples at 25 Hz
        xc = full_to_control(self.cm, q, v)
        ix, quat = self.cm.ix, self.cm.quat
        x, y, psi = xc[ix["x"]], xc[ix["y"]], yaw(xc[quat])
        z_eq, R_eq = self._model_rest(xc[self.cm.iq], x, y, psi)
        # the plant's (tiny) deviation from its own rest pose on its ground, on top of
        # the control model's rest pose on the ground the controller assumes
        R_rest = rest_rotation(self.ground, x, y, psi)
        R_dev = R_rest.T @ np.array(sv.quat_to_rot(*q[3:7]), dtype=float)
        xc[quat] = rot_to_quat(R_eq @ R_dev)
        h, hx, hy = height_and_slope(self.ground, x, y)
        above = (q[2] - h) * float(frame(hx, hy)[0][2])           # F1 from the ground along the normal
        xc[ix["z"]] = z_eq + above - self.rest_height
        return xc

    def _model_rest(self, q, x, y, psi):
        """(z, body -> world rotation) of the control model at rest at (x, y, psi) with the
        joints at q."""
        if self.table is not None:                  # flat, one joint: a function of its position alone
            z, p, r = self.table(q)
            return z, np.array(sv.quat_to_rot(*quat_from_euler(psi, p, r)), dtype=float)
        xe, _, _ = self.cm.equilibrium(q, self.task.payload, self.model_ground, x, y, psi)
        return xe[self.cm.ix["z"]], np.array(sv.quat_to_rot(*xe[self.cm.quat]), dtype=float)

    def advance(self, tau, T: float, log_every: float, delay: float = 0.0, before=None):
        """Hold tau for T seconds (``before`` for its first ``delay`` seconds, rounded up to plant
        steps: the controller's latency); rows [t, q, v, tau, imu, fn per body] every log_every s.
        Also the sample means of the wheel loads and of the velocities (``measure``)."""
        sim = self.sim
        n = max(int(round(T / self.dt)), 1)
        k_log = max(int(round(log_every / self.dt)), 1)
        chunk = max(1, min(k_log, int(round(AVERAGE_EVERY / self.dt))))
        rows, k = [], 0
        tau = np.asarray(tau, dtype=float)
        late = delayed_steps(delay, self.dt, n, before)
        fn_sum, vsum, nv_ = np.zeros(sim.nb), np.zeros(sim.nv), 0
        nq = sim.nq
        while k < n:
            m = min(chunk, n - k, k_log - k % k_log, late - k if k < late else n)
            tk = np.asarray(before, dtype=float) if k < late else tau
            start = self.x[:nq + sim.nv].copy()
            step = sim.advance(self.x, tk, m, self.fext, t0=self.t + k * self.dt)
            if k % k_log == 0:
                rows.append(np.concatenate([[self.t + k * self.dt], start, tk, step.imu, step.fn]))
            fn_sum += step.fn_mean * step.steps
            k += step.steps
            if step.diverged is not None:
                self.avg_fn = fn_sum[list(sim.wheel_bodies)] / max(k, 1)
                return np.array(rows), step.diverged
            vsum += self.x[nq:nq + sim.nv] * m          # velocity at the chunk's end, weighted by its length
            nv_ += m
        self.avg_fn = fn_sum[list(sim.wheel_bodies)] / n
        self.v_avg = vsum / max(nv_, 1)
        self.t += n * self.dt
        return np.array(rows), None

    def loads(self):
        return self.sim.forces(self.x, fext=self.fext)[0][list(self.sim.wheel_bodies)]


def delayed_steps(delay: float, dt: float, n: int, before) -> int:
    """Plant steps (of dt, at most n) that still see the torque before the latest: the
    controller's latency rounded up to whole steps (0 without a previous torque)."""
    if before is None or delay <= 0:
        return 0
    return min(int(math.ceil(delay / dt - 1e-9)), n)


def make_plant(task: Task, cm: ControlModel, kind: str | None = None, progress=None):
    """(plant, note): the requested plant; the control-model plant, with a note
    saying so, when the simulator is not available."""
    kind = kind or task.plant.kind
    if kind == "model":
        return ModelPlant(task, cm, task.plant.dt, ground=task.ground()), ""
    try:
        return SimPlant(task, cm, kind, task.plant.dt, ground=task.ground(), progress=progress,
                        model_ground=task.model_ground()), ""
    except ImportError as exc:
        note = (f"the full simulator is not available ({exc}); closing the loop against the control "
                "model integrated finely instead — this is NOT a test against the full model")
        return ModelPlant(task, cm, task.plant.dt, ground=task.ground()), note
