"""[parameters] runtime: model parameters as run-time inputs of the generated functions.

The generated functions of a model that names run-time parameters take a last input
``params``.  Checked here against the derivation evaluated numerically with the
values baked in (derive/, no generated code), across the three targets, against the
code without run-time parameters (params left out = the baked-in values), and in the
simulator against the baked model variant of a scenario.
"""
from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from derive import dynamics as dyn
from derive.model import DEFAULT_MODEL, ModelError, build_tree, load_model
from derive.simulation import state_derivative
from ssmm.backends import load_model as load_generated
from ssmm.sim import scenario
from ssmm.sim.integrate import SIMULATOR, CSim
from ssmm.sim.simulate import Simulator, run_scenario, simulator_for
from ssmm.sim.variants import runtime_variant, variant

NAMES = ["payload", "m1", "friction", "damping"]
G = np.array([0.0, 0.0, -9.81])


# what the tests below call: the simulator's functions (CSim), the forward dynamics'
# derivatives and the control model, in every target (the rest of the set is the same code)
CALLED = (SIMULATOR[0] + ("forward_dynamics_derivatives", "control_dynamics"), None)


@pytest.fixture(scope="module")
def runtime_code():
    gen, name, _, defaults = runtime_variant(DEFAULT_MODEL, {}, NAMES, subset=CALLED)
    return gen, name, defaults


def _random_case(rng, ground):
    x = Simulator().initial_state(arm=float(rng.uniform(-0.5, 0.3)))
    x[2] += float(rng.uniform(-2e-4, 1e-4))               # some wheels in contact, some not
    x[12:23] = rng.normal(size=11) * 0.3
    x[23:] = rng.normal(size=len(x) - 23) * 1e-5
    tau = rng.normal(size=5) * np.array([50, 50, 50, 50, 2e4])
    params = np.array([rng.uniform(0, 800), rng.uniform(1800, 3200), rng.uniform(0.3, 1.0),
                       10 ** rng.uniform(5, 7.5)])
    return x, tau, params


def _derived(model, params, x, tau, ground):
    """state_derivative of derive/ evaluated in floats, the values baked into the tree."""
    tree = build_tree(model, values={"payload": params[0], "m1": params[1]})
    con = dataclasses.replace(model.contact, friction=params[2], damping=params[3])
    return [np.asarray(a, dtype=float) for a in
            state_derivative(tree, con, x, tau, np.zeros(36), G, ground, model=model)]


def test_generated_functions_follow_params_in_every_target(runtime_code):
    gen, name, _ = runtime_code
    model = load_model(DEFAULT_MODEL)
    ground = Simulator().ground
    targets = {b: load_generated(name, b, gen) for b in ("numpy", "c", "casadi")}
    rng = np.random.default_rng(7)
    for _ in range(12):
        x, tau, p = _random_case(rng, ground)
        ref = _derived(model, p, x, tau, ground)
        tree = build_tree(model, values={"payload": p[0], "m1": p[1]})
        q, v = x[:12], x[12:23]
        for backend, m in targets.items():
            got = m.state_derivative(x, tau, np.zeros(36), G, ground, p)
            for r, g in zip(ref, got):
                assert np.allclose(g, r, rtol=1e-11, atol=1e-9 * max(1.0, np.abs(r).max())), backend
            H = m.mass_matrix(q, p)
            assert np.allclose(H, np.asarray(dyn.crba(tree, q), dtype=float), rtol=1e-12, atol=1e-9), backend
            vd = m.forward_dynamics(q, v, tau, np.zeros(36), G, p)
            assert np.allclose(vd, np.asarray(dyn.aba(tree, q, v, tau, np.zeros(36), G), dtype=float),
                               rtol=1e-10, atol=1e-9), backend


def test_params_change_the_result_and_left_out_are_the_baked_values(runtime_code):
    """Without params the runtime code is the built-in code (generated/); with other values
    it differs (the parameters do reach the functions)."""
    gen, name, defaults = runtime_code
    rt, built_in = load_generated(name, "c", gen), load_generated(name, "c")
    assert rt.parameters == tuple(NAMES) and list(rt.params_default) == defaults == [0.0, 2389.0, 0.8, 1e7]
    assert built_in.parameters == () and "params" not in [n for n, _ in built_in.signatures["forward_dynamics"][0]]
    ground = Simulator().ground
    x, tau, p = _random_case(np.random.default_rng(3), ground)
    q, v = x[:12], x[12:23]
    a = rt.state_derivative(x, tau, np.zeros(36), G, ground)
    b = built_in.state_derivative(x, tau, np.zeros(36), G, ground)
    for u, w in zip(a, b):
        assert np.allclose(u, w, rtol=1e-12, atol=1e-9)
    assert np.allclose(rt.forward_dynamics_derivatives(q, v, tau, np.zeros(36), G)[0],
                       built_in.forward_dynamics_derivatives(q, v, tau, np.zeros(36), G)[0], rtol=1e-10, atol=1e-8)
    other = rt.state_derivative(x, tau, np.zeros(36), G, ground, p)[0]
    assert np.abs(other - a[0]).max() > 1e-3
    # the control model is built at the defaults: no params
    assert [n for n, _ in rt.signatures["control_dynamics"][0]][-1] != "params"
    header = (gen / "c" / f"ssmm_{name}.h").read_text()
    assert "#define SSMM_CAT262C_NPARAMS 4" in header and "params[1] = m1 (default 2389.0)" in header
    assert "`m1` | 2389.0" in (gen / "README.md").read_text()


