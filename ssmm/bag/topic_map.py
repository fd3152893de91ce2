"""Topic maps: which topics, message types, field paths, frames and units of a ROS 2 bag
give the columns of a measured log (ssmm/data/logs.py).

A map is a TOML file; ``default_map.toml`` beside this module documents every table and key
and matches what ``ssmm bag export`` writes.  ``load_map(path)`` validates it and raises
``BagError`` with one line naming the file, table and key.
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from derive.validate import Fields

from ..data.log_format import CAT
from .errors import BagError

DEFAULT_MAP = Path(__file__).with_name("default_map.toml")

LOG_JOINTS = CAT.joints          # the built-in model's column suffixes (short names)
LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
EFFORT_UNITS = {"N m": 1.0, "kN m": 1e3}
ACCELERATION_UNITS = {"m/s^2": 1.0, "g": 9.80665}       # standard gravity (ISO 80000-3)
STAMPS = ("header", "receive")
FRAMES = ("body", "world")

_TYPE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*/msg/[A-Z][A-Za-z0-9]*$")
_PATH = re.compile(r"^[a-z_][a-z0-9_]*(\.[a-z_][a-z0-9_]*)*$")


@dataclass(frozen=True)
class Stream:
    """One table of the map: a topic, its message type and the field paths read from it."""
    table: str                        # "pose", "twist", "joints", "imu"
    topic: str
    type: str
    fields: dict                      # role -> dotted field path
    scales: dict = field(default_factory=dict)   # role -> factor to SI
    required: bool = True             # False: a bag without the topic gives a log without these columns


@dataclass(frozen=True)
class TopicMap:
    path: Path
    stamp: str
    rate: float                       # Hz, 0: the faster of the pose and joint topics' median rates
    pose: Stream
    twist: Stream
    twist_frame: str
    joints: Stream
    joint_names: dict                 # log suffix -> name in the message
    imu: Stream | None
    joints_wrapped: bool | None = None   # angles modulo a turn: True unwrap, False refuse, None ("auto") where found
    joint_order: tuple = LOG_JOINTS   # the log's joint column suffixes, model order
    joint_sign: dict = field(default_factory=dict)     # log suffix -> -1 where the robot counts the other way
    joint_offset: dict = field(default_factory=dict)   # log suffix -> offset added to the angle [rad or m]
    base_frame: str = ""              # the model's base frame name (a sensor frame other than it is moved)
    extrinsics: dict = field(default_factory=dict)     # frame -> (parent, xyz, rpy): the map's fixed transforms
    wheels: tuple = ()                # the model's wheels (their loads: /ssmm/wheel_loads/<wheel>, when present)

    def streams(self) -> list[Stream]:
        return [s for s in (self.pose, self.twist, self.joints, self.imu) if s is not None]

    def where(self, table: str, key: str) -> str:
        return f"{self.path}: [{table}] {key}"


class _Table:
    """Reads the keys of one TOML table, each checked (derive/validate.py), and refuses keys
    nobody reads; a key's field is ``[table] key``."""

    def __init__(self, path: Path, name: str, doc: dict, allowed: tuple):
        self.path, self.name, self.doc = path, name, doc
        self.fields = Fields(BagError, path)
        for k in doc:
            self.fields.known(self.field(k), k, allowed)

    def field(self, key) -> str:
        return f"[{self.name}] {key}"

    def fail(self, key, msg):
        self.fields.fail(self.field(key), msg)

    def boolean(self, key, default: bool) -> bool:
        return self.fields.boolean(self.field(key), self.doc.get(key, default))

    def string(self, key, default=None, pattern=None, what="") -> str:
        v = self.doc.get(key, default)
        if v is None:
            self.fail(key, "missing")
        if not isinstance(v, str) or not v:
            self.fail(key, f"expected a non-empty string, got {v!r}")
        if pattern is not None and not pattern.match(v):
            self.fail(key, f"{v!r} is not {what}")
        return v

    def choice(self, key, options, default) -> str:
        return self.fields.choice(self.field(key), self.doc.get(key, default), options)

    def stream(self, roles: tuple, units: dict, topics: dict | None = None) -> Stream:
        """The table's stream; ``type`` and the field paths default to what the bag's topic
        carries (``topics``: topic -> type) and, for the standard messages, to STANDARD."""
        topic = self.string("topic")
        if not topic.startswith("/"):
            self.fail("topic", f"{topic!r} is not a ROS topic name (starts with '/')")
        known = (topics or {}).get(topic)
        typ = self.string("type", known, pattern=_TYPE, what="a ROS 2 message type such as 'nav_msgs/msg/Odometry'")
        defaults = STANDARD.get(typ, {}).get(self.name, {})
        fields = {}
        for r in roles:
            if r not in self.doc and r not in defaults:
                self.fail(r, f"missing (no default field path for {typ}: give one)")
            fields[r] = self.string(r, defaults.get(r), pattern=_PATH,
                                    what="a dotted field path such as 'pose.pose.position'")
        scales = {}
        for key, (table, roles_scaled, default) in units.items():
            unit = self.choice(key, tuple(table), default)
            for r in roles_scaled:
                scales[r] = table[unit]
        return Stream(self.name, topic, typ, fields, scales)


