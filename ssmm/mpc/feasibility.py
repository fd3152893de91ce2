"""Before a run: can the machine hold the manipulator along its reference at rest
(static wheel loads against the margin, holding torques against the joints' limits)?"""
from __future__ import annotations

import numpy as np

from .control_model import ControlModel
from .layout import bind
from .task import Task


class Infeasible(RuntimeError):
    """The task cannot be met; the message says why, in one line."""


def quasi_static_check(cm: ControlModel, task: Task, samples: int = 9, lay=None) -> list[str]:
    """Can the machine hold the manipulator along its reference at rest?  Static wheel
    loads against the margin and the holding torques against the joints' limits, at
    ``samples`` points of the ramp and where a joint passes 0 (an arm level: its
    largest moment)."""
    lay = lay or bind(cm, task)
    L, specs = task.limits, lay.joints
    q0, q1 = lay.joint_array("start"), lay.joint_array("target")
    shares = [np.linspace(0.0, 1.0, samples)]
    for a, b in zip(q0, q1):
        if min(a, b) < 0 < max(a, b):
            shares.append([a / (a - b)])
    worst_load, worst_q = np.inf, None
    worst_tau, worst_tq = np.zeros(len(specs)), [None] * len(specs)
    for s in np.unique(np.concatenate(shares)):
        q = q0 + (q1 - q0) * s
        _, tau, fn = cm.equilibrium(q, task.payload, task.model_ground())
        if fn.min() < worst_load:
            worst_load, worst_q = float(fn.min()), q
        for i in np.flatnonzero(np.abs(tau) > np.abs(worst_tau)):
            worst_tau[i], worst_tq[i] = tau[i], float(q[i])
    out = []
    if worst_load < L.load_margin:
        out.append(f"at rest with {_pose(specs, worst_q)} and {task.payload:g} kg the lightest wheel "
                   f"carries {worst_load:.0f} N < load margin {L.load_margin:g} N")
    for j, tau, q in zip(specs, worst_tau, worst_tq):
        if abs(tau) > j.torque:
            unit = "N m" if j.unit == "rad" else "N"
            out.append(f"holding the {j.name} at {q:.2f} {j.unit} with {task.payload:g} kg needs "
                       f"{abs(tau):.0f} {unit} > {j.name} torque limit {j.torque:g} {unit}")
    return out


def _pose(specs, q) -> str:
    """'the arm at 0.30 rad' (each joint) for the messages."""
    return ", ".join(f"the {j.name} at {qi:.2f} {j.unit}" for j, qi in zip(specs, q))
