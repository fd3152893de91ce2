"""Rolling resistance: a couple -f_rr r N tanh(θ̇/eps) about each wheel's axle.

An external moment on the wheel (the ground's normal force shifted ahead of the
axle), not a force at the contact point: a tangential force at a sticking point
would only be absorbed by the friction spring.  It needs the wheel's normal force,
so the term exists in ``state_derivative`` (where the contact gives N) only."""
from __future__ import annotations

from .base import Effect, Param, tanh, wheels, zeros


class RollingResistance(Effect):
    id = "rolling_resistance"
    title = "wheel rolling resistance"
    kind = "contact_force"
    params = (Param("f_rr", "-", 0.0, 0.3, "rolling-resistance coefficient (couple = f_rr r N)"),)
    constants = (Param("eps", "rad/s", 1e-4, 5.0, "smoothing wheel speed of the sign function", 0.05),)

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


EFFECT = RollingResistance()
