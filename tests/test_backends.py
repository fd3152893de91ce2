"""The backends: one class a target, chosen from the registry that the emit side shares
(derive/emit/targets/); their failures reach the user as one line."""
from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

import ssmm
from derive.emit.targets import TARGETS
from derive.errors import InputError
from ssmm import backends
from ssmm.backends import BACKENDS, Backend, FlatBatchBackend, NumPyBackend, UnknownBackend
from ssmm.cli import main

GENERATED = Path(__file__).resolve().parents[1] / "generated"


def run(argv):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    return rc, err.getvalue()


def test_every_target_has_one_backend_and_every_output_is_rendered():
    assert set(BACKENDS) == set(TARGETS) == {"numpy", "c", "casadi"}
    assert all(issubclass(c, Backend) and c.name == n for n, c in BACKENDS.items())
    with pytest.raises(ImportError, match="do not match the targets"):
        backends._registry(NumPyBackend)                     # a target left without a backend
    rendered = set(json.loads((GENERATED / "manifest_cat262c.json").read_text())["files"])
    outputs = {t.path("cat262c", role) for t in TARGETS.values() for role in t.outputs}
    assert outputs <= rendered and len(outputs) == 4
    assert all(t.path("cat262c") in outputs for t in TARGETS.values())   # the loaded file is rendered


def test_a_call_goes_through_the_registered_class(monkeypatch):
    """GeneratedModel.call has no branch per backend: whatever class the registry holds
    under the name is loaded with that target's file and evaluates the flat batch."""
    seen = {}

    class Recording(FlatBatchBackend):
        name = "casadi"

        def __init__(self, model, path):
            super().__init__(model, path)
            seen["path"] = path

        def function(self, fname):
            return None

        def evaluate(self, fname, flat, results, n):
            seen["call"] = (fname, [a.shape for a in flat], n)
            for r in results:
                r[...] = 7.0

    monkeypatch.setitem(BACKENDS, "casadi", Recording)
    gm = ssmm.load_model("cat262c", backend="casadi")
    q = np.zeros((3, 2, gm.nq))
    q[..., 3] = 1.0
    H = gm.mass_matrix(q)
    assert seen["path"] == GENERATED / "casadi" / "ssmm_cat262c_casadi.py"
    assert seen["call"] == ("mass_matrix", [(6, gm.nq)], 6)
    assert H.shape == (3, 2, gm.nv, gm.nv) and np.all(H == 7.0)


def test_an_unknown_backend_is_an_input_error():
    with pytest.raises(UnknownBackend) as exc:
        ssmm.load_model("cat262c", backend="fortran")
    assert isinstance(exc.value, InputError)
    assert str(exc.value) == "backend: must be one of numpy, c, casadi, got 'fortran'"


@pytest.mark.parametrize("cc, says", [("false", "false exited with status 1"),
                                      ("/nonexistent/cc", "cannot run the C compiler '/nonexistent/cc'")])
def test_a_failing_compiler_is_one_line_and_exit_1(tmp_path, monkeypatch, cc, says):
    from ssmm.sim import integrate
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path / "cache"))   # nothing compiled yet,
    monkeypatch.setattr(integrate, "_LIBS", {})                 # nor loaded in this process
    monkeypatch.setenv("CC", cc)
    out = tmp_path / "run.csv"
    rc, err = run(["simulate", "--scenario", "straight", "--duration", "0.1", "--out", str(out)])
    assert rc == 1
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("ssmm: error: backend failed: compiling ssmm_sim_cat262c") and says in err
    assert not out.exists()


def test_a_generated_module_is_compiled_once_into_the_cache(tmp_path, monkeypatch, capsys):
    """The NumPy module's code object is kept in the cache (Python writes no .pyc under
    PYTHONDONTWRITEBYTECODE): a second load reads it; it is keyed by the file's content (an
    edited module compiles anew), compiled without this module's __future__ flags, and a
    damaged entry is rebuilt with one notice, the module loading as before."""
    import __future__
    import shutil
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path / "cache"))
    src = tmp_path / "ssmm_m.py"
    shutil.copy(GENERATED / "python" / "ssmm_cat262c.py", src)
    first = backends.import_file(src, "m1")
    (entry,) = (tmp_path / "cache" / "bytecode").glob("ssmm_m_*.marshal")
    assert backends.import_file(src, "m2").NQ == first.NQ == 12
    assert list((tmp_path / "cache" / "bytecode").glob("ssmm_m_*.marshal")) == [entry]
    code = backends.bytecode(src)
    assert code.co_filename == str(src) and not code.co_flags & __future__.annotations.compiler_flag
    x = np.zeros(12)
    x[3] = 1.0
    args = (x, np.zeros(11), np.zeros(5), np.zeros(36), np.array([0.0, 0.0, -9.81]))
    ref = ssmm.load_model("cat262c", backend="numpy").forward_dynamics(*args)
    assert np.array_equal(first.forward_dynamics(*args), ref)
    src.write_text(src.read_text() + "\nEDITED = True\n")
    assert backends.import_file(src, "m3").EDITED and len(list(entry.parent.glob("ssmm_m_*.marshal"))) == 2
    entry.write_bytes(entry.read_bytes()[:1000])              # truncated
    src.write_text(src.read_text().replace("\nEDITED = True\n", ""))
    capsys.readouterr()
    assert np.array_equal(backends.import_file(src, "m4").forward_dynamics(*args), ref)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bytecode of ssmm_m.py" in err[0] and "rebuilding" in err[0]
