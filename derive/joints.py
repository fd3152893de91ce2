"""Joints of the body tree: kind, axis, limits; their motion subspace and transform
(Featherstone, RBDA section 4.4 and Table 4.1, ``jcalc``).

Kinds (the model file's ``joint``):

* ``free``       the floating base (the first body only), six degrees of freedom;
* ``revolute``   rotation about ``axis``; ``continuous`` is a revolute joint without
  position limits (URDF's name for it);
* ``prismatic``  translation along ``axis`` (a telescopic stage);
* ``fixed``      no motion: derive/fixed.py merges the body into its parent and keeps
  its frame by name.

``axis`` is ``"x"``, ``"y"``, ``"z"`` (optionally signed, ``"-y"``) or a vector
``[ax, ay, az]`` (normalised on loading), in the joint (child) frame.  Limits are
optional: ``limit = { lower = -1.0, upper = 1.0, velocity = 2.0, effort = 5e3 }``
(rad or m, rad/s or m/s, N m or N).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import spatial as sv

KINDS = ("free", "revolute", "continuous", "prismatic", "fixed")
MOVING = ("revolute", "prismatic")           # the kinds with one degree of freedom
AXIS_NAMES = {"x": 0, "y": 1, "z": 2}
LIMIT_KEYS = ("lower", "upper", "velocity", "effort")
LIMIT_BOUND = 1e9                             # |limit| above this is a typo, not a machine


@dataclass(frozen=True)
class Limits:
    """Joint limits; None where the model gives none (rad or m; rad/s or m/s; N m or N)."""
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None


@dataclass(frozen=True)
class Joint:
    kind: str                                   # "free", "revolute" or "prismatic"
    direction: tuple = (0.0, 1.0, 0.0)          # unit axis in the child frame (not for "free")
    limits: Limits = Limits()

    @property
    def axis(self) -> int | None:
        """k when the axis is +e_k (the coordinate axes: the common case, and the fast path
        of the algorithms), else None."""
        b = basis(self.direction)
        return b[0] if b is not None and b[1] > 0 else None

    def motion_subspace(self):
        """S: the joint's motion subspace in the child frame (eq. 3.33)."""
        if self.kind == "free":
            return np.eye(6)
        s = np.zeros((6, 1))
        off = 0 if self.kind == "revolute" else 3
        s[off:off + 3, 0] = self.direction
        return s

    @property
    def nv(self) -> int:
        return 6 if self.kind == "free" else 1


def basis(direction) -> tuple[int, int] | None:
    """(k, sign) when ``direction`` is ±e_k, else None."""
    nz = [i for i, x in enumerate(direction) if x != 0]
    if len(nz) == 1 and abs(direction[nz[0]]) == 1.0:
        return nz[0], int(math.copysign(1, direction[nz[0]]))
    return None


def axis_rotation(direction, angle):
    """E (Featherstone's coordinate rotation: parent -> child coordinates) of a rotation by
    ``angle`` about the unit vector ``direction``: Rodrigues' formula transposed,
    E = I - sin(t) [a]x + (1 - cos(t)) [a]x^2 (rx, ry, rz for the coordinate axes)."""
    b = basis(direction)
    if b is not None:
        rot = (sv.rx, sv.ry, sv.rz)[b[0]]
        return rot(angle) if b[1] > 0 else rot(-angle)
    A = sv.skew([float(x) for x in direction])
    c, s = sv.cos(angle), sv.sin(angle)
    return sv.array((np.eye(3) - sv.scale(s, A) + sv.scale(1 - c, A @ A)).tolist())


def joint_transform(joint: Joint, qi):
    """X_J(q): the joint's own motion (jcalc, Table 4.1)."""
    if joint.kind == "prismatic":
        return sv.Xtrans([d * qi if d != 0 else 0 for d in joint.direction])
    return sv.Xrot(axis_rotation(joint.direction, qi))


