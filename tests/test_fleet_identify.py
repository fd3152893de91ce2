"""``ssmm identify LOG... | DIR`` on a Dask LocalCluster with 2 workers (ssmm/fleet).

Logs: 20-s straight runs of the simulator with sensor noise (seeds 1..3), one
synthetic log with rolling resistance (ssmm/data/synth.py, the effect the model
does not declare), and a broken CSV.  Each log's JSON must be the single-log
command's output byte for byte; the bad log is reported and the others finish;
a killed worker and a killed run are resumed with only the missing logs redone.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ssmm.cli import main
from ssmm.data import synth
from ssmm.fleet import identify_many as im
from ssmm.fleet.summary import robust_z, summary
from ssmm.data.log_format import sidecar_name

ROOT = Path(__file__).resolve().parents[1]
GOOD = ["m1", "m2", "m3", "rr"]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("fleet_logs")
    for k in (1, 2, 3):
        assert main(["simulate", "--scenario", "straight", "--duration", "20", "--sensor-noise",
                     "--seed", str(k), "--out", str(d / f"m{k}.csv"), "--no-progress"]) == 0
    synth.make_log(synth.Scenario(duration=20.0, effects={"rolling_resistance": {"f_rr": 0.03}}),
                   path=d / "rr.csv")
    meta = json.loads(sidecar_name(d / "rr.csv").read_text())
    sidecar_name(d / "rr.csv").write_text(json.dumps({**meta, "machine": "CAT-0042"}))
    (d / "bad.csv").write_text("t,q\n0,1\n")
    return d


@pytest.fixture(scope="module")
def kernels(logs, tmp_path_factory):
    """The residual's emitted kernels (ssmm/data/kernels.py) these logs' identifications
    use, made once: every fresh cache below starts with them, so that a run derives no
    kernel in each of its workers (~6 s each; the tests are of the results' cache)."""
    from derive.model import DEFAULT_MODEL
    from ssmm.data.identify import Settings
    root = tmp_path_factory.mktemp("kernel_cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SSMM_CACHE", str(root))
        assert all(r.json for r in im.identify_many([logs / "m1.csv", logs / "rr.csv"], DEFAULT_MODEL, Settings()))
    assert list((root / "kernels").glob("id_*.py"))
    return root / "kernels"


def _cache_with(kernels: Path, root: Path) -> Path:
    shutil.copytree(kernels, root / "kernels")
    return root


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch, kernels):
    root = _cache_with(kernels, tmp_path / "cache")
    monkeypatch.setenv("SSMM_CACHE", str(root))
    return root


def _single(log: Path, capsys) -> str:
    capsys.readouterr()
    assert main(["identify", str(log), "--json"]) == 0
    return capsys.readouterr().out


