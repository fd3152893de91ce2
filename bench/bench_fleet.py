#!/usr/bin/env python3
"""Benchmark of the fleet commands on Dask (ssmm/fleet): identification of many logs
and a sweep, with 1 and 2 workers of a LocalCluster, against the same work in this
process.

Logs: ``--logs`` (default 20) straight runs of ``--seconds`` (default 20) s with
sensor noise (seeds 1..N), simulated once into a temporary folder.  Every timed
identification starts with an empty result cache (its own $SSMM_CACHE for the
results; compiled code comes from the usual cache).  The cluster is started and
its workers warmed up (imports, the model loaded) before the clock starts: the
figures are the steady state; the start-up is printed separately.

Printed: throughput (logs/min, runs/min), the speed-up of 2 workers over 1
(target >= 1.8 on 20 logs), the scheduler overhead per task — wall time of the
1-worker run minus the compute time the tasks measured themselves, per task —
also as a share of a 10-minute log's identification (the 20-s time scaled by
length, which the identification is linear in), and the memory per task (peak
RSS of a worker process after its tasks, and its growth over the warmed-up worker).

Usage: python bench/bench_fleet.py [--logs N] [--seconds S] [--runs R] [--json FILE]
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

from distributed import Client, LocalCluster

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from derive.model import DEFAULT_MODEL  # noqa: E402
from ssmm import cli  # noqa: E402
from ssmm.data.identify import Settings  # noqa: E402
from ssmm.fleet.identify_many import identify_many  # noqa: E402
from ssmm.fleet.sweep import parse_sample, runs as plan_of, sweep  # noqa: E402
from ssmm.sim.scenario import find  # noqa: E402

SPEEDUP_TARGET = 1.8
OVERHEAD_TARGET = 0.05


def make_logs(folder: Path, n: int, seconds: float) -> list[Path]:
    out = []
    for k in range(1, n + 1):
        p = folder / f"machine{k:03d}.csv"
        if cli.main(["simulate", "--scenario", "straight", "--duration", str(seconds), "--sensor-noise",
                 "--seed", str(k), "--out", str(p), "--no-progress"]) != 0:
            raise SystemExit(f"simulating {p} failed")
        out.append(p)
    return out


def _warm(model_path: str):
    """Imports and the model, once per worker (what a first task would pay)."""
    from derive.model import load_model  # lazy: what a worker's first task pays
    from ssmm.data import identify  # noqa: F401  # lazy: what a worker's first task pays
    from ssmm.fleet import identify_many as im  # lazy: what a worker's first task pays
    from ssmm.sim import simulate  # noqa: F401  # lazy: what a worker's first task pays
    im._MODELS.clear()
    digest = hashlib.sha256(Path(model_path).read_bytes()).hexdigest()
    im._MODELS[(model_path, digest)] = load_model(model_path)
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _rss():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


@contextlib.contextmanager
def fresh_results():
    """An empty result cache for one timed run (compiled code stays where it is)."""
    old = os.environ.get("SSMM_CACHE")
    with tempfile.TemporaryDirectory() as d:
        os.environ["SSMM_CACHE"] = d
        try:
            yield
        finally:
            if old is None:
                os.environ.pop("SSMM_CACHE", None)
            else:
                os.environ["SSMM_CACHE"] = old


def identify_timed(logs, client=None) -> tuple[float, list]:
    factory = None if client is None else (lambda: contextlib.nullcontext(client))
    with fresh_results():
        t0 = time.perf_counter()
        res = identify_many(logs, DEFAULT_MODEL, Settings(), client=factory)
        wall = time.perf_counter() - t0
    bad = [r for r in res if r.error]
    if bad:
        raise SystemExit(f"identification failed: {bad[0].path}: {bad[0].error}")
    return wall, res


def sweep_timed(runs: int, client=None) -> float:
    plan = plan_of([parse_sample("slope=uniform(0,0.15)"), parse_sample("speed=uniform(1,3)")], runs, 0)
    factory = None if client is None else (lambda: contextlib.nullcontext(client))
    t0 = time.perf_counter()
    res = sweep(str(find("straight")), DEFAULT_MODEL, plan, duration=5.0, client=factory)
    wall = time.perf_counter() - t0
    if any(r.get("error") for r in res["runs"]):
        raise SystemExit("a sweep run failed")
    return wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--runs", type=int, default=12, help="sweep runs (5 s of the straight scenario each)")
    ap.add_argument("--json", help="write the figures to this file")
    a = ap.parse_args(argv)
    fig = {"logs": a.logs, "log_seconds": a.seconds, "sweep_runs": a.runs}
    with tempfile.TemporaryDirectory() as d:
        logs = make_logs(Path(d), a.logs, a.seconds)
        _warm(str(DEFAULT_MODEL))
        rss0 = _rss()
        serial, res = identify_timed(logs)
        task_s = sum(r.seconds for r in res)
        fig["in_process"] = {"seconds": serial, "logs_per_min": 60 * a.logs / serial,
                             "per_log_s": task_s / a.logs, "rss_growth_MB": (_rss() - rss0) / 1e6}
        fig["sweep_in_process"] = {"seconds": (s := sweep_timed(a.runs)), "runs_per_min": 60 * a.runs / s}
        for n in (1, 2):
            t0 = time.perf_counter()
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=50)
            client = Client(cluster)
            warm = client.run(_warm, str(DEFAULT_MODEL))
            start = time.perf_counter() - t0
            try:
                wall, res = identify_timed(logs, client)
                peak = client.run(_rss)
                sw = sweep_timed(a.runs, client)
            finally:
                client.close()
                cluster.close()
            task_s = sum(r.seconds for r in res)
            fig[f"workers_{n}"] = {
                "startup_s": start, "seconds": wall, "logs_per_min": 60 * a.logs / wall,
                "task_compute_s": task_s, "overhead_per_task_s": (wall * n - task_s) / a.logs,
                "peak_rss_MB": max(peak.values()) / 1e6,
                "rss_growth_MB": max(peak[w] - warm[w] for w in peak) / 1e6,
                "sweep_seconds": sw, "runs_per_min": 60 * a.runs / sw}
    w1, w2, ip = fig["workers_1"], fig["workers_2"], fig["in_process"]
    fig["speedup_2_over_1"] = w2["logs_per_min"] / w1["logs_per_min"]
    fig["sweep_speedup_2_over_1"] = w2["runs_per_min"] / w1["runs_per_min"]
    ten_min = ip["per_log_s"] * 600.0 / a.seconds
    fig["overhead_share_of_10min_log"] = max(w1["overhead_per_task_s"], 0.0) / ten_min
    print(f"identification of {a.logs} logs of {a.seconds:g} s (straight, sensor noise); sweep: {a.runs} runs "
          f"of 5 s (straight, slope and speed sampled)")
    print(f"{'':14s} {'logs/min':>9s} {'wall [s]':>9s} {'runs/min':>9s} {'start [s]':>9s} "
          f"{'peak RSS/worker [MB]':>21s} {'growth [MB]':>11s}")
    print(f"{'in process':14s} {ip['logs_per_min']:9.1f} {ip['seconds']:9.1f} "
          f"{fig['sweep_in_process']['runs_per_min']:9.1f} {'-':>9s} {'-':>21s} {ip['rss_growth_MB']:11.1f}")
    for n in (1, 2):
        w = fig[f"workers_{n}"]
        print(f"{f'{n} worker(s)':14s} {w['logs_per_min']:9.1f} {w['seconds']:9.1f} {w['runs_per_min']:9.1f} "
              f"{w['startup_s']:9.1f} {w['peak_rss_MB']:21.0f} {w['rss_growth_MB']:11.1f}")
    print(f"2 workers / 1 worker: {fig['speedup_2_over_1']:.2f}x logs/min (target >= {SPEEDUP_TARGET}), "
          f"{fig['sweep_speedup_2_over_1']:.2f}x runs/min; in process / 1 worker: "
          f"{w1['logs_per_min'] / ip['logs_per_min']:.2f}x")
    print(f"scheduler overhead per task (1 worker: wall - task compute): {1e3 * w1['overhead_per_task_s']:.0f} ms = "
          f"{100 * w1['overhead_per_task_s'] / ip['per_log_s']:.1f} % of a {a.seconds:g}-s log, "
          f"{100 * fig['overhead_share_of_10min_log']:.2f} % of a 10-min log ({ten_min:.0f} s, scaled by length; "
          f"target <= {100 * OVERHEAD_TARGET:.0f} %)")
    print(f"nproc = {os.cpu_count()}, load average {os.getloadavg()[0]:.1f} (other work on the machine lowers "
          "the speed-up)")
    if a.json:
        Path(a.json).write_text(json.dumps(fig, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
