"""The NMPC's condensed Gauss–Newton SQP (ssmm/mpc/condensed.py) against CasADi's
sqpmethod on the same problem, and its whole-horizon C entry point against the
per-stage compiled functions."""
import os

import numpy as np
import pytest

os.environ.setdefault("SSMM_MPC_CFLAGS", "-O0")      # compiles in seconds; the same code


@pytest.fixture(scope="module")
def mpc(monkeypatch_module):
    from ssmm.mpc.controller import MPC, ControlModel
    from ssmm.mpc.task import load_task
    monkeypatch_module.setenv("SSMM_MPC_JACOBIANS", "emitted")
    task = load_task(None)
    m = MPC(task, ControlModel())
    assert m.gn is not None
    return m


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def _warm(m, x0, t):
    p, ref, ubar = m.params(t, m.task.payload, x0)
    return p, ref, ubar, np.clip(m.shifted_guess(x0), m.lbw, m.ubw)


def test_horizon_call_equals_the_per_stage_functions(mpc):
    """ssmm_mpc_horizon: every stage's F, dF/dx, dF/dtau, loads and their Jacobian equal
    the CasADi externals F, jac_F, Lw, jac_Lw of the same library."""
    m = mpc
    cm = m.cm
    x0, _, _ = cm.equilibrium(0.3, m.task.payload)
    rng = np.random.default_rng(3)
    X = x0 + rng.normal(scale=0.01, size=(m.N + 1, cm.nx))
    X[:, 3:7] /= np.linalg.norm(X[:, 3:7], axis=1, keepdims=True)
    T = rng.uniform(-0.5, 0.5, size=(m.N, cm.nu)) * m.tau_max
    fext = rng.normal(scale=100.0, size=6)
    xn, A, B, fn, dfn = m.gn.horizon(X, T, m.task.payload, fext)
    JF, JL = m.F.jacobian(), m.Lw.jacobian()
    for k in (0, 7, m.N - 1):
        out = JF(X[k], T[k], m.task.payload, fext, xn[k])
        assert np.allclose(np.asarray(m.F(X[k], T[k], m.task.payload, fext)).ravel(), xn[k], rtol=0, atol=1e-12)
        assert np.allclose(np.asarray(out[0]), A[k], rtol=1e-12, atol=1e-12)
        assert np.allclose(np.asarray(out[1]), B[k], rtol=1e-12, atol=1e-12)
    for k in (0, m.N):
        assert np.allclose(np.asarray(m.Lw(X[k])).ravel(), fn[k], rtol=1e-13, atol=1e-9)
        assert np.allclose(np.asarray(JL(X[k], fn[k])), dfn[k], rtol=1e-12, atol=1e-9)
    xn2, A2, _, fn2, _ = m.gn.horizon(X, T, m.task.payload, fext, derivatives=False)
    assert A2 is None and np.array_equal(xn2, xn) and np.array_equal(fn2, fn)


def test_the_host_instruction_set_gives_the_same_numbers(mpc, monkeypatch):
    """The shooting library built for the host's instruction set (ssmm/mpc/host.py: -march=native)
    and the one built without it: another library, the same horizon, bit for bit."""
    from ssmm.mpc import compiled
    from ssmm.mpc.condensed import Horizon
    from ssmm.mpc.host import host_flags
    m, cm = mpc, mpc.cm
    if not host_flags():
        pytest.skip("the compiler takes no -march=native")
    build = lambda: compiled.emitted_library(cm.f, cm.loads, m.dt, cm.gravity, m.ground, model=cm.name,   # noqa: E731
                                             generated=cm.generated)
    host = build()
    monkeypatch.setenv("SSMM_MPC_NATIVE", "0")
    plain = build()
    assert host != plain
    x0, _, _ = cm.equilibrium(0.3, m.task.payload)
    rng = np.random.default_rng(5)
    X = x0 + rng.normal(scale=0.01, size=(m.N + 1, cm.nx))
    X[:, 3:7] /= np.linalg.norm(X[:, 3:7], axis=1, keepdims=True)
    T = rng.uniform(-0.5, 0.5, size=(m.N, cm.nu)) * m.tau_max
    fext = rng.normal(scale=100.0, size=6)
    a = Horizon(host, cm.nx, cm.nu, cm.nw)(X, T, m.task.payload, fext)
    b = Horizon(plain, cm.nx, cm.nu, cm.nw)(X, T, m.task.payload, fext)
    assert np.abs(a[1]).max() > 0.5
    assert all(np.array_equal(u, v) for u, v in zip(a, b))


