"""``ssmm bag import``: a ROS 2 bag, through its topic map, as a measured log.

``import_bag(path, tmap)`` -> BagLog: the log's columns (ssmm/data/logs.py: STATE_COLUMNS,
plus the IMU columns when the map has [imu]), the table on a uniform grid
(ssmm/bag/resample.py), the faults report and the metadata the bag carries.  Frames: the
quaternion (x, y, z, w) becomes the log's (qw, qx, qy, qz); a twist the map declares in the
world frame is rotated into F1 with the resampled attitude (v_F1 = Rᵀ v_world,
derive/spatial.py ``quat_to_rot``: R maps F1 coordinates to world coordinates).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

import datetime

from derive.spatial import quat_to_rot

from ..data.log_format import IMU_COLUMNS, STATE_COLUMNS
from ..sim.log import format_csv
from .errors import BagError
from .messages import to_seconds
from .read import bag_start, read_streams
from .resample import faults, resample
from .frames import FrameTree, imu_in_base, odometry_in_base, rot_xyzw, rpy_rot
from .topic_map import TopicMap


@dataclass
class BagLog:
    columns: list
    table: np.ndarray                  # (M, len(columns))
    report: dict
    meta: dict

    def csv_text(self) -> str:
        return format_csv(self.columns, self.table)


def _to_body(quat_xyzw: np.ndarray, vec_world: np.ndarray) -> np.ndarray:
    x, y, z, w = quat_xyzw.T
    R = np.asarray(quat_to_rot(w, x, y, z), dtype=float)          # (3, 3, M): F1 -> world
    return np.einsum("jim,mj->mi", R, vec_world)                   # Rᵀ v


def state_columns(order) -> list:
    """The measured-log state columns of a model's joints (their log suffixes, model order)."""
    return (list(STATE_COLUMNS[:14]) + [f"q_{j}" for j in order] + [f"dq_{j}" for j in order]
            + [f"tau_{j}" for j in order])


def frame_tree(tmap: TopicMap, tf: list) -> FrameTree:
    """The fixed transforms the bag (/tf_static) and the map ([extrinsics]) give."""
    tree = FrameTree()
    for parent, child, xyz, quat in tf:
        tree.add(parent, child, rot_xyzw(quat), xyz, "/tf_static")
    for child, (parent, xyz, rpy) in tmap.extrinsics.items():
        tree.add(parent, child, rpy_rot(rpy), xyz, f"{tmap.path}: [extrinsics.{child}]")
    return tree


def _to_base_frame(cols: dict, streams: dict, tmap: TopicMap, tf: list) -> dict:
    """Odometry and IMU given in other frames than the base, moved into it (ssmm/bag/frames.py)
    where a transform is known; the report says, per stream, its frame and what was done."""
    tree = frame_tree(tmap, tf)
    base = tmap.base_frame
    out = {}
    odo = streams.get("pose")
    if odo is not None and odo.data_frame and odo.data_frame != base:
        T = tree.pose(odo.data_frame, base)
        out["pose"] = {"frame": odo.data_frame, "moved": T is not None}
        if T is not None:
            quat = np.column_stack([cols[c] for c in ("qx", "qy", "qz", "qw")])
            pos = np.column_stack([cols[c] for c in ("x", "y", "z")])
            ang = np.column_stack([cols[c] for c in ("wx", "wy", "wz")])
            lin = np.column_stack([cols[c] for c in ("vx", "vy", "vz")])
            quat, pos, ang, lin = odometry_in_base(quat, pos, ang, lin, *T)
            cols.update(zip(("qx", "qy", "qz", "qw"), quat.T))
            cols.update(zip(("x", "y", "z"), pos.T))
            cols.update(zip(("wx", "wy", "wz"), ang.T))
            cols.update(zip(("vx", "vy", "vz"), lin.T))
    imu = streams.get("imu")
    if imu is not None and imu.data_frame and imu.data_frame != base and "acc_x" in cols:
        T = tree.pose(base, imu.data_frame)
        out["imu"] = {"frame": imu.data_frame, "moved": T is not None}
        if T is not None:
            f = np.column_stack([cols[c] for c in IMU_COLUMNS])
            omega = np.column_stack([cols[c] for c in ("wx", "wy", "wz")])
            cols.update(zip(IMU_COLUMNS, imu_in_base(f, T[0], T[1], omega, cols["t"]).T))
    return out


