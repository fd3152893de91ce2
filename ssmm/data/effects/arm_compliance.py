"""Joint compliance of a manipulator joint (a Machine effect: the derived tree's joints are rigid,
so there is no model term): a spring of stiffness k = 1/c between the joint's actuator, where its
angle is measured, and the link.  The logged angle leads the link's by c tau:

    q_logged = q_link + c tau_j,   q̇_logged = q̇_link + c τ̇_j,   q̈_logged = q̈_link + c τ̈_j

and the rigid model's inverse dynamics, evaluated at the logged states, misses

    tau - ID(x_logged) = ID(x_link) - ID(x_logged) ≈ -c (∂ID/∂x) · [tau_j, τ̇_j, τ̈_j] e_j

on every manipulator joint's channel (the joint's own and the others' through the coupling).
The regressor is that directional derivative of the residual's own inverse-dynamics kernel
(ssmm/data/kernels.py ``kernel``), by central differences at a step c0 of the order of a real
joint's compliance.  Against a payload (∝ the gravity torque Jᵀf): compliance is ∝ the
derivative of the torque along the joint times the torque itself, which changes sign where the
gravity torque peaks (the arm horizontal) and a payload's does not.
"""
from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter

from ..kernels import by_rows
from ..log_gaps import smoothing_samples
from .base import JOINTS, Machine, Param

# the torque's derivatives in the lead are taken from the torque pre-smoothed over PRE of the
# residual's window: flat across the band the residual's own smoothing passes (its
# differentiated noise would bias c low, errors in the regressor), and no second full-window
# smoothing of the signal (which would bias c high)
PRE = 0.5
SIGNAL = 10.0      # the torque's spread over its noise's (logged less smoothed) below which the lead is not resolved
C0 = 1e-6          # rad/(N m): the differences' step (a 1e6 N m/rad joint: 0.04 rad at 4e4 N m)


class ArmCompliance(Machine):
    id = "arm_compliance"
    title = "arm joint compliance"
    params = (Param("c", "rad/(N m)", 0.0, 1e-4,
                    "compliance 1/k between the joint's actuator (its measured angle) and the link"),)
    options = ("joint",)
    channels = (JOINTS, "traction", "lateral")
    reads = ("yaw_coefficients", "slip", "lateral_weight")
    excite = "holding the arm at several angles under load, raising and lowering it (the lead c tau changes with the torque)"

    def channels_on(self, joints, const=None) -> tuple:
        j = (const or {}).get("joint") or (joints[0] if joints else None)
        return tuple(joints) + ("traction", "lateral") if j in joints else ()

    def fits_on(self, channel: str) -> bool:
        """The manipulator joints' channels fix c; the base's carry its prediction (and their
        disagreement rejects a look-alike: a torque sensor's gain)."""
        return channel not in ("traction", "lateral")

    def regressors(self, sig, const):
        g = sig.geom
        j = (const or {}).get("joint") or g.joints[0]
        k = g.joints.index(j)
        jt, jq, jv = g.joint_tau[k], g.joint_q[k], g.joint_v[k]
        # the pipeline uses the logged q as it is and smooths the logged v (vdot: the smoothed
        # derivative of it): the lead in q is c times the torque as logged, in v and vdot c times
        # its rate smoothed and differentiated the same way
        raw = sig.tau_raw[:, jt]
        m = sig.valid
        noise = float(np.std((raw - sig.tau_logged[:, jt])[m])) if m.any() else 0.0
        if not m.any() or float(np.std(sig.tau_logged[m, jt])) < SIGNAL * noise:
            # a torque at its sensor's noise: the lead's regressor would be that noise's own
            # derivative, correlated with the residual's noise (a false fit), not a lead
            zero = np.zeros((len(raw), 1))
            return {c: (zero, None) for c in g.joints + ("traction", "lateral")}
        w = smoothing_samples(sig.dt, PRE * sig.opts.window, sig.opts.polyorder)
        pre = sig.each(lambda x: savgol_filter(x, w, sig.opts.polyorder, mode="interp"), raw)
        rate = sig.each(lambda x: np.gradient(x, sig.dt), pre)
        f = sig.inverse_dynamics.fresh          # (each stepped chunk is new: not remembered)

        def change(q, v, vd, dq, dv, dvd):   # ∂(ID(x_link) - ID(x_logged))/∂c along the lead
            lead = ((q, jq, dq), (v, jv, dv), (vd, jv, dvd))
            plus = f(*(_stepped(x, col, dx, +1) for x, col, dx in lead))
            minus = f(*(_stepped(x, col, dx, -1) for x, col, dx in lead))
            return -(plus - minus) / (2 * C0)
        # (each row from its own states alone: in chunks of rows, the stepped states of a chunk at a time)
        d = by_rows(change, sig.q, sig.v, sig.vdot, raw, sig.smooth(rate), sig.smooth(rate, deriv=1))
        out = {jn: (d[:, g.joint_v[i]][:, None], None) for i, jn in enumerate(g.joints)}
        # the base rows and the wheels' rows at the logged state miss the same: the base's wrench
        # W = d[:6] (measured minus true -W, as a payload's: payload.py), each wheel's force d_w / r
        # (as a torque offset's: torque_time_offset.py); the wheel loads from the base rows miss
        # their share of W, and so does mu N
        W = d[:, :6]
        per = d[:, g.wheel_v] / sig.wheel_radius
        lat = sig.lateral(-W[:, 2], -W[:, 4], per) + sig.mu * sig.friction_lateral_of(sig.loads_of(W))
        return {**out, "traction": ((W[:, 3] + per.sum(axis=1))[:, None], None), "lateral": (lat[:, None], None)}


def _stepped(x, col, dx, sign: int):
    """x ± C0 e_col dx: the state stepped along the lead in one column; elsewhere x ± 0.0 (the
    numbers x ± C0 times a dense step, zero outside the column, gives), without that dense step."""
    y = x + 0.0 if sign > 0 else x - 0.0
    y[:, col] = x[:, col] + C0 * dx if sign > 0 else x[:, col] - C0 * dx
    return y


EFFECT = ArmCompliance()
