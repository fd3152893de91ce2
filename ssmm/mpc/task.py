"""The NMPC task: a path to follow, a bucket to raise, limits to respect.

A task is a TOML file (ssmm/mpc/scenarios/<name>.toml, or a path) with the
tables below; every key has a default (the default task), every problem is a
``TaskError`` whose one-line message names the key.

    [task]      duration, payload [kg], model (the machine the task is written for: a model
                file, or a name under models/ such as "examples/loader_telescopic"; used
                unless ``--model`` names another; "": the built-in CAT 262C)
    [path]      speed (at most limits.max_speed), accel, straight [m], radius [m] (>0 left,
                <0 right; 0 only with arc = 0: straight on), arc [rad]
    [arm]       joint (the lead manipulator joint; "": the model's first), start, target
                [rad or m], t_start, t_raise [s] (the timing of every joint's ramp)
    [joints.<name>]  any manipulator joint: start, target (default: start), min, max, rate,
                torque (default: the model's joint limits; ssmm/mpc/layout.py)
    [end_effector]   frame (a body or frame of the model), target = [x, y, z] (F1, m; default:
                the frame where the joints' start puts it): the frame's position is tracked
    [limits]    wheel_torque, arm_torque [N m], arm_min, arm_max [rad], arm_rate [rad/s] (the
                lead joint's, where the model gives none), load_margin [N], traction [-]
                (|tau / r| <= traction * f_n)
    [mpc]       horizon (steps), dt [s], solver, max_iter, disturbance_gain (0: no estimator),
                terrain ("known": the model has the plant's ground | "flat")
    [weights]   position, heading, speed, arm, arm_rate (every manipulator joint), end_effector,
                pitch_rate, roll_rate, torque, torque_change
    [plant]     kind ("file": the model file's own contact, default | "rim" | "points": that
                wheel contact instead | "model": the control model itself, a check), dt [s] (plant step),
                contact_damping [N s/m^1.5] (0: the model file's D), slope_x, slope_y [-],
                model (a model file, or the name of one in models/, that the plant simulates
                instead of the controller's: a model mismatch; "": the controller's)

The reference is time-parameterised: the F1 origin should be at the path point
s(t) (speed ramp with the given acceleration), heading along the path, each
manipulator joint (and the end-effector frame) along a smooth (cosine) ramp from
start to target.  ``Task.reference`` is the part the task alone gives (the path and
the lead joint); ssmm/mpc/layout.py binds it to a model.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from derive.ground import FLAT, ground_vector
from derive.errors import InputError
from derive.model import BUILTIN_MODELS, ModelError, load_model
from derive.validate import Fields

HERE = Path(__file__).resolve().parent
SCENARIOS = HERE / "scenarios"
SOLVERS = ("fatrop", "ipopt", "rti", "sqp")
PLANTS = ("file", "rim", "points", "model")
TERRAINS = ("known", "flat")


class TaskError(InputError):
    """Bad task input: one line naming the key (exit status 2 on the CLI)."""


@dataclass(frozen=True)
class Path2D:
    speed: float = 1.0
    accel: float = 0.5
    straight: float = 2.0
    radius: float = 15.0
    arc: float = 0.6


@dataclass(frozen=True)
class ArmRef:
    joint: str = ""           # the lead manipulator joint ("": the model's first)
    start: float = 0.30
    target: float = -0.50
    t_start: float = 1.0
    t_raise: float = 4.0


@dataclass(frozen=True)
class Limits:
    wheel_torque: float = 3000.0
    arm_torque: float = 60000.0
    arm_min: float = -0.90
    arm_max: float = 0.38
    arm_rate: float = 0.5
    load_margin: float = 800.0
    traction: float = 0.6
    max_speed: float = 3.0


@dataclass(frozen=True)
class JointRef:
    """[joints.<name>]: one manipulator joint's reference and limits; None: not given
    (ssmm/mpc/layout.py resolves it from [arm] / [limits] and the model)."""
    start: float | None = None
    target: float | None = None
    min: float | None = None
    max: float | None = None
    rate: float | None = None
    torque: float | None = None


@dataclass(frozen=True)
class JointSpec:
    """One manipulator joint's reference and limits, resolved (ssmm/mpc/layout.py's module docstring:
    from the task, else the model)."""
    name: str
    unit: str                  # "rad" or "m"
    table: str                 # the task table its reference comes from: "arm" or "joints.<name>"
    start: float
    target: float
    lower: float               # -inf / inf: no position bound
    upper: float
    rate: float                # inf: no rate bound
    torque: float
    rate_key: str = "limits.arm_rate"   # where the rate limit comes from (messages)


@dataclass(frozen=True)
class EndEffector:
    """[end_effector]: the frame whose position (in F1) the reference moves to ``target``."""
    frame: str = ""           # "": no end-effector reference
    target: tuple = ()        # (x, y, z) in F1 [m]; (): where the joints' start puts the frame


@dataclass(frozen=True)
class MPCOptions:
    horizon: int = 25
    dt: float = 0.04
    solver: str = "sqp"
    max_iter: int = 2
    disturbance_gain: float = 0.1    # offset-free MPC: estimator gain in [0, 1] (0: off; ssmm/mpc/estimator.py)
    terrain: str = "known"     # "known": the controller's model has the plant's ground; "flat": it assumes flat


@dataclass(frozen=True)
class Weights:
    position: float = 20.0
    heading: float = 10.0
    speed: float = 2.0
    arm: float = 20.0
    arm_rate: float = 1.0
    end_effector: float = 20.0
    pitch_rate: float = 20.0
    roll_rate: float = 5.0
    torque: float = 0.01
    torque_change: float = 0.5
    terminal: float = 5.0


@dataclass(frozen=True)
class PlantOptions:
    kind: str = "file"
    dt: float = 0.0            # plant step; 0: the plant's default
    contact_damping: float = 0.0   # D of the plant's contact [N s/m^1.5]; 0: the model file's (paper: 1e3)
    slope_x: float = 0.0       # the plant's ground: a plane z = slope_x x + slope_y y (derive/ground.py)
    slope_y: float = 0.0
    model: str = ""            # the plant's model file (path or a name in models/); "": the controller's

    def model_file(self) -> Path | None:
        """The plant's own model file (None: the controller's); a name without a suffix is one under models/."""
        return model_path(self.model)


def model_path(name: str) -> Path | None:
    """A task's model file: None for "", a name without a suffix under models/
    ("examples/six_wheel"), else the path itself."""
    if not name:
        return None
    p = Path(name)
    return BUILTIN_MODELS / f"{name}.toml" if not p.suffix and not p.is_absolute() else p


@dataclass(frozen=True)
class TaskTable:
    """The [task] table of a task file."""
    description: str = ""
    duration: float = 10.0
    payload: float = 500.0
    model: str = ""


@dataclass(frozen=True)
class Task:
    name: str = "default"
    duration: float = TaskTable.duration
    payload: float = TaskTable.payload
    model: str = TaskTable.model      # the machine the task is written for ("": the built-in)
    path: Path2D = field(default_factory=Path2D)
    arm: ArmRef = field(default_factory=ArmRef)
    limits: Limits = field(default_factory=Limits)
    mpc: MPCOptions = field(default_factory=MPCOptions)
    weights: Weights = field(default_factory=Weights)
    plant: PlantOptions = field(default_factory=PlantOptions)
    joints: tuple = ()        # (name, JointRef) per [joints.<name>] table
    end_effector: EndEffector = field(default_factory=EndEffector)

    # --- the reference -----------------------------------------------------------
    def arc_length(self, t):
        """s(t): ramp up with `accel` to `speed`."""
        t = np.asarray(t, dtype=float)
        v, a = self.path.speed, self.path.accel
        t1 = v / a if a > 0 else 0.0
        return np.where(t < t1, 0.5 * a * t * t, 0.5 * a * t1 * t1 + v * (t - t1))

    def speed_ref(self, t):
        t = np.asarray(t, dtype=float)
        v, a = self.path.speed, self.path.accel
        return np.minimum(a * t, v) if a > 0 else np.full_like(t, v)

    def path_point(self, s):
        """(x, y, heading) of the path at arc length s (straight, then an arc;
        beyond the arc the path goes straight on)."""
        s = np.asarray(s, dtype=float)
        P = self.path
        L1 = P.straight
        R = P.radius
        L2 = abs(R) * P.arc
        s1 = np.clip(s - L1, 0.0, L2)
        phi = np.sign(R) * s1 / abs(R) if R != 0 else 0 * s1
        xa = np.where(s < L1, s, L1 + R * np.sin(phi))
        ya = np.where(s < L1, 0.0, R * (1 - np.cos(phi)))
        s3 = np.maximum(s - L1 - L2, 0.0)
        return xa + s3 * np.cos(phi), ya + s3 * np.sin(phi), phi

    def ramp(self, t):
        """The share of the manipulator's move done at the times t: a cosine ramp from 0 to 1
        over [arm.t_start, arm.t_start + arm.t_raise]."""
        t = np.asarray(t, dtype=float)
        A = self.arm
        u = np.clip((t - A.t_start) / A.t_raise, 0.0, 1.0) if A.t_raise > 0 else (t >= A.t_start) * 1.0
        return (1 - np.cos(np.pi * u)) / 2

    def arm_ref(self, t):
        """The lead joint's reference at the times t."""
        return self.arm.start + (self.arm.target - self.arm.start) * self.ramp(t)

    def reference(self, t):
        """Rows [x, y, cos ψ, sin ψ, v, q of the lead manipulator joint] at the times t (n, 6)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        x, y, psi = self.path_point(self.arc_length(t))
        return np.stack([x, y, np.cos(psi), np.sin(psi), self.speed_ref(t), self.arm_ref(t)], axis=1)

    def ground(self) -> np.ndarray:
        """The plant's ground (derive/ground.py parameters)."""
        return np.array(ground_vector(slope_x=self.plant.slope_x, slope_y=self.plant.slope_y))

    def model_file(self) -> Path | None:
        """The task's own model file (None: the built-in)."""
        return model_path(self.model)

    def model_ground(self) -> np.ndarray:
        """The ground the controller's model assumes."""
        return self.ground() if self.mpc.terrain == "known" else np.array(FLAT, dtype=float)

    def reference_problems(self, joints) -> list[str]:
        """Why the reference cannot be met within the limits (empty: it can, as far
        as kinematics tell; the load check is in ssmm.mpc.controller).  joints: the
        manipulator's resolved references and limits from the model (ssmm/mpc/layout.py
        ``bind``: JointSpec)."""
        L = self.limits
        out = [p for j in joints for p in self._joint_problems(j)]
        if self.path.speed > L.max_speed:
            out.append(f"path.speed = {self.path.speed:g} m/s exceeds limits.max_speed = {L.max_speed:g} m/s")
        return out

    def _joint_problems(self, j) -> list[str]:
        """A joint's reference outside its position limits, or faster than its rate limit."""
        out, u = [], j.unit
        for key, q in ((f"{j.table}.start", j.start), (f"{j.table}.target", j.target)):
            if not j.lower <= q <= j.upper:
                out.append(f"{key} = {q:g} {u} is outside the {j.name} limits [{j.lower:g}, {j.upper:g}] {u}")
        if self.arm.t_raise > 0:
            rate = abs(j.target - j.start) * math.pi / (2 * self.arm.t_raise)
            if rate > j.rate:
                out.append(f"the {j.name} reference needs {rate:.3g} {u}/s > {j.rate_key} = {j.rate:g} {u}/s "
                           "(raise it more slowly: arm.t_raise)")
        return out


