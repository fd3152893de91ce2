"""The Python face of the simulator: controllers as a Program (run in C), a callable,
an object with .torque, a TorqueTable; extra_forces; the zero-order hold."""
import numpy as np
import pytest

from ssmm.sim import scenario
from ssmm.sim.errors import ScenarioError
from ssmm.sim.simulate import Simulator, TorqueTable, run_scenario


@pytest.fixture(scope="module")
def sim():
    return Simulator()


@pytest.fixture(scope="module")
def start(sim):
    scn = scenario.load("straight")
    x0 = sim.initial_state(arm=0.0)
    prog = scn.program()
    sim.settle(x0, prog, 0.3)
    return x0, prog


def test_python_route_equals_c_route(sim, start):
    """The same program through the C loop and through the per-period Python loop
    (forced by a zero extra_forces) gives identical rows."""
    x0, prog = start
    a = sim.run(x0, 0.3, prog)
    b = sim.run(x0, 0.3, prog, extra_forces=lambda t, q, v: np.zeros(36))
    assert a.rows.shape == b.rows.shape == (31, a.rows.shape[1])
    assert np.array_equal(a.rows, b.rows)
    np.testing.assert_array_equal(a.final_state, b.final_state)


def test_callable_object_and_table_agree(sim, start):
    x0, _ = start
    tab_t = [0.0, 0.1, 0.2]
    tab = np.array([[0, 0, 0, 0, 0], [300, 300, 300, 300, -16000], [300, 300, 300, 300, -16000]], float)
    table = TorqueTable(tab_t, tab)

    def f(t, q, v):
        return np.array([np.interp(t, tab_t, tab[:, j]) for j in range(5)])

    class Ctl:
        def torque(self, t, q, v):
            return f(t, q, v)

    r_table = sim.run(x0, 0.25, table)
    r_call = sim.run(x0, 0.25, f)
    r_obj = sim.run(x0, 0.25, Ctl())
    np.testing.assert_allclose(r_call.rows, r_table.rows, rtol=1e-9, atol=1e-9)   # np.interp vs C
    assert np.array_equal(r_call.rows, r_obj.rows)
    # zero-order hold: the torque logged at t = 0.105 s ... is the value at the period start
    assert np.allclose(r_table.tau[10], tab[1])


def test_extra_forces_push(sim, start):
    """A lateral force on the base (as fext, as generalized force, or half in each form)
    moves the machine sideways; the three forms give the same result."""
    x0, prog = start
    F = 2.0e4

    def fext(t, q, v):
        f = np.zeros(36)
        f[4] = F                      # base body: [moment; force] in F1
        return f

    def gen(t, q, v):
        g = np.zeros(11)
        g[4] = F
        return g

    def half_each(t, q, v):           # the pair (fext, Q): half the push in each form
        return 0.5 * fext(t, q, v), 0.5 * gen(t, q, v)

    a = sim.run(x0, 0.3, prog, extra_forces=fext)
    b = sim.run(x0, 0.3, prog, extra_forces=gen)
    c = sim.run(x0, 0.3, prog, extra_forces=half_each)
    assert np.array_equal(a.rows, b.rows) and np.array_equal(a.rows, c.rows)
    assert a.q[-1, 1] - x0[1] > 1e-4              # pushed to +y
    with pytest.raises(ScenarioError, match="or a pair of them, got shape"):
        sim.run(x0, 0.01, prog, extra_forces=lambda t, q, v: (np.zeros(36), np.zeros(3)))


def test_bad_controller_and_table(sim, start):
    x0, _ = start
    with pytest.raises(ScenarioError, match="times must be sorted"):
        TorqueTable([0, 1, 0.5], np.zeros((3, 5)))
    with pytest.raises(ScenarioError, match="must be finite"):
        TorqueTable([0, 1], [[0, 0, 0, 0, np.nan], [0, 0, 0, 0, 0]])
    with pytest.raises(ScenarioError, match="expected 5 finite torques"):
        sim.run(x0, 0.01, lambda t, q, v: np.zeros(4))
    with pytest.raises(ScenarioError, match="duration: must be positive"):
        sim.run(x0, -1.0)


def test_rk4_route(start):
    """The RK4 method runs the same scenario (and agrees with the symplectic Euler
    over a short standing stretch)."""
    scn = scenario.load("rest")
    a, _ = run_scenario(scn, duration=0.3)
    scn.method = "rk4"
    b, _ = run_scenario(scn, duration=0.3)
    np.testing.assert_allclose(a.fn_wheels, b.fn_wheels, rtol=2e-3)


