"""The real-time iteration (ssmm/mpc/rti.py): its preparation / feedback split is the
condensed SQP's iteration, and it closes the loop with its latency as the plant's delay.

* the condensed QP with the initial step free (z = [Δx_0; Δu]) restricted to Δx_0 = 0 is
  the condensed QP in Δu (H, f, A, bounds equal to rounding);
* with the measured state where the last plan predicted it, the feedback's iterate is the
  condensed SQP's first iterate from the same guess (≤ 1e-9);
* a state off the prediction moves the iterate by the QP's sensitivity: the feedback is
  not the prediction's plan;
* the plants hold the previous torque for the latency (rounded up to plant steps);
* closed loop, the default task on the full simulator (rim contact), 4 s: every step solved,
  0 violations, tracking within 5 mm rms of the 2-iteration SQP's.
"""
import os

import numpy as np
import pytest

os.environ.setdefault("SSMM_MPC_CFLAGS", "-O0")      # compiles in seconds; the same code as -O1


@pytest.fixture(scope="module")
def cm():
    from ssmm.mpc.controller import ControlModel
    return ControlModel()


@pytest.fixture(scope="module")
def task():
    from ssmm.mpc.task import load_task
    return load_task("default")


@pytest.fixture(scope="module")
def warm(cm, task):
    """An RTI controller after 20 steps on the control model as plant (a prepared step waiting)."""
    from ssmm.mpc.controller import MPC
    m = MPC(task, cm, solver="rti", ground=task.model_ground())
    x, _, _ = cm.equilibrium([task.arm.start], task.payload)
    for k in range(20):
        tau, info = m.step(k * m.dt, x, task.payload)
        assert info.status == "ok", info
        x = cm.rk4(x, tau, task.payload, m.dt)
    assert m.prepared is not None
    return m, x


def test_the_free_initial_step_qp_restricted_is_the_condensed_qp(warm):
    m, _ = warm
    p, gn, nx = m.prepared, m.gn, m.cm.nx
    payload, fext, ref, ubar = p.args
    times = {"jacobian": 0.0, "condense": 0.0}
    q = gn.qp(p.X, p.U, payload, fext, ref, ubar, times)
    qz = gn.qp(p.X, p.U, payload, fext, ref, ubar, times, free_x0=True)
    H, A, E = q.Hu, q.Au, q.E
    assert qz.Hu.shape == H.shape and q.Hux.shape == (H.shape[0], 0) and np.abs(H).max() > 0
    scale = np.abs(H).max()
    assert np.abs(qz.Hu - H).max() <= 1e-12 * scale
    assert np.abs(qz.fu - q.fu).max() <= 1e-12 * max(np.abs(q.fu).max(), 1.0)
    assert np.abs(qz.Au - A).max() <= 1e-12 * np.abs(A).max()
    assert np.array_equal(qz.lower, q.lower) and np.array_equal(qz.upper, q.upper) and np.array_equal(qz.e, q.e)
    assert np.abs(qz.E[:, :, nx:] - E).max() <= 1e-12 * np.abs(E).max()
    assert np.abs(qz.Hux).max() > 0                  # the initial state moves the linear term
    assert np.allclose(qz.E[0, :, :nx], np.eye(nx))


def test_feedback_at_the_predicted_state_is_the_sqps_first_iterate(warm):
    m, _ = warm
    p = m.prepared
    payload, fext, ref, ubar = p.args
    x0 = p.X[0].copy()
    ok, _, X, U, ms = m.rti.feedback(p, x0)
    assert ok and ms > 0
    w0 = m.gn.pack(p.X, p.U)
    done, _, w, _, _, _ = m.gn.solve(w0, x0, payload, fext, ref, ubar, max_iter=1)
    assert done
    w_rti = m.gn.pack(X, U)
    assert np.abs(w_rti - w).max() <= 1e-9, np.abs(w_rti - w).max()
    assert np.abs(w - w0).max() > 1e-6                 # the iteration moved


def test_feedback_follows_the_measured_state(warm):
    m, _ = warm
    p = m.prepared
    x0 = p.X[0].copy()
    ok0, _, _, U0, _ = m.rti.feedback(p, x0)
    x1 = x0.copy()
    x1[m.cm.ix["vx"]] += 0.05                          # 5 cm/s faster than predicted
    ok1, _, X1, U1, _ = m.rti.feedback(p, x1)
    assert ok0 and ok1
    assert np.array_equal(X1[0], x1)
    wheels = m.cm.wheel_u
    assert np.mean(U1[0, wheels] - U0[0, wheels]) < -1e-3     # it brakes against the surplus speed


def test_the_plant_holds_the_previous_torque_for_the_latency(cm, task):
    from ssmm.mpc.plant import ModelPlant, delayed_steps
    assert delayed_steps(0.0, 1e-3, 40, np.zeros(2)) == 0
    assert delayed_steps(0.3e-3, 1e-3, 40, None) == 0
    assert delayed_steps(0.3e-3, 1e-3, 40, np.zeros(2)) == 1
    assert delayed_steps(2.0e-3, 1e-3, 40, np.zeros(2)) == 2
    assert delayed_steps(1.0, 1e-3, 40, np.zeros(2)) == 40
    before, tau = np.zeros(cm.nu), np.zeros(cm.nu)
    tau[cm.wheel_u] = 2000.0
    a, b, c = (ModelPlant(task, cm) for _ in range(3))
    for p in (a, b, c):
        p.reset()
    dt = a.dt
    a.advance(tau, 0.04, 0.01, delay=1.5 * dt, before=before)
    b.advance(before, 2 * dt, 0.01)
    b.advance(tau, 0.04 - 2 * dt, 0.01)
    c.advance(tau, 0.04, 0.01)
    assert np.abs(a.x - b.x).max() <= 1e-12
    assert np.abs(a.x - c.x).max() > 1e-6