def _table(v: Fields, doc: dict, key: str, cls):
    """The table ``key`` of a task file as a ``cls``: each value of the type of its default."""
    raw = v.table(key, doc.get(key, {}), {f.name for f in fields(cls)})
    defaults, vals = cls(), {}
    for k, x in raw.items():
        default, fld = getattr(defaults, k), f"{key}.{k}"
        if isinstance(default, str):
            vals[k] = v.string(fld, x)
        elif isinstance(default, int) and not isinstance(default, bool):
            vals[k] = v.integer(fld, x)
        else:
            vals[k] = v.number(fld, x)
    return cls(**vals)


def validate(task: Task, where: str = "task") -> Task:
    v = Fields(TaskError, where)
    v.number("task.duration", task.duration, positive=True, hi=3600, unit="s")     # as --duration
    v.number("task.payload", task.payload, lo=0)
    for k in ("speed", "accel", "straight", "arc"):
        v.number(f"path.{k}", getattr(task.path, k), lo=0)
    if task.path.radius != 0 and abs(task.path.radius) < 1.0:
        v.fail("path.radius", f"must be 0 (no arc) or at least 1 m in magnitude, got {task.path.radius:g}")
    if task.path.radius == 0 and task.path.arc > 0:
        v.fail("path.radius", f"is 0 (no arc) but path.arc = {task.path.arc:g} rad: an arc needs a radius of "
                              "at least 1 m in magnitude (or set path.arc = 0 for a straight path)")
    for k in ("t_start", "t_raise"):
        v.number(f"arm.{k}", getattr(task.arm, k), lo=0)
    for name, j in task.joints:
        _validate_joint(v, f"joints.{name}", j)
    L = task.limits
    for k in ("wheel_torque", "arm_torque", "arm_rate", "traction", "max_speed"):
        v.number(f"limits.{k}", getattr(L, k), positive=True)
    v.number("limits.load_margin", L.load_margin, lo=0)
    if task.path.speed > L.max_speed:
        v.fail("path.speed", f"{task.path.speed:g} m/s is above the task's own limits.max_speed = {L.max_speed:g} m/s")
    if not L.arm_min < L.arm_max:
        v.fail("limits.arm_min", f"must be below limits.arm_max ({L.arm_min:g} >= {L.arm_max:g})")
    M = task.mpc
    v.integer("mpc.horizon", M.horizon, lo=2, hi=200)
    v.number("mpc.dt", M.dt, lo=0.005, hi=0.2, unit="s")
    v.choice("mpc.solver", M.solver, SOLVERS)
    v.integer("mpc.max_iter", M.max_iter, lo=1, hi=1000)
    v.number("mpc.disturbance_gain", M.disturbance_gain, lo=0, hi=1)
    v.choice("mpc.terrain", M.terrain, TERRAINS)
    for f in fields(Weights):
        v.number(f"weights.{f.name}", getattr(task.weights, f.name), lo=0)
    v.choice("plant.kind", task.plant.kind, PLANTS)
    v.number("plant.dt", task.plant.dt, lo=0)
    for k in ("slope_x", "slope_y"):
        if abs(getattr(task.plant, k)) > 0.5:
            v.fail(f"plant.{k}", f"must be within ±0.5, got {getattr(task.plant, k):g}")
    v.number("plant.contact_damping", task.plant.contact_damping, lo=0)
    for key, path in (("task.model", task.model_file()), ("plant.model", task.plant.model_file())):
        _check_model_file(v, key, path)
    return task


