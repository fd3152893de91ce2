"""Disturbance wrenches declared in a scenario file: a push, a pull, a tow.

    [[disturbance]]
    body = "base"              # a body of the model ("base": its floating base, whatever its name)
    force = [0.0, 5000.0, 0.0] # N
    moment = [0.0, 0.0, 0.0]   # N m (optional)
    point = [0.5, 0.0, 0.0]    # m, body coordinates: where the force acts (optional: the body origin)
    frame = "world"            # axes of force and moment: "world" (default) or "body"
    start = 2.0                # s: acts for start <= t < stop (constant)
    stop = 2.5

The window is sampled once per control period (the force is held over it, like
the torques), so it must last at least one period; settling before t = 0 runs
without disturbances.  With ``frame = "body"`` on a wheel, force and point turn
with the wheel.

Each becomes part of ``extra_forces(t, q, v) -> fext``: one spatial force
[moment; force] per body in the body's own coordinates at its origin (the
generated functions' convention), n = p × f + m.  World axes are rotated into
the body with its orientation at the current q (derive/contact.py's transforms).
Every problem is a ``ScenarioError`` naming the field.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from derive.contact import body_poses_and_velocities
from derive.spatial import quat_to_rot

from .errors import ScenarioError

KEYS = {"body", "force", "moment", "point", "frame", "start", "stop"}
BASE = "base"                 # names the floating base of a model whose root body has another name
FRAMES = ("world", "body")


@dataclass(frozen=True)
class Disturbance:
    body: str
    force: tuple
    moment: tuple = (0.0, 0.0, 0.0)
    point: tuple = (0.0, 0.0, 0.0)
    frame: str = "world"
    start: float = 0.0
    stop: float = float("inf")


def parse(items, v) -> list[Disturbance]:
    """[[disturbance]] tables -> Disturbance list (v: the scenario's Fields, derive/validate.py)."""
    if not isinstance(items, list):
        v.fail("disturbance", "expected an array of tables [[disturbance]]")
    out = []
    for i, d in enumerate(items):
        where = f"disturbance[{i}]"
        v.table(where, d, KEYS, {"body", "start", "stop"})
        if not isinstance(d["body"], str):
            v.fail(f"{where}.body", f"expected a body name, got {d['body']!r}")
        if "force" not in d and "moment" not in d:
            v.fail(f"{where}.force", "missing key (give force, moment or both)")

        def vec(k):
            return v.numbers(f"{where}.{k}", d.get(k, [0.0, 0.0, 0.0]), 3)
        frame = v.choice(f"{where}.frame", d.get("frame", "world"), FRAMES)
        start = v.number(f"{where}.start", d["start"], lo=0)
        stop = v.number(f"{where}.stop", d["stop"])
        if not stop > start:
            v.fail(f"{where}.stop", f"must be after start = {start:g} s, got {stop:g}")
        out.append(Disturbance(d["body"], vec("force"), vec("moment"), vec("point"), frame, start, stop))
    return out


def extra_forces(disturbances: list[Disturbance], tree, where: str = "disturbance"):
    """The callable extra_forces(t, q, v) -> fext (6 nb) of the disturbances on this tree;
    a body the model does not have is a ScenarioError naming it."""
    names = list(tree.names)
    idx = []
    for k, d in enumerate(disturbances):
        if d.body == BASE and BASE not in names:          # the root body (body 0), e.g. base_link
            idx.append(0)
            continue
        if d.body not in names:
            raise ScenarioError(f"{where}[{k}].body: the model has no body {d.body!r} "
                                f"(bodies: {', '.join(names)})")
        idx.append(names.index(d.body))
    nb = tree.nb

    def fext_of(t, q, v):
        fext = np.zeros(6 * nb)
        active = [(i, d) for i, d in zip(idx, disturbances) if d.start <= t < d.stop]
        if not active:
            return fext
        X1 = None
        if any(d.frame == "world" for _, d in active):
            X1, _ = body_poses_and_velocities(tree, q, v)
            R = np.array(quat_to_rot(*q[3:7]), dtype=float)          # base -> world
        for i, d in active:
            f, m = np.array(d.force), np.array(d.moment)
            if d.frame == "world":
                Rb = R @ np.asarray(X1[i], dtype=float)[:3, :3].T     # body -> world
                f, m = Rb.T @ f, Rb.T @ m
            fext[6 * i:6 * i + 3] += m + np.cross(np.array(d.point), f)
            fext[6 * i + 3:6 * i + 6] += f
        return fext
    return fext_of
