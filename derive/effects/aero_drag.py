"""Aerodynamic drag on the base: f = -1/2 rho CdA |v| v at the F1 origin (F1 coordinates)."""
from __future__ import annotations

import numpy as np

from .. import scalar as sc
from .base import Effect, Param, zeros


class AeroDrag(Effect):
    id = "aero_drag"
    title = "aerodynamic drag on the base"
    kind = "generalized_force"
    params = (Param("CdA", "m^2", 0.0, 60.0, "drag coefficient times frontal area"),)
    constants = (Param("rho", "kg/m^3", 0.5, 1.5, "air density", 1.225),)
    channels = ("traction", "lateral")
    in_inverse_dynamics = True
    excite = "driving at several different constant speeds, forward and reverse (the force grows with v²)"

    def body_force(self, p, model, q, v, fn_body, let):
        vx, vy, vz = v[3], v[4], v[5]
        speed = sc.sqrt(vx * vx + vy * vy + vz * vz + 1e-12)
        k = -0.5 * p["rho"] * p["CdA"] * speed
        f = zeros(6 * len(model.bodies))
        f[3], f[4], f[5] = k * vx, k * vy, k * vz
        return f

    def regressors(self, sig, const):
        v = sig.v_lin
        speed = np.linalg.norm(v, axis=1)
        # the base rows read contact + drag force as the contact force: traction residual =
        # -(drag along x1) = +1/2 rho CdA |v| v_x; lateral: measured minus true = the drag
        k = 0.5 * const["rho"] * speed
        fx_, fy_ = sig.smooth(k * v[:, 0]), sig.smooth(k * v[:, 1])     # smoothed like the channels
        dW = np.zeros((len(v), 6))
        dW[:, 3], dW[:, 4] = -fx_, -fy_                          # measured minus true: the drag
        lat = sig.lateral(0.0, -fy_, 0.0) - sig.mu * sig.friction_lateral_of(sig.loads_of(dW))
        return {"traction": (fx_[:, None], None), "lateral": (lat[:, None], None)}


EFFECT = AeroDrag()
