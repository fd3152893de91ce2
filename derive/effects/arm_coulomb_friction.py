"""Coulomb friction in the arm joint, smoothed: -c tanh(q̇_arm / eps)."""
from __future__ import annotations

import numpy as np

from .base import Effect, Param, joint_index, tanh, zeros


class ArmCoulombFriction(Effect):
    id = "arm_coulomb_friction"
    title = "arm-joint Coulomb friction"
    kind = "generalized_force"
    params = (Param("c", "N m", 0.0, 2e4, "Coulomb friction torque of the arm joint"),)
    constants = (Param("eps", "rad/s", 1e-4, 1.0, "smoothing speed of the sign function", 0.02),)
    channels = ("arm",)
    in_inverse_dynamics = True
    excite = "slow arm motion in both directions and reversals (the torque is constant in speed, flips with direction)"
    joint = "arm"

    def joint_force(self, p, model, tree, q, v, let):
        j = joint_index(model, self.joint)
        tau = zeros(model.nv - 6)
        tau[j] = -p["c"] * tanh(v[6 + j] / p["eps"])
        return tau

    def regressors(self, sig, const):
        # a nonlinear function of the state: smoothed like the channel itself
        return {"arm": (sig.smooth(np.tanh(sig.arm_rate / const["eps"]))[:, None], None)}


EFFECT = ArmCoulombFriction()
