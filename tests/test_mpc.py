"""The control-oriented model, the NMPC on it, closed loop against the full simulator.

Stated bounds (checked below):
* closed loop, the default task (2 m straight, then a 15 m-radius left curve at 1 m/s while
  raising 500 kg from 0.3 to -0.5 rad), full simulator with continuous rim wheels and the task's
  tyre damping, 10 s: F1-origin tracking error <= 5 cm at every MPC step, arm within 0.05 rad of
  its reference at the end of the raise; no limit violated in the plant: every wheel's
  instantaneous normal force >= the 800 N margin at every logged sample (100 Hz), arm angle, arm
  rate and torques inside their limits; with the paper's contact damping the same run is
  reported to violate the margin (the rear wheels flutter while sliding, see
  tests/test_sim_physics.py::test_sliding_turn_flutters_with_the_papers_damping);
* offset-free: an injected base wrench recovered to 1 % on the control-model plant; on the full
  simulator the estimator cuts the rms tracking error of the curve task by at least 25 %;
* slope task (10 % uphill): tracking <= 5 cm with the terrain known; hidden from the controller,
  the estimator finds the slope's pull within 3 % and tracking stays <= 5 cm;
* open loop, 0.6 s (wheels +300 N m, arm raising): control model vs full simulator from matched
  states: |dx| <= 1 cm, |dvx| <= 2 cm/s, |dq_arm| <= 0.02 rad, |ddq_arm| <= 0.05 rad/s, wheel
  loads (means over each 40 ms sample) within 1 kN.
"""
import dataclasses
import json
import math
import os
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

os.environ.setdefault("SSMM_MPC_CFLAGS", "-O0")      # compiles in seconds; the same code as -O1

from derive import control_model as ctl            # noqa: E402
from derive.ground import FLAT                     # noqa: E402
from derive.model import ROOT, load_model          # noqa: E402

BOUND_TRACK_M = 0.05


@pytest.fixture(scope="module")
def cm():
    from ssmm.mpc.controller import ControlModel
    return ControlModel()


@pytest.fixture(scope="module")
def task():
    from ssmm.mpc.task import load_task
    return load_task("straight")


@pytest.fixture(scope="module")
def mpc(cm, task):
    from ssmm.mpc.controller import MPC
    return MPC(task, cm)


