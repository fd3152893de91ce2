"""Coulomb friction in a manipulator joint, smoothed: -c tanh(q̇_j / eps) (the option ``joint``
names the joint, default the first manipulator joint: the CAT's arm)."""
from __future__ import annotations

from .base import JointEffect, Param, tanh, zeros


class ArmCoulombFriction(JointEffect):
    id = "arm_coulomb_friction"
    title = "arm-joint Coulomb friction"
    kind = "generalized_force"
    params = (Param("c", "N m", 0.0, 2e4, "Coulomb friction torque of the joint (N: prismatic)"),)
    constants = (Param("eps", "rad/s", 1e-4, 1.0, "smoothing speed of the sign function", 0.02),)

    def joint_force(self, p, model, q, v, let):
        j = model.joint_index(self.joint_of(p, model))
        tau = zeros(model.nv - 6)
        tau[j] = -p["c"] * tanh(v[6 + j] / p["eps"])
        return tau


EFFECT = ArmCoulombFriction()
