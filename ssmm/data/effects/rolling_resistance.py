"""Identification of wheel rolling resistance (derive/effects/rolling_resistance.py)."""
from __future__ import annotations

import numpy as np

from derive.effects import EFFECTS

from .base import Identified


class RollingResistance(Identified):
    term = EFFECTS["rolling_resistance"]
    channels = ("traction", "lateral")
    reads = ("N_hat", "yaw_coefficients", "slip", "lateral_weight")
    in_inverse_dynamics = False
    local = True
    excite = "driving straight at a constant low speed, forward and reverse (a force independent of speed)"

    def regressors(self, sig, const):
        # each wheel's row reads f_x + f_rr N tanh(θ̇/eps) as its longitudinal contact force; the
        # base rows read the couples as a pitch moment, which shifts the estimated wheel loads
        per = sig.smooth(sig.N_hat * np.tanh(sig.wheel_rate / const["eps"]))
        dW = np.zeros((len(per), 6))
        dW[:, 1] = -(per * sig.wheel_radius).sum(axis=1)          # measured minus true My
        lat = sig.lateral(0.0, 0.0, per) - sig.mu * sig.friction_lateral_of(sig.loads_of(dW))
        return {"traction": (per.sum(axis=1)[:, None], None), "lateral": (lat[:, None], None)}


EFFECT = RollingResistance()
