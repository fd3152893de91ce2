#!/usr/bin/env python3
"""The slip step (ssmm/sim/integrator.c slip_step) against the step it replaced, a 10x finer
step and the resolved relaxation, on both model files.

For each model file (models/cat262c.toml, D = 1e7; models/cat262c_paper.toml, D = 1e3) and
scenario (`straight`: mean forward speed after t = 2 s; `turn_in_place`: mean yaw rate after
t = 2 s; the scenarios' own durations) it runs, at the scenarios' step dt = 2.5e-4 s:

* held     — method ``euler_held_slip``: the exponential step with the slip direction held
             over the step (the simulator's step before slip_step);
* step     — method ``euler`` (slip_step);
* step/10  — method ``euler`` at dt / 10;
* resolved — method ``euler_resolved_slip``: the relaxation of every sliding point solved by
             RK4 in sub-steps of D/K (the "exact relaxation" over each step).

The paper model hops (its wheels are unloaded most of the time) and is chaotic: a 1e-7 rad
change of the initial yaw moves `straight`'s mean speed by ~1 % and `turn_in_place`'s yaw
rate by ~10 %.  Each figure is therefore the mean over --runs runs whose initial yaw is
k * 1e-7 rad (k = 0 .. runs - 1), printed with its standard error; the ratios' uncertainty
follows from those.  For the built-in model it also prints the rest loads (`rest`, after
t = 1 s), the mean |wheel torque| of straight and turn and the arm torque of
`arm_raise_loaded` (max |tau| and at the end) with both steps (held and slip_step).

First, the analytic sliding case (tests/test_sim_slip.py): a point sliding at 1 m/s along a
circle of 0.25 m at 0.1 mm sink, the friction's steady lag behind the motion, exact and with
each step, both dampings.

Usage: python bench/bench_slip.py [--models default paper] [--runs N] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from derive.model import BUILTIN_MODELS, DEFAULT_MODEL  # noqa: E402
from ssmm.sim import scenario  # noqa: E402
from ssmm.sim.integrate import CSim  # noqa: E402
from ssmm.sim.simulate import run_scenario  # noqa: E402
from tests.test_sim_slip import K, MU, steady_lag, turning_lag  # noqa: E402

MODELS = {"default": DEFAULT_MODEL, "paper": BUILTIN_MODELS / "cat262c_paper.toml"}
DT = 2.5e-4
VARIANTS = (("held", "euler_held_slip", 1), ("step", "euler", 1), ("step/10", "euler", 10),
            ("resolved", "euler_resolved_slip", 1))
YAW_STEP = 1e-7


def run(model_path, name, method, dt, yaw=0.0):
    scn = scenario.load(name)
    scn.method = method
    scn.initial["yaw"] = scn.initial.get("yaw", 0.0) + yaw
    c0 = time.process_time()
    traj, sim = run_scenario(scn, model_path=model_path, dt=dt,
                             progress_msg=lambda m: print(m, file=sys.stderr))
    if traj.diverged is not None:
        raise RuntimeError(f"{name} ({method}, dt {dt:g}) diverged: {traj.diverged}")
    return traj, sim, time.process_time() - c0


def figure(name, traj) -> float:
    sel = traj.t >= 2.0
    return float(traj.v[sel, 3 if name == "straight" else 2].mean())


def ensemble(model_path, name, method, dt, runs) -> dict:
    vals, cpu = [], 0.0
    for k in range(runs):
        traj, _, c = run(model_path, name, method, dt, k * YAW_STEP)
        vals.append(figure(name, traj))
        cpu += c
    v = np.array(vals)
    se = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else 0.0
    return {"mean": float(v.mean()), "se": se, "values": v.tolist(), "cpu": cpu}


def ratio(a, b):
    r = a["mean"] / b["mean"]
    return r, abs(r) * float(np.hypot(a["se"] / a["mean"], b["se"] / b["mean"]))


def builtin_figures(model_path) -> dict:
    """Rest loads, wheel torques and arm torques with the held step and slip_step."""
    out = {}
    for label, method in (("held", "euler_held_slip"), ("step", "euler")):
        d = {}
        traj, sim, _ = run(model_path, "rest", method, DT)
        d["rest_loads"] = traj.fn_wheels[traj.t >= 1.0].mean(axis=0).tolist()
        for name in ("straight", "turn_in_place"):
            traj, sim, _ = run(model_path, name, method, DT)
            w = [list(traj.joint_names).index(n) for n in sim.wheel_names]
            d[f"{name}_wheel_torque"] = np.abs(traj.tau[traj.t >= 2.0][:, w]).mean(axis=0).tolist()
        traj, sim, _ = run(model_path, "arm_raise_loaded", method, DT)
        tau = traj.tau[:, list(traj.joint_names).index("arm")]
        d["arm_torque"] = [float(np.abs(tau).max()), float(tau[-1])]
        out[label] = d
    return out


def analytic() -> dict:
    """The analytic sliding case of tests/test_sim_slip.py: 1 m/s along a circle of 0.25 m
    at 0.1 mm sink, steady lag of the friction behind the motion [deg]."""
    c = CSim()
    out = {}
    print("\n== a point sliding at 1 m/s along a circle of 0.25 m (0.1 mm sink): lag of the friction "
          "behind the motion [deg]")
    for D in (1e3, 1e7):
        row = {"exact": float(np.degrees(steady_lag(1.0, 0.25, MU * 1e-4, K / D)))}
        for lab, mode, h, T in (("held", "held", DT, 0.2), ("held dt/10", "held", DT / 10, 0.05),
                                ("step", "step", DT, 0.2), ("step dt/10", "step", DT / 10, 0.05),
                                ("resolved", "resolved", DT, 0.2)):
            row[lab] = float(np.degrees(turning_lag(c, mode, D, 1.0, 0.25, 1e-4, h, T)))
        out[f"{D:g}"] = row
        print(f"  D = {D:g}: " + ", ".join(f"{k} {v:.4f}" for k, v in row.items()))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", nargs="+", default=["default", "paper"], choices=sorted(MODELS))
    ap.add_argument("--runs", type=int, default=8, help="runs per figure (initial yaw k * 1e-7 rad)")
    ap.add_argument("--json", help="write the results as JSON")
    args = ap.parse_args(argv)
    if args.runs < 1:
        print("--runs: must be at least 1", file=sys.stderr)
        return 2
    res = {"analytic": analytic()}
    for mk in args.models:
        path = MODELS[mk]
        res[mk] = r = {}
        print(f"\n== {mk} model ({path.name}), dt = {DT:g} s, {args.runs} runs per figure "
              f"(mean ± standard error; CPU s for all runs)", flush=True)
        for name in ("straight", "turn_in_place"):
            r[name] = {lab: ensemble(path, name, method, DT / div, args.runs) for lab, method, div in VARIANTS}
            unit = "mean speed after 2 s [m/s]" if name == "straight" else "yaw rate after 2 s [rad/s]"
            print(f"  {name}: {unit}")
            for lab, *_ in VARIANTS:
                e = r[name][lab]
                print(f"    {lab:9s} {e['mean']:8.4f} ± {e['se']:.4f}   (CPU {e['cpu']:6.1f} s)")
            for a, b in (("step", "step/10"), ("step", "resolved"), ("held", "resolved"), ("step/10", "resolved")):
                q, dq = ratio(r[name][a], r[name][b])
                r[name][f"{a} : {b}"] = [q, dq]
                print(f"    {a + ' / ' + b:22s} {q:7.4f} ± {dq:.4f}")
            sys.stdout.flush()
        if mk == "default":
            r["figures"] = f = builtin_figures(path)
            print("  built-in figures (held step -> slip_step):")
            for key in f["held"]:
                a, b = np.array(f["held"][key]), np.array(f["step"][key])
                rel = float(np.max(np.abs(b - a) / np.maximum(np.abs(a), 1e-12)))
                print(f"    {key:26s} {' / '.join(f'{x:.2f}' for x in a)} -> {' / '.join(f'{x:.2f}' for x in b)}"
                      f"   (largest relative change {rel:.2e})")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