def import_bag(path: Path | str, tmap: TopicMap) -> BagLog:
    path = Path(path)
    tf, loads = [], {}
    streams, meta = read_streams(path, tmap, tf, loads)
    g, res = resample(streams, tmap.rate, str(path))
    if len(g) < 2:
        raise BagError(f"{path}: fewer than 2 samples where all topics have data outside gaps")
    quat = res["pose"]["orientation"]
    ang, lin = res["twist"]["angular"], res["twist"]["linear"]
    if tmap.twist_frame == "world":
        ang, lin = _to_body(quat, ang), _to_body(quat, lin)
    j = res["joints"]
    stored = bag_start(path) if path.is_dir() else None
    start = stored if stored is not None else int(g[0])
    epoch = start >= EPOCH_NS or (stored is not None and stored > 0)
    cols = {"t": to_seconds(g - start) if epoch or stored else to_seconds(g)}
    cols.update(zip(("x", "y", "z"), res["pose"]["position"].T))
    cols.update(zip(("qx", "qy", "qz", "qw"), quat.T))
    cols.update(zip(("wx", "wy", "wz"), ang.T))
    cols.update(zip(("vx", "vy", "vz"), lin.T))
    for k, name in enumerate(tmap.joint_order):
        cols[f"q_{name}"] = j["position"][:, k]
        cols[f"dq_{name}"] = j["velocity"][:, k]
        cols[f"tau_{name}"] = j["effort"][:, k]
    names = state_columns(tmap.joint_order)
    if "imu" in res:
        cols.update(zip(IMU_COLUMNS, res["imu"]["specific_force"].T))
        names += IMU_COLUMNS
    frames_report = _to_base_frame(cols, streams, tmap, tf)
    from ..sim.log import short  # lazy: the log's column naming
    for w in tmap.wheels:              # the wheel loads `ssmm bag export` wrote (fn_*), on the grid
        if w in loads and len(loads[w][0]) > 1:
            ts, fz = loads[w]
            cols[f"fn_{short(w)}"] = np.interp(g.astype(float), ts.astype(float), fz)
            names.append(f"fn_{short(w)}")
    table = np.column_stack([cols[c] for c in names]) if len(g) else np.zeros((0, len(names)))
    report = {"bag": str(path), "map": str(tmap.path), "samples": int(len(g)),
              "rate": float(1e9 / np.median(np.diff(g))) if len(g) > 1 else 0.0,
              "start": float(cols["t"][0]) if len(g) else None, "stop": float(cols["t"][-1]) if len(g) else None,
              "streams": [faults(table_name, s) for table_name, s in streams.items()],
              "absent": [s.topic for s in tmap.streams() if s.table not in streams], "frames": frames_report,
              "unwrapped": list(streams["joints"].unwrapped) if "joints" in streams else []}
    if epoch:                          # a recording's wall clock: t from 0, the start kept beside the log
        meta = dict(meta, start_time=_iso(start))
        report["start_time"] = meta["start_time"]
    return BagLog(names, table, report, meta)


# stamps from this instant on are a wall clock (a robot's recording: ROS time is the epoch),
# not a log's own time from 0: 1e9 s (2001-09-09), the log reader's plausibility limit for t
EPOCH_NS = 10**18


def _iso(ns: int) -> str:
    """An epoch stamp in ns as ISO 8601 UTC with nanoseconds (the log sidecar's start_time)."""
    sec, frac = divmod(int(ns), 10**9)
    when = datetime.datetime.fromtimestamp(sec, tz=datetime.timezone.utc)
    return when.strftime("%Y-%m-%dT%H:%M:%S") + f".{frac:09d}Z"


def summary_lines(report: dict) -> list[str]:
    """One line each: the log written, dropped messages, gaps, clock jumps."""
    st = report["streams"]
    topics = {}
    for s in st:                       # a topic serving two tables (pose and twist) counts once
        topics.setdefault(s["topic"], s)
    sources = ", ".join(f"{t} ({s['messages']} msgs, {s['rate']:.4g} Hz)" for t, s in topics.items())
    lines = [f"{report['samples']} samples at {report['rate']:.6g} Hz, t = {report['start']} .. {report['stop']} s"
             + (f" from {report['start_time']}" if report.get("start_time") else "") + f", from {sources}"]
    drops = [(t, s) for t, s in topics.items() if s["dropped"]]
    lines.append("dropped messages: " + ("; ".join(f"{t}: {s['dropped']} in {s['holes']} hole(s), interpolated"
                                                    for t, s in drops) if drops else "none"))
    gaps = [(t, g) for t, s in topics.items() for g in s["gaps"]]
    lines.append("gaps: " + (f"{len(gaps)} (" + "; ".join(f"{t}: {g['length']:.3g} s at t = {g['at']:.6g} s"
                                                           for t, g in gaps[:3])
                             + ("; ..." if len(gaps) > 3 else "") + "), left out of the log" if gaps else "none"))
    jumps = [(t, j) for t, s in topics.items() for j in s["clock_jumps"]]
    lines.append("clock jumps: " + (f"{len(jumps)} (" + "; ".join(f"{t}: {j['jump']:+.3g} s at t = {j['at']:.6g} s"
                                                                  for t, j in jumps[:3])
                                    + ("; ..." if len(jumps) > 3 else "") + ")" if jumps else "none"))
    for topic in report.get("absent", []):
        lines.append(f"optional topic {topic} not in the bag: the log has no IMU columns")
    if report.get("unwrapped"):
        lines.append(f"wrapped joint angles unwrapped: {', '.join(report['unwrapped'])} (angles modulo a turn; "
                     "[joints] wrapped = \"auto\")")
    for table, fr in report.get("frames", {}).items():
        lines.append(f"{table}: in frame {fr['frame']!r}, " + ("moved into the base frame" if fr["moved"] else
                     "no transform to the base frame known (no /tf_static, [extrinsics] or model frame): "
                     "used as given"))
    return lines
