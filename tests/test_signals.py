"""Ctrl-C (SIGINT) and SIGTERM of a command, as a user sends them: at the start (during the
imports), during the work (the C loop, the identification, the NMPC, a Dask cluster's
start) and during the write.  Each returns within a second of the signal with exit 130
(143 for SIGTERM), one line on stderr and no traceback, nothing half-written, and no
process of its group left behind."""
from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest

from ssmm.cli import main

ROOT = Path(__file__).resolve().parents[1]
WITHIN = 1.0          # s from the signal to the exit
CODES = {"SIGINT": 130, "SIGTERM": 143}
# SIGUSR1: every thread's stack on stderr (sent when the exit is late: the failure shows where)
PRELUDE = ("import sys, faulthandler, signal; faulthandler.register(signal.SIGUSR1, all_threads=True); "
           "from ssmm.entry import main; ")


def foreground_signals():
    """In the child before it starts: SIGINT and SIGTERM at their defaults, as a terminal's
    foreground command has them (a shell's background job, e.g. a benchmark started with &,
    hands its children SIGINT ignored, and an ignored signal is rightly kept ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class Command:
    """``ssmm ARGS`` in its own process group (a terminal's Ctrl-C reaches the whole
    group), stderr read as it comes."""

    def __init__(self, argv, cwd, env=None, prelude=""):
        self.p = subprocess.Popen([sys.executable, "-c", PRELUDE + prelude + "sys.exit(main())", *map(str, argv)],
                                  cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                  env={**os.environ, "PYTHONPATH": os.pathsep.join(
                                      [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]), **(env or {})},
                                  start_new_session=True, preexec_fn=foreground_signals)
        self.lines: list[str] = []
        self.reader = threading.Thread(target=lambda: self.lines.extend(self.p.stderr), daemon=True)
        self.reader.start()

    def wait_for(self, test, timeout=120.0):
        t0 = time.monotonic()
        while not test():
            assert self.p.poll() is None, f"ended early ({self.p.returncode}): {''.join(self.lines)}"
            assert time.monotonic() - t0 < timeout, "".join(self.lines)
            time.sleep(0.02)

    def signal(self, name, group=True):
        """Send the signal; (exit code, seconds to the exit, stderr)."""
        t0 = time.monotonic()
        if group:
            os.killpg(self.p.pid, getattr(signal, name))
        else:
            self.p.send_signal(getattr(signal, name))
        try:
            try:
                rc = self.p.wait(timeout=WITHIN)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    self.p.send_signal(signal.SIGUSR1)
                rc = self.p.wait(timeout=20)
        finally:
            if self.p.poll() is None:
                os.killpg(self.p.pid, signal.SIGKILL)
        dt = time.monotonic() - t0
        self.reader.join(5)
        return rc, dt, "".join(self.lines)

    def survivors(self) -> list[str]:
        """The group's processes still alive.  A zombie has exited (only its exit status is
        left, for whoever inherited it to reap: init, once the command is gone) and is not
        counted."""
        out = []
        for proc in psutil.process_iter(["pid", "status", "cmdline"]):
            try:
                if proc.info["status"] == psutil.STATUS_ZOMBIE:
                    continue
                if proc.pid != self.p.pid and os.getpgid(proc.pid) == self.p.pid:
                    out.append(f"{proc.pid} {proc.info['status']} {' '.join(proc.info['cmdline'] or [])[:80]}")
            except (ProcessLookupError, psutil.Error):
                pass
        return out


def _children(pid) -> list[str]:
    try:
        kids = psutil.Process(pid).children()
    except psutil.Error:
        return []
    out = []
    for k in kids:
        try:
            out.append(" ".join(k.cmdline()))
        except psutil.Error:
            pass
    return out


def interrupted(rc, dt, err, name):
    assert rc == CODES[name], err
    assert dt < WITHIN, f"{dt:.2f} s from {name} to the exit: {err}"
    assert "Traceback" not in err and f"interrupted ({name})" in err.strip().splitlines()[-1], err


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """The simulator's library compiled (in the cache) before any timing."""
    d = tmp_path_factory.mktemp("warm")
    assert main(["simulate", "--scenario", "rest", "--duration", "0.1", "--out", str(d / "w.csv"), "--no-progress"]) == 0
    return d


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_signal_at_the_start(tmp_path, name):
    c = Command(["simulate", "--scenario", "rest", "--out", tmp_path / "o.csv"], tmp_path)
    time.sleep(0.3)                                   # importing the command line
    interrupted(*c.signal(name), name)
    assert list(tmp_path.iterdir()) == [] and c.survivors() == []


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_signal_in_the_c_loop_at_a_tiny_step(warm, tmp_path, name):
    """A step of 1 µs: a simulated second is minutes of wall time; the loop returns to Python
    by wall time, where the signal is handled."""
    scn = tmp_path / "tiny.toml"
    scn.write_text((ROOT / "scenarios" / "rest.toml").read_text().replace("dt = 2.5e-4", "dt = 1e-6")
                   .replace("duration = 3.0", "duration = 20.0"))
    out = tmp_path / "o.csv"
    c = Command(["simulate", "--scenario", scn, "--out", out], tmp_path)
    c.wait_for(lambda: any("%" in line for line in c.lines))          # the progress bar: past settling
    interrupted(*c.signal(name, group=False), name)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["tiny.toml"]


