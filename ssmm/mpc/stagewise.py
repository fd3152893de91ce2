"""The NMPC's Gauss–Newton QP in its stage-wise form, solved by HPIPM (Frison & Diehl 2020:
a Riccati-based interior-point method whose cost grows with N (nx + nu)³, where the dense
condensed QP of ssmm/mpc/condensed.py grows with (N nu)³) through CasADi's ``conic``.

Variables in the NLP's order (ssmm/mpc/controller.py), as steps: [Δu_0, Δx_1, Δu_1, ...,
Δx_N] (Δx_0 = x0 − x̄_0 is given); per stage k the rows [dynamics: Δx_{k+1} − A_k Δx_k −
B_k Δu_k = d_k; loads (k ≥ FIRST_LOAD_STAGE); traction], then the terminal loads — the
linearisation of the NLP's g at (x̄, ū), with the Gauss–Newton Hessian J_kᵀ J_k of each
stage's residuals.  It is the QP that the condensed one eliminates the states from, so at
the optimum both give the same step.

The matrices' non-zeros are laid out once (block by block, CSC order); each call passes
them to the solver as DM.  bench/bench_mpc_qp.py measures it against the condensed QP.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

INF = np.inf


def _blocks(pairs, nrow, ncol):
    """(Sparsity, order): the CSC pattern of blocks given as (row offset, col offset, rows,
    cols) — dense, or the identity when rows is negative — and the permutation from their
    values (row-major block after block; an identity's diagonal) to the CSC non-zeros."""
    R, C = [], []
    for r0, c0, nr, nc in pairs:
        if nr < 0:
            R.append(r0 + np.arange(nc))
            C.append(c0 + np.arange(nc))
            continue
        i, j = np.meshgrid(np.arange(nr), np.arange(nc), indexing="ij")
        R.append((r0 + i).ravel())
        C.append((c0 + j).ravel())
    R, C = np.concatenate(R), np.concatenate(C)
    order = np.lexsort((R, C))
    sp = ca.Sparsity.triplet(nrow, ncol, R[order].tolist(), C[order].tolist())
    assert sp.nnz() == len(R), "overlapping blocks"
    return sp, order


class StagewiseQP:
    """One Gauss–Newton step of ``CondensedGaussNewton`` (gn), solved stage-wise by HPIPM."""

    def __init__(self, gn, mpc, tol: float = 1e-8, iter_max: int = 50):
        self.gn = gn
        N, nx, nu, nw = gn.N, gn.nx, gn.nu, gn.nw
        self.N, self.nx, self.nu, self.nw = N, nx, nu, nw
        L0 = gn.first_load_stage
        # variable offsets: stage 0 [u_0], stages 1..N-1 [x_k, u_k], stage N [x_N]
        self.ou = [0] + [nu + (k - 1) * (nx + nu) + nx for k in range(1, N)]
        self.ox = [None] + [nu + (k - 1) * (nx + nu) for k in range(1, N + 1)]
        nv = nu + (N - 1) * (nx + nu) + nx
        # rows: per stage [dyn (nx), loads (k >= L0), traction (2 nw)], then the terminal loads
        rows, r = [], 0
        for k in range(N):
            dyn = r
            r += nx
            ld = r if k >= L0 else None
            r += nw if k >= L0 else 0
            tr = r
            r += 2 * nw
            rows.append((dyn, ld, tr))
        self.rows, self.rN, ng = rows, r, r + nw
        self.nv, self.ng = nv, ng
        hb = [(0, 0, nu, nu)] + [(self.ox[k], self.ox[k], nx + nu, nx + nu) for k in range(1, N)] \
            + [(self.ox[N], self.ox[N], nx, nx)]
        self.Hsp, self.Hord = _blocks(hb, nv, nv)
        ab = []
        for k in range(N):
            dyn, ld, tr = rows[k]
            if k:
                ab.append((dyn, self.ox[k], nx, nx))                   # −A_k
            ab.append((dyn, self.ou[k], nx, nu))                       # −B_k
            ab.append((dyn, self.ox[k + 1], -1, nx))                   # I
            if ld is not None:
                ab.append((ld, self.ox[k], nw, nx))                    # dfn_k
            if k:
                ab.append((tr, self.ox[k], 2 * nw, nx))                # ∓ rmu dfn_k
            ab.append((tr, self.ou[k], 2 * nw, nu))                    # S (wheel torques)
        ab.append((self.rN, self.ox[N], nw, nx))
        self.Asp, self.Aord = _blocks(ab, ng, nv)
        opts = {"N": N, "nx": mpc.nx_, "nu": mpc.nu_, "ng": mpc.ng_, "error_on_fail": False,
                "print_time": False, "inf": 1e8,
                "hpipm": {"iter_max": iter_max, "warm_start": 0, "mode": "balance",
                          "res_g_max": tol, "res_b_max": tol, "res_d_max": tol, "res_m_max": tol}}
        self.solver = ca.conic("stagewise", "hpipm", {"h": self.Hsp, "a": self.Asp}, opts)
        self.Sw = np.zeros((nw, nu))
        self.Sw[:, gn.wu] = np.diag(gn.tau_max[gn.wu])
        self.ones = np.ones(nx)

    def step(self, X, U, lin, dx0=None):
        """(ok, dX (N+1, nx), dU (N, nu)): the QP's step at (X, U) from the linearisation
        lin = (xn, A, B (scaled inputs), fn, dfn, r, rN, Jx, Ju, JxN); dx0 the initial
        state's step (default 0)."""
        gn, N, nx, nu, nw = self.gn, self.N, self.nx, self.nu, self.nw
        xn, A, B, fn, dfn, r, rN, Jx, Ju, JxN = lin
        LS, L0 = gn.load_scale, gn.first_load_stage
        dx0 = np.zeros(nx) if dx0 is None else np.asarray(dx0, dtype=float)
        d = xn - X[1:]
        # Hessian blocks and gradient
        J = np.concatenate([Jx, Ju], axis=2)                            # (N, nr, nx + nu)
        Hk = J[1:].transpose(0, 2, 1) @ J[1:]
        H0 = Ju[0].T @ Ju[0]
        HN = JxN.T @ JxN
        hv = np.concatenate([H0.ravel(), Hk.ravel(), HN.ravel()])[self.Hord]
        g = np.empty(self.nv)
        r0 = r[0] + Jx[0] @ dx0                                         # stage 0's residual at Δx_0
        g[0:nu] = Ju[0].T @ r0
        gk = (J[1:].transpose(0, 2, 1) @ r[1:, :, None])[..., 0]
        for k in range(1, N):
            g[self.ox[k]:self.ox[k] + nx + nu] = gk[k - 1]
        g[self.ox[N]:] = JxN.T @ rN
        # constraint blocks and bounds
        tw = U[:, gn.wu] * gn.tau_max[gn.wu]
        rm = gn.rmu[:, None] * dfn                                      # (N+1, nw, nx)
        av, lba, uba = [], np.empty(self.ng), np.empty(self.ng)
        for k in range(N):
            dyn, ld, tr = self.rows[k]
            if k:
                av.append(-A[k].ravel())
            av.append(-B[k].ravel())
            av.append(self.ones)
            bk = d[k] + (A[0] @ dx0 if k == 0 else 0.0)
            lba[dyn:dyn + nx] = uba[dyn:dyn + nx] = bk
            fk = fn[k] + (dfn[0] @ dx0 if k == 0 else 0.0)
            if ld is not None:
                av.append((dfn[k] * LS).ravel())
                lba[ld:ld + nw], uba[ld:ld + nw] = (gn.margin - fk) * LS, INF
            if k:
                av.append((np.vstack([-rm[k], rm[k]]) * LS).ravel())
            av.append((np.vstack([self.Sw, self.Sw]) * LS).ravel())
            lba[tr:tr + nw], uba[tr:tr + nw] = -INF, (gn.rmu * fk - tw[k]) * LS
            lba[tr + nw:tr + 2 * nw], uba[tr + nw:tr + 2 * nw] = (-tw[k] - gn.rmu * fk) * LS, INF
        av.append((dfn[N] * LS).ravel())
        lba[self.rN:], uba[self.rN:] = (gn.margin - fn[N]) * LS, INF
        avv = np.concatenate(av)[self.Aord]
        # simple bounds
        lbx, ubx = np.full(self.nv, -INF), np.full(self.nv, INF)
        b = gn.bounded
        for k in range(N):
            o = self.ou[k]
            lbx[o:o + nu], ubx[o:o + nu] = -1.0 - U[k], 1.0 - U[k]
        for k in range(1, N + 1):
            o = self.ox[k] + b
            lbx[o], ubx[o] = gn.xlo - X[k, b], gn.xhi - X[k, b]
        sol = self.solver(h=ca.DM(self.Hsp, hv), g=g, a=ca.DM(self.Asp, avv), lba=lba, uba=uba, lbx=lbx, ubx=ubx)
        self.out_x = np.asarray(sol["x"]).ravel()
        ok = bool(self.solver.stats().get("success", False)) and np.all(np.isfinite(self.out_x))
        w = self.out_x
        dU = np.array([w[self.ou[k]:self.ou[k] + nu] for k in range(N)])
        dX = np.vstack([dx0[None]] + [w[self.ox[k]:self.ox[k] + nx][None] for k in range(1, N + 1)])
        return ok, dX, dU
