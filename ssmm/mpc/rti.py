"""Real-time iteration (Diehl, Bock & Schlöder 2005; Gros et al. 2020, section 4) on the
Gauss–Newton QP of ssmm/mpc/condensed.py: one SQP iteration per step, split into a
preparation that needs no measurement and a feedback that does.

* ``prepare`` (after the last step, before x0 is measured): the last plan shifted by
  one step, (X̄, Ū) with X̄_0 the state it predicted for now; the whole horizon
  linearised there (``CondensedGaussNewton.linearise``: the sensitivities in one C call,
  the residuals in one CasADi call) and the Riccati recursion of its unconstrained step
  (feedback gains K_k, k_k and the factors of the stages' reduced Hessians: they do not
  depend on x0);
* ``feedback(x0)``: the QP's solution from Δx_0 = x0 − X̄_0 by the dual active-set method on
  the stage-wise form (``CondensedGaussNewton.constrained``): the Riccati step's rollout,
  which is the solution when it meets every row strictly, else the violated rows added one
  by one, each with one Riccati solve on the prepared factorisation.  Only when that gives
  no solution (a reduced Hessian not positive definite, an infeasible QP, the iteration
  limit) is the QP condensed with the initial step Δx_0 as a variable of its own
  (``condense(free_x0=True)``), so that the QP in Δu is

      min ½ Δuᵀ H_uu Δu + (f_u + H_ux Δx_0)ᵀ Δu
      s.t. lower_u ≤ Δu ≤ upper_u,  lower − A_x Δx_0 ≤ A_u Δu ≤ upper − A_x Δx_0,

  solved by DAQP (its factorisation included), and the full step ū += Δu,
  x̄_k += E_k [Δx_0; Δu] + e_k.

With x0 = X̄_0 the feedback's iterate is the first iterate of the condensed SQP from
the same guess (the QPs are the same); otherwise it is its first-order prediction
(the linearisation point of stage 0 is X̄_0, not x0).  The parameters the model
carries (payload, the disturbance estimate fext) are those known at preparation.
Both phases are timed (CPU time of the calling thread; the condensed path's
matrix-vector products on one BLAS thread).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import daqp
import numpy as np

from .condensed import QP, CondensedGaussNewton, Linearisation


@dataclass
class Prepared:
    """One step's linearisation, waiting for x0."""
    X: np.ndarray          # (N+1, nx) the shifted guess; X[0] the predicted x0
    U: np.ndarray          # (N, nu) scaled inputs
    lin: Linearisation     # the horizon's linearisation and its Riccati gains
    args: tuple            # (payload, fext, ref, ubar) of the linearisation
    prepare_ms: float      # CPU time of the preparation
    qp: QP | None = field(default=None)     # the condensed QP (free Δx_0), made for DAQP's fallback only


class RealTimeIteration:
    """The preparation / feedback split of one Gauss–Newton SQP iteration (module docstring)."""

    def __init__(self, gn: CondensedGaussNewton):
        self.gn = gn

    def prepare(self, X, U, payload, fext, ref, ubar) -> Prepared:
        """Linearise at the guess (X, U), X[0] the predicted initial state."""
        times = {"jacobian": 0.0, "condense": 0.0}
        c0 = time.thread_time()
        X, U = np.array(X, dtype=float), np.array(U, dtype=float)
        lin = self.gn.linearise(X, U, payload, fext, ref, ubar, times)
        prep = Prepared(X, U, lin, (payload, fext, ref, ubar), 0.0)
        prep.prepare_ms = (time.thread_time() - c0) * 1e3
        return prep

    def condensed(self, prep: Prepared) -> QP:
        """The prepared step's condensed QP with the initial step free (made once)."""
        if prep.qp is None:
            prep.qp = self.gn.condense(prep.lin, {"condense": 0.0}, free_x0=True)
        return prep.qp

    def feedback(self, prep: Prepared, x0):
        """(ok, status, X, U, feedback CPU ms): the step for the measured state x0."""
        c0 = time.thread_time()
        dx0 = np.asarray(x0, dtype=float) - prep.X[0]
        fast = self.gn.constrained(prep.lin, dx0)
        if fast is not None:
            X, U = prep.X + fast[0], prep.U + fast[1]
        else:
            q = self.condensed(prep)
            nU = prep.U.size
            with self.gn.blas.limit(limits=1, user_api="blas"):
                shift = q.Ax @ dx0
                lower, upper = q.lower.copy(), q.upper.copy()
                lower[nU:] -= shift
                upper[nU:] -= shift
                du, _, flag, _ = daqp.solve(q.Hu, q.fu + q.Hux @ dx0, q.Au, upper, lower)
                if flag < 1 or not np.all(np.isfinite(du)):
                    return False, f"QP_failed (DAQP exit flag {flag})", prep.X, prep.U, (time.thread_time() - c0) * 1e3
                X = prep.X + q.E @ np.concatenate([dx0, du]) + q.e
            U = prep.U + du.reshape(prep.U.shape)
        X[0] = x0
        return True, "Maximum_Iterations_Exceeded", X, U, (time.thread_time() - c0) * 1e3
