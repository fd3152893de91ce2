"""The model as URDF, for Pinocchio, RViz and MuJoCo.

Root link ``base`` (the floating base: URDF has no free joint, loaders add it);
one joint per body, named after the body (``wheel_fl`` ... ``arm``); each link
frame is its joint frame, inertial data at the centre of mass.  Every shape of a
body (derive/geometry.py: box base, cylinder wheels, box arm, or a mesh the model
file names) is written twice, as ``<visual>`` and as ``<collision>``, so that
RViz, meshcat (Pinocchio's geometry models) and MuJoCo's URDF importer show it.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import sympy as sp

from . import spatial as sv
from .fixed import rotation_matrix
from .geometry import numeric as numeric_geometry
from .geometry import rpy as _rpy
from .model import Model, build_tree


def link_name(model: Model, i: int) -> str:
    return "base" if i == 0 else f"{model.bodies[i].name}_link"


def _f(x: float) -> str:
    return repr(float(x) + 0.0)      # + 0.0: no "-0.0"


def _shape_xml(shape: dict, mesh_base: Path | None) -> str:
    k, s = shape["kind"], shape["size"]
    if k == "box":
        return f'<box size="{_f(s[0])} {_f(s[1])} {_f(s[2])}"/>'
    if k == "cylinder":
        return f'<cylinder radius="{_f(s[0])}" length="{_f(s[1])}"/>'
    if k == "sphere":
        return f'<sphere radius="{_f(s[0])}"/>'
    path = Path(shape["mesh"])
    name = os.path.relpath(path, mesh_base) if mesh_base is not None else str(path)
    sc = shape["scale"]
    return f'<mesh filename="{name}" scale="{_f(sc[0])} {_f(sc[1])} {_f(sc[2])}"/>'


# drawing colours: tyres dark, the rest in the machine's yellow
MATERIALS = {"tyre": "0.12 0.12 0.12 1.0", "body": "0.93 0.69 0.13 1.0"}


def _material(shape: dict) -> str:
    name = "tyre" if shape["kind"] == "cylinder" else "body"
    return f'<material name="{name}"><color rgba="{MATERIALS[name]}"/></material>'


def _geometry_xml(model: Model, shapes: list, i: int, mesh_base: Path | None) -> list[str]:
    out = []
    for k, shape in enumerate(shapes):
        x, r = shape["xyz"], shape["rpy"]
        origin = (f'<origin xyz="{_f(x[0])} {_f(x[1])} {_f(x[2])}" '
                  f'rpy="{_f(r[0])} {_f(r[1])} {_f(r[2])}"/>')
        geom = _shape_xml(shape, mesh_base)
        name = model.bodies[i].name + (f"_{k}" if len(shapes) > 1 else "")
        out += [f'    <visual name="{name}">', f'      {origin}', f'      <geometry>{geom}</geometry>',
                f'      {_material(shape)}',
                '    </visual>',
                f'    <collision name="{name}">', f'      {origin}', f'      <geometry>{geom}</geometry>',
                '    </collision>']
    return out


def _limit_xml(lim) -> str:
    """The model's limits; where it gives none, wide ones (revolute rather than "continuous",
    so that loaders keep one angle per joint: Pinocchio makes nq = 2 of a continuous one)."""
    lo = -1e6 if lim.lower is None else lim.lower
    hi = 1e6 if lim.upper is None else lim.upper
    eff = 1e6 if lim.effort is None else lim.effort
    vel = 1e3 if lim.velocity is None else lim.velocity
    return f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(eff)}" velocity="{_f(vel)}"/>'


def _frame_numeric(model: Model, f, values: dict | None):
    """(origin, E) of a named frame in its body's frame, as floats."""
    subs = dict(model.parameters)
    for k, v in (values or {}).items():
        subs[model.symbol(k)] = float(v)
    o = np.array([float(sp.sympify(x).xreplace(subs)) for x in f.origin])
    E = np.array([[float(sp.sympify(x).xreplace(subs)) for x in row] for row in rotation_matrix(f.rotation)])
    return o, E


def to_urdf(model: Model, values: dict | None = None, mesh_base: Path | str | None = None) -> str:
    """URDF text; mesh file names are written relative to ``mesh_base`` (the folder of
    the URDF file) when given, else as absolute paths."""
    tree = build_tree(model, values=values)
    shapes = numeric_geometry(model, values)
    mesh_base = Path(mesh_base).resolve() if mesh_base is not None else None
    out = ['<?xml version="1.0"?>', f'<robot name="{model.name}">']
    for i, body in enumerate(model.bodies):
        I = tree.I[i]
        m = I[3, 3]
        c = np.array([I[2, 4], I[0, 5], I[1, 3]]) / m       # from m*skew(c) block
        Ic = I[:3, :3] - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        out += [f'  <link name="{link_name(model, i)}">', '    <inertial>',
                f'      <origin xyz="{_f(c[0])} {_f(c[1])} {_f(c[2])}" rpy="0 0 0"/>',
                f'      <mass value="{_f(m)}"/>',
                f'      <inertia ixx="{_f(Ic[0, 0])}" ixy="{_f(Ic[0, 1])}" ixz="{_f(Ic[0, 2])}" '
                f'iyy="{_f(Ic[1, 1])}" iyz="{_f(Ic[1, 2])}" izz="{_f(Ic[2, 2])}"/>',
                '    </inertial>']
        out += _geometry_xml(model, shapes[i], i, mesh_base)
        out.append('  </link>')
    for i, body in enumerate(model.bodies):
        if i == 0:
            continue
        origin, axes = sv.origin_axes(np.asarray(tree.Xtree[i], dtype=float))
        rpy = _rpy(axes)
        axis = [_f(x) if x not in (0, 1, -1) else str(int(x)) for x in body.joint.direction]
        out += [f'  <joint name="{body.name}" type="{body.joint.kind}">',
                f'    <parent link="{link_name(model, body.parent)}"/>',
                f'    <child link="{link_name(model, i)}"/>',
                f'    <origin xyz="{_f(origin[0])} {_f(origin[1])} {_f(origin[2])}" '
                f'rpy="{_f(rpy[0])} {_f(rpy[1])} {_f(rpy[2])}"/>',
                f'    <axis xyz="{" ".join(axis)}"/>',
                _limit_xml(body.joint.limits),
                '  </joint>']
    links = {link_name(model, i) for i in range(len(model.bodies))}
    for f in model.frames:                  # named frames as massless links on fixed joints
        o, E = _frame_numeric(model, f, values)
        name = f.name
        if name in links:
            if name == link_name(model, f.body) and np.allclose(o, 0) and np.allclose(E, np.eye(3)):
                continue                    # the body's own link frame (an imported URDF's link)
            name = f"{name}_frame"
        rpy = _rpy(E.T)
        out += [f'  <link name="{name}"/>',
                f'  <joint name="{name}_joint" type="fixed">',
                f'    <parent link="{link_name(model, f.body)}"/>',
                f'    <child link="{name}"/>',
                f'    <origin xyz="{_f(o[0])} {_f(o[1])} {_f(o[2])}" rpy="{_f(rpy[0])} {_f(rpy[1])} {_f(rpy[2])}"/>',
                '  </joint>']
    out.append('</robot>')
    return "\n".join(out) + "\n"