# --- the control model ----------------------------------------------------------------
def test_generated_control_model_matches_its_derivation(cm):
    """The emitted control_dynamics / wheel_loads equal derive/control_model.py run on floats."""
    lay = ctl.layout(load_model())
    rng = np.random.default_rng(6)
    for _ in range(20):
        xc = np.zeros(15)
        xc[:3] = rng.normal(size=3) * [2, 2, 0.02] + [0, 0, 0.62]
        q = rng.normal(size=4) * [1, 0.02, 0.02, 0.5] + [1, 0, 0, 0]
        xc[3:7] = q / np.linalg.norm(q)
        xc[7] = rng.uniform(-0.9, 0.38)
        xc[8:] = rng.normal(size=7) * 0.3
        tau = rng.normal(size=5) * [500, 500, 500, 500, 2e4]
        payload, fext = rng.uniform(0, 800), rng.normal(size=6) * 100
        ground = np.array([0.01, 0.02, -0.01, 0.1, 1.0, 0.5, 2.0])
        ref_xd, ref_fn = ctl.control_dynamics(lay, xc, tau, np.array([payload]), fext, cm.gravity, ground)
        xd, fn = cm.f(xc, tau, payload, fext, cm.gravity, ground)
        np.testing.assert_allclose(np.asarray(xd).ravel(), ref_xd, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(np.asarray(fn).ravel(), ref_fn, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(cm.wheel_loads(xc, ground), ref_fn, rtol=1e-9, atol=1e-6)


def test_control_model_statics(cm):
    """At rest the wheel loads carry the machine and the payload; the arm needs its hold torque."""
    for payload, q_arm in ((0.0, 0.3), (500.0, 0.0), (500.0, -0.5)):
        xe, tau_arm, fn = cm.equilibrium(q_arm, payload)
        weight = (cm.layout.mass + payload) * 9.81
        assert abs(fn.sum() - weight) < 1e-6 * weight
        xd = np.asarray(cm.f(xe, [0, 0, 0, 0, tau_arm], payload, np.zeros(6), cm.gravity, FLAT)[0]).ravel()
        assert np.abs(xd[8:]).max() < 1e-6
        assert abs(tau_arm - cm.hold_torque(xe, payload)) < 0.02 * abs(tau_arm)
        # the soft spring: about 3 cm sink at the nominal load
        assert 0.015 < 0.65 - xe[2] < 0.05


# --- the OCP -----------------------------------------------------------------------------
def test_ocp_jacobians_come_from_the_generated_functions(mpc, cm, task):
    """The shooting step is code-generated from the generated SX function and its Jacobian is
    compiled AD (an external jac_F, so CasADi never falls back to finite differences); the NLP's
    constraint Jacobian equals CasADi AD of the generated function."""
    from ssmm.mpc.compiled import rk4_step
    assert mpc.F.class_name() == "External" and mpc.F.jacobian().class_name() == "External"
    assert mpc.F.jacobian().name() == "jac_F" and mpc.Lw.jacobian().name() == "jac_Lw"
    F_sx = rk4_step(cm.f, mpc.dt, cm.gravity, mpc.ground)          # straight from the generated module
    xe, tau_arm, _ = cm.equilibrium(0.2, task.payload)
    xe[11] = 0.7
    X, U, P = ca.MX.sym("x", 15), ca.MX.sym("u", 5), ca.MX.sym("p")
    jac_sx = ca.Function("j", [X, U, P], [ca.jacobian(F_sx(X, U, P, ca.DM.zeros(6)), ca.vertcat(X, U))])
    jac_fg = mpc.solver.get_function("nlp_jac_fg")
    w = mpc.initial_guess(xe, task.payload)
    p, _, _ = mpc.params(0.0, task.payload, xe)
    Jg = np.asarray(ca.DM(jac_fg(w, p)[3]))
    # stage 1's gap rows follow stage 0's 15 gap + 8 traction rows: x_2 - F(x_1, u_1)
    r0 = 15 + 8
    x1, u1 = w[mpc.ix[1]], w[mpc.iu[1]]
    ref = np.asarray(jac_sx(x1, u1 * mpc.tau_max, task.payload))
    got = -np.hstack([Jg[r0:r0 + 15][:, mpc.ix[1]], Jg[r0:r0 + 15][:, mpc.iu[1]] / mpc.tau_max])
    np.testing.assert_allclose(got, ref, rtol=1e-8, atol=1e-9)
    assert np.abs(ref).max() > 0.5


@pytest.mark.parametrize("name", ["straight", "default"])
def test_cold_start_converges(cm, name):
    from ssmm.mpc.controller import MPC
    from ssmm.mpc.task import load_task
    task = load_task(name)
    m = MPC(task, cm)
    xe, _, _ = cm.equilibrium(task.arm.start, task.payload)
    ok, status, w, st, ms, cost, viol = m.solve(0.0, xe, task.payload, warm=False)
    assert ok and st["success"], status
    assert viol < 1e-6
    Xp, Up = m.plan()
    assert np.all(np.abs(Up) <= m.tau_max * (1 + 1e-9))
    assert min(cm.wheel_loads(x).min() for x in Xp[1:]) >= task.limits.load_margin - 1e-3


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_other_solvers_agree_on_the_first_step(cm, task, mpc, solver):
    from ssmm.mpc.controller import MPC
    m = MPC(task, cm, solver=solver)
    xe, _, _ = cm.equilibrium(task.arm.start, task.payload)
    ok, status, *_ = m.solve(0.0, xe, task.payload, warm=False)
    ok2, *_ = mpc.solve(0.0, xe, task.payload, warm=False)
    assert ok and ok2, status
    np.testing.assert_allclose(m.plan()[1][0], mpc.plan()[1][0], rtol=0, atol=5.0)   # N m


def test_runtime_infeasibility_falls_back_then_recovers(cm, task):
    """The arm at its limit moving outwards fast cannot stop in time: no solution;
    the controller says so, brakes and holds the arm, and recovers from a good state."""
    from ssmm.mpc.controller import MPC
    m = MPC(task, cm)
    xe, _, _ = cm.equilibrium(-0.899, task.payload)
    xe[14] = -1.0                       # twice the rate limit, 1 mrad from the arm limit
    xe[11] = 0.5
    tau, info = m.step(0.0, xe, task.payload)
    assert info.status == "safe_fallback" and "solver" in info.message
    assert np.all(np.abs(tau) <= m.tau_max + 1e-9)
    assert tau[4] > cm.hold_torque(xe, task.payload)      # decelerates the arm (towards lowering)
    assert np.all(tau[:4] < 0)                             # brakes
    xg, _, _ = cm.equilibrium(task.arm.start, task.payload)
    tau, info = m.step(0.0, xg, task.payload)
    assert info.status == "ok"
    assert np.all(m.estimator.d == 0)       # not consecutive samples: no disturbance read into the jump


# --- against the full simulator ---------------------------------------------------------------
@pytest.fixture(scope="module")
def rim_plant(cm, task):
    from ssmm.mpc.plant import SimPlant
    return SimPlant(task, cm, "rim")


def test_control_model_agrees_with_the_simulator_open_loop(cm, task, rim_plant):
    plant = rim_plant
    x_model = plant.reset()
    (hold,) = cm.hold_torque(x_model, task.payload)          # the one manipulator joint: the arm
    tau = np.array([300.0, 300.0, 300.0, 300.0, hold - 8000.0])
    for _ in range(15):                                      # 0.6 s in 40 ms samples
        plant.advance(tau, 0.04, 0.04)
        x_model = cm.rk4(x_model, tau, task.payload, 0.04, substeps=16)
        x_plant = plant.measure()
        assert abs(x_plant[0] - x_model[0]) <= 0.01
        assert abs(x_plant[11] - x_model[11]) <= 0.02
        assert abs(x_plant[7] - x_model[7]) <= 0.02
        assert abs(x_plant[14] - x_model[14]) <= 0.05
        assert np.abs(plant.avg_fn - cm.wheel_loads(x_model)).max() <= 1000.0
    assert x_plant[0] > 0.05 and x_plant[7] < 0.2          # it did move


def test_closed_loop_tracks_within_bound_and_respects_limits(cm):
    from ssmm.mpc.run import run
    from ssmm.mpc.task import load_task
    task = load_task("default")
    assert task.path.radius > 0 and task.payload > 0 and task.plant.kind == "file"
    res = run(task, cm=cm)                  # the plant takes its contact from the model file
    s = res.summary
    assert "D = 1e+07" in res.plant_description and "continuous rim" in res.plant_description
    assert s["steps"]["ok"] == len(res.steps), res.events
    assert s["tracking_max_m"] <= BOUND_TRACK_M, s
    assert s["violations"] == 0, s["violations_by_limit"]
    rows, L, c = res.rows, task.limits, res.layout
    q_arm = rows[:, c.joint_q("arm")]
    assert rows[:, c.wheel_fn].min() >= L.load_margin                  # instantaneous, every wheel
    assert np.abs(rows[:, c.wheel_tau]).max() <= L.wheel_torque + 1e-6
    assert np.abs(rows[:, c.joint_tau("arm")]).max() <= L.arm_torque + 1e-6
    assert L.arm_min <= q_arm.min() and q_arm.max() <= L.arm_max
    assert np.abs(rows[:, c.joint_v("arm")]).max() <= L.arm_rate * 1.05
    t_end = task.arm.t_start + task.arm.t_raise
    k = np.searchsorted(rows[:, 0], min(t_end, rows[-1, 0]))
    assert abs(q_arm[k] - task.arm_ref(rows[k, 0])) <= 0.05
    assert rows[-1, c.base("x")] > 8.0 and rows[-1, c.base("y")] > 1.2     # it drove into the curve


def test_closed_loop_on_the_32_point_plant(cm):
    """The paper's 32-point polygon wheels as the plant (its model file, models/cat262c_paper.toml,
    with the built-in file's tyre damping D = 1e7: [plant] model and contact_damping): the
    loop still tracks (max error <= 5 cm) with every step solved and the torque and arm
    limits kept, but the load margin is not kept — the polygon wheels hop (2.2 mm of
    height change per vertex against a 0.1 mm static sink), which no 25 Hz controller can
    prevent; the summary counts it, per MPC step, from the plant's loads.  The first 4 s of
    the task (100 MPC steps: the start, the arm's lift, the hops from the first second on;
    the same assertions hold over the whole 10-s task, at 2.5 times the cost)."""
    from ssmm.mpc.run import run
    from ssmm.mpc.task import load_task
    task = load_task("default")
    task = dataclasses.replace(task, plant=dataclasses.replace(task.plant, model="cat262c_paper", contact_damping=1e7))
    res = run(task, cm=cm, duration=4.0)
    s = res.summary
    assert "model cat262c_paper, 32-point polygon wheels, 137 contact points, contact damping D = 1e+07" \
        in res.plant_description
    assert s["steps"]["ok"] == len(res.steps), res.events
    assert s["tracking_max_m"] <= BOUND_TRACK_M, s
    v = s["violations_by_limit"]
    assert v["arm_angle"] == v["arm_rate"] == v["wheel_torque"] == v["arm_torque"] == 0, v
    assert v["load_margin"] > 0 and res.rows[:, res.layout.wheel_fn].min() == 0    # wheels in the air
    assert s["no_load_share"] > 0.2


def _closed_loop_on_model_plant(cm, task, d, steps=75):
    """Closed loop on the control model as plant with a wrench d = (m_z, f_x, f_y) acting at
    the contact plane; returns the final estimate and tracking error."""
    from ssmm.mpc.controller import MPC
    from ssmm.mpc.estimator import wrench
    from ssmm.mpc.plant import ModelPlant
    plant = ModelPlant(task, cm)
    plant.fext = np.array(wrench(d, cm.contact_height), dtype=float)
    m = MPC(task, cm)
    x = plant.reset()
    for k in range(steps):
        tau, info = m.step(k * m.dt, x, task.payload)
        assert info.status == "ok"
        plant.advance(tau, m.dt, m.dt)
        x = plant.measure()
    ref = task.reference([steps * m.dt])[0]
    return m.estimator.d, math.hypot(x[0] - ref[0], x[1] - ref[1])


def test_disturbance_estimator_recovers_an_injected_wrench(cm, task):
    """Offset-free MPC: a constant wrench on the base of the plant (here the control model
    itself, so the truth is known) is recovered to 1 %, and the tracking error returns to
    the undisturbed level; with the estimator off the error stays ~2.5 times larger;
    without a disturbance the estimate stays at zero (nothing invented)."""
    true = np.array([1500.0, -1200.0, 300.0])                      # m_z, f_x, f_y
    assert task.mpc.disturbance_gain > 0
    d, err = _closed_loop_on_model_plant(cm, task, true)
    np.testing.assert_allclose(d, true, rtol=0.01)
    d0, err0 = _closed_loop_on_model_plant(cm, task, np.zeros(3))
    assert np.abs(d0).max() < 5.0                                   # N, N m
    off = dataclasses.replace(task, mpc=dataclasses.replace(task.mpc, disturbance_gain=0.0))
    _, err_off = _closed_loop_on_model_plant(cm, off, true)
    assert err < 1.5 * err0 + 1e-3 and err_off > 2 * err


def test_the_disturbance_estimate_reaches_the_ocp(mpc, cm, task):
    """The NLP's shooting gaps use the estimate: with fext set, g's first gap equals
    x_1 - F(x_0, u_0, payload, fext) of the generated model's RK4 step."""
    from ssmm.mpc.compiled import rk4_step
    F_sx = rk4_step(cm.f, mpc.dt, cm.gravity, mpc.ground)
    xe, _, _ = cm.equilibrium(0.2, task.payload)
    w = mpc.initial_guess(xe, task.payload)
    saved = mpc.fext.copy()
    try:
        mpc.fext = np.array([100.0, -300.0, 2000.0, -1500.0, 400.0, 0.0])
        p, _, _ = mpc.params(0.0, task.payload, xe)
    finally:
        mpc.fext = saved
    g = np.asarray(mpc.solver.get_function("nlp_jac_fg")(w, p)[2]).ravel()
    u0 = w[mpc.iu[0]] * mpc.tau_max
    gap = w[mpc.ix[1]] - np.asarray(F_sx(xe, u0, task.payload, [100.0, -300.0, 2000.0, -1500.0, 400.0, 0.0])).ravel()
    np.testing.assert_allclose(g[:15], gap, atol=1e-9)
    gap0 = w[mpc.ix[1]] - np.asarray(F_sx(xe, u0, task.payload, np.zeros(6))).ravel()
    assert np.abs(gap - gap0).max() > 1e-3                          # the wrench matters


def test_disturbance_estimate_improves_tracking_on_the_full_simulator(cm):
    """Against the full simulator (curve task) the estimator finds the turning resistance
    the control model underestimates (a yaw moment against the turn, m_z < 0 in a left
    turn) and the tracking error drops."""
    from ssmm.mpc.run import run
    from ssmm.mpc.task import load_task
    task = load_task("default")
    on = run(task, plant_kind="rim", cm=cm).summary
    off_task = dataclasses.replace(task, mpc=dataclasses.replace(task.mpc, disturbance_gain=0.0))
    off = run(off_task, plant_kind="rim", cm=cm).summary
    assert on["disturbance_final"]["mz_Nm"] < -1000.0
    assert on["tracking_rms_m"] < 0.75 * off["tracking_rms_m"], (on["tracking_rms_m"], off["tracking_rms_m"])
    assert on["violations"] == off["violations"] == 0


def test_equilibrium_on_a_slope(cm):
    """On a 10 % slope the rest pose tilts with the ground and the wheels carry W cos(θ);
    facing uphill the traction that holds the machine moves load to the rear axle; on
    level ground nothing changes with heading or position."""
    from ssmm.mpc.plant import rest_rotation
    slope = np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 1.0])
    weight = (cm.layout.mass + 500.0) * 9.81
    from derive.spatial import quat_to_rot
    xf, _, flat = cm.equilibrium(0.3, 500.0)
    xe, _, up = cm.equilibrium(0.3, 500.0, slope, 3.0, 2.0, 0.0)
    assert abs(up.sum() - weight * math.cos(math.atan(0.1))) < 1e-6 * weight
    assert up[2] > flat[2] + 1000.0 and up[0] < flat[0] - 1000.0
    # the body's tilt against the ground normal is about its tilt on level ground (the soft
    # front tyres sink more), not the slope's 5.7 degrees
    tilt = lambda x, n: math.degrees(math.acos(np.array(quat_to_rot(*x[3:7]), dtype=float)[:, 2] @ n))  # noqa: E731
    n = np.array([-0.1, 0.0, 1.0]) / math.sqrt(1.01)
    assert abs(tilt(xe, n) - tilt(xf, np.array([0.0, 0.0, 1.0]))) < 0.5
    Rr = rest_rotation(slope, 3.0, 2.0, 0.7)
    np.testing.assert_allclose(Rr[:, 2], n, atol=1e-12)
    np.testing.assert_allclose(Rr.T @ Rr, np.eye(3), atol=1e-12)
    assert abs(Rr[:, 0] @ n) < 1e-12 and abs(math.atan2(Rr[1, 0], Rr[0, 0]) - 0.7) < 0.01
    _, _, moved = cm.equilibrium(0.3, 500.0, np.array([0.0, 0, 0, 0, 0, 0, 1.0]), 5.0, -3.0, 1.2)
    np.testing.assert_allclose(moved, flat, rtol=1e-6)