def test_condensed_steps_equal_casadis_sqp_from_the_same_warm_start(mpc):
    """Five consecutive warm-started steps: the condensed SQP's iterate, constraint
    values and cost equal sqpmethod's (HPIPM's tolerance limits the agreement)."""
    m = mpc
    x0, _, _ = m.cm.equilibrium(0.3, m.task.payload)
    ok = m.solve(0.0, x0, m.task.payload)                      # cold: CasADi
    assert ok[0]
    worst = 0.0
    for i in range(1, 6):
        p, ref, ubar, w0 = _warm(m, x0, 0.04 * i)
        done, status, w, g, cost, st = m.gn.solve(w0, x0, m.task.payload, m.fext, ref, ubar, m.task.mpc.max_iter)
        sol = m.solver(x0=w0, p=p, lbx=m.lbw, ubx=m.ubw, lbg=m.lbg, ubg=m.ubg, lam_x0=m.lam_w, lam_g0=m.lam_g)
        wc, gc = np.asarray(sol["x"]).ravel(), np.asarray(sol["g"]).ravel()
        assert done and st["iter_count"] == m.solver.stats()["iter_count"]
        worst = max(worst, float(np.abs(w - wc).max()))
        assert np.abs(g - gc).max() < 1e-4
        assert cost == pytest.approx(float(sol["f"]), rel=1e-6)
        m.w, m.x0_last = wc, x0
        m.lam_w, m.lam_g = np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()
    assert worst < 1e-4


def test_an_infeasible_qp_hands_the_step_to_casadi(mpc):
    """A load margin no wheel can carry: DAQP finds the condensed QP infeasible, the
    step is reported failed by the condensed solver and solved by sqpmethod instead."""
    m = mpc
    x0, _, _ = m.cm.equilibrium(0.3, m.task.payload)
    assert m.solve(0.0, x0, m.task.payload)[0]
    _, ref, ubar, w0 = _warm(m, x0, 0.04)
    margin = m.gn.margin
    try:
        m.gn.margin = 1e6
        done, status, *_ = m.gn.solve(w0, x0, m.task.payload, m.fext, ref, ubar, 2)
        assert not done and status.startswith("QP_failed")
        ok, status, w, st, *_ = m.solve(0.04, x0, m.task.payload)
        assert "QP_failed" not in status and st["iter_count"] >= 1        # sqpmethod's own status
    finally:
        m.gn.margin = margin


def _reference_qp(gn, X, U, payload, fext, ref, ubar, free_x0):
    """The condensed QP as plain NumPy (the textbook formulas, stage by stage)."""
    N, nx, nu, nw = gn.N, gn.nx, gn.nu, gn.nw
    o = nx if free_x0 else 0
    nZ = o + N * nu
    xn, A, B, fn, dfn = gn.horizon(X, U * gn.tau_max, payload, fext)
    B = B * gn.tau_max
    r, rN, Jx, Ju, JxN = gn.residuals(X, U, ref, ubar)
    E, e = np.zeros((N + 1, nx, nZ)), np.zeros((N + 1, nx))
    if o:
        E[0, :, :nx] = np.eye(nx)
    P = np.zeros((N, nu, nZ))
    for k in range(N):
        P[k][:, o + k * nu:o + (k + 1) * nu] = np.eye(nu)
        E[k + 1] = A[k] @ E[k] + B[k] @ P[k]
        e[k + 1] = A[k] @ e[k] + xn[k] - X[k + 1]
    M = JxN @ E[N]
    H, f = M.T @ M, M.T @ (rN + JxN @ e[N])
    for k in range(N):
        M = Jx[k] @ E[k] + Ju[k] @ P[k]
        H, f = H + M.T @ M, f + M.T @ (r[k] + Jx[k] @ e[k])
    L0, LS, b, wu = gn.first_load_stage, gn.load_scale, gn.bounded, gn.wu
    rows, lo, hi = [], [], []
    for k in range(1, N + 1):
        rows.append(E[k, b])
        xk = X[k, b] + e[k, b]
        lo.append(gn.xlo - xk)
        hi.append(gn.xhi - xk)
    fl = fn + np.einsum("kwx,kx->kw", dfn, e)
    for k in range(L0, N + 1):
        rows.append(dfn[k] @ E[k] * LS)
        lo.append((gn.margin - fl[k]) * LS)
        hi.append(np.full(nw, 1e30))
    S = [np.zeros((nw, nZ)) for _ in range(N)]
    for k in range(N):
        for i, u in enumerate(wu):
            S[k][i, o + k * nu + u] = gn.tau_max[u]
    tw = U[:, wu] * gn.tau_max[wu]
    for sign in (-1, 1):
        for k in range(N):
            rows.append((S[k] + sign * gn.rmu[:, None] * (dfn[k] @ E[k])) * LS)
            if sign < 0:
                lo.append(np.full(nw, -1e30))
                hi.append((gn.rmu * fl[k] - tw[k]) * LS)
            else:
                lo.append((-tw[k] - gn.rmu * fl[k]) * LS)
                hi.append(np.full(nw, 1e30))
    Ac = np.vstack(rows)
    lb = np.concatenate([(-1.0 - U).ravel(), *lo])
    ub = np.concatenate([(1.0 - U).ravel(), *hi])
    return H, f, Ac, lb, ub, E, e


