"""The ROS 2 messages of a log: typestore, stamps, and fast CDR serialisation.

Stamps: a log time t [s] becomes (sec, nanosec) of builtin_interfaces/Time and the
bag's record time in integer nanoseconds; back, t = ns / 10**9 as an exact rational
rounded once (Python's int division), so a log time written with nine decimals (the
simulator's, ssmm/sim/log.py) comes back as the same float.

Serialisation: every message of one stream has the same layout (fixed frame ids,
joint names and array lengths), so one template message is serialised with sentinel
values and the log's numbers are written into copies of its bytes at the sentinels'
offsets (little-endian CDR, the encoding rosbags and rclcpp write).  Decoding stays
the general deserialiser (ssmm/bag/read.py): it reads bags of any other tool.
"""
from __future__ import annotations

import numpy as np

from .errors import BagError

NS = 10 ** 9
INT32_MAX = 2 ** 31 - 1


def typestore():
    from rosbags.typesys import Stores, get_typestore  # lazy: rosbags only when a bag is read or written
    return get_typestore(Stores.ROS2_JAZZY)


def to_ns(t: np.ndarray, where: str) -> np.ndarray:
    """Log times [s] -> int64 nanoseconds (nearest), refused where a ROS stamp cannot hold them."""
    t = np.asarray(t, dtype=float)
    if (t < 0).any():
        k = int(np.argmax(t < 0))
        raise BagError(f"{where}: line {k + 2}, column 't': time {float(t[k])!r} is negative "
                       "(ROS stamps count from 0)")
    if (t > INT32_MAX).any():
        k = int(np.argmax(t > INT32_MAX))
        raise BagError(f"{where}: line {k + 2}, column 't': time {float(t[k])!r} s does not fit a ROS stamp")
    sec = np.floor(t)
    nsec = np.rint((t - sec) * 1e9).astype(np.int64)      # t - floor(t) is exact
    return sec.astype(np.int64) * NS + nsec


def to_seconds(ns) -> np.ndarray:
    """Integer nanoseconds -> seconds, each rounded once from the exact ratio."""
    return np.array([n / NS for n in np.asarray(ns, dtype=np.int64).tolist()], dtype=float)


def split_stamp(ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return (ns // NS).astype(np.int32), (ns % NS).astype(np.uint32)


class Template:
    """One message serialised with sentinels; ``fill`` writes columns into copies of it."""

    def __init__(self, store, msg, slots: dict):
        """slots: name -> (sentinel value, numpy dtype); the message holds each sentinel once."""
        raw = bytes(store.serialize_cdr(msg, msg.__msgtype__))
        self.raw = np.frombuffer(raw, dtype=np.uint8)
        self.offsets = {}
        for name, (value, dtype) in slots.items():
            pattern = np.array([value], dtype=np.dtype(dtype).newbyteorder("<")).tobytes()
            at = raw.find(pattern)
            if at < 0 or raw.find(pattern, at + 1) >= 0:
                raise AssertionError(f"{msg.__msgtype__}: sentinel of {name} not found once")  # pragma: no cover
            self.offsets[name] = (at, np.dtype(dtype).newbyteorder("<"))

    def fill(self, columns: dict) -> np.ndarray:
        """(N, size) uint8: row k is the message with slot values columns[name][k]."""
        n = len(next(iter(columns.values())))
        out = np.tile(self.raw, (n, 1))
        for name, (at, dtype) in self.offsets.items():
            col = np.ascontiguousarray(np.asarray(columns[name]).astype(dtype))
            out[:, at:at + dtype.itemsize] = col.view(np.uint8).reshape(n, dtype.itemsize)
        return out


def _sentinel(k: int) -> float:
    return -1.2345678901234567e-301 * (k + 1)


def _stamp_slots(slots):
    slots["sec"] = (1234567891, np.int32)
    slots["nanosec"] = (987654321, np.uint32)


def header(T, frame_id: str):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1234567891, nanosec=987654321),
                                    frame_id=frame_id)


def vector(T, name, prefix, slots, k0):
    vals = []
    for i, c in enumerate("xyz"):
        slots[f"{prefix}{c}"] = (_sentinel(k0 + i), np.float64)
        vals.append(_sentinel(k0 + i))
    return T[name](*vals)


def _quaternion_slots(slots: dict, k0: int) -> list:
    """Sentinels k0 .. k0 + 3 for a quaternion's x, y, z, w (slots qx, qy, qz, qw)."""
    quat = [_sentinel(k0 + i) for i in range(4)]
    for c, v in zip(("qx", "qy", "qz", "qw"), quat):
        slots[c] = (v, np.float64)
    return quat


