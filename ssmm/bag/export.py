"""``ssmm bag export``: a log (CSV, ssmm/data/logs.py) as a ROS 2 bag of standard messages.

Topics and conventions are the default map's (default_map.toml):

* nav_msgs/msg/Odometry: pose of F1 (the base frame, URDF link ``base``) in ``odom``; the
  quaternion (qw, qx, qy, qz) of the log, F1 -> world, becomes ROS's (x, y, z, w) = (qx, qy,
  qz, qw), both Hamilton (derive/spatial.py ``quat_to_rot``); twist in the child frame F1
  (REP-105), exactly the log's body velocities (wx.., vx..).
* sensor_msgs/msg/JointState: the model's joint names (``model.joint_names``, in its order;
  the map's [joints.map] where a robot's names differ), angles, rates, applied torques (efforts);
  the log's joint columns are the model's (ssmm/view/logs.py).
* sensor_msgs/msg/Imu (when the log has acc_*): specific force as linear_acceleration
  (REP-145: an accelerometer at rest reads +g up), angular_velocity = the log's w,
  orientation marked unknown (covariance[0] = -1).

* tf2_msgs/msg/TFMessage on /tf: odom -> the base link, every sample; on /tf_static the
  model's named frames (sensor mounts, tools: derive/fixed.py) on their links;
* std_msgs/msg/String on /robot_description: the model's URDF (derive/urdf.py), so that
  Foxglove and RViz draw the machine from the bag alone;
* geometry_msgs/msg/WrenchStamped on /ssmm/wheel_loads/<wheel> (when the log has fn_*):
  force.z is the wheel's total normal force [N] (odom frame, flat ground: the normal).

Covariances are the sensor model's (ssmm/sim/sensors.py ``Noise``: the log's sidecar
``noise`` when it has one): pose, twist, gyro and accelerometer variances on the diagonals.
Every message is stamped with ``start`` + the log's time (header.stamp and the bag's record
time); ``start`` defaults to now (a robot's wall clock), ``"log"`` keeps the log's own time.
The start is stored as ``custom_data["ssmm.start"]`` (ns), so that ``ssmm bag import`` gives
the log's t back exactly.  The log's sidecar metadata (payload, ground, ...) travels as
``custom_data["ssmm.meta"]`` (JSON).
The bag folder is written beside its target and renamed into place: an error leaves
nothing behind, and a bag already at the target is replaced only when complete.
"""
from __future__ import annotations

import json
import os
import shutil
import uuid
from pathlib import Path

import numpy as np

import datetime
import time

from ..data.log_format import IMU_COLUMNS, MIN_SAMPLES
from ..view.logs import read_model_log
from . import messages
from .errors import BagError
from .read import META_KEY, START_KEY
from .topic_map import load_map

STORAGES = ("mcap", "sqlite3")
WORLD_FRAME = "odom"


def read_table(path: Path, model) -> tuple[dict, dict]:
    """(columns name -> values, sidecar metadata) of a validated log of ``model`` (its joints'
    columns, ssmm/view/logs.py), every row kept as written (the reader's validation, then the
    raw numbers: no renormalised quaternion, gaps kept)."""
    cols = {}
    log = read_model_log(path, model, min_samples=MIN_SAMPLES, raw=cols, every_joint=True).log
    if log.acc is None:
        for c in IMU_COLUMNS:
            cols.pop(c, None)
    return cols, log.meta


def parse_start(text: str | None) -> int:
    """--start: "now" (default), "log" (the log's own time), epoch seconds or an ISO 8601
    instant (UTC unless it says otherwise) -> ns added to every stamp."""
    if text is None or text == "now":
        return time.time_ns()
    if text == "log":
        return 0
    try:
        sec = float(text)
    except ValueError:
        try:
            when = datetime.datetime.fromisoformat(text.replace("Z", "+00:00"))
        except ValueError:
            raise BagError(f"--start: expected now, log, epoch seconds or an ISO 8601 time, got {text!r}") from None
        if when.tzinfo is None:
            when = when.replace(tzinfo=datetime.timezone.utc)
        sec = when.timestamp()
    if not (0 <= sec < 2**31 - 10**6):
        raise BagError(f"--start: {text!r} is outside what a ROS stamp holds (1970 .. 2038)")
    return int(round(sec * 1e9))


