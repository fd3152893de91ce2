"""``ssmm identify LOG... | DIR`` (many logs on Dask) and ``ssmm sweep``.

``ssmm identify`` with one log file and none of --out/--workers/--scheduler is the
single-log command (ssmm/data/cli.py); anything else comes here.
"""
from __future__ import annotations

import hashlib
import json
import math
import sys
from pathlib import Path

from derive.model import load_model

from ..errors import UsageError
from ..options import seed
from ..sim import scenario as scenario_mod
from ..sim import size
from ..sim.scenario import available
from ..transaction import Transaction
from .cluster import CONNECT_TIMEOUT, Progress, check_timeout, check_workers, client


def add_identify_options(p) -> None:
    """The fleet options of ``ssmm identify`` (wired in by ssmm/cli.py)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None,
                   help="many logs: Dask workers of the embedded LocalCluster (processes; default: the cores)")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="many logs: run on this Dask scheduler (tcp://host:8786) instead")
    add_timeout(p)
    p.add_argument("--out", help="many logs: folder for summary.json/.csv/.png, effects.csv and "
                                 "logs/<name>.json (each the single-log --json)")


def add_timeout(p) -> None:
    p.add_argument("--connect-timeout", type=float, default=CONNECT_TIMEOUT, metavar="SECONDS",
                   help=f"how long to wait for --scheduler (default {CONNECT_TIMEOUT:g} s)")


def many_logs(args) -> bool:
    """True when ``ssmm identify`` is the fleet command."""
    return (len(args.log) > 1 or Path(args.log[0]).is_dir() or args.out is not None
            or args.workers is not None or args.scheduler is not None)


def cmd_identify_many(args, settings) -> int:
    from .identify_many import find_logs, identify_many  # lazy: SciPy, when the command runs
    from .summary import summary  # lazy: loaded when the command runs
    if args.apply or args.report:
        raise UsageError("--apply/--report: one log at a time (ssmm identify LOG --apply); "
                         "with many logs use --out")
    check_workers(args.workers)
    check_timeout(args.connect_timeout)
    out = Path(args.out) if args.out else None
    logs = find_logs(args.log, exclude=out)
    load_model(args.model)                       # a bad model file: one line before any work
    results = identify_many(logs, Path(args.model), settings,
                            client=lambda: client(args.workers, args.scheduler, args.connect_timeout),
                            progress=lambda total, done: Progress("identify", total, done))
    s = summary(results)
    if out is not None:
        write_outputs(out, s, results)
    if args.json:
        print(json.dumps(s, sort_keys=True))
    else:
        print_summary(s, out)
    return 1 if s["counts"]["failed"] else 0


def per_log_names(results) -> list[str]:
    """logs/<stem>.json, with a path hash where two logs share a stem."""
    stems = [r.path.stem for r in results]
    dup = {s for s in stems if stems.count(s) > 1}
    return [f"{s}-{hashlib.sha256(str(r.path.resolve()).encode()).hexdigest()[:8]}.json" if s in dup
            else f"{s}.json" for s, r in zip(stems, results)]


def write_outputs(out: Path, s: dict, results) -> list[Path]:
    """Every output file in one transaction (all or nothing)."""
    from .summary import effects_csv, plot, to_csv  # lazy: loaded when the command runs
    tx = Transaction(out)
    for name, r in zip(per_log_names(results), results):
        if r.json is not None:
            tx.stage(out / "logs" / name, r.json + "\n")
    tx.stage(out / "summary.json", json.dumps(s, indent=1, sort_keys=True) + "\n")
    tx.stage(out / "summary.csv", to_csv(s))
    tx.stage(out / "effects.csv", effects_csv(s))
    tx.stage(out / "summary.png", plot(s))
    return tx.commit()


def print_summary(s: dict, out: Path | None):
    c = s["counts"]
    print(f"{c['logs']} logs: {c['identified']} identified ({c['from_cache']} from the cache), "
          f"{c['failed']} failed, {c['outliers']} with outlying estimates"
          + (f", {c['with_unobservable']} with effects their channels cannot see" if c.get("with_unobservable") else ""))
    for outcome, n in s["outcomes"].items():
        print(f"  {outcome}: {n}")
    for row in s["logs"]:
        if row["outcome"] == "error":
            print(f"  {row['machine']:16s} error: {row['error']}")
            continue
        est = ", ".join(f"{k} = {v['value']:.5g} ± {(v['sigma'] or 0):.2g}" + (" OUTLIER" if v.get("outlier") else "")
                        for k, v in row["estimates"].items())
        print(f"  {row['machine']:16s} {row['outcome']}" + (f": {est}" if est else ""))
        for line in row.get("findings", []):
            print(f"  {'':16s}   {line}")
    for n, d in s["effects"].items():
        print(f"  fleet {n}: found in {d['found_in']}, median {d['median']:.5g}, MAD {d['mad']:.3g}, "
              f"5-95 % {d['q05']:.5g} .. {d['q95']:.5g}" + (f", outliers: {len(d['outliers'])}" if d["outliers"] else ""))
    if out is not None:
        print(f"summary: {out}/summary.json, summary.csv, effects.csv, summary.png; per log: {out}/logs/")


def add_parser(sub, add) -> None:
    """Register ``ssmm sweep`` (called from ssmm/cli.py's build_parser)."""
    s = add("sweep", cmd_sweep, "simulate a scenario over a grid or a seeded Monte-Carlo sample of model "
            "parameters and scenario settings, on Dask; key figures per run")
    s.add_argument("scenario", help=f"scenario name ({', '.join(available())}) or a .toml file")
    s.add_argument("--param", action="append", default=[], metavar="NAME=LO:HI:N",
                   help="grid axis (repeatable): a model parameter (payload, m1, ...), mu, damping, stiffness, "
                        "or slope, slope_y, speed [m/s]")
    s.add_argument("--sample", action="append", default=[], metavar="NAME=DIST",
                   help="Monte-Carlo axis (repeatable): uniform(LO,HI), normal(MEAN,SD) or loguniform(LO,HI)")
    s.add_argument("--samples", type=int, help="Monte-Carlo: number of runs M")
    s.add_argument("--seed", type=seed, default=0, help="Monte-Carlo seed (a whole number >= 0; default 0)")
    s.add_argument("--duration", type=float, help="simulated time per run [s] (default: the scenario's)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None,
                   help="Dask workers of the embedded LocalCluster (processes; default: the cores)")
    g.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler instead")
    add_timeout(s)
    s.add_argument("--json", action="store_true", help="print the sweep (nominal run and every run) as JSON")
    s.add_argument("--out", required=True, help="folder for runs.csv, sweep.json and the plots")


def cmd_sweep(args) -> int:
    from .sweep import check_axes, parse_param, parse_sample, runs, sweep  # lazy: loaded when the command runs
    check_workers(args.workers)
    check_timeout(args.connect_timeout)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f"--duration: must be a positive number of seconds, got {args.duration!r}")
    axes = [parse_param(p) for p in args.param] + [parse_sample(p) for p in args.sample]
    plan = runs(axes, args.samples, args.seed)
    scn = scenario_mod.load(args.scenario)
    size.check(scn, load_model(args.model), args.duration)      # each run's steps and log, before any
    check_axes(axes, Path(args.model), scn)
    res = sweep(str(scn.path), Path(args.model), plan, duration=args.duration,
                client=lambda: client(args.workers, args.scheduler, args.connect_timeout),
                progress=lambda total: Progress("sweep", total))
    names = [a.name for a in axes]
    doc = {"scenario": scn.name, "model": str(args.model), "duration": args.duration,
           "mode": "grid" if axes[0].kind == "grid" else "monte_carlo",
           "seed": None if axes[0].kind == "grid" else args.seed,
           "axes": [{"name": a.name, "kind": a.kind, "a": a.a, "b": a.b, "n": a.n} for a in axes], **res}
    write_sweep(Path(args.out), doc, names)
    failed = sum(1 for r in res["runs"] if r.get("error") or r.get("failed"))
    if args.json:
        print(json.dumps(doc, sort_keys=True, default=float))
    else:
        print(f"{len(plan)} runs of {scn.name} in {res['seconds']:.1f} s "
              f"({60 * len(plan) / max(res['seconds'], 1e-9):.1f} runs/min), {failed} failed; "
              f"table: {args.out}/runs.csv")
    return 0


def write_sweep(out: Path, doc: dict, names: list[str]) -> None:
    from .sweep_report import failure_plot, kpi_plot, table_csv, table_parquet  # lazy: loaded when the command runs
    tx = Transaction(out)
    tx.stage(out / "runs.csv", table_csv(doc["runs"], names))
    pq = table_parquet(doc["runs"], names)
    if pq is not None:
        tx.stage(out / "runs.parquet", pq)
    tx.stage(out / "sweep.json", json.dumps(doc, indent=1, sort_keys=True, default=float) + "\n")
    for n in names:
        tx.stage(out / f"kpi_vs_{n}.png", kpi_plot(doc["runs"], n, f"{doc['scenario']}: key figures vs {n}"))
    tx.stage(out / "failure.png", failure_plot(doc["runs"], names, f"{doc['scenario']}: failure region"))
    tx.commit()
