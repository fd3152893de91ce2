"""The model as MJCF, for MuJoCo (the independent engine of ssmm/sim/mujoco_engine.py).

Everything comes from the loaded model (derive/model.py's body tree): body frames,
masses, centres of mass and inertias (explicit ``<inertial>``, the payload merged
into its body as the simulator does), joint axes, gravity, friction and the contact
constants.  The structure follows derive/urdf.py: one body per model body, the
body frame is the joint frame, joints named after the bodies (``wheel_fl`` ...
``arm``, ``bucket`` when enabled), the base on a free joint named ``base``; one
``motor`` actuator per revolute joint (named like the joint, gear 1: ctrl is the
joint torque in N m), an accelerometer ``imu`` at the F1 origin, and a ground
plane ``ground`` at z = 0 (the engine tilts and shifts it for a scenario's ground).

Geometry, contact where the model has contact and nowhere else:

* ``box_corners`` (the base): a box geom of those edges (a box on a plane touches
  with its corners, the model's 8 contact points);
* ``rim`` with ``wheel_contact = "rim"``: a cylinder geom of the rim radius about
  the joint axis (a round wheel, the continuous-rim contact); its width is that of
  the uniform cylinder with the body's inertia (the model keeps no width);
* ``rim`` with ``wheel_contact = "points"``: the paper's polygon, one sphere of
  radius 1 mm per rim point, inside the rim so that its surface passes through
  the point; the cylinder is drawn but does not collide;
* ``points`` (the bucket tip): a 1 mm sphere centred on each point;
* every body also gets a drawing-only geom (the box or cylinder with its inertia).
Robot geoms collide with the ground only (contype 1, conaffinity 0; ground 0/1).

Contact law.  The model's contact is Hunt–Crossley, f_n = √δ (K δ + D δ̇).  Linearised
at the static sink δ₀ of a wheel carrying an even share of the weight,
W_w = m g / n_wheels = K δ₀^1.5:

    k = d f_n/dδ = 1.5 K √δ₀   [N/m],      b = d f_n/dδ̇ = D √δ₀   [N s/m].

MuJoCo's contact is a soft constraint whose reference acceleration is
a_ref = −b' v − k' r (``solref`` in its negative form: solref = (−k', −b'),
accelerations per unit penetration and per unit velocity).  With the impedance d
at its maximum (``solimp`` = 0.99 0.99, so that d = dmax everywhere) the contact
behaves as a1 + k' r + b' v = (1 − d) a0: a spring–damper per unit of the mass the
contact sees.  The mapping divides by the mass a wheel carries, m_w = m / n_wheels:

    solref = (−k / m_w, −b / m_w)

so the machine bouncing on one wheel's contact has the linearised model's natural
frequency ω = √(k / m_w) and damping ratio ζ = b / (2 √(k m_w)).  Not reproduced:
the Hertz law's hardening with depth and the static sink (MuJoCo's is
(1 − d) g / k' ≈ 1e-6 m against δ₀ ≈ 0.1 mm).  Friction: the model's μ, Coulomb
(condim 3, elliptic cones); MuJoCo has no tangential deformation state (the
model's sticking spring), its friction is the same soft constraint.

What MJCF cannot express is a ``ModelError`` naming it: an active effect that adds
generalized or contact forces or states (derive/effects: rolling resistance,
drive lag, arm friction, drag; parameter changes such as a payload or μ are
applied), and an inertia MuJoCo refuses (not positive definite).
"""
from __future__ import annotations

import math

import numpy as np

from . import spatial as sv
from .contact import static_sink
from .effects import EFFECTS
from .model import Model, ModelError, build_tree

SPHERE_RADIUS = 1e-3          # m: radius of the sphere of a point contact
SOLIMP = (0.99, 0.99, 0.001, 0.5, 2.0)
TIMESTEP = 2e-3               # s: the file's default step (the engine sets its own, see mujoco_engine)
INTEGRATOR = "implicitfast"
EXPRESSIBLE_EFFECT_KINDS = {"parameter", "ground"}   # applied to the model / the engine's ground


