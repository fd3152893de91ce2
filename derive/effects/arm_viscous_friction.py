"""Viscous friction in the arm joint: a generalized force -b q̇_arm."""
from __future__ import annotations

from .base import Effect, Param, joint_index, zeros


class ArmViscousFriction(Effect):
    id = "arm_viscous_friction"
    title = "arm-joint viscous friction"
    kind = "generalized_force"
    params = (Param("b", "N m s/rad", 0.0, 1e5, "viscous coefficient of the arm joint"),)
    channels = ("arm",)
    in_inverse_dynamics = True
    excite = "arm motion at several different speeds (the torque grows with the speed)"
    joint = "arm"

    def joint_force(self, p, model, tree, q, v, let):
        j = joint_index(model, self.joint)
        tau = zeros(model.nv - 6)
        tau[j] = -p["b"] * v[6 + j]
        return tau

    def regressors(self, sig, const):
        # tau = ID + b q̇: the residual tau - ID is b q̇
        return {"arm": (sig.arm_rate[:, None], None)}


EFFECT = ArmViscousFriction()
