"""Read the streams a topic map names from a ROS 2 bag (folder, .mcap or .db3 file).

``read_streams(path, tmap)`` -> {table: Samples}: per map table (pose, twist, joints, imu)
the stamps (integer ns, from the map's clock) and the record times of its topic's messages,
and per field role an (N, k) array in SI units (the map's unit factors applied).  Any
problem is a ``BagError`` naming the bag, the topic, the message and the map field: a
missing topic, a topic of another message type, a field path the type lacks, a joint the
messages do not name, stamps that do not increase, a bag without messages, a file that
cannot be read (truncated or damaged).  Messages are decoded with the bag's own type
definitions (rosbags), so a bag of any tool and distribution reads.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..data.log_format import QUAT_TOL
from .cdr import Batch, Unsupported
from .errors import BagError
from .messages import typestore
from .topic_map import Stream, TopicMap

BAG_SUFFIXES = (".mcap", ".db3")
META_KEY = "ssmm.meta"          # the custom_data key under which `ssmm bag export` stores the log metadata
START_KEY = "ssmm.start"        # ... and the ns its stamps start from (the log's t = stamp - start)
VECTOR = ("x", "y", "z")
QUATERNION = ("x", "y", "z", "w")          # ROS order (geometry_msgs/Quaternion)


def is_bag(path: Path | str) -> bool:
    p = Path(path)
    return (p.is_dir() and (p / "metadata.yaml").is_file()) or p.suffix in BAG_SUFFIXES


@dataclass
class Samples:
    topic: str
    stamp: np.ndarray                      # int64 ns, the map's clock
    receive: np.ndarray                    # int64 ns, the bag's record time
    header: np.ndarray | None              # int64 ns, header.stamp where the type has one
    values: dict = field(default_factory=dict)   # role -> (N, k) float
    frame: str = ""                        # header.frame_id of the first message ("" without a header)
    child_frame: str = ""                  # child_frame_id (nav_msgs/Odometry), else ""
    unwrapped: tuple = ()                  # joints whose wrapped angles were unwrapped (wrapped = "auto")

    @property
    def data_frame(self) -> str:
        """The frame the data are given in: the child frame of an odometry (its pose and its
        body twist, REP-105), else the header's frame."""
        return self.child_frame or self.frame


TF_TYPE = "tf2_msgs/msg/TFMessage"
TF_STATIC = "/tf_static"


def _custom_data(path: Path) -> dict:
    meta_file = path / "metadata.yaml"
    if not meta_file.is_file():
        return {}
    from ruamel.yaml import YAML  # lazy: YAML only for a bag's metadata
    try:
        doc = YAML(typ="safe").load(meta_file.read_text(encoding="utf-8"))
        return dict((doc.get("rosbag2_bagfile_information") or {}).get("custom_data") or {})
    except Exception as exc:    # the YAML is damaged
        raise BagError(f"{meta_file}: cannot read the bag's metadata ({exc.__class__.__name__})") from None


def bag_start(path: Path) -> int | None:
    """The ns from which ``ssmm bag export`` stamped the log's time (custom_data), if known."""
    v = _custom_data(path).get(START_KEY) if Path(path).is_dir() else None
    try:
        return int(v) if v is not None else None
    except (TypeError, ValueError):
        raise BagError(f"{path / 'metadata.yaml'}: custom_data {START_KEY}: expected an integer, got {v!r}") from None


def bag_meta(path: Path) -> dict:
    """The log metadata ``ssmm bag export`` stored in the bag folder's custom_data, if any."""
    meta_file = path / "metadata.yaml"
    custom = _custom_data(path)
    try:
        meta = json.loads(custom[META_KEY]) if META_KEY in custom else {}
    except Exception as exc:    # the YAML or JSON is damaged
        raise BagError(f"{meta_file}: cannot read the bag's metadata ({exc.__class__.__name__})") from None
    if not isinstance(meta, dict):
        raise BagError(f"{meta_file}: custom_data {META_KEY}: expected a JSON object")
    return meta