def test_a_signal_during_the_write_leaves_the_old_files(warm, tmp_path):
    """SIGINT between the renames of --plot's figures: all old figures, none new."""
    plots, log = tmp_path / "figs", tmp_path / "o.csv"
    assert main(["simulate", "--scenario", "rest", "--duration", "0.2", "--out", str(log), "--plot", str(plots),
                 "--no-progress"]) == 0
    old = {p.name: b"old " + p.name.encode() for p in plots.iterdir()}
    assert len(old) >= 2
    for n, data in old.items():
        (plots / n).write_bytes(data)
    stamp = tmp_path / "signalled"
    hook = ("import os, signal, time, ssmm.transaction as t; "
            f"t.HOOK = lambda kind, k: (open({str(stamp)!r}, 'w').write(repr(time.time())), "
            "os.kill(os.getpid(), signal.SIGINT)) if (kind, k) == ('rename', 1) else None; ")
    c = Command(["simulate", "--scenario", "rest", "--duration", "0.2", "--out", log, "--plot", plots,
                 "--no-progress"], tmp_path, prelude=hook)
    rc = c.p.wait(timeout=120)
    c.reader.join(5)
    err = "".join(c.lines)
    assert rc == 130 and "Traceback" not in err and "rolled back" in err, err
    assert time.time() - float(stamp.read_text()) < WITHIN + 0.5
    assert {p.name: p.read_bytes() for p in plots.iterdir()} == old


def test_a_signal_during_the_identification(tmp_path):
    from ssmm.data import synth
    log = synth.make_log(synth.Scenario(duration=31.0), tmp_path / "l.csv")
    stamp = tmp_path / "stamp"
    # the signal once the decision is taken and the report not yet written (a fixed sleep raced
    # the end of the run: a signal in the interpreter's shutdown kills it with SIGINT's default)
    c = Command(["identify", log, "--report", tmp_path / "rep"], tmp_path,
                prelude=_stalled("ssmm.data.identify", "decide", stamp))
    c.wait_for(stamp.exists)
    rc, dt, err = c.signal("SIGINT")
    interrupted(rc, dt, err, "SIGINT")
    assert not (tmp_path / "rep").exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_a_signal_during_the_nmpc(warm, tmp_path):
    out = tmp_path / "mpc"
    c = Command(["mpc", "--duration", "6", "--out", out, "--no-plots"], tmp_path)
    c.wait_for(lambda: any("status" in line for line in c.lines), timeout=240)     # the first NMPC step
    time.sleep(0.5)
    interrupted(*c.signal("SIGINT"), "SIGINT")
    assert not out.exists()


def test_ctrl_c_while_the_cluster_starts_leaves_no_process(tmp_path):
    """The issue's case: a Ctrl-C (the whole group) while the local Dask cluster starts:
    exit 130, no Dask traceback, and no worker, fork server or resource tracker left."""
    from ssmm.data import synth
    for k in range(2):
        synth.make_log(synth.Scenario(duration=31.0), tmp_path / f"l{k}.csv")
    c = Command(["identify", tmp_path / "l0.csv", tmp_path / "l1.csv", "--workers", "2", "--out", tmp_path / "fleet"],
                tmp_path, env={"SSMM_CACHE": str(tmp_path / "cache")})
    c.wait_for(lambda: any("forkserver" in line for line in _children(c.p.pid)), timeout=120)
    time.sleep(0.3)
    rc, dt, err = c.signal("SIGINT")
    interrupted(rc, dt, err, "SIGINT")
    assert c.survivors() == []
    assert not (tmp_path / "fleet").exists()
    shutil.rmtree(tmp_path / "cache", ignore_errors=True)


