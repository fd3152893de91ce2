"""Visual and collision geometry of the bodies: what URDF loaders, MuJoCo and ``ssmm view`` draw.

Geometry is drawing and collision shape only: it never enters the dynamics (the
inertias are derived in derive/inertia.py from the body's ``inertia`` entry; the
contact points in derive/contact.py from its ``contact`` entry).

A body's shapes come from its ``geometry`` entry in the model file, or, without
one, from the dimensions of its ``inertia`` entry, so that what is drawn is the
solid whose inertia the dynamics uses:

* ``inertia = { box = [sx, sy, sz] }``  -> a box sx × sy × sz centred on the com;
* ``inertia = { cylinder = [r, w] }``   -> a cylinder of radius r and width w about
  the joint axis, centred on the com (the wheels);
* ``inertia = { rod = [eps, l] }``      -> a box l × eps × eps along x, centred on the com (the arm);
* explicit inertia components            -> nothing drawn (give a ``geometry`` entry).

``geometry`` is one shape table or a list of them, each one of::

    { box = [sx, sy, sz] }
    { cylinder = [radius, length] }          # about the body's joint axis, or axis = "x"|"y"|"z"
    { mesh = "parts/arm.stl", scale = 0.001 }  # STL (binary or ASCII), path relative to the model
                                             # file; scale: a number or [sx, sy, sz]
    { sphere = radius }

with optional ``origin = [x, y, z]`` (default: the body's com) in the body frame,
and for box and mesh an optional ``rotation = [[axis, angle], ...]`` (as a body's).
Lengths are numbers or expressions over the parameters.

Shape frames follow URDF: a cylinder's axis is its local z.  ``numeric(model)``
evaluates every shape into a plain dict (kind, size, xyz, rotation matrix, rpy,
mesh path, scale), the one form derive/urdf.py and ssmm/view read.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

from . import spatial as sv

KINDS = ("box", "cylinder", "mesh", "sphere")
SHAPE_KEYS = set(KINDS) | {"origin", "rotation", "axis", "scale"}
MESH_SUFFIXES = (".stl",)
AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Shape:
    kind: str                      # "box", "cylinder", "mesh", "sphere"
    size: tuple                    # box: 3 edges; cylinder: (radius, length); sphere: (radius,); mesh: ()
    origin: tuple                  # shape centre in the body frame (exprs)
    rotation: tuple = ()           # (axis, angle expr) pairs, applied in order
    axis: tuple | None = None      # cylinder: its axis in the body frame (a unit 3-tuple)
    mesh: Path | None = None       # absolute path of the mesh file
    scale: tuple = (1.0, 1.0, 1.0)


def from_inertia(ctx, key: str, spec, com: tuple, joint_axis: tuple | None) -> tuple:
    """Shapes derived from a body's ``inertia`` entry, already validated by derive/model.py
    (see the module docstring)."""
    if not isinstance(spec, dict) or len(spec) != 1:
        return ()
    kind, args = next(iter(spec.items()))
    if kind not in ("box", "rod", "cylinder"):
        return ()
    dims = tuple(ctx.expr(f"{key}.{kind}[{i}]", a) for i, a in enumerate(args))
    if kind == "box":
        return (Shape("box", dims, com),)
    if kind == "rod":
        eps, length = dims
        return (Shape("box", (length, eps, eps), com),)
    if kind == "cylinder":
        r, w = dims
        return (Shape("cylinder", (r, w), com, axis=(0.0, 1.0, 0.0) if joint_axis is None else joint_axis),)
    return ()


def parse(ctx, key: str, spec, com: tuple, joint_axis: tuple | None, rotation_parser) -> tuple:
    """A body's ``geometry`` entry -> shapes; ctx is derive/model.py's parsing context
    (field checks of derive/validate.py raising the one-line ModelError naming the key)."""
    items = spec if isinstance(spec, list) else [spec]
    if not items:
        ctx.fail(key, "expected a shape table or a non-empty list of them")
    out = []
    for k, item in enumerate(items):
        where = f"{key}[{k}]" if isinstance(spec, list) else key
        ctx.table(where, item, SHAPE_KEYS, expected="expected a table such as { box = [sx, sy, sz] }")
        kinds = [n for n in KINDS if n in item]
        if len(kinds) != 1:
            ctx.fail(where, f"expected exactly one of {', '.join(KINDS)}")
        kind = kinds[0]
        origin = ctx.lengths(f"{where}.origin", item["origin"]) if "origin" in item else com
        rotation = rotation_parser(ctx, f"{where}.rotation", item.get("rotation", []))
        if rotation and kind not in ("box", "mesh"):
            ctx.fail(f"{where}.rotation", f"only box and mesh shapes take a rotation (a {kind} has an axis)")
        if "scale" in item and kind != "mesh":
            ctx.fail(f"{where}.scale", "only a mesh has a scale")
        if "axis" in item and kind != "cylinder":
            ctx.fail(f"{where}.axis", "only a cylinder has an axis")
        arg = item[kind]

        def lengths(n):
            if not isinstance(arg, list) or len(arg) != n:
                ctx.fail(f"{where}.{kind}", f"expected a list of {n} lengths")
            return tuple(ctx.limited(f"{where}.{kind}[{i}]", ctx.positive(f"{where}.{kind}[{i}]", a), "length")
                         for i, a in enumerate(arg))
        if kind == "box":
            out.append(Shape("box", lengths(3), origin, rotation))
        elif kind == "cylinder":
            axis = joint_axis if joint_axis is not None else (0.0, 0.0, 1.0)
            if "axis" in item:
                axis = tuple(float(i == AXES[ctx.choice(f"{where}.axis", item["axis"], AXES)]) for i in range(3))
            out.append(Shape("cylinder", lengths(2), origin, axis=axis))
        elif kind == "sphere":
            r = ctx.limited(f"{where}.sphere", ctx.positive(f"{where}.sphere", arg), "length")
            out.append(Shape("sphere", (r,), origin))
        else:
            out.append(Shape("mesh", (), origin, rotation, mesh=_mesh_path(ctx, f"{where}.mesh", arg),
                             scale=_scale(ctx, f"{where}.scale", item.get("scale", 1.0))))
    return tuple(out)


def _mesh_path(ctx, key: str, value) -> Path:
    if not isinstance(value, str) or not value:
        ctx.fail(key, f"expected a file name, got {value!r}")
    if not value.lower().endswith(MESH_SUFFIXES):
        ctx.fail(key, f"{value!r}: only STL meshes are supported ({', '.join(MESH_SUFFIXES)})")
    p = Path(value)
    if not p.is_absolute():
        p = ctx.path.resolve().parent / p
    if not p.is_file():
        ctx.fail(key, f"{value!r}: no such mesh file ({p})")
    return p


def _scale(ctx, key: str, value) -> tuple:
    vals = value if isinstance(value, list) else [value] * 3
    if len(vals) != 3:
        ctx.fail(key, "expected a number or a list of 3 numbers")
    out = []
    for i, v in enumerate(vals):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not v > 0:
            ctx.fail(key, f"expected positive numbers, got {v!r}")
        if v > 1e3:
            ctx.fail(key, f"{v:g} is not a plausible scale (limit 1e3)")
        out.append(float(v))
    return tuple(out)


def _axis_rotation(axis) -> np.ndarray:
    """Rotation taking the shape's local z (URDF's cylinder axis) onto the body direction
    ``axis`` (a unit 3-vector)."""
    a = np.asarray(axis, dtype=float)
    if a[0] == 1.0:
        return np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])     # Ry(+90 deg)
    if a[1] == 1.0:
        return np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])     # Rx(+90 deg)
    if a[2] == 1.0:
        return np.eye(3)
    # any other direction: z onto a by the rotation about z x a (Rodrigues); a cylinder is
    # symmetric about its axis, so which of the rotations that do it does not matter
    z = np.array([0.0, 0.0, 1.0])
    k = np.cross(z, a)
    s, c = np.linalg.norm(k), float(a @ z)
    if s < 1e-12:
        return np.diag([1.0, -1.0, -1.0])                          # a = -z: half a turn about x
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]]) / s
    return np.eye(3) + s * K + (1 - c) * K @ K


def rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Roll-pitch-yaw (URDF: R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(pitch)) < 1e-12:
        return math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def numeric(model, values: dict | None = None) -> list[list[dict]]:
    """Per body, its shapes evaluated: {kind, size, xyz, R (shape -> body), rpy, mesh, scale}."""
    subs = dict(model.parameters)
    for k, v in (values or {}).items():
        subs[model.symbol(k)] = float(v)

    def ev(e):
        return float(sp.sympify(e).xreplace(subs))

    out = []
    for body in model.bodies:
        shapes = []
        for s in body.geometry:
            # a fixed rotation as a body's: each about the current frame's axis; E maps
            # body -> shape coordinates (Featherstone), so the shape's axes are E^T (a
            # cylinder has one only when derive/fixed.py moved it onto a parent body)
            E = np.eye(3)
            for axis, ang in s.rotation:
                E = (sv.rx, sv.ry, sv.rz)[axis](ev(ang)) @ E
            R = np.asarray(E, dtype=float).T
            if s.kind == "cylinder":
                R = R @ _axis_rotation(s.axis)
            shapes.append({"kind": s.kind, "size": [ev(x) for x in s.size], "xyz": [ev(x) for x in s.origin],
                           "R": R, "rpy": rpy(R), "mesh": s.mesh, "scale": list(s.scale)})
        out.append(shapes)
    return out
