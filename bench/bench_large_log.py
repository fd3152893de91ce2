#!/usr/bin/env python3
"""A large log: ``ssmm identify`` and ``ssmm residual`` on a 48-minute 100 Hz log (~200 MB), before
and after, in fresh processes in one run.  Target (issue 30): identify <= 60 s wall and <= 500 MB
peak memory on the 2-core machine.

The log is the issue's: ``ssmm simulate --scenario mixed --duration 2881`` (288 101 rows, the
simulator's columns), made once by this checkout and kept in the temporary folder
(``$TMPDIR/ssmm-bench-large/``, with a 60-s one for the warm-up).  For each version —
``--before`` (default 7e7b041, main before the fourth pass of issue 30's memory work: the
signals a window of rows at a time, the noise floor's and residual's channels from windows, the
design letting go what no candidate left reads; 0cafdf9 before the third: the nonlinear fits
first, the shift a column at a time, block sums and statistics of a channel's own columns,
smaller row chunks; 4ac21a3 before the streaming reader and the second pass; 96f3be3 before the
first; in a temporary ``git worktree``) and this
checkout — each command runs in its own process (the tree's ssmm/ and derive/ on PYTHONPATH)
after one untimed warm-up on the 60-s log (the derived kernels compiled into the cache);
printed: wall time, CPU time (user + system) and peak resident memory (``ru_maxrss`` of that
child alone, os.wait4), the ratios after / before, and whether the two versions print the same
JSON answer (the tree's path in it aside).

``--phases``: instead, this checkout's identify once more in a fresh process with a thread
sampling its resident memory every 5 ms, printed per phase (the noise floor, the signals, the
nonlinear fits, the candidates' columns, the block statistics, the decision, the bias checks; the
sampler's own few tens of MB included): where the peak is.

Usage: python bench/bench_large_log.py [--duration S | --log FILE] [--before REF] [--only after] [--phases] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEFORE = "7e7b041"
TARGET = {"wall": 60.0, "rss_mb": 500.0}
COMMANDS = {"identify": ["identify", "{log}", "--json"], "residual": ["residual", "{log}", "--json"]}


def make_log(duration: float) -> Path:
    """The benchmark's log of `duration` s (simulated by this checkout once, then kept)."""
    folder = Path(tempfile.gettempdir()) / "ssmm-bench-large"
    path = folder / f"mixed_{duration:g}s.csv"
    if not path.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{path.stem}.{os.getpid()}.csv"
        r = run(ROOT, ["simulate", "--scenario", "mixed", "--duration", f"{duration:g}", "--out", str(tmp),
                       "--no-progress"])
        if r["rc"] != 0:
            sys.exit(f"bench_large_log.py: simulating the log failed (exit {r['rc']})")
        os.replace(tmp, path)
    return path


def run(tree: Path, argv: list[str]) -> dict:
    """wall s, CPU s and peak RSS (MB) of ``ssmm argv`` in a fresh process importing `tree`."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    code = f"import sys; from ssmm.cli import main; sys.exit(main({argv!r}))"
    with tempfile.TemporaryFile() as out:
        t0 = time.perf_counter()
        p = subprocess.Popen([sys.executable, "-c", code], cwd=tree, env=env, stdout=out,
                             stderr=subprocess.DEVNULL)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        text = out.read().decode().replace(str(tree), "<tree>")     # (a path in the answer: the tree's)
    return {"wall": wall, "cpu": ru.ru_utime + ru.ru_stime, "rss_mb": ru.ru_maxrss / 1024.0,
            "rc": p.returncode, "out": text}


# (module, attribute, phase): the functions whose calls make a phase (methods as "Class.method")
PHASES = (("ssmm.data.identify.candidates", "noisy_channels", "noise floor"),
          ("ssmm.data.identify.candidates", "prepare", "signals"),
          ("ssmm.data.identify.fit", "Design.fit_nonlinear", "nonlinear fits"),
          ("ssmm.data.identify.fit", "Design.add", "candidates' columns"),
          ("ssmm.data.identify.fit", "Design.finalize", "block statistics"),
          ("ssmm.data.identify", "decide", "decision"),
          ("ssmm.data.identify", "window_checks", "bias checks"))
PHASE_CODE = """
import importlib, json, sys, threading, time
phase, peak, stop = ["reading, imports, rest"], {}, []
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 1e6
def sample():
    while not stop:
        peak[phase[-1]] = max(peak.get(phase[-1], 0.0), rss())
        time.sleep(0.005)
