"""Per-wheel effective rolling radius (tyre wear, pressure): wheel k rolls on a
circle of radius s_k r instead of r (s_k = 1: the model's tyre).

A parameter change of the model: the rim contact (and the rim points of a polygon
rim) of each wheel is scaled about the wheel's centre; mass and inertia stay.  How a
radius error shows in the residual channels: ssmm/data/effects/wheel_radius.py."""
from __future__ import annotations

import dataclasses
import functools

import sympy as sp

from .base import Effect, Param, wheels


def parameter_name(wheel: str) -> str:
    """s_<wheel>, a leading ``wheel_`` of the wheel's name dropped."""
    return "s_" + (wheel[len("wheel_"):] if wheel.startswith("wheel_") else wheel)


class WheelRadius(Effect):
    id = "wheel_radius"
    title = "effective rolling radius per wheel"
    kind = "parameter"
    params = ()        # one s_<wheel> per declared wheel: ``for_wheels``

    def for_wheels(self, wheels: tuple) -> "WheelRadius":
        return _per_wheel(tuple(wheels))

    def applies(self, model) -> bool:
        """Any machine with declared wheels."""
        return bool(self.for_model(model).params)

    def modify_model(self, p, model):
        bodies = list(model.bodies)
        for i, _ in wheels(model):
            s = sp.Float(p[parameter_name(bodies[i].name)])
            b = bodies[i]
            pts = tuple(tuple(s * c for c in pt) for pt in b.contact_points)   # about the wheel centre
            bodies[i] = dataclasses.replace(b, rim_radius=s * b.rim_radius, contact_points=pts)
        return dataclasses.replace(model, bodies=tuple(bodies))


@functools.lru_cache(maxsize=32)
def _per_wheel(wheels: tuple) -> WheelRadius:
    e = WheelRadius()
    e.params = tuple(Param(parameter_name(w), "-", 0.8, 1.2, f"effective rolling radius of {w} over the model's", 1.0)
                     for w in wheels)
    return e


EFFECT = WheelRadius()
