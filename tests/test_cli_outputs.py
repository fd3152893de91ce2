"""The command line never writes over its input, and an option error is one line with a
pointer to --help (no usage block), exit 2, nothing written."""
from __future__ import annotations

import contextlib
import io

import pytest

from ssmm.cli import main


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue().strip()


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    d = tmp_path_factory.mktemp("io")
    p = d / "rest.csv"
    assert run(["simulate", "--scenario", "rest", "--duration", "1", "--out", p, "--no-progress"])[0] == 0
    bag = d / "run"
    assert run(["bag", "export", p, "--out", bag, "--start", "log"])[0] == 0
    return p, bag


@pytest.mark.parametrize("make", [
    lambda p, bag: ["view", p, "--out", p],
    lambda p, bag: ["bag", "export", p, "--out", p],
    lambda p, bag: ["bag", "import", bag, "--out", bag / "metadata.yaml"],
    lambda p, bag: ["simulate", "--scenario", "rest", "--model", p, "--out", p],
    lambda p, bag: ["identify", p, "--report", p],
])
def test_an_output_over_an_input_is_refused(log, make):
    p, bag = log
    before = {q: q.read_bytes() for q in [p, *bag.iterdir()]}
    rc, _, err = run(make(p, bag))
    assert rc == 2 and len(err.splitlines()) == 1 and "--" in err and ("reads" in err), err
    assert {q: q.read_bytes() for q in [p, *bag.iterdir()]} == before


@pytest.mark.parametrize("argv, words", [
    (["simulate", "--scenario"], ["--scenario", "expected one argument", "ssmm simulate --help"]),
    (["bag", "import"], ["required", "ssmm bag import --help"]),
    (["frobnicate"], ["invalid choice", "ssmm --help"]),
    (["identify", "x.csv", "--bootstrap", "abc"], ["--bootstrap", "ssmm identify --help"]),
])
def test_option_errors_are_one_line_with_a_pointer_to_help(argv, words):
    rc, _, err = run(argv)
    assert rc == 2 and len(err.splitlines()) == 1 and "usage:" not in err, err
    for w in words:
        assert w in err, (w, err)


@pytest.mark.parametrize("sig, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_signal_while_starting_is_one_line_and_its_exit_code(sig, code):
    """Ctrl-C (or SIGTERM) while the command line is still importing: no traceback (a command
    that writes nothing, should the signal come late)."""
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path
    script = Path(sys.executable).with_name("ssmm")
    if not script.is_file():
        pytest.skip("the ssmm console script is not installed beside this interpreter")
    from tests.test_signals import foreground_signals
    p = subprocess.Popen([str(script), "check-paper", "--check"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=foreground_signals)
    time.sleep(0.3)                             # inside the imports (they take seconds)
    p.send_signal(getattr(signal, sig))
    out, err = p.communicate(timeout=30)
    assert p.returncode == code, (p.returncode, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1 and sig in err, err
