"""derive.dynamics against Pinocchio (built from our URDF export) on random states."""
from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from tests import pin_reference as pr  # noqa: E402
from derive import dynamics as dyn  # noqa: E402
from derive.model import DEFAULT_MODEL, build_tree, load_model  # noqa: E402

TOL = 1e-10


def rel(x, ref):
    return np.linalg.norm(np.asarray(x) - ref) / np.linalg.norm(ref)


def random_state(rng, model):
    """A random state with magnitudes typical of the machine (SI units)."""
    nj = model.nv - 6
    quat = rng.normal(size=4)
    q = np.concatenate([rng.normal(scale=5.0, size=3), quat / np.linalg.norm(quat),
                        rng.uniform(-np.pi, np.pi, size=nj)])
    v = np.concatenate([rng.normal(size=3), rng.normal(scale=2.0, size=3),
                        rng.normal(scale=5.0, size=nj)])
    vdot = np.concatenate([rng.normal(size=3), rng.normal(scale=3.0, size=3),
                           rng.normal(scale=10.0, size=nj)])
    tau = rng.normal(scale=2e3, size=nj)
    nb = len(model.bodies)
    fext = (rng.normal(size=(nb, 6)) * np.array([1e3] * 3 + [1e4] * 3)).ravel()
    return q, v, vdot, tau, fext


def max_errors(model, tree, pm, rng, n):
    """Largest relative errors of ABA, CRBA, bias forces and RNEA over n random states."""
    err = dict(aba=0.0, crba=0.0, bias=0.0, rnea=0.0)
    for _ in range(n):
        q, v, vdot, tau, fext = random_state(rng, model)
        err["aba"] = max(err["aba"], rel(dyn.aba(tree, q, v, tau, fext), pr.aba(pm, q, v, tau, fext)))
        err["crba"] = max(err["crba"], rel(dyn.crba(tree, q), pr.crba(pm, q)))
        zero = np.zeros(model.nv)
        err["bias"] = max(err["bias"], rel(dyn.bias_forces(tree, q, v, fext), pr.rnea(pm, q, v, zero, fext)))
        err["rnea"] = max(err["rnea"], rel(dyn.rnea(tree, q, v, vdot, fext), pr.rnea(pm, q, v, vdot, fext)))
    return err


def random_values(rng, model):
    """Every parameter scaled by U(0.5, 2): positive dimensions stay positive."""
    return {k: x * rng.uniform(0.5, 2.0) for k, x in model.values().items()}


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def pm(model):
    return pr.pin_model(model)


def test_conventions_map(model, pm):
    """The conversions are permutations and the URDF keeps every body and the mass."""
    assert sorted(pm.iv) == list(range(6, model.nv))
    assert np.array_equal(pm.P.T @ pm.P, np.eye(model.nv))
    x = np.arange(model.nv, dtype=float)
    assert np.array_equal(pr.from_pin_v(pm, pr.to_pin_v(pm, x)), x)
    total = sum(model.values()[k] for k in ("m1", "mw", "mw", "mw", "mw", "m6"))
    assert pin.computeTotalMass(pm.model) == pytest.approx(total, rel=1e-14)


def test_cat262c_1000_states(model, pm):
    err = max_errors(model, build_tree(model), pm, np.random.default_rng(262), 1000)
    assert max(err.values()) <= TOL, err


def test_detects_a_wrong_model(model, pm):
    """The comparison is sensitive: a 1 % heavier arm is seen at once."""
    vals = model.values()
    vals["m6"] *= 1.01
    err = max_errors(model, build_tree(model, values=vals), pm, np.random.default_rng(1), 5)
    assert min(err.values()) > 1e-5, err


def test_random_parameter_sets(model):
    rng = np.random.default_rng(2621)
    default = build_tree(model)
    for k in range(20):
        vals = random_values(rng, model)
        tree = build_tree(model, values=vals)
        pm = pr.pin_model(model, values=vals)
        # the overrides took effect in both
        assert not np.allclose(tree.I[0], default.I[0])
        total = vals["m1"] + 4 * vals["mw"] + vals["m6"]
        assert pin.computeTotalMass(pm.model) == pytest.approx(total, rel=1e-14)
        assert sum(I[3, 3] for I in tree.I) == pytest.approx(total, rel=1e-14)
        err = max_errors(model, tree, pm, rng, 25)
        assert max(err.values()) <= TOL, (k, vals, err)


def test_bucket_enabled(tmp_path):
    src = DEFAULT_MODEL.read_text()
    assert src.count("enabled = false") == 1
    path = tmp_path / "cat262c_bucket.toml"
    path.write_text(src.replace("enabled = false", "enabled = true"))
    model = load_model(path)
    assert len(model.bodies) == 7 and model.bodies[-1].name == "bucket"
    assert model.bodies[model.bodies[-1].parent].name == "arm"
    assert (model.nq, model.nv) == (13, 12)
    tree = build_tree(model)
    pm = pr.pin_model(model)
    assert pm.model.nv == 12
    assert pin.computeTotalMass(pm.model) == pytest.approx(
        sum(model.values()[k] for k in ("m1", "mw", "mw", "mw", "mw", "m6", "m_bucket")), rel=1e-14)
    rng = np.random.default_rng(7)
    err = max_errors(model, tree, pm, rng, 300)
    assert max(err.values()) <= TOL, err
    for _ in range(5):
        vals = random_values(rng, model)
        err = max_errors(model, build_tree(model, values=vals), pr.pin_model(model, values=vals), rng, 20)
        assert max(err.values()) <= TOL, (vals, err)
