"""An undeclared payload: a point mass at the payload position (the bucket tip)."""
from __future__ import annotations

import dataclasses

import numpy as np
import sympy as sp

from .base import Effect, Param


class Payload(Effect):
    id = "payload"
    title = "payload in the bucket"
    kind = "parameter"
    params = (Param("mass", "kg", 0.0, 3000.0, "point mass carried at the bucket tip"),)
    channels = ("arm", "traction", "lateral")
    in_inverse_dynamics = True
    excite = "raising and lowering the arm slowly and holding it at several angles (gravity torque ∝ mass)"

    def modify_model(self, p, model):
        m = sp.Float(p["mass"])
        if model.payload is not None:
            body, mass, pos = model.payload
            return dataclasses.replace(model, payload=(body, mass + m, pos))
        body, pos = tip(model)
        return dataclasses.replace(model, payload=(body, m, pos))

    def regressors(self, sig, const):
        f = sig.tip_load                        # a_tip - g in F1, per unit mass
        lever = sig.tip_F1 - sig.arm_pivot
        arm = np.cross(lever, f) @ sig.arm_axis
        # the base rows miss the payload's wrench W = [tip × f; f]: measured minus true = -W;
        # the wheel loads estimated from them miss its share dN, and so does mu N
        W = np.hstack([np.cross(sig.tip_F1, f), f])
        lat = sig.lateral(-W[:, 2], -W[:, 4], 0.0) + sig.mu * sig.friction_lateral_of(sig.loads_of(W))
        return {"arm": (arm[:, None], None), "traction": (f[:, 0:1], None), "lateral": (lat[:, None], None)}


def tip(model):
    """(body index, position exprs) of the payload point: the model's [payload]
    position, else the first contact point of the last body named 'arm'."""
    if model.payload is not None:
        return model.payload[0], model.payload[2]
    for i, b in enumerate(model.bodies):
        if b.name == "arm" and b.contact_points:
            return i, b.contact_points[0]
    raise KeyError("no arm tip")


EFFECT = Payload()
