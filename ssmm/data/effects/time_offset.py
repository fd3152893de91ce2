"""A time offset of the IMU stream against the state stream (a sensor effect: no model term):
acc_measured(t) = acc(t - dt); dt > 0: the IMU samples are late."""
from __future__ import annotations

from .base import Param, Sensor


class TimeOffset(Sensor):
    id = "time_offset"
    title = "IMU time offset"
    linear = False
    theta0 = (0.0,)
    params = (Param("dt", "s", -0.5, 0.5, "delay of the IMU samples against the states"),)
    channels = ("imu_x", "imu_y", "imu_z")
    reads = ("acc_pred",)
    excite = "quick accelerations and stops (the delay shows against the velocity's derivative)"

    def resolution(self, sig):
        return {"dt": 0.5 * sig.dt}                      # under half a sample: no offset a log can show

    def contribution(self, sig, theta, const):
        d = float(theta[0])
        shifted = sig.shift(sig.acc_pred, d)
        return {ch: shifted[:, k] - sig.acc_pred[:, k] for k, ch in enumerate(self.channels)}


EFFECT = TimeOffset()
