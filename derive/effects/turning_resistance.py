"""Turning resistance of a skid-steer base: a yaw moment against the yaw rate from the
tyres' lateral scrubbing, M_z = -M_tr tanh(ω_z / ω_s) (about z1, on the base).

Kozlowski and Pazderski (2004) model the resistive moment of a skid-steer platform
as the lateral friction of the tyres integrated over their contact patches: it opposes
the yaw rate and saturates at the Coulomb level M_tr; for rubber on soft ground it builds
up with the rate over the rate scale ω_s (after Wong's shear-displacement theory).  The point-contact
friction of the model already gives the Coulomb part of rigid point contacts; this term
is what a real tyre patch (finite width and length, bulldozing of soil) adds.  It is
separate from friction_change: it acts whenever the base yaws, also when no axle
slides, and it does not scale with the wheel loads."""
from __future__ import annotations

from .base import Effect, Param, tanh, zeros


class TurningResistance(Effect):
    id = "turning_resistance"
    title = "turning resistance (tyre scrubbing yaw moment)"
    kind = "generalized_force"
    params = (Param("M_tr", "N m", 0.0, 5.0e4, "saturated turning-resistance moment"),)
    constants = (Param("w_s", "rad/s", 1e-3, 5.0, "yaw rate over which the moment builds up", 0.5),)

    def body_force(self, p, model, q, v, fn_body, let):
        wz = v[2]
        f = zeros(6 * len(model.bodies))
        f[2] = -p["M_tr"] * tanh(wz / p["w_s"])
        return f


EFFECT = TurningResistance()
