"""The simulation log: CSV in the schema of measured logs, plus simulation-only columns.

Columns of a model (``columns(model.joint_names, model.drive.wheels)``: one q_, dq_ and
tau_ column for each of the model's joints, in its order; the measured-log schema)::

    t, x, y, z, qw, qx, qy, qz, wx, wy, wz, vx, vy, vz,
    q_<joint> ..., dq_<joint> ..., tau_<joint> ..., acc_x, acc_y, acc_z

then, for simulation only, ``fn_<wheel>`` for each of the model's wheels (total normal
force of each wheel).  Units SI; x, y, z and the quaternion (F1 -> world) are the base
pose, w and v the base angular velocity and the velocity of the F1 origin in F1,
q_*/dq_* joint angles and rates, tau_* applied joint torques, acc_* the IMU
specific force (acceleration minus gravity) at the F1 origin in F1.  A joint
``wheel_xx`` gives the column suffix ``xx``; other joints keep their name.

Rows are written with ``repr`` of each float (shortest round-trip form), so the
same run gives a byte-identical file; the time column is rounded to 1e-9 s.
The file is written atomically.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from derive.paths import DEFAULT_MODEL

from ..transaction import write_atomic

BASE_COLUMNS = ["t", "x", "y", "z", "qw", "qx", "qy", "qz", "wx", "wy", "wz", "vx", "vy", "vz"]


SIDECAR = ".ssmm-meta.json"          # LOG.csv -> LOG.ssmm-meta.json (ssmm/data/logs.py reads old names too)


def sidecar_name(path: Path) -> Path:
    """Where a log's metadata sidecar is written: ``LOG.ssmm-meta.json`` beside ``LOG.csv``,
    a name no one writes by accident (``LOG.json`` is where ``ssmm identify LOG.csv --json
    > LOG.json`` puts its answer, and the shell empties it first)."""
    path = Path(path)
    return path.with_name(path.stem + SIDECAR)


def short(joint: str) -> str:
    return joint[len("wheel_"):] if joint.startswith("wheel_") else joint


def columns(joint_names, wheel_names) -> list[str]:
    j = [short(n) for n in joint_names]
    return (BASE_COLUMNS + [f"q_{n}" for n in j] + [f"dq_{n}" for n in j] + [f"tau_{n}" for n in j]
            + ["acc_x", "acc_y", "acc_z"] + [f"fn_{short(n)}" for n in wheel_names])


def builtin_joints(path: Path = DEFAULT_MODEL) -> tuple[tuple, tuple]:
    """(joints in tau order, wheels) of the built-in model file, read from its [[body]] tables
    without the derivation: the enabled bodies after the base on a moving joint, the wheels
    those with a rim contact (tests/test_log_layout.py holds it to derive.model's reading)."""
    with open(path, "rb") as f:
        bodies = tomllib.load(f)["body"][1:]
    moving = [b for b in bodies if b.get("enabled", True) and b["joint"] != "fixed"]
    return (tuple(b["name"] for b in moving),
            tuple(b["name"] for b in moving if "rim" in b.get("contact", {})))


# The built-in model's columns (models/cat262c.toml), the documented default of the measured-log
# schema: every writer in ssmm/sim names its columns from its model, columns(model.joint_names,
# model.drive.wheels).
CAT_JOINTS, CAT_WHEELS = builtin_joints()
MEASURED_COLUMNS = columns(CAT_JOINTS, ())
SIM_COLUMNS = [f"fn_{short(n)}" for n in CAT_WHEELS]


def table(rows: np.ndarray, nq: int, nv: int, wheel_bodies) -> np.ndarray:
    """Log rows of the C loop [t, q, v, tau, imu, fn per body] -> the columns above
    (base pose, base velocities, joint angles, joint rates, ...)."""
    rows = np.atleast_2d(rows)
    ntau = nv - 6
    iv = 1 + nq
    i_fn = 1 + nq + nv + ntau + 3
    idx = ([0] + list(range(1, 8)) + list(range(iv, iv + 6)) + list(range(8, 1 + nq))
           + list(range(iv + 6, iv + nv)) + list(range(1 + nq + nv, i_fn)) + [i_fn + b for b in wheel_bodies])
    return rows[:, idx]


@dataclass(frozen=True)
class RowLayout:
    """Where each quantity of a model sits in a log row of the C loop,
    [t, q (nq), v (nv), tau (nv - 6), imu (3), fn per body (nb)]: the floating base's
    pose and velocity first, then one entry per joint in body order (derive.model.Model:
    nq = 7 + joints, nv = 6 + joints; tau has one entry per joint)."""
    nq: int
    nv: int
    joint_names: tuple          # bodies 1.. (one joint each)
    wheel_bodies: tuple         # the bodies whose normal force the log's fn_* columns carry

    @classmethod
    def of(cls, model, wheel_bodies) -> RowLayout:
        return cls(model.nq, model.nv, tuple(b.name for b in model.bodies[1:]), tuple(wheel_bodies))

    @property
    def nb(self) -> int:
        return 1 + len(self.joint_names)

    @property
    def width(self) -> int:
        return 1 + self.nq + self.nv + len(self.joint_names) + 3 + self.nb

    def base(self, name: str) -> int:
        """Column of a base pose or velocity entry (BASE_COLUMNS: x ... qz, wx ... vz)."""
        k = BASE_COLUMNS.index(name) - 1
        nq_base = self.nq - len(self.joint_names)
        return 1 + k if k < nq_base else 1 + self.nq + k - nq_base

    def joint_q(self, joint: str) -> int:
        return 1 + self.nq - len(self.joint_names) + self.joint_names.index(joint)

    def joint_v(self, joint: str) -> int:
        return 1 + self.nq + self.nv - len(self.joint_names) + self.joint_names.index(joint)

    def joint_tau(self, joint: str) -> int:
        return 1 + self.nq + self.nv + self.joint_names.index(joint)

    @property
    def tau(self) -> slice:
        return slice(1 + self.nq + self.nv, 1 + self.nq + self.nv + len(self.joint_names))

    @property
    def wheel_tau(self) -> list:
        """Columns of the wheels' joint torques."""
        return [self.joint_tau(self.joint_names[b - 1]) for b in self.wheel_bodies]

    @property
    def wheel_fn(self) -> list:
        """Columns of the wheels' normal forces."""
        i_fn = self.width - self.nb
        return [i_fn + b for b in self.wheel_bodies]

    def columns(self) -> list[str]:
        return columns(self.joint_names, [self.joint_names[b - 1] for b in self.wheel_bodies])

    def table(self, rows: np.ndarray) -> np.ndarray:
        return table(rows, self.nq, self.nv, self.wheel_bodies)


def format_csv(cols: list[str], data: np.ndarray) -> str:
    out = [",".join(cols)]
    for r in data:
        vals = [repr(round(float(r[0]), 9))] + [repr(float(x)) for x in r[1:]]
        out.append(",".join(vals))
    return "\n".join(out) + "\n"


def write_log(path: Path | str, cols: list[str], data: np.ndarray) -> Path:
    path = Path(path)
    write_atomic(path, format_csv(cols, data))
    return path


def read_log(path: Path | str) -> dict[str, np.ndarray]:
    """column name -> values."""
    path = Path(path)
    with open(path, encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {c: data[:, i] for i, c in enumerate(header)}