def test_closed_loop_up_a_slope_known_and_unknown(cm):
    """The slope task (10 % uphill, bucket raise) on the full simulator: with the terrain
    known to the controller it tracks within 5 cm, loads above the margin; with the
    controller assuming level ground the disturbance estimator finds the slope's pull
    (m g sin θ against the motion, within 3 %) and keeps the tracking within 5 cm, while
    the same controller without the estimator lags more than twice as much."""
    from ssmm.mpc.run import run
    from ssmm.mpc.task import load_task
    task = load_task("slope")
    assert task.plant.slope_x == 0.1 and task.mpc.terrain == "known"
    known = run(task, plant_kind="rim", cm=cm)
    s = known.summary
    assert s["violations"] == 0 and s["tracking_max_m"] <= BOUND_TRACK_M, s
    assert known.rows[:, known.layout.wheel_fn].min() >= task.limits.load_margin
    blind = dataclasses.replace(task, mpc=dataclasses.replace(task.mpc, terrain="flat"))
    est = run(blind, plant_kind="rim", cm=cm).summary
    pull = (cm.layout.mass + task.payload) * 9.81 * math.sin(math.atan(0.1))
    assert abs(est["disturbance_final"]["fx_N"] + pull) < 0.03 * pull, est["disturbance_final"]
    assert est["violations"] == 0 and est["tracking_max_m"] <= BOUND_TRACK_M, est
    off = dataclasses.replace(blind, mpc=dataclasses.replace(blind.mpc, disturbance_gain=0.0))
    lag = run(off, plant_kind="rim", cm=cm).summary
    assert lag["tracking_rms_m"] > 2 * est["tracking_rms_m"], (lag["tracking_rms_m"], est["tracking_rms_m"])


