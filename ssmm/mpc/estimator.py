"""Offset-free NMPC: a disturbance wrench on the base, estimated from the control
model's one-step prediction error.

The control model is not the plant (softer, smoother contact; lateral friction
viscous at small slip; no tyre creep), so a controller that trusts it lags the
reference by a steady few centimetres.  The usual remedy (Pannocchia & Rawlings,
offset-free MPC) augments the model with a constant disturbance d and estimates it:
here d = (m_z, f_x, f_y), a planar wrench on the base in F1 — what the mismatch in
traction, turning resistance and drag amounts to.  The forces act at the contact
plane (height z_c of the wheel bottoms in F1), where those effects do: as a
spatial force at the F1 origin, fext = [-z_c f_y, z_c f_x, m_z, f_x, f_y, 0], so
that the estimate moves no load between the axles that the ground does not.  Heave, pitch and roll are not
estimated: the plant's measurement map already replaces them (ssmm/mpc/plant.py).

Each MPC step, with x̂_k the measurement, u_k the torque applied over the sample
and F the shooting step (the compiled RK4 of the generated model):

    e      = x̂_{k+1} - F(x̂_k, u_k, d)           rows ω_z, v_x, v_y
    B      = ∂F/∂d (x̂_k, u_k, d)                  (3 x 3, CasADi AD of the same step)
    d     <- clip(d + γ B⁻¹ e)                    γ = [mpc] disturbance_gain

— a Newton step on the prediction error, damped by γ ∈ (0, 1] (γ = 0 switches
the estimator off; on the curve task γ = 0.3 already oscillates, 0.1 does not),
each step and the result clipped to ±limit (half the weight as a force, half the
weight × 1 m as a moment).  d enters the OCP as the control model's fext input, a
parameter (no derivative).  The controller calls ``update`` only for consecutive
samples (ssmm/mpc/controller.py: a restart or a gap drops the previous sample).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

ROWS = ("wz", "vx", "vy")    # the control-state entries the disturbance d = (m_z, f_x, f_y) moves


def wrench(d, z_c: float):
    """fext (spatial force on the base at the F1 origin, F1 axes) of d = (m_z, f_x, f_y)
    with the forces acting at height z_c (F1); d may be numbers or CasADi symbols."""
    mz, fx, fy = d[0], d[1], d[2]
    return [-z_c * fy, z_c * fx, mz, fx, fy, 0.0]


class DisturbanceEstimator:
    def __init__(self, step: ca.Function, gain: float, weight: float, contact_height: float, ix: dict):
        """step: F(x, tau, payload, fext) -> x next (SX, the shooting step);
        ix: the control state's index of each entry name (ControlModel.ix);
        weight: machine + payload weight [N] (sets the clipping limits);
        contact_height: z of the wheel bottoms in F1 [m] (where the forces act)."""
        self.gain = float(gain)
        self.z_c = float(contact_height)
        self.limit = np.array([0.5 * weight, 0.5 * weight, 0.5 * weight])
        X, T, G = (ca.SX.sym(n, step.size1_in(i)) for i, n in enumerate(("x", "tau", "payload")))
        D = ca.SX.sym("d", 3)
        xn = step(X, T, G, ca.vertcat(*wrench(ca.vertsplit(D), self.z_c)))
        self.rows = [ix[n] for n in ROWS]
        rows = ca.vertcat(*[xn[i] for i in self.rows])
        self._f = ca.Function("prediction", [X, T, G, D], [rows, ca.jacobian(rows, D)])
        self.reset()

    def reset(self):
        self.d = np.zeros(3)

    @property
    def fext(self) -> np.ndarray:
        """The estimate as the control model's fext (spatial force on the base, F1)."""
        return np.array(wrench(self.d, self.z_c), dtype=float)

    def update(self, x_prev, tau_prev, payload: float, x_now) -> np.ndarray:
        """One estimator step after a sample; returns d = (m_z, f_x, f_y)."""
        if self.gain <= 0:
            return self.d
        pred, B = self._f(x_prev, tau_prev, payload, self.d)
        err = np.asarray(x_now, dtype=float)[self.rows] - np.asarray(pred).ravel()
        try:
            step = np.linalg.solve(np.asarray(B), err)
        except np.linalg.LinAlgError:
            return self.d
        if np.all(np.isfinite(step)):
            step = np.clip(step, -self.limit, self.limit)
            self.d = np.clip(self.d + self.gain * step, -self.limit, self.limit)
        return self.d
