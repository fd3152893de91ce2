"""Every run has a size before it starts (ssmm/limits.py): steps, runs, bootstrap
replicates, workers and memory above a limit are refused in one line naming the option,
its value, the estimate and the variable that raises the limit, exit 2, nothing written.
And the other hostile inputs of issue 30: negative seeds, a window shorter than the
filter, NMPC tasks that contradict themselves, a sidecar payload of 1e308, writes over an
input by any name, a full disk, a report folder that fails half-way."""
from __future__ import annotations

import errno
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

from ssmm import transaction
from ssmm.data.log_format import sidecar_name
from tests.test_cli_outputs import run

ROOT = Path(__file__).resolve().parents[1]




def scenario(tmp_path, name="s", **fields) -> Path:
    """scenarios/rest.toml with top-level fields replaced."""
    text = (ROOT / "scenarios" / "rest.toml").read_text()
    for k, v in fields.items():
        lines = [f"{k} = {v}" if line.startswith(f"{k} = ") else line for line in text.splitlines()]
        text = "\n".join(lines) + "\n"
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


def refused(rc, err, *words):
    assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    p = tmp_path_factory.mktemp("b") / "rest.csv"
    assert run(["simulate", "--scenario", "rest", "--duration", "2", "--out", p, "--no-progress"])[0] == 0
    return p


# --- sizes -----------------------------------------------------------------------------------
@pytest.mark.parametrize("fields, extra, words", [
    ({"dt": "1e-12"}, [], ["dt: 1e-12 s", "1e+09 integration steps per control period", "SSMM_MAX_STEPS_PER_PERIOD"]),
    ({"duration": "1e9"}, [], ["duration: 1e+09 s", "4e+12 integration steps", "SSMM_MAX_STEPS"]),
    ({}, ["--duration", "1e9"], ["--duration: 1e+09 s", "integration steps", "SSMM_MAX_STEPS"]),
    ({}, ["--dt", "1e-9"], ["--dt: 1e-09 s", "per control period", "SSMM_MAX_STEPS_PER_PERIOD"]),
    ({"log_rate": "1e-9"}, [], ["log_rate: 1e-09 Hz", "longer than the run", "t = 0 only"]),
    ({"duration": "5e4", "dt": "1e-3", "log_rate": "1000.0"}, [], ["of log in memory", "SSMM_MAX_MEMORY"]),
])
def test_a_simulation_too_large_is_refused_before_it_starts(tmp_path, fields, extra, words):
    out = tmp_path / "o.csv"
    rc, _, err = run(["simulate", "--scenario", scenario(tmp_path, **fields), "--out", out, "--no-progress", *extra])
    refused(rc, err, *words)
    assert list(tmp_path.iterdir()) == [tmp_path / "s.toml"]


def test_a_limit_is_raised_by_its_variable_and_a_bad_value_is_named(tmp_path, monkeypatch):
    out = tmp_path / "o.csv"
    monkeypatch.setenv("SSMM_MAX_STEPS", "100")
    rc, _, err = run(["simulate", "--scenario", "rest", "--duration", "0.05", "--out", out, "--no-progress"])
    refused(rc, err, "integration steps", "above the limit 100", "SSMM_MAX_STEPS")
    monkeypatch.setenv("SSMM_MAX_STEPS", "lots")
    refused(*run(["simulate", "--scenario", "rest", "--duration", "0.05", "--out", out, "--no-progress"])[::2],
            "SSMM_MAX_STEPS: expected a positive number, got 'lots'")
    monkeypatch.setenv("SSMM_MAX_STEPS", "1e9")
    assert run(["simulate", "--scenario", "rest", "--duration", "0.05", "--out", out, "--no-progress"])[0] == 0
    assert out.is_file()


@pytest.mark.parametrize("argv, words", [
    (["identify", "{log}", "--bootstrap", "100000000"], ["--bootstrap: 100000000", "1e+08 bootstrap replicates",
                                                        "above the limit 10000", "SSMM_MAX_BOOTSTRAP"]),
    (["identify", "{log}", "{log}", "--workers", "1000", "--out", "{tmp}/fleet"],
     ["--workers: 1000", "1000 worker processes", "GB of memory", "SSMM_MAX_WORKERS"]),
    (["sweep", "rest", "--param", "payload=0:600:1000000000", "--out", "{tmp}/sw"],
     ["--param payload=0:600:1000000000", "1e+09 runs", "SSMM_MAX_RUNS"]),
    (["sweep", "rest", "--param", "payload=0:600:1000", "--param", "mu=0.3:0.9:1000", "--out", "{tmp}/sw"],
     ["1e+06 runs (the product of the axes' N)", "SSMM_MAX_RUNS"]),
    (["sweep", "rest", "--sample", "mu=uniform(0.3,0.9)", "--samples", "1000000000", "--out", "{tmp}/sw"],
     ["--samples: 1000000000", "1e+09 runs", "SSMM_MAX_RUNS"]),
    (["sweep", "rest", "--param", "payload=0:600:2", "--duration", "1e9", "--out", "{tmp}/sw"],
     ["--duration: 1e+09 s", "integration steps", "SSMM_MAX_STEPS"]),
])
def test_runs_replicates_and_workers_too_many_are_refused(tmp_path, argv, words):
    argv = [a.format(log=tmp_path / "none.csv", tmp=tmp_path) for a in argv]
    refused(*run(argv)[::2], *words)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv", [
    ["identify", "x.csv", "--seed", "-1"],
    ["simulate", "--scenario", "rest", "--out", "x.csv", "--sensor-noise", "--seed", "-1"],
    ["sweep", "rest", "--sample", "mu=uniform(0.3,0.9)", "--samples", "2", "--seed", "-1", "--out", "sw"],
])
def test_a_negative_seed_is_an_option_error(argv):
    refused(*run(argv)[::2], "argument --seed: expected a whole number >= 0, got -1", "--help")