@pytest.mark.parametrize("free_x0, horizon", [(False, None), (True, None), (True, 23)])
def test_the_compiled_qp_equals_the_textbook_condensing(mpc, free_x0, horizon):
    """ssmm_mpc_linearise + ssmm_mpc_condense (ssmm/mpc/qp_source.py: horizon, condensing,
    cost and constraint rows in C) equal the condensed QP formed stage by stage in NumPy, at a guess with open
    shooting gaps (so e_k, the defects' propagation, is not zero); also for a horizon that
    is not a multiple of the Hessian's stage groups."""
    from ssmm.mpc.controller import MPC
    m = mpc if horizon is None else MPC(mpc.task, mpc.cm, horizon=horizon)
    gn, cm = m.gn, m.cm
    assert m.N == (horizon or mpc.N)
    x0, _, _ = cm.equilibrium(0.3, m.task.payload)
    rng = np.random.default_rng(5)
    X = x0 + rng.normal(scale=0.01, size=(m.N + 1, cm.nx))
    X[:, 3:7] /= np.linalg.norm(X[:, 3:7], axis=1, keepdims=True)
    U = rng.uniform(-0.5, 0.5, size=(m.N, cm.nu))
    fext = rng.normal(scale=50.0, size=6)
    p, ref, ubar = m.params(0.2, m.task.payload, x0)
    q = gn.qp(X, U, m.task.payload, fext, ref, ubar, {"jacobian": 0.0, "condense": 0.0}, free_x0=free_x0)
    H, f, Ac, lb, ub, E, e = _reference_qp(gn, X, U, m.task.payload, fext, ref, ubar, free_x0)
    o = cm.nx if free_x0 else 0
    assert np.abs(e).max() > 1e-4 and np.abs(f).max() > 0
    assert np.abs(q.Hu - H[o:, o:]).max() <= 1e-10 * np.abs(H).max()
    assert np.array_equal(q.Hu, q.Hu.T)
    assert np.abs(q.fu - f[o:]).max() <= 1e-10 * np.abs(f).max()
    assert q.Hux.shape == (H.shape[0] - o, o)
    assert np.abs(q.Hux - H[o:, :o]).max(initial=0) <= 1e-10 * np.abs(H).max()
    assert np.abs(q.Au - Ac[:, o:]).max() <= 1e-10 * np.abs(Ac).max()
    assert np.abs(q.Ax - Ac[:, :o]).max(initial=0) <= 1e-10 * np.abs(Ac).max()
    assert np.abs(q.lower - lb).max() <= 1e-10 * np.abs(lb[np.abs(lb) < 1e29]).max()
    assert np.abs(q.upper - ub).max() <= 1e-10 * np.abs(ub[np.abs(ub) < 1e29]).max()
    assert np.abs(q.E - E).max() <= 1e-12 * np.abs(E).max() and np.abs(q.e - e).max() <= 1e-12
