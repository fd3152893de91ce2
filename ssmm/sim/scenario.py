"""Scenario files (scenarios/<name>.toml): what to simulate, validated field by field.

A scenario is data::

    description = "Drive straight ahead at 2 m/s."
    duration = 10.0          # s (> 0)
    dt = 2.5e-4              # s (> 0), integration step; must divide control_period
    method = "euler"         # "euler" (symplectic), "rk4" or "implicit" (implicit in the contact forces)
    control_period = 1e-3    # s: torques are evaluated and held (zero-order hold)
    log_rate = 100.0         # Hz: one log row every 1/log_rate s (a multiple of control_period)
    max_penetration = 0.05   # m: deeper contact = diverged
    gravity = [0, 0, -9.81]  # optional, world frame; default: the model's

    [model]                  # optional overrides of the model file -> a model variant
    parameters = { payload = 500.0 }
    contact = { wheel_contact = "rim", wheel_points = 64 }

    [ground]                 # optional; all keys optional (flat ground at z = 0)
    z0 = 0.0
    slope_x = 0.0
    slope_y = 0.0
    bump = { height = 0.25, x = 6.0, y = 0.0, sigma = 2.0 }

    [initial]                # optional
    x = 0.0                  # m, F1 origin in the world
    y = 0.0
    yaw = 0.0                # rad
    z = "auto"               # m (height of F1), or "auto": wheels at their static sink
    joints = { arm = 0.0 }   # rad or m by joint name or group (e.g. manipulator = 0.0); others 0
    settle = 0.5             # s of damped settling before t = 0 (0: start as given)

    [[control]]              # one per joint or group; joints without one get no torque
    joints = ["manipulator"] # the model's joint names or groups: left, right, wheels, manipulator
                             # (empty on a machine without one: the control drives nothing),
                             # front, rear (wheels on the base ahead of / behind its origin)
    type = "pd"              # tau = kp (target - q) + kd (rate_target - dq) [+ gravity torque] [+ feedforward]
    kp = 2.0e5               # a number for every joint of the control, or a table by joint or
    kd = 5.0e4               #   group name: kp = { arm = 2.0e5, manipulator = 1e3 } (a joint's own
                             #   entry first; names the model lacks are ignored, with a note:
                             #   numbers tuned for another machine; a joint of the model the
                             #   control does not drive is an error); omitted: from the model
    target = 0.0             # a number or a table { t = [...], value = [...] } (piecewise linear),
                             # clipped to the joint's position limits when the model gives them
    gravity_compensation = true   # default: true for model gains, false for given ones
    limit = 1.0e5            # |tau| <= limit (number or table by joint; default: limits.effort)

    [[control]]
    joints = ["wheels"]
    type = "speed"           # tau = gain (target - dq)
    gain = 2000.0            # number or table by joint; omitted: the model's PI loop (control.py)
    target = { t = [0, 1, 10], value = [0, 4.4, 4.4] }     # rad/s, or
    # target_speed = { t = [0, 1], value = [0, 2.0] }      # m/s at the rim (target / radius)
    limit = 3000.0

    [[control]]
    joints = ["left"]
    type = "torque"          # tau = value(t)
    value = { t = [0, 2], value = [-500, -500] }

    [[disturbance]]          # optional: a wrench on a body (ssmm/sim/disturbance.py)
    body = "base"
    force = [0.0, 5000.0, 0.0]   # N; moment = [...] N m; point = [...] m (body coordinates)
    frame = "world"          # or "body"
    start = 2.0              # s: acts for start <= t < stop
    stop = 2.5

A scenario names joints, not indices: ``load`` checks the file's form, ``Scenario.bind``
checks its names against a model (derive/model.py ``joint_names``, ``drive.groups()``) and
``Scenario.program`` turns it into the per-joint control program of that model, with the
gains it omits from the model's inertia (ssmm/sim/control.py, ssmm/sim/gains.py).

Every problem raises ``ScenarioError`` with one line ``<file>: <field>: <problem>``.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from derive.ground import FLAT
from derive.model import ROOT

from derive.validate import Fields, did_you_mean

from .control import program_of
from .disturbance import parse
from .errors import ScenarioError
from .integrate import Program, as_table

SCENARIOS = ROOT / "scenarios"
TOP_KEYS = {"description", "duration", "dt", "method", "control_period", "log_rate", "max_penetration",
            "gravity", "model", "ground", "initial", "control", "disturbance"}
GROUND_KEYS = {"z0", "slope_x", "slope_y", "bump"}
BUMP_KEYS = {"height", "x", "y", "sigma"}
INITIAL_KEYS = {"x", "y", "yaw", "z", "joints", "settle"}
CONTROL_KEYS = {
    "pd": ({"joints", "type", "kp", "kd", "target", "rate_target", "gravity_compensation", "limit",
            "feedforward"}, {"target"}),
    "speed": ({"joints", "type", "gain", "target", "target_speed", "limit"}, set()),
    "torque": ({"joints", "type", "value", "limit"}, {"value"}),
}
PER_JOINT = ("kp", "kd", "gain", "limit")     # a number or a table by joint name
METHODS = ("euler", "rk4", "implicit")


@dataclass
class Control:
    """One [[control]] as written: joints and groups by name, gains a number, a table
    joint name -> number, or None (from the model: ssmm/sim/gains.py)."""
    joints: tuple
    type: str
    kp: float | dict | None = None
    kd: float | dict | None = None
    limit: float | dict | None = None
    gravity_compensation: bool | None = None
    ff: tuple | None = None        # (t, value) tables or None
    qref: tuple | None = None
    vref: tuple | None = None      # rad/s (speed_unit "rad/s") or m/s at the rim ("m/s")
    speed_unit: str = "rad/s"
    where: str = "control"

    def value(self, key: str, joint: str, groups: dict | None = None):
        """This control's number for ``joint`` (kp, kd or limit): a table's entry for the joint,
        else for a group holding it (``groups``: name -> joints), else None."""
        v = getattr(self, key)
        if not isinstance(v, dict):
            return v
        if joint in v:
            return v[joint]
        return next((x for g, x in v.items() if joint in (groups or {}).get(g, ())), None)


@dataclass
class Scenario:
    name: str
    path: Path
    description: str = ""
    duration: float = 10.0
    dt: float = 2.5e-4
    method: str = "euler"
    control_period: float = 1e-3
    log_rate: float = 100.0
    max_penetration: float = 0.05
    gravity: tuple | None = None
    model: dict = field(default_factory=dict)
    ground: tuple = FLAT
    initial: dict = field(default_factory=dict)
    controls: list = field(default_factory=list)
    disturbances: list = field(default_factory=list)     # ssmm/sim/disturbance.py

    def bind(self, model) -> list:
        """Check the scenario's names against a model: per control the joint names it drives
        (groups resolved, model order within a group)."""
        self.initial_joints(model)
        used: dict = {}
        return [resolve(self, model, c, used) for c in self.controls]

    def groups(self, model) -> dict:
        """The model's groups (name -> joint names) that scenarios may name."""
        return _names(model)[1]

    def initial_joints(self, model) -> dict:
        """[initial] joints resolved on a model: joint name -> position."""
        names, groups = _names(model)
        out = {}
        for k, val in self.initial.get("joints", {}).items():
            for n in _expand(self, "initial.joints", k, names, groups):
                out[n] = val
        return out

    def program(self, sim=None) -> Program:
        """The control program of this scenario on ``sim``'s model (a Simulator, a
        MujocoSimulator, or None: the built-in model), gains it omits from the model."""
        return program_of(self, sim)