@pytest.mark.parametrize("command", ["residual", "identify"])
def test_a_window_shorter_than_the_filter_is_refused(log, command):
    refused(*run([command, log, "--window", "1e-9"])[::2], "--window: 1e-09 s", "5 samples of rest.csv",
            "at least 0.045 s")


# --- NMPC tasks --------------------------------------------------------------------------------
@pytest.mark.parametrize("edit, words", [
    (("[mpc]", "dt = 0.04", "dt = 0.0"), ["mpc.dt", "got 0"]),
    (("[path]", "radius = 15.0", "radius = 0.0"), ["path.radius", "path.arc = 0.6"]),
    (("[path]", "speed = 1.0 ", "speed = 1e9 "), ["path.speed", "1e+09 m/s", "limits.max_speed = 3"]),
    (("[task]", "duration = 10.0", "duration = 1e9"), ["task.duration", "3600"]),
])
def test_an_nmpc_task_that_contradicts_itself_is_refused(tmp_path, edit, words):
    from ssmm.mpc.task import TaskError, load_task
    _, old, new = edit
    text = (ROOT / "ssmm" / "mpc" / "scenarios" / "default.toml").read_text()
    assert old in text
    p = tmp_path / "t.toml"
    p.write_text(text.replace(old, new, 1))
    with pytest.raises(TaskError) as e:
        load_task(str(p))
    assert all(w in str(e.value) for w in words) and "\n" not in str(e.value), e.value
    q = tmp_path / "straight.toml"        # radius 0 without an arc: straight on, accepted
    q.write_text(text.replace("radius = 15.0", "radius = 0.0").replace("arc = 0.6", "arc = 0.0"))
    assert load_task(str(q)).path.radius == 0


# --- logs and sidecars -------------------------------------------------------------------------
def test_a_sidecar_payload_of_1e308_is_refused_not_answered(log, tmp_path):
    p = tmp_path / "big.csv"
    p.write_bytes(log.read_bytes())
    sidecar_name(p).write_text(json.dumps({"payload": 1e308}))
    refused(*run(["residual", p])[::2], "payload: 1e+308 kg", "at most 1e+06 kg")


def test_identify_json_into_the_old_sidecar_name_runs(log, tmp_path):
    """`ssmm residual LOG.csv --json > LOG.json`: the shell empties LOG.json first."""
    p = tmp_path / "trap.csv"
    p.write_bytes(log.read_bytes())
    (tmp_path / "trap.json").write_text("")
    rc, out, err = run(["residual", p, "--json"])
    assert rc == 0 and json.loads(out)["samples"] > 0, err
    assert "trap.json: not this log's metadata (empty); ignored" in err


def test_simulate_and_bag_import_write_the_new_sidecar_name(tmp_path):
    f = scenario(tmp_path, "weak")
    text = f.read_text().replace("limit = { arm = 1.0e5 }", "limit = { arm = 10.0 }")   # saturates: a note
    f.write_text(text)
    out = tmp_path / "w.csv"
    assert run(["simulate", "--scenario", f, "--duration", "0.5", "--out", out, "--no-progress"])[0] == 0
    assert "notes" in json.loads(sidecar_name(out).read_text()) and not out.with_suffix(".json").exists()


# --- outputs never overwrite inputs ------------------------------------------------------------
def test_a_write_over_an_input_by_another_name_is_refused(tmp_path):
    src = tmp_path / "in.csv"
    src.write_text("data\n")
    link = tmp_path / "hard.csv"
    os.link(src, link)
    sym = tmp_path / "sym.csv"
    sym.symlink_to(src)
    try:
        transaction.protect(src, "log")
        for target in (src, link, sym):
            with pytest.raises(transaction.OutputOverInput, match="is the log this command reads"):
                transaction.write_atomic(target, "other\n")
            with pytest.raises(transaction.OutputOverInput):
                transaction.Transaction(tmp_path).stage(target, "other\n")
        transaction.write_atomic(tmp_path / "new.csv", "fine\n")
    finally:
        transaction.INPUTS.clear()
    assert src.read_text() == "data\n" and (tmp_path / "new.csv").read_text() == "fine\n"


def test_a_hard_link_of_the_log_as_output_is_refused(log, tmp_path):
    link = tmp_path / "same.html"
    os.link(log, link)
    before = log.read_bytes()
    refused(*run(["view", log, "--out", link])[::2], "--out", "is the log this command reads")
    assert log.read_bytes() == before


