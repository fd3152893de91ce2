"""The NMPC's warm-started steps: a Gauss–Newton SQP on the condensed QP, built on
the emitted derivatives (no run-time AD, no NLP graph).

It solves the same problem as CasADi's ``sqpmethod`` in ssmm/mpc/controller.py — the
same variables w = [u_0, x_1, u_1, ..., x_N] (u scaled by the torque limits), the same
residuals r (cost Σ|r|², Gauss–Newton Hessian), the same constraints g in the same
order — with the same full steps and the same iteration budget.  One iteration:

1. the whole horizon in one C call (``ssmm_mpc_linearise``, ssmm/mpc/qp_source.py, on the
   shooting step of ssmm/mpc/shooting.py): F(x̄_k, ū_k) with its RK4 sensitivities A_k, B_k
   from the emitted ``control_dynamics_jacobian``, and the wheel loads with the emitted
   ``wheel_loads_jacobian``;
2. the residuals and their Jacobians for every stage in one mapped CasADi call;
3. condensing (multiple shooting, Bock & Plitt 1984): with the defects
   d_k = F(x̄_k, ū_k) − x̄_{k+1}, the linearised dynamics Δx_0 = 0,
   Δx_{k+1} = A_k Δx_k + B_k Δu_k + d_k give Δx_k = E_k Δu + e_k, so that the QP has
   only the N·nu input steps as variables;
4. the QP  min |r̄ + J_x Δx + J_u Δu|²  s.t. the linearised bounds, load and traction
   constraints, on the stage-wise form in C (``ssmm_mpc_activeset``): its unconstrained
   step — the Riccati recursion, ``ssmm_mpc_riccati``, and its rollout — is the solution
   when it meets every row strictly; otherwise the violated rows enter one by one (the dual
   active-set method of Goldfarb & Idnani 1983, every H⁻¹a one Riccati solve on the same
   factorisation).  Only when that gives no solution (a stage's reduced Hessian not
   positive definite, an infeasible QP, the iteration limit) is the dense condensed QP
   (step 3 and its rows in one C call, ``ssmm_mpc_condense``) solved by DAQP (Arnström,
   Bemporad & Axehill 2022, a dual active-set method on the dense QP);
5. the full step: ū += Δu, x̄_k += Δx_k (the shooting gaps close to first order).

A QP that DAQP too reports infeasible (or a non-finite iterate) is a failed solve: the
controller then runs CasADi's solver for that step.  The linear algebra is the C call's,
DAQP's and CasADi's, and the full step's products run on one BLAS thread (threadpoolctl),
so the CPU time measured in the calling thread is the whole cost.
"""
from __future__ import annotations

import ctypes
import time
from typing import NamedTuple

import casadi as ca
import daqp
import numpy as np
from threadpoolctl import ThreadpoolController

INF = 1e30                  # DAQP's infinity
TOL_STEP = 1e-8             # a step this small (scaled inputs, state units) is converged
AS_MAX_ITER = 1000          # rows added by ssmm_mpc_activeset before it hands the QP to DAQP

_double_p = ctypes.POINTER(ctypes.c_double)
_int_p = ctypes.POINTER(ctypes.c_int)


class _Layout(ctypes.Structure):
    """ssmm_qp_layout of ssmm/mpc/qp_source.py."""
    _fields_ = [(k, ctypes.c_int) for k in ("n", "o", "first_load", "nb", "nr", "nrN", "nxr", "nur")] + [
        ("load_scale", ctypes.c_double), ("margin", ctypes.c_double)] + [
        (k, _int_p) for k in ("bidx", "wu", "xrows", "urows")] + [
        (k, _double_p) for k in ("xlo", "xhi", "rmu", "tau_max")]


