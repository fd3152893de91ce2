"""The measured-log format: its columns, the plausibility limits, the thresholds for gaps
and spikes, the sidecar keys (docs/identification.md, "Measured logs").  What the reader
(ssmm/data/logs.py) validates and the bag export and import (ssmm/bag) write and read."""
from __future__ import annotations

from dataclasses import dataclass

from ..sim.log import CAT_JOINTS, MEASURED_COLUMNS, short
from ..sim.log import SIDECAR, sidecar_name  # noqa: F401  (the sidecar's name: its home is the log writer's module)

# the built-in CAT 262C's columns (ssmm/sim/log.py, the one home of the column names): the
# default layout when no model is given (Layout, CAT below)
STATE_COLUMNS = MEASURED_COLUMNS[:MEASURED_COLUMNS.index("acc_x")]
IMU_COLUMNS = ["acc_x", "acc_y", "acc_z"]
COLUMNS = STATE_COLUMNS + IMU_COLUMNS
# extra columns the simulator writes (normal force per body); read when present
KNOWN_EXTRA = ["fn_base"] + [f"fn_{short(n)}" for n in CAT_JOINTS]

MIN_SAMPLES = 50
# plausibility limits per column group (SI units): beyond them a value is a logging fault; the
# joints' groups by kind (Layout.limits)
BASE_LIMITS = [(("x", "y", "z"), 1e6, "m"), (("wx", "wy", "wz"), 1e3, "rad/s"), (("vx", "vy", "vz"), 1e3, "m/s")]
JOINT_LIMITS = (("q", 1e6, ("rad", "m")), ("dq", 1e4, ("rad/s", "m/s")), ("tau", 1e7, ("N m", "N")))
SENSOR_LIMITS = [(("acc_x", "acc_y", "acc_z"), 1e4, "m/s^2"), (("t",), 1e9, "s")]
# a sample interval this many times the median (and above GAP_MIN s) is a gap in the recording
GAP_FACTOR, GAP_MIN = 10.0, 0.1
# the residual's Savitzky-Golay window [s] and order (ssmm/data/signals.py Options): a stretch
# between gaps is used when it holds STRETCH_WINDOWS windows (what prepare needs of a log)
SMOOTH_WINDOW, SMOOTH_ORDER, STRETCH_WINDOWS = 0.41, 3, 3
# isolated spikes (find_spikes): SPIKE_K neighbours each side; a deviation over SPIKE_Z robust sigma;
# vetoed when MOVING_MIN other stream(s) deviate by MOVING_Z of their own scale within one
# sample (a wheel slipping, an impact, the controller reacting: the machine moved, not a sensor),
# or when the column itself deviates so much again within SPIKE_ALONE s (a train of impacts)
SPIKE_K, SPIKE_Z, MOVING_Z, MOVING_MIN, SPIKE_ALONE = 5, 15.0, 8.0, 1, 0.25
QUAT_TOL = 1e-3
# sidecar keys we understand; others are kept and noted
META_KEYS = {"payload", "surface", "ground", "notes", "noise", "source", "model", "scenario",
             "truth", "sample_rate", "machine", "start_time"}


# --- the layout of one model's logs -------------------------------------------------------------
@dataclass(frozen=True)
class Layout:
    """The columns of a log of one machine: the base columns, then q_<j>, dq_<j>, tau_<j> for
    every joint in tau order (``wheel_`` stripped, ssmm/sim/log.py ``short``), the optional IMU
    columns and the known extra columns fn_<body> (normal forces, simulated logs only).
    ``model`` names the machine in errors; ``kinds`` gives each joint's units (a prismatic
    joint's q is in m, its tau in N)."""
    joints: tuple = ()
    kinds: tuple = ()
    model: str = ""

    @property
    def state_columns(self) -> list:
        j = self.joints
        return BASE_COLUMNS + [f"q_{n}" for n in j] + [f"dq_{n}" for n in j] + [f"tau_{n}" for n in j]

    @property
    def extra_columns(self) -> list:
        return ["fn_base"] + [f"fn_{n}" for n in self.joints]

    @property
    def limits(self) -> list:
        """The plausibility limits for these joints (rad or m, rad/s or m/s, N m or N by the joint's kind)."""
        out = list(BASE_LIMITS)
        for pre, lim, units in JOINT_LIMITS:
            for k, unit in enumerate(units):
                names = tuple(f"{pre}_{n}" for n, kd in zip(self.joints, self.kinds) if (kd == "prismatic") == bool(k))
                if names:
                    out.append((names, lim, unit))
        return out + SENSOR_LIMITS

    def whose(self) -> str:
        """' (the joints of <model>: ...)': what an error about a missing joint column adds."""
        if not self.model:
            return ""
        return f" (the model {self.model} has the joints {', '.join(self.joints)})"


BASE_COLUMNS = STATE_COLUMNS[:14]
CAT = Layout(tuple(short(n) for n in CAT_JOINTS), ("revolute",) * len(CAT_JOINTS))
COLUMN_LIMITS = CAT.limits


def layout(model) -> Layout:
    """The layout of a model's logs: its joints in tau order (derive.model.Model.joint_names),
    named as the simulator's log names them (ssmm/sim/log.py ``columns``)."""
    return Layout(tuple(short(n) for n in model.joint_names), tuple(b.joint.kind for b in model.joints),
                  f"{model.name} ({model.path})")
