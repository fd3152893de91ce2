"""A different ground friction coefficient mu (parameter change of the contact law)."""
from __future__ import annotations

import dataclasses

from .base import Effect, Param


class FrictionChange(Effect):
    id = "friction_change"
    title = "changed ground friction"
    kind = "parameter"
    params = (Param("mu", "-", 0.05, 2.0, "friction coefficient of the wheel-ground contact"),)

    def modify_model(self, p, model):
        return dataclasses.replace(model, contact=dataclasses.replace(model.contact, friction=float(p["mu"])))


EFFECT = FrictionChange()
