"""A constant bias of the accelerometer (a sensor effect: no model term)."""
from __future__ import annotations

import numpy as np

from .base import Param, Sensor


class ImuBias(Sensor):
    id = "imu_bias"
    title = "accelerometer bias"
    params = tuple(Param(f"b{a}", "m/s^2", -3.0, 3.0, f"bias of acc_{a}") for a in "xyz")
    channels = ("imu_x", "imu_y", "imu_z")
    local = True
    excite = "standing still at several attitudes (a bias does not turn with gravity)"

    def regressors(self, sig, const):
        n = len(sig.t)
        out = {}
        for k, ch in enumerate(self.channels):
            X = np.zeros((n, 3))
            X[:, k] = 1.0
            out[ch] = (X, None)
        return out


EFFECT = ImuBias()
