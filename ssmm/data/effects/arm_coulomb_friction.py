"""Identification of Coulomb friction in a manipulator joint (derive/effects/arm_coulomb_friction.py)."""
from __future__ import annotations

import numpy as np

from derive.effects import EFFECTS

from .base import JOINTS, JointIdentified


class ArmCoulombFriction(JointIdentified):
    term = EFFECTS["arm_coulomb_friction"]
    channels = (JOINTS,)
    in_inverse_dynamics = True
    excite = "slow arm motion in both directions and reversals (the torque is constant in speed, flips with direction)"

    def regressors(self, sig, const):
        # a nonlinear function of the state: smoothed like the channel itself
        j = self.joint_channel(sig, const)
        return {j: (sig.smooth(np.tanh(sig.joint_rate(j) / const["eps"]))[:, None], None)}


EFFECT = ArmCoulombFriction()