def _resolve(msg, path: str):
    obj = msg
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def _fields_of(obj) -> list[str]:
    return [f for f in getattr(obj, "__dataclass_fields__", {}) if not f.startswith("__")]


def _check_path(tmap: TopicMap, s: Stream, role: str, msg):
    obj = msg
    for part in s.fields[role].split("."):
        if not hasattr(obj, part) or part.startswith("__"):
            have = ", ".join(_fields_of(obj)) or "none"
            raise BagError(f"{tmap.where(s.table, role)}: {s.fields[role]!r} is not a field path of {s.type} "
                           f"(no {part!r}; fields there: {have})")
        obj = getattr(obj, part)
    want = {"position": VECTOR, "linear": VECTOR, "angular": VECTOR, "specific_force": VECTOR,
            "orientation": QUATERNION}.get(role) if s.table != "joints" else None
    if want and not all(hasattr(obj, c) for c in want):
        raise BagError(f"{tmap.where(s.table, role)}: {s.fields[role]!r} of {s.type} has no fields "
                       f"{', '.join(want)}")


WHEEL_LOADS = "/ssmm/wheel_loads/"      # + wheel name: geometry_msgs/WrenchStamped, force.z = normal force
WRENCH = "geometry_msgs/msg/WrenchStamped"


def read_streams(path: Path | str, tmap: TopicMap, tf: list | None = None,
                 loads: dict | None = None) -> tuple[dict, dict]:
    """({table: Samples}, log metadata stored in the bag); ``tf``, a list, receives the bag's
    static transforms (/tf_static: (parent, child, xyz, quaternion xyzw) each); ``loads``, a
    dict, the wheel loads ``ssmm bag export`` writes (wheel -> (stamps ns, normal force))."""
    from rosbags.highlevel import AnyReader  # lazy: rosbags only when a bag is read

    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if not is_bag(path):
        raise BagError(f"{path}: not a ROS 2 bag (a folder with metadata.yaml, a .mcap or a .db3 file)")
    meta = bag_meta(path) if path.is_dir() else {}
    try:
        reader = AnyReader([path], default_typestore=typestore())
        reader.open()
    except Exception as exc:            # rosbags' reader and storage errors, damaged files
        raise BagError(f"{path}: cannot read the bag ({_why(exc)}); truncated or damaged?") from None
    try:
        out = _read(path, reader, tmap)
        if tf is not None:
            tf.extend(_static_transforms(reader))
        if loads is not None:
            loads.update(_wheel_loads(reader, tmap))
        return out, meta
    finally:
        reader.close()


def _static_transforms(reader) -> list:
    """Every transform on /tf_static: (parent, child, xyz, quaternion xyzw)."""
    conns = [c for c in reader.connections if c.topic == TF_STATIC and c.msgtype == TF_TYPE]
    out = []
    if not conns:                       # (an empty list would read every connection)
        return out
    for conn, _, data in reader.messages(connections=conns):
        for t in reader.deserialize(data, TF_TYPE).transforms:
            tr, rot = t.transform.translation, t.transform.rotation
            out.append((t.header.frame_id, t.child_frame_id, (tr.x, tr.y, tr.z), (rot.x, rot.y, rot.z, rot.w)))
    return out


def _wheel_loads(reader, tmap: TopicMap) -> dict:
    """wheel -> (header stamps ns, force.z) of the /ssmm/wheel_loads/<wheel> topics present."""
    out = {}
    for c in reader.connections:
        w = c.topic[len(WHEEL_LOADS):] if c.topic.startswith(WHEEL_LOADS) else None
        if w not in tmap.wheels or c.msgtype != WRENCH:
            continue
        ts, fz = [], []
        for _, _, data in reader.messages(connections=[c]):
            m = reader.deserialize(data, WRENCH)
            ts.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
            fz.append(m.wrench.force.z)
        out[w] = (np.array(ts, dtype=np.int64), np.array(fz, dtype=float))
    return out


