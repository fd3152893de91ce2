"""What ``ssmm view`` draws, as plain data for the page (ssmm/view/page.py).

* the bodies: parent, fixed joint frame (origin, axes in the parent), joint axis, the
  log column of its angle, and its shapes (derive/geometry.py; an STL mesh as triangles);
* the frames: time, base pose, joint angles and, when the log has them, the wheels'
  normal forces, decimated to at most ``rate`` frames per second and packed as
  little-endian float32, column after column, base64 (the page interpolates between frames);
* the ground: heights on a grid over the path from derive/ground.py (plane, slope, bump),
  the one home of the ground's formula.

Forward kinematics runs in the page (a handful of bodies per frame); everything it needs
comes from the model's body tree (derive/model.py), nothing is restated here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from derive import geometry
from derive.ground import FLAT, NGROUND, height_and_slope
from derive.mjcf import body_frames, standing_height, total_mass
from derive.model import Model, build_tree
from derive.spatial import origin_axes

from ..data.errors import LogError
from ..data.logs import Log
from ..sim.log import short
from .frames import named_frames
from .panels import build_panels, pack
from .logs import MEASURED_JOINTS
from .stl import read_stl

DEFAULT_RATE = 50.0          # frames per second kept in the page (it interpolates between them)
GROUND_MARGIN = 12.0         # m around the path
GROUND_MAX_CELLS = 160       # grid cells along the longer side (software WebGL draws it too)


@dataclass
class Scene:
    data: dict               # JSON-ready: bodies, frames (base64), ground, meta
    notices: list


def _frame_columns(log: Log, model: Model, rate: float, notices: list, joints=MEASURED_JOINTS):
    """(columns name -> values, decimated) and the joint column of every body; joints: the
    column suffix of each entry of log.q[:, 7:] (ssmm/view/logs.py)."""
    if not (math.isfinite(rate) and rate > 0):
        raise LogError(f"--rate: must be a positive number of frames per second, got {rate!r}")
    dt = log.dt
    stride = max(1, int(math.floor(1.0 / (rate * dt) + 1e-9)))
    idx = np.arange(0, log.n, stride)
    if idx[-1] != log.n - 1:
        idx = np.append(idx, log.n - 1)
    cols = {"t": log.t[idx] - log.t[0]}
    for k, c in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
        cols[c] = log.q[idx, k]
    joint_col = {}
    for name in model.joint_names:
        col = f"q_{short(name)}"
        if short(name) in joints:
            cols[col] = log.q[idx, 7 + joints.index(short(name))]
            joint_col[name] = col
        else:
            notices.append(f"{log.path.name}: no column {col!r} for joint {name}: drawn at 0")
    for name in model.drive.wheels:
        col = f"fn_{short(name)}"
        if col in log.extra:
            cols[col] = log.extra[col][idx]
    return cols, joint_col, idx


def _ground(ground, x: np.ndarray, y: np.ndarray) -> dict:
    """Heights on a grid covering the path plus a margin (derive/ground.py's h(x, y)); a
    plane (flat, a slope) is one cell: its four corners are the whole ground."""
    x0, x1 = float(x.min()) - GROUND_MARGIN, float(x.max()) + GROUND_MARGIN
    y0, y1 = float(y.min()) - GROUND_MARGIN, float(y.max()) + GROUND_MARGIN
    side = max(x1 - x0, y1 - y0)
    for cell in (max(side / GROUND_MAX_CELLS, 0.5), side):
        nx, ny = int(math.ceil((x1 - x0) / cell)), int(math.ceil((y1 - y0) / cell))
        gx = x0 + cell * np.arange(nx + 1)
        gy = y0 + cell * np.arange(ny + 1)
        X, Y = np.meshgrid(gx, gy)                       # row = y, column = x
        h, _, _ = height_and_slope(tuple(float(g) for g in ground), X, Y)
        h = np.broadcast_to(h, X.shape).ravel()
        A = np.column_stack([np.ones(X.size), X.ravel(), Y.ravel()])
        if np.abs(A @ np.linalg.lstsq(A, h, rcond=None)[0] - h).max() > 1e-9:
            break                                        # not a plane: the fine grid
    return {"x0": x0, "y0": y0, "cell": cell, "nx": nx, "ny": ny,
            "heights": pack(h), "params": [float(g) for g in ground]}


def _shapes(model: Model) -> list[list[dict]]:
    out = []
    for shapes in geometry.numeric(model):
        body = []
        for s in shapes:
            d = {"kind": s["kind"], "size": s["size"], "xyz": s["xyz"],
                 "R": np.asarray(s["R"], dtype=float).ravel().tolist()}       # row-major, shape -> body
            if s["kind"] == "mesh":
                tri = read_stl(s["mesh"]) * np.asarray(s["scale"], dtype=float)
                d["triangles"] = pack(tri.reshape(-1))
                d["name"] = Path(s["mesh"]).name
            body.append(d)
        out.append(body)
    return out


def build_scene(log: Log, model: Model, ground=None, rate: float = DEFAULT_RATE, title: str | None = None,
                joints=MEASURED_JOINTS) -> Scene:
    """The page's data for a validated log (ssmm/view/logs.py read_model_log: ``joints`` the
    column suffixes of its joint entries) and a model."""
    notices: list = []
    ground = tuple(FLAT if ground is None else ground)
    if len(ground) != NGROUND:                      # pragma: no cover - callers pass derive/ground parameters
        raise LogError(f"ground: expected {NGROUND} numbers, got {len(ground)}")
    cols, joint_col, idx = _frame_columns(log, model, rate, notices, joints)
    tree = build_tree(model)
    frames0 = body_frames(model, tree)
    bodies = []
    shapes = _shapes(model)
    for i, b in enumerate(model.bodies):
        origin, axes = origin_axes(np.asarray(tree.Xtree[i], dtype=float))
        bodies.append({"name": b.name, "parent": b.parent, "origin": origin.tolist(),
                       "R": axes.ravel().tolist(),                      # joint frame axes in the parent, row-major
                       "axis": list(b.joint.direction), "kind": b.joint.kind, "column": joint_col.get(b.name),
                       "wheel": b.name in model.drive.wheels,
                       "radius": float(tree.rims[i]) if tree.rims[i] is not None else
                       (float(np.max(np.linalg.norm(np.asarray(tree.contact_points[i], float), axis=1)))
                        if b.contact_kind == "rim" else None),
                       "load": f"fn_{short(b.name)}" if f"fn_{short(b.name)}" in cols else None,
                       "shapes": shapes[i]})
    n_wheels = max(1, sum(b["wheel"] for b in bodies))
    g = float(np.linalg.norm(model.gravity)) or 9.81
    names = list(cols)
    packed = np.concatenate([np.asarray(cols[c], dtype=float) for c in names])
    data = {
        "title": title or log.path.name,
        "model": model.name,
        "log": str(log.path.name),
        "duration": float(cols["t"][-1]),
        "log_samples": int(log.n),
        "frames": {"n": int(len(idx)), "columns": names, "data": pack(packed)},
        "bodies": bodies,
        "ground": _ground(ground, cols["x"], cols["y"]),
        "static_load": total_mass(model) * g / n_wheels,          # N per wheel, the arrows' scale
        "standing_height": float(standing_height(model, tree)),
        "extent": float(max(np.linalg.norm(o) for o, _ in frames0) + 1.0),
        "plots": build_panels(log, joints, tuple(short(w) for w in model.drive.wheels)),  # panels.py
        "named_frames": named_frames(model),                      # the triads (frames.py)
    }
    return Scene(data, notices)
