"""An undeclared payload: a point mass at the payload position (the bucket tip; on any
machine the tip of its manipulator, ``tip``)."""
from __future__ import annotations

import dataclasses

import sympy as sp

from .base import Effect, Param


class Payload(Effect):
    id = "payload"
    title = "payload in the bucket"
    kind = "parameter"
    params = (Param("mass", "kg", 0.0, 3000.0, "point mass carried at the bucket tip"),)

    def modify_model(self, p, model):
        m = sp.Float(p["mass"])
        if model.payload is not None:
            body, mass, pos = model.payload
            return dataclasses.replace(model, payload=(body, mass + m, pos))
        body, pos = tip(model)
        return dataclasses.replace(model, payload=(body, m, pos))


def tip(model):
    """(body index, position exprs) of the payload point (the manipulator's tip): the model's
    [payload] position; else, on the last manipulator body (model.drive.manipulator; the CAT's
    arm), its named frame ([[frame]], a merged fixed body: derive/fixed.py) farthest from the
    body's origin (the first of equals), else its first contact point."""
    if model.payload is not None:
        return model.payload[0], model.payload[2]
    names = [b.name for b in model.bodies]
    manip = tuple(model.drive.manipulator)
    if not manip:
        raise KeyError(f"{model.path}: no manipulator joint (drive.manipulator) to carry a payload")
    i = names.index(manip[-1])
    frames = [fr for fr in getattr(model, "frames", ()) if fr.body == i]
    if frames:                          # the one farthest from the body's origin (the distal end)
        far = max(frames, key=lambda fr: sum(float(sp.sympify(x).xreplace(model.parameters)) ** 2 for x in fr.origin))
        return i, far.origin
    if model.bodies[i].contact_points:
        return i, model.bodies[i].contact_points[0]
    raise KeyError(f"{model.path}: body {manip[-1]!r}: no frame or contact point for the manipulator's tip "
                   "(declare [payload] or a [[frame]] on it)")


EFFECT = Payload()
