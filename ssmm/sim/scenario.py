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
    arm = 0.0                # rad, arm angle (q6 > 0 lowers the tip)
    settle = 0.5             # s of damped settling before t = 0 (0: start as given)

    [[control]]              # one per joint or group; joints without one get no torque
    joints = ["arm"]         # names (wheel_fl, ..., arm) or groups: left, right, wheels
    type = "pd"              # tau = kp (target - q) + kd (rate_target - dq) [+ gravity torque] [+ feedforward]
    kp = 2.0e5
    kd = 5.0e4
    target = 0.0             # a number or a table { t = [...], value = [...] } (piecewise linear)
    gravity_compensation = true
    limit = 1.0e5            # |tau| <= limit (optional)

    [[control]]
    joints = ["wheels"]
    type = "speed"           # tau = gain (target - dq), target in rad/s
    gain = 2000.0
    target = { t = [0, 1, 10], value = [0, 4.4, 4.4] }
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

Every problem raises ``ScenarioError`` with one line ``<file>: <field>: <problem>``.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from derive.ground import FLAT
from derive.model import ROOT

from derive.validate import Fields

from .disturbance import parse
from .errors import ScenarioError
from .integrate import Program, as_table

SCENARIOS = ROOT / "scenarios"
JOINT_NAMES = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr", "arm")
GROUPS = {"left": ("wheel_fl", "wheel_rl"), "right": ("wheel_fr", "wheel_rr"),
          "wheels": ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"),
          "front": ("wheel_fl", "wheel_fr"), "rear": ("wheel_rl", "wheel_rr")}
TOP_KEYS = {"description", "duration", "dt", "method", "control_period", "log_rate", "max_penetration",
            "gravity", "model", "ground", "initial", "control", "disturbance"}
GROUND_KEYS = {"z0", "slope_x", "slope_y", "bump"}
BUMP_KEYS = {"height", "x", "y", "sigma"}
INITIAL_KEYS = {"x", "y", "yaw", "z", "arm", "settle"}
CONTROL_KEYS = {
    "pd": ({"joints", "type", "kp", "kd", "target", "rate_target", "gravity_compensation", "limit",
            "feedforward"}, {"kp", "target"}),
    "speed": ({"joints", "type", "gain", "target", "limit"}, {"gain", "target"}),
    "torque": ({"joints", "type", "value", "limit"}, {"value"}),
}
METHODS = ("euler", "rk4", "implicit")


@dataclass
class Control:
    joints: tuple
    type: str
    kp: float = 0.0
    kd: float = 0.0
    limit: float = 0.0
    gravity_compensation: bool = False
    ff: tuple | None = None        # (t, value) tables or None
    qref: tuple | None = None
    vref: tuple | None = None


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

    def program(self, ntau: int = 5, joint_names=JOINT_NAMES):
        """The control program (integrate.Program) of this scenario."""
        p = Program(ntau)
        for c in self.controls:
            for jn in c.joints:
                p.set(list(joint_names).index(jn), kp=c.kp, kd=c.kd, limit=c.limit,
                      gravity_compensation=1.0 if c.gravity_compensation else 0.0,
                      ff=c.ff, qref=c.qref, vref=c.vref)
        return p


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
        for k in ("x", "y", "yaw", "arm"):
            if k in ini:
                out[k] = v.number(f"initial.{k}", ini[k])
        if "settle" in ini:
            out["settle"] = v.number("initial.settle", ini["settle"], lo=0)
        if "z" in ini:
            out["z"] = "auto" if ini["z"] == "auto" else v.number("initial.z", ini["z"])
        s.initial = out
    ctl = doc["control"]
    if not isinstance(ctl, list):
        v.fail("control", "expected an array of tables [[control]]")
    used = {}
    for i, c in enumerate(ctl):
        where = f"control[{i}]"
        typ = v.choice(f"{where}.type", v.table(where, c).get("type"), CONTROL_KEYS)
        allowed, required = CONTROL_KEYS[typ]
        v.table(where, c, allowed, required | {"joints"})
        js = c["joints"]
        if isinstance(js, str):
            js = [js]
        if not isinstance(js, list) or not js:
            v.fail(f"{where}.joints", "expected a non-empty list of joint names or groups")
        joints = []
        for j in js:
            names = None if not isinstance(j, str) else GROUPS.get(j, (j,) if j in JOINT_NAMES else None)
            if names is None:
                v.fail(f"{where}.joints", f"unknown joint or group {j!r} "
                       f"(joints: {', '.join(JOINT_NAMES)}; groups: {', '.join(GROUPS)})")
            for n in names:
                if n in used:
                    v.fail(f"{where}.joints", f"joint {n!r} is already controlled by control[{used[n]}]")
                used[n] = i
                joints.append(n)
        ct = Control(joints=tuple(joints), type=typ)
        if "limit" in c:
            ct.limit = v.number(f"{where}.limit", c["limit"], positive=True)
        if typ == "pd":
            ct.kp = v.number(f"{where}.kp", c["kp"], lo=0)
            ct.kd = v.number(f"{where}.kd", c.get("kd", 0.0), lo=0)
            ct.qref = _time_table(v, f"{where}.target", c["target"])
            if "rate_target" in c:
                ct.vref = _time_table(v, f"{where}.rate_target", c["rate_target"])
            if "feedforward" in c:
                ct.ff = _time_table(v, f"{where}.feedforward", c["feedforward"])
            ct.gravity_compensation = v.boolean(f"{where}.gravity_compensation", c.get("gravity_compensation", False))
        elif typ == "speed":
            ct.kd = v.number(f"{where}.gain", c["gain"], positive=True)
            ct.vref = _time_table(v, f"{where}.target", c["target"])
        else:
            ct.ff = _time_table(v, f"{where}.value", c["value"])
        s.controls.append(ct)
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
