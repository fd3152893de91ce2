"""Coulomb friction in a manipulator joint, smoothed: -c tanh(q̇_j / eps) (the option ``joint``
names the joint, default the first manipulator joint: the CAT's arm)."""
from __future__ import annotations

import numpy as np

from .base import JOINTS, JointEffect, Param, tanh, zeros


class ArmCoulombFriction(JointEffect):
    id = "arm_coulomb_friction"
    title = "arm-joint Coulomb friction"
    kind = "generalized_force"
    params = (Param("c", "N m", 0.0, 2e4, "Coulomb friction torque of the joint (N: prismatic)"),)
    constants = (Param("eps", "rad/s", 1e-4, 1.0, "smoothing speed of the sign function", 0.02),)
    channels = (JOINTS,)
    in_inverse_dynamics = True
    excite = "slow arm motion in both directions and reversals (the torque is constant in speed, flips with direction)"

    def joint_force(self, p, model, q, v, let):
        j = model.joint_index(self.joint_of(p, model))
        tau = zeros(model.nv - 6)
        tau[j] = -p["c"] * tanh(v[6 + j] / p["eps"])
        return tau

    def regressors(self, sig, const):
        # a nonlinear function of the state: smoothed like the channel itself
        j = self.joint_channel(sig, const)
        return {j: (sig.smooth(np.tanh(sig.joint_rate(j) / const["eps"]))[:, None], None)}


EFFECT = ArmCoulombFriction()
