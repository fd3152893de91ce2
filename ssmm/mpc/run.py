"""The closed loop: NMPC against a plant, the log, the plots, the JSON summary.

``run(task)`` returns a ``Result``: plant log rows (simulator schema), one row
per MPC step (time, reference, status, solve time, ...), events (infeasibility,
fallbacks, a plant divergence) and the summary:

    tracking_rms_m, tracking_max_m   |F1 origin (x, y) - reference point at the same time|
    min_wheel_load_N                 the smallest wheel normal force in the plant log
    violations                       plant log samples outside a limit (load margin, joint positions
                                     (arm_angle), joint rates (arm_rate), torques), counted per
                                     sample, limit and joint
    end_effector_rms_m, ..._final_m  |frame position - its reference| (tasks with an end effector)
    solve_ms_median, solve_ms_p95    wall time of the solver call per MPC step
    latency_ms_median                rti: the feedback phase's wall time, the torque's delay on the
                                     plant (null for the other solvers: no delay)
    solver, horizon, dt_s

The load margin is judged on the plant's wheel force averaged over one MPC
sample (the plant's stiff contact rings near 55 Hz, which no controller acting
every 40 ms can or should follow); the instantaneous minimum, the minimum of a
0.2 s moving mean and the share of logged samples with a wheel unloaded
(``no_load_share``: contact chatter) are reported too.
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..sim import log as simlog
from ..sim.log import RowLayout
from .. import interrupt
from ..transaction import write_atomic
from .controller import MPC, ControlModel, Infeasible, quasi_static_check
from .plant import make_plant, row_layout
from .plots import plot_result
from .task import Task, TaskError, load_task, task_for_model

STATUS_CODE = {"ok": 0, "reused_plan": 1, "safe_fallback": 2}


def step_columns(cm) -> list:
    """The columns of <name>_mpc.csv for the control model's machine: the reference and the
    measurement of the base and of each manipulator joint, ..., the torque of every joint."""
    return (["t", "status", "solve_ms", "cpu_ms", "iterations", "cost", "ref_x", "ref_y"]
            + [f"ref_{j}" for j in cm.joints] + ["x", "y"] + list(cm.joints)
            + ["err_m", "pred_min_load", "plant_min_load", "dist_mz", "dist_fx", "dist_fy"]
            + [f"tau_{j}" for j in cm.model.joint_names])


@dataclass
class Result:
    task: Task
    plant_description: str
    rows: np.ndarray                 # plant log rows [t, q, v, tau, imu, fn per body]
    layout: RowLayout                # their columns, from the model
    steps: list                      # per MPC step: dicts (STEP_COLUMNS + solver_status, message)
    events: list                     # strings
    summary: dict
    note: str = ""
    sim: object = None
    extra: dict = field(default_factory=dict)
    step_columns: list = field(default_factory=list)   # of <name>_mpc.csv


def _violations(task: Task, rows: np.ndarray, avg_fn: np.ndarray, cols: RowLayout, mpc) -> dict:
    """Plant log samples outside a limit, per limit (summed over the wheels and joints)."""
    L, lay, cm = task.limits, mpc.lay, mpc.cm
    names = list(cm.joints)
    q = rows[:, [cols.joint_q(j) for j in names]]
    dq = rows[:, [cols.joint_v(j) for j in names]]
    tau_joints = rows[:, [cols.joint_tau(j) for j in names]]
    tau_wheels = rows[:, [cols.joint_tau(w) for w in cm.wheel_names]]
    tol = 1e-6
    lo, hi, rate = lay.joint_array("lower"), lay.joint_array("upper"), lay.joint_array("rate")
    v = {"load_margin": int(np.sum(avg_fn.min(axis=1) < L.load_margin - tol)) if len(avg_fn) else 0,
         "arm_angle": int(np.sum((q < lo - 1e-3) | (q > hi + 1e-3))),
         "arm_rate": int(np.sum(np.abs(dq) > rate * 1.05 + 1e-3)),
         "wheel_torque": int(np.sum(np.abs(tau_wheels) > mpc.tau_max[cm.wheel_u] * (1 + tol))),
         "arm_torque": int(np.sum(np.abs(tau_joints) > mpc.tau_max[cm.joint_u] * (1 + tol)))}
    return v


def run(task: Task, solver: str | None = None, plant_kind: str | None = None, horizon: int | None = None,
        dt: float | None = None, duration: float | None = None, progress=None, log_rate: float = 100.0,
        cm: ControlModel | None = None, controller=MPC) -> Result:
    """The closed loop of ``task``; ``controller`` builds the MPC (MPC's signature: a benchmark's
    subclass)."""
    cm = cm or ControlModel(task.model_file())
    duration = task.duration if duration is None else duration
    mpc_dt = dt or task.mpc.dt
    if duration < mpc_dt:
        raise TaskError(f"task.duration: {duration:g} s is shorter than one MPC sample ({mpc_dt:g} s)")
    plant, note = make_plant(task, cm, plant_kind, progress=progress)
    ratio = mpc_dt / plant.dt
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise TaskError(f"mpc.dt: {mpc_dt:g} s is not a whole number of plant steps ({plant.dt:g} s)")
    events = []
    if note:
        events.append(note)
    mpc = controller(task, cm, solver=solver, horizon=horizon, dt=dt, ground=task.model_ground())
    # can the task be met at all?  (reference within the limits, manipulator holdable at rest)
    problems = task.reference_problems(mpc.lay.joints) + quasi_static_check(cm, task, lay=mpc.lay)
    infeasible = ""
    if problems:
        infeasible = "infeasible task: " + "; ".join(problems)
        events.append(f"t = 0.000 s: {infeasible} -> safe action (brake, hold the joints) for the whole run")
    x = plant.reset()
    cols, ix = row_layout(cm), cm.ix
    lead = mpc.lay.joints[mpc.lay.lead]
    nsteps = int(math.floor(duration / mpc.dt + 1e-9))
    rows, steps = [], []
    log_every = 1.0 / log_rate
    last_status, diverged, saturated = "ok", None, False
    tau_before = None
    for k in range(nsteps):
        interrupt.check()             # a Ctrl-C that the solver swallowed (CasADi checks for it)
        t = k * mpc.dt
        c0, w0 = time.process_time(), time.perf_counter()
        tau, info = mpc.step(t, x, task.payload, force_safe=infeasible)
        cpu_ms = (time.process_time() - c0) * 1e3
        if info.status != last_status or (info.status != "ok" and info.message and k == 0):
            if info.status == "ok":
                events.append(f"t = {t:.3f} s: solver recovered ({info.solver_status})")
            elif not infeasible:
                events.append(f"t = {t:.3f} s: {info.status}: {info.message}")
        last_status = info.status
        held = _saturated(mpc, tau) if info.status == "safe_fallback" and not saturated else None
        if held is not None:
            saturated = True
            j, k = mpc.lay.joints[held], cm.joint_u[held]
            events.append(f"t = {t:.3f} s: safe action: the {j.name} torque is at its limit "
                          f"({mpc.tau_max[k]:g} {'N m' if j.unit == 'rad' else 'N'}) — the {j.name} cannot be held")
        ref = mpc.reference([t])[0]
        pred_min = float("nan")
        if info.status == "ok":
            Xp, _ = mpc.plan()
            pred_min = float(np.min([cm.wheel_loads(xk, mpc.ground) for xk in Xp[1:]]))
        # the real-time iteration's torque reaches the plant after its feedback phase (latency_ms)
        r, err = plant.advance(tau, mpc.dt, log_every, delay=info.latency_ms / 1e3, before=tau_before)
        tau_before = tau
        rows.append(r)
        fn_avg = np.asarray(getattr(plant, "avg_fn", r[:, cols.wheel_fn].mean(axis=0)), dtype=float)
        steps.append({"t": t, "status": STATUS_CODE[info.status], "status_name": info.status,
                      "solver_status": info.solver_status, "message": info.message,
                      "solve_ms": info.solve_ms, "cpu_ms": cpu_ms, "latency_ms": info.latency_ms, "solve_cpu_ms": info.cpu_ms,
                      "breakdown": info.breakdown or {}, "iterations": info.iterations,
                      "cost": info.cost, "ref_x": ref[0], "ref_y": ref[1],
                      **{f"ref_{j}": ref[5 + i] for i, j in enumerate(cm.joints)},
                      "x": x[ix["x"]], "y": x[ix["y"]], **{j: x[k] for j, k in zip(cm.joints, cm.iq)},
                      "err_m": math.hypot(x[ix["x"]] - ref[0], x[ix["y"]] - ref[1]),
                      "pred_min_load": pred_min, "plant_min_load": float(fn_avg.min()), "fn_avg": fn_avg,
                      "dist_mz": float(mpc.estimator.d[0]), "dist_fx": float(mpc.estimator.d[1]),
                      "dist_fy": float(mpc.estimator.d[2]),
                      "tau": tau.copy()})
        if err is not None:
            diverged = err
            events.append(f"t = {plant.t:.3f} s: plant: {err}")
            break
        x = plant.measure()
        if progress and k % 25 == 0:
            progress(f"t = {t:5.2f} s  status {info.status:13s} solve {info.solve_ms:6.1f} ms  "
                     f"err {steps[-1]['err_m']:.3f} m  {lead.name} {x[ix[lead.name]]:+.3f} {lead.unit}  "
                     f"min load {fn_avg.min():7.0f} N")
    rows = np.vstack(rows) if rows else np.zeros((0, cols.width))
    summary = summarize(task, mpc, rows, cols, steps, events, infeasible, diverged, plant)
    return Result(task, plant.description, rows, cols, steps, events, summary, note,
                  getattr(plant, "sim", None), {"mpc": mpc}, step_columns(cm))


def _saturated(mpc, tau):
    """The index of the first joint whose safe-action torque is at its limit (None: none)."""
    k = mpc.cm.joint_u
    at = np.flatnonzero(np.abs(tau[k]) >= mpc.tau_max[k] * (1 - 1e-9))
    return int(at[0]) if len(at) else None


def _min_moving_mean(a: np.ndarray, n: int) -> float:
    """Smallest entry of the n-sample moving mean of each column."""
    if len(a) < n:
        return float(a.mean(axis=0).min()) if len(a) else float("nan")
    c = np.cumsum(np.vstack([np.zeros((1, a.shape[1])), a]), axis=0)
    return float(((c[n:] - c[:-n]) / n).min())


def summarize(task, mpc, rows, cols: RowLayout, steps, events, infeasible, diverged, plant) -> dict:
    lead = mpc.lay.joints[mpc.lay.lead]             # the [arm] joint
    arm = lead.name
    t = rows[:, 0]
    ref = mpc.reference(t)
    err = np.hypot(rows[:, cols.base("x")] - ref[:, 0], rows[:, cols.base("y")] - ref[:, 1])
    fn = rows[:, cols.wheel_fn]
    avg_fn = np.array([s["fn_avg"] for s in steps]) if steps else np.zeros((0, len(cols.wheel_bodies)))
    solve = np.array([s["solve_ms"] for s in steps if s["status_name"] != "safe_fallback" or s["solve_ms"] > 0])
    cpu = np.array([s["cpu_ms"] for s in steps])
    solve_cpu = np.array([s["solve_cpu_ms"] for s in steps if s["solve_cpu_ms"] > 0])
    latency = np.array([s["latency_ms"] for s in steps if s["latency_ms"] > 0])
    viol = _violations(task, rows, avg_fn, cols, mpc)
    n_status = {k: sum(1 for s in steps if s["status_name"] == k) for k in STATUS_CODE}
    return {
        "tracking_rms_m": float(np.sqrt(np.mean(err ** 2))) if len(err) else float("nan"),
        "tracking_max_m": float(err.max()) if len(err) else float("nan"),
        "min_wheel_load_N": float(avg_fn.min()) if len(avg_fn) else float("nan"),
        "min_wheel_load_instantaneous_N": float(fn.min()) if len(fn) else float("nan"),
        "min_wheel_load_200ms_N": _min_moving_mean(avg_fn, max(int(round(0.2 / mpc.dt)), 1)),
        "no_load_share": float(np.mean(fn <= 0)) if len(fn) else float("nan"),
        "violations": int(sum(viol.values())),
        "violations_by_limit": viol,
        "solve_ms_median": float(np.median(solve)) if len(solve) else float("nan"),
        "solve_ms_p95": float(np.percentile(solve, 95)) if len(solve) else float("nan"),
        "step_cpu_ms_median": float(np.median(cpu)) if len(cpu) else float("nan"),
        "solve_cpu_ms_median": float(np.median(solve_cpu)) if len(solve_cpu) else float("nan"),
        "solve_cpu_ms_p95": float(np.percentile(solve_cpu, 95)) if len(solve_cpu) else float("nan"),
        "latency_ms_median": float(np.median(latency)) if len(latency) else float("nan"),
        "solver": mpc.solver_name,
        "horizon": mpc.N,
        "dt_s": mpc.dt,
        "plant": plant.description,
        "scenario": task.name,
        "duration_s": float(t[-1]) if len(t) else 0.0,
        "steps": n_status,
        "infeasible": infeasible,
        "diverged": str(diverged) if diverged else "",
        "events": events,
        "final_arm_rad": float(rows[-1, cols.joint_q(arm)]) if len(rows) else float("nan"),
        "arm_target_rad": lead.target,
        "max_pitch_rate_rad_s": float(np.abs(rows[:, cols.base("wy")]).max()) if len(rows) else float("nan"),
        "terrain": task.mpc.terrain,
        "ground": [float(g) for g in task.ground()],
        "disturbance_gain": mpc.estimator.gain,
        "disturbance_final": dict(zip(("mz_Nm", "fx_N", "fy_N"), (float(v) for v in mpc.estimator.d))),
        **_end_effector_summary(mpc, rows, cols, ref),
    }


def _end_effector_summary(mpc, rows, cols: RowLayout, ref) -> dict:
    """The end-effector frame's tracking in the plant log (tasks that name one): rms, max and
    final |p - p_ref| (F1) from the plant's joint positions."""
    ee, nj = mpc.lay.end_effector, mpc.cm.nj
    if ee is None or not len(rows):
        return {}
    q = rows[:, [cols.joint_q(j) for j in mpc.cm.joints]]
    p = np.asarray(ee.position.map(len(q))(q.T)).T
    err = np.linalg.norm(p - ref[:, 5 + nj:8 + nj], axis=1)
    return {"end_effector": ee.frame, "end_effector_rms_m": float(np.sqrt(np.mean(err ** 2))),
            "end_effector_max_m": float(err.max()), "end_effector_final_m": float(err[-1])}


