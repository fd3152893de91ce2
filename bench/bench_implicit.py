#!/usr/bin/env python3
"""The simulator's implicit step against semi-implicit Euler and MuJoCo, in one run.

Every scenario runs with a 2 ms control period (so that 2 ms steps divide it, and
MuJoCo steps at its default 2 ms), in ssmm with

* ``euler``    — semi-implicit (symplectic) Euler, the default method;
* ``implicit`` — the same, linearly implicit in the contact forces (integrator.c
  method 3: the emitted contact Jacobians),

at dt = 0.25, 0.5, 1 and 2 ms, against a fine-step reference (euler at 25 µs;
its own error is printed against 50 µs).  Measured from the 100 Hz logs:

* rest           — mean wheel loads over the last second (largest relative error);
* straight       — mean forward speed after 2 s;
* turn_in_place  — mean yaw rate after 2 s;
* lift_wheel     — the time the first front wheel leaves the ground for good (unloaded
                   for 0.1 s at least; error in s);
* real-time factor — simulated time / wall time of the run (settling excluded).

The largest stable step is the largest dt with no divergence in any scenario; the
accurate one also keeps every figure within 1 % (lift-off within one 10 ms log sample).  MuJoCo
runs the same scenarios through ssmm/sim/mujoco_engine.py (its Python control loop
calls mj_step once per 2 ms period) and, for its raw speed, mj_step alone in a loop
on the straight scenario's model.

A second table runs every scenario with the controllers at the log rate (a 10 ms
control period, as a machine's controller runs): the implicit step can then take
steps of 5 and 10 ms, the reference (euler at 25 µs) and MuJoCo (2 ms steps, five per
period) run with the same period.  The headline compares the implicit step at the
largest step that keeps straight's speed and rest's loads within 1 % with MuJoCo's
raw mj_step speed.

Usage: python bench/bench_implicit.py [--quick]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from ssmm.sim import scenario  # noqa: E402
from ssmm.sim.mujoco_engine import MujocoSimulator, model_for  # noqa: E402
from ssmm.sim.simulate import run_scenario  # noqa: E402

SCENARIOS = ("rest", "straight", "turn_in_place", "lift_wheel")
STEPS = (2.5e-4, 5e-4, 1e-3, 2e-3)
PERIOD = 2e-3
LOG_RATE_PERIOD = 1e-2                 # the second table: controllers at the 100 Hz log rate
LOG_RATE_STEPS = (2e-3, 5e-3, 1e-2)


def figures(name: str, traj) -> dict:
    t = traj.t
    if name == "rest":
        return {"loads": traj.fn_wheels[t >= t[-1] - 1.0].mean(axis=0)}
    if name == "straight":
        return {"speed": float(traj.v[t >= 2.0, 3].mean())}
    if name == "turn_in_place":
        return {"yaw rate": float(traj.v[t >= 2.0, 2].mean())}
    return {"lift-off": lift_off(t, traj.fn_wheels[:, :2].min(axis=1))}


def lift_off(t, load, hold: float = 0.1) -> float:
    """The first time after 1 s from which a wheel stays unloaded for ``hold`` s (a bounce
    shorter than that, e.g. at the bucket tip's impact, is not a lift-off)."""
    off = (load <= 0) & (t > 1.0)
    n = max(int(round(hold / np.median(np.diff(t)))), 1)
    run = np.convolve(off.astype(int), np.ones(n, dtype=int), "valid")
    k = np.flatnonzero(run == n)
    return float(t[k[0]]) if k.size else float("nan")


def error(name: str, a: dict, ref: dict) -> float:
    """Relative error (lift-off: seconds)."""
    k = next(iter(ref))
    if name == "lift_wheel":
        return abs(a[k] - ref[k])
    return float(np.max(np.abs(np.asarray(a[k]) - ref[k]) / np.abs(ref[k])))


def ok(name: str, err: float) -> bool:
    """Within 1 % (lift-off: within one 10 ms log sample)."""
    return err <= (0.0101 if name == "lift_wheel" else 0.01)


def run(scn, method: str, dt: float, engine: str = "ssmm", period: float = PERIOD):
    s = dataclasses.replace(scn, control_period=period, method=method if engine == "ssmm" else scn.method)
    traj, sim = run_scenario(s, dt=dt if engine == "ssmm" else None, engine=engine)
    return traj


def mujoco_raw(scn, seconds: float) -> float:
    """Real-time factor of mj_step alone (the straight scenario's model, torques held)."""
    sim = MujocoSimulator(model_for(None, scn.model), gravity=scn.gravity, ground=scn.ground,
                          control_period=PERIOD, max_penetration=scn.max_penetration)
    sim.initial_state()
    prog = scn.program(sim)
    sim.settle(prog, 0.5)
    mj, m, d = sim.mj, sim.m, sim.d
    n = int(round(seconds / m.opt.timestep))
    w0 = time.perf_counter()
    for _ in range(n):
        mj.mj_step(m, d)
    return n * m.opt.timestep / (time.perf_counter() - w0)


def log_rate_table(scns: dict, raw: float) -> None:
    """Every scenario with a 10 ms control period: implicit at 2, 5 and 10 ms against the
    fine reference at the same period, MuJoCo through the engine at the same period."""
    P = LOG_RATE_PERIOD
    ref = {n: figures(n, run(scn, "euler", 2.5e-5, period=P)) for n, scn in scns.items()}
    print(f"\ncontrol period {P * 1e3:g} ms (the log rate); reference: euler at 25 us with the same period")
    print(f"{'method':9s} {'dt [ms]':>7s} | " + " | ".join(f"{n:>22s}" for n in scns) + " | rest+straight within 1 %")
    best = None
    for dt in LOG_RATE_STEPS:
        cells, rtf, target_ok = [], {}, True
        for n, scn in scns.items():
            traj = run(scn, "implicit", dt, period=P)
            if traj.diverged is not None:
                cells.append(f"{'diverged':>22s}")
                target_ok &= n not in ("rest", "straight")
                continue
            e = error(n, figures(n, traj), ref[n])
            if n in ("rest", "straight"):
                target_ok &= ok(n, e)
            rtf[n] = traj.t[-1] / max(traj.wall_time, 1e-9)
            unit = " s" if n == "lift_wheel" else ""
            cells.append(f"{e:9.1e}{unit:2s} {rtf[n]:7.0f}x RT")
        print(f"{'implicit':9s} {dt * 1e3:7.2f} | " + " | ".join(cells) + f" | {'yes' if target_ok else 'no':>6s}",
              flush=True)
        if target_ok and "straight" in rtf:
            best = (dt, rtf["straight"])
    mj = run(scns["straight"], "euler", None, engine="mujoco", period=P)
    mj_rtf = mj.t[-1] / max(mj.wall_time, 1e-9)
    print(f"mujoco (implicitfast, 2 ms, 5 steps per {P * 1e3:g} ms period, through the engine): straight "
          f"error {error('straight', figures('straight', mj), ref['straight']):.1e}, {mj_rtf:.0f}x RT; "
          f"mj_step alone {raw:.0f}x RT")
    if best:
        print(f"straight at the log rate: implicit at {best[0] * 1e3:g} ms {best[1]:.0f}x real time = "
              f"{best[1] / raw:.1f}x MuJoCo's mj_step alone ({best[1] / mj_rtf:.1f}x MuJoCo through the engine; "
              f"target >= 3x)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="straight and rest only")
    a = ap.parse_args(argv)
    names = ("rest", "straight") if a.quick else SCENARIOS
    scns = {n: scenario.load(n) for n in names}
    run(scns["rest"], "euler", 1e-3)                                   # compile once, untimed
    ref, ref_err = {}, {}
    for n, scn in scns.items():
        ref[n] = figures(n, run(scn, "euler", 2.5e-5))
        ref_err[n] = error(n, figures(n, run(scn, "euler", 5e-5)), ref[n])
    print(f"reference: euler at 25 us, control period {PERIOD * 1e3:g} ms; its own error against 50 us: "
          + ", ".join(f"{n} {e:.1e}" for n, e in ref_err.items()))
    print(f"{'method':9s} {'dt [ms]':>7s} | " + " | ".join(f"{n:>22s}" for n in names) + " | stable accurate")
    best = {}
    rtf = {}
    for method in ("euler", "implicit"):
        for dt in STEPS:
            cells, stable, accurate = [], True, True
            for n, scn in scns.items():
                traj = run(scn, method, dt)
                if traj.diverged is not None:
                    cells.append(f"{'diverged':>22s}")
                    stable = accurate = False
                    continue
                e = error(n, figures(n, traj), ref[n])
                accurate &= ok(n, e)
                r = traj.t[-1] / max(traj.wall_time, 1e-9)
                rtf[(method, dt, n)] = r
                unit = " s" if n == "lift_wheel" else ""
                cells.append(f"{e:9.1e}{unit:2s} {r:7.0f}x RT")
            print(f"{method:9s} {dt * 1e3:7.2f} | " + " | ".join(cells) + f" | {'yes' if stable else 'no':>6s} "
                  f"{'yes' if accurate else 'no':>8s}", flush=True)
            if stable:
                best.setdefault(method, {})["stable"] = dt
            if accurate:
                best.setdefault(method, {})["accurate"] = dt
    mj = {n: run(scn, "euler", None, engine="mujoco") for n, scn in scns.items()}
    mj_rtf = {n: t.t[-1] / max(t.wall_time, 1e-9) for n, t in mj.items()}
    mj_err = {n: error(n, figures(n, t), ref[n]) for n, t in mj.items()}
    raw = max(mujoco_raw(scns["straight"], 5.0) for _ in range(3))
    print("mujoco (implicitfast, 2 ms, through ssmm/sim/mujoco_engine.py): "
          + ", ".join(f"{n} error {mj_err[n]:.1e}, {mj_rtf[n]:.0f}x RT" for n in names)
          + f"; mj_step alone on straight: {raw:.0f}x real time")
    for method, b in best.items():
        print(f"{method}: largest stable step {b.get('stable', 0) * 1e3:g} ms, largest accurate (1 %) step "
              f"{b.get('accurate', 0) * 1e3:g} ms")
    dt_i = best.get("implicit", {}).get("accurate")
    dt_e = best.get("euler", {}).get("accurate")
    if dt_i:
        r_i = rtf[("implicit", dt_i, "straight")]
        print(f"straight: implicit at {dt_i * 1e3:g} ms {r_i:.0f}x real time = {r_i / raw:.1f}x MuJoCo's mj_step "
              f"alone ({r_i / mj_rtf['straight']:.1f}x MuJoCo through the engine; target >= 3x)"
              + (f"; {r_i / rtf[('euler', dt_e, 'straight')]:.1f}x euler at its largest accurate step "
                 f"{dt_e * 1e3:g} ms" if dt_e else ""))
    log_rate_table(scns, raw)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
