#!/usr/bin/env python3
"""Run the benchmarks (``make bench``) and write what they print to one file, with the commit,
the date and the machine: bench/results.md, the figures the docs quote (docs/benchmarks.md).

Each benchmark prints its own figures and ratios against a reference run in the same process;
this script only runs them one after the other (their output goes to the terminal too) and
records it.  A benchmark that fails is recorded with its exit status; the others still run,
and the exit status is then 1.  The file is written once, at the end, by rename (an interrupted
run leaves the previous results).

Usage: python bench/record.py [--quick] [--out FILE] [--only NAME ...]
  --quick  the benchmarks that have a short mode, in it (a check that the suite runs; its figures
           are noisier), the others left out
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results.md"

# (name, arguments of the full run, arguments of the quick run or None: left out by --quick)
BENCHES = (
    ("bench_derive.py", [], None),
    ("run_all.py", [], ["--quick"]),
    ("bench_derivatives.py", [], ["--seconds", "0.1", "--repeats", "1"]),
    ("bench_sim.py", ["--quick"], ["--quick", "--stages", "rhs", "rtf"]),
    ("bench_implicit.py", [], ["--quick"]),
    ("bench_engines.py", [], None),
    ("bench_identify.py", [], ["--minutes", "1", "--repeats", "1"]),
    ("bench_bag.py", [], ["--minutes", "1"]),
    ("bench_mpc.py", [], ["--quick"]),
    ("bench_mpc_qp.py", [], None),
    ("bench_acados.py", [], None),          # one line and exit 0 without make acados-venv
    ("bench_hostile.py", [], None),
    ("bench_runtime_params.py", [], None),
    ("bench_fleet.py", [], None),
)


def _run(cmd: list[str], cwd: Path) -> str:
    try:
        return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False).stdout.strip()
    except OSError:
        return ""


def commit(root: Path = ROOT) -> str:
    """The checkout's commit, and whether it has changes not committed."""
    sha = _run(["git", "rev-parse", "HEAD"], root) or "unknown (not a git checkout)"
    dirty = _run(["git", "status", "--porcelain", "--untracked-files=no"], root)
    return sha + (" with uncommitted changes" if dirty else "")


def machine() -> str:
    """CPU model, cores, memory, OS, Python and C compiler: what the figures depend on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        mem = f", {os.sysconf('SC_PAGE_SIZE') * os.sysconf('SC_PHYS_PAGES') / 2**30:.1f} GiB RAM"
    except (ValueError, OSError, AttributeError):
        mem = ""
    cc = _run([os.environ.get("CC", "cc"), "--version"], ROOT).splitlines()
    load = f", load average {os.getloadavg()[0]:.1f} at the start" if hasattr(os, "getloadavg") else ""
    return (f"{cpu}, {os.cpu_count()} cores{mem}{load}; {platform.system()} {platform.release()}; "
            f"Python {platform.python_version()}; {cc[0] if cc else 'no C compiler found'}")


def run_one(argv: list[str], cwd: Path) -> tuple[int, str, float]:
    """(exit status, what it printed on stdout, wall seconds); stdout is shown as it comes."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, text=True)
    lines = []
    for line in proc.stdout:
        sys.stdout.write(line)
        sys.stdout.flush()
        lines.append(line)
    return proc.wait(), "".join(lines).rstrip("\n"), time.perf_counter() - t0


def render(results: list[tuple], mode: str, sha: str, date: str, host: str) -> str:
    """The results file: a header (commit, date, machine, mode), then per benchmark its command,
    exit status, wall time and output."""
    out = ["# Benchmark results", "",
           "Written by `make bench` (bench/record.py); do not edit by hand. What each benchmark",
           "measures: docs/benchmarks.md.", "",
           f"- commit: {sha}", f"- date: {date}", f"- machine: {host}", f"- mode: {mode}", ""]
    for name, argv, status, text, wall in results:
        out += [f"## {name}", "", f"`{' '.join(['python', *argv[1:]])}`: exit status {status}, "
                f"{wall:.0f} s wall", "", "```text", text or "(no output)", "```", ""]
    return "\n".join(out)


def record(benches, out: Path, quick: bool = False, python: str = sys.executable, cwd: Path = ROOT) -> int:
    """Run ``benches`` ((name, full args, quick args) with name a script in bench/) and write
    ``out``; 1 when any failed."""
    sha = commit(cwd)
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    host = machine()
    results, failed = [], False
    for name, full, short in benches:
        args = short if quick else full
        if args is None:
            continue
        argv = [python, str(Path("bench") / name), *args]
        print(f"== {' '.join(argv[1:])}", flush=True)
        status, text, wall = run_one(argv, cwd)
        failed |= status != 0
        results.append((name, argv, status, text, wall))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(render(results, "quick" if quick else "full", sha, date, host), encoding="utf-8")
    os.replace(tmp, out)
    print(f"{out}: {len(results)} benchmark(s){', some failed' if failed else ''}")
    return 1 if failed else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the short mode of those that have one")
    ap.add_argument("--out", default=str(OUT), help=f"results file (default {OUT.relative_to(ROOT)})")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="only these benchmarks (e.g. run_all.py)")
    a = ap.parse_args(argv)
    names = [b[0] for b in BENCHES]
    for n in a.only or ():
        if n not in names:
            ap.error(f"--only: {n!r} is not a benchmark of make bench ({', '.join(names)})")
    benches = [b for b in BENCHES if not a.only or b[0] in a.only]
    return record(benches, Path(a.out), quick=a.quick)


if __name__ == "__main__":
    sys.exit(main())
