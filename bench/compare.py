#!/usr/bin/env python3
"""Before and after a change, in one run: the quick benchmarks of ``make bench`` on an earlier
commit and on this checkout, alternated, their printed figures paired line by line.

A refactoring should leave every figure within noise (issue 32: "every benchmark within noise,
before/after in one run").  Each benchmark runs in its own tree — the earlier commit in a
temporary ``git worktree``, this checkout as it is — with that tree's ssmm/ and derive/ on
PYTHONPATH, ``--rounds`` times each, before and after in turn (so a load that changes over the
run weighs on both alike).  A line is paired with the other tree's line of the same *shape*
(the text with its numbers taken out); for each pair the numbers are printed side by side with
the ratio after / before of the medians over the rounds.  Lines whose shapes differ are
listed apart: a benchmark that now prints something else is shown, not hidden.

Usage: python bench/compare.py [--before REF] [--rounds N] [--only NAME ...] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from record import BENCHES  # noqa: E402  (the benchmarks of make bench and their quick modes)

NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def shape(line: str) -> str:
    """The line with its numbers replaced by #: what pairs it with the other tree's line."""
    return NUMBER.sub("#", line.strip())


def numbers(line: str) -> list[float]:
    return [float(x) for x in NUMBER.findall(line)]


def run_bench(tree: Path, name: str, args: list[str]) -> tuple[int, list[str]]:
    """(exit status, printed lines) of bench/NAME run in `tree` with its own packages (the
    tree's path in them written <tree>, so that the two trees' lines pair)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    r = subprocess.run([sys.executable, str(Path("bench") / name), *args], cwd=tree, env=env,
                       capture_output=True, text=True)
    return r.returncode, [line.replace(str(tree), "<tree>") for line in r.stdout.splitlines() if line.strip()]


def keyed(lines: list[str]) -> dict:
    """{(shape, k): line} for the k-th line of each shape, in the printed order."""
    seen, out = {}, {}
    for line in lines:
        s = shape(line)
        seen[s] = seen.get(s, 0) + 1
        out[(s, seen[s])] = line.strip()
    return out


def pair(before: list[list[str]], after: list[list[str]]) -> tuple[list[dict], list[str], list[str]]:
    """Pair the rounds' lines by shape; (pairs with the per-number medians over the rounds,
    shapes printed only before, shapes printed only after)."""
    b_rounds, a_rounds = [keyed(r) for r in before], [keyed(r) for r in after]
    first_b, first_a = b_rounds[0], a_rounds[0]
    pairs = []
    for key, line in first_b.items():
        if key not in first_a:
            continue
        bs = [numbers(r[key]) for r in b_rounds if key in r]
        as_ = [numbers(r[key]) for r in a_rounds if key in r]
        width = min(len(x) for x in bs + as_)
        if width:
            pairs.append({"line": line,
                          "before": [statistics.median(x[i] for x in bs) for i in range(width)],
                          "after": [statistics.median(x[i] for x in as_) for i in range(width)]})
    return (pairs, [k[0] for k in first_b if k not in first_a], [k[0] for k in first_a if k not in first_b])


def ratio(b: float, a: float) -> str:
    return f"{a / b:.2f}" if b not in (0.0, -0.0) and abs(b) > 1e-300 else "-"


def report(name: str, pairs: list[dict], only_b: list[str], only_a: list[str]) -> str:
    out = [f"== {name}"]
    for p in pairs:
        if p["before"] == p["after"]:
            continue                        # a line whose figures did not move (a header, a count)
        cells = ", ".join(f"{b:g} -> {a:g} ({ratio(b, a)})" for b, a in zip(p["before"], p["after"]))
        out.append(f"  {p['line'][:90]}\n      {cells}")
    unchanged = sum(p["before"] == p["after"] for p in pairs)
    out.append(f"  {len(pairs)} lines paired, {unchanged} with the same figures")
    out += [f"  only before: {s[:100]}" for s in only_b] + [f"  only after:  {s[:100]}" for s in only_a]
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default="HEAD~1", help="the earlier commit (default HEAD~1)")
    ap.add_argument("--rounds", type=int, default=2, help="runs of each benchmark in each tree (default 2)")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="only these benchmarks (e.g. bench_sim.py)")
    ap.add_argument("--json", help="write the pairs to this file")
    a = ap.parse_args(argv)
    if a.rounds < 1:
        ap.error(f"--rounds: must be >= 1, got {a.rounds}")
    names = [b[0] for b in BENCHES if b[2] is not None]
    for n in a.only or ():
        if n not in names:
            ap.error(f"--only: {n!r} is not a benchmark with a quick mode ({', '.join(names)})")
    sha = subprocess.run(["git", "rev-parse", "--verify", f"{a.before}^{{commit}}"], cwd=ROOT,
                         capture_output=True, text=True)
    if sha.returncode != 0:
        ap.error(f"--before: {a.before!r} is not a commit of this repository")
    doc, failed = {}, False
    with tempfile.TemporaryDirectory(prefix="ssmm-compare-") as tmp:
        before = Path(tmp) / "before"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(before), sha.stdout.strip()],
                       cwd=ROOT, check=True)
        try:
            for name, _, quick in BENCHES:
                if quick is None or (a.only and name not in a.only):
                    continue
                rounds = {"before": [], "after": []}
                for _ in range(a.rounds):
                    for label, tree in (("before", before), ("after", ROOT)):
                        status, lines = run_bench(tree, name, quick)
                        if status != 0:
                            failed = True
                            lines = [f"(exit status {status})", *lines]
                        rounds[label].append(lines)
                pairs, only_b, only_a = pair(rounds["before"], rounds["after"])
                print(report(name, pairs, only_b, only_a), flush=True)
                doc[name] = {"pairs": pairs, "only_before": only_b, "only_after": only_a}
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(before)], cwd=ROOT, check=False)
    print(f"before = {sha.stdout.strip()[:12]}, after = this checkout; {a.rounds} round(s) each, alternated; "
          f"load average {os.getloadavg()[0]:.1f} at the end")
    if a.json:
        tmp = Path(a.json).with_name(f".{Path(a.json).name}.tmp")
        tmp.write_text(json.dumps(doc, indent=1))
        os.replace(tmp, a.json)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
