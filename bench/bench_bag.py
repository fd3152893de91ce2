"""ROS 2 bags: export and import time of a 10-minute log at 100 Hz (60 000 rows, three topics:
180 000 messages), MCAP and sqlite3, against writing and reading the same log as CSV in the
same process (the reference).

    python bench/bench_bag.py [--minutes 10] [--rate 100]
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ssmm.bag.export import export_bag  # noqa: E402
from ssmm.bag.importer import import_bag  # noqa: E402
from ssmm.bag.topic_map import load_map  # noqa: E402
from ssmm.data.logs import IMU_COLUMNS, STATE_COLUMNS, read_log  # noqa: E402
from ssmm.sim.log import format_csv  # noqa: E402
from ssmm.io import write_atomic  # noqa: E402


def synthetic_log(minutes: float, rate: float) -> tuple[list, np.ndarray]:
    """A driving log's shape (curving path, rolling wheels, arm moving, noisy IMU): the
    numbers do not matter to the file formats, the row and column counts do."""
    rng = np.random.default_rng(0)
    t = np.round(np.arange(int(minutes * 60 * rate) + 1) / rate, 9)
    yaw = 0.3 * np.sin(0.05 * t)
    cols = {"t": t, "x": np.cumsum(np.cos(yaw)) / rate, "y": np.cumsum(np.sin(yaw)) / rate, "z": 0.65 + 0 * t,
            "qw": np.cos(yaw / 2), "qx": 0 * t, "qy": 0 * t, "qz": np.sin(yaw / 2),
            "wx": rng.normal(0, 0.01, t.size), "wy": rng.normal(0, 0.01, t.size), "wz": 0.015 * np.cos(0.05 * t),
            "vx": 1 + 0.2 * np.sin(0.1 * t), "vy": rng.normal(0, 0.01, t.size), "vz": rng.normal(0, 0.01, t.size)}
    for j in ("fl", "fr", "rl", "rr", "arm"):
        cols[f"q_{j}"] = 2.5 * t if j != "arm" else 0.3 * np.sin(0.2 * t)
        cols[f"dq_{j}"] = np.gradient(cols[f"q_{j}"], t)
        cols[f"tau_{j}"] = 1000 * np.sin(0.3 * t) + rng.normal(0, 5, t.size)
    for a, g in zip(IMU_COLUMNS, (0.0, 0.0, 9.81)):
        cols[a] = g + rng.normal(0, 0.05, t.size)
    names = STATE_COLUMNS + IMU_COLUMNS
    return names, np.column_stack([cols[c] for c in names])


def timed(f):
    t0 = time.perf_counter()
    out = f()
    return time.perf_counter() - t0, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=100.0)
    args = ap.parse_args(argv)
    names, table = synthetic_log(args.minutes, args.rate)
    tmp = Path(tempfile.mkdtemp(prefix="bench_bag."))
    try:
        csv = tmp / "log.csv"
        t_csv_write, _ = timed(lambda: write_atomic(csv, format_csv(names, table)))
        t_csv_read, _ = timed(lambda: read_log(csv))
        print(f"log: {table.shape[0]} rows x {table.shape[1]} columns ({args.minutes:g} min at {args.rate:g} Hz), "
              f"{3 * table.shape[0]} messages on 3 topics")
        print(f"reference: CSV write {t_csv_write:.2f} s, CSV read (ssmm.data.logs.read_log) {t_csv_read:.2f} s")
        print(f"{'storage':8s} {'export [s]':>10s} {'/ CSV write':>11s} {'import [s]':>10s} {'/ CSV read':>10s} "
              f"{'bag size [MB]':>13s}  round trip")
        tmap = load_map()
        for storage in ("mcap", "sqlite3"):
            bag = tmp / f"run_{storage}"
            t_exp, _ = timed(lambda: export_bag(csv, bag, storage))
            t_imp, back = timed(lambda: import_bag(bag, tmap))
            same = back.table.shape == table.shape and np.array_equal(back.table, table)
            size = sum(p.stat().st_size for p in bag.iterdir()) / 1e6
            print(f"{storage:8s} {t_exp:10.2f} {t_exp / t_csv_write:10.1f}x {t_imp:10.2f} {t_imp / t_csv_read:9.1f}x "
                  f"{size:13.1f}  {'exact' if same else 'DIFFERS'}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
