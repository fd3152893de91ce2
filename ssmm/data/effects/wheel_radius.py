"""Identification of the per-wheel effective rolling radius (derive/effects/wheel_radius.py).

In the residual channels a radius error shows three ways (residual = measured minus true,
to first order in δ_k = s_k - 1):

* traction: the channel divides each wheel's row (τ_k - ID_k) by r, the true
  longitudinal force is (τ_k - ID_k)/(s_k r): residual (τ_k - ID_k)/r · δ_k;
* lateral: the same longitudinal forces enter the yaw balance, and the slip
  velocity of a sliding wheel changes by -r θ̇_k δ_k along x1, which turns its
  friction force: the predicted μ N ŝ_y changes by μ N ∂ŝ_y/∂s_x (-r θ̇_k) δ_k;
* rolling: a gripping wheel's contact does not slip, v_x = θ̇ s_k r; the channel
  computes v_x − θ̇ r = θ̇ r δ_k (the clearest sign: a smaller tyre at the same rate
  covers less ground);
* contact_height: the wheel's lowest point is r δ_k above where the model puts it
  (a 1/W share of it in the mean over W wheels)."""
from __future__ import annotations

import numpy as np

from derive.effects import EFFECTS

from .base import Identified


class WheelRadius(Identified):
    term = EFFECTS["wheel_radius"]          # its parameters: one s_<wheel> per wheel (for_wheels)
    channels = ("traction", "lateral", "rolling", "contact_height")
    reads = ("N_hat", "gripping", "wheel_force", "yaw_coefficients", "slip", "lateral_weight")
    # the lateral regressor linearises the sliding direction ŝ_y in δ_k; where a wheel slides
    # slowly that first-order term is biased and it alone splits front from rear wrongly: the
    # lateral channel is predicted with the radii the other channels fix
    fit_channels = ("traction", "rolling", "contact_height")
    in_inverse_dynamics = True        # the channels read the model's (scaled) radii
    excite = "driving straight and turning both ways at constant speeds (a smaller tyre slips against its axle)"

    def unit_of(self, name: str) -> str:
        return "-" if name.startswith("s_") else ""

    def model_values(self, theta, model):
        # the identified columns are δ_k = s_k - 1 (the effect is never active in the model it
        # is identified against)
        return {p.name: 1.0 + float(x) for p, x in zip(self.params, theta)}

    def regressors(self, sig, const):
        r = sig.wheel_radius
        per = sig.wheel_force                                     # longitudinal force per wheel
        s = sig.slip
        sx, sy = s[..., 0], s[..., 1]
        speed = np.maximum(np.hypot(sx, sy), 1e-9)
        dsy = r * sig.wheel_rate * sx * sy / speed ** 3             # ∂ŝ_y/∂δ_k = ∂ŝ_y/∂s_x · (-r θ̇_k)
        dfric = -sig.N_hat * dsy * sig.lateral_weight     # change of the predicted -N ŝ_y per δ_k, as weighed
        n, nw = len(sig.t), len(r)
        height = r / nw * np.ones((n, nw))                   # the wheels' mean height
        X_trac, X_lat = np.zeros((n, nw)), np.zeros((n, nw))
        for k in range(nw):
            e = np.zeros((n, nw))
            e[:, k] = per[:, k]
            X_trac[:, k] = per[:, k]
            X_lat[:, k] = sig.lateral(0.0, 0.0, e) + sig.mu * dfric[:, k]
        X_roll = r * sig.wheel_rate * sig.gripping
        return {"traction": (X_trac, None), "lateral": (X_lat, None), "rolling": (X_roll, None),
                "contact_height": (height, None)}


EFFECT = WheelRadius()