def test_closed_loop_rti_on_the_full_simulator(cm, task):
    from ssmm.mpc.run import run
    r_rti = run(task, solver="rti", plant_kind="rim", duration=4.0, cm=cm)
    r_sqp = run(task, solver="sqp", plant_kind="rim", duration=4.0, cm=cm)
    s, q = r_rti.summary, r_sqp.summary
    assert s["steps"]["ok"] == len(r_rti.steps), r_rti.events
    assert s["violations"] == 0, s["violations_by_limit"]
    assert abs(s["tracking_rms_m"] - q["tracking_rms_m"]) <= 5e-3, (s["tracking_rms_m"], q["tracking_rms_m"])
    fed = [st for st in r_rti.steps[1:] if "feedback" in st["breakdown"]]
    assert len(fed) >= len(r_rti.steps) - 2                  # all but the cold start: one feedback each
    assert all(st["latency_ms"] > 0 and st["iterations"] == 1 for st in fed)
    assert all("prepare" in st["breakdown"] for st in fed)
    assert r_sqp.steps[5]["latency_ms"] == 0.0               # the other solvers: no delay, as before
    assert s["latency_ms_median"] > 0 and np.isnan(q["latency_ms_median"])      # sqp: no delay


def test_rti_needs_the_emitted_derivatives(cm, task, monkeypatch):
    from ssmm.mpc.controller import MPC
    monkeypatch.setenv("SSMM_MPC_JACOBIANS", "ad")
    with pytest.raises(ValueError, match="solver rti: needs the emitted derivatives"):
        MPC(task, cm, solver="rti")


def test_the_stagewise_qp_gives_the_condensed_qps_step(warm):
    """ssmm/mpc/stagewise.py (HPIPM on [Δu_0, Δx_1, ..., Δx_N]) and the condensed QP (DAQP on
    Δu) are one QP: the same step, also with the initial state off the prediction."""
    import daqp
    from ssmm.mpc.stagewise import StagewiseQP
    m, _ = warm
    p, gn = m.prepared, m.gn
    payload, fext, ref, ubar = p.args
    X, U = p.X, p.U
    sw = StagewiseQP(gn, m, tol=1e-8, iter_max=50)        # an interior point: to its tolerance
    xn, A, B, fn, dfn = gn.horizon(X, U * gn.tau_max, payload, fext)
    r, rN, Jx, Ju, JxN = gn.residuals(X, U, ref, ubar)
    lin = (xn, A, B * gn.tau_max, fn, dfn, r, rN, Jx, Ju, JxN)
    dx0 = np.zeros(m.cm.nx)
    dx0[m.cm.ix["vx"]] = 0.02
    for d0 in (np.zeros(m.cm.nx), dx0):
        ok, dX, dU = sw.step(X, U, lin, d0)
        assert ok
        okf, _, Xr, Ur, _ = m.rti.feedback(p, X[0] + d0)
        assert okf
        assert np.abs(dU).max() > 1e-3
        assert np.abs(U + dU - Ur).max() <= 1e-5, np.abs(U + dU - Ur).max()
        assert np.abs(X + dX - Xr).max() <= 1e-5


def test_the_riccati_step_is_daqps_solution_or_none(warm):
    """CondensedGaussNewton.unconstrained (the Riccati recursion and rollout in C): where no
    row binds, its step is DAQP's solution of the condensed QP (to rounding), also from an
    initial step off the prediction; with a load margin that a wheel's linearised load
    crosses, it declines (None) and DAQP's solution has that row at its bound."""
    import daqp
    m, _ = warm
    p, gn = m.prepared, m.gn
    times = {"jacobian": 0.0, "condense": 0.0}
    q = gn.condense(p.lin, times, free_x0=True)
    nU, nx = p.U.size, m.cm.nx
    dx0 = np.zeros(nx)
    dx0[m.cm.ix["vx"]] = 0.005
    for d0 in (np.zeros(nx), dx0):
        fast = gn.unconstrained(p.lin, d0)
        assert fast is not None
        shift = q.Ax @ d0
        lo, up = q.lower.copy(), q.upper.copy()
        lo[nU:] -= shift
        up[nU:] -= shift
        du = daqp.solve(q.Hu, q.fu + q.Hux @ d0, q.Au, up, lo)[0]
        dX = q.E @ np.concatenate([d0, du]) + q.e
        assert np.abs(fast[1].ravel()).max() > 1e-6
        assert np.abs(fast[1].ravel() - du).max() <= 1e-9 * max(np.abs(du).max(), 1.0)
        assert np.abs(fast[0] - dX).max() <= 1e-9 * max(np.abs(dX).max(), 1.0)
    fl = p.lin.fn + np.einsum("kxw,kx->kw", p.lin.dfn, fast[0])               # the loads at the step
    margin = gn.margin
    try:
        gn.margin = float(fl[gn.first_load_stage:].min()) + 1.0               # one wheel's load now short
        assert gn.unconstrained(p.lin, dx0) is None
        q2 = gn.condense(p.lin, times, free_x0=True)
        shift = q2.Ax @ dx0
        lo, up = q2.lower.copy(), q2.upper.copy()
        lo[nU:] -= shift
        up[nU:] -= shift
        du2, _, flag, _ = daqp.solve(q2.Hu, q2.fu + q2.Hux @ dx0, q2.Au, up, lo)
        assert flag >= 1
        assert np.min((q2.Au @ du2 - lo[nU:])[np.abs(lo[nU:]) < 1e29]) <= 1e-8     # a row at its bound
    finally:
        gn.margin = margin
