#!/usr/bin/env python3
"""Benchmark of the synthetic measured logs (ssmm/data/synth.py): the cost of a log per
control period, against the simulator's C loop alone as the reference in the same process.

A synthetic log steps the plant in C (semi-implicit Euler, 1e-4 s, 20 steps a 2-ms control
period) under a Python controller (wheel-speed PI, arm PD) and the undeclared effects'
extra-force hook, both evaluated every control period; most identification tests start from
such logs.  Timed (best of --repeats, CPU time of this thread, wall time beside):

* reference — the same plant and duration under a C control Program (no Python per period);
* scenarios — ``synth.simulate`` of a log with no effect, with rolling resistance (the hook
  evaluates the plant's normal forces every period), with three force effects and the drive
  lag, and with the effects outside the library.

Printed: microseconds per control period and the ratio to the reference; the difference is
the Python per period.

Usage: python bench/bench_synth.py [--duration S] [--repeats R] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ssmm.data import synth  # noqa: E402
from ssmm.sim.simulate import Simulator  # noqa: E402

SCENARIOS = {
    "no effect": {},
    "rolling resistance": {"effects": {"rolling_resistance": {"f_rr": 0.03}}},
    "three forces + lag": {"effects": {"rolling_resistance": {"f_rr": 0.03}, "aero_drag": {"CdA": 20.0},
                                       "arm_viscous_friction": {"b": 300.0}, "drive_lag": {"T": 0.15}}},
    "outside the library": {"outside": {"arm_spring": {"k": 2000.0}, "brake_drag": {"b": 50.0, "wheel": 1}},
                            "disturbance": {"amplitude": 300.0, "period": 2.0}},
}


def _best(f, repeats):
    cpu, wall = float("inf"), float("inf")
    for _ in range(repeats):
        c0, w0 = time.thread_time(), time.perf_counter()
        f()
        cpu, wall = min(cpu, time.thread_time() - c0), min(wall, time.perf_counter() - w0)
    return cpu, wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per log (default 10)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", help="write the figures to this file")
    a = ap.parse_args(argv)
    base = synth.Scenario(duration=a.duration)
    synth.simulate(synth.Scenario(duration=0.2))                   # the plant variant: rendered, compiled
    gen, name, src = synth.plant_variant(base)
    sim = Simulator(gen, name, src, dt=base.dt, control_period=base.control_period)
    x0 = synth.initial_state(sim.c, sim.model, list(sim.ground), base)
    periods = round((a.duration + 1.0) / base.control_period)    # a log: 1 s of settling, then the run
    ref = _best(lambda: sim.run(x0, a.duration + 1.0), a.repeats)
    res = {"duration": a.duration, "periods": periods,
           "reference_us": 1e6 * ref[0] / periods, "reference_wall_us": 1e6 * ref[1] / periods}
    print(f"synthetic logs: {a.duration:g} s at 2-ms control periods ({periods} periods), best of {a.repeats}")
    print(f"  {'':22s} {'us/period':>10s} {'wall':>8s} {'x ref':>7s}")
    print(f"  {'C Program (reference)':22s} {res['reference_us']:10.1f} {res['reference_wall_us']:8.1f} {1.0:7.2f}")
    for label, kw in SCENARIOS.items():
        sc = synth.Scenario(duration=a.duration, **kw)
        cpu, wall = _best(lambda: synth.simulate(sc), a.repeats)
        us = 1e6 * cpu / periods
        res[label] = {"us": us, "wall_us": 1e6 * wall / periods, "ratio": us / res["reference_us"]}
        print(f"  {label:22s} {us:10.1f} {1e6 * wall / periods:8.1f} {us / res['reference_us']:7.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
