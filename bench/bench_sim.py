#!/usr/bin/env python3
"""Simulator benchmark: cost of the right-hand side, stable step sizes,
real-time factor, and the polygon-rim hopping against the continuous rim.

Stages (each prints a table; --json collects everything):

* rhs      — CPU time of one state_derivative (full model with its 137 contact
             points) against forward_dynamics alone, on states from a drive:
             the share of the right-hand side spent on contact; and the cost of
             one integrator step per method;
* stable   — step-size scan per method: the `rest` scenario (2 s standing,
             undamped apart from the controllers: stable when every wheel load
             stays within 1 % of its static value) and the `straight` scenario
             (4 s of driving: stable when it does not diverge and its statistics
             match the smallest step: mean speed after 1.5 s within 10 %, no-load
             shares within 0.1, vertical-acceleration spread within 25 %);
* rtf      — real-time factor of the full model: 21 s of the straight scenario at
             the largest stable step of the default method (and at the scenario
             default step), best of --repeats, CPU time of the thread and wall time;
* hopping  — straight driving (10 s, statistics per integration step after t = 2 s)
             with 32, 64 and 256 points per wheel and with the continuous rim:
             share of steps each wheel carries no load, std of the base vertical
             specific force, mean speed, RTF; logs and a comparison figure
             (polygon vs rim) in --out.  The 64/256-point and rim models are model
             variants rendered into the cache on first use (the 256-point one takes
             several minutes to render and compile once).

The C code is compiled with the runtime's flags (ssmm.backends.CFLAGS, -O1).  Timings are CPU time of
the calling thread (time.thread_time), which does not count time other processes
hold the CPU; wall time is printed beside.

Usage: python bench/bench_sim.py [--quick] [--stages rhs stable rtf hopping]
           [--points 32 64 256 rim] [--repeats N] [--out DIR] [--json FILE]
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

from ssmm.sim import scenario  # noqa: E402
from ssmm.sim.plots import plot_compare  # noqa: E402
from ssmm.sim.simulate import run_scenario, simulator_for  # noqa: E402

DTS = (2e-5, 5e-5, 1e-4, 2e-4, 2.5e-4, 5e-4, 1e-3)
METHODS = ("euler", "rk4", "euler_explicit_u")


def log(msg=""):
    print(msg, flush=True)


def drive_states(sim, scn, n=200):
    traj, _ = run_scenario(scn, duration=1.5, sim=sim)
    x = traj.final_state.copy()
    packed = scn.program(sim).pack()
    xs = []
    for k in range(n):
        tau = sim.c.control(1.5 + k * 1e-3, x, packed, sim.gravity)
        sim.c.integrate(x, sim.spp, sim.dt, tau, sim.zero_fext, sim.gravity, sim.ground)
        xs.append(x.copy())
    return np.array(xs)


def stage_rhs(res, args):
    scn = scenario.load("straight")
    sim = simulator_for(scn)
    xs = drive_states(sim, scn)
    tau, fext = np.zeros(5), np.zeros(36)
    out = {}
    for which, name, n in ((0, "state_derivative", 20000), (1, "forward_dynamics", 400000)):
        best = np.inf
        for _ in range(args.repeats):
            c0 = time.thread_time()
            sim.c.time_rhs(xs, tau, fext, sim.gravity, sim.ground, n, which)
            best = min(best, (time.thread_time() - c0) / n)
        out[name] = best * 1e6
    for method in METHODS:
        best = np.inf
        for _ in range(args.repeats):
            x = xs[0].copy()
            n = 2000 if method == "rk4" else 8000
            c0 = time.thread_time()
            sim.c.integrate(x, n, 1e-4, tau, fext, sim.gravity, sim.ground, method)
            best = min(best, (time.thread_time() - c0) / n)
        out[f"step_{method}"] = best * 1e6
    out["contact_share"] = 1 - out["forward_dynamics"] / out["state_derivative"]
    res["rhs"] = out
    log("== right-hand side (CPU time per call, states from a drive; 137 contact points)")
    log(f"  state_derivative        {out['state_derivative']:8.3f} us")
    log(f"  forward_dynamics alone  {out['forward_dynamics']:8.3f} us")
    log(f"  share of the right-hand side in contact evaluation: {100 * out['contact_share']:.1f} %")
    for method in METHODS:
        log(f"  one step, {method:17s} {out[f'step_{method}']:8.3f} us")


def _rest_check(method, dt, dur):
    scn = scenario.load("rest")
    scn.method = method
    traj, sim = run_scenario(scn, duration=dur, dt=dt)
    if traj.diverged is not None:
        return False, f"diverged: {traj.diverged}"
    fn = traj.fn_wheels
    dev = np.max(np.abs(fn - fn[0]) / fn[0])
    return bool(dev < 0.01), f"max load deviation {100 * dev:.3g} %"


def _straight_stats(method, dt, dur):
    scn = scenario.load("straight")
    scn.method = method
    traj, sim = run_scenario(scn, duration=dur, dt=dt, stats_after=1.5)
    st = traj.stats
    if traj.diverged is not None or not st:
        return None, traj
    late = traj.t > 1.5
    return {"x": float(traj.q[-1, 0]), "vx": float(np.mean(traj.v[late, 3])),
            "no_load": [float(st["no_load_share"][w]) for w in sim.wheel_names],
            "acc_z_std": float(st["imu_std"][2]), "cpu": traj.cpu_time}, traj


def stage_stable(res, args):
    dts = (5e-5, 2.5e-4, 5e-4, 1e-3) if args.quick else DTS
    dur_rest, dur_drive = (1.0, 2.5) if args.quick else (2.0, 4.0)
    out = {}
    log(f"== stable step sizes (rest: {dur_rest:g} s standing; straight: {dur_drive:g} s driving)")
    log(f"  {'method':17s} {'dt [s]':>8s}  {'rest':28s}  straight (x end, mean vx, no-load share per wheel, std acc_z)")
    for method in METHODS:
        ref = None
        rows = []
        for dt in dts:
            ok_rest, why = _rest_check(method, dt, dur_rest)
            st, traj = _straight_stats(method, dt, dur_drive)
            if st is None:
                ok_drive, desc = False, f"diverged: {traj.diverged}"
            else:
                if ref is None:
                    ref = st
                ok_drive = (abs(st["vx"] - ref["vx"]) < 0.1 * abs(ref["vx"])
                            and max(abs(a - b) for a, b in zip(st["no_load"], ref["no_load"])) < 0.1
                            # relative, with an absolute floor for a smooth run (std ~1e-9)
                            and abs(st["acc_z_std"] - ref["acc_z_std"]) < 0.25 * ref["acc_z_std"] + 0.05)
                desc = (f"x {st['x']:.2f} m, vx {st['vx']:.2f} m/s, no load {' '.join(f'{s:.2f}' for s in st['no_load'])}, "
                        f"std {st['acc_z_std']:.1f} m/s2")
            ok = ok_rest and ok_drive
            rows.append({"dt": dt, "stable": ok, "rest": why, "rest_ok": ok_rest, "straight_ok": ok_drive,
                         "straight": st})
            log(f"  {method:17s} {dt:8.1e}  {('ok  ' if ok_rest else 'FAIL') + ' ' + why:28s}  "
                f"{'ok  ' if ok_drive else 'FAIL'} {desc}")
        stable = [r["dt"] for r in rows if r["stable"]]
        # the largest step such that it and every smaller step is stable
        largest = None
        for r in rows:
            if not r["stable"]:
                break
            largest = r["dt"]
        out[method] = {"rows": rows, "largest_stable": largest, "stable": stable}
        log(f"  -> {method}: largest stable step {largest}")
    res["stable"] = out


def stage_rtf(res, args):
    scn = scenario.load("straight")
    largest = res.get("stable", {}).get("euler", {}).get("largest_stable") or 5e-4
    out = {}
    log("== real-time factor, built-in model, straight scenario, 21 s simulated")
    for dt in sorted({largest, scn.dt}):
        sim = simulator_for(scn, dt=dt)
        best_cpu, best_wall = np.inf, np.inf
        for _ in range(args.repeats):
            traj, _ = run_scenario(scn, duration=21.0, dt=dt, sim=sim)
            assert traj.diverged is None, traj.diverged
            best_cpu, best_wall = min(best_cpu, traj.cpu_time), min(best_wall, traj.wall_time)
        out[f"{dt:g}"] = {"dt": dt, "cpu_s": best_cpu, "wall_s": best_wall,
                          "rtf_cpu": 21.0 / best_cpu, "rtf_wall": 21.0 / best_wall}
        log(f"  dt = {dt:g} s: 21 s in {best_cpu:.3f} s CPU ({21 / best_cpu:.1f}x real time), "
            f"{best_wall:.3f} s wall ({21 / best_wall:.1f}x)")
    res["rtf"] = out


def stage_hopping(res, args):
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    dur = 5.0 if args.quick else 10.0
    out = {}
    logs = {}
    log(f"== polygon-rim hopping: straight at 2 m/s, {dur:g} s, statistics per step after t = 2 s")
    log(f"  {'wheel contact':22s} {'points':>6s}  no-load share fl/fr/rl/rr      std acc_z   mean vx   RTF(cpu)")
    paper = ROOT / "models" / "cat262c_paper.toml"
    for kind in args.points:
        scn = scenario.load("straight")
        # "paper": models/cat262c_paper.toml (32-gon, D = 1e3); "64"/"256": the same with more
        # rim points; "32-tyre": the 32-gon with the built-in tyre damping; "rim": the built-in
        # machine (models/cat262c.toml: round tyres, D = 1e7)
        model_path = paper if kind in ("paper", "64", "256") else None
        scn.model = ({"contact": {"wheel_points": int(kind)}} if kind in ("64", "256")
                     else {"contact": {"wheel_contact": "points"}} if kind == "32-tyre" else {})
        t0 = time.perf_counter()
        sim = simulator_for(scn, model_path, progress_msg=lambda m: log(f"  ({m})"))
        prep = time.perf_counter() - t0
        traj, _ = run_scenario(scn, duration=dur, sim=sim, stats_after=2.0)
        if traj.diverged is not None:
            log(f"  {kind}: diverged: {traj.diverged}")
            continue
        st = traj.stats
        share = [float(st["no_load_share"][w]) for w in sim.wheel_names]
        vx = float(np.mean(traj.v[traj.t > 2.0, 3]))
        label = {"rim": "round tyre, D=1e7", "paper": "32-gon, D=1e3 (paper)",
                 "32-tyre": "32-gon, D=1e7"}.get(kind, f"{kind}-gon, D=1e3")
        p = traj.write(out_dir / f"straight_{kind}.csv")
        logs[label] = p
        out[kind] = {"contact_points": sim.nc, "no_load_share": share, "acc_z_std": float(st["imu_std"][2]),
                     "acc_z_mean": float(st["imu_mean"][2]), "mean_vx": vx, "cpu_s": traj.cpu_time,
                     "rtf_cpu": dur / traj.cpu_time, "prepare_s": prep, "log": str(p)}
        log(f"  {label:22s} {sim.nc:6d}  {' '.join(f'{s:.3f}' for s in share)}   {st['imu_std'][2]:8.2f}"
            f"   {vx:7.3f}   {dur / traj.cpu_time:7.1f}")
    if logs:
        fig = plot_compare(logs, out_dir / "compare_straight.png",
                           title="straight at 2 m/s: polygon rims vs continuous rim")
        log(f"  figure: {fig}")
    res["hopping"] = out


def stage_scenarios(res, args):
    """Every scenario on the built-in model: statistics per step after t = 2 s."""
    log("== every scenario, built-in model (round tyres, D = 1e7), statistics per step after t = 2 s")
    log(f"  {'scenario':18s} {'max no-load share':>17s} {'std acc_z':>10s} {'mean vx':>8s} {'RTF(cpu)':>9s}")
    out = {}
    for name in scenario.available():
        scn = scenario.load(name)
        traj, sim = run_scenario(scn, stats_after=2.0)
        if traj.diverged is not None:
            log(f"  {name}: diverged: {traj.diverged}")
            continue
        st = traj.stats
        share = max(float(st["no_load_share"][w]) for w in sim.wheel_names)
        vx = float(np.mean(traj.v[traj.t > 2.0, 3]))
        out[name] = {"max_no_load_share": share, "acc_z_std": float(st["imu_std"][2]), "mean_vx": vx,
                     "rtf_cpu": scn.duration / traj.cpu_time}
        log(f"  {name:18s} {share:17.3f} {st['imu_std'][2]:10.3g} {vx:8.3f} {scn.duration / traj.cpu_time:9.1f}")
    res["scenarios"] = out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer steps, shorter runs")
    ap.add_argument("--stages", nargs="+", default=["rhs", "stable", "rtf", "hopping", "scenarios"],
                    choices=["rhs", "stable", "rtf", "hopping", "scenarios"])
    ap.add_argument("--points", nargs="+", default=["paper", "64", "256", "32-tyre", "rim"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "build" / "bench_sim"))
    ap.add_argument("--json", help="write the results as JSON")
    args = ap.parse_args(argv)
    res = {}
    for st in args.stages:
        globals()[f"stage_{st}"](res, args)
        log()
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2, default=float) + "\n")
        log(f"results: {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
