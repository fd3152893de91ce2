"""Fixed joints and named frames: a body on a ``fixed`` joint is merged into the moving
body it hangs from (its mass, centre of mass and inertia by the parallel-axis theorem,
its contact points and shapes moved into that body's frame), and its frame is kept by
name, as Pinocchio keeps a URDF's fixed joints as frames.  A moving body below a fixed
one is re-attached to the fixed one's moving ancestor with the composed transform.

Frames are also declared directly (``[[frame]]`` in a model file: the end effector,
the tool, an IMU mount).  A frame is ``(name, body index, origin, rotation)`` with the
rotation as the model file's (axis, angle) pairs: E = r_n ... r_1 maps the body's
coordinates into the frame's (Featherstone's coordinate rotations).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import sympy as sp

from . import spatial as sv


@dataclass(frozen=True)
class Frame:
    name: str
    body: int                 # index of the moving body it is fixed to
    origin: tuple             # its origin in that body's frame (exprs)
    rotation: tuple = ()      # (axis, angle) pairs: body coordinates -> frame coordinates


def rotation_matrix(pairs) -> np.ndarray:
    """E of a list of (axis, angle) pairs, applied in order (derive/model.py's ``rotation``)."""
    E = np.eye(3, dtype=object)
    for axis, ang in pairs:
        E = (sv.rx, sv.ry, sv.rz)[axis](ang) @ E
    return E


def compose(origin, rotation, child_origin, child_rotation) -> tuple[tuple, tuple]:
    """A frame given in a frame (origin, rotation) of a body, expressed in that body."""
    Et = rotation_matrix(rotation).T
    o = [sp.sympify(origin[i]) + sum(Et[i, j] * sp.sympify(child_origin[j]) for j in range(3))
         for i in range(3)]
    return tuple(_tidy(x) for x in o), tuple(rotation) + tuple(child_rotation)


def _tidy(x):
    x = sp.sympify(x)
    return x if x.free_symbols else sp.Float(float(x)) if not x.is_Integer else x


def _merge_inertia(body, origin, rotation, mass, com, inertia):
    """(mass, com, inertia about the com) of ``body`` with a rigid part added, the part's
    quantities given in its own frame at (origin, rotation) of the body's frame."""
    m0, m1 = sp.sympify(body.mass), sp.sympify(mass)
    Et = sp.Matrix(rotation_matrix(rotation).T.tolist())
    c0 = sp.Matrix([sp.sympify(x) for x in body.com])
    c1 = sp.Matrix([sp.sympify(x) for x in origin]) + Et * sp.Matrix([sp.sympify(x) for x in com])
    m = m0 + m1
    c = (m0 * c0 + m1 * c1) / m
    I0 = sp.Matrix(3, 3, [sp.sympify(x) for x in body.inertia])
    I1 = Et * sp.Matrix(3, 3, [sp.sympify(x) for x in inertia]) * Et.T
    total = sp.zeros(3, 3)
    for mi, ci, Ii in ((m0, c0, I0), (m1, c1, I1)):
        d = ci - c
        total += Ii + mi * ((d.T * d)[0, 0] * sp.eye(3) - d * d.T)       # parallel axes
    return _tidy(m), tuple(_tidy(x) for x in c), tuple(_tidy(x) for x in total)


def merge(bodies: list, fixed: dict) -> tuple[list, list]:
    """bodies: every body in model order (fixed ones included), each with its parent as an
    index into this list; fixed: index -> True for the bodies on a fixed joint.
    Returns (the moving bodies, parents renumbered; the fixed bodies' frames)."""
    place = {}            # index -> (moving body's new index, origin, rotation) of its frame
    out, frames = [], []
    for i, b in enumerate(bodies):
        if not fixed.get(i):
            if b.parent >= 0 and fixed.get(b.parent):
                t, o, rot = place[b.parent]
                origin, rotation = compose(o, rot, b.origin, b.rotation)
                b = replace(b, parent=t, origin=origin, rotation=rotation)
            elif b.parent >= 0:
                b = replace(b, parent=place[b.parent][0])
            place[i] = (len(out), (0, 0, 0), ())
            out.append(b)
            continue
        t, o, rot = place[b.parent]
        origin, rotation = compose(o, rot, b.origin, b.rotation)
        place[i] = (t, origin, rotation)
        frames.append(Frame(b.name, t, origin, rotation))
        target = out[t]
        if sp.sympify(b.mass) != 0:
            m, c, I = _merge_inertia(target, origin, rotation, b.mass, b.com, b.inertia)
            target = replace(target, mass=m, com=c, inertia=I)
        if b.contact_points:
            pts = tuple(compose(origin, rotation, p, ())[0] for p in b.contact_points)
            kind = "points" if target.contact_kind == "none" else target.contact_kind
            target = replace(target, contact_points=target.contact_points + pts, contact_kind=kind)
        if b.geometry:
            shapes = tuple(replace(s, origin=compose(origin, rotation, s.origin, ())[0],
                                   rotation=tuple(rotation) + tuple(s.rotation)) for s in b.geometry)
            target = replace(target, geometry=target.geometry + shapes)
        out[t] = target
    return out, frames
