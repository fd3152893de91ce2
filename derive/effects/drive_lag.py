"""First-order lag between the commanded (logged) and the applied wheel torque:
T dτ_applied/dt = τ_command - τ_applied (a state extension: one state per wheel)."""
from __future__ import annotations

from .base import Effect, Param, wheels


class DriveLag(Effect):
    id = "drive_lag"
    title = "drive-torque lag"
    kind = "state"
    params = (Param("T", "s", 0.0, 2.0, "time constant of the wheel drives"),)
    channels = ("traction", "lateral")
    linear = False
    theta0 = (0.05,)
    in_inverse_dynamics = False
    excite = "quick changes of the drive torque (start/stop, reversals): the response lags the command"

    def n_states(self, model):
        return len(wheels(model))

    def state_rate(self, p, model, z, tau, let):
        """(tau with the wheels' applied torques, dz/dt)."""
        tau = list(tau)
        zdot = []
        for k, (i, _) in enumerate(wheels(model)):
            j = i - 1
            zdot.append(let((tau[j] - z[k]) / p["T"]))
            tau[j] = z[k]
        return tau, zdot

    def contribution(self, sig, theta, const):
        T = float(theta[0])
        # the logged minus the applied torques' total longitudinal force and its yaw moment (the
        # lateral channel reads the wheels' forces only through that moment)
        force, moment = sig.lag_change(T)
        return {"traction": force, "lateral": sig.lateral(moment, 0.0, 0.0)}


EFFECT = DriveLag()