# field paths of the standard messages, per map table: a map names their topics only
STANDARD = {
    "nav_msgs/msg/Odometry": {"pose": {"position": "pose.pose.position", "orientation": "pose.pose.orientation"},
                              "twist": {"angular": "twist.twist.angular", "linear": "twist.twist.linear"}},
    "geometry_msgs/msg/PoseStamped": {"pose": {"position": "pose.position", "orientation": "pose.orientation"}},
    "geometry_msgs/msg/TwistStamped": {"twist": {"angular": "twist.angular", "linear": "twist.linear"}},
    "sensor_msgs/msg/JointState": {"joints": {"names": "name", "position": "position", "velocity": "velocity",
                                              "effort": "effort"}},
    "sensor_msgs/msg/Imu": {"imu": {"specific_force": "linear_acceleration"}},
}


def auto_doc(topics: dict, where: str) -> dict:
    """A map's tables for a bag with one topic of each standard type (topics: topic -> type):
    pose and twist from the one nav_msgs/Odometry (else one PoseStamped and one TwistStamped),
    joints from the one JointState, the IMU from the one Imu (optional)."""
    by_type: dict = {}
    for t, typ in sorted(topics.items()):
        by_type.setdefault(typ, []).append(t)

    def one(typ, table, optional=False):
        found = by_type.get(typ, [])
        if len(found) == 1:
            return found[0]
        if not found and optional:
            return None
        why = "none" if not found else f"{len(found)}: {', '.join(found)}"
        raise BagError(f"{where}: no topic map given and {typ} topics: {why} — name the [{table}] topic in a map "
                       "(`ssmm bag info` prints one to start from)")
    doc: dict = {}
    if "nav_msgs/msg/Odometry" in by_type or "geometry_msgs/msg/PoseStamped" not in by_type:
        odo = one("nav_msgs/msg/Odometry", "pose")
        doc["pose"], doc["twist"] = {"topic": odo}, {"topic": odo}
    else:
        doc["pose"] = {"topic": one("geometry_msgs/msg/PoseStamped", "pose")}
        doc["twist"] = {"topic": one("geometry_msgs/msg/TwistStamped", "twist")}
    doc["joints"] = {"topic": one("sensor_msgs/msg/JointState", "joints")}
    imu = one("sensor_msgs/msg/Imu", "imu", optional=True)
    if imu is not None:
        doc["imu"] = {"topic": imu, "required": False}
    return doc


def map_text(doc: dict) -> str:
    """A map's tables as TOML text (topics and plain values only)."""
    lines = []
    for table, keys in doc.items():
        lines.append(f"[{table}]")
        for k, v in keys.items():
            lines.append(f"{k} = " + ('"' + v + '"' if isinstance(v, str) else str(v).lower()
                                      if isinstance(v, bool) else repr(v)))
        lines.append("")
    return "\n".join(lines)


def load_map(path: Path | str | None = None, model=None, topics: dict | None = None) -> TopicMap:
    """The topic map in `path` (default: the shipped default map, or — given the bag's
    ``topics`` (topic -> type) without the default map's — one made from the bag's standard
    messages, ``auto_doc``), validated against the model's joints (default: the built-in model)."""
    if path is None and topics and not {"/ssmm/odom", "/ssmm/joint_states"} <= set(topics):
        return _parse(Path("(no topic map)"), auto_doc(topics, "(no topic map)"), model, topics)
    path = Path(path) if path is not None else DEFAULT_MAP
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BagError(f"{path}: no such topic map file") from None
    except IsADirectoryError:
        raise BagError(f"{path}: is a folder, expected a topic map file (TOML)") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise BagError(f"{path}: not valid TOML ({str(exc).splitlines()[0]})") from None
    return _parse(path, doc, model, topics)


