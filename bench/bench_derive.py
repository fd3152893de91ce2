"""Regeneration at the speed of an edit: the built-in model and a 16-DOF machine, before and
after, timed in fresh processes in one run.

For each model (the built-in CAT 262C at its own path, so the paper check runs where that
version runs it; models/examples/husky_ur5.toml, a skid-steer base with a UR5, 16 DOF) and each
version, one after the other for a model (``--before``, default 4648081: main before the targets
became folders and CasADi's text NumPy's spelled over, in a ``git worktree``; for a model file it
cannot read, ``--fallback``; then this checkout, copied) it prints wall and CPU time (the process
and its children) of
  (a) ``ssmm regenerate --force`` with an empty cache,
  (b) ``ssmm regenerate`` after a one-parameter edit of the model file (a mass, +1 %),
  (c) ``ssmm regenerate`` after a comment edit in derive/dynamics.py,
  (d) the first use of the C target with an empty cache: the runtime's library (all but
      state_derivative_jacobian) and then the state Jacobian's,
and, once, the paper check alone, the call time of the C state_derivative_jacobian (CPU, best
of 5 x 2000 calls through ctypes), and for this checkout the large Jacobian at three flag
levels (compile CPU, call time): the measurement behind ssmm/backends/compile.py's LARGE_CFLAGS.
The machine's load (1-minute average) before each model's measurement is printed with it: CPU
time on a shared 2-core machine grows with the load.  ``--repeat N`` measures each model N times,
the versions alternating, and prints each row's least CPU time (with that run's wall time): the
run least disturbed by the machine's other work.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEFORE = "4648081"
FALLBACK = "492934d"     # main before the SymEngine merge (SymPy engine): for a model file --before cannot read
MODELS = {"built-in": "models/cat262c.toml", "husky_ur5 (16 DOF)": "models/examples/husky_ur5.toml"}
TREE = ("derive", "ssmm", "templates", "models", "scenarios", "pyproject.toml")
TARGETS = {"built-in": ("cold regenerate <= 5 s CPU, after a mass edit <= 3 s, a comment edit derives nothing"),
           "husky_ur5 (16 DOF)": "regenerate <= 10 s CPU, first-use compile <= 15 s wall"}

# (d): the first use of the C backend on a generated set; prints one JSON line
FIRST_USE = r"""
import ctypes, json, resource, sys, time
import numpy as np
import ssmm

def timed(f):
    r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    out = f()
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return out, time.perf_counter() - t0, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)

out, name = sys.argv[1], sys.argv[2]
m, w1, c1 = timed(lambda: ssmm.load_model(name, "c", generated=out))
res = {"lib": [w1, c1]}
if "state_derivative_jacobian" in m.signatures:
    fn, w2, c2 = timed(lambda: m._backend.function("state_derivative_jacobian"))
    res["full"] = [w2, c2]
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
    res["call_us"] = best * 1e6
print(json.dumps(res))
"""

# the large Jacobian alone at a flag level: compile CPU and call time (this checkout's per-function objects)
FLAGS = r"""
import ctypes, json, resource, subprocess, sys, time
from pathlib import Path
import numpy as np
import ssmm
from ssmm.backends import function_object

out, name, flags = sys.argv[1], sys.argv[2], tuple(sys.argv[3].split())
src = Path(out) / "c" / f"ssmm_{name}.c"
r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
obj = function_object(src, "state_derivative_jacobian", flags)
r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
so = obj.with_suffix(".so")
subprocess.run(["cc", "-shared", str(obj), "-o", str(so), "-lm"], check=True)
lib = ctypes.CDLL(str(so))
fn = getattr(lib, f"ssmm_{name}_state_derivative_jacobian")
sig = ssmm.load_model(name, "numpy", generated=out).signatures["state_derivative_jacobian"]
rng = np.random.default_rng(0)
ins = [rng.normal(size=n) for _, n in sig[0]]
ins[0][3:7] /= np.linalg.norm(ins[0][3:7])
outs = [np.zeros(int(np.prod(s))) for _, s in sig[1]]
P = ctypes.POINTER(ctypes.c_double)
args = [a.ctypes.data_as(P) for a in ins + outs]
best = float("inf")
for _ in range(5):
    t = time.process_time()
    for _ in range(2000):
        fn(*args)
    best = min(best, (time.process_time() - t) / 2000)