def available() -> list[str]:
    return sorted(p.stem for p in SCENARIOS.glob("*.toml"))


def find(name_or_path: str) -> Path:
    """A scenario name (scenarios/<name>.toml) or a path to a scenario file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.parent != Path("."):
        if not p.is_file():
            raise ScenarioError(f"--scenario: no such scenario file: {p}")
        return p
    q = SCENARIOS / f"{name_or_path}.toml"
    if not q.is_file():
        raise ScenarioError(f"--scenario: unknown scenario {name_or_path!r} "
                            f"(available: {', '.join(available())})")
    return q


def _time_table(v: Fields, fld: str, value) -> tuple:
    """A number (constant) or { t = [...], value = [...] }: a piecewise-linear table of time."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return ([0.0], [v.number(fld, value)])
    v.table(fld, value, {"t", "value"}, {"t", "value"},
            expected=f"expected a number or a table {{ t = [...], value = [...] }}, got {value!r}")
    t, y = (v.numbers(f"{fld}.{k}", value[k]) for k in ("t", "value"))
    if len(t) != len(y):
        v.fail(fld, f"t and value must have the same length ({len(t)} and {len(y)})")
    try:
        t, y = as_table(fld, t, y)
    except ScenarioError as exc:
        raise ScenarioError(f"{v.source}: {exc}") from None
    if t[0] < 0:
        v.fail(f"{fld}.t[0]", f"times must be >= 0, got {t[0]!r}")
    return tuple(t.tolist()), tuple(y.tolist())


