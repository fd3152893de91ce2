#!/usr/bin/env python3
"""Cross-engine benchmark: ssmm's simulator and MuJoCo on the same scenario files.

Both engines run the same scenario files from the same model file (ssmm: the
generated code in its C loop at the scenario's dt; MuJoCo: derive/mjcf.py's MJCF,
implicitfast at the control period, ssmm/sim/mujoco_engine.py) and the same control
program.  Printed side by side, from the 100 Hz logs:

* rest             — mean wheel loads fl / fr / rl / rr after 1 s [N], and the statics
                     of the model's geometry (weight split between the axles);
* straight         — mean forward speed vx after 2 s [m/s] (command 2 m/s);
* turn_in_place    — mean yaw rate after 2 s [rad/s];
* arm_raise_loaded — arm torque [N m]: largest |tau_arm| and the holding torque at the end;
* every scenario   — share of samples after 2 s (rest: 1 s) with at least one wheel
                     without load, std of acc_z, and the real-time factor (simulated
                     time / wall time of the run, settling excluded).

Usage: python bench/bench_engines.py [--models default paper] [--scenarios ...] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from derive.mjcf import body_frames  # noqa: E402
from derive.model import BUILTIN_MODELS, DEFAULT_MODEL, build_tree, load_model  # noqa: E402
from ssmm.sim import scenario  # noqa: E402
from ssmm.sim.simulate import run_scenario  # noqa: E402

MODELS = {"default": DEFAULT_MODEL, "paper": BUILTIN_MODELS / "cat262c_paper.toml"}
SCENARIOS = ["rest", "straight", "turn_in_place", "arm_raise_loaded"]
ENGINES = ["ssmm", "mujoco"]


def statics(model) -> list[float]:
    """Wheel loads (fl, fr, rl, rr) of the rigid machine at rest on flat ground, arm at 0."""
    tree = build_tree(model)
    frames = body_frames(model, tree)
    mass = sum(I[3, 3] for I in tree.I)
    xc = sum(I[3, 3] * (o + R @ (np.array([I[2, 4], I[0, 5], I[1, 3]]) / I[3, 3]))[0]
             for I, (o, R) in zip(tree.I, frames)) / mass
    xs = [frames[i][0][0] for i, b in enumerate(model.bodies) if b.contact_kind == "rim"]
    xf, xr = max(xs), min(xs)
    W = mass * float(np.linalg.norm(model.gravity))
    front = W * (xc - xr) / (xf - xr) / 2
    return [front if x == xf else W / 2 - front for x in xs]


def measure(name: str, engine: str, model_path: Path) -> dict:
    scn = scenario.load(name)
    traj, sim = run_scenario(scn, model_path=model_path, engine=engine,
                             progress_msg=lambda m: print(m, file=sys.stderr))
    t = traj.t
    after = 1.0 if name == "rest" else 2.0
    sel = t >= after
    fn = traj.fn_wheels[sel]
    out = {"rtf": float(t[-1] / max(traj.wall_time, 1e-9)), "dt": sim.dt,
           "unloaded": float(np.mean(np.any(~(fn > 0), axis=1))),
           "acc_z_std": float(traj.imu[sel, 2].std()),
           "diverged": None if traj.diverged is None else str(traj.diverged)}
    if name == "rest":
        out["loads"] = fn.mean(axis=0).tolist()
    elif name == "straight":
        out["speed"] = float(traj.v[sel, 3].mean())
    elif name == "turn_in_place":
        out["yaw_rate"] = float(traj.v[sel, 2].mean())
    elif name == "arm_raise_loaded":
        tau = traj.tau[:, list(traj.joint_names).index("arm")]
        out["arm_torque_max"] = float(np.abs(tau).max())
        out["arm_torque_end"] = float(tau[-1])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", nargs="+", default=["default"], choices=sorted(MODELS))
    ap.add_argument("--scenarios", nargs="+", default=SCENARIOS)
    ap.add_argument("--json", help="write the results as JSON")
    args = ap.parse_args(argv)
    results = {}
    for mk in args.models:
        path = MODELS[mk]
        model = load_model(path)
        c = model.contact
        label = (f"{mk} model ({path.name}: "
                 f"{'continuous rim' if c.wheel_contact == 'rim' else f'{c.wheel_points}-point rim'}, "
                 f"K = {c.stiffness:g}, D = {c.damping:g}, mu = {c.friction:g})")
        res = {e: {s: measure(s, e, path) for s in args.scenarios} for e in ENGINES}
        results[mk] = res
        print(f"\n{label}")
        print(f"{'quantity':44s} {'ssmm':>24s} {'mujoco':>24s}")

        def row(q, f):
            cells = []
            for e in ENGINES:
                try:
                    cells.append(f(res[e]))
                except KeyError:
                    cells.append("-")
            print(f"{q:44s} {cells[0]:>24s} {cells[1]:>24s}")
        if "rest" in args.scenarios:
            ref = statics(model)
            print(f"{'rest: statics of the geometry fl/fr/rl/rr [N]':44s} "
                  f"{'/'.join(f'{x:.0f}' for x in ref):>24s}")
            row("rest: wheel loads fl/fr/rl/rr [N]", lambda r: "/".join(f"{x:.0f}" for x in r["rest"]["loads"]))
        if "straight" in args.scenarios:
            row("straight: mean speed after 2 s [m/s]", lambda r: f"{r['straight']['speed']:.4f}")
        if "turn_in_place" in args.scenarios:
            row("turn_in_place: yaw rate after 2 s [rad/s]", lambda r: f"{r['turn_in_place']['yaw_rate']:.3f}")
        if "arm_raise_loaded" in args.scenarios:
            row("arm_raise_loaded: max |tau_arm| [N m]", lambda r: f"{r['arm_raise_loaded']['arm_torque_max']:.0f}")
            row("arm_raise_loaded: tau_arm at the end [N m]",
                lambda r: f"{r['arm_raise_loaded']['arm_torque_end']:.0f}")
        for s in args.scenarios:
            row(f"{s}: samples with a wheel unloaded", lambda r: f"{100 * r[s]['unloaded']:.1f} %")
        for s in args.scenarios:
            row(f"{s}: std acc_z [m/s^2]", lambda r: f"{r[s]['acc_z_std']:.3g}")
        for s in args.scenarios:
            row(f"{s}: real-time factor (step)", lambda r: f"{r[s]['rtf']:.1f}x ({r[s]['dt']:g} s)")
        for e in ENGINES:
            for s in args.scenarios:
                if res[e][s]["diverged"]:
                    print(f"  {e} {s}: {res[e][s]['diverged']}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