def test_infeasible_limits_fall_back_safely(cm):
    """Limits the machine cannot meet (load margin above the static rear load): reported, the
    safe action brakes and holds the arm for the whole run, the log says so."""
    from ssmm.mpc.run import run, write_outputs
    from ssmm.mpc.task import load_task
    bad = load_task("infeasible_load")
    res = run(bad, plant_kind="model", duration=0.4, cm=cm)
    s = res.summary
    assert "infeasible task" in s["infeasible"] and "load margin" in s["infeasible"]
    assert s["steps"]["safe_fallback"] == len(res.steps) > 0
    assert any("safe action" in e for e in res.events)
    assert abs(res.rows[-1, res.layout.joint_q("arm")] - bad.arm.start) < 0.02             # the arm held
    assert np.abs(res.rows[:, res.layout.tau]).max() <= bad.limits.arm_torque
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        files = write_outputs(res, d, plots=False)
        text = files["mpc"].read_text()
        assert "safe_fallback" not in text.splitlines()[0]
        assert all(line.split(",")[1] == "2" for line in text.splitlines()[1:])   # status column
        assert json.loads(files["summary"].read_text())["infeasible"]


def test_infeasible_reference_is_reported():
    from ssmm.mpc.controller import ControlModel
    from ssmm.mpc.layout import bind
    from ssmm.mpc.task import load_task
    bad = load_task("infeasible_reference")
    assert any("outside the arm limits" in p for p in bad.reference_problems(bind(ControlModel(), bad).joints))


