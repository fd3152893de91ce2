"""A scenario's controls on one model: the per-joint ``Program`` (ssmm/sim/integrate.py),
with each gain the scenario omits taken from the model (ssmm/sim/gains.py):

* ``pd``: kp, kd as given (kd 0 when only kp is given; gravity compensation off unless
  asked for), else the model's PD with gravity compensation on (unless turned off) and,
  without a rate_target, the target's own rate as the rate target; the target clipped to
  the joint's position limits when the model gives them;
* ``speed``: gain as given (tau = gain (target - dq)), else the model's PI loop
  tau = gain (target - dq) + ki (q0 + integral of target - q), which holds a speed against
  a steady load (a skid-steer turn's friction); ``target_speed`` (m/s) becomes rad/s
  through the wheel's rim radius;
* ``limit``: as given, else the joint's ``limits.effort`` (none when the model has none).
"""
from __future__ import annotations

import numpy as np

from derive.model import DEFAULT_MODEL
from derive.validate import did_you_mean

from . import gains
from .errors import ScenarioError
from .integrate import Program
from .models import load_tree


def program_of(scn, sim=None) -> Program:
    """The control program of a scenario on ``sim``'s model (None: the built-in model)."""
    model, tree = (sim.model, sim.tree) if sim is not None else load_tree(DEFAULT_MODEL)
    period = float(getattr(sim, "control_period", scn.control_period))
    names = model.joint_names
    drives = scn.bind(model)
    start = scn.initial_joints(model)
    groups = scn.groups(model)
    cache = []

    def default(n):
        if not cache:
            cache.append(gains.defaults(model, tree, [start.get(j, 0.0) for j in names], period))
        return cache[0][n]

    p = Program(len(names))
    for c, joints in zip(scn.controls, drives):
        for n in joints:
            p.set(names.index(n), field=c.where, **law(c, n, model, default, start, groups))
    return p


def law(c, n: str, model, default, start: dict, groups: dict) -> dict:
    """Program.set's arguments for joint n under control c; default(n): its gains.Default,
    start: the initial joint positions by name, groups: the model's (name -> joints)."""
    limits = model.joints[model.joint_index(n)].joint.limits
    limit = c.value("limit", n, groups)
    out = {"kp": 0.0, "kd": 0.0, "gravity_compensation": 0.0, "ff": c.ff, "qref": None, "vref": None}
    if c.type == "pd":
        kp, kd = c.value("kp", n, groups), c.value("kd", n, groups)
        gc = c.gravity_compensation
        qref, vref = _clipped(c.qref, limits), c.vref
        if kp is None:
            kp, kd, gc = default(n).kp, default(n).kd if kd is None else kd, True if gc is None else gc
            vref = rate_of(qref) if vref is None else vref
        out.update(kp=kp, kd=kd or 0.0, gravity_compensation=1.0 if gc else 0.0, qref=qref, vref=vref)
    elif c.type == "speed":
        gain = c.value("kd", n, groups)
        vref = c.vref
        if c.speed_unit == "m/s":
            r = gains.wheel_radius(model, n)
            vref = (vref[0], tuple(x / r for x in vref[1]))
        if gain is None:
            out.update(kp=default(n).ki, qref=integral_of(vref, start.get(n, 0.0)))
        out.update(kd=default(n).gain if gain is None else gain, vref=vref)
    out["limit"] = (float(limits.effort or 0.0)) if limit is None else limit
    return out


HORIZON = 1.0e4       # s: an integrated speed table runs on at its last rate this long


def rate_of(table):
    """The rate of a piecewise-linear (t, value) table: piecewise constant (a step at each
    breakpoint; zero outside)."""
    t, y = table
    if len(t) < 2:
        return ([0.0], [0.0])
    tt, yy = [t[0]], [0.0]
    for k in range(len(t) - 1):
        r = (y[k + 1] - y[k]) / (t[k + 1] - t[k]) if t[k + 1] > t[k] else 0.0
        tt += [t[k], t[k + 1]]
        yy += [r, r]
    return tuple(tt + [t[-1]]), tuple(yy + [0.0])


def integral_of(table, q0: float, pieces: int = 16):
    """q0 + the integral of a piecewise-linear (t, value) table from t = 0, as a piecewise-linear
    table (each ramp in ``pieces`` chords of its parabola), running on at the last value for
    HORIZON s (Program tables hold their end values)."""
    t, y = np.asarray(table[0], float), np.asarray(table[1], float)
    grid = [0.0] if t[0] > 0 else []
    for k in range(len(t) - 1):
        grid.extend(np.linspace(t[k], t[k + 1], pieces + 1)[:-1] if y[k + 1] != y[k] else [t[k]])
    grid = np.array(grid + [t[-1], t[-1] + HORIZON])
    fine = np.interp(grid, t, y)
    q = q0 + np.concatenate([[0.0], np.cumsum(np.diff(grid) * (fine[1:] + fine[:-1]) / 2)])
    return tuple(grid.tolist()), tuple(q.tolist())


def _clipped(table, limits):
    """A (t, value) table clipped to [lower, upper]: the same table when inside, else with the
    times where a ramp crosses a bound added (the clipped line, not a ramp to the clipped end)."""
    lo = -np.inf if limits.lower is None else limits.lower
    hi = np.inf if limits.upper is None else limits.upper
    if table is None or all(lo <= x <= hi for x in table[1]):
        return table
    t, y = list(table[0]), list(table[1])
    tt, yy = [t[0]], [y[0]]
    for k in range(len(t) - 1):
        for bound in (lo, hi):
            if np.isfinite(bound) and (y[k] - bound) * (y[k + 1] - bound) < 0:
                tt.append(t[k] + (bound - y[k]) / (y[k + 1] - y[k]) * (t[k + 1] - t[k]))
                yy.append(bound)
        tt.append(t[k + 1])
        yy.append(y[k + 1])
    order = np.argsort(tt, kind="stable")
    return tuple(float(tt[i]) for i in order), tuple(float(min(max(yy[i], lo), hi)) for i in order)


def joint_positions(names, q, positions: dict) -> np.ndarray:
    """q (joint positions, model order) with the named ones set; an unknown name is a
    one-line ScenarioError naming the model's joints."""
    q = np.array(q, dtype=float)
    for n, val in positions.items():
        if n not in names:
            raise ScenarioError(f"initial_state: unknown joint {n!r}{did_you_mean(n, names)} "
                                f"(joints: {', '.join(names)})")
        q[list(names).index(n)] = float(val)
    return q
