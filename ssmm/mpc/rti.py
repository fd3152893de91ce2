"""Real-time iteration (Diehl, Bock & Schlöder 2005; Gros et al. 2020, section 4) on the
condensed Gauss–Newton QP of ssmm/mpc/condensed.py: one SQP iteration per step, split
into a preparation that needs no measurement and a feedback that does.

* ``prepare`` (after the last step, before x0 is measured): the last plan shifted by
  one step, (X̄, Ū) with X̄_0 the state it predicted for now; the whole horizon
  linearised there and condensed with the initial step Δx_0 as a variable of its own
  (``CondensedGaussNewton.qp(free_x0=True)``), so that the QP in Δu is

      min ½ Δuᵀ H_uu Δu + (f_u + H_ux Δx_0)ᵀ Δu
      s.t. lower_u ≤ Δu ≤ upper_u,  lower − A_x Δx_0 ≤ A_u Δu ≤ upper − A_x Δx_0;

* ``feedback(x0)``: Δx_0 = x0 − X̄_0 moves the linear term and the bounds; the QP in Δu
  is solved by the unconstrained minimiser when it meets every row strictly (H_uu's
  Cholesky factor made in the preparation: two triangular solves and one product with
  A_u, ``condensed.unconstrained_step``), else by one DAQP solve of the dense QP (its
  factorisation included: DAQP's own workspace set up in the preparation instead costs
  more than the whole solve of this QP); then the full step ū += Δu,
  x̄_k += E_k [Δx_0; Δu] + e_k.

With x0 = X̄_0 the feedback's iterate is the first iterate of the condensed SQP from
the same guess (the QPs are the same); otherwise it is its first-order prediction
(the linearisation point of stage 0 is X̄_0, not x0).  The parameters the model
carries (payload, the disturbance estimate fext) are those known at preparation.
Both phases are timed (CPU time of the calling thread; the preparation is one C call and
CasADi's, the feedback's matrix-vector products run on one BLAS thread).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import daqp
import numpy as np

from .condensed import CondensedGaussNewton, factor, unconstrained_step


@dataclass
class Prepared:
    """One step's linearisation, waiting for x0."""
    X: np.ndarray          # (N+1, nx) the shifted guess; X[0] the predicted x0
    U: np.ndarray          # (N, nu) scaled inputs
    H_uu: np.ndarray       # (N·nu, N·nu)
    A_u: np.ndarray        # (rows, N·nu)
    f_u: np.ndarray        # (N·nu,)
    H_ux: np.ndarray       # (N·nu, nx)
    A_x: np.ndarray        # (rows, nx): the constraint rows' dependence on Δx_0
    lower: np.ndarray      # bounds at Δx_0 = 0: N·nu simple bounds, then the rows of A
    upper: np.ndarray
    E: np.ndarray          # (N+1, nx, nx + N·nu): Δx_k = E_k [Δx_0; Δu] + e_k
    e: np.ndarray          # (N+1, nx)
    R: np.ndarray | None   # H_uu's upper Cholesky factor (None: not positive definite)
    args: tuple            # (payload, fext, ref, ubar) of the linearisation
    prepare_ms: float      # CPU time of the preparation


class RealTimeIteration:
    """The preparation / feedback split of one Gauss–Newton SQP iteration (module docstring)."""

    def __init__(self, gn: CondensedGaussNewton):
        self.gn = gn

    def prepare(self, X, U, payload, fext, ref, ubar) -> Prepared:
        """Linearise and condense at the guess (X, U), X[0] the predicted initial state."""
        gn = self.gn
        times = {"jacobian": 0.0, "condense": 0.0}
        c0 = time.thread_time()
        X, U = np.array(X, dtype=float), np.array(U, dtype=float)
        q = gn.qp(X, U, payload, fext, ref, ubar, times, free_x0=True)
        with gn.blas.limit(limits=1, user_api="blas"):
            R = factor(q.Hu)
        return Prepared(X, U, q.Hu, q.Au, q.fu, q.Hux, q.Ax, q.lower, q.upper, q.E, q.e, R,
                        (payload, fext, ref, ubar), (time.thread_time() - c0) * 1e3)

    def feedback(self, prep: Prepared, x0):
        """(ok, status, X, U, feedback CPU ms): the step for the measured state x0."""
        c0 = time.thread_time()
        nU = prep.U.size
        dx0 = np.asarray(x0, dtype=float) - prep.X[0]
        shift = prep.A_x @ dx0
        lower, upper = prep.lower.copy(), prep.upper.copy()
        lower[nU:] -= shift
        upper[nU:] -= shift
        with self.gn.blas.limit(limits=1, user_api="blas"):
            f = prep.f_u + prep.H_ux @ dx0
            du, flag = unconstrained_step(prep.R, f, prep.A_u, lower, upper), 1
            if du is None:
                du, _, flag, _ = daqp.solve(prep.H_uu, f, prep.A_u, upper, lower)
            if flag < 1 or not np.all(np.isfinite(du)):
                return False, f"QP_failed (DAQP exit flag {flag})", prep.X, prep.U, (time.thread_time() - c0) * 1e3
            X = prep.X + prep.E @ np.concatenate([dx0, du]) + prep.e
        X[0] = x0
        U = prep.U + du.reshape(prep.U.shape)
        return True, "Maximum_Iterations_Exceeded", X, U, (time.thread_time() - c0) * 1e3
