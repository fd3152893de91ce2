"""Identification of the drive-torque lag (derive/effects/drive_lag.py: one state per wheel)."""
from __future__ import annotations

from derive.effects import EFFECTS

from .base import Identified


class DriveLag(Identified):
    term = EFFECTS["drive_lag"]
    channels = ("traction", "lateral")
    reads = ("yaw_coefficients",)
    linear = False
    theta0 = (0.05,)
    in_inverse_dynamics = False
    excite = "quick changes of the drive torque (start/stop, reversals): the response lags the command"

    def contribution(self, sig, theta, const):
        T = float(theta[0])
        # the logged minus the applied torques' total longitudinal force and its yaw moment (the
        # lateral channel reads the wheels' forces only through that moment)
        force, moment = sig.lag_change(T)
        return {"traction": force, "lateral": sig.lateral(moment, 0.0, 0.0)}


EFFECT = DriveLag()