def test_bag_export_into_the_folder_holding_its_log_is_refused(log, tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    (d / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    inner = d / "log.csv"
    inner.write_bytes(log.read_bytes())
    refused(*run(["bag", "export", inner, "--out", d])[::2], "--out", "holds the log", "replaced as a whole")
    assert inner.read_bytes() == log.read_bytes()


# --- a full disk -----------------------------------------------------------------------------
def test_a_full_disk_names_the_file_and_writes_nothing(tmp_path, monkeypatch):
    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(transaction.os, "fsync", full)
    out = tmp_path / "m.urdf"
    rc, _, err = run(["urdf", "--out", out])
    assert rc == 2 and err == f"ssmm: error: {out}: No space left on device", err
    assert list(tmp_path.iterdir()) == []


def test_a_report_that_fails_half_way_leaves_no_file(tmp_path, monkeypatch):
    from ssmm.data import report, synth
    log = synth.make_log(synth.Scenario(duration=31.0), tmp_path / "l.csv")
    real = report.write_html

    def full(folder, *a, **k):
        assert any(Path(folder).glob("*.png"))                  # figures were written before
        raise OSError(errno.ENOSPC, "No space left on device", str(Path(folder) / "report.html"))
    monkeypatch.setattr(report, "write_html", full)
    rep = tmp_path / "rep"
    rc, _, err = run(["identify", log, "--report", rep, "--bootstrap", "10"])
    assert rc == 2 and err == f"ssmm: error: {rep / 'report.html'}: No space left on device", err
    assert not rep.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["l.csv", sidecar_name(log).name]
    monkeypatch.setattr(report, "write_html", real)
    rc, _, err = run(["identify", log, "--report", rep, "--bootstrap", "10"])
    assert rc == 0 and {"README.md", "decision.json", "report.html"} <= {p.name for p in rep.iterdir()}, err
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


# --- the C loop hands control back by wall time -------------------------------------------------
def test_a_run_cut_into_many_calls_by_the_wall_budget_is_the_same_run(monkeypatch):
    from ssmm.sim import integrate, scenario as scenario_mod
    from ssmm.sim.simulate import run_scenario
    scn = scenario_mod.load("straight")
    whole, sim = run_scenario(scn, duration=0.3)
    calls = []
    orig = integrate.CSim.run

    def spy(self, *a, **k):
        r = orig(self, *a, **k)
        calls.append((a[2], r[0]))            # periods asked, periods done
        return r
    monkeypatch.setattr(integrate, "WALL_BUDGET", 1e-9)   # every call returns after one period
    monkeypatch.setattr(integrate.CSim, "run", spy)
    cut, _ = run_scenario(scn, duration=0.3, sim=sim)
    assert len(calls) > 300 and all(done == 1 for _, done in calls), calls[:5]
    assert np.array_equal(whole.rows, cut.rows)


# --- network waits -------------------------------------------------------------------------------
def test_a_connect_timeout_beyond_an_hour_is_refused(tmp_path):
    refused(*run(["sweep", "rest", "--param", "payload=0:600:2", "--scheduler", "tcp://127.0.0.1:9",
                  "--connect-timeout", "1e300", "--out", tmp_path / "sw"])[::2],
            "--connect-timeout: must be a positive number of seconds up to 3600, got 1e+300")


def test_a_scheduler_that_accepts_and_never_answers_is_given_up_at_the_timeout(log, tmp_path):
    """The TCP connection succeeds; the handshake never comes: --connect-timeout bounds the
    whole wait (Dask's own timeout covers the connection only)."""
    import socket
    import subprocess
    import sys
    import threading
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held = []
    threading.Thread(target=lambda: [held.append(server.accept()) for _ in range(8)], daemon=True).start()
    t0 = time.monotonic()
    try:
        r = subprocess.run([sys.executable, "-m", "ssmm.cli", "identify", str(log), str(log), "--scheduler",
                            f"tcp://127.0.0.1:{server.getsockname()[1]}", "--connect-timeout", "2",
                            "--out", str(tmp_path / "fleet")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    finally:
        server.close()
    took = time.monotonic() - t0
    err = r.stderr.strip()
    assert r.returncode == 2 and len(err.splitlines()) == 1 and "no Dask scheduler answered within 2 s" in err, err
    assert held and took < 30 and not (tmp_path / "fleet").exists()


def test_a_log_too_large_for_the_memory_limit_is_refused_before_it_is_read(log, monkeypatch):
    monkeypatch.setenv("SSMM_MAX_MEMORY", "1e6")
    refused(*run(["residual", log])[::2], str(log), "of memory to read and analyse it", "SSMM_MAX_MEMORY")


def test_inputs_are_protected_for_the_command_only(log, tmp_path):
    p = tmp_path / "in.csv"
    p.write_bytes(log.read_bytes())
    refused(*run(["view", p, "--out", p])[::2], "is the log this command reads")
    assert transaction.INPUTS == {}
    transaction.write_atomic(p, "after the command: anyone may write it\n")
    assert p.read_text().startswith("after")
