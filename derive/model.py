"""Model file (TOML) -> validated, constant description of the body tree.

The model file is the single source of truth for the machine: named parameters
(Table 1 of the paper), gravity, contact law constants, and a list of bodies.
Body fields are numbers or expressions over the parameters (``"l6/2"``), kept as
SymPy expressions so that the same description serves numeric code generation
and the symbolic comparison with the paper.

Every problem is reported as a ``ModelError`` whose one-line message names the
file and the key.
"""
from __future__ import annotations

import builtins
import hashlib
import math
import re
import tomllib
import types
from pathlib import Path

import numpy as np
import sympy as sp
from sympy.parsing.sympy_parser import convert_xor, parse_expr, rationalize, standard_transformations

from . import drive as drive_lib
from . import effects as effects_lib
from . import fixed as fixed_lib
from . import geometry as geometry_lib
from . import inertia as inertia_lib
from . import joints as joints_lib
from .fixed import Frame
from .joints import Joint, Limits  # noqa: F401  (re-exported: the model's joint types)
from .errors import InputError, ModelError  # noqa: F401  (ModelError re-exported: its home is derive/errors.py)
from .validate import Fields

from .paths import BUILTIN_MODELS, DEFAULT_MODEL, GENERATED, ROOT  # noqa: F401  (re-exported)
# the description the file is read into, and the tree it evaluates to (re-exported: their homes)
from .machine import Body, ContactParams, Model, generated_dir  # noqa: F401
from .tree import Tree, build_tree, runtime_symbols  # noqa: F401

TOP_KEYS = {"name", "parameters", "gravity", "contact", "body", "effects", "payload", "drive", "frame"}
CONTACT_KEYS = {"stiffness", "damping", "friction", "wheel_points", "wheel_contact"}
CONTACT_DEFAULTS = {"stiffness": 6.89e9, "damping": 1.0e3, "friction": 0.8}   # paper section 1; mu: ours
BODY_KEYS = {"name", "parent", "joint", "axis", "origin", "rotation", "rpy", "mass", "com",
             "inertia", "idealised", "contact", "enabled", "geometry", "limit"}
FRAME_KEYS = {"name", "body", "origin", "rotation", "rpy"}
JOINTS = set(joints_lib.KINDS)
AXES = geometry_lib.AXES             # axis name -> index (rotation axes, shape axes)
# plausibility limits (SI units): a value beyond them is a typo, not a machine
LIMITS = {"parameter": (1e13, "SI units"), "mass": (1e6, "kg"), "length": (1e3, "m"),
          "inertia": (1e9, "kg m^2"), "stiffness": (1e13, "N/m^1.5"), "damping": (1e13, "N s/m^1.5"),
          "friction": (10.0, "(coefficient)"), "gravity": (100.0, "m/s^2"), "wheel_points": (4096, "points per wheel")}
