#!/usr/bin/env python3
"""NMPC step-time benchmark: median and 95th-percentile time of one MPC step
per solver, in closed loop against the full simulator, and what dominates it.

For each configuration (solver, horizon N, sample time dt) the controller runs the
scenario (default: the `default` task, 10 s: 2 m straight, then a 15 m-radius left
curve at 1 m/s while raising 500 kg from 0.3 to -0.5 rad; `straight` drives straight
ahead) against the plant (default: the full simulator with continuous rim wheels and
the task's tyre damping) and every step's solver call is timed:

* cpu  — CPU time of the calling thread (time.thread_time): what the step costs on
         this machine, not counting the time other processes hold the CPU (the
         machine is shared: 2 cores);
* wall — wall-clock time (time.perf_counter), printed beside.

The breakdown splits the solver's own CPU time (CasADi's t_proc_* statistics) into
constraint Jacobian + gradient (nlp_jac_fg / nlp_jac_g: the compiled RK4 step and
wheel-load Jacobians), Hessian (Gauss–Newton; for the condensed SQP its Riccati recursion and
any condensing), QP (HPIPM; the condensed SQP's rollout or DAQP) or the interior-point
linear algebra (the rest of the solver's time), and residual/constraint evaluations.
Building the controller (and compiling the shooting step into the cache on first use)
is not timed.

Usage: python bench/bench_mpc.py [--quick] [--solvers sqp fatrop ipopt] [--horizons 25 15 40]
           [--scenario default] [--plant rim|points|model] [--duration S] [--cflags=-O3]
           [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from ssmm.mpc.compiled import cflags  # noqa: E402
from ssmm.mpc.controller import ControlModel  # noqa: E402
from ssmm.mpc.run import run  # noqa: E402
from ssmm.mpc.task import load_task  # noqa: E402


def parts(breakdown: dict) -> dict:
    b = dict(breakdown)
    jac = b.pop("nlp_jac_fg", 0.0) + b.pop("nlp_jac_g", 0.0) + b.pop("nlp_grad_f", 0.0)
    hess = b.pop("nlp_hess_l", 0.0) + b.pop("condense", 0.0)
    qp = b.pop("QP", 0.0)
    evals = sum(b.pop(k, 0.0) for k in ("nlp_f", "nlp_g", "nlp_fg", "linesearch"))
    total = b.pop("total", None)
    return {"jacobian": jac, "hessian": hess, "qp": qp, "evals": evals, "total": total}


def run_config(task, cm, solver, N, dt, plant, duration):
    t0 = time.perf_counter()
    res = run(task, solver=solver, plant_kind=plant, horizon=N, dt=dt, duration=duration, cm=cm)
    wall_run = time.perf_counter() - t0
    steps = [s for s in res.steps if s["solve_ms"] > 0]
    cpu = np.array([s["solve_cpu_ms"] for s in steps])
    wall = np.array([s["solve_ms"] for s in steps])
    br = [parts(s["breakdown"]) for s in steps]
    med = {k: float(np.median([b[k] for b in br])) for k in ("jacobian", "hessian", "qp", "evals")}
    other = float(np.median(cpu)) - sum(med.values())
    # rti (ssmm/mpc/rti.py): its phases, over the steps that fed back a prepared linearisation
    fed = [s["breakdown"] for s in steps if "feedback" in s["breakdown"]]
    rti = {f"{k}_cpu_ms_median": float(np.median([b.get(k, 0.0) for b in fed])) for k in ("feedback", "prepare", "check")
           } if fed else {}
    if fed:
        rti["latency_ms_median"] = float(np.median([s["latency_ms"] for s in steps if "feedback" in s["breakdown"]]))
    s = res.summary
    return {
        "solver": solver, "horizon": N, "dt_s": dt, "steps": len(steps),
        "cpu_ms_median": float(np.median(cpu)), "cpu_ms_p95": float(np.percentile(cpu, 95)),
        "wall_ms_median": float(np.median(wall)), "wall_ms_p95": float(np.percentile(wall, 95)),
        "iterations_median": float(np.median([s["iterations"] for s in steps])),
        "breakdown_cpu_ms_median": dict(med, solver_other=max(other, 0.0)),
        "status": s["steps"], "tracking_rms_m": s["tracking_rms_m"], "tracking_max_m": s["tracking_max_m"],
        "min_wheel_load_N": s["min_wheel_load_N"], "violations": s["violations"],
        "plant": res.plant_description, "run_wall_s": wall_run, **rti,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--solvers", nargs="+", default=["sqp", "fatrop", "ipopt"])
    ap.add_argument("--horizons", nargs="+", type=int, default=[25, 15, 40],
                    help="horizons for the first solver (the others use the first horizon)")
    ap.add_argument("--dt", type=float, default=0.04)
    ap.add_argument("--scenario", default="default")
    ap.add_argument("--plant", default="rim")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--cflags", default=None, help="C flags of the compiled shooting step (default: -O3 emitted, "
                                                   "-O1 AD)")
    ap.add_argument("--jacobians", nargs="+", default=["emitted", "ad"], choices=["emitted", "ad"],
                    help="shooting Jacobians: the emitted derivatives (ssmm/mpc/shooting.py, -O3) and/or "
                         "CasADi's AD (compiled.py, -O1); both: side by side, ratio printed")
    ap.add_argument("--quick", action="store_true", help="sqp only, N = 25, 3 s")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    if a.cflags:
        os.environ["SSMM_MPC_CFLAGS"] = a.cflags
    if a.quick:
        a.solvers, a.horizons, a.duration = ["sqp"], [25], 3.0
    task = load_task(a.scenario)
    cm = ControlModel(task.model_file())          # the task's machine (default: the built-in)
    configs = [(a.solvers[0], N) for N in a.horizons] + [(s, a.horizons[0]) for s in a.solvers[1:]]
    results = []
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"NMPC step time: scenario {a.scenario}, plant {a.plant}, {a.duration:g} s closed loop per "
          f"configuration, compiled step {' '.join(cflags())}; load average {load:.1f} on {os.cpu_count()} CPUs")
    hdr = (f"{'solver':8s} {'N':>3s} {'dt':>5s} {'horizon':>7s} | {'cpu med':>7s} {'p95':>6s} | {'wall med':>8s} "
           f"{'p95':>6s} | {'iter':>4s} | cpu median: {'jac':>5s} {'hess':>5s} {'QP':>5s} {'eval':>5s} "
           f"{'other':>5s} | {'rms m':>6s} {'viol':>4s}")
    print(hdr)
    print("-" * len(hdr))
    for solver, N in configs:
        for jac in a.jacobians:
            os.environ["SSMM_MPC_JACOBIANS"] = jac
            try:
                r = run_config(task, cm, solver, N, a.dt, a.plant, a.duration)
                r["jacobians"], r["cflags"] = jac, list(cflags())
            except Exception as exc:           # a solver that fails to build or run is reported, not fatal
                print(f"{solver:8s} {N:3d}: failed: {exc.__class__.__name__}: {str(exc).splitlines()[0][:120]}")
                results.append({"solver": solver, "horizon": N, "jacobians": jac, "error": str(exc)})
                continue
            b = r["breakdown_cpu_ms_median"]
            print(f"{solver:8s} {N:3d} {a.dt:5.3f} {N * a.dt:6.2f}s | {r['cpu_ms_median']:7.1f} {r['cpu_ms_p95']:6.1f} | "
                  f"{r['wall_ms_median']:8.1f} {r['wall_ms_p95']:6.1f} | {r['iterations_median']:4.0f} | "
                  f"{'':12s}{b['jacobian']:5.1f} {b['hessian']:5.1f} {b['qp']:5.1f} {b['evals']:5.1f} "
                  f"{b['solver_other']:5.1f} | {r['tracking_rms_m']:6.3f} {r['violations']:4d}  "
                  f"[{jac} {' '.join(r['cflags'])}]", flush=True)
            if "feedback_cpu_ms_median" in r:
                print(f"{'':8s} rti phases, CPU median: feedback {r['feedback_cpu_ms_median']:.3f} ms (latency "
                      f"{r['latency_ms_median']:.3f} ms wall), preparation {r['prepare_cpu_ms_median']:.2f} ms, "
                      f"constraint check {r['check_cpu_ms_median']:.2f} ms", flush=True)
            results.append(r)
    ok = [r for r in results if "error" not in r]
    by = {(r["solver"], r["horizon"], r["jacobians"]): r for r in ok}
    for (solver, N, jac), r in by.items():
        ad = by.get((solver, N, "ad"))
        if jac == "emitted" and ad:
            print(f"{solver:8s} N = {N}: emitted-derivative step / AD step = "
                  f"{r['cpu_ms_median'] / ad['cpu_ms_median']:.2f} (median CPU {r['cpu_ms_median']:.1f} vs "
                  f"{ad['cpu_ms_median']:.1f} ms; Jacobian part {r['breakdown_cpu_ms_median']['jacobian']:.1f} vs "
                  f"{ad['breakdown_cpu_ms_median']['jacobian']:.1f} ms); tracking rms {r['tracking_rms_m']:.3f} vs "
                  f"{ad['tracking_rms_m']:.3f} m; target <= 0.45")
    at_n = [r for r in ok if r["horizon"] == a.horizons[0]]
    for r in at_n:
        b = r["breakdown_cpu_ms_median"]
        dom = max(b, key=b.get)
        print(f"{r['solver']:8s} [{r['jacobians']}] N = {r['horizon']}, dt = {r['dt_s']} s: median {r['cpu_ms_median']:.1f} ms CPU "
              f"({r['wall_ms_median']:.1f} ms wall), p95 {r['cpu_ms_p95']:.1f} ms; target <= 20 ms "
              f"{'met' if r['cpu_ms_median'] <= 20 else 'NOT met'}; dominated by {dom} "
              f"({b[dom]:.1f} ms)")
    if a.json:
        out = {"scenario": a.scenario, "plant": a.plant, "duration_s": a.duration, "cflags": list(cflags()),
               "load_average": load, "cpus": os.cpu_count(), "python": platform.python_version(),
               "results": results}
        Path(a.json).write_text(json.dumps(out, indent=2, default=float) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
