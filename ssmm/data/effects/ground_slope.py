"""Identification of a tilted (and offset) ground (derive/effects/ground_slope.py)."""
from __future__ import annotations

import numpy as np

from derive.effects import EFFECTS

from .base import Identified


class GroundSlope(Identified):
    term = EFFECTS["ground_slope"]
    channels = ("contact_height",)
    reads = ("centroid_world",)
    in_inverse_dynamics = True          # the height channel reads the model's ground
    excite = "driving over the site in different directions (x and y)"

    def regressors(self, sig, const):
        c = sig.centroid_world
        return {"contact_height": (np.column_stack([c[:, 0], c[:, 1], np.ones(len(c))]), None)}


EFFECT = GroundSlope()
