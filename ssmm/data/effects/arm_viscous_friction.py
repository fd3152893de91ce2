"""Identification of viscous friction in a manipulator joint (derive/effects/arm_viscous_friction.py)."""
from __future__ import annotations

from derive.effects import EFFECTS

from .base import JOINTS, JointIdentified


class ArmViscousFriction(JointIdentified):
    term = EFFECTS["arm_viscous_friction"]
    channels = (JOINTS,)
    in_inverse_dynamics = True
    excite = "arm motion at several different speeds (the torque grows with the speed)"

    def regressors(self, sig, const):
        # tau = ID + b q̇: the residual tau - ID is b q̇
        j = self.joint_channel(sig, const)
        return {j: (sig.joint_rate(j)[:, None], None)}


EFFECT = ArmViscousFriction()
