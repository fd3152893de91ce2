"""A time offset of the torque stream against the state stream (a sensor effect: no model term):
tau_logged(t) = tau(t - dt); dt > 0: the torque samples are late.

Every channel that reads the logged torques then sees tau_logged - tau =
tau_logged(t) - tau_logged(t + dt) ≈ -dt dtau/dt: a phase lead of the torque,
which on the arm alone resembles viscous friction (a torque following the arm's
acceleration's integral).  The offset is a property of the logging, never of the
machine: identification reports it as a sensor artifact."""
from __future__ import annotations

import numpy as np

from .base import JOINTS, Param, Sensor, cross_correlation


class TorqueTimeOffset(Sensor):
    id = "torque_time_offset"
    title = "torque-stream time offset"
    linear = False
    theta0 = (0.0,)
    params = (Param("dt", "s", -0.5, 0.5, "delay of the torque samples against the states"),)
    channels = (JOINTS, "traction", "lateral")
    reads = ("yaw_coefficients",)
    excite = "quick torque changes on the arm and the drives (starts, stops, reversals)"

    def resolution(self, sig):
        return {"dt": 0.5 * sig.dt}                      # under half a sample: no offset a log can show

    def contribution(self, sig, theta, const):
        d = float(theta[0])
        dtau = sig.tau_logged - sig.shift(sig.tau_logged, -d)     # measured minus true torque, tau(t) = tau_logged(t + dt)
        g = sig.geom
        per = dtau[:, g.wheel_tau] / sig.wheel_radius
        joints = {j: dtau[:, g.joint_tau[k]].copy() for k, j in enumerate(g.joints)}    # (their own: dtau let go)
        return {**joints, "traction": per.sum(axis=1), "lateral": sig.lateral(0.0, 0.0, per)}

    def initial(self, sig, chans):
        """The lag that maximises the cross-correlation of the logged torque of the first
        manipulator joint (the CAT's arm) with its inverse dynamics (tau_logged(t) = ID(t - dt)),
        refined by a parabola through the peak; the fit starts there."""
        g = sig.geom
        j = g.joints[0]
        m = chans[j].mask if j in chans else sig.valid
        a = np.where(m, sig.tau_logged[:, g.arm_tau], 0.0)
        b = np.where(m, sig.id[:, g.arm_v], 0.0)
        a = np.where(m, a - a[m].mean(), 0.0)
        b = np.where(m, b - b[m].mean(), 0.0)
        maxlag = int(min(0.5 / sig.dt, len(a) // 4))
        lags, vals = cross_correlation(a, b, maxlag)
        k = int(np.argmax(vals))
        lag = float(lags[k])
        if 0 < k < len(vals) - 1:          # parabola through the peak
            y0, y1, y2 = vals[k - 1], vals[k], vals[k + 1]
            den = y0 - 2 * y1 + y2
            if den < 0:
                lag += 0.5 * (y0 - y2) / den
        return (float(np.clip(lag * sig.dt, self.params[0].lo, self.params[0].hi)),)


EFFECT = TorqueTimeOffset()