def test_forward_dynamics_derivatives_at_other_params_match_finite_differences(runtime_code):
    gen, name, _ = runtime_code
    m = load_generated(name, "numpy", gen)
    ground = Simulator().ground
    x, tau, p = _random_case(np.random.default_rng(11), ground)
    q, v = x[:12], x[12:23]
    _, dv, dtau, _ = m.forward_dynamics_derivatives(q, v, tau, np.zeros(36), G, p)
    h = 1e-6
    for k in range(11):
        e = np.zeros(11)
        e[k] = h
        fd = (m.forward_dynamics(q, v + e, tau, np.zeros(36), G, p)
              - m.forward_dynamics(q, v - e, tau, np.zeros(36), G, p)) / (2 * h)
        assert np.allclose(dv[:, k], fd, rtol=1e-5, atol=1e-6)
    for k in range(5):
        e = np.zeros(5)
        e[k] = 1.0                                              # linear in tau
        fd = (m.forward_dynamics(q, v, tau + e, np.zeros(36), G, p)
              - m.forward_dynamics(q, v, tau - e, np.zeros(36), G, p)) / 2
        assert np.allclose(dtau[:, k], fd, rtol=1e-8, atol=1e-10)


def test_a_runtime_simulation_equals_the_baked_variant():
    """arm_raise_loaded's payload = 500 kg baked into a model variant, and read at run time
    (what a scenario's numeric [model] overrides now are): the same trajectory."""
    scn = scenario.load("arm_raise_loaded")
    gen, name, src = variant(DEFAULT_MODEL, scn.model, subset=SIMULATOR)
    baked_sim = Simulator(gen, name, src, gravity=scn.gravity, ground=scn.ground, dt=scn.dt, method=scn.method,
                          control_period=scn.control_period, max_penetration=scn.max_penetration)
    assert baked_sim.c.nparams == 0
    baked, _ = run_scenario(scn, duration=1.0, sim=baked_sim)
    sim = simulator_for(scn)
    # the payload overridden, read at run time with the shared set (tyre damping and friction
    # at the model file's values: ssmm/sim/variants.py SHARED_RUNTIME)
    assert sim.c.parameter_names == ["damping", "friction", "payload"] and list(sim.c.params) == [1e7, 0.8, 500.0]
    assert sim.model.value_of("payload") == 500.0          # the model the simulator's numbers use
    rt, _ = run_scenario(scn, duration=1.0, sim=sim)
    assert baked.q.shape == rt.q.shape
    assert np.abs(baked.q - rt.q).max() < 1e-9 and np.abs(baked.fn - rt.fn).max() < 1e-4
    light, _ = run_scenario(scenario.load("arm_raise"), duration=1.0)
    assert np.abs(light.fn - rt.fn).max() > 100.0           # the payload does act


def test_csim_refuses_params_of_the_wrong_size(runtime_code):
    gen, name, _ = runtime_code
    with pytest.raises(ValueError, match=r"params must have shape \(4,\)"):
        CSim(gen, name, params=[1.0, 2.0])
    m = load_generated(name, "numpy", gen)
    with pytest.raises(ValueError, match="forward_dynamics: params must have a last axis of size 4"):
        m.forward_dynamics(np.zeros(12), np.zeros(11), np.zeros(5), np.zeros(36), G, [1.0])


@pytest.mark.parametrize("runtime, message", [
    ('"m1"', "parameters.runtime: expected a list of parameter names, got 'm1'"),
    ('["m1", "m1"]', "parameters.runtime[1]: 'm1' given twice"),
    ('["mass_of_base"]', "parameters.runtime[0]: unknown parameter 'mass_of_base' (parameters: a, b, c,"),
    ('[1.5]', "parameters.runtime: expected a list of parameter names, got [1.5]"),
])
def test_bad_runtime_lists_one_line_exit_2(tmp_path, runtime, message):
    text = DEFAULT_MODEL.read_text().replace("[parameters]\n", f"[parameters]\nruntime = {runtime}\n", 1)
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(ModelError, match="^" + str(path).replace(".", r"\.") + ": " + message.replace("[", r"\[")
                       .replace("]", r"\]").replace("(", r"\(").replace(")", r"\)")):
        load_model(path)
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "ssmm.cli", "regenerate", "--model", str(path), "--out", str(out)],
                         capture_output=True, text=True)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and message in res.stderr
    assert not out.exists()


def test_a_parameter_named_like_a_contact_constant_is_refused(tmp_path):
    text = DEFAULT_MODEL.read_text().replace("[parameters]\n", "[parameters]\nruntime = [\"friction\"]\n"
                                             "friction = 0.5\n", 1)
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(ModelError, match="both a parameter and a contact constant"):
        load_model(path)
