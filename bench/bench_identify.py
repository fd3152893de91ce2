#!/usr/bin/env python3
"""Benchmark of ``ssmm identify``: a 10-minute log at 100 Hz (60 000 samples)
analysed against every candidate of the effect library.  Target: <= 5 s.

The log is simulated once (ssmm/data/synth.py: the manoeuvre of the tests
repeated, rolling resistance undeclared, realistic noise; about 2 min) and cached
in ~/.cache/ssmm/data/logs.  Timed: reading and validating the CSV, the residual
channels (smoothing, the model's inverse dynamics, normal-force and slip
estimates) and the whole decision (regressors of all thirteen candidates, blocked
cross-validation, forward selection with effective sample sizes, 200 block-bootstrap
replicates of the selection, whiteness tests, channel consistency, the systematic
checks with the smoothing window halved and doubled) — what ``ssmm identify LOG`` does,
without printing.  Both CPU time of this thread and wall-clock time are reported;
the best of ``--repeats`` runs counts.

Usage: python bench/bench_identify.py [--minutes M] [--repeats R] [--json FILE]

``--suite [--jobs N] [--duration S] [--quick] [--out FILE]``: instead, the scored benchmark
suite of bench/identify_suite.py (>= 40 logs with a known truth: no effect, every library
effect small and large, pairs, effects and sensor artifacts outside the library, MuJoCo logs),
identified blind in N worker processes; prints the per-log table and the confusion table
(detection, false-alarm and wrong-name rates, parameter errors) against the targets and
writes the per-log results as JSON (default build/identify_suite.json).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))          # identify_suite

import identify_suite  # noqa: E402

from derive.model import load_model  # noqa: E402
from ssmm.data import synth  # noqa: E402
from ssmm.data.identify import Settings, identify, public  # noqa: E402
from ssmm.data.logs import read_log  # noqa: E402
from ssmm.errors import UsageError  # noqa: E402

TARGET = 5.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", help="write the figures to this file")
    ap.add_argument("--suite", action="store_true", help="the scored suite (bench/identify_suite.py)")
    ap.add_argument("--jobs", type=int, default=2, help="--suite: worker processes (default 2)")
    ap.add_argument("--duration", type=float, default=60.0, help="--suite: seconds per synthetic log (default 60)")
    ap.add_argument("--quick", action="store_true", help="--suite: three 20-s logs")
    ap.add_argument("--out", default="build/identify_suite.json", help="--suite: per-log results (JSON)")
    a = ap.parse_args(argv)
    if a.suite:
        return suite(a)

    t0 = time.perf_counter()
    sc = synth.Scenario(duration=60.0 * a.minutes, effects={"rolling_resistance": {"f_rr": 0.03}}, seed=5)
    path = synth.make_log(sc)
    print(f"log: {path} ({time.perf_counter() - t0:.1f} s to simulate or find in the cache)")
    model = load_model()
    identify(read_log(path), model, Settings(bootstrap=5))       # warm-up: the derived kernel is cached
    runs = []
    for _ in range(a.repeats):
        c0, w0 = time.thread_time(), time.perf_counter()
        log = read_log(path)
        c1, w1 = time.thread_time(), time.perf_counter()
        res = identify(log, model)
        c2, w2 = time.thread_time(), time.perf_counter()
        runs.append({"read_cpu": c1 - c0, "read_wall": w1 - w0, "identify_cpu": c2 - c1,
                     "identify_wall": w2 - w1, "total_cpu": c2 - c0, "total_wall": w2 - w0})
    best = min(runs, key=lambda r: r["total_cpu"])
    out = public(res)
    print(f"samples: {log.n}, duration {log.duration:.0f} s, candidates: {len(res['candidates'])}")
    print(f"decision: {out['outcome']} {[(e['id'], e['parameters']) for e in out['effects']]}")
    print(f"read + validate: {best['read_cpu']:.2f} s CPU ({best['read_wall']:.2f} s wall)")
    print(f"identify:        {best['identify_cpu']:.2f} s CPU ({best['identify_wall']:.2f} s wall)")
    print(f"total:           {best['total_cpu']:.2f} s CPU ({best['total_wall']:.2f} s wall); target <= {TARGET:g} s")
    ok = best["total_cpu"] <= TARGET
    print("PASS" if ok else "FAIL")
    if a.json:
        Path(a.json).write_text(json.dumps({"samples": log.n, "best": best, "runs": runs, "target": TARGET,
                                            "outcome": out["outcome"]}, indent=2) + "\n")
    return 0 if ok else 1


def suite(a) -> int:
    """--suite: 0 when every target is met, 1 when one is missed, 2 on a bad option."""
    try:
        payload = identify_suite.run(a.jobs, a.duration, a.quick, a.out)
    except UsageError as exc:
        print(f"bench_identify.py: error: {exc}", file=sys.stderr)
        return 2
    return 0 if identify_suite.all_met(payload) else 1


if __name__ == "__main__":
    sys.exit(main())