def _check_model_file(v: Fields, key: str, path: Path | None):
    """A model file a task names exists and loads."""
    if path is None:
        return
    if not path.is_file():
        v.fail(key, f"no such model file: {path}")
    try:
        load_model(path)
    except ModelError as exc:
        v.fail(key, f"the model file is invalid: {exc}")


def _validate_joint(v: Fields, key: str, j: JointRef):
    """[joints.<name>]: min below max, rate and torque positive (where given)."""
    for k in ("rate", "torque"):
        if getattr(j, k) is not None:
            v.number(f"{key}.{k}", getattr(j, k), positive=True)
    if j.min is not None and j.max is not None and not j.min < j.max:
        v.fail(f"{key}.min", f"must be below {key}.max ({j.min:g} >= {j.max:g})")


def _joint_tables(v: Fields, doc: dict) -> tuple:
    """The [joints.<name>] tables: ((name, JointRef), ...) in file order."""
    raw = v.table("joints", doc.get("joints", {}), what="joint", expected="expected tables [joints.<name>]")
    out = []
    for name, spec in raw.items():
        key = f"joints.{name}"
        spec = v.table(key, spec, {f.name for f in fields(JointRef)}, expected="expected a table")
        out.append((name, JointRef(**{k: v.number(f"{key}.{k}", x) for k, x in spec.items()})))
    return tuple(out)


