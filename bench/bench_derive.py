"""Cold-start derivation + emission + paper check, and the generated C's first use, timed in
fresh processes for this checkout and for a reference commit, in one run.

The target is at most 60 s on this 2-core machine.  For each version (``--before``, default
57a4e16: the last commit whose derivation ran on SymPy, before derive/emit moved to SymEngine;
then this checkout) it prints wall and CPU time of
  (a) the whole regeneration (derive, CSE, print three targets, paper check) into a temporary
      folder, with an empty cache,
  (b) the paper check alone,
  (c) the derivation of the expression graphs alone,
  (d) the first use of the C target: compiling the runtime's library (ssmm/backends.py: all
      but state_derivative_jacobian) and then the full one (the first call of the state Jacobian),
  (e) one call of state_derivative_jacobian in C (CPU, best of 5 x 2000 calls through ctypes),
each in a new interpreter (nothing cached), and the operation counts of a few functions.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEFORE = "57a4e16"
OPS = ("forward_dynamics", "mass_matrix", "state_derivative", "forward_dynamics_derivatives",
       "state_derivative_jacobian", "control_dynamics_jacobian")

# (d) and (e), run in the version's own tree on the set (a) wrote; prints one JSON line
FIRST_USE = r"""
import ctypes, json, resource, sys, time
import numpy as np
import ssmm

def timed(f):
    r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    out = f()
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return out, time.perf_counter() - t0, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)

out = sys.argv[1]
m, w1, c1 = timed(lambda: ssmm.load_model("cat262c", "c", generated=out))
fn, w2, c2 = timed(lambda: m._backend.function("state_derivative_jacobian"))
rng = np.random.default_rng(0)
ins = [rng.normal(size=n) for _, n in m.signatures["state_derivative_jacobian"][0]]
ins[0][3:7] /= np.linalg.norm(ins[0][3:7])
outs = [np.zeros(int(np.prod(s))) for _, s in m.signatures["state_derivative_jacobian"][1]]
P = ctypes.POINTER(ctypes.c_double)
args = [a.ctypes.data_as(P) for a in ins + outs]
best = float("inf")
for _ in range(5):                       # CPU time: the machine may be shared
    t = time.process_time()
    for _ in range(2000):
        fn(*args)
    best = min(best, (time.process_time() - t) / 2000)
print(json.dumps({"lib": [w1, c1], "full": [w2, c2], "call_us": best * 1e6}))
"""

OP_COUNTS = r"""
import json, re, sys
text = open(sys.argv[1] + "/README.md", encoding="utf-8").read()
print(json.dumps({m[0]: int(m[1]) for m in re.findall(r"^\| `(\w+)` \|.*\| (\d+) \|$", text, re.M)}))
"""


def timed(code: str, cwd: Path, cache: Path, *args: str) -> tuple[float, float, str]:
    """(wall s, CPU s of the process and its children, stdout) of python -c code in cwd,
    importing that tree's derive/ and ssmm/, with its own empty cache."""
    env = {**os.environ, "PYTHONPATH": str(cwd), "SSMM_CACHE": str(cache)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", code, *args], check=True, cwd=cwd, env=env,
                         stdout=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), res.stdout


def checkout(ref: str, into: Path) -> Path:
    """The tree of commit ref (git archive) in a folder."""
    into.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def measure(tree: Path, tmp: Path) -> dict:
    out = tmp / "generated"
    rows = {}
    rows["regenerate (derive + emit + paper check)"] = timed(
        f"from ssmm.cli import main; main(['regenerate', '--force', '--out', {str(out)!r}])", tree, tmp / "c1")[:2]
    rows["paper check alone"] = timed("from derive.paper import run_check; run_check()", tree, tmp / "c2")[:2]
    rows["derivation of the graphs alone"] = timed(
        "from derive.model import load_model; from derive.emit.functions import derive_functions; "
        "derive_functions(load_model())", tree, tmp / "c3")[:2]
    first = json.loads(timed(FIRST_USE, tree, tmp / "c4", str(out))[2].strip().splitlines()[-1])
    rows["C first use: library without the state Jacobian"] = tuple(first["lib"])
    rows["C first use: + state_derivative_jacobian"] = tuple(first["full"])
    ops = json.loads(timed(OP_COUNTS, tree, tmp / "c5", str(out))[2])
    return {"rows": rows, "call_us": first["call_us"], "ops": ops}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default=BEFORE, help=f"the reference commit (default {BEFORE}; '' for none)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        versions = []
        if args.before:
            versions.append((f"before ({args.before})", checkout(args.before, Path(d) / "before" / "tree"),
                             Path(d) / "before"))
        versions.append(("this checkout", ROOT, Path(d) / "now"))
        results = [(name, measure(tree, tmp)) for name, tree, tmp in versions]
    names = [n for n, _ in results]
    print(f"{'stage (wall s / cpu s)':50s}" + "".join(f"{n:>22s}" for n in names))
    for row in results[0][1]["rows"]:
        print(f"{row:50s}" + "".join(f"{r['rows'][row][0]:>12.1f}{r['rows'][row][1]:>10.1f}" for _, r in results))
    print(f"{'C state_derivative_jacobian call (us)':50s}" + "".join(f"{r['call_us']:>22.1f}" for _, r in results))
    for f in OPS:
        print(f"{'operations: ' + f:50s}" + "".join(f"{r['ops'].get(f, '-'):>22}" for _, r in results))
    print("target: cold-start derivation plus check <= 60 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