def _ratio(a: float, b: float) -> int | None:
    """a / b when it is (nearly) a positive integer."""
    r = a / b
    n = round(r)
    return n if n >= 1 and abs(r - n) <= 1e-9 * max(1.0, r) else None


def _per_joint(v: Fields, fld: str, value, positive: bool):
    """A number, or a table joint name -> number (PER_JOINT)."""
    if isinstance(value, dict):
        return {k: v.number(f"{fld}.{k}", x, positive=positive, lo=None if positive else 0)
                for k, x in value.items()}
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return v.number(fld, value, positive=positive, lo=None if positive else 0)
    v.fail(fld, f"expected a number or a table {{ joint = number }}, got {value!r}")


def _control(v: Fields, where: str, c) -> Control:
    """One [[control]] table, checked for form (its names are checked by ``bind``)."""
    typ = v.choice(f"{where}.type", v.table(where, c).get("type"), CONTROL_KEYS)
    allowed, required = CONTROL_KEYS[typ]
    v.table(where, c, allowed, required | {"joints"})
    js = [c["joints"]] if isinstance(c["joints"], str) else c["joints"]
    if not isinstance(js, list) or not js or not all(isinstance(j, str) for j in js):
        v.fail(f"{where}.joints", "expected a non-empty list of joint names or groups")
    ct = Control(joints=tuple(js), type=typ, where=where)
    for key in PER_JOINT:
        if key in c:
            setattr(ct, "kd" if key == "gain" else key,
                    _per_joint(v, f"{where}.{key}", c[key], positive=key in ("gain", "limit")))
    if typ == "pd":
        ct.qref = _time_table(v, f"{where}.target", c["target"])
        if "rate_target" in c:
            ct.vref = _time_table(v, f"{where}.rate_target", c["rate_target"])
        if "feedforward" in c:
            ct.ff = _time_table(v, f"{where}.feedforward", c["feedforward"])
        if "gravity_compensation" in c:
            ct.gravity_compensation = v.boolean(f"{where}.gravity_compensation", c["gravity_compensation"])
    elif typ == "speed":
        given = [k for k in ("target", "target_speed") if k in c]
        if len(given) != 1:
            v.fail(f"{where}.target", "missing key (target in rad/s or target_speed in m/s)" if not given
                   else "give target (rad/s) or target_speed (m/s), not both")
        ct.vref = _time_table(v, f"{where}.{given[0]}", c[given[0]])
        ct.speed_unit = "m/s" if given[0] == "target_speed" else "rad/s"
    else:
        ct.ff = _time_table(v, f"{where}.value", c["value"])
    return ct