def _stalled(module: str, name: str, stamp: Path) -> str:
    """A prelude: ``module.name`` does its work, then marks `stamp` and waits (the command is
    mid-run, its result not yet written, when the test's signal comes)."""
    return (f"import importlib, time; _m = importlib.import_module({module!r}); _f = _m.{name}; "
            f"_m.{name} = lambda *a, **k: (_f(*a, **k), open({str(stamp)!r}, 'w').close(), time.sleep(60))[0]; ")


def test_a_signal_during_a_bag_import(warm, tmp_path):
    """``ssmm bag import`` interrupted with the bag read and the log not yet written: exit 130
    within a second, no log, no sidecar, no temporary file, no process left."""
    log, bag, stamp = tmp_path / "l.csv", tmp_path / "bag", tmp_path / "stamp"
    assert main(["simulate", "--scenario", "rest", "--duration", "0.5", "--out", str(log), "--no-progress"]) == 0
    assert main(["bag", "export", str(log), "--out", str(bag)]) == 0
    out = tmp_path / "imported" / "i.csv"
    c = Command(["bag", "import", bag, "--out", out], tmp_path,
                prelude=_stalled("ssmm.bag.importer", "import_bag", stamp))
    c.wait_for(stamp.exists)
    interrupted(*c.signal("SIGINT"), "SIGINT")
    assert c.survivors() == []
    assert not out.exists() and not (out.parent.exists() and list(out.parent.iterdir()))


def test_a_signal_during_a_view(warm, tmp_path):
    """``ssmm view`` interrupted with the page rendered and not yet written: exit 130 within a
    second, no page and no temporary file beside it, no process left."""
    log, stamp, out = tmp_path / "l.csv", tmp_path / "stamp", tmp_path / "page" / "v.html"
    assert main(["simulate", "--scenario", "rest", "--duration", "0.5", "--out", str(log), "--no-progress"]) == 0
    c = Command(["view", log, "--out", out], tmp_path, prelude=_stalled("ssmm.view.page", "render_page", stamp))
    c.wait_for(stamp.exists)
    interrupted(*c.signal("SIGINT"), "SIGINT")
    assert c.survivors() == []
    assert not out.exists() and not (out.parent.exists() and list(out.parent.iterdir()))


def test_ctrl_c_in_the_middle_of_a_sweep_leaves_no_process(warm, tmp_path):
    """A Ctrl-C (the whole group) once a sweep's first runs are done on its two workers: exit 130
    within a second, no traceback, no worker left, no output folder."""
    out = tmp_path / "sweep"
    c = Command(["sweep", "rest", "--param", "payload=0:600:40", "--duration", "1", "--workers", "2", "--out", out],
                tmp_path)
    c.wait_for(lambda: any(re.search(r"sweep .*\b([1-9]\d*)/40", line) for line in c.lines), timeout=240)
    rc, dt, err = c.signal("SIGINT")
    assert rc == 130 and dt < WITHIN, (rc, dt, err)
    assert "ssmm: interrupted (SIGINT); no file half-written" in err.splitlines(), err
    assert c.survivors() == []
    assert not out.exists()
    interrupted(rc, dt, err, "SIGINT")
    # nothing but the progress bar and the interruption's line (multiprocessing's resource
    # tracker, unlinking what the killed workers held, once reported it as a leak)
    assert [line for line in err.splitlines() if line.strip() and not line.startswith("sweep [")] == [
        "ssmm: interrupted (SIGINT); no file half-written"], err


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("ending", ["wrapped", "error_exit"])
def test_a_signal_that_comes_back_as_another_error_is_an_interrupt(monkeypatch, capsys, name, ending):
    """A signal raised inside a C extension's callback comes back wrapped (CasADi's
    DM.__array__ during the NMPC: SystemError "returned a result with an exception set"), or
    the work ends in an error exit after it: the command still exits 130 / 143 with one line."""
    import ssmm.cli as cli
    from ssmm import interrupt

    def work(args):
        interrupt.RECEIVED.append(name)
        if ending == "wrapped":
            raise SystemError("<function DM.__array__> returned a result with an exception set")
        print("ssmm: error: something failed", file=sys.stderr)
        return 2

    monkeypatch.setattr(cli, "_dispatch", work)
    assert main(["urdf"]) == CODES[name]
    err = capsys.readouterr().err
    assert f"ssmm: interrupted ({name}); no file half-written" in err
    assert "Traceback" not in err


def test_an_error_without_a_signal_is_not_an_interrupt(monkeypatch):
    import ssmm.cli as cli

    def work(args):
        raise SystemError("a real fault")

    monkeypatch.setattr(cli, "_dispatch", work)
    with pytest.raises(SystemError, match="a real fault"):
        main(["urdf"])
