"""Viscous friction in a manipulator joint: a generalized force -b q̇_j (the option ``joint``
names the joint, default the first manipulator joint: the CAT's arm)."""
from __future__ import annotations

from .base import JointEffect, Param, zeros


class ArmViscousFriction(JointEffect):
    id = "arm_viscous_friction"
    title = "arm-joint viscous friction"
    kind = "generalized_force"
    params = (Param("b", "N m s/rad", 0.0, 1e5, "viscous coefficient of the joint (N s/m: prismatic)"),)

    def joint_force(self, p, model, q, v, let):
        j = model.joint_index(self.joint_of(p, model))
        tau = zeros(model.nv - 6)
        tau[j] = -p["b"] * v[6 + j]
        return tau


EFFECT = ArmViscousFriction()