def _parse(path: Path, doc: dict, model, topics: dict | None) -> TopicMap:
    if model is None:
        from derive.model import load_model  # lazy: the model only for its joint names
        model = load_model()
    from ..sim.log import short  # lazy: the log's column naming
    order = tuple(short(n) for n in model.joint_names)
    default_names = dict(zip(order, model.joint_names))
    tables = ("clock", "pose", "twist", "joints", "imu", "frames", "extrinsics")
    for k, v in doc.items():
        Fields(BagError, path).known(f"[{k}]", k, tables, what="table")
        if not isinstance(v, dict):
            raise BagError(f"{path}: {k}: expected a table [{k}]")
    if "twist" not in doc and "pose" in doc and isinstance(doc["pose"], dict):
        doc = dict(doc, twist={"topic": doc["pose"].get("topic")})     # an Odometry's own twist
    for k in ("pose", "twist", "joints"):
        if k not in doc:
            raise BagError(f"{path}: [{k}]: missing table")

    clock = _Table(path, "clock", doc.get("clock", {}), ("stamp", "rate"))
    stamp = clock.choice("stamp", STAMPS, "header")
    rate = clock.fields.number(clock.field("rate"), clock.doc.get("rate", 0.0), lo=0, unit="Hz")   # 0: the pose topic's

    pose = _Table(path, "pose", doc["pose"], ("topic", "type", "position", "orientation", "length_unit"))
    pose_s = pose.stream(("position", "orientation"), {"length_unit": (LENGTH_UNITS, ("position",), "m")}, topics)

    twist = _Table(path, "twist", doc["twist"],
                   ("topic", "type", "angular", "linear", "frame", "angle_unit", "length_unit"))
    twist_s = twist.stream(("angular", "linear"), {"angle_unit": (ANGLE_UNITS, ("angular",), "rad"),
                                                   "length_unit": (LENGTH_UNITS, ("linear",), "m")}, topics)
    frame = twist.choice("frame", FRAMES, "body")

    joints = _Table(path, "joints", doc["joints"], ("topic", "type", "names", "position", "velocity", "effort",
                                                     "angle_unit", "effort_unit", "wrapped", "map", "sign", "offset"))
    joints_s = joints.stream(("names", "position", "velocity", "effort"),
                             {"angle_unit": (ANGLE_UNITS, ("position", "velocity"), "rad"),
                              "effort_unit": (EFFORT_UNITS, ("effort",), "N m")}, topics)
    wrapped = None if joints.doc.get("wrapped", "auto") == "auto" else joints.boolean("wrapped", False)
    joint_names, sign, offset = _joint_tables(path, joints, order, default_names)

    imu_s = None
    if "imu" in doc:
        imu = _Table(path, "imu", doc["imu"], ("topic", "type", "specific_force", "acceleration_unit", "required"))
        imu_s = imu.stream(("specific_force",),
                           {"acceleration_unit": (ACCELERATION_UNITS, ("specific_force",), "m/s^2")}, topics)
        required = imu.boolean("required", True)
        imu_s = replace(imu_s, required=required)
    frames = _Table(path, "frames", doc.get("frames", {}), ("base",))
    base = frames.string("base", model.bodies[0].name)
    extrinsics = _extrinsics(path, doc.get("extrinsics", {}))
    return TopicMap(path, stamp, float(rate), pose_s, twist_s, frame, joints_s, joint_names, imu_s, wrapped,
                    order, sign, offset, base, extrinsics, tuple(model.drive.wheels))


def _joint_tables(path: Path, joints: _Table, order: tuple, default_names: dict):
    """[joints.map] (log joint -> name in the message; default: the model's joint name),
    [joints.sign] (+1 | -1) and [joints.offset] [rad or m]: keys are the model's joints
    (their log column suffixes)."""
    tables = {}
    suffix = {n: j for j, n in default_names.items()}           # a key may be the joint's full name too
    for key in ("map", "sign", "offset"):
        t = joints.doc.get(key, {})
        if not isinstance(t, dict):
            joints.fail(key, f"expected a table [joints.{key}] (log joint -> value)")
        t = {suffix.get(k, k): v for k, v in t.items()}
        tables[key] = _Table(path, f"joints.{key}", t, order)
    jm = tables["map"]
    joint_names = {j: jm.string(j) if j in jm.doc else default_names[j] for j in order}
    seen = {}
    for j, n in joint_names.items():
        if n in seen:
            jm.fail(j, f"joint name {n!r} is also given to {seen[n]!r}")
        seen[n] = j
    sign = {}
    for j, v in tables["sign"].doc.items():
        if v not in (1, -1) or isinstance(v, bool):
            tables["sign"].fail(j, f"expected 1 or -1, got {v!r}")
        sign[j] = float(v)
    offset = {j: tables["offset"].fields.number(tables["offset"].field(j), v) for j, v in tables["offset"].doc.items()}
    return joint_names, sign, offset


def _extrinsics(path: Path, doc) -> dict:
    """[extrinsics.<frame>] parent = "base_link", xyz = [...], rpy = [...]: a sensor frame's
    fixed pose in another frame (where the bag has no /tf_static)."""
    out = {}
    for frame, t in doc.items():
        if not isinstance(t, dict):
            raise BagError(f"{path}: [extrinsics.{frame}]: expected a table")
        tab = _Table(path, f"extrinsics.{frame}", t, ("parent", "xyz", "rpy"))
        parent = tab.string("parent")
        vec = {}
        for k in ("xyz", "rpy"):
            v = t.get(k, [0.0, 0.0, 0.0])
            if not (isinstance(v, list) and len(v) == 3):
                tab.fail(k, f"expected a list of 3 numbers, got {v!r}")
            vec[k] = tuple(tab.fields.number(tab.field(f"{k}[{i}]"), x) for i, x in enumerate(v))
        out[frame] = (parent, vec["xyz"], vec["rpy"])
    return out