# --- the command line ---------------------------------------------------------------------------
def _ssmm(*args):
    """`ssmm mpc ARGS` in a new process (the command as a user runs it)."""
    return subprocess.run([sys.executable, "-m", "ssmm.cli", "mpc", *args], capture_output=True, text=True,
                          cwd=ROOT, env=dict(os.environ))


def _main(*args):
    """`ssmm mpc ARGS` through ssmm.cli.main in this process (exit code, stdout, stderr as
    _ssmm's; no interpreter start-up and imports of ~2.5 s a call)."""
    import contextlib
    import io
    from ssmm.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["mpc", *args])
    return subprocess.CompletedProcess(["ssmm", "mpc", *args], rc, out.getvalue(), err.getvalue())


@pytest.mark.parametrize("args, msg", [
    (["--horizon", "x"], "--horizon: expected an integer"),
    (["--dt", "0"], "--dt: must be in"),
    (["--plant", "wheels"], "--plant: unknown plant"),
    (["--solver", "snopt"], "--solver: unknown solver"),
    (["--scenario", "no_such_task"], "no such MPC scenario"),
])
def test_cli_rejects_bad_options(args, msg):
    from ssmm.cli import main
    import contextlib
    import io
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["mpc", *args]) == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and msg in lines[0]


def test_cli_json_summary(tmp_path):
    res = _ssmm("--scenario", "straight", "--plant", "model", "--duration", "0.4", "--json", "--no-plots",
                "--quiet", "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    assert set(d) == {"tracking_rms_m", "tracking_max_m", "min_wheel_load_N", "violations", "solve_ms_median",
                      "solve_ms_p95", "solver", "horizon", "dt_s"}
    assert d["solver"] == "sqp" and d["horizon"] == 25 and d["dt_s"] == 0.04
    assert (tmp_path / "straight_log.csv").is_file() and (tmp_path / "straight_mpc.csv").is_file()
    steps = (tmp_path / "straight_mpc.csv").read_text().splitlines()
    head = steps[0].split(",")
    assert head[:3] == ["t", "status", "solve_ms"] and {"dist_mz", "dist_fx", "dist_fy", "tau_arm"} <= set(head)
    last = dict(zip(head, steps[-1].split(",")))
    final = json.loads((tmp_path / "straight_summary.json").read_text())["disturbance_final"]
    assert float(last["dist_fx"]) == final["fx_N"]            # the estimate the last step used