def wrap(owner, name, label):
    f = getattr(owner, name)
    def g(*a, **k):
        phase.append(label)
        try:
            return f(*a, **k)
        finally:
            phase.pop()
    setattr(owner, name, g)
for mod, attr, label in PHASES:
    owner = importlib.import_module(mod)
    *cls, name = attr.split(".")
    wrap(getattr(owner, cls[0]) if cls else owner, name, label)
threading.Thread(target=sample, daemon=True).start()
from ssmm.cli import main
try:
    main(ARGV)
finally:
    stop.append(1)
    time.sleep(0.02)
    print(json.dumps(peak), file=sys.stderr)
"""


def phases(tree: Path, log: Path) -> dict:
    """{phase: peak resident MB} of identify on the log (PHASE_CODE in a fresh process)."""
    code = PHASE_CODE.replace("PHASES", repr(PHASES)).replace("ARGV", repr(["identify", str(log), "--json"]))
    r = subprocess.run([sys.executable, "-c", code], cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)},
                       capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"bench_large_log.py: identify --phases failed (exit {r.returncode}): {r.stderr.strip()[-300:]}")
    return json.loads(r.stderr.strip().splitlines()[-1])


def measure(tree: Path, log: Path, warm: Path) -> dict:
    res = {}
    for name, argv in COMMANDS.items():
        run(tree, [a.format(log=warm) for a in argv])                  # warm-up: kernels compiled
        res[name] = run(tree, [a.format(log=log) for a in argv])
        r = res[name]
        print(f"  {name:9s} {r['wall']:7.1f} s wall {r['cpu']:7.1f} s CPU {r['rss_mb']:7.0f} MB peak"
              f"  (exit {r['rc']})", flush=True)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=2881.0, help="seconds of log (default 2881)")
    ap.add_argument("--log", help="this log instead of the simulated one (e.g. a synthetic log with an effect)")
    ap.add_argument("--before", default=BEFORE, help=f"the reference commit (default {BEFORE})")
    ap.add_argument("--only", choices=("after",), help="measure this checkout alone")
    ap.add_argument("--phases", action="store_true", help="this checkout's identify: peak memory per phase")
    ap.add_argument("--json", help="write the figures to this file")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    log, warm = Path(a.log) if a.log else make_log(a.duration), make_log(60.0)
    print(f"log: {log} ({log.stat().st_size / 1e6:.0f} MB, {sum(1 for _ in open(log)) - 1} rows; "
          f"{time.perf_counter() - t0:.0f} s to simulate or find in the cache)", flush=True)
    if a.phases:
        run(ROOT, ["identify", str(warm), "--json"])                   # warm-up: kernels compiled
        peak = phases(ROOT, log)
        for name, mb in peak.items():
            print(f"  {name:24s} {mb:7.0f} MB peak")
        if a.json:
            Path(a.json).write_text(json.dumps(peak, indent=2) + "\n")
        return 0
    figures = {}
    with tempfile.TemporaryDirectory() as d:
        versions = [] if a.only else [("before", Path(d) / "before")]
        if versions:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(versions[0][1]),
                            a.before], check=True)
        versions.append(("after", ROOT))
        try:
            for name, tree in versions:
                print(f"{name} ({tree if name == 'after' else a.before}):", flush=True)
                figures[name] = measure(tree, log, warm)
        finally:
            if not a.only:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(versions[0][1])])
    after = figures["after"]
    if "before" in figures:
        print("after / before:")
        for c in COMMANDS:
            b, f = figures["before"][c], after[c]
            same = "same answer" if b["out"] == f["out"] else "ANSWERS DIFFER"
            print(f"  {c:9s} wall x{f['wall'] / b['wall']:.2f}  CPU x{f['cpu'] / b['cpu']:.2f}  "
                  f"peak x{f['rss_mb'] / b['rss_mb']:.2f}  ({same})")
    i = after["identify"]
    ok = i["wall"] <= TARGET["wall"] and i["rss_mb"] <= TARGET["rss_mb"]
    print(f"target: identify <= {TARGET['wall']:g} s wall, <= {TARGET['rss_mb']:g} MB peak: "
          f"{i['wall']:.1f} s, {i['rss_mb']:.0f} MB -> {'PASS' if ok else 'FAIL'}")
    if a.json:
        Path(a.json).write_text(json.dumps({v: {c: {k: x for k, x in r.items() if k != "out"} for c, r in f.items()}
                                            for v, f in figures.items()}, indent=2) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
