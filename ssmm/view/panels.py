"""What the page's time-series panels plot (uPlot, ssmm/view/vendor), as plain data.

One time axis shared by every panel: the log's samples taken every ``stride``-th, so that a
panel holds at most ``PLOT_POINTS`` points (every sample of a short log; a 40-s 100 Hz log
at 50 Hz).  A plotted value is a logged sample, unchanged and in the log's own unit: the page
formats the axes, it converts nothing.  Columns named as in the measured-log schema
(ssmm/data/log_format.py), so a plotted series can be checked against its CSV column.

* base: forward and lateral speed (vx, vy, body frame) and the yaw rate wz (right axis);
* wheel speeds dq_<wheel>; the other joints' angles q_<joint>;
* joint torques tau_<joint>;
* wheel loads fn_<wheel> (when the log has them): a lift-off is where one reaches 0;
* the IMU's specific force acc_x, acc_y, acc_z (when the log has it).
"""
from __future__ import annotations

import base64
import math

import numpy as np

from ..data.logs import Log

PLOT_POINTS = 2500          # points per plotted series at most (the page's size: bench/bench_view.py)


def pack(a: np.ndarray) -> str:
    """float32, little endian, base64."""
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode("ascii")


def plot_indices(n: int, points: int = PLOT_POINTS) -> np.ndarray:
    """Every stride-th sample (stride the smallest keeping at most ``points``), the last kept."""
    stride = max(1, math.ceil(n / points))
    idx = np.arange(0, n, stride)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def build_panels(log: Log, joints: tuple, wheels: tuple, points: int = PLOT_POINTS) -> dict:
    """{"n", "columns", "data" (float32 base64, column after column, "t" first), "panels"}:
    each panel {"title", "unit", "series": [{"column", "label", "axis"}]} (axis 1: the right one).
    ``joints``: the column suffix of each joint of log.q[:, 7:] (ssmm/view/logs.py ModelLog);
    ``wheels``: those of the wheels (the model's drive layout)."""
    idx = plot_indices(log.n, points)
    cols = {"t": log.t[idx] - log.t[0]}
    panels = []

    def panel(title, unit, series, unit2=None):
        series = [s for s in series if s is not None]
        if series:
            panels.append({"title": title, "unit": unit, "unit2": unit2, "series": series})

    def add(name, values, label=None, axis=0):
        cols[name] = np.asarray(values, dtype=float)[idx]
        return {"column": name, "label": label or name, "axis": axis}

    panel("base: vx forward, vy lateral; wz yaw rate", "m/s", [add("vx", log.v[:, 3]), add("vy", log.v[:, 4]),
                                                               add("wz", log.v[:, 2], axis=1)], unit2="rad/s")
    wheel_j = [j for j in joints if j in wheels]
    other_j = [j for j in joints if j not in wheels]
    panel("wheel speeds", "rad/s", [add(f"dq_{j}", log.v[:, 6 + joints.index(j)]) for j in wheel_j])
    if other_j:    # a prismatic joint's position is in m, its force in N (the log's own units)
        panel("joint positions", "rad | m", [add(f"q_{j}", log.q[:, 7 + joints.index(j)]) for j in other_j])
    panel("joint torques", "N·m | N", [add(f"tau_{j}", log.tau[:, k]) for k, j in enumerate(joints)])
    panel("wheel loads", "N", [add(f"fn_{w}", log.extra[f"fn_{w}"]) for w in wheels if f"fn_{w}" in log.extra])
    if log.acc is not None:
        panel("IMU specific force", "m/s²", [add(c, log.acc[:, k]) for k, c in enumerate(("acc_x", "acc_y", "acc_z"))])
    names = list(cols)
    packed = np.concatenate([cols[c] for c in names])
    return {"n": int(len(idx)), "stride": int(idx[1] - idx[0]) if len(idx) > 1 else 1, "columns": names,
            "data": pack(packed), "panels": panels}
