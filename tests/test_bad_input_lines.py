"""Every bad input of the list of bad inputs gives one line and exit 2 (in-process)."""
from __future__ import annotations

import contextlib
import io
import re

import numpy as np
import pytest

from derive.model import DEFAULT_MODEL
from ssmm.cli import main
from tests.test_fuzz_inputs import _log_text


def run(argv):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    return rc, err.getvalue().strip()


def model(tmp_path, old, new):
    text = DEFAULT_MODEL.read_text()
    assert re.search(old, text, re.M), old
    p = tmp_path / "m.toml"
    p.write_text(re.sub(old, new, text, count=1, flags=re.M))
    return str(p)


@pytest.mark.parametrize("old,new,field", [
    ('joint = "revolute"', 'joint = ["revolute"]', "joint"),
    ('axis = "y"', 'axis = ["y"]', "axis"),
    ('^mass = "m6"', 'mass = "l6**l6**l6**l6**l6"', "mass"),
    ('^damping = .*$', 'damping = "m1**m1**m1"', "contact.damping"),
    ('^wheel_points = .*$', 'wheel_points = 100000000', "contact.wheel_points"),
    ('^m1 = .*$', 'm1 = 1e308', "parameters.m1"),
    ('^m1 = .*$', 'm1 = 1e7', "mass"),
    ('^stiffness = .*$', 'stiffness = 1e300', "contact.stiffness"),
])
def test_model_file(tmp_path, old, new, field):
    path = model(tmp_path, old, new)
    rc, err = run(["urdf", "--model", path, "--out", str(tmp_path / "x.urdf")])
    assert rc == 2 and err.count("\n") == 0 and path in err and field in err, err
    assert not (tmp_path / "x.urdf").exists()


def _log(tmp_path, rows=300, edit=None):
    head, body = _log_text(rows)
    if edit:
        body = edit(body)
    p = tmp_path / "log.csv"
    p.write_text(head + "\n" + "\n".join(body) + "\n")
    return str(p)


def test_sixty_row_log_in_residual(tmp_path):
    rc, err = run(["residual", _log(tmp_path, 60)])
    assert rc == 2 and err.count("\n") == 0 and "too few samples" in err


def test_values_of_1e300(tmp_path):
    def edit(rows):
        return [",".join("1e300" if j == 24 else f for j, f in enumerate(r.split(","))) for r in rows]
    for cmd in ("residual", "identify"):
        rc, err = run([cmd, _log(tmp_path, 300, edit)])
        assert rc == 2 and err.count("\n") == 0 and "tau_fl" in err and "not plausible" in err, err


def test_one_hour_gap_is_reported_and_left_out(tmp_path):
    from ssmm.data.logs import read_log

    def edit(rows):
        return rows[:100] + [",".join([repr(float(r.split(",")[0]) + 3600.0)] + r.split(",")[1:]) for r in rows[100:]]
    log = read_log(_log(tmp_path, 300, edit))
    assert log.n == 200 and log.duration < 3 and any("gap" in n and "not interpolated" in n for n in log.notices)


def test_nonfinite_printed_as_number(tmp_path):
    def edit(rows):
        return [rows[0].replace("1.0", "inf", 1)] + rows[1:]
    rc, err = run(["residual", _log(tmp_path, 300, edit)])
    assert rc == 2 and "np.float64" not in err and "inf" in err


@pytest.mark.parametrize("argv,what", [
    (["urdf", "--out", "{d}"], "is a folder"),
    (["simulate", "--scenario", "rest", "--out", "{d}"], "is a folder"),
    (["regenerate", "--out", "{f}"], "not a folder"),
    (["identify", "{log}", "--report", "{f}"], "not a folder"),
])
def test_outputs_that_cannot_be_written(tmp_path, argv, what):
    (tmp_path / "d").mkdir()
    (tmp_path / "f").write_text("keep")
    log = _log(tmp_path)
    argv = [a.format(d=tmp_path / "d", f=tmp_path / "f", log=log) for a in argv]
    rc, err = run(argv)
    assert rc == 2 and err.count("\n") == 0 and what in err and "--" in err, err
    assert (tmp_path / "f").read_text() == "keep" and not list((tmp_path / "d").iterdir())


def test_empty_task_file(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text("")
    rc, err = run(["mpc", "--scenario", str(p), "--out", str(tmp_path / "o")])
    assert rc == 2 and err.count("\n") == 0 and "empty task file" in err and str(p) in err
    assert not (tmp_path / "o").exists()


def _without_root_reads(argv):
    """argv run as we are, but unable to read what the file modes forbid: root reads any
    file, so as root the command runs under setpriv without CAP_DAC_OVERRIDE and
    CAP_DAC_READ_SEARCH (still uid 0, so the interpreter under /root stays readable)."""
    import os
    import shutil
    import subprocess
    import sys
    prefix = []
    if os.geteuid() == 0:
        if not shutil.which("setpriv"):
            pytest.skip("root without setpriv (util-linux): cannot drop the right to read any file")
        drop = "-dac_override,-dac_read_search"
        prefix = ["setpriv", f"--bounding-set={drop}", f"--inh-caps={drop}"]
    return subprocess.run(prefix + [sys.executable, "-m", "ssmm.cli", *argv], capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("argv,kind", [
    (["residual", "{bad}"], "log"),
    (["identify", "{bad}"], "log"),
    (["urdf", "--model", "{bad}", "--out", "{d}/x.urdf"], "model"),
    (["simulate", "--scenario", "{bad}", "--out", "{d}/x.csv"], "scenario"),
])
def test_an_input_file_without_read_permission(tmp_path, argv, kind):
    """A file the user may not read: one line naming it (as given) and exit 2, no traceback,
    nothing written."""
    import os
    bad = tmp_path / ("log.csv" if kind == "log" else "in.toml")
    if kind == "log":
        _log(tmp_path)                  # writes tmp_path / "log.csv"
    else:
        bad.write_text(DEFAULT_MODEL.read_text())
    os.chmod(bad, 0)
    try:
        r = _without_root_reads([a.format(bad=bad, d=tmp_path) for a in argv])
    finally:
        os.chmod(bad, 0o644)
    err = r.stderr.strip()
    assert r.returncode == 2 and err.count("\n") == 0 and str(bad) in err and "ermission denied" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == [bad.name]


def test_clean_message():
    from ssmm.cache import cache_dir
    from ssmm.cli import clean_message
    assert clean_message("x: got np.float64(nan) and np.int64(3)") == "x: got nan and 3"
    assert str(cache_dir()) not in clean_message(f"bad: {cache_dir()}/variants/models/m_1234.toml: mass")


def test_every_input_error_shares_one_base(monkeypatch):
    """Model, scenario, task, log, bag and option errors are all derive.errors.InputError,
    which the CLI turns into one line and exit 2 (a new kind of input needs no CLI edit)."""
    from derive.errors import InputError
    from derive.model import ModelError
    from ssmm import cli
    from ssmm.bag.errors import BagError
    from ssmm.data.errors import LogError
    from ssmm.errors import UsageError
    from ssmm.mpc.task import TaskError
    from ssmm.sim.errors import ScenarioError
    assert all(issubclass(c, InputError) for c in (ModelError, UsageError, ScenarioError, LogError, TaskError, BagError))

    class NewInputError(InputError):
        pass

    def fail(args):
        raise NewInputError("new.toml: field 'x': expected a number")
    monkeypatch.setattr(cli, "cmd_check_paper", fail)
    rc, err = run(["check-paper"])
    assert rc == 2 and err == "ssmm: error: new.toml: field 'x': expected a number"