def _f(x: float) -> str:
    return repr(float(x))


def _v(xs) -> str:
    return " ".join(_f(x) for x in xs)


def _frame(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(origin of the child frame in the parent, child axes as columns in the parent)."""
    return sv.origin_axes(X)


def _mass_com_inertia(I: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    m = float(I[3, 3])
    c = np.array([I[2, 4], I[0, 5], I[1, 3]]) / m         # from the m*skew(c) block
    Ic = I[:3, :3] - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
    return m, c, Ic


def total_mass(model: Model, values: dict | None = None) -> float:
    return float(sum(I[3, 3] for I in build_tree(model, values=values).I))


def wheel_share(model: Model, values: dict | None = None) -> tuple[float, int]:
    """(mass per wheel m_w, number of wheels): the even share of the weight the
    contact mapping linearises at (ssmm's initial_state uses the same share)."""
    n = max(sum(1 for b in model.bodies if b.contact_kind == "rim"), 1)
    return total_mass(model, values) / n, n


def contact_solref(model: Model, values: dict | None = None) -> dict:
    """The mapping of the module docstring: {'sink', 'k', 'b', 'solref', 'omega', 'zeta'}."""
    c = model.contact
    m_w, _ = wheel_share(model, values)
    g = float(np.linalg.norm(model.gravity)) or 9.81
    sink = static_sink(m_w * g, c.stiffness)
    k = 1.5 * c.stiffness * math.sqrt(sink)
    b = c.damping * math.sqrt(sink)
    return {"sink": sink, "k": k, "b": b, "solref": (-k / m_w, -b / m_w),
            "omega": math.sqrt(k / m_w), "zeta": b / (2 * math.sqrt(k * m_w)), "mass_per_wheel": m_w}


def body_frames(model: Model, tree) -> list[tuple[np.ndarray, np.ndarray]]:
    """(origin, rotation body -> base) of every body at zero joint angles, in F1."""
    frames = []
    for i, b in enumerate(model.bodies):
        if b.parent < 0:
            frames.append((np.zeros(3), np.eye(3)))
            continue
        o, R = _frame(np.asarray(tree.Xtree[i], dtype=float))
        po, pR = frames[b.parent]
        frames.append((po + pR @ o, pR @ R))
    return frames


def standing_height(model: Model, tree) -> float:
    """Height of F1 above a flat ground at z = 0 with the lowest contact touching
    (level base, zero joint angles)."""
    low = 0.0
    for i, (o, R) in enumerate(body_frames(model, tree)):
        for p in tree.contact_points[i]:
            low = min(low, float((o + R @ np.asarray(p, dtype=float))[2]))
        if tree.rims[i] is not None:
            a = R @ np.asarray(model.bodies[i].joint.direction, dtype=float)
            d = np.array([0.0, 0.0, 1.0]) - a[2] * a
            n = np.linalg.norm(d)
            low = min(low, float(o[2] - (tree.rims[i] * n if n > 0 else 0.0)))
    return -low


def _box_of_inertia(m: float, Ic: np.ndarray):
    """(half sizes, axes) of the uniform box with this inertia, or None."""
    p, R = np.linalg.eigh(Ic)
    s2 = [6 * (p[1] + p[2] - p[0]) / m, 6 * (p[0] + p[2] - p[1]) / m, 6 * (p[0] + p[1] - p[2]) / m]
    half = [math.sqrt(x) / 2 if x > 0 else 0.005 for x in s2]
    return half, R


def check_expressible(model: Model) -> None:
    """Raise ModelError naming what MJCF cannot express."""
    for eid in model.effects:
        kind = EFFECTS[eid].kind
        if kind not in EXPRESSIBLE_EFFECT_KINDS:
            raise ModelError(f"{model.path}: effects.{eid}: MJCF cannot express this effect "
                             f"(a {kind.replace('_', ' ')} term of derive/effects/{eid}.py)")
    tree = build_tree(model)
    for i, b in enumerate(model.bodies):
        if b.joint.kind not in ("free", "revolute", "prismatic"):   # pragma: no cover - fixed ones are merged
            raise ModelError(f"{model.path}: body {b.name}: joint = {b.joint.kind!r}: MJCF export knows "
                             "free, revolute and prismatic joints only")
        _, _, Ic = _mass_com_inertia(np.asarray(tree.I[i], dtype=float))
        p = np.linalg.eigvalsh(Ic)
        if p.min() <= 1e-12 * max(1.0, p.max()):
            raise ModelError(f"{model.path}: body {b.name}: inertia: MJCF (MuJoCo) needs positive principal "
                             f"moments, got {', '.join(f'{x:.6g}' for x in p)}")


def ground_plane(ground=None) -> tuple[np.ndarray, np.ndarray]:
    """(point, unit normal) of the plane z = z0 + slope_x x + slope_y y (derive/ground.py's
    parameters; a bump is not a plane: the caller refuses it)."""
    z0, sx, sy = (ground[:3] if ground is not None else (0.0, 0.0, 0.0))
    n = np.array([-sx, -sy, 1.0], dtype=float)
    return np.array([0.0, 0.0, float(z0)]), n / np.linalg.norm(n)


def to_mjcf(model: Model, values: dict | None = None, timestep: float = TIMESTEP, ground=None) -> str:
    """The model (parameters overridden by ``values``, name -> float) as an MJCF document;
    ``ground``: derive/ground.py's parameters of the plane (default flat at z = 0)."""
    check_expressible(model)
    tree = build_tree(model, values=values)
    con = model.contact
    mapping = contact_solref(model, values)
    solref = mapping["solref"]
    children: dict[int, list[int]] = {}
    for i, b in enumerate(model.bodies):
        children.setdefault(b.parent, []).append(i)
    vals = dict(model.values(), **(values or {}))

    p0, normal = ground_plane(ground)
    out = ['<?xml version="1.0"?>',
           f'<!-- {model.name}: exported by ssmm (derive/mjcf.py) from {model.path.name}; '
           f'contact K = {con.stiffness:g}, D = {con.damping:g} linearised at the static sink '
           f'{mapping["sink"]:.4g} m: k = {mapping["k"]:.4g} N/m, b = {mapping["b"]:.4g} N s/m, '
           f'per {mapping["mass_per_wheel"]:.6g} kg -> solref (negative form); '
           f'omega = {mapping["omega"]:.4g} rad/s, zeta = {mapping["zeta"]:.3g} -->',
           f'<mujoco model="{model.name}">',
           '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
           f'  <option timestep="{_f(timestep)}" gravity="{_v(model.gravity)}" integrator="{INTEGRATOR}" '
           'cone="elliptic"/>',
           '  <default>',
           f'    <geom contype="1" conaffinity="0" condim="3" friction="{_f(con.friction)} 0 0" '
           f'solref="{_v(solref)}" solimp="{_v(SOLIMP)}" rgba="0.9 0.7 0.1 1"/>',
           '    <default class="visual">',
           '      <geom contype="0" conaffinity="0" group="1" rgba="0.5 0.5 0.5 0.4"/>',
           '    </default>',
           '  </default>',
           '  <worldbody>',
           '    <light name="sun" pos="0 0 20" dir="0 0 -1" directional="true"/>',
           f'    <geom name="ground" type="plane" size="0 0 1" pos="{_v(p0)}" zaxis="{_v(normal)}" '
           'contype="0" conaffinity="1" rgba="0.4 0.5 0.4 1"/>']

    def body(i: int, indent: str):
        b = model.bodies[i]
        m, c, Ic = _mass_com_inertia(np.asarray(tree.I[i], dtype=float))
        origin, axes = _frame(np.asarray(tree.Xtree[i], dtype=float))
        if b.parent < 0:
            out.append(f'{indent}<body name="{b.name}" pos="0 0 {_f(standing_height(model, tree))}">')
            out.append(f'{indent}  <freejoint name="{b.name}"/>')
        else:
            out.append(f'{indent}<body name="{b.name}" pos="{_v(origin)}" '
                       f'xyaxes="{_v(axes[:, 0])} {_v(axes[:, 1])}">')
            kind = "hinge" if b.joint.kind == "revolute" else "slide"
            lim = b.joint.limits
            rng = (f' limited="true" range="{_f(lim.lower)} {_f(lim.upper)}"'
                   if lim.lower is not None and lim.upper is not None else "")
            out.append(f'{indent}  <joint name="{b.name}" type="{kind}" axis="{_v(b.joint.direction)}"{rng}/>')
        out.append(f'{indent}  <inertial pos="{_v(c)}" mass="{_f(m)}" fullinertia="'
                   f'{_v([Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]])}"/>')
        out.extend(indent + "  " + g for g in _geoms(model, tree, i, m, c, Ic, vals))
        if b.parent < 0:
            out.append(f'{indent}  <site name="imu" pos="0 0 0"/>')
        for k in children.get(i, []):
            body(k, indent + "  ")
        out.append(f'{indent}</body>')

    for root in children.get(-1, []):
        body(root, "    ")
    out.append('  </worldbody>')
    out.append('  <actuator>')
    for b in model.joints:
        e = b.joint.limits.effort
        limit = f' ctrllimited="true" ctrlrange="{_f(-e)} {_f(e)}"' if e is not None else ""
        out.append(f'    <motor name="{b.name}" joint="{b.name}" gear="1"{limit}/>')
    out.append('  </actuator>')
    out.append('  <sensor>')
    out.append('    <accelerometer name="imu" site="imu"/>')
    out.append('  </sensor>')
    out.append('</mujoco>')
    return "\n".join(out) + "\n"


def _geoms(model: Model, tree, i: int, m: float, c: np.ndarray, Ic: np.ndarray, vals: dict) -> list[str]:
    b = model.bodies[i]
    pts = [np.array([float(np.asarray(x, dtype=float)) for x in p]) for p in tree.contact_points[i]]
    out = []
    if b.contact_kind == "box_corners":
        half = np.max(np.abs(np.array(pts)), axis=0)
        out.append(f'<geom name="{b.name}" type="box" size="{_v(half)}"/>')
        return out
    if b.contact_kind == "rim":
        r = float(tree.rims[i]) if tree.rims[i] is not None else float(np.linalg.norm(pts[0]))
        axis = np.asarray(b.joint.direction, dtype=float)
        ortho = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
        ortho /= np.linalg.norm(ortho)
        radial = float(ortho @ Ic @ ortho)
        w2 = 12 * radial / m - 3 * r * r
        half_w = math.sqrt(w2) / 2 if w2 > 0 else 0.05 * r
        collide = model.contact.wheel_contact == "rim"
        out.append(f'<geom name="{b.name}" type="cylinder" size="{_f(r)} {_f(half_w)}" zaxis="{_v(axis)}"'
                   + ('' if collide else ' class="visual"') + '/>')
        if not collide:
            for k, p in enumerate(pts):
                centre = p * (1 - SPHERE_RADIUS / np.linalg.norm(p))
                out.append(f'<geom name="{b.name}_p{k}" type="sphere" size="{_f(SPHERE_RADIUS)}" '
                           f'pos="{_v(centre)}"/>')
        return out
    half, R = _box_of_inertia(m, Ic)
    out.append(f'<geom name="{b.name}" class="visual" type="box" size="{_v(half)}" pos="{_v(c)}" '
               f'xyaxes="{_v(R[:, 0])} {_v(R[:, 1])}"/>')
    for k, p in enumerate(pts):
        out.append(f'<geom name="{b.name}_p{k}" type="sphere" size="{_f(SPHERE_RADIUS)}" pos="{_v(p)}"/>')
    return out