def project(joint: Joint, f):
    """S^T f: the component of a spatial vector along the joint's motion subspace."""
    k = joint.axis
    if k is not None and joint.kind == "revolute":
        return f[k]
    S = joint.motion_subspace()[:, 0]
    terms = [f[j] if S[j] == 1 else -f[j] if S[j] == -1 else S[j] * f[j] for j in range(6) if S[j] != 0]
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def along(joint: Joint, x, dtype):
    """S x: the spatial motion of the joint at rate (or acceleration) x."""
    out = np.zeros(6, dtype=dtype)
    S = joint.motion_subspace()[:, 0]
    for j in range(6):
        if S[j] == 1:
            out[j] = x
        elif S[j] == -1:
            out[j] = -x
        elif S[j] != 0:
            out[j] = S[j] * x
    return out


def add_along(joint: Joint, a, x):
    """a + S x (a copy)."""
    a = a.copy()
    S = joint.motion_subspace()[:, 0]
    for j in range(6):
        if S[j] == 1:
            a[j] = a[j] + x
        elif S[j] == -1:
            a[j] = a[j] - x
        elif S[j] != 0:
            a[j] = a[j] + S[j] * x
    return a


def times_S(joint: Joint, M):
    """M S: the columns of a 6x6 matrix combined along the motion subspace."""
    k = joint.axis
    if k is not None and joint.kind == "revolute":
        return M[:, k]
    S = joint.motion_subspace()[:, 0]
    cols = [(S[j], M[:, j]) for j in range(6) if S[j] != 0]
    out = None
    for s, col in cols:
        term = col if s == 1 else -col if s == -1 else sv.scale(s, col)
        out = term if out is None else out + term
    return out


# --- parsing (the model file's fields; ctx: derive/model.py's context) ------------------
def parse_axis(ctx, key: str, value) -> tuple:
    """"x" | "-y" | [ax, ay, az] -> a unit 3-tuple of floats."""
    if isinstance(value, str):
        name = value.strip()
        sign = -1.0 if name.startswith("-") else 1.0
        name = name.lstrip("+-")
        if name not in AXIS_NAMES:
            ctx.fail(key, f"expected \"x\", \"y\", \"z\" (optionally signed, \"-y\") or a vector [ax, ay, az], "
                     f"got {value!r}")
        d = [0.0, 0.0, 0.0]
        d[AXIS_NAMES[name]] = sign
        return tuple(d)
    if not isinstance(value, list) or len(value) != 3:
        ctx.fail(key, f"expected \"x\", \"y\", \"z\", \"-y\" or a vector [ax, ay, az], got {value!r}")
    v = [ctx.number(f"{key}[{i}]", x) for i, x in enumerate(value)]
    n = math.sqrt(sum(x * x for x in v))
    if not n > 1e-9:
        ctx.fail(key, "the axis vector must not be zero")
    u = [x / n + 0.0 for x in v]
    b = basis(u)
    if b is None:       # snap a vector that is a coordinate axis up to rounding (URDF's "0 1 0")
        k = int(np.argmax(np.abs(u)))
        if abs(abs(u[k]) - 1.0) < 1e-12:
            u = [0.0, 0.0, 0.0]
            u[k] = math.copysign(1.0, v[k])
    return tuple(u)


def parse_limits(ctx, key: str, spec, kind: str) -> Limits:
    if spec is None:
        return Limits()
    ctx.table(key, spec, set(LIMIT_KEYS))
    vals = {}
    for k in LIMIT_KEYS:
        if k in spec:
            x = ctx.number(f"{key}.{k}", spec[k])
            if abs(x) > LIMIT_BOUND:
                ctx.fail(f"{key}.{k}", f"{x:g} is not plausible (limit {LIMIT_BOUND:g})")
            if k in ("velocity", "effort") and not x > 0:
                ctx.fail(f"{key}.{k}", f"must be positive, got {x:g}")
            vals[k] = float(x)
    if kind == "continuous" and ("lower" in vals or "upper" in vals):
        ctx.fail(key, "a continuous joint has no position limits (use joint = \"revolute\")")
    if "lower" in vals and "upper" in vals and not vals["lower"] < vals["upper"]:
        ctx.fail(f"{key}.upper", f"must be above lower ({vals['lower']:g}), got {vals['upper']:g}")
    return Limits(**vals)
