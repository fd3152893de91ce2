"""The hostile-input and fault sweep in one table (issue 30): the fuzz families and the fault
tests that CI runs, run here in one pytest process, scored per family.

Every case of these tests asserts what the issue counts: no traceback (one error line naming
the field, line or path), no hang (a bound on each case's time, or a signal's exit within a
second), no data-integrity fault (nothing written on a refusal, outputs all-old or all-new,
inputs never overwritten, no process left behind) and the right exit code.  A failing test is
counted against its family with its first assertion line.  The fuzz families' case counts
come from their own summary line (tests/test_fuzz_inputs.py ``stats``); every other test is
one case.

    python bench/bench_hostile.py [--families model,log,...] [--jobs 2]
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# family -> (test files (or file::test), what a case is)
FAMILIES = {
    "model files, scenarios, tasks, logs, options (fuzz)": (["tests/test_fuzz_inputs.py"],
                                                            "a mutated file or option value"),
    "bad input lines": (["tests/test_bad_input_lines.py"], "a malformed line of a user's file"),
    "run sizes and limits": (["tests/test_bounded.py"], "a run too large, a hostile value, a full disk"),
    "outputs over inputs": (["tests/test_cli_outputs.py"], "an --out/--report/--plot onto an input"),
    "caches": (["tests/test_cache.py"], "a corrupted or wrong-typed cache entry"),
    "signals": (["tests/test_signals.py"], "SIGINT/SIGTERM at the start, in the work, in the write"),
    "bags": (["tests/test_bag.py", "tests/test_bag_robot.py"], "a bag import, export or a broken bag"),
    "model validation": (["tests/test_model_validation.py"], "an invalid model file"),
}
FUZZ_LINE = re.compile(r"fuzz: (\d+) cases, (.*)")


def run(files: list[str], jobs: int) -> tuple[list, str]:
    """pytest's test cases (junit XML) and its output."""
    if not files:
        return [], ""
    with tempfile.TemporaryDirectory() as d:
        xml = Path(d) / "junit.xml"
        # -s: the fuzz families print their counts (only seen without workers)
        p = subprocess.run([sys.executable, "-m", "pytest", *files, "-n", str(jobs), "-s", "-p", "no:cacheprovider",
                            f"--junitxml={xml}", "-o", "junit_family=xunit2"], cwd=ROOT, capture_output=True, text=True)
        if not xml.exists():
            sys.exit(f"bench_hostile: pytest did not run ({p.returncode}): {p.stderr.strip()[-400:]}")
        return list(ET.parse(xml).getroot().iter("testcase")), p.stdout


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2, help="pytest-xdist workers")
    ap.add_argument("--families", help="comma-separated substrings of the family names (default all)")
    a = ap.parse_args(argv)
    fams = {k: v for k, v in FAMILIES.items()
            if not a.families or any(s.strip() and s.strip() in k for s in a.families.split(","))}
    files = [f for fs, _ in fams.values() for f in fs if (ROOT / f.split("::")[0]).exists()]
    fuzz_files = [f for f in files if "fuzz" in f]
    t0 = time.perf_counter()
    cases_f, out = run(fuzz_files, 0)
    cases_o, _ = run([f for f in files if f not in fuzz_files], a.jobs)
    wall = time.perf_counter() - t0
    testcases = cases_f + cases_o
    fuzz = FUZZ_LINE.search(out)
    rows, failures = [], []
    total_cases = total_failed = 0
    for fam, (fs, what) in fams.items():
        cases = [tc for tc in testcases
                 if any(tc.get("classname", "").replace(".", "/") + ".py" == f.split("::")[0] for f in fs)]
        failed = [tc for tc in cases if tc.find("failure") is not None or tc.find("error") is not None]
        skipped = sum(tc.find("skipped") is not None for tc in cases)
        n = len(cases) - skipped
        if fuzz and "fuzz" in fam:
            n = int(fuzz.group(1))          # the cases inside the fuzz tests
        rows.append((fam, what, n, len(failed), skipped))
        total_cases += n
        total_failed += len(failed)
        for tc in failed:
            el = tc.find("failure") if tc.find("failure") is not None else tc.find("error")
            first = (el.get("message") or "").strip().splitlines()[:1]
            failures.append(f"{tc.get('name')}: {first[0] if first else '?'}")
    print(f"hostile sweep: {total_cases} cases in {wall:.0f} s wall ({a.jobs} workers)")
    print("| family | a case is | cases | failed | skipped |")
    print("|---|---|---|---|---|")
    for fam, what, n, f, s in rows:
        print(f"| {fam} | {what} | {n} | {f} | {s} |")
    print(f"| total | | {total_cases} | {total_failed} | |")
    if fuzz:
        print(f"fuzz families: {fuzz.group(2)}")
    print("tracebacks, hangs, data-integrity faults, wrong exit codes: "
          + ("0 (every case passed its assertions)" if not total_failed else f"{total_failed} failing tests:"))
    for line in failures:
        print("  " + line)
    return 1 if total_failed else 0


if __name__ == "__main__":
    sys.exit(main())
