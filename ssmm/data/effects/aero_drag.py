"""Identification of aerodynamic drag on the base (derive/effects/aero_drag.py)."""
from __future__ import annotations

import numpy as np

from derive.effects import EFFECTS

from .base import Identified


class AeroDrag(Identified):
    term = EFFECTS["aero_drag"]
    channels = ("traction", "lateral")
    reads = ("yaw_coefficients", "slip", "lateral_weight")
    in_inverse_dynamics = True
    excite = "driving at several different constant speeds, forward and reverse (the force grows with v²)"

    def regressors(self, sig, const):
        v = sig.v_lin
        speed = np.linalg.norm(v, axis=1)
        # the base rows read contact + drag force as the contact force: traction residual =
        # -(drag along x1) = +1/2 rho CdA |v| v_x; lateral: measured minus true = the drag
        k = 0.5 * const["rho"] * speed
        fx_, fy_ = sig.smooth(k * v[:, 0]), sig.smooth(k * v[:, 1])     # smoothed like the channels
        dW = np.zeros((len(v), 6))
        dW[:, 3], dW[:, 4] = -fx_, -fy_                          # measured minus true: the drag
        lat = sig.lateral(0.0, -fy_, 0.0) - sig.mu * sig.friction_lateral_of(sig.loads_of(dW))
        return {"traction": (fx_[:, None], None), "lateral": (lat[:, None], None)}


EFFECT = AeroDrag()