def _front_rear(model) -> dict:
    """front / rear: the wheels mounted on the base ahead of / behind its origin (x > 0 / x < 0;
    a wheel at x = 0, a six-wheeler's middle axle, in neither); none when a wheel sits on
    another body."""
    xs = {}
    for b in model.bodies:
        if b.name in model.drive.wheels:
            x = float(sp.sympify(b.origin[0]).xreplace(model.parameters))
            if b.parent != 0:
                return {}
            xs[b.name] = x
    out = {"front": tuple(n for n in model.drive.wheels if xs[n] > 0),
           "rear": tuple(n for n in model.drive.wheels if xs[n] < 0)}
    return {k: v for k, v in out.items() if v}


def wheel_groups(model) -> dict:
    """The model's wheel groups: front, rear (from geometry, when defined) and left, right."""
    g = {**_front_rear(model), "left": model.drive.left, "right": model.drive.right}
    return {k: tuple(v) for k, v in g.items() if v}


STANDARD_GROUPS = ("left", "right", "wheels", "manipulator")   # on every model (manipulator may be empty)


def _names(model) -> tuple:
    """(the model's joint names, its groups: drive.groups() -- a machine without a manipulator
    has an empty one -- and front / rear)."""
    return model.joint_names, {**dict.fromkeys(STANDARD_GROUPS, ()), **model.drive.groups(), **_front_rear(model)}


def _expand(scn, fld: str, name: str, names, groups) -> tuple:
    """A joint or group name -> joint names, else a one-line ScenarioError naming both lists."""
    if name in groups:
        return tuple(groups[name])
    if name in names:
        return (name,)
    raise ScenarioError(f"{scn.path}: {fld}: unknown joint or group {name!r}"
                        f"{did_you_mean(name, list(names) + list(groups))} "
                        f"(joints: {', '.join(names)}; groups: {', '.join(groups)})")


def _table_keys(c: Control):
    """(field, name) for every entry of the control's per-joint tables."""
    for attr in ("kp", "kd", "limit"):
        table = getattr(c, attr)
        key = "gain" if attr == "kd" and c.type == "speed" else attr
        yield from ((key, n) for n in (table if isinstance(table, dict) else ()))


def ignored(scn, model) -> list[str]:
    """The names in per-joint tables that are neither a joint nor a group of the model (numbers
    tuned for another machine, or a typo: with a did-you-mean among its joints), once each."""
    names, groups = _names(model)
    out = {}
    for c in scn.controls:
        for _, n in _table_keys(c):
            if n not in names and n not in groups:
                out.setdefault(n, f"{n}{did_you_mean(n, names)}")
    return list(out.values())


def resolve(scn, model, c: Control, used: dict | None = None) -> tuple:
    """The joint names one control drives on a model; ``used`` (joint -> control field)
    catches a joint driven twice."""
    names, groups = _names(model)
    out = []
    for j in c.joints:
        for n in _expand(scn, f"{c.where}.joints", j, names, groups):
            if used is not None and n in used:
                raise ScenarioError(f"{scn.path}: {c.where}.joints: joint {n!r} is already controlled "
                                    f"by {used[n]}")
            if used is not None:
                used[n] = c.where
            out.append(n)
    for key, n in _table_keys(c):
        if n in names and n not in out:          # a joint of this model that the control does not drive
            raise ScenarioError(f"{scn.path}: {c.where}.{key}.{n}: joint {n!r} is not driven by this "
                                f"control (joints: {', '.join(out)})")
        if groups.get(n) and not set(groups[n]) & set(out):
            raise ScenarioError(f"{scn.path}: {c.where}.{key}.{n}: no joint of group {n!r} is driven by "
                                f"this control (joints: {', '.join(out)})")
    if c.speed_unit == "m/s":
        for n in out:
            if n not in model.drive.wheels:
                raise ScenarioError(f"{scn.path}: {c.where}.target_speed: joint {n!r} is not a wheel "
                                    f"(m/s needs a rim radius; wheels: {', '.join(model.drive.wheels)})")
    return tuple(out)


