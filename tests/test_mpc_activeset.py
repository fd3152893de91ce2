"""The QP with its rows solved on the stage-wise form (ssmm/mpc/qp_source.py,
``ssmm_mpc_activeset``; ``CondensedGaussNewton.constrained``): a dual active-set method whose
every H⁻¹a is one Riccati solve, against DAQP on the condensed QP of the same linearisation.

* random problems (the prepared linearisation with random residual offsets, so that tens of
  rows bind: input bounds, loads, traction), from Δx_0 = 0 and from a state off the
  prediction: the same solution as DAQP's at a tight primal tolerance (DAQP's default
  tolerance leaves rows violated by up to 1e-6: its step differs by more), every row held;
* a real problem with a row made binding (one wheel's load margin raised above its
  linearised load): the same solution, that row at its bound;
* an infeasible QP (a load margin no step can reach): None, and DAQP says infeasible too;
* both machines: the built-in one and the Husky + UR5 (nx = 25, nu = 10).
"""
from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("SSMM_MPC_CFLAGS", "-O0")      # compiles in seconds; the same code as -O1

TIGHT = 1e-10                                       # DAQP's primal tolerance here (its default: 1e-6)


@pytest.fixture(scope="module", params=["default", "husky_ur5"])
def warm(request):
    """An RTI controller of the task after 10 steps on its control model as plant."""
    from ssmm.mpc.controller import MPC, ControlModel
    from ssmm.mpc.task import load_task
    task = load_task(request.param)
    cm = ControlModel(task.model_file())
    m = MPC(task, cm, solver="rti", ground=task.model_ground())
    x, _, _ = cm.equilibrium(m.lay.joint_array("start"), task.payload)
    for k in range(10):
        tau, info = m.step(k * m.dt, x, task.payload)
        assert info.status == "ok", info
        x = cm.rk4(x, tau, task.payload, m.dt)
    return m


def offset(gn, lin, rng, scale):
    """The linearisation with random residual offsets (and its Riccati factorisation)."""
    r, Jx, Ju, rN, JxN = (a.copy() for a in lin.res)
    r += rng.normal(scale=scale, size=r.shape)
    rN += rng.normal(scale=scale, size=rN.shape)
    out = gn.with_residuals(lin, (r, Jx, Ju, rN, JxN))
    assert out.riccati
    return out


def daqp_step(gn, lin, dx0, **settings):
    """(flag, ΔU, ΔX, lower, upper, row values) of DAQP on the condensed QP (free Δx_0 fixed at dx0)."""
    import daqp
    q = gn.condense(lin, {"condense": 0.0}, free_x0=True)
    nU = lin.U.size
    shift = q.Ax @ dx0
    lo, up = q.lower.copy(), q.upper.copy()
    lo[nU:] -= shift
    up[nU:] -= shift
    du, _, flag, _ = daqp.solve(q.Hu, q.fu + q.Hux @ dx0, q.Au, up, lo, **settings)
    dX = q.E @ np.concatenate([dx0, du]) + q.e
    return flag, du, dX, lo, up, np.concatenate([du, q.Au @ du])


def q_rows(gn, lin):
    """The condensed QP's row matrix in Δu."""
    return gn.condense(lin, {"condense": 0.0}, free_x0=True).Au


def test_random_problems_with_binding_rows_equal_daqps_solution(warm):
    m = warm
    gn, lin = m.gn, m.prepared.lin
    rng = np.random.default_rng(7)
    dx0 = np.zeros(gn.nx)
    dx0[m.cm.ix["vx"]] = 0.002
    most = 0
    for scale in (0.05, 0.2, 0.5):
        L = offset(gn, lin, rng, scale)
        for d0 in (np.zeros(gn.nx), dx0):
            flag, du, dX, lo, up, v = daqp_step(gn, L, d0, primal_tol=TIGHT)
            assert flag >= 1
            out = gn.constrained(L, d0)
            assert out is not None
            most = max(most, gn.active_rows)
            scale_u, scale_x = max(np.abs(du).max(), 1.0), max(np.abs(dX).max(), 1.0)
            assert np.abs(out[1].ravel() - du).max() <= 1e-7 * scale_u, np.abs(out[1].ravel() - du).max()
            assert np.abs(out[0] - dX).max() <= 1e-7 * scale_x, np.abs(out[0] - dX).max()
            # every row held (DAQP's default tolerance leaves some violated by up to 1e-6), the same rows at a bound
            w = np.concatenate([out[1].ravel(), q_rows(gn, L) @ out[1].ravel()])
            assert np.all(w >= lo - 1e-9) and np.all(w <= up + 1e-9)
            at = lambda x: int(np.sum((np.abs(x - lo) < 1e-7) | (np.abs(x - up) < 1e-7)))   # noqa: E731
            assert gn.active_rows == at(v) == at(w)
    assert most >= 10, most            # the problems do bind (else the test proves nothing)


def test_a_real_problem_with_a_binding_load_row(warm):
    m = warm
    gn, lin = m.gn, m.prepared.lin
    fast = gn.unconstrained(lin)
    assert fast is not None and gn.constrained(lin) is not None and gn.active_rows == 0
    fl = lin.fn + np.einsum("kxw,kx->kw", lin.dfn, fast[0])                # the loads at the Riccati step
    margin = gn.margin
    try:
        gn.margin = float(fl[gn.first_load_stage:].min()) + 1.0            # one wheel's load now short
        assert gn.unconstrained(lin) is None
        flag, du, dX, lo, up, v = daqp_step(gn, lin, np.zeros(gn.nx), primal_tol=TIGHT)
        assert flag >= 1
        out = gn.constrained(lin)
        assert out is not None and gn.active_rows >= 1
        assert np.abs(out[1].ravel() - du).max() <= 1e-7 * max(np.abs(du).max(), 1.0)
        assert np.abs(out[0] - dX).max() <= 1e-7 * max(np.abs(dX).max(), 1.0)
        assert np.min(np.abs(v - lo)[np.abs(lo) < 1e29]) <= 1e-8                # a row at its bound
    finally:
        gn.margin = margin


def test_an_infeasible_qp_gives_none(warm):
    m = warm
    gn, lin = m.gn, m.prepared.lin
    margin = gn.margin
    try:
        gn.margin = float(lin.fn.max()) * 10.0                             # no wheel can carry that much
        flag = daqp_step(gn, lin, np.zeros(gn.nx))[0]
        assert flag < 1
        assert gn.constrained(lin) is None
    finally:
        gn.margin = margin