class Linearisation(NamedTuple):
    """One Gauss–Newton linearisation at (X, U) (ssmm_mpc_linearise, the residuals from
    CasADi) and its Riccati factorisation (ssmm_mpc_riccati; ``riccati`` False when a stage's
    reduced Hessian is not positive definite)."""
    X: np.ndarray
    U: np.ndarray
    args: tuple         # (payload, fext, ref, ubar)
    res: tuple          # (r, Jx, Ju, rN, JxN) as CasADi's buffers lay them out
    A: np.ndarray       # (N, nx, nx) column-major blocks, and the rest of the horizon
    B: np.ndarray
    xn: np.ndarray
    fn: np.ndarray
    dfn: np.ndarray
    K: np.ndarray       # (N, nu, nx) feedback gains, (N, nu) feedforward
    kff: np.ndarray
    Lg: np.ndarray      # (N, nu, nu) the Cholesky factors of the stages' reduced Hessians G_k
    riccati: bool


class QP(NamedTuple):
    """The condensed QP in z = [Δx_0 (free_x0 only); Δu]: min ½ zᵀHz + fᵀz over the rows
    lower ≤ [Δu; A z] ≤ upper; here its Δu part (Hu, fu, Au) and the Δx_0 columns
    (Hux = H_uΔx0, Ax), and Δx_k = E_k z + e_k."""
    Hu: np.ndarray      # (N·nu, N·nu)
    fu: np.ndarray      # (N·nu,)
    Au: np.ndarray      # (rows, N·nu)
    lower: np.ndarray   # (N·nu + rows,): Δu's bounds, then the rows'
    upper: np.ndarray
    Hux: np.ndarray     # (N·nu, nx) or (N·nu, 0)
    Ax: np.ndarray      # (rows, nx) or (rows, 0)
    E: np.ndarray       # (N+1, nx, nz)
    e: np.ndarray       # (N+1, nx)


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_double_p) if a is not None else None


class Horizon:
    """ctypes binding of ``ssmm_mpc_horizon`` in the compiled shooting step."""

    def __init__(self, so_path, nx: int, nu: int, nw: int):
        self.lib = ctypes.CDLL(str(so_path))
        self.fn = self.lib.ssmm_mpc_horizon
        self.fn.restype = ctypes.c_int
        self.fn.argtypes = [ctypes.c_int] + [_double_p] * 9
        # addresses (``.ctypes.data``: the cheapest to pass)
        for name, nargs in (("linearise", 10), ("condense", 22), ("riccati", 13), ("rollout", 13)):
            fn = getattr(self.lib, f"ssmm_mpc_{name}")
            fn.restype, fn.argtypes = ctypes.c_int, [ctypes.c_void_p] * nargs
            setattr(self, f"{name}_fn", fn)
        self.activeset_fn = self.lib.ssmm_mpc_activeset
        self.activeset_fn.restype = ctypes.c_int
        self.activeset_fn.argtypes = [ctypes.c_void_p] * 12 + [ctypes.c_int] + [ctypes.c_void_p] * 3
        self.nx, self.nu, self.nw = nx, nu, nw

    def __call__(self, X, T, payload, fext, derivatives: bool = True):
        """X (N+1, nx), T (N, nu) torques -> xn (N, nx), A (N, nx, nx), B (N, nx, nu),
        fn (N+1, nw), dfn (N+1, nw, nx) (A, B, dfn None without derivatives)."""
        N = T.shape[0]
        X, T = np.ascontiguousarray(X, dtype=float), np.ascontiguousarray(T, dtype=float)
        pl, fe = np.array([float(payload)]), np.ascontiguousarray(fext, dtype=float)
        xn, fn = np.empty((N, self.nx)), np.empty((N + 1, self.nw))
        A = B = dfn = None
        if derivatives:
            A, B = np.empty((N, self.nx, self.nx)), np.empty((N, self.nu, self.nx))
            dfn = np.empty((N + 1, self.nx, self.nw))
        self.fn(N, _ptr(X), _ptr(T), _ptr(pl), _ptr(fe), _ptr(xn), _ptr(A), _ptr(B), _ptr(fn), _ptr(dfn))
        if not derivatives:
            return xn, None, None, fn, None
        # column-major blocks from C: transpose the last two axes
        return xn, A.transpose(0, 2, 1), B.transpose(0, 2, 1), fn, dfn.transpose(0, 2, 1)