def _end_effector(v: Fields, doc: dict) -> EndEffector:
    """The [end_effector] table: a frame name and an optional target [x, y, z] (F1, m)."""
    raw = v.table("end_effector", doc.get("end_effector", {}), {"frame", "target"})
    if "target" in raw and "frame" not in raw:
        v.fail("end_effector.frame", "missing key (the target is the position of a frame)")
    frame = v.string("end_effector.frame", raw["frame"]) if "frame" in raw else ""
    if "frame" in raw and not frame:
        v.fail("end_effector.frame", "must name a body or frame of the model")
    target = v.numbers("end_effector.target", raw["target"], 3) if "target" in raw else ()
    return EndEffector(frame, target)


def _model_name(path: Path) -> str | None:
    """The ``name`` a model file gives its machine (None: unreadable, or none)."""
    try:
        name = tomllib.loads(path.read_text(encoding="utf-8")).get("name")
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return None
    return name if isinstance(name, str) else None


def task_for_model(model_file) -> str:
    """The task to run for a machine when none is named: the first task (by name) of
    ssmm/mpc/scenarios/ written for that model file ([task] model) or for a machine of the same
    name (a copy of the file), else ``default``."""
    if model_file is None:
        return "default"
    want, want_name = Path(model_file).resolve(), _model_name(Path(model_file))
    for p in sorted(SCENARIOS.glob("*.toml")):
        try:
            name = tomllib.loads(p.read_text(encoding="utf-8")).get("task", {}).get("model", "")
        except (tomllib.TOMLDecodeError, UnicodeDecodeError, AttributeError):
            continue
        if not isinstance(name, str) or not name:
            continue
        mine = model_path(name).resolve()
        if mine == want or (want_name is not None and _model_name(mine) == want_name):
            return p.stem
    return "default"