print(json.dumps({"compile": (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), "call_us": best * 1e6}))
"""


def timed(argv: list[str], cwd: Path, cache: Path) -> tuple[float, float, str]:
    """(wall s, CPU s of the process and its children, stdout) of python argv in cwd,
    importing that tree's derive/ and ssmm/, with the cache folder given."""
    env = {**os.environ, "PYTHONPATH": str(cwd), "SSMM_CACHE": str(cache)}
    env.pop("PYTHONHASHSEED", None)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, *argv], check=True, cwd=cwd, env=env, stdout=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), res.stdout


def ssmm_cli(tree: Path, cache: Path, *args: str):
    return timed(["-c", f"import sys; from ssmm.cli import main; sys.exit(main({list(args)!r}))"], tree, cache)


def copy_tree(src: Path, into: Path) -> Path:
    """The parts of a checkout the commands run from, and the example machines of this checkout."""
    into.mkdir(parents=True)
    for name in TREE:
        p = src / name
        if p.is_dir():
            shutil.copytree(p, into / name)
        elif p.is_file():
            shutil.copy2(p, into / name)
    examples = ROOT / "models" / "examples"
    (into / "models" / "examples").mkdir(parents=True, exist_ok=True)
    for p in examples.glob("husky_ur5*"):
        dst = into / "models" / "examples" / p.name
        if not dst.exists():
            (shutil.copytree if p.is_dir() else shutil.copy2)(p, dst)
    return into


def worktree(ref: str, into: Path) -> Path:
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(into), ref], check=True)
    return into


def edit_mass(path: Path) -> None:
    """One parameter of the model file +1 %: the first `mass = <number>` (or the built-in's m6)."""
    text = path.read_text()
    pat = re.compile(r"^(m6 = )([0-9.]+)", re.M) if re.search(r"^m6 = ", text, re.M) else \
        re.compile(r"^(mass = )([0-9.]+)", re.M)
    path.write_text(pat.sub(lambda m: m.group(1) + repr(float(m.group(2)) * 1.01), text, count=1))


def measure(tree: Path, tmp: Path, model: str, flags: bool) -> dict:
    rows, notes = {}, {}
    gen, cache = tmp / "gen", tmp / "cache"
    mfile = tree / model
    wall, cpu, out = ssmm_cli(tree, cache, "regenerate", "--force", "--model", str(mfile), "--out", str(gen))
    rows["(a) cold regenerate"] = (wall, cpu)
    edit_mass(mfile)
    wall, cpu, out = ssmm_cli(tree, cache, "regenerate", "--model", str(mfile), "--out", str(gen))
    rows["(b) after a mass edit"] = (wall, cpu)
    dyn = tree / "derive" / "dynamics.py"
    dyn.write_text(dyn.read_text() + "# a comment (bench/bench_derive.py)\n")
    wall, cpu, out = ssmm_cli(tree, cache, "regenerate", "--model", str(mfile), "--out", str(gen))
    rows["(c) after a comment edit in derive/"] = (wall, cpu)
    notes["(c) after a comment edit in derive/"] = out.strip().splitlines()[0].split(": ", 1)[-1][:40] if out else ""
    name = json.loads(next(gen.glob("manifest_*.json")).read_text())["model"]
    first = json.loads(timed(["-c", FIRST_USE, str(gen), name], tree, tmp / "cache_c")[2].strip().splitlines()[-1])
    rows["(d) first use of C: the library"] = tuple(first["lib"])
    if "full" in first:
        rows["(d) first use of C: + state_derivative_jacobian"] = tuple(first["full"])
    out = {"rows": rows, "notes": notes, "call_us": first.get("call_us")}
    if flags and "full" in first:
        out["flags"] = {}
        for level in ("-O0", "-O1", "-O2"):
            out["flags"][level] = json.loads(timed(["-c", FLAGS, str(gen), name, level], tree,
                                                   tmp / f"cache_{level}")[2].strip().splitlines()[-1])
    return out


def least(old: dict | None, new: dict) -> dict:
    """Two measurements of one model and version as one: each row's run of least CPU time, the
    least call time; the first's flag levels and notes."""
    if old is None:
        return new
    rows = {k: min((v for v in (old["rows"].get(k), new["rows"].get(k)) if v), key=lambda v: v[1])
            for k in {**old["rows"], **new["rows"]}}
    calls = [c for c in (old.get("call_us"), new.get("call_us")) if c is not None]
    return {**old, "rows": {k: rows[k] for k in list(old["rows"]) + [k for k in new["rows"] if k not in old["rows"]]},
            "call_us": min(calls) if calls else None}


