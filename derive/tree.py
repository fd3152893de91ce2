"""The body tree of a model (Featherstone's model arrays: parent, joint, Xtree, I), its
constants evaluated to floats or kept symbolic: what every algorithm of derive/dynamics.py
walks; and the force elements of the model's active effects (derive/forces.py), attached
here, through which derive/forces.py's algorithms add them."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from . import effects as fx
from . import spatial as sv

if TYPE_CHECKING:
    from .machine import Model


@dataclass(frozen=True)
class Tree:
    """The body tree with every constant evaluated (floats) or kept symbolic."""
    names: tuple
    parent: tuple
    joints: tuple
    Xtree: tuple          # 6x6 parent -> joint frame (before the joint's own motion)
    I: tuple              # 6x6 spatial inertias in body frames
    contact_points: tuple  # per body: tuple of 3-vectors (empty for a continuous rim)
    gravity: np.ndarray
    rims: tuple = ()       # per body: rim radius for a continuous rim contact, else None
    elements: tuple = ()   # the active effects' force elements (derive/forces.py ForceElement)

    @property
    def nb(self) -> int:
        return len(self.names)


def runtime_symbols(model: Model) -> dict:
    """Run-time parameter name -> the symbol of its entry in the ``params`` input."""
    return {n: sp.Symbol(f"params_{i}", real=True) for i, n in enumerate(model.runtime)}


def _rot_matrix(axis: int, angle):
    return (sv.rx, sv.ry, sv.rz)[axis](angle)


def build_tree(model: Model, symbolic: bool = False, values: dict | None = None,
               runtime: dict | None = None) -> Tree:
    """Evaluate the model into a Tree.  With ``symbolic=True`` the parameters stay
    SymPy symbols; otherwise they take the model's values (overridden by
    ``values``, a dict name -> float), except those in ``runtime`` (name -> symbol,
    the run-time parameters: ``runtime_symbols``), which become that symbol.  The model's
    active effects with a force or a state are attached as its force elements."""
    subs = dict(model.parameters)
    if values:
        for k, v in values.items():
            subs[model.symbol(k)] = float(v)
    for k, s in (runtime or {}).items():
        if k in model.values():
            subs[model.symbol(k)] = s

    def ev(e):
        e = sp.sympify(e)
        if symbolic:
            return e
        e = sp.sympify(e.xreplace(subs))
        return e if e.free_symbols else float(e)

    Xtree, I, pts, rims = [], [], [], []
    for b in model.bodies:
        E = np.eye(3)
        for axis, ang in b.rotation:
            E = _rot_matrix(axis, ev(ang)) @ E
        X = sv.plux(E, [ev(x) for x in b.origin])
        Xtree.append(X)
        Ic = sv.array([ev(x) for x in b.inertia]).reshape(3, 3)
        Ib = sv.mcI(ev(b.mass), [ev(x) for x in b.com], Ic)
        if model.payload is not None and model.payload[0] == len(I):
            Ib = Ib + sv.mcI(ev(model.payload[1]), [ev(x) for x in model.payload[2]], np.zeros((3, 3)))
        I.append(Ib)
        continuous = b.contact_kind == "rim" and model.contact.wheel_contact == "rim"
        rims.append(ev(b.rim_radius) if continuous else None)
        pts.append(() if continuous else tuple(sv.array([ev(x) for x in p]) for p in b.contact_points))
    return Tree(names=tuple(b.name for b in model.bodies),
                parent=tuple(b.parent for b in model.bodies),
                joints=tuple(b.joint for b in model.bodies),
                Xtree=tuple(Xtree), I=tuple(I), contact_points=tuple(pts),
                gravity=np.array(model.gravity, dtype=float), rims=tuple(rims),
                elements=fx.elements(model))
