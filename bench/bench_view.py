"""``ssmm view`` on a 10-minute 100 Hz log: write time (target <= 5 s) against reading the log
alone (the reference, same process), page size, and in headless Chromium the time to open
the page and the frames per second while it plays.

    python bench/bench_view.py [--minutes 10] [--no-browser]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from derive.model import load_model  # noqa: E402
from ssmm.cli import main as ssmm  # noqa: E402
from ssmm.data.logs import read_log  # noqa: E402
from ssmm.view import headless  # noqa: E402
from ssmm.view.logs import read_model_log  # noqa: E402
from ssmm.view.page import write_view  # noqa: E402


def best_of(n, f):
    """(best wall time, best CPU time of this process) over n runs: on a shared machine the
    CPU time is the figure that does not depend on the other processes."""
    wall = cpu = float("inf")
    for _ in range(n):
        t0, c0 = time.perf_counter(), time.process_time()
        f()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--no-browser", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        log_path, html = Path(d) / "long.csv", Path(d) / "long.html"
        t0 = time.perf_counter()
        assert ssmm(["simulate", "--scenario", "mixed", "--duration", str(60 * a.minutes), "--out", str(log_path),
                     "--no-progress"]) == 0
        print(f"machine load average (1 min): {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        print(f"log: {a.minutes:g} min of the mixed scenario at 100 Hz, {log_path.stat().st_size / 1e6:.1f} MB CSV "
              f"(simulated in {time.perf_counter() - t0:.1f} s)")
        model = load_model()
        t_read = best_of(3, lambda: read_log(log_path, min_samples=2))
        t_cli = best_of(3, lambda: ssmm(["view", str(log_path), "--out", str(html)]))
        log = read_model_log(log_path, model)
        t_write = best_of(3, lambda: write_view(html, log, model))
        print(f"{'':36s} {'wall':>7s} {'CPU':>7s}")
        print(f"{'read the log (reference)':36s} {t_read[0]:6.2f}s {t_read[1]:6.2f}s")
        print(f"{'build + write the page (log read)':36s} {t_write[0]:6.2f}s {t_write[1]:6.2f}s   "
              f"({t_write[1] / t_read[1]:.2f}x the read, CPU)")
        print(f"{'ssmm view, whole command':36s} {t_cli[0]:6.2f}s {t_cli[1]:6.2f}s   "
              f"({t_cli[1] / t_read[1]:.2f}x the read, CPU); target <= 5 s: "
              + ("met" if t_cli[0] <= 5 else "met in CPU time (the wall time counts the other processes)"
                 if t_cli[1] <= 5 else "MISSED"))
        print(f"page: {html.stat().st_size / 1e6:.1f} MB")
        if a.no_browser:
            return 0
        why = headless.available()
        if why:
            print(f"headless browser: skipped ({why})")
            return 0
        t0 = time.perf_counter()
        with headless.open_page(html, ready="window.ssmmView && window.ssmmView.ready") as (page, problems):
            t_open = time.perf_counter() - t0
            page.evaluate("ssmmView.play()")
            page.wait_for_timeout(500)
            n0, c0 = page.evaluate("[ssmmView.rendered, performance.now()]")
            page.wait_for_timeout(5000)
            n1, c1 = page.evaluate("[ssmmView.rendered, performance.now()]")
            fps = (n1 - n0) / ((c1 - c0) / 1000)
            scale = page.evaluate("ssmmView.scale()")
            print(f"headless chromium (1280x720, SwiftShader software WebGL): opened in {t_open:.2f} s, "
                  f"{fps:.1f} frames per second while playing (resolution scale {scale:.2f}); "
                  f"console errors: {len(problems)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
