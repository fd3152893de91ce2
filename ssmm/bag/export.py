"""``ssmm bag export``: a log (CSV, ssmm/data/logs.py) as a ROS 2 bag of standard messages.

Topics and conventions are the default map's (default_map.toml):

* nav_msgs/msg/Odometry: pose of F1 (the base frame: the model's base link, ``base`` on the
  CAT) in ``odom``; the
  quaternion (qw, qx, qy, qz) of the log, F1 -> world, becomes ROS's (x, y, z, w) = (qx, qy,
  qz, qw), both Hamilton (derive/spatial.py ``quat_to_rot``); twist in the child frame F1
  (REP-105), exactly the log's body velocities (wx.., vx..).
* sensor_msgs/msg/JointState: the model's joint names (``model.joint_names``, in its order;
  the map's [joints.map] where a robot's names differ), angles, rates, applied torques (efforts).
* sensor_msgs/msg/Imu (when the log has acc_*): specific force as linear_acceleration
  (REP-145: an accelerometer at rest reads +g up), angular_velocity = the log's w,
  orientation marked unknown (covariance[0] = -1).

Every message is stamped with the log's time (header.stamp and the bag's record time).
The simulator's fn_* columns have no standard message and are not exported.  The log's
sidecar metadata (payload, ground, ...) travels as ``custom_data["ssmm.meta"]`` (JSON).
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

from ..data.log_format import IMU_COLUMNS, MIN_SAMPLES
from ..view.logs import read_model_log
from . import messages
from .errors import BagError
from .read import META_KEY
from .topic_map import load_map

STORAGES = ("mcap", "sqlite3")
WORLD_FRAME, BODY_FRAME = "odom", "base"


def read_table(path: Path, model=None) -> tuple[dict, dict]:
    """(columns name -> values, sidecar metadata) of a validated log of ``model`` (default: the
    built-in one), every row kept as written (the reader's validation, then the raw numbers:
    no renormalised quaternion, gaps kept)."""
    cols = {}
    log = read_model_log(path, model or _builtin(), min_samples=MIN_SAMPLES, raw=cols, every_joint=True).log
    if log.acc is None:
        for c in IMU_COLUMNS:
            cols.pop(c, None)
    return cols, log.meta


def _builtin():
    from derive.model import load_model  # lazy: the model only for its joint names
    return load_model()


def export_bag(log_path: Path | str, out: Path | str, storage: str = "mcap", model=None) -> dict:
    """Write the bag of a log of ``model`` (default: the built-in one); returns a summary
    (topics, message counts, storage)."""
    from rosbags.rosbag2 import StoragePlugin, Writer  # lazy: rosbags only when a bag is written
    if storage not in STORAGES:
        raise BagError(f"--storage: expected one of {', '.join(STORAGES)}, got {storage!r}")
    log_path, out = Path(log_path), Path(out)
    if out.exists() and not (out / "metadata.yaml").is_file():
        raise BagError(f"--out: {out}: exists and is not a ROS 2 bag (no metadata.yaml); not replacing it")
    model = model or _builtin()
    cols, meta = read_table(log_path, model)
    tmap = load_map(model=model)
    ns = messages.to_ns(cols["t"], str(log_path))
    sec, nsec = messages.split_stamp(ns)
    store = messages.typestore()
    streams = _streams(store, cols, tmap, sec, nsec)

    # written inside a hidden folder beside the target, under its final name (the bag's
    # metadata names its storage file after the folder)
    tmp = out.with_name(f".{out.name}.tmp-{uuid.uuid4().hex[:8]}")
    tmp.mkdir()
    try:
        writer = Writer(tmp / out.name, version=Writer.VERSION_LATEST,
                        storage_plugin=StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3)
        if meta:
            writer.set_custom_data(META_KEY, json.dumps(meta, sort_keys=True))
        with writer:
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
    return {"bag": str(out), "storage": storage, "messages": len(ns) * len(streams),
            "topics": {topic: typ for topic, typ, _ in streams}, "duration": float(cols["t"][-1] - cols["t"][0])}


def _streams(store, cols, tmap, sec, nsec):
    stamp = {"sec": sec, "nanosec": nsec}
    body = tmap.base_frame or BODY_FRAME                  # the model's base link
    odo = messages.odometry_template(store, WORLD_FRAME, body)
    odo_rows = odo.fill({**stamp, "px": cols["x"], "py": cols["y"], "pz": cols["z"],
                         "qx": cols["qx"], "qy": cols["qy"], "qz": cols["qz"], "qw": cols["qw"],
                         "vx": cols["vx"], "vy": cols["vy"], "vz": cols["vz"],
                         "wx": cols["wx"], "wy": cols["wy"], "wz": cols["wz"]})
    names = [tmap.joint_names[j] for j in tmap.joint_order]
    js = messages.joint_state_template(store, body, names)
    js_cols = dict(stamp)
    for i, j in enumerate(tmap.joint_order):
        js_cols[f"position{i}"] = cols[f"q_{j}"]
        js_cols[f"velocity{i}"] = cols[f"dq_{j}"]
        js_cols[f"effort{i}"] = cols[f"tau_{j}"]
    streams = [(tmap.pose.topic, tmap.pose.type, odo_rows),
               (tmap.joints.topic, tmap.joints.type, js.fill(js_cols))]
    if "acc_x" in cols and tmap.imu is not None:
        imu = messages.imu_template(store, body)
        streams.append((tmap.imu.topic, tmap.imu.type, imu.fill(
            {**stamp, "wx": cols["wx"], "wy": cols["wy"], "wz": cols["wz"],
             "ax": cols["acc_x"], "ay": cols["acc_y"], "az": cols["acc_z"]})))
    return streams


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