def write_outputs(res: Result, out_dir: Path, plots: bool = True) -> dict:
    """<name>_log.csv (plant log, simulator schema), <name>_mpc.csv (per step),
    <name>_summary.json, plots.  Returns name -> path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = res.task.name
    files = {}
    files["log"] = simlog.write_log(out_dir / f"{name}_log.csv", res.layout.columns(),
                                    res.layout.table(res.rows))
    cols = res.step_columns
    ntau = len(res.layout.joint_names)
    lines = [",".join(cols + ["solver_status", "message"])]
    for s in res.steps:
        vals = [repr(round(s["t"], 9)), str(s["status"])]
        vals += [repr(float(s[c])) for c in cols[2:-ntau]]
        vals += [repr(float(x)) for x in s["tau"]]
        vals += ['"' + s["solver_status"].replace('"', "'") + '"', '"' + s["message"].replace('"', "'") + '"']
        lines.append(",".join(vals))
    p = out_dir / f"{name}_mpc.csv"
    write_atomic(p, "\n".join(lines) + "\n")
    files["mpc"] = p
    p = out_dir / f"{name}_summary.json"
    write_atomic(p, json.dumps(_clean(res.summary), indent=2, sort_keys=True, allow_nan=False) + "\n")
    files["summary"] = p
    if plots:
        files.update(plot_result(res, out_dir))
    return files


def _clean(x):
    """NaN / inf -> None (valid JSON)."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x


