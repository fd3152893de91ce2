"""A different ground friction coefficient mu (parameter change of the contact law)."""
from __future__ import annotations

import dataclasses

from .base import Effect, Param


class FrictionChange(Effect):
    id = "friction_change"
    title = "changed ground friction"
    kind = "parameter"
    params = (Param("mu", "-", 0.05, 2.0, "friction coefficient of the wheel-ground contact"),)
    channels = ("lateral",)
    in_inverse_dynamics = True          # the lateral channel reads mu from the model
    excite = "turning on the spot and in tight turns both ways (all four wheels sliding)"

    def modify_model(self, p, model):
        return dataclasses.replace(model, contact=dataclasses.replace(model.contact, friction=float(p["mu"])))

    def regressors(self, sig, const):
        # lateral residual = (mu - mu_model) G, G the sliding axles' friction force per unit mu;
        # the identified column is the change mu - mu_model (model_values adds the model's mu)
        return {"lateral": (sig.friction_lateral[:, None], None)}

    def model_values(self, theta, model):
        return {"mu": float(model.contact.friction) + float(theta[0])}


EFFECT = FrictionChange()