# contact constants that [parameters] runtime may name besides the parameters
RUNTIME_CONTACT = ("friction", "damping", "stiffness")
# names an expression may use besides the parameters
EXPR_FUNCTIONS = {"pi", "sqrt", "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "exp", "log", "Abs"}


# --- parsing helpers -------------------------------------------------------------
# sympify(value, rational=True) spelled out: its parser rebuilds this namespace (an import of
# all of SymPy) on every call, most of the time of loading a model file
_PARSE_RULES = standard_transformations + (rationalize, convert_xor)
_PARSE_GLOBALS: dict = {}
exec("from sympy import *", _PARSE_GLOBALS)      # noqa: S102 (what sympify's parser does)
_PARSE_GLOBALS.update({k: v for k, v in vars(builtins).items() if isinstance(v, types.BuiltinFunctionType)})
_PARSE_GLOBALS.update(max=sp.Max, min=sp.Min)


class _Ctx(Fields):
    """The field checks (derive/validate.py) of one model file, with its expressions."""

    def __init__(self, path: Path, params: dict):
        super().__init__(ModelError, path)
        self.path = path
        self.params = params                    # name -> Symbol
        self.values = {}                        # Symbol -> float

    def expr(self, key: str, value) -> sp.Expr:
        """A number or an expression over the parameters."""
        if isinstance(value, bool):
            self.fail(key, f"expected a number or an expression, got {value!r}")
        if isinstance(value, (int, float)):
            if not math.isfinite(value):
                self.fail(key, f"must be finite, got {value!r}")
            return sp.Float(value) if isinstance(value, float) else sp.Integer(value)
        if not isinstance(value, str):
            self.fail(key, f"expected a number or an expression, got {type(value).__name__}")
        # sympify evaluates the string as Python: allow only parameter names and
        # a few functions, so that a typo cannot reach builtins or SymPy objects.
        for ident in re.findall(r"(?<![\w.])[A-Za-z_]\w*", value):
            if ident not in self.params and ident not in EXPR_FUNCTIONS:
                self.fail(key, f"unknown parameter {ident!r} in {value!r}")
        try:
            e = parse_expr(value.replace("\n", ""), local_dict=dict(self.params), global_dict=_PARSE_GLOBALS,
                           transformations=_PARSE_RULES)
        except Exception as exc:  # anything can go wrong when evaluating
            self.fail(key, f"cannot parse expression {value!r} ({exc.__class__.__name__})")
        if not isinstance(e, sp.Expr):
            self.fail(key, f"not an arithmetic expression: {value!r}")
        unknown = sorted(str(s) for s in e.free_symbols if s not in self.params.values())
        if unknown:
            self.fail(key, f"unknown parameter {unknown[0]!r} in {value!r}")
        try:
            num = self.evaluate(e)
        except TypeError:
            self.fail(key, f"not a real number: {value!r}")
        except (OverflowError, ValueError, ZeroDivisionError, RecursionError, MemoryError) as exc:
            self.fail(key, f"cannot evaluate {value!r} ({exc.__class__.__name__}: too large or undefined)")
        if not math.isfinite(num):
            self.fail(key, f"must be finite, got {value!r} = {num}")
        return e

    def limited(self, key: str, e, kind: str, positive: bool = False):
        """e (already an expression), checked against LIMITS[kind] (and > 0)."""
        hi, unit = LIMITS[kind]
        x = self.evaluate(e)
        if positive and not x > 0:
            self.fail(key, f"must be positive, got {x:g}")
        if abs(x) > hi:
            self.fail(key, f"{x:g} {unit} is not plausible (limit {hi:g} {unit})")
        return e

    def lengths(self, key: str, value, n: int = 3) -> tuple:
        return tuple(self.limited(f"{key}[{i}]", x, "length") for i, x in enumerate(self.vector(key, value, n)))

    def evaluate(self, e) -> float:
        """The value of an expression over the parameters."""
        e = sp.sympify(e)
        if not e.is_Number:
            _float_guard(e, self.values)    # OverflowError etc. at once (SymPy would compute for minutes)
        return float(e.xreplace(self.values))

    def vector(self, key: str, value, n: int = 3) -> tuple:
        if not isinstance(value, list) or len(value) != n:
            self.fail(key, f"expected a list of {n} numbers or expressions")
        return tuple(self.expr(f"{key}[{i}]", x) for i, x in enumerate(value))

    def positive(self, key: str, value) -> sp.Expr:
        e = self.expr(key, value)
        if not self.evaluate(e) > 0:
            self.fail(key, f"must be positive, got {value!r} = {self.evaluate(e):g}")
        return e


_MATH = {"sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin, "acos": math.acos,
         "atan": math.atan, "atan2": math.atan2, "exp": math.exp, "log": math.log, "Abs": abs}


def _float_guard(e, values: dict) -> float:
    """e evaluated in plain floats (raises OverflowError / ValueError / ZeroDivisionError)."""
    if e.is_Number or e is sp.pi or e is sp.E:
        return float(e)
    if e.is_Symbol:
        return float(values[e])
    args = [_float_guard(a, values) for a in e.args]
    if e.is_Add:
        return math.fsum(args)
    if e.is_Mul:
        out = 1.0
        for a in args:
            out *= a
        if not math.isfinite(out):
            raise OverflowError("product too large")
        return out
    if e.is_Pow:
        return math.pow(args[0], args[1])
    fn = _MATH.get(type(e).__name__)
    if fn is None:
        raise TypeError(f"cannot evaluate {type(e).__name__}")
    return float(fn(*args))


def _inertia(ctx: _Ctx, key: str, spec, mass, direction=None) -> tuple:
    if not isinstance(spec, dict) or len(spec) == 0:
        ctx.fail(key, "expected a table such as { box = [sx, sy, sz] }")
    shapes = {"box": 3, "cylinder": 2, "rod": 2}
    if len(spec) == 1 and next(iter(spec)) in shapes:
        kind, args = next(iter(spec.items()))
        if not isinstance(args, list) or len(args) != shapes[kind]:
            ctx.fail(f"{key}.{kind}", f"expected a list of {shapes[kind]} lengths")
        dims = [ctx.limited(f"{key}.{kind}[{i}]", ctx.positive(f"{key}.{kind}[{i}]", a), "length")
                for i, a in enumerate(args)]
        if kind == "box":
            I = inertia_lib.box(mass, *dims)
        elif kind == "cylinder":
            I = inertia_lib.cylinder(mass, dims[0], dims[1], axis=direction or (0.0, 1.0, 0.0))
        else:
            I = inertia_lib.rod_box(mass, dims[0], dims[1])
        return tuple(sp.sympify(x) for x in I.ravel())
    comps = {"ixx", "iyy", "izz", "ixy", "ixz", "iyz"}
    ctx.table(key, spec, comps | set(shapes), {"ixx", "iyy", "izz"})
    vals = {k: ctx.limited(f"{key}.{k}", ctx.expr(f"{key}.{k}", spec.get(k, 0)), "inertia") for k in comps}
    I = inertia_lib.full_from_components(vals["ixx"], vals["iyy"], vals["izz"],
                                         vals["ixy"], vals["ixz"], vals["iyz"])
    return tuple(sp.sympify(x) for x in I.ravel())


def _rim_plane(direction) -> tuple:
    """(u, w): orthonormal vectors of the wheel plane, w = a x u (for the axle a = +y: u = x,
    w = -z, the paper's rim points (r cos, 0, -r sin))."""
    a = np.asarray(direction if direction is not None else (0.0, 1.0, 0.0), dtype=float)
    u = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    u = u - (u @ a) * a
    u = u / np.linalg.norm(u)
    w = np.cross(a, u)
    exact = lambda x: sp.Integer(int(x)) if float(x).is_integer() else sp.Float(float(x))   # noqa: E731
    return tuple(exact(x + 0.0) for x in u), tuple(exact(x + 0.0) for x in w)


def _contact_points(ctx: _Ctx, key: str, spec, n_rim: int, direction=None) -> tuple:
    """(kind, points in the body frame, rim radius or None)."""
    if spec is None:
        return "none", (), None
    if not isinstance(spec, dict) or len(spec) != 1:
        ctx.fail(key, "expected one of { box_corners = [a, b, c] }, { rim = radius }, { points = [[x, y, z], ...] }")
    kind, arg = next(iter(spec.items()))
    if kind == "box_corners":
        if not isinstance(arg, list) or len(arg) != 3:
            ctx.fail(f"{key}.box_corners", "expected a list of 3 lengths")
        a, b, c = (ctx.limited(f"{key}.box_corners[{i}]", ctx.positive(f"{key}.box_corners[{i}]", x), "length")
                   for i, x in enumerate(arg))
        pts = tuple((sx * a / 2, sy * b / 2, sz * c / 2)
                    for sx in (1, -1) for sy in (1, -1) for sz in (1, -1))
        return kind, pts, None
    if kind == "rim":
        radius = ctx.limited(f"{key}.rim", ctx.positive(f"{key}.rim", arg), "length")
        u, w = _rim_plane(direction)
        pts = tuple(tuple(radius * sp.cos(2 * sp.pi * k / n_rim) * u[j] + radius * sp.sin(2 * sp.pi * k / n_rim) * w[j]
                          for j in range(3)) for k in range(n_rim))
        return kind, pts, radius
    if kind == "points":
        if not isinstance(arg, list) or not arg:
            ctx.fail(f"{key}.points", "expected a non-empty list of [x, y, z]")
        if len(arg) > 4 * LIMITS["wheel_points"][0]:
            ctx.fail(f"{key}.points", f"{len(arg)} points is not plausible (limit {4 * LIMITS['wheel_points'][0]})")
        return kind, tuple(ctx.lengths(f"{key}.points[{i}]", p) for i, p in enumerate(arg)), None
    ctx.fail(f"{key}.{kind}", "unknown contact set (box_corners, rim, points)")


def load_model(path: str | Path | None = None) -> Model:
    """Read and validate a model file; raise ModelError naming the key on any problem."""
    path = Path(path) if path is not None else DEFAULT_MODEL
    if not path.is_file():
        raise ModelError(f"{path}: no such model file")
    raw = path.read_bytes()
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ModelError(f"{path}: not valid TOML: {exc}") from None
    ctx = _Ctx(path, {})
    ctx.table("", doc, TOP_KEYS, {"name", "parameters", "gravity", "body"})
    name = doc["name"]
    if not isinstance(name, str) or not name.isidentifier():
        ctx.fail("name", f"must be an identifier (letters, digits, _), got {name!r}")

    params = ctx.table("parameters", doc["parameters"])
    runtime = params.get("runtime", [])
    for k, v in params.items():
        if k == "runtime":
            continue
        if not k.isidentifier():
            ctx.fail(f"parameters.{k}", "parameter names must be identifiers")
        v = ctx.number(f"parameters.{k}", v)
        if abs(v) > LIMITS["parameter"][0]:
            ctx.fail(f"parameters.{k}", f"{v:g} is not plausible (limit {LIMITS['parameter'][0]:g} in SI units)")
        s = sp.Symbol(k, real=True)
        ctx.params[k] = s
        ctx.values[s] = float(v)

    grav = ctx.table("gravity", doc["gravity"], {"vector"}, {"vector"}, expected="expected a table with key 'vector'")
    gravity = tuple(ctx.evaluate(ctx.limited(f"gravity.vector[{i}]", ctx.expr(f"gravity.vector[{i}]", g), "gravity"))
                    for i, g in enumerate(_listn(ctx, "gravity.vector", grav["vector"], 3)))

    # [contact] and each of its keys are optional: CONTACT_DEFAULTS (the paper's K, D; our mu)
    con = {**CONTACT_DEFAULTS, **ctx.table("contact", doc.get("contact", {}), CONTACT_KEYS)}
    wheel_points = ctx.integer("contact.wheel_points", con.get("wheel_points", 32), lo=3)
    if wheel_points > LIMITS["wheel_points"][0]:
        ctx.fail("contact.wheel_points", f"{wheel_points} is not plausible (limit {LIMITS['wheel_points'][0]} "
                 "points per wheel; the continuous rim is wheel_contact = \"rim\")")
    wheel_contact = ctx.choice("contact.wheel_contact", con.get("wheel_contact", "points"), ("points", "rim"))
    contact = ContactParams(
        stiffness=ctx.evaluate(ctx.limited("contact.stiffness", ctx.positive("contact.stiffness", con["stiffness"]),
                                         "stiffness")),
        damping=ctx.evaluate(ctx.limited("contact.damping", ctx.positive("contact.damping", con["damping"]), "damping")),
        friction=ctx.evaluate(ctx.limited("contact.friction", ctx.positive("contact.friction", con["friction"]),
                                        "friction")),
        wheel_points=wheel_points, wheel_contact=wheel_contact)

    bodies_raw = doc["body"]
    if not isinstance(bodies_raw, list) or not bodies_raw:
        ctx.fail("body", "expected at least one [[body]]")
    bodies: list[Body] = []
    index: dict[str, int] = {}
    fixed: dict[int, bool] = {}
    for i, b in enumerate(bodies_raw):
        where = f"body[{i}]"
        if not isinstance(b, dict):
            ctx.fail(where, "expected a table")
        bname = b.get("name")
        if isinstance(bname, str):
            where = f"body[{i}] ({bname})"
        ctx.table(where, b, BODY_KEYS, {"name", "joint"})
        if not isinstance(bname, str) or not bname.isidentifier():
            ctx.fail(f"{where}.name", f"must be an identifier, got {bname!r}")
        enabled = ctx.boolean(f"{where}.enabled", b.get("enabled", True))
        if bname in index or any(x.get("name") == bname for x in bodies_raw[:i] if isinstance(x, dict)):
            ctx.fail(f"{where}.name", f"duplicate body name {bname!r}")
        if not enabled:
            continue
        index[bname] = len(bodies)
        body, is_fixed = _body(ctx, where, b, bname, index, bool(bodies), wheel_points)
        fixed[len(bodies)] = is_fixed
        bodies.append(body)
    bodies, frames = fixed_lib.merge(bodies, fixed)
    index = {b.name: k for k, b in enumerate(bodies)}
    frames = frames + _frames(ctx, doc.get("frame", []), index, frames)
    drive = drive_lib.parse(ctx, doc.get("drive"), bodies, ctx.evaluate)

    payload = _payload(ctx, doc.get("payload"), index, frames)
    runtime = _runtime(ctx, runtime)

    effects = ctx.table("effects", doc.get("effects", {}))
    effects = effects_lib.validate(effects, ctx, tuple(drive.wheels))
    return effects_lib.apply_to_model(Model(name=name, path=path, source_hash=hashlib.sha256(raw).hexdigest(),
                 parameters=dict(ctx.values), gravity=gravity, contact=contact,
                 bodies=tuple(bodies), effects=effects, payload=payload, runtime=runtime,
                 frames=tuple(frames), drive=drive))


def _body(ctx: _Ctx, where: str, b: dict, bname: str, index: dict, has_root: bool, wheel_points: int):
    """One [[body]] table -> (Body, on a fixed joint?); its parent is an index into ``index``."""
    kind = ctx.choice(f"{where}.joint", b["joint"], sorted(JOINTS))
    parent_name = b.get("parent")
    if not has_root:
        if parent_name is not None or kind != "free":
            ctx.fail(f"{where}.joint", "the first body is the floating base: joint = \"free\", no parent")
        parent = -1
    else:
        if kind == "free":
            ctx.fail(f"{where}.joint", "only the first body may have a free joint")
        if parent_name is None:
            ctx.fail(f"{where}.parent", "missing key")
        if not isinstance(parent_name, str) or parent_name not in index or parent_name == bname:
            ctx.fail(f"{where}.parent", f"unknown parent body {parent_name!r} (a parent comes before its children)")
        parent = index[parent_name]
    direction, limits = None, Limits()
    if kind in ("revolute", "continuous", "prismatic"):
        if "axis" not in b:
            ctx.fail(f"{where}.axis", f"missing key (a {kind} joint's axis: \"x\", \"-y\" or [ax, ay, az])")
        direction = joints_lib.parse_axis(ctx, f"{where}.axis", b["axis"])
        limits = joints_lib.parse_limits(ctx, f"{where}.limit", b.get("limit"), kind)
    else:
        for key in ("axis", "limit"):
            if key in b:
                ctx.fail(f"{where}.{key}", "only revolute, continuous and prismatic joints have one")
    origin = ctx.lengths(f"{where}.origin", b.get("origin", [0, 0, 0]))
    rotation = _rotation_or_rpy(ctx, where, b)
    is_fixed = kind == "fixed"
    if not is_fixed:
        for key in ("mass", "inertia"):
            if key not in b:
                ctx.fail(f"{where}.{key}", "missing key (only a body on a fixed joint may be massless)")
        mass = ctx.limited(f"{where}.mass", ctx.positive(f"{where}.mass", b["mass"]), "mass")
    else:
        mass = ctx.limited(f"{where}.mass", ctx.expr(f"{where}.mass", b.get("mass", 0)), "mass")
        if ctx.evaluate(mass) < 0:
            ctx.fail(f"{where}.mass", f"must be >= 0, got {ctx.evaluate(mass):g}")
        if ctx.evaluate(mass) > 0 and "inertia" not in b:
            ctx.fail(f"{where}.inertia", "missing key (a body with mass needs an inertia)")
    com = ctx.lengths(f"{where}.com", b.get("com", [0, 0, 0]))
    idealised = ctx.boolean(f"{where}.idealised", b.get("idealised", False))
    I = (_inertia(ctx, f"{where}.inertia", b["inertia"], mass, direction) if "inertia" in b
         else tuple(sp.Integer(0) for _ in range(9)))
    if "inertia" in b:
        problem = inertia_lib.physical_problem(
            np.array([ctx.evaluate(x) for x in I]).reshape(3, 3), idealised)
        if problem:
            ctx.fail(f"{where}.inertia", problem)
    ckind, pts, radius = _contact_points(ctx, f"{where}.contact", b.get("contact"), wheel_points, direction)
    if ckind == "rim" and kind not in ("revolute", "continuous"):
        ctx.fail(f"{where}.contact", "a rim contact needs a revolute joint (its axis is the wheel axis)")
    if "geometry" in b:
        shapes = geometry_lib.parse(ctx, f"{where}.geometry", b["geometry"], com, direction, _rotation)
    else:
        shapes = geometry_lib.from_inertia(ctx, f"{where}.inertia", b.get("inertia"), com, direction)
    joint = Joint("revolute" if kind == "continuous" else kind, direction or (0.0, 1.0, 0.0), limits)
    return Body(bname, parent, joint, origin, rotation, mass, com, I, idealised, pts, ckind, radius,
                shapes), is_fixed


def _rotation_or_rpy(ctx: _Ctx, where: str, spec: dict) -> tuple:
    """A frame's fixed rotation: ``rotation = [[axis, angle], ...]`` (each about the current
    frame's axis, in order) or ``rpy = [roll, pitch, yaw]`` (URDF's fixed-axis roll, pitch,
    yaw: the same as rotation = [["z", yaw], ["y", pitch], ["x", roll]])."""
    if "rotation" in spec and "rpy" in spec:
        ctx.fail(f"{where}.rpy", "give either rotation or rpy, not both")
    if "rpy" in spec:
        r, p, y = ctx.vector(f"{where}.rpy", spec["rpy"])
        return tuple((axis, ang) for axis, ang in ((2, y), (1, p), (0, r)) if ang != 0)
    return _rotation(ctx, f"{where}.rotation", spec.get("rotation", []))


def _frames(ctx: _Ctx, spec, index: dict, known: list) -> list:
    """[[frame]] name, body (a body or an earlier frame), origin, rotation | rpy: massless
    named frames (an end effector, a tool, a sensor mount)."""
    if not isinstance(spec, list):
        ctx.fail("frame", "expected [[frame]] tables")
    out = []
    names = set(index) | {f.name for f in known}
    for i, f in enumerate(spec):
        where = f"frame[{i}]"
        ctx.table(where, f, FRAME_KEYS, {"name", "body"})
        if not isinstance(f["name"], str) or not f["name"].isidentifier():
            ctx.fail(f"{where}.name", f"must be an identifier, got {f['name']!r}")
        if f["name"] in names:
            ctx.fail(f"{where}.name", f"duplicate body or frame name {f['name']!r}")
        on = {fr.name: fr for fr in list(known) + out}
        if f["body"] in index:
            base = Frame(f["body"], index[f["body"]], (0, 0, 0), ())
        elif f["body"] in on:
            base = on[f["body"]]
        else:
            ctx.fail(f"{where}.body", f"unknown body or frame {f['body']!r}")
        origin, rotation = fixed_lib.compose(base.origin, base.rotation,
                                             ctx.lengths(f"{where}.origin", f.get("origin", [0, 0, 0])),
                                             _rotation_or_rpy(ctx, where, f))
        out.append(Frame(f["name"], base.body, origin, rotation))
        names.add(f["name"])
    return out


def _runtime(ctx: _Ctx, spec) -> tuple:
    """[parameters] runtime = ["payload", "friction", ...]: parameters (and contact constants
    friction, damping, stiffness) that the generated functions read from their ``params``
    input instead of baking them in (one compiled library for many values: sweeps)."""
    key = "parameters.runtime"
    if not isinstance(spec, list) or not all(isinstance(x, str) for x in spec):
        ctx.fail(key, f"expected a list of parameter names, got {spec!r}")
    out = []
    for i, name in enumerate(spec):
        if name in out:
            ctx.fail(f"{key}[{i}]", f"{name!r} given twice")
        if name in RUNTIME_CONTACT and name in ctx.params:
            ctx.fail(f"{key}[{i}]", f"{name!r} is both a parameter and a contact constant: rename the parameter")
        if name not in ctx.params and name not in RUNTIME_CONTACT:
            ctx.fail(f"{key}[{i}]", f"unknown parameter {name!r} (parameters: {', '.join(ctx.params)}; "
                     f"contact: {', '.join(RUNTIME_CONTACT)})")
        out.append(name)
    return tuple(out)


def _payload(ctx: _Ctx, spec, index: dict, frames=()):
    """Optional point-mass payload: [payload] mass (>= 0), body (or frame), position."""
    if spec is None:
        return None
    ctx.table("payload", spec, {"mass", "body", "position"}, {"mass", "body", "position"})
    mass = ctx.limited("payload.mass", ctx.expr("payload.mass", spec["mass"]), "mass")
    if ctx.evaluate(mass) < 0:
        ctx.fail("payload.mass", f"must be >= 0, got {ctx.evaluate(mass):g}")
    on = {f.name: f for f in frames}
    if not isinstance(spec["body"], str) or (spec["body"] not in index and spec["body"] not in on):
        ctx.fail("payload.body", f"unknown body or frame {spec['body']!r}")
    position = ctx.lengths("payload.position", spec["position"])
    if spec["body"] in index:
        return index[spec["body"]], mass, position
    f = on[spec["body"]]
    return f.body, mass, fixed_lib.compose(f.origin, f.rotation, position, ())[0]


def _listn(ctx, key, value, n):
    if not isinstance(value, list) or len(value) != n:
        ctx.fail(key, f"expected a list of {n} numbers")
    return value


def _rotation(ctx: _Ctx, key: str, spec) -> tuple:
    """Optional fixed rotation of a joint frame: [["z", angle], ["y", angle], ...],
    applied in order (each about the current frame's axis)."""
    if not isinstance(spec, list):
        ctx.fail(key, "expected a list of [axis, angle] pairs")
    out = []
    for i, pair in enumerate(spec):
        if not (isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], str) and pair[0] in AXES):
            ctx.fail(f"{key}[{i}]", "expected [\"x\"|\"y\"|\"z\", angle]")
        out.append((AXES[pair[0]], ctx.expr(f"{key}[{i}][1]", pair[1])))
    return tuple(out)


# --- the numeric or symbolic tree used by the algorithms ---------------------------
