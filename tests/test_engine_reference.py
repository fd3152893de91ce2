"""The generated code against a reference produced by the previous expression engine.

tests/data/sympy_reference_cat262c.py.xz is generated/python/ssmm_cat262c.py as the
SymPy engine emitted it (commit 57a4e16, before derive/emit moved to SymEngine).  Every
function of every target of today's generated/ must evaluate to the same values on random
inputs (1e-12 relative, the tolerance the targets agree to among themselves).  The
reference holds for the built-in model as it was then: when what models/cat262c.toml says
changes (the sha256 of its parsed tables below; its comments do not count), the comparison is
skipped — regenerate the reference from the last commit whose generated/ it should match, or
delete this test.
"""
from __future__ import annotations

import hashlib
import json
import lzma
import tomllib
from pathlib import Path

import numpy as np
import pytest

import ssmm
from derive.model import ROOT

REFERENCE = Path(__file__).parent / "data" / "sympy_reference_cat262c.py.xz"
MODEL_SHA256 = "19168f9abc92341e20c4172bd98f2a02e0522a9f448c061e01a26248e9b10136"   # parsed, at ec1be5e
BACKENDS = ("numpy", "c", "casadi")
TOL = 1e-12
N = 40


def rel(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    said = tomllib.loads((ROOT / "models" / "cat262c.toml").read_text(encoding="utf-8"))
    if hashlib.sha256(json.dumps(said, sort_keys=True).encode()).hexdigest() != MODEL_SHA256:
        pytest.skip("models/cat262c.toml changed since the reference was generated")
    d = tmp_path_factory.mktemp("reference")
    (d / "python").mkdir()
    (d / "python" / "ssmm_cat262c.py").write_bytes(lzma.decompress(REFERENCE.read_bytes()))
    return ssmm.load_model("cat262c", "numpy", generated=d)


def inputs(M, fname: str, n: int, seed: int, ground) -> list:
    """Random inputs of a generated function: unit quaternions, joint angles in (-π, π],
    small tangential contact states, the given ground."""
    rng = np.random.default_rng(seed)
    ins, _ = M.signatures[fname]
    out = []
    for name, size in ins:
        x = rng.normal(size=(n, size))
        if name in ("q", "x", "xc"):                     # [pos, quaternion, ...]
            x[:, 3:7] /= np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
        if name in ("q", "x"):
            nq = M.nq
            x[:, 7:nq] = rng.uniform(-np.pi, np.pi, size=(n, nq - 7))
            x[:, nq + M.nv:] *= 1e-5                     # u: tangential deflections
        if name in ("p", "pdot", "u"):
            x *= {"p": 1e-4, "pdot": 0.3, "u": 1e-5}[name]
        if name == "tau":
            x *= 500.0
        if name == "fext":
            x *= 1000.0
        if name == "gravity":
            x = np.tile([0.0, 0.0, -9.81], (n, 1))
        if name == "ground":
            x = np.tile(ground, (n, 1))
        out.append(x)
    return out


GROUNDS = (np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]), np.array([0.1, 0.02, -0.03, 0.25, 1.0, 0.5, 2.0]))


def differences(M, ref) -> dict:
    """fname -> the largest relative difference (norm of an output's difference over the
    norm of the reference's) over its outputs, the grounds and the random inputs."""
    worst = {}
    for fname in ref.signatures:
        assert M.signatures[fname] == ref.signatures[fname], fname
        for k, ground in enumerate(GROUNDS):
            args = inputs(ref, fname, N, 7 + k, ground)
            with np.errstate(all="ignore"):
                a, b = M.call(fname, *args), ref.call(fname, *args)
            for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
                ok = np.isfinite(y)
                assert np.array_equal(np.isfinite(x), ok), fname
                worst[fname] = max(worst.get(fname, 0.0), rel(x[ok], y[ok]))
    return worst


@pytest.mark.parametrize("backend", BACKENDS)
def test_every_function_equals_the_sympy_engines(reference, backend):
    worst = differences(ssmm.load_model("cat262c", backend), reference)
    bad = {f: d for f, d in worst.items() if d > TOL}
    assert not bad, bad