def odometry_template(store, world_frame: str, body_frame: str, pose_cov=None, twist_cov=None) -> Template:
    T = store.types
    slots = {}
    _stamp_slots(slots)
    pos = vector(T, "geometry_msgs/msg/Point", "p", slots, 0)
    quat = _quaternion_slots(slots, 3)
    lin = vector(T, "geometry_msgs/msg/Vector3", "v", slots, 7)
    ang = vector(T, "geometry_msgs/msg/Vector3", "w", slots, 10)
    msg = T["nav_msgs/msg/Odometry"](
        header=header(T, world_frame), child_frame_id=body_frame,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](position=pos, orientation=T["geometry_msgs/msg/Quaternion"](*quat)),
            covariance=np.zeros(36) if pose_cov is None else np.asarray(pose_cov, float)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=lin, angular=ang),
            covariance=np.zeros(36) if twist_cov is None else np.asarray(twist_cov, float)))
    return Template(store, msg, slots)


def joint_state_template(store, frame: str, names: list[str]) -> Template:
    T = store.types
    slots = {}
    _stamp_slots(slots)
    arrays = {}
    k = 0
    for field in ("position", "velocity", "effort"):
        vals = []
        for i in range(len(names)):
            slots[f"{field}{i}"] = (_sentinel(k), np.float64)
            vals.append(_sentinel(k))
            k += 1
        arrays[field] = np.array(vals)
    msg = T["sensor_msgs/msg/JointState"](header=header(T, frame), name=list(names), **arrays)
    return Template(store, msg, slots)


def imu_template(store, frame: str, gyro_cov=None, acc_cov=None) -> Template:
    T = store.types
    slots = {}
    _stamp_slots(slots)
    ang = vector(T, "geometry_msgs/msg/Vector3", "w", slots, 0)
    acc = vector(T, "geometry_msgs/msg/Vector3", "a", slots, 3)
    no_orientation = np.zeros(9)
    no_orientation[0] = -1.0          # sensor_msgs/Imu: -1 in element 0 = no orientation estimate
    msg = T["sensor_msgs/msg/Imu"](
        header=header(T, frame), orientation=T["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0),
        orientation_covariance=no_orientation, angular_velocity=ang,
        angular_velocity_covariance=np.zeros(9) if gyro_cov is None else np.asarray(gyro_cov, float),
        linear_acceleration=acc,
        linear_acceleration_covariance=np.zeros(9) if acc_cov is None else np.asarray(acc_cov, float))
    return Template(store, msg, slots)


def tf_template(store, parent: str, child: str) -> Template:
    """tf2_msgs/TFMessage with one transform parent -> child (translation t*, rotation q*)."""
    T = store.types
    slots = {}
    _stamp_slots(slots)
    tr = vector(T, "geometry_msgs/msg/Vector3", "t", slots, 0)
    quat = _quaternion_slots(slots, 3)
    ts = T["geometry_msgs/msg/TransformStamped"](
        header=header(T, parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](translation=tr, rotation=T["geometry_msgs/msg/Quaternion"](*quat)))
    return Template(store, T["tf2_msgs/msg/TFMessage"](transforms=[ts]), slots)


def wrench_template(store, frame: str) -> Template:
    """geometry_msgs/WrenchStamped with force (fx, fy, fz) and zero torque."""
    T = store.types
    slots = {}
    _stamp_slots(slots)
    force = vector(T, "geometry_msgs/msg/Vector3", "f", slots, 0)
    msg = T["geometry_msgs/msg/WrenchStamped"](
        header=header(T, frame), wrench=T["geometry_msgs/msg/Wrench"](
            force=force, torque=T["geometry_msgs/msg/Vector3"](0.0, 0.0, 0.0)))
    return Template(store, msg, slots)


def static_tf(store, stamp_ns: int, edges) -> bytes:
    """One tf2_msgs/TFMessage of fixed transforms: (parent, child, xyz, quaternion xyzw) each."""
    T = store.types
    st = T["builtin_interfaces/msg/Time"](sec=int(stamp_ns // NS), nanosec=int(stamp_ns % NS))
    ts = [T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](stamp=st, frame_id=parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](*[float(x) for x in xyz]),
            rotation=T["geometry_msgs/msg/Quaternion"](*[float(x) for x in q])))
          for parent, child, xyz, q in edges]
    return bytes(store.serialize_cdr(T["tf2_msgs/msg/TFMessage"](transforms=ts), "tf2_msgs/msg/TFMessage"))


def string_message(store, text: str) -> bytes:
    return bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data=text), "std_msgs/msg/String"))
