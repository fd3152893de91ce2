"""Run-time model parameters ([parameters] runtime) against baked-in values.

A Monte-Carlo sweep over model parameters (payload, mu, m1) of the straight
scenario, two ways, in a fresh cache in this process:

* baked (the reference): every sample is its own model variant, rendered and
  compiled before it runs (what a sweep did before run-time parameters);
* run-time: one variant with the sampled names as run-time inputs, rendered once,
  every sample passing its values as ``params``.

Also the cost of reading the parameters at run time: the compiled right-hand side
(state_derivative) of both variants, timed in C on the same states, and the
agreement of the two runs of one sample.

    python bench/bench_runtime_params.py [--samples 3] [--duration 2]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from derive.model import DEFAULT_MODEL  # noqa: E402
from ssmm.fleet.sweep import parse_sample, run_one, runs  # noqa: E402
from ssmm.sim import scenario  # noqa: E402
from ssmm.sim.integrate import CSim  # noqa: E402
from ssmm.sim.simulate import Simulator, simulator_for  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=3, help="Monte-Carlo samples (each baked one is a rendering)")
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run")
    a = ap.parse_args(argv)
    os.environ["SSMM_CACHE"] = tempfile.mkdtemp(prefix="ssmm_bench_rt_")   # nothing rendered yet


    axes = [parse_sample(s) for s in ("payload=uniform(0,400)", "mu=uniform(0.5,0.9)", "m1=uniform(2000,2800)")]
    plan = runs(axes, a.samples, 0)
    names = ["friction", "m1", "payload"]
    model = str(DEFAULT_MODEL)

    t0 = time.perf_counter()
    rt_sim = simulator_for(scenario.load("straight"), model, runtime=names)   # render + compile once
    t_prepare = time.perf_counter() - t0
    t0 = time.perf_counter()
    rt = [run_one("straight", model, v, a.duration, None, names) for v in plan]
    t_rt_runs = time.perf_counter() - t0

    baked, t_baked = [], []
    for v in plan:
        t0 = time.perf_counter()
        baked.append(run_one("straight", model, v, a.duration, None, ()))
        t_baked.append(time.perf_counter() - t0)
    if any("error" in r for r in rt + baked):
        raise SystemExit("a run failed: " + "; ".join(r["error"] for r in rt + baked if "error" in r))
    dev = max(float(np.abs(x["_xy"] - y["_xy"]).max()) for x, y in zip(rt, baked))
    load_dev = max(abs(x["min_wheel_load"] - y["min_wheel_load"]) / y["min_wheel_load"] for x, y in zip(rt, baked))

    # the cost of params in the compiled right-hand side (same states, same inputs)
    sc = scenario.load("straight")
    s0 = Simulator()
    xs = np.array([s0.initial_state(arm=k * 0.05) for k in range(8)])
    xs[:, 12:23] += np.random.default_rng(0).normal(size=(8, 11)) * 0.1
    cb = CSim(s0.generated, s0.name)
    cr = rt_sim.c
    tau, fext, g = np.zeros(5), np.zeros(36), np.array([0.0, 0.0, -9.81])
    n = 20000
    best = {}
    for label, c in (("baked", cb), ("run-time", cr)):
        c.time_rhs(xs, tau, fext, g, sc.ground, 2000)
        ts = []
        for _ in range(5):
            t0 = time.perf_counter()
            c.time_rhs(xs, tau, fext, g, sc.ground, n)
            ts.append((time.perf_counter() - t0) / n)
        best[label] = min(ts)

    N = a.samples
    old = sum(t_baked)
    new = t_prepare + t_rt_runs
    print(f"Monte-Carlo sweep of {N} samples over payload, mu, m1 (straight, {a.duration:g} s each), fresh cache:")
    print(f"  baked (a variant rendered per sample): {old:7.1f} s  ({old / N:.1f} s per sample; "
          f"{60 * N / old:.1f} runs/min)")
    print(f"  run-time parameters: render once {t_prepare:.1f} s + runs {t_rt_runs:.2f} s "
          f"({t_rt_runs / N:.2f} s per sample) = {new:.1f} s  ({60 * N / new:.1f} runs/min; "
          f"{60 * N / t_rt_runs:.0f} runs/min once rendered)")
    print(f"  ratio baked / run-time: {old / new:.1f}x for {N} samples; per sample once rendered "
          f"{(old / N) / (t_rt_runs / N):.0f}x")
    print(f"  agreement of the two runs of each sample: path {dev:.2e} m, min wheel load {load_dev:.2e} (relative)")
    print(f"state_derivative in C: baked {1e6 * best['baked']:.2f} us, run-time params "
          f"{1e6 * best['run-time']:.2f} us  (ratio {best['run-time'] / best['baked']:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
