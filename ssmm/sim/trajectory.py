"""What a simulation engine returns (the logged run at the log rate) and the step counts both
engines (ssmm/sim/simulate.py, ssmm/sim/mujoco_engine.py) derive from the periods."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import log as simlog
from .errors import ScenarioError, SimulationDiverged


@dataclass
class Trajectory:
    """The logged run: rows [t, q, v, tau, imu, fn per body] at the log rate."""
    rows: np.ndarray
    nq: int
    nv: int
    joint_names: tuple
    wheel_bodies: tuple
    wheel_names: tuple
    diverged: SimulationDiverged | None = None
    stats: dict = field(default_factory=dict)
    wall_time: float = 0.0
    cpu_time: float = 0.0
    final_state: np.ndarray | None = None     # full state [q, v, u] at the end of the run
    control_check: list = field(default_factory=list)   # per joint: ssmm/sim/tracking.py JointCheck
    wheel_groups: dict = field(default_factory=dict)    # front, rear, left, right -> wheel names

    @property
    def t(self):
        return self.rows[:, 0]

    @property
    def q(self):
        return self.rows[:, 1:1 + self.nq]

    @property
    def v(self):
        return self.rows[:, 1 + self.nq:1 + self.nq + self.nv]

    @property
    def tau(self):
        i = 1 + self.nq + self.nv
        return self.rows[:, i:i + self.nv - 6]

    @property
    def imu(self):
        i = 1 + self.nq + 2 * self.nv - 6
        return self.rows[:, i:i + 3]

    @property
    def fn(self):
        """normal force per body (all bodies)."""
        return self.rows[:, 1 + self.nq + 2 * self.nv - 3:]

    @property
    def fn_wheels(self):
        return self.fn[:, list(self.wheel_bodies)]

    def columns(self):
        return simlog.columns(self.joint_names, self.wheel_names)

    def table(self):
        return simlog.table(self.rows, self.nq, self.nv, self.wheel_bodies)

    def write(self, path) -> Path:
        return simlog.write_log(path, self.columns(), self.table())


def whole_steps(a: float, b: float, what_a: str = "control_period", what_b: str = "dt") -> int:
    """How many steps of b seconds make a (a whole number, else ScenarioError naming both)."""
    r = a / b
    n = round(r)
    if n < 1 or abs(r - n) > 1e-9 * max(1.0, r):
        raise ScenarioError(f"{what_a}: {a!r} s is not a whole number of {what_b} steps ({b!r} s)")
    return int(n)


def rounded_steps(duration: float, period: float) -> int:
    """The number of periods nearest to duration (at least one)."""
    return max(int(round(duration / period)), 1)
