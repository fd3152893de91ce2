"""Aerodynamic drag on the base: f = -1/2 rho CdA |v| v at the F1 origin (F1 coordinates)."""
from __future__ import annotations

from .. import scalar as sc
from .base import Effect, Param, zeros


class AeroDrag(Effect):
    id = "aero_drag"
    title = "aerodynamic drag on the base"
    kind = "generalized_force"
    params = (Param("CdA", "m^2", 0.0, 60.0, "drag coefficient times frontal area"),)
    constants = (Param("rho", "kg/m^3", 0.5, 1.5, "air density", 1.225),)

    def body_force(self, p, model, q, v, fn_body, let):
        vx, vy, vz = v[3], v[4], v[5]
        speed = sc.sqrt(vx * vx + vy * vy + vz * vz + 1e-12)
        k = -0.5 * p["rho"] * p["CdA"] * speed
        f = zeros(6 * len(model.bodies))
        f[3], f[4], f[5] = k * vx, k * vy, k * vz
        return f


EFFECT = AeroDrag()