class _Buffered:
    """A CasADi Function evaluated in place on NumPy arrays (Function.buffer: no
    conversion to DM).  Inputs are read and outputs written column-major, so an
    output of shape (n, m) in CasADi is here the C-ordered array of shape (m, n)."""

    def __init__(self, f: ca.Function, out_shapes):
        self.buf, self.eval = f.buffer()
        self.n_in = f.n_in()
        self.out = [np.empty(sh) for sh in out_shapes]
        for i, o in enumerate(self.out):
            self.buf.set_res(i, memoryview(o))

    def __call__(self, *args, copy: bool = True):
        """The outputs (without ``copy``: the buffers themselves, overwritten by the next call)."""
        keep = [np.ascontiguousarray(a, dtype=float) for a in args]
        for i, a in enumerate(keep):
            self.buf.set_arg(i, memoryview(a))
        self.eval()
        return [o.copy() for o in self.out] if copy else self.out


class CondensedGaussNewton:
    """Warm-started SQP steps of an ``MPC`` (see the module docstring)."""

    def __init__(self, mpc, so_path, first_load_stage: int, load_scale: float):
        self.m = mpc
        self.first_load_stage, self.load_scale = first_load_stage, load_scale
        cm, N = mpc.cm, mpc.N
        self.N, self.nx, self.nu, self.nw = N, cm.nx, cm.nu, cm.nw
        self.wu = cm.wheel_u                        # the wheel torques in the control input
        self.horizon = Horizon(so_path, self.nx, self.nu, self.nw)
        self.blas = ThreadpoolController()          # found once: not looked up again at every solve
        X, U = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu)
        R, UB = ca.SX.sym("ref", mpc.rs.size1_in(2)), ca.SX.sym("ubar", self.nu)
        r, rN = mpc.rs(X, U, R, UB), mpc.rt(X, R)
        dense = ca.densify
        stage = ca.Function("rj", [X, U, R, UB], [r, dense(ca.jacobian(r, X)), dense(ca.jacobian(r, U))])
        self.stage = _Buffered(stage.map(N), [(N, r.shape[0]), (N, self.nx, r.shape[0]), (N, self.nu, r.shape[0])])
        self.stage_value = _Buffered(ca.Function("r", [X, U, R, UB], [r]).map(N), [(N, r.shape[0])])
        self.terminal = _Buffered(ca.Function("rjN", [X, R], [rN, dense(ca.jacobian(rN, X))]),
                                  [(rN.shape[0],), (self.nx, rN.shape[0])])
        self.nr, self.nrN = r.shape[0], rN.shape[0]
        # rows of r that depend on the state (the tracking terms) and rows that depend
        # on the inputs alone (the effort terms: their Hessian is block-diagonal)
        dep = np.asarray(ca.DM(ca.jacobian(r, X).sparsity(), 1)).any(axis=1)
        self.xrows, self.urows = np.flatnonzero(dep), np.flatnonzero(~dep)
        L = mpc.task.limits
        self.tau_max = mpc.tau_max
        self.rmu = L.traction * cm.radius
        self.margin = L.load_margin
        lo, hi = mpc.lbw[mpc.ix[1]], mpc.ubw[mpc.ix[1]]
        self.bounded = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))      # state components with bounds
        self.xlo, self.xhi = np.maximum(lo[self.bounded], -INF), np.minimum(hi[self.bounded], INF)
        self.n_rows = N * len(self.bounded) + (N + 1 - first_load_stage) * self.nw + 2 * N * self.nw
        # the C side's layout (its arrays kept alive here)
        ints = lambda a: np.ascontiguousarray(a, dtype=np.intc)        # noqa: E731
        self._keep = [ints(self.bounded), ints(self.wu), ints(self.xrows), ints(self.urows),
                      *(np.ascontiguousarray(a, dtype=float) for a in (self.xlo, self.xhi, self.rmu, self.tau_max))]
        ip = [a.ctypes.data_as(_int_p) for a in self._keep[:4]]
        self._layouts = {o: _Layout(N, o, first_load_stage, len(self.bounded), self.nr, self.nrN, len(self.xrows),
                                    len(self.urows), load_scale, self.margin, *ip, *map(_ptr, self._keep[4:]))
                         for o in (0, self.nx)}

    # --- the NLP's layout ---------------------------------------------------------
    def unpack(self, w, x0):
        m = self.m
        return np.vstack([np.asarray(x0, dtype=float)[None], w[m._IX]]), w[m._IU]

    def pack(self, X, U):
        w = np.empty(self.m.nw)
        w[self.m._IX] = X[1:]
        w[self.m._IU] = U
        return w

    def constraints(self, X, U, xn, fn):
        """g in the NLP's order: per stage [x_{k+1} - F; loads (k >= FIRST_LOAD_STAGE); traction]."""
        FIRST_LOAD_STAGE, LOAD_SCALE, N = self.first_load_stage, self.load_scale, self.N
        tw = U[:, self.wu] * self.tau_max[self.wu]
        tr = np.hstack([tw - self.rmu * fn[:N], tw + self.rmu * fn[:N]]) * LOAD_SCALE
        loads = (fn - self.margin) * LOAD_SCALE
        early = np.hstack([X[1:FIRST_LOAD_STAGE + 1] - xn[:FIRST_LOAD_STAGE], tr[:FIRST_LOAD_STAGE]])
        late = np.hstack([X[FIRST_LOAD_STAGE + 1:] - xn[FIRST_LOAD_STAGE:], loads[FIRST_LOAD_STAGE:N],
                          tr[FIRST_LOAD_STAGE:]])
        return np.concatenate([early.ravel(), late.ravel(), loads[N]])

    def residuals(self, X, U, ref, ubar, jacobians: bool = True):
        """Stage residuals r (N, nr) and the terminal one rN, and with jacobians their
        Jacobians Jx (N, nr, nx), Ju (N, nr, nu), JxN (nrN, nx)."""
        args = (X[:-1], U, ref[:, :-1].T, ubar)
        rN, JxN = self.terminal(X[-1], ref[:, -1])
        if not jacobians:
            return self.stage_value(*args)[0], rN
        r, Jx, Ju = self.stage(*args)
        return r, rN, Jx.transpose(0, 2, 1), Ju.transpose(0, 2, 1), JxN.T

    # --- one SQP iteration --------------------------------------------------------
    def linearise(self, X, U, payload, fext, ref, ubar, times) -> Linearisation:
        """The horizon's sensitivities and loads (one C call), the residuals' values and
        Jacobians (one CasADi call) and the Riccati recursion of the unconstrained step."""
        N, nx, nu, nw = self.N, self.nx, self.nu, self.nw
        c0 = time.thread_time()
        X, U = np.ascontiguousarray(X, dtype=float), np.ascontiguousarray(U, dtype=float)
        rN, JxN = self.terminal(X[-1], ref[:, -1])
        r, Jx, Ju = self.stage(X[:-1], U, ref[:, :-1].T, ubar)
        A, B, xn = np.empty((N, nx, nx)), np.empty((N, nu, nx)), np.empty((N, nx))
        fn, dfn = np.empty((N + 1, nw)), np.empty((N + 1, nx, nw))
        pl, fe = np.array([float(payload)]), np.ascontiguousarray(fext, dtype=float)
        lay = ctypes.addressof(self._layouts[0])
        d = [a.ctypes.data for a in (X, U, pl, fe, A, B, xn, fn, dfn)]
        h = self.horizon
        h.linearise_fn(lay, *d)
        c1 = time.thread_time()
        res = (r, Jx, Ju, rN, JxN)
        K, kff, Lg, ok = self._factorise(X, res, A, B, xn)
        times["jacobian"] += (c1 - c0) * 1e3                # sensitivities and residual Jacobians
        times["condense"] += (time.thread_time() - c1) * 1e3   # the Riccati recursion (condensing: ``condense``)
        return Linearisation(X, U, (payload, fext, ref, ubar), res, A, B, xn, fn, dfn, K, kff, Lg, ok)

    def _factorise(self, X, res, A, B, xn):
        """The Riccati recursion of the unconstrained step (``ssmm_mpc_riccati``): K, kff, Lg and
        whether every stage's reduced Hessian was positive definite."""
        N, nx, nu = self.N, self.nx, self.nu
        K, kff, Lg = np.empty((N, nu, nx)), np.empty((N, nu)), np.empty((N, nu, nu))
        ok = self.horizon.riccati_fn(ctypes.addressof(self._layouts[0]), X.ctypes.data,
                                     *(a.ctypes.data for a in (*res, A, B, xn, K, kff, Lg))) == 0
        return K, kff, Lg, ok

    def with_residuals(self, lin: Linearisation, res) -> Linearisation:
        """``lin`` with other residuals and Jacobians (r, Jx, Ju, rN, JxN), its Riccati
        factorisation redone (the benchmark's and tests' QPs with rows at a bound)."""
        K, kff, Lg, ok = self._factorise(lin.X, res, lin.A, lin.B, lin.xn)
        return Linearisation(lin.X, lin.U, lin.args, res, lin.A, lin.B, lin.xn, lin.fn, lin.dfn, K, kff, Lg, ok)

    def _step_buffers(self, dx0):
        """ΔX, ΔU to be filled, the layout (its margin set) and Δx_0's address (0: none)."""
        lay = self._layouts[0]
        lay.margin = self.margin
        x0p = None if dx0 is None else np.ascontiguousarray(dx0, dtype=float).ctypes.data
        return np.empty((self.N + 1, self.nx)), np.empty((self.N, self.nu)), ctypes.addressof(lay), x0p

    def unconstrained(self, lin: Linearisation, dx0=None):
        """(ΔX, ΔU) of the Riccati step from Δx_0 = dx0 (default 0) when it meets every row of the
        condensed QP strictly — then it is that QP's unique minimiser (all multipliers zero, the
        Hessian positive definite), the same as DAQP's to rounding — else None."""
        if not lin.riccati:
            return None
        dX, dU, lay, x0p = self._step_buffers(dx0)
        ok = self.horizon.rollout_fn(lay, lin.X.ctypes.data, lin.U.ctypes.data, x0p,
                                     *(a.ctypes.data for a in (lin.A, lin.B, lin.xn, lin.fn, lin.dfn, lin.K, lin.kff,
                                                               dX, dU)))
        return (dX, dU) if ok == 1 and np.isfinite(dX).all() and np.isfinite(dU).all() else None

    def constrained(self, lin: Linearisation, dx0=None):
        """(ΔX, ΔU): the QP's solution from Δx_0 = dx0 (default 0) by the dual active-set method on
        the stage-wise form (``ssmm_mpc_activeset``: from the Riccati step, each row's H⁻¹a one
        Riccati solve with the factorisation of ``linearise``), or None when it does not give one
        (a stage's reduced Hessian not positive definite, the QP infeasible, the iteration limit):
        the caller then condenses and asks DAQP.  ``self.active_rows``: |W| at the end."""
        self.active_rows = -1
        if not lin.riccati:
            return None
        dX, dU, lay, x0p = self._step_buffers(dx0)
        info = np.zeros(2, dtype=np.intc)
        rc = self.horizon.activeset_fn(lay, lin.X.ctypes.data, lin.U.ctypes.data, x0p,
                                       *(a.ctypes.data for a in (lin.A, lin.B, lin.xn, lin.fn, lin.dfn, lin.K, lin.kff,
                                                                 lin.Lg)), AS_MAX_ITER, dX.ctypes.data, dU.ctypes.data,
                                       info.ctypes.data)
        if rc != 0 or not (np.isfinite(dX).all() and np.isfinite(dU).all()):
            return None
        self.active_rows = int(info[1])
        return dX, dU

    def condense(self, lin: Linearisation, times, free_x0: bool = False) -> QP:
        """The condensed QP of a linearisation (``QP``, one C call: ssmm/mpc/qp_source.py).

        z = Δu (N·nu), or with ``free_x0`` z = [Δx_0; Δu] (nx + N·nu): the initial state's
        step is then a variable too (E_0 = [I 0]), which the real-time iteration
        (ssmm/mpc/rti.py) fixes at x0 − x̄_0 once the state is measured."""
        N, nx, nu = self.N, self.nx, self.nu
        o = nx if free_x0 else 0
        nU, m = N * nu, self.n_rows
        c0 = time.thread_time()
        E, e = np.empty((N + 1, nx, o + nU)), np.empty((N + 1, nx))
        Hu, Hux, fu = np.empty((nU, nU)), np.empty((nU, o)), np.empty(nU)
        Au, Ax, lb, ub = np.empty((m, nU)), np.empty((m, o)), np.empty(nU + m), np.empty(nU + m)
        lay = self._layouts[o]
        lay.margin = self.margin
        arrays = (lin.X, lin.U, *lin.res, lin.A, lin.B, lin.xn, lin.fn, lin.dfn, E, e, Hu, Hux, fu, Au, Ax, lb, ub)
        if self.horizon.condense_fn(ctypes.addressof(lay), *(a.ctypes.data for a in arrays)) != 0:
            raise MemoryError("ssmm_mpc_condense: out of memory")
        times["condense"] += (time.thread_time() - c0) * 1e3
        return QP(Hu, fu, Au, lb, ub, Hux, Ax, E, e)

    def qp(self, X, U, payload, fext, ref, ubar, times, free_x0: bool = False) -> QP:
        """The condensed QP at (X, U): ``condense(linearise(...))``."""
        return self.condense(self.linearise(X, U, payload, fext, ref, ubar, times), times, free_x0)

    def evaluate(self, X, U, payload, fext, ref, ubar):
        """(g in the NLP's order, cost) at (X, U): no derivatives."""
        xn, _, _, fn, _ = self.horizon(X, U * self.tau_max, payload, fext, derivatives=False)
        g = self.constraints(X, U, xn, fn)
        r, rN = self.residuals(X, U, ref, ubar, jacobians=False)
        return g, float(np.sum(r * r) + np.sum(rN * rN))

    def solve(self, w0, x0, payload, fext, ref, ubar, max_iter: int):
        """(success, status, w, g, cost, stats) from the warm start w0."""
        times = {"jacobian": 0.0, "condense": 0.0, "QP": 0.0}
        X, U = self.unpack(w0, x0)
        status, it, ok = "Maximum_Iterations_Exceeded", 0, True
        with self.blas.limit(limits=1, user_api="blas"):      # the full step's matrix-vector products
            for it in range(1, max_iter + 1):
                lin = self.linearise(X, U, payload, fext, ref, ubar, times)
                c0 = time.thread_time()
                fast = self.constrained(lin)
                if fast is not None:
                    dX, dU = fast
                else:
                    q = self.condense(lin, times)
                    du, _, flag, _ = daqp.solve(q.Hu, q.fu, q.Au, q.upper, q.lower)
                    if flag < 1 or not np.all(np.isfinite(du)):
                        times["QP"] += (time.thread_time() - c0) * 1e3
                        status, ok = f"QP_failed (DAQP exit flag {flag})", False
                        break
                    dU, dX = du.reshape(self.N, self.nu), q.E @ du + q.e
                times["QP"] += (time.thread_time() - c0) * 1e3
                step = max(np.abs(dU).max(), np.abs(dX).max())
                U, X = U + dU, X + dX
                X[0] = x0
                if step < TOL_STEP:
                    status = "Solve_Succeeded"
                    break
            c0 = time.thread_time()
            g, cost = self.evaluate(X, U, payload, fext, ref, ubar)
            times["jacobian"] += (time.thread_time() - c0) * 1e3
        stats = {"return_status": status, "success": ok and status == "Solve_Succeeded", "iter_count": it,
                 "t_proc_nlp_jac_fg": times["jacobian"] / 1e3, "t_proc_QP": times["QP"] / 1e3,
                 "t_proc_condense": times["condense"] / 1e3}
        return ok, status, self.pack(X, U), g, cost, stats
