"""First-order lag between the commanded (logged) and the applied wheel torque:
T dτ_applied/dt = τ_command - τ_applied (a state extension: one state per wheel)."""
from __future__ import annotations

from .base import Effect, Param, wheels


class DriveLag(Effect):
    id = "drive_lag"
    title = "drive-torque lag"
    kind = "state"
    params = (Param("T", "s", 0.0, 2.0, "time constant of the wheel drives"),)

    def n_states(self, model):
        return len(wheels(model))

    def state_rate(self, p, model, q, v, z, tau, let):
        """(tau with the wheels' applied torques, dz/dt)."""
        tau = list(tau)
        zdot = []
        for k, (i, _) in enumerate(wheels(model)):
            j = i - 1
            zdot.append(let((tau[j] - z[k]) / p["T"]))
            tau[j] = z[k]
        return tau, zdot


EFFECT = DriveLag()