def topics(path: Path | str) -> dict:
    """topic -> (message type, message count, rate [Hz] from the record times) of a bag."""
    from rosbags.highlevel import AnyReader  # lazy: rosbags only when a bag is read
    path = Path(path)
    if not is_bag(path):
        raise BagError(f"{path}: not a ROS 2 bag (a folder with metadata.yaml, a .mcap or a .db3 file)")
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            out = {}
            for c in reader.connections:
                stamps = np.array([ts for _, ts, _ in reader.messages(connections=[c])], dtype=np.int64)
                rate = float(1e9 / np.median(np.diff(stamps))) if len(stamps) > 1 else 0.0
                out[c.topic] = (c.msgtype, int(len(stamps)), rate)
            return out
    except BagError:
        raise
    except Exception as exc:            # rosbags' reader and storage errors, damaged files
        raise BagError(f"{path}: cannot read the bag ({_why(exc)}); truncated or damaged?") from None


def _why(exc) -> str:
    text = " ".join(str(exc).split()) or exc.__class__.__name__
    return text if len(text) < 200 else text[:200] + "..."


def _read(path: Path, reader, tmap: TopicMap) -> dict:
    by_topic = {}
    for c in reader.connections:
        by_topic.setdefault(c.topic, []).append(c)
    if not by_topic or not any(c.msgcount for c in reader.connections):
        raise BagError(f"{path}: the bag has no messages")
    streams = [s for s in tmap.streams() if s.required or s.topic in by_topic]   # an optional topic may be absent
    for s in streams:
        if s.topic not in by_topic:
            raise BagError(f"{path}: topic {s.topic!r} ({tmap.where(s.table, 'topic')}) is not in the bag "
                           f"(topics: {', '.join(sorted(by_topic))})")
        types = sorted({c.msgtype for c in by_topic[s.topic]})
        if types != [s.type]:
            raise BagError(f"{path}: topic {s.topic!r} carries {', '.join(types)}, the map "
                           f"({tmap.where(s.table, 'type')}) expects {s.type}")
    topics = sorted({s.topic for s in streams})
    conns = [c for t in topics for c in by_topic[t]]
    raw = {t: [] for t in topics}
    try:
        for conn, ts, data in reader.messages(connections=conns):
            raw[conn.topic].append((ts, data))
        out = {}
        for s in streams:
            if not raw[s.topic]:
                raise BagError(f"{path}: topic {s.topic!r} ({tmap.where(s.table, 'topic')}) has no messages")
            out[s.table] = _samples(path, tmap, s, raw[s.topic], reader)
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f"{path}: cannot read the messages ({_why(exc)}); truncated or damaged?") from None
    return out


def _components(role: str) -> tuple:
    return QUATERNION if role == "orientation" else VECTOR


