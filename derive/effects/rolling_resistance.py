"""Rolling resistance: a couple -f_rr r N tanh(θ̇/eps) about each wheel's axle.

An external moment on the wheel (the ground's normal force shifted ahead of the
axle), not a force at the contact point: a tangential force at a sticking point
would only be absorbed by the friction spring.  It needs the wheel's normal force,
so the term exists in ``state_derivative`` (where the contact gives N) only."""
from __future__ import annotations

import numpy as np

from .base import Effect, Param, tanh, wheels, zeros


class RollingResistance(Effect):
    id = "rolling_resistance"
    title = "wheel rolling resistance"
    kind = "contact_force"
    params = (Param("f_rr", "-", 0.0, 0.3, "rolling-resistance coefficient (couple = f_rr r N)"),)
    constants = (Param("eps", "rad/s", 1e-4, 5.0, "smoothing wheel speed of the sign function", 0.05),)
    channels = ("traction", "lateral")
    in_inverse_dynamics = False
    excite = "driving straight at a constant low speed, forward and reverse (a force independent of speed)"

    def body_force(self, p, model, q, v, fn_body, let):
        if fn_body is None:
            return None
        f = zeros(6 * len(model.bodies))
        for i, r in wheels(model):
            couple = -p["f_rr"] * r * fn_body[i] * tanh(v[5 + i] / p["eps"])
            for j, a in enumerate(model.bodies[i].joint.direction):      # about the axle
                if a != 0:
                    f[6 * i + j] = couple if a == 1 else a * couple
        return f

    def regressors(self, sig, const):
        # each wheel's row reads f_x + f_rr N tanh(θ̇/eps) as its longitudinal contact force; the
        # base rows read the couples as a pitch moment, which shifts the estimated wheel loads
        per = sig.smooth(sig.N_hat * np.tanh(sig.wheel_rate / const["eps"]))
        dW = np.zeros((len(per), 6))
        dW[:, 1] = -(per * sig.wheel_radius).sum(axis=1)          # measured minus true My
        lat = sig.lateral(0.0, 0.0, per) - sig.mu * sig.friction_lateral_of(sig.loads_of(dW))
        return {"traction": (per.sum(axis=1)[:, None], None), "lateral": (lat[:, None], None)}


EFFECT = RollingResistance()