def test_distributed_equals_single_bad_log_reported(logs, fresh_cache, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["identify", str(logs), "--workers", "2", "--out", str(out), "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 1                                     # one log failed, the others finished
    by_name = {Path(row["log"]).stem: row for row in s["logs"]}
    assert set(by_name) == set(GOOD) | {"bad"}
    assert by_name["bad"]["outcome"] == "error" and "missing column" in by_name["bad"]["error"]
    assert s["counts"] == {"logs": 5, "identified": 4, "failed": 1, "from_cache": 0, "outliers": 0,
                           "with_unobservable": 0}
    assert by_name["rr"]["machine"] == "CAT-0042" and by_name["m1"]["machine"] == "m1"
    assert by_name["rr"]["effects"] == ["rolling_resistance"]
    f_rr = by_name["rr"]["estimates"]["rolling_resistance.f_rr"]
    assert abs(f_rr["value"] - 0.03) < 0.003 and f_rr["sigma"] > 0
    for name in GOOD:                                  # bit for bit the single-log command
        assert (out / "logs" / f"{name}.json").read_text() == _single(logs / f"{name}.csv", capsys)
    assert not (out / "logs" / "bad.json").exists()
    for f in ("summary.json", "summary.csv", "effects.csv", "summary.png"):
        assert (out / f).stat().st_size > 0
    csv_rows = (out / "summary.csv").read_text().splitlines()
    assert len(csv_rows) == 6 and "rolling_resistance.f_rr.sigma" in csv_rows[0]
    # a rerun takes every good log from the cache and retries the bad one
    rc = main(["identify", str(logs), "--workers", "2", "--json"])
    s2 = json.loads(capsys.readouterr().out)
    assert rc == 1 and s2["counts"]["from_cache"] == 4


def test_serial_equals_distributed(logs, fresh_cache, kernels, tmp_path):
    """The in-process path (the benchmark's reference) gives the same results."""
    from derive.model import DEFAULT_MODEL
    from ssmm.data.identify import Settings
    from ssmm.fleet.cluster import client
    paths = [logs / f"{n}.csv" for n in ("m1", "rr")]
    serial = im.identify_many(paths, DEFAULT_MODEL, Settings())
    os.environ["SSMM_CACHE"] = str(_cache_with(kernels, tmp_path / "other"))   # no result cached for the second run
    dist = im.identify_many(paths, DEFAULT_MODEL, Settings(), client=lambda: client(2))
    assert [r.json for r in serial] == [r.json for r in dist] and all(r.json for r in dist)
    assert not any(r.cached for r in dist)


def _entries(cache: Path) -> int:
    """Verified result entries (file and record: a kill between the two leaves one that is redone)."""
    from ssmm.cache import problem
    d = cache / "fleet" / "identify"
    return sum(1 for p in d.rglob("*.json") if not p.name.startswith(".") and problem(p) is None) if d.is_dir() else 0


def _worker_pids(pid: int) -> list[int]:
    """The Dask workers under the run `pid`: the children of its fork server (ssmm/fleet/cluster.py)."""
    import psutil
    out = []
    for c in psutil.Process(pid).children(recursive=True):
        try:
            parent = " ".join(c.parent().cmdline())
        except (psutil.Error, AttributeError):
            continue
        if "forkserver" in parent:
            out.append(c.pid)
    return out


def _start(args, cache: Path):
    env = {**os.environ, "SSMM_CACHE": str(cache)}
    return subprocess.Popen([sys.executable, "-m", "ssmm.cli", "identify", *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for(cond, proc, timeout=240.0):
    t0 = time.monotonic()
    while not cond():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "timed out"
        time.sleep(0.05)


def test_resume_after_killed_worker_and_killed_run(logs, fresh_cache):
    good = [str(logs / f"{n}.csv") for n in GOOD]
    # a worker killed mid-run: the scheduler moves its log to a live worker, every log finishes
    p = _start([*good, "--workers", "2", "--json"], fresh_cache)
    try:
        _wait_for(lambda: _entries(fresh_cache) >= 1 and len(_worker_pids(p.pid)) == 2, p)
        os.kill(_worker_pids(p.pid)[0], signal.SIGKILL)
        out, err = p.communicate(timeout=300)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 0, err
    s = json.loads(out)
    assert s["counts"]["identified"] == 4 and s["counts"]["failed"] == 0
    # the whole run killed after its first result: the rerun redoes only the missing logs
    for f in (fresh_cache / "fleet").rglob("*"):
        if f.is_file():
            f.unlink()
    p = _start([*good, "--workers", "2", "--json"], fresh_cache)
    try:
        _wait_for(lambda: _entries(fresh_cache) >= 1, p)
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    kept = _entries(fresh_cache)
    assert 1 <= kept < 4
    p = _start([*good, "--workers", "2", "--json"], fresh_cache)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    s2 = json.loads(out)
    assert s2["counts"]["from_cache"] == kept and s2["counts"]["identified"] == 4
    assert [r["outcome"] for r in s2["logs"]] == [r["outcome"] for r in s["logs"]]
    assert [r["estimates"] for r in s2["logs"]] == [r["estimates"] for r in s["logs"]]


def test_robust_outliers():
    """The modified z-score flags the one machine far from the fleet, not the others."""
    rows = []
    values = [0.030, 0.031, 0.029, 0.0305, 0.0295, 0.030, 0.060]
    for k, v in enumerate(values):
        res = {"outcome": "effect_found", "effects": [{"id": "rolling_resistance", "parameters": {"f_rr": v},
                                                       "uncertainty": {"f_rr": 0.001}}],
               "rmse_before": {}, "rmse_after": {}, "left_out": {}}
        rows.append(im.LogResult(Path(f"m{k}.csv"), f"m{k}", "", json=json.dumps(res)))
    s = summary(rows)
    d = s["effects"]["rolling_resistance.f_rr"]
    assert d["outliers"] == ["m6.csv"] and d["found_in"] == 7 and d["median"] == 0.030
    assert s["counts"]["outliers"] == 1
    z = robust_z(values)
    assert abs(z[-1]) > 3.5 and np.all(np.abs(z[:-1]) < 3.5)
    assert np.all(robust_z([1.0, 1.0, 1.0]) == 0)


def test_unchecked_is_not_clean_in_the_fleet_summary(capsys):
    """A log whose left-out channels hide effects is counted apart, named per log with its
    findings, in the CSV and the printed summary."""
    from ssmm.fleet.cli import print_summary
    from ssmm.fleet.summary import to_csv
    clean = {"outcome": "no_significant_effect", "effects": [], "rmse_before": {}, "rmse_after": {}, "left_out": {}}
    paper = dict(clean, outcome="inconclusive", left_out={"traction": "polygon rims"},
                 unobservable={"rolling_resistance": ["traction", "lateral"], "ground_slope": ["contact_height"]})
    rows = [im.LogResult(Path("a.csv"), "a", "", json=json.dumps(clean)),
            im.LogResult(Path("p.csv"), "p", "", json=json.dumps(paper))]
    s = summary(rows)
    assert s["outcomes"] == {"inconclusive": 1, "no_significant_effect": 1}
    assert s["counts"]["with_unobservable"] == 1
    a, p = s["logs"]
    assert a["unobservable"] == {} and a["findings"] == []
    assert set(p["unobservable"]) == {"rolling_resistance", "ground_slope"}
    assert p["findings"] == ["not checked: ground_slope, rolling_resistance (they show only in contact_height, "
                             "lateral, traction, left out)"]
    assert to_csv(s).splitlines()[2].startswith("p.csv,p,inconclusive,,ground_slope;rolling_resistance,")
    print_summary(s, None)
    text = capsys.readouterr().out
    assert "1 with effects their channels cannot see" in text and "not checked: ground_slope" in text


@pytest.mark.parametrize("argv, message", [
    (["{empty}", "--workers", "2"], "no logs (*.csv) in this folder"),
    (["{logs}/nope.csv", "{logs}/m1.csv"], "no such log file or folder"),
    (["{logs}", "--workers", "0"], "--workers: must be a whole number >= 1"),
    (["{logs}", "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"], "--scheduler: tcp://127.0.0.1:9"),
    (["{logs}", "--connect-timeout", "0"], "--connect-timeout: must be a positive number"),
    (["{logs}", "{logs}/m1.csv", "--apply"], "--apply/--report: one log at a time"),
])
def test_bad_input_one_line_exit_2_nothing_written(argv, message, logs, fresh_cache, tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "notes.txt").write_text("no logs here\n")
    out = tmp_path / "out"
    argv = [a.format(logs=logs, empty=empty) for a in argv]
    capsys.readouterr()
    assert main(["identify", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ssmm: error: ") and message in err[0], err
    assert not out.exists()