def load(name_or_path: str) -> Scenario:
    path = find(name_or_path)
    v = Fields(ScenarioError, path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: not valid TOML: {str(exc).splitlines()[0]}") from None
    v.table("", doc, TOP_KEYS, {"duration", "control"})
    s = Scenario(name=path.stem, path=path)
    if "description" in doc:
        s.description = v.string("description", doc["description"])
    s.duration = v.number("duration", doc["duration"], positive=True)
    for k in ("dt", "control_period", "log_rate", "max_penetration"):
        if k in doc:
            setattr(s, k, v.number(k, doc[k], positive=True))
    if "method" in doc:
        s.method = v.choice("method", doc["method"], METHODS)
    if "gravity" in doc:
        s.gravity = v.numbers("gravity", doc["gravity"], 3)
    if "model" in doc:
        m = v.table("model", doc["model"], {"parameters", "contact"})
        for k, t in m.items():
            if not isinstance(t, dict):
                v.fail(f"model.{k}", "expected a table of key = value")
        s.model = m
    if "ground" in doc:
        g = v.table("ground", doc["ground"], GROUND_KEYS)
        z0, sx, sy = (v.number(f"ground.{k}", g.get(k, 0.0)) for k in ("z0", "slope_x", "slope_y"))
        A, bx, by, sig = 0.0, 0.0, 0.0, 1.0
        if "bump" in g:
            b = v.table("ground.bump", g["bump"], BUMP_KEYS, {"height", "x", "sigma"})
            A = v.number("ground.bump.height", b["height"])
            bx = v.number("ground.bump.x", b["x"])
            by = v.number("ground.bump.y", b.get("y", 0.0))
            sig = v.number("ground.bump.sigma", b["sigma"], positive=True)
        s.ground = (z0, sx, sy, A, bx, by, sig)
    if "initial" in doc:
        ini = v.table("initial", doc["initial"], INITIAL_KEYS)
        out = {}
        for k in ("x", "y", "yaw"):
            if k in ini:
                out[k] = v.number(f"initial.{k}", ini[k])
        if "settle" in ini:
            out["settle"] = v.number("initial.settle", ini["settle"], lo=0)
        if "z" in ini:
            out["z"] = "auto" if ini["z"] == "auto" else v.number("initial.z", ini["z"])
        if "joints" in ini:
            js = v.table("initial.joints", ini["joints"], expected="expected a table joint = position")
            out["joints"] = {k: v.number(f"initial.joints.{k}", x) for k, x in js.items()}
        s.initial = out
    ctl = doc["control"]
    if not isinstance(ctl, list):
        v.fail("control", "expected an array of tables [[control]]")
    s.controls = [_control(v, f"control[{i}]", c) for i, c in enumerate(ctl)]
    check_steps(s, v.fail)
    if "disturbance" in doc:
        s.disturbances = parse(doc["disturbance"], v)
        for i, d in enumerate(s.disturbances):      # it is sampled once per control period
            if d.stop - d.start < s.control_period:
                v.fail(f"disturbance[{i}].stop", f"the window must last at least one control period "
                       f"({s.control_period:g} s), got {d.stop - d.start:g} s")
            if d.start >= s.duration:
                v.fail(f"disturbance[{i}].start", f"must be before the end of the run "
                       f"(duration = {s.duration:g} s), got {d.start:g}")
    return s


def check_run_options(duration: float | None, dt: float | None) -> None:
    """--duration and --dt (None: the scenario's), each a positive number of seconds."""
    for option, value in (("--duration", duration), ("--dt", dt)):
        if value is not None:
            Fields(ScenarioError).number(option, value, positive=True)


def check_steps(s: Scenario, fail) -> tuple[int, int]:
    """(integration steps per control period, control periods per log row)."""
    spp = _ratio(s.control_period, s.dt)
    if spp is None:
        fail("dt", f"must divide control_period = {s.control_period!r} s into whole steps, got {s.dt!r}")
    every = _ratio(1.0 / s.log_rate, s.control_period)
    if every is None:
        fail("log_rate", f"the log period 1/{s.log_rate!r} s must be a whole number of control periods "
             f"({s.control_period!r} s)")
    return spp, every
