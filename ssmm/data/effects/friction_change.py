"""Identification of a changed ground friction coefficient (derive/effects/friction_change.py)."""
from __future__ import annotations

from derive.effects import EFFECTS

from .base import Identified


class FrictionChange(Identified):
    term = EFFECTS["friction_change"]
    channels = ("lateral",)
    reads = ("friction_lateral",)
    in_inverse_dynamics = True          # the lateral channel reads mu from the model
    excite = "turning on the spot and in tight turns both ways (all four wheels sliding)"

    def regressors(self, sig, const):
        # lateral residual = (mu - mu_model) G, G the sliding axles' friction force per unit mu;
        # the identified column is the change mu - mu_model (model_values adds the model's mu)
        return {"lateral": (sig.friction_lateral[:, None], None)}

    def model_values(self, theta, model):
        return {"mu": float(model.contact.friction) + float(theta[0])}


EFFECT = FrictionChange()
