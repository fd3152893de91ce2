"""``ssmm identify --apply``: the found effect goes into the model file's [effects]
section, the code is regenerated with it (C, NumPy, CasADi), the residual of the
updated model is clean, and a failure leaves the model file and code untouched.

One model file carries five active effects (so the regenerated code is checked
for all of their terms); the log has one more, undeclared: arm viscous friction.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pytest

from derive import forces
from derive.model import DEFAULT_MODEL, build_tree, load_model
from derive.simulation import state_derivative
from ssmm.cli import main
from ssmm.data import synth
from ssmm.data.apply import effects_toml

DECLARED = {"rolling_resistance": {"f_rr": 0.03}, "drive_lag": {"T": 0.08},
            "arm_coulomb_friction": {"c": 500.0}, "ground_slope": {"slope_x": 0.05, "slope_y": -0.03},
            "payload": {"mass": 300.0}}
UNDECLARED = {"arm_viscous_friction": {"b": 1500.0}}


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    d = tmp_path_factory.mktemp("apply")
    text = DEFAULT_MODEL.read_text().replace('wheel_contact = "points"', 'wheel_contact = "rim"')
    model = d / "machine.toml"
    model.write_text(text + "\n" + effects_toml(DECLARED))
    log = synth.make_log(synth.Scenario(duration=31.0, effects={**DECLARED, **UNDECLARED}), d / "run.csv")
    return d, model, log


def digest(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_failed_regeneration_restores_the_model(case, monkeypatch, capsys):
    d, model, log = case
    before = digest(model)

    def boom(*a, **k):
        raise RuntimeError("disk full")
    monkeypatch.setattr("ssmm.data.apply.regenerate_all_or_nothing", boom)
    assert main(["identify", str(log), "--model", str(model), "--apply", "--bootstrap", "20"]) == 1
    err = capsys.readouterr().err.strip()
    assert "model file and code untouched" in err and err.count("\n") == 0
    assert digest(model) == before and not (d / "generated").exists()


def test_apply_regenerates_and_closes_the_loop(case, capsys):
    d, model, log = case
    assert main(["identify", str(log), "--model", str(model), "--apply", "--json",
                 "--report", str(d / "report")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["outcome"] == "effect_found" and [e["id"] for e in out["effects"]] == ["arm_viscous_friction"]
    b = out["effects"][0]["parameters"]["b"]
    assert abs(b - 1500.0) < 150.0
    m = load_model(model)                      # the model file now carries it
    assert m.effects["arm_viscous_friction"]["b"] == pytest.approx(b, rel=1e-5)
    assert set(DECLARED) <= set(m.effects)
    text = (d / "report" / "README.md").read_text()
    assert "## Applied" in text and "Residual of the updated model" in text
    # the loop is closed: nothing significant left
    assert main(["identify", str(log), "--model", str(model), "--json", "--bootstrap", "50"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["outcome"] == "no_significant_effect", again
    assert again["rmse_before"]["arm"] <= 1.05 * out["rmse_after"]["arm"]


def test_regenerated_code_carries_every_effect(case):
    """C, NumPy and CasADi state_derivative / inverse_dynamics of the regenerated code
    equal the derivation evaluated numerically with the effects."""
    d, model, _ = case
    gen = d / "generated"
    if not (gen / "manifest_cat262c.json").is_file():
        pytest.skip("needs test_apply_regenerates_and_closes_the_loop")
    from ssmm.backends import load_model as load_generated
    m = load_model(model)
    tree = build_tree(m)
    rng = np.random.default_rng(4)
    nx = load_generated("cat262c", "numpy", gen).signatures["state_derivative"][0][0][1]
    x = np.zeros(nx)
    x[2], x[3], x[11] = 0.6499, 1.0, -0.2
    x[12:23] = rng.normal(size=11) * 0.5
    x[-4:] = [100.0, -50.0, 30.0, 10.0]                   # drive-lag states
    tau, fext, g = rng.normal(size=5) * 200, np.zeros(36), np.array(m.gravity)
    ground = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    want = state_derivative(tree, m.contact, x, tau, fext, g, ground, model=m)
    q, v, vd = x[:12], x[12:23], rng.normal(size=11)
    want_id = forces.inverse_dynamics(tree, q, v, vd, fext, g)
    plain = build_tree(dataclasses.replace(m, effects={}))
    assert not np.allclose(want_id, forces.inverse_dynamics(plain, q, v, vd, fext, g))   # the effects are in there
    for backend in ("numpy", "c", "casadi"):
        gm = load_generated("cat262c", backend, gen)
        got = gm.state_derivative(x, tau, fext, g, ground)
        for a, b in zip(got, want):
            assert np.allclose(a, np.asarray(b, dtype=float), rtol=1e-9, atol=1e-6), backend
        assert np.allclose(gm.inverse_dynamics(q, v, vd, fext, g), want_id, rtol=1e-9, atol=1e-6), backend