def test_advance_equals_run_with_held_torques(sim, start):
    """Simulator.advance (the loop for outside controllers) steps exactly like run()
    with the same torques held: bit-identical final state; the mean normal forces
    carry the machine; a divergence is reported, not raised; bad x is refused."""
    x0, _ = start
    tau = np.array([200.0, 200.0, 200.0, 200.0, -16000.0])
    x = x0.copy()
    res = sim.advance(x, tau, 800)
    assert res.steps == 800 and res.diverged is None
    ref = sim.run(x0, 800 * sim.dt, lambda t, q, v: tau)
    np.testing.assert_array_equal(x, ref.final_state)
    weight = sim.c.mass_matrix(x0[:sim.nq])[3, 3] * 9.81
    assert abs(res.fn_mean.sum() - weight) < 0.05 * weight
    fn, imu = sim.forces(x)
    assert fn.shape == (sim.nb,) and imu.shape == (3,)
    y = x0.copy()
    down = np.zeros(6 * sim.nb)
    down[5] = -1e9                                   # a giant push down on the base
    bad = sim.advance(y, tau, 400, down, t0=2.0)
    # reported, not raised, naming the quantity (with tyre damping the damping force of the
    # giant push turns the state non-finite before a point sinks 5 cm)
    assert bad.diverged is not None and bad.steps < 400
    assert "penetration" in str(bad.diverged) or "is nan" in str(bad.diverged), bad.diverged
    assert bad.diverged.time > 2.0
    with pytest.raises(ScenarioError, match="advance: x must be"):
        sim.advance(x0[:10].copy(), tau, 10)
    with pytest.raises(ScenarioError, match="steps must be"):
        sim.advance(x0.copy(), tau, 0)


def test_drive_lag_states_are_integrated(tmp_path):
    """A model with the drive_lag effect carries one lag state per wheel after u: a
    torque step reaches the wheels as tau (1 - exp(-t/T)), and the wheels' spin-up
    follows the applied, not the commanded, torque."""
    from derive.model import ROOT
    from ssmm.sim.variants import simulation_variant
    text = (ROOT / "models" / "cat262c.toml").read_text()
    path = tmp_path / "lag.toml"
    path.write_text(text + "\n[effects.drive_lag]\nT = 0.1\n")
    gen, name, mpath = simulation_variant(path, {"contact": {"wheel_contact": "rim"}})
    sim = Simulator(gen, name, mpath)
    assert sim.c.nz == 4
    x0 = sim.initial_state(arm=0.0)
    hold = sim.program()
    hold.set(4, kp=2e5, kd=5e4, gravity_compensation=1, qref=0.0)
    sim.settle(x0, hold, 0.3)
    x0[-4:] = 0.0
    x0[sim.nq:sim.nq + sim.nv] = 0.0
    tau = np.array([400.0, 400.0, 400.0, 400.0, 0.0])     # the arm sags a little: irrelevant here
    for T_end in (0.05, 0.1, 0.3):
        x = x0.copy()
        res = sim.advance(x, tau, int(round(T_end / sim.dt)))
        assert res.diverged is None
        np.testing.assert_allclose(x[-4:], 400.0 * (1 - np.exp(-T_end / 0.1)), rtol=2e-3)
    # early on, the applied torque is small: the wheels barely move compared with no lag
    x_lag = x0.copy()
    sim.advance(x_lag, tau, int(round(0.02 / sim.dt)))
    nolag = Simulator(*simulation_variant(None, {"contact": {"wheel_contact": "rim"}}))
    y = nolag.initial_state(arm=0.0)
    y[:] = x0[:nolag.c.nx]
    nolag.advance(y, tau, int(round(0.02 / sim.dt)))
    assert abs(x_lag[sim.nq + 6]) < 0.25 * abs(y[nolag.nq + 6])


@pytest.mark.parametrize("kw, msg", [
    ({"steps": 2.7}, "steps must be a whole number"),
    ({"steps": True}, "steps must be a whole number"),
    ({"tau": [0.0, 0.0]}, "tau must be 5 finite torques"),
    ({"tau": [0.0, 0.0, np.nan, 0.0, 0.0]}, "tau must be 5 finite torques"),
    ({"fext": np.zeros(5)}, "fext must be 36 finite values"),
])
def test_advance_rejects_bad_inputs(sim, start, kw, msg):
    x0, _ = start
    args = {"tau": np.zeros(5), "steps": 4, "fext": None} | kw
    x = x0.copy()
    with pytest.raises(ScenarioError, match=msg):
        sim.advance(x, args["tau"], args["steps"], args["fext"])
    np.testing.assert_array_equal(x, x0)                 # untouched