def json_line(summary: dict) -> str:
    keys = ["tracking_rms_m", "tracking_max_m", "min_wheel_load_N", "violations", "solve_ms_median",
            "solve_ms_p95", "solver", "horizon", "dt_s"]
    return json.dumps(_clean({k: summary[k] for k in keys}), allow_nan=False)


def demo(out_dir: Path | str = "out/demo/mpc", model_path=None) -> dict:
    """The main job's NMPC (``ssmm demo``): the machine's NMPC task (task_for_model: the default task for the
    built-in machine) against the full simulator."""
    task = load_task(task_for_model(model_path))
    res = run(task, cm=ControlModel(model_path, progress=stderr_progress),
              progress=stderr_progress)
    files = write_outputs(res, out_dir)
    s = res.summary
    print(f"NMPC, {task.name} task ({res.task.mpc.solver}, N = {s['horizon']}, dt = {s['dt_s']} s) against the "
          f"{res.plant_description}: tracking {100 * s['tracking_rms_m']:.1f} cm rms / "
          f"{100 * s['tracking_max_m']:.1f} cm max, lowest wheel load {s['min_wheel_load_N']:.0f} N, "
          f"{s['violations']} violations, solve {s['solve_ms_median']:.1f} ms median:")
    for p in files.values():
        print(f"  {p}")
    return files


def stderr_progress(msg):
    print(msg, file=sys.stderr, flush=True)


__all__ = ["run", "write_outputs", "Result", "Infeasible"]
