"""Cold-start derivation + emission + paper check, timed in fresh processes.

The target is at most 60 s on this 2-core machine.  Prints wall and CPU time
of (a) the whole regeneration (derive, CSE, print three targets, paper check)
into a temporary folder, (b) the paper check alone, (c) the derivation of the
expression graphs alone, each in a new interpreter (nothing cached).
"""
from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def timed(code: str) -> tuple[float, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    with tempfile.TemporaryDirectory() as d:
        rows = [
            ("regenerate (derive + emit + paper check)",
             f"from ssmm.cli import main; main(['regenerate', '--force', '--out', {str(Path(d) / 'g')!r}])"),
            ("paper check alone", "from derive.paper import run_check; run_check()"),
            ("derivation of the graphs alone",
             "from derive.model import load_model; from derive.emit.functions import derive_functions; "
             "derive_functions(load_model())"),
        ]
        print(f"{'stage':45s} {'wall s':>8s} {'cpu s':>8s}")
        for name, code in rows:
            wall, cpu = timed(code)
            print(f"{name:45s} {wall:8.1f} {cpu:8.1f}")
    print("target: cold-start derivation plus check <= 60 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
