"""Identification of the turning resistance of a skid-steer base
(derive/effects/turning_resistance.py)."""
from __future__ import annotations

import numpy as np

from derive.effects import EFFECTS

from .base import Identified


class TurningResistance(Identified):
    term = EFFECTS["turning_resistance"]
    channels = ("lateral",)
    reads = ("yaw_coefficients",)
    in_inverse_dynamics = True
    excite = "turning on the spot both ways at several yaw rates"

    def regressors(self, sig, const):
        wz = sig.v[:, 2]
        # the base rows read the moment as part of the contact's yaw moment: measured minus
        # true = M_z: the regressor is the moment per unit M_tr
        m = -sig.smooth(np.tanh(wz / const["w_s"]))
        return {"lateral": (sig.lateral(m, 0.0, 0.0)[:, None], None)}


EFFECT = TurningResistance()