def test_mpc_on_another_model_file(tmp_path, cm):
    """--model: the control model is generated from the given file (here a 311 kg heavier
    base): its static loads carry the new weight, and the closed loop runs."""
    from ssmm.mpc.controller import ControlModel
    text = (ROOT / "models" / "cat262c.toml").read_text()
    assert "\nm1 = 2389.0" in text
    heavy = tmp_path / "heavy.toml"
    heavy.write_text(text.replace("\nm1 = 2389.0", "\nm1 = 2700.0"))
    cm_h = ControlModel(heavy)
    _, _, fn = cm_h.equilibrium(0.0, 0.0)
    _, _, fn0 = cm.equilibrium(0.0, 0.0)
    assert abs(fn.sum() - fn0.sum() - 311.0 * 9.81) < 1.0
    res = _main("--model", str(heavy), "--plant", "model", "--duration", "0.2", "--json", "--no-plots",
                "--quiet", "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["violations"] == 0


def test_a_plant_model_with_other_joints_is_refused_before_rendering(tmp_path, cm, monkeypatch):
    from ssmm.mpc import plant
    from ssmm.mpc.plant import SimPlant
    from ssmm.mpc.task import TaskError, load_task
    text = (ROOT / "models" / "cat262c.toml").read_text()
    bucket = tmp_path / "bucket.toml"
    bucket.write_text(text.replace("enabled = false", "enabled = true"))
    monkeypatch.setattr(plant, "simulation_variant", lambda *a, **k: pytest.fail("rendered"))
    task = load_task("default")
    task = dataclasses.replace(task, plant=dataclasses.replace(task.plant, model=str(bucket)))
    with pytest.raises(TaskError, match=r"^plant.model: bucket.toml has 6 joints, the controller's model 5$"):
        SimPlant(task, cm)


@pytest.mark.parametrize("model, msg", [
    ("paper_closed_forms", "paper_closed_forms.toml: control model: the model has no rim-contact wheels"),
    ("bucket", "joints.bucket.torque: cat262c gives no effort limit for bucket: set one"),
])
def test_mpc_refuses_a_model_it_cannot_control(tmp_path, model, msg):
    """A model without rim-contact wheels has no control model; the CAT with its bucket joint
    enabled has a second manipulator joint whose torque neither the model nor the task bounds.
    One line naming the file or the field, exit status 2, nothing written."""
    path = ROOT / "models" / f"{model}.toml"
    if model == "bucket":
        path = tmp_path / "bucket.toml"
        path.write_text((ROOT / "models" / "cat262c.toml").read_text().replace("enabled = false", "enabled = true"))
    res = _main("--model", str(path), "--plant", "model", "--quiet", "--out", str(tmp_path / "out"))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and msg in lines[0], lines
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("body, msg", [
    ("[mpc]\ndisturbance_gain = 1.5\n", "mpc.disturbance_gain: must be in [0, 1]"),
    ("[mpc]\ndisturbance_gain = true\n", "mpc.disturbance_gain: expected a number, got True"),
    ("[arm]\nt_start = -1.0\n", "arm.t_start: must be >= 0"),
    ("[plant]\ncontact_damping = -1.0\n", "plant.contact_damping: must be >= 0"),
    ("[plant]\nslope_x = 0.8\n", "plant.slope_x: must be within"),
    ('[mpc]\nterrain = "hilly"\n', "mpc.terrain: must be one of known, flat"),
    ('[plant]\nmodel = "no_such_machine"\n', "plant.model: no such model file: "),
    ('[plant]\nmodel = 3\n', "plant.model: expected a string"),
    ('[plant]\nmodel = "{tmp}/broken.toml"\n', "plant.model: the model file is invalid: "),
])
def test_bad_task_files(tmp_path, body, msg):
    from ssmm.mpc.task import TaskError, load_task
    (tmp_path / "broken.toml").write_text("[model]\nname = 3\n")
    p = tmp_path / "bad.toml"
    p.write_text(body.replace("{tmp}", str(tmp_path)))
    with pytest.raises(TaskError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        load_task(str(p))


@pytest.mark.parametrize("args, msg", [
    (["--dt", "0.006"], "mpc.dt: 0.006 s is not a whole number of plant steps"),
    (["--duration", "0.02"], "task.duration: 0.02 s is shorter than one MPC sample"),
])
def test_cli_rejects_timing_the_plant_cannot_follow(tmp_path, args, msg):
    res = _main("--plant", "model", "--quiet", "--out", str(tmp_path / "out"), *args)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and msg in lines[0], res.stderr
    assert not (tmp_path / "out").exists()