def _samples(path, tmap: TopicMap, s: Stream, msgs, reader) -> Samples:
    """The stream's stamps and values: batch-decoded where the messages share a layout
    (ssmm/bag/cdr.py), else by the general deserialiser, message by message."""
    first = reader.deserialize(msgs[0][1], s.type)
    for role in s.fields:
        _check_path(tmap, s, role, first)
    has_header = hasattr(first, "header") and hasattr(first.header, "stamp")
    if tmap.stamp == "header" and not has_header:
        raise BagError(f"{tmap.where('clock', 'stamp')}: 'header', but {s.type} on {s.topic!r} has no header "
                       "(use stamp = \"receive\")")
    receive = np.array([ts for ts, _ in msgs], dtype=np.int64)
    try:
        header, names, values = _decode_batch(reader, s, [b for _, b in msgs], has_header)
    except Unsupported:
        header, names, values = _decode_each(reader, s, [b for _, b in msgs], has_header)
    stamp = header if tmap.stamp == "header" else receive
    bad = np.flatnonzero(np.diff(stamp) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise BagError(f"{path}: topic {s.topic!r}: message {k}: {tmap.stamp} stamp {stamp[k] / 1e9:.9f} s is "
                       f"not after the previous message's {stamp[k - 1] / 1e9:.9f} s (stamps must increase)")
    if s.table == "joints":
        values = _joint_values(path, tmap, s, names, values)
        unwrapped = ()
        if tmap.joints_wrapped is None:     # "auto": the joints whose angles jump by a turn are unwrapped
            hit = _wrapped_joints(stamp, values)
            if hit.any():
                values["position"][:, hit] = np.unwrap(values["position"][:, hit], axis=0)
                unwrapped = tuple(tmap.joint_order[j] for j in np.flatnonzero(hit))
        elif tmap.joints_wrapped:      # angles modulo a turn: continuous again (steps under half a turn)
            values["position"] = np.unwrap(values["position"], axis=0)
        else:
            _refuse_wrapped(path, tmap, s, stamp, values)
        values["position"] = values["position"] + np.array([tmap.joint_offset.get(j, 0.0) for j in tmap.joint_order])
    else:
        values = {role: v * s.scales.get(role, 1.0) for role, v in values.items()}
    for role, v in values.items():
        bad = ~np.isfinite(v).all(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise BagError(f"{path}: topic {s.topic!r}: message {k} (t = {stamp[k] / 1e9:.9f} s): "
                           f"{s.fields[role]} is not finite")
    if "orientation" in values:
        norm = np.linalg.norm(values["orientation"], axis=1)
        bad = np.abs(norm - 1) > QUAT_TOL
        if bad.any():
            k = int(np.argmax(bad))
            raise BagError(f"{path}: topic {s.topic!r}: message {k} (t = {stamp[k] / 1e9:.9f} s): "
                           f"{s.fields['orientation']} has norm {norm[k]:.6g}, not a unit quaternion "
                           f"(tolerance {QUAT_TOL:g})")
    frame = str(first.header.frame_id) if has_header else ""
    child = str(getattr(first, "child_frame_id", "") or "")
    return Samples(s.topic, stamp, receive, header, values, frame, child,
                   unwrapped if s.table == "joints" else ())


def _decode_batch(reader, s: Stream, bufs, has_header):
    """(header ns or None, names per message or None, role -> values: (N, k) for vectors, for
    joint arrays (N, len(names))) from the batch decoder; Unsupported where it cannot."""
    joints = s.table == "joints"
    checks = {}
    if has_header:
        checks["header.stamp.sec"] = lambda m: m.header.stamp.sec
        checks["header.stamp.nanosec"] = lambda m: m.header.stamp.nanosec
    for role, p in s.fields.items():
        if joints and role != "names":
            checks[p] = lambda m, p=p: _resolve(m, p)
        elif not joints:
            for c in _components(role):
                checks[f"{p}.{c}"] = lambda m, p=p, c=c: getattr(_resolve(m, p), c)
    batch = Batch(reader.typestore.fielddefs, s.type, bufs, reader.deserialize, checks)
    header = None
    if has_header:
        header = (batch.numbers("header.stamp.sec")[:, 0].astype(np.int64) * 10 ** 9
                  + batch.numbers("header.stamp.nanosec")[:, 0].astype(np.int64))
    if joints:
        names = batch.strings(s.fields["names"])
        return header, names, {r: batch.numbers(s.fields[r]) for r in ("position", "velocity", "effort")}
    return header, None, {role: np.column_stack([batch.numbers(f"{p}.{c}")[:, 0] for c in _components(role)])
                          for role, p in s.fields.items()}


def _decode_each(reader, s: Stream, bufs, has_header):
    """The same from the general deserialiser (any encoding, arrays of varying length)."""
    msgs = [reader.deserialize(b, s.type) for b in bufs]
    header = (np.array([m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for m in msgs], dtype=np.int64)
              if has_header else None)
    if s.table == "joints":
        names = [tuple(_resolve(m, s.fields["names"])) for m in msgs]
        return header, names, {r: [np.asarray(_resolve(m, s.fields[r]), dtype=float) for m in msgs]
                               for r in ("position", "velocity", "effort")}
    return header, None, {role: np.array([[getattr(_resolve(m, p), c) for c in _components(role)] for m in msgs],
                                         dtype=float) for role, p in s.fields.items()}


def _wrap_jumps(stamp, values):
    """(hit, jump, moved) per message interval and joint: the angle jumps by about a turn while
    the rate moves it by less than a quarter turn (angles reported modulo a turn)."""
    q, dq = values["position"], values["velocity"]
    dt = np.diff(stamp)[:, None] / 1e9
    jump = np.abs(np.diff(q, axis=0))
    moved = np.abs(dq[1:] + dq[:-1]) / 2 * dt
    return (jump > 0.75 * 2 * np.pi) & (moved < 0.25 * 2 * np.pi), jump, moved


def _wrapped_joints(stamp, values) -> np.ndarray:
    """(joints,) bool: the joints whose angles are wrapped (``_wrap_jumps``)."""
    if len(values["position"]) < 2:
        return np.zeros(values["position"].shape[1], dtype=bool)
    return _wrap_jumps(stamp, values)[0].any(axis=0)


def _refuse_wrapped(path, tmap: TopicMap, s: Stream, stamp, values) -> None:
    """Angles that jump by about a turn between messages while the rates stay small: wrapped
    data read with ``wrapped = false`` (each jump would be a 6.28-rad step in the log)."""
    if len(values["position"]) < 2:
        return
    hit, jump, moved = _wrap_jumps(stamp, values)
    if hit.any():
        k, j = (int(x) for x in np.argwhere(hit)[0])
        raise BagError(f"{tmap.where('joints', 'wrapped')}: joint {tmap.joint_names[tmap.joint_order[j]]!r} "
                       f"on {s.topic!r} jumps by {jump[k, j]:.3g} rad at message {k + 1} while its rate moves it "
                       f"{moved[k, j]:.2g} rad: the angles are wrapped (set wrapped = true)")


def _joint_values(path, tmap: TopicMap, s: Stream, names, arrays) -> dict:
    """position/velocity/effort (N, joints) in the log's joint order, matched by name per
    message (a message may list its joints in any order, and more joints than the map names);
    the map's signs applied (its offsets are added to the angles after unwrapping)."""
    order = tmap.joint_order
    wanted = [tmap.joint_names[j] for j in order]
    groups = {}
    for k, n in enumerate(names):
        groups.setdefault(n, []).append(k)
    out = {r: np.empty((len(names), len(order))) for r in arrays}
    for group_names, idx in groups.items():
        pos = {n: i for i, n in enumerate(group_names)}
        for j, n in zip(order, wanted):
            if n not in pos:
                raise BagError(f"{path}: topic {s.topic!r}: message {idx[0]}: joint {n!r} "
                               f"({tmap.where('joints.map', j)}) is not among its joint names "
                               f"({', '.join(repr(x) for x in group_names) or 'none'})")
        cols = np.array([pos[n] for n in wanted])
        for role, vals in arrays.items():
            lengths = [vals.shape[1]] * len(idx) if isinstance(vals, np.ndarray) else [len(vals[k]) for k in idx]
            for k, n in zip(idx, lengths):
                if n != len(group_names):
                    raise BagError(f"{path}: topic {s.topic!r}: message {k}: {s.fields[role]} has {n} "
                                   f"value(s) for {len(group_names)} joint name(s) ({tmap.where('joints', role)})")
            block = vals[idx] if isinstance(vals, np.ndarray) else np.array([vals[k] for k in idx])
            out[role][idx] = block[:, cols] * s.scales[role]
    sign = np.array([tmap.joint_sign.get(j, 1.0) for j in order])
    return {role: v * sign for role, v in out.items()}