def paper_check(tree: Path, tmp: Path) -> tuple[float, float]:
    return timed(["-c", "from derive.paper import run_check; run_check()"], tree, tmp / "cache_paper")[:2]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default=BEFORE, help=f"the reference commit (default {BEFORE}; '' for none)")
    ap.add_argument("--fallback", default=FALLBACK, help=f"the reference for a model file --before cannot read "
                    f"(default {FALLBACK})")
    ap.add_argument("--models", default=",".join(MODELS), help="which of: " + ", ".join(MODELS))
    ap.add_argument("--no-flags", action="store_true", help="leave out the flag levels of the large Jacobian")
    ap.add_argument("--repeat", type=int, default=1, help="measurements of each model and version, alternating; "
                    "each row's least CPU time is printed (default 1)")
    args = ap.parse_args()
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        ap.error(f"--models: unknown {unknown} (known: {', '.join(MODELS)})")
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        versions, trees = [], []
        if args.before:
            versions.append(("before", worktree(args.before, d / "before")))
            trees.append(d / "before")
        versions.append(("this checkout", None))
        results, refs, loads = {}, {}, {}
        try:
            for model, rep in ((m, r) for m in models for r in range(max(args.repeat, 1))):
                for vname, wt in versions:
                    loads.setdefault((vname, model), []).append(os.getloadavg()[0])
                    for ref, src in ((args.before, wt), (args.fallback, None)):
                        if wt is not None and src is None:        # --before cannot read this model file
                            if not args.fallback:
                                break
                            if d / "fallback" not in trees:
                                trees.append(worktree(args.fallback, d / "fallback"))
                            src = d / "fallback"
                        tmp = d / f"{model.split()[0]}_{rep}_{ref if wt is not None else 'head'}"   # a fresh cache each
                        tree = copy_tree(src if src is not None else ROOT, tmp / "tree")
                        try:
                            got = measure(tree, tmp, MODELS[model], flags=wt is None and not args.no_flags and rep == 0)
                            results[(vname, model)] = least(results.get((vname, model)), got)
                            refs[(vname, model)] = ref if wt is not None else "HEAD"
                            break
                        except subprocess.CalledProcessError:
                            if wt is None:
                                raise
                        finally:
                            shutil.rmtree(tree, ignore_errors=True)
            for vname, wt in versions:
                results[(vname, "paper")] = paper_check(wt if wt is not None else ROOT, d)
        finally:
            for t in trees:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(t)])
    names = [v for v, _ in versions]
    print(f"{'(wall s / CPU s)':52s}" + "".join(f"{n:>24s}" for n in names))
    for model in models:
        if any((n, model) not in results for n in names):
            print(f"{model}: not measured ({', '.join(n for n in names if (n, model) not in results)} cannot read it)")
            continue
        print(f"{model}: target {TARGETS[model]}; before = {refs.get((names[0], model))}; load before each: "
              + ", ".join(f"{n} " + "/".join(f"{x:.1f}" for x in loads[(n, model)]) for n in names))
        rows = list(results[(names[-1], model)]["rows"])
        for r in results[(names[0], model)]["rows"]:
            if r not in rows:
                rows.append(r)
        for row in rows:
            cells = []
            for n in names:
                v = results[(n, model)]["rows"].get(row)
                cells.append(f"{v[0]:>12.1f}{v[1]:>10.1f}  " if v else f"{'-':>24s}")
            print(f"  {row:50s}" + "".join(cells))
        for row, note in results[(names[-1], model)]["notes"].items():
            print(f"  {row} (this checkout): {note}")
        call = [results[(n, model)].get("call_us") for n in names]
        if any(c is not None for c in call):
            print(f"  {'C state_derivative_jacobian call (us)':50s}" +
                  "".join(f"{c:>22.1f}  " if c is not None else f"{'-':>24s}" for c in call))
        fl = results[(names[-1], model)].get("flags")
        if fl:
            print("  state_derivative_jacobian alone (this checkout): " +
                  "; ".join(f"{k}: compile {v['compile']:.1f} s CPU, call {v['call_us']:.1f} us" for k, v in fl.items()))
    print(f"{'paper check alone (derive.paper.run_check)':52s}" +
          "".join(f"{results[(n, 'paper')][0]:>12.1f}{results[(n, 'paper')][1]:>10.1f}  " for n in names))
    return 0


if __name__ == "__main__":
    sys.exit(main())
