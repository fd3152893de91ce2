"""Key figures of one simulated run (``ssmm sweep``), from its trajectory.

* ``min_wheel_load`` [N]: the smallest normal force on any wheel over the run;
* ``tipover_margin`` [-]: min over time of the most unloaded side's share,
  min over the front, rear, left and right wheel groups of the group's load over its share
  of an even load (the total times its wheels over all wheels: half the total for a pair
  of four): 1 when the load is even, 0 when a group of wheels is off the ground (the
  machine then pivots about the opposite axle or track — the static stability criterion
  of a four-wheeled vehicle, e.g. Papadopoulos and Rey, ICRA 1996, in its force form);
  the groups are the model's (the trajectory's ``wheel_groups``: left and right from its
  [drive], front and rear from the wheels' positions, ssmm/sim/scenario.py);
* ``peak_pitch`` [rad]: the largest |pitch| of the base (ZYX Euler angles of q);
* ``path_error`` [m]: the largest horizontal distance between the run and the
  sweep's nominal run (the scenario as written) at the same time;
* ``liftoff_time`` [s]: total time with at least one wheel below ``LIFTOFF_SHARE``
  of its static load; ``first_liftoff`` [s]: when that first happens (NaN: never).

A run fails (``failed``) when it diverged or the tip-over margin reached 0.
"""
from __future__ import annotations

import math

import numpy as np

LIFTOFF_SHARE = 0.01          # a wheel below 1 % of its static load is off the ground
NAMES = ("min_wheel_load", "tipover_margin", "peak_pitch", "path_error", "liftoff_time", "first_liftoff")


def pitch(q: np.ndarray) -> np.ndarray:
    """Pitch of quaternions [qw, qx, qy, qz] (rows), ZYX convention."""
    w, x, y, z = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
    return np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))


def kpis(traj, nominal_xy: np.ndarray | None = None) -> dict:
    """The key figures of a trajectory (ssmm.sim.simulate.Trajectory)."""
    fn = np.asarray(traj.fn_wheels, dtype=float)
    names = list(traj.wheel_names)
    t = np.asarray(traj.t, dtype=float)
    total = fn.sum(axis=1)
    groups = [ws for ws in traj.wheel_groups.values() if ws and all(w in names for w in ws)]
    # each group's load against its share of an even load (half the total for a pair of four)
    side = [fn[:, [names.index(w) for w in ws]].sum(axis=1) / np.maximum(total * len(ws) / len(names), 1e-9)
            for ws in groups]
    margin = np.min(np.vstack(side), axis=0) if side else np.full(len(t), np.nan)
    static = np.mean(fn[: max(1, min(len(t), 10))], axis=0)       # the settled loads at t = 0
    off = np.any(fn < LIFTOFF_SHARE * np.maximum(static, 1e-9), axis=1)
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0))
    xy = traj.q[:, :2]
    if nominal_xy is not None:
        n = min(len(xy), len(nominal_xy))
        err = float(np.max(np.linalg.norm(xy[:n] - nominal_xy[:n], axis=1))) if n else math.nan
    else:
        err = math.nan
    out = {"min_wheel_load": float(fn.min()), "tipover_margin": float(np.min(margin)),
           "peak_pitch": float(np.max(np.abs(pitch(traj.q)))), "path_error": err,
           "liftoff_time": float(np.sum(dt[off])), "first_liftoff": float(t[np.argmax(off)]) if off.any() else math.nan}
    out["failed"] = bool(traj.diverged is not None or out["tipover_margin"] <= 0.0)
    return out
