"""The simulator's implicit step (integrator.c method 3) and the emitted contact
Jacobians it uses: the Jacobians against central differences of the emitted functions
they differentiate, the step against a fine-step reference of the explicit method, and
its command-line option."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ssmm.backends import load_model
from ssmm.cli import main
from ssmm.sim import scenario
from ssmm.sim.simulate import Simulator, run_scenario

PERIOD = 2e-3


@pytest.fixture(scope="module")
def numpy_model():
    return load_model("cat262c", "numpy")


def _moving_state(seed=0):
    sim = Simulator()
    x = sim.initial_state(arm=0.35)
    rng = np.random.default_rng(seed)
    x[12:23] += rng.normal(size=11) * 0.3
    return sim, x


def test_contact_linearization_is_contact_kinematics_and_gaps_and_their_v_jacobian(numpy_model):
    m = numpy_model
    sim, x = _moving_state()
    q, v, g = x[:12], x[12:23], sim.ground
    p, pd, depth, vt, jk, jt = m.contact_linearization(q, v, g)
    p0, pd0 = m.contact_kinematics(q, v, g)
    d0, vt0 = m.contact_gaps(q, v, g)
    assert np.allclose(p, p0, atol=1e-14) and np.allclose(pd, pd0, atol=1e-13)
    assert np.allclose(depth, d0, atol=1e-14) and np.allclose(vt, vt0, atol=1e-13)
    from scipy.sparse import csc_matrix
    (shape_k, cp_k, ri_k), (shape_t, cp_t, ri_t) = (m.numpy.PATTERNS["contact_linearization"][o]
                                                    for o in ("dpdot_dv", "dvt_dv"))
    J = csc_matrix((jk, ri_k, cp_k), shape_k).toarray()
    Jt = csc_matrix((jt, ri_t, cp_t), shape_t).toarray()
    assert np.allclose(J @ v, pd.ravel(), atol=1e-12)           # the velocities are linear in v
    assert np.allclose(Jt @ v, vt.ravel(), atol=1e-12)
    h = 1e-6
    for k in range(11):
        e = np.zeros(11)
        e[k] = h
        fd = (m.contact_kinematics(q, v + e, g)[1] - m.contact_kinematics(q, v - e, g)[1]).ravel() / (2 * h)
        assert np.allclose(J[:, k], fd, atol=1e-7)
    assert np.count_nonzero(J) < J.size / 2                     # sparse: a point moves with few joints


@pytest.mark.parametrize("case", ["sticking", "slipping"])
def test_contact_force_jacobian_matches_central_differences(numpy_model, case):
    m = numpy_model
    g = Simulator().ground
    p = np.array([0.3, -0.2, -1.2e-4])                         # 0.12 mm below the flat ground
    pd = np.array([0.01, -0.02, 0.003])
    u = np.array([1e-6, -2e-6]) if case == "sticking" else np.array([2e-4, 1e-4])
    f, _, fn, lam = m.contact_force(p, pd, u, g)
    assert fn[0] > 0 and ((lam[0] == 0) == (case == "sticking"))
    fp, fd_, fu = m.contact_force_jacobian(p, pd, u, g)
    pats = m.numpy.PATTERNS["contact_force_jacobian"]

    def dense(nz, name):
        from scipy.sparse import csc_matrix
        shape, cp, ri = pats[name]
        return csc_matrix((nz, ri, cp), shape).toarray()
    blocks = {"p": dense(fp, "df_dp"), "pdot": dense(fd_, "df_dpdot"), "u": dense(fu, "df_du")}
    args = {"p": p, "pdot": pd, "u": u}
    for name, J in blocks.items():
        scale = np.abs(args[name]).max() * 1e-6
        for k in range(len(args[name])):
            lo, hi = dict(args), dict(args)
            e = np.zeros(len(args[name]))
            e[k] = scale
            lo[name], hi[name] = args[name] - e, args[name] + e
            num = (m.contact_force(hi["p"], hi["pdot"], hi["u"], g)[0]
                   - m.contact_force(lo["p"], lo["pdot"], lo["u"], g)[0]) / (2 * scale)
            assert np.allclose(J[:, k], num, rtol=1e-4, atol=1e-6 * np.abs(J).max()), (case, name, k)


def _figures(traj, after=2.0):
    sel = traj.t >= after
    return traj.v[sel, 3].mean(), traj.fn_wheels[sel].mean(axis=0)


def test_implicit_steps_of_2_ms_keep_speed_and_loads_of_the_fine_reference():
    """straight with a 2 ms control period: semi-implicit Euler at 25 us is the reference;
    the implicit step at 2 ms keeps its speed and wheel loads to 1e-4 (Euler at 1 ms is
    off by a few per cent: the point of the method)."""
    scn = dataclasses.replace(scenario.load("straight"), control_period=PERIOD)
    ref, _ = run_scenario(scn, dt=2.5e-5)
    imp, sim = run_scenario(dataclasses.replace(scn, method="implicit"), dt=PERIOD)
    eul, _ = run_scenario(scn, dt=1e-3)
    assert sim.method == "implicit" and imp.diverged is None
    (v_ref, f_ref), (v_imp, f_imp), (v_eul, _) = _figures(ref), _figures(imp), _figures(eul)
    assert abs(v_imp / v_ref - 1) < 1e-4 and np.max(np.abs(f_imp / f_ref - 1)) < 1e-4
    assert abs(v_eul / v_ref - 1) > 1e-2


def test_implicit_step_lifts_the_wheels_when_the_reference_does():
    """lift_wheel: the front wheels leave the ground for good at the same time (±10 ms) at
    1 ms implicit steps as in the 25 us reference."""
    scn = dataclasses.replace(scenario.load("lift_wheel"), control_period=PERIOD)

    def lift_off(traj):
        off = (traj.fn_wheels[:, :2].min(axis=1) <= 0) & (traj.t > 1.0)
        run = np.convolve(off.astype(int), np.ones(10, dtype=int), "valid")   # 0.1 s at 100 Hz
        return traj.t[np.flatnonzero(run == 10)[0]]
    ref, _ = run_scenario(scn, dt=2.5e-5)
    imp, _ = run_scenario(dataclasses.replace(scn, method="implicit"), dt=1e-3)
    assert abs(lift_off(imp) - lift_off(ref)) <= 0.0101
    assert 2.0 < lift_off(ref) < 3.5


def test_implicit_step_with_run_time_parameters():
    """arm_raise_loaded reads its payload at run time: the implicit step passes it on."""
    scn = dataclasses.replace(scenario.load("arm_raise_loaded"), control_period=PERIOD)
    ref, _ = run_scenario(scn, dt=2.5e-4, duration=2.0)
    imp, sim = run_scenario(dataclasses.replace(scn, method="implicit"), dt=PERIOD, duration=2.0)
    assert sim.c.parameter_names == ["damping", "friction", "payload"]     # the shared run-time set
    assert list(sim.c.params) == [sim.model.value_of(n) for n in sim.c.parameter_names] and sim.c.params[2] == 500.0
    assert np.abs(imp.q[-1, 11] - ref.q[-1, 11]) < 1e-3
    assert np.max(np.abs(imp.fn_wheels[-1] / ref.fn_wheels[-1] - 1)) < 1e-2


def test_method_option(tmp_path, capsys):
    out = tmp_path / "s.csv"
    assert main(["simulate", "--scenario", "rest", "--method", "implicit", "--dt", "1e-3", "--duration", "0.5",
                 "--no-progress", "--out", str(out)]) == 0
    assert "implicit" in capsys.readouterr().out and out.stat().st_size > 0
    assert main(["simulate", "--scenario", "rest", "--method", "backward", "--out", str(tmp_path / "b.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--method: must be one of euler, rk4, implicit, got 'backward'" in err[0]
    assert not (tmp_path / "b.csv").exists()


def test_the_implicit_step_is_compiled_only_when_used():
    """The default simulator library leaves the implicit step (and its generated functions,
    large for many contact points) out, and says so rather than stepping otherwise."""
    from ssmm.sim.errors import ScenarioError
    sim = Simulator()
    assert sim.method == "euler" and not sim.c.implicit
    x = sim.initial_state()
    with pytest.raises(ScenarioError, match="built without the implicit step"):
        sim.c.integrate(x, 1, 1e-3, np.zeros(5), np.zeros(36), sim.gravity, sim.ground, method="implicit")
    assert Simulator(method="implicit").c.implicit


def test_a_model_variant_holds_the_implicit_step_only_for_a_simulator_that_uses_it():
    """A simulation variant (here: another payload) renders the implicit step's functions
    only for method implicit; a simulator asked to step implicitly on the other set says so."""
    from ssmm.sim.errors import ScenarioError
    from ssmm.sim.integrate import IMPLICIT_CALLS
    from ssmm.sim.variants import simulation_variant
    gen, name, mpath = simulation_variant(None, {"parameters": {"payload": 100.0}})
    header = (gen / "c" / f"ssmm_{name}.h").read_text()
    assert "state_derivative(" in header and not any(f"_{f}(" in header for f in IMPLICIT_CALLS)
    with pytest.raises(ScenarioError, match=r"^method implicit: ssmm_cat262c\.h has no contact_force_jacobian, "
                                            r"contact_linearization \(a model variant for the other methods"):
        Simulator(gen, name, mpath, method="implicit")
    gen_i, _, _ = simulation_variant(None, {"parameters": {"payload": 100.0}}, method="implicit")
    assert gen_i != gen and all(f"_{f}(" in (gen_i / "c" / f"ssmm_{name}.h").read_text() for f in IMPLICIT_CALLS)
    assert Simulator(gen_i, name, mpath, method="implicit").c.implicit