def load_task(name_or_path: str | None = None) -> Task:
    """A task by name (ssmm/mpc/scenarios/<name>.toml), by path, or the default."""
    if name_or_path is None:
        name_or_path = "default"
    p = Path(name_or_path)
    if not p.suffix:
        p = SCENARIOS / f"{name_or_path}.toml"
    if not p.is_file():
        known = ", ".join(sorted(x.stem for x in SCENARIOS.glob("*.toml")))
        raise TaskError(f"{name_or_path}: no such MPC scenario (known: {known})")
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise TaskError(f"{p}: not valid TOML: {str(exc).splitlines()[0]}") from None
    if not doc:
        raise TaskError(f"{p}: empty task file (expected tables such as [task], [path], [mpc]; "
                        f"see {SCENARIOS.name}/default.toml)")
    v = Fields(TaskError, p)
    v.table("", doc, {"task", "path", "arm", "limits", "mpc", "weights", "plant", "joints", "end_effector"},
            what="table")
    top = _table(v, doc, "task", TaskTable)
    task = replace(Task(), name=p.stem, duration=top.duration, payload=top.payload, model=top.model,
                   path=_table(v, doc, "path", Path2D), arm=_table(v, doc, "arm", ArmRef),
                   limits=_table(v, doc, "limits", Limits), mpc=_table(v, doc, "mpc", MPCOptions),
                   weights=_table(v, doc, "weights", Weights), plant=_table(v, doc, "plant", PlantOptions),
                   joints=_joint_tables(v, doc), end_effector=_end_effector(v, doc))
    return validate(task, str(p))
