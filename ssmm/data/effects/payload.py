"""Identification of an undeclared payload (derive/effects/payload.py: a point mass at the
manipulator's tip)."""
from __future__ import annotations

import numpy as np

from derive.effects import EFFECTS

from .base import JOINTS, Identified


class Payload(Identified):
    term = EFFECTS["payload"]
    channels = (JOINTS, "traction", "lateral")
    reads = ("tip_F1", "tip_load", "joint_axis", "joint_origin", "yaw_coefficients", "slip", "lateral_weight")
    in_inverse_dynamics = True
    local = True
    excite = "raising and lowering the arm slowly and holding it at several angles (gravity torque ∝ mass)"

    def regressors(self, sig, const):
        f = sig.tip_load                        # a_tip - g in F1, per unit mass
        # each manipulator joint carries J_jᵀ f per kg: (a_j × (tip - o_j)) · f about a revolute
        # axis a_j through o_j, a_j · f along a prismatic one; nothing off the tip's chain
        g = sig.geom
        out = {}
        for k, j in enumerate(g.joints):
            a = sig.joint_axis[:, k]
            if not g.tip_chain[k]:
                x = np.zeros(len(f))
            elif g.prismatic[k]:
                x = np.einsum("ni,ni->n", a, f)
            else:
                x = np.einsum("ni,ni->n", np.cross(sig.tip_F1 - sig.joint_origin[:, k], f), a)
            out[j] = (x[:, None], None)
        # the base rows miss the payload's wrench W = [tip × f; f]: measured minus true = -W;
        # the wheel loads estimated from them miss its share dN, and so does mu N
        W = np.hstack([np.cross(sig.tip_F1, f), f])
        lat = sig.lateral(-W[:, 2], -W[:, 4], 0.0) + sig.mu * sig.friction_lateral_of(sig.loads_of(W))
        return {**out, "traction": (f[:, 0:1], None), "lateral": (lat[:, None], None)}


EFFECT = Payload()
