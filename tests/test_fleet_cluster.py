"""A fleet's own Dask cluster (ssmm/fleet/cluster.py): its resource tracker started with its
standard error on /dev/null and stopped so that a lock made afterwards (a thread of Dask's, in a
process ended by a Ctrl-C) starts no second tracker that would outlive it; its scheduler on no
fixed port, so that two fleets at once say nothing of each other."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r"""
import multiprocessing, os, sys, psutil
from multiprocessing import resource_tracker
from ssmm.fleet import cluster
cluster._start_quiet_tracker()
tracker = resource_tracker._resource_tracker
first = tracker._pid
print("stderr", os.readlink(f"/proc/{first}/fd/2"))
lock = multiprocessing.get_context("spawn").Lock()      # registered with the tracker
cluster._stop_tracker(tracker)
print("first alive", psutil.pid_exists(first) and psutil.Process(first).status() != psutil.STATUS_ZOMBIE)
late = multiprocessing.get_context("spawn").Lock()      # as a Dask thread might, after the stop
kids = [k for k in psutil.Process().children() if "resource_tracker" in " ".join(k.cmdline())]
print("trackers after", len(kids))
sys.stdout.flush()
os._exit(0)
"""


def test_the_tracker_is_quiet_and_not_restarted_after_its_stop(tmp_path):
    r = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    lines = dict(line.split(" ", 1) if not line.startswith(("first", "trackers")) else line.rsplit(" ", 1)
                 for line in r.stdout.splitlines())
    assert lines["stderr"] == "/dev/null"
    assert lines["first alive"] == "False"
    assert lines["trackers after"] == "0"
    assert "leaked" not in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_two_fleets_at_once_say_nothing_of_each_other(tmp_path):
    """The port a first cluster's scheduler would hold (Dask's default 8787) taken: a sweep
    runs with nothing but its progress on stderr."""
    with socket.socket() as held:
        held.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            held.bind(("127.0.0.1", 8787))
        except OSError:          # held already (another cluster on this machine): the same case
            pass
        else:
            held.listen()
        r = subprocess.run([sys.executable, "-m", "ssmm.cli", "sweep", "rest", "--param", "payload=0:600:2",
                            "--duration", "0.2", "--workers", "1", "--out", str(tmp_path / "s")],
                           cwd=ROOT, capture_output=True, text=True, timeout=300,
                           env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr
    assert [line for line in r.stderr.splitlines() if line.strip() and not line.startswith("sweep [")] == [], r.stderr