def export_bag(log_path: Path | str, out: Path | str, storage: str = "mcap", model=None,
               start: int = 0) -> dict:
    """Write the bag (stamps: ``start`` ns + the log's time); returns a summary (topics,
    message counts, storage)."""
    from rosbags.rosbag2 import StoragePlugin, Writer  # lazy: rosbags only when a bag is written
    if storage not in STORAGES:
        raise BagError(f"--storage: expected one of {', '.join(STORAGES)}, got {storage!r}")
    log_path, out = Path(log_path), Path(out)
    if out.exists() and not (out / "metadata.yaml").is_file():
        raise BagError(f"--out: {out}: exists and is not a ROS 2 bag (no metadata.yaml); not replacing it")
    if model is None:
        from derive.model import load_model  # lazy: the model for its names, frames and URDF
        model = load_model()
    cols, meta = read_table(log_path, model)
    tmap = load_map(model=model)
    ns = messages.to_ns(cols["t"], str(log_path)) + np.int64(start)
    sec, nsec = messages.split_stamp(ns)
    store = messages.typestore()
    streams = _streams(store, cols, tmap, sec, nsec, model, meta)
    once = _once(store, model)

    # written inside a hidden folder beside the target, under its final name (the bag's
    # metadata names its storage file after the folder)
    tmp = out.with_name(f".{out.name}.tmp-{uuid.uuid4().hex[:8]}")
    tmp.mkdir()
    try:
        writer = Writer(tmp / out.name, version=Writer.VERSION_LATEST,
                        storage_plugin=StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3)
        if meta:
            writer.set_custom_data(META_KEY, json.dumps(meta, sort_keys=True))
        writer.set_custom_data(START_KEY, str(int(start)))
        with writer:
            for topic, typ, data in once:         # latched topics: one message at the start
                writer.write(writer.add_connection(topic, typ, typestore=store), int(ns[0]), data)
            conns = [writer.add_connection(topic, typ, typestore=store) for topic, typ, _ in streams]
            stamps = ns.tolist()
            # messages in time order, the order a recorder writes them
            for k, stamp in enumerate(stamps):
                for conn, (_, _, rows) in zip(conns, streams):
                    writer.write(conn, stamp, rows[k].tobytes())
        _replace_dir(tmp / out.name, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    topics = {topic: typ for topic, typ, _ in once}
    topics.update({topic: typ for topic, typ, _ in streams})
    return {"bag": str(out), "storage": storage, "messages": len(ns) * len(streams) + len(once),
            "topics": topics, "duration": float(cols["t"][-1] - cols["t"][0]), "start_ns": int(start)}


def _once(store, model) -> list:
    """(topic, type, serialised message) of the latched topics: /robot_description, /tf_static."""
    from derive.urdf import _frame_numeric, link_name, to_urdf  # lazy: the exports of the model
    from scipy.spatial.transform import Rotation  # lazy: only for the frames' quaternions
    out = [("/robot_description", "std_msgs/msg/String", messages.string_message(store, to_urdf(model)))]
    edges = []
    for f in model.frames:
        o, E = _frame_numeric(model, f, None)
        if f.name == link_name(model, f.body) and not np.any(o) and np.allclose(E, np.eye(3)):
            continue
        edges.append((link_name(model, f.body), f.name, o, Rotation.from_matrix(E.T).as_quat()))
    if edges:
        out.append(("/tf_static", "tf2_msgs/msg/TFMessage", messages.static_tf(store, 0, edges)))
    return out


def _covariances(meta: dict) -> dict:
    """Diagonal covariances of the sensor model (the log's own noise where its sidecar says)."""
    from ..sim.sensors import Noise  # lazy: the sensor model
    given = meta.get("noise") if isinstance(meta.get("noise"), dict) else {}
    n = Noise(**{k: float(v) for k, v in given.items() if k in Noise.__dataclass_fields__})

    def diag(*d):
        k = len(d)
        m = np.zeros(k * k)
        m[::k + 1] = np.square(d)
        return m
    return {"pose": diag(*[n.pos] * 3, *[n.att] * 3), "twist": diag(*[n.vel] * 3, *[n.omega] * 3),
            "gyro": diag(*[n.omega] * 3), "acc": diag(*[n.acc] * 3)}


def _streams(store, cols, tmap, sec, nsec, model, meta):
    from ..sim.log import short  # lazy: the log's column naming
    stamp = {"sec": sec, "nanosec": nsec}
    cov = _covariances(meta)
    base = model.bodies[0].name
    odo = messages.odometry_template(store, WORLD_FRAME, base, cov["pose"], cov["twist"])
    odo_rows = odo.fill({**stamp, "px": cols["x"], "py": cols["y"], "pz": cols["z"],
                         "qx": cols["qx"], "qy": cols["qy"], "qz": cols["qz"], "qw": cols["qw"],
                         "vx": cols["vx"], "vy": cols["vy"], "vz": cols["vz"],
                         "wx": cols["wx"], "wy": cols["wy"], "wz": cols["wz"]})
    names = [tmap.joint_names[j] for j in tmap.joint_order]
    js = messages.joint_state_template(store, base, names)
    js_cols = dict(stamp)
    for i, j in enumerate(tmap.joint_order):
        js_cols[f"position{i}"] = cols[f"q_{j}"]
        js_cols[f"velocity{i}"] = cols[f"dq_{j}"]
        js_cols[f"effort{i}"] = cols[f"tau_{j}"]
    streams = [(tmap.pose.topic, tmap.pose.type, odo_rows),
               (tmap.joints.topic, tmap.joints.type, js.fill(js_cols))]
    if "acc_x" in cols and tmap.imu is not None:
        imu = messages.imu_template(store, base, cov["gyro"], cov["acc"])
        streams.append((tmap.imu.topic, tmap.imu.type, imu.fill(
            {**stamp, "wx": cols["wx"], "wy": cols["wy"], "wz": cols["wz"],
             "ax": cols["acc_x"], "ay": cols["acc_y"], "az": cols["acc_z"]})))
    tf = messages.tf_template(store, WORLD_FRAME, base)
    streams.append(("/tf", "tf2_msgs/msg/TFMessage", tf.fill(
        {**stamp, "tx": cols["x"], "ty": cols["y"], "tz": cols["z"],
         "qx": cols["qx"], "qy": cols["qy"], "qz": cols["qz"], "qw": cols["qw"]})))
    for w in model.drive.wheels:
        col = f"fn_{short(w)}"
        if col in cols:
            zero = np.zeros(len(sec))
            streams.append((f"{WHEEL_LOADS}/{w}", "geometry_msgs/msg/WrenchStamped",
                            messages.wrench_template(store, WORLD_FRAME).fill(
                                {**stamp, "fx": zero, "fy": zero, "fz": cols[col]})))
    return streams


WHEEL_LOADS = "/ssmm/wheel_loads"


def _replace_dir(new: Path, target: Path):
    """Rename the finished bag folder over `target` (a previous bag is moved aside first and
    removed after; for the instant between the two renames the target is absent)."""
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old-{uuid.uuid4().hex[:8]}")
        os.rename(target, old)
    try:
        os.rename(new, target)
    except BaseException:
        if old is not None:
            os.rename(old, target)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
