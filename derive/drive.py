"""The drive layout: which joints are wheels, on which side, and which form the
manipulator — declared in the model file's ``[drive]``, never guessed from names::

    [drive]
    left = ["wheel_fl", "wheel_rl"]       # skid-steer sides (x forward, y left)
    right = ["wheel_fr", "wheel_rr"]
    manipulator = ["arm"]                 # optional: every other joint (checked if given)

Without ``[drive]`` the wheels are the bodies with a rim contact on a revolute joint,
each on the side its centre lies (y > 0 left, in the base frame), and the manipulator is
every other joint; a wheel on the centre line then asks for ``[drive]``.  Every command
reads the layout from here (scenario groups, log columns, identification channels, the
NMPC's inputs).
"""
from __future__ import annotations

from dataclasses import dataclass

KEYS = {"left", "right", "manipulator"}


@dataclass(frozen=True)
class Drive:
    left: tuple = ()          # wheel body names, model order
    right: tuple = ()
    manipulator: tuple = ()   # the other joints' body names, model order
    wheels: tuple = ()        # every wheel, model order

    def side(self, name: str) -> int:
        """+1 for a left wheel, -1 for a right one."""
        return 1 if name in self.left else -1 if name in self.right else 0

    def groups(self) -> dict:
        """Scenario groups: name -> joint names."""
        out = {"left": self.left, "right": self.right, "wheels": self.wheels, "manipulator": self.manipulator}
        return {k: v for k, v in out.items() if v}


def parse(ctx, spec, bodies, evaluate) -> Drive:
    """[drive] (or None) -> Drive; bodies: the moving bodies (model order), evaluate: expr -> float."""
    joints = [b.name for b in bodies if b.parent >= 0]
    is_wheel = {b.name: b.contact_kind == "rim" and b.joint.kind == "revolute" for b in bodies}
    if spec is None:
        left, right = [], []
        for b in bodies:
            if b.parent < 0 or not is_wheel[b.name]:
                continue
            y = evaluate(b.origin[1])
            if y == 0:
                ctx.fail("drive", f"wheel {b.name} lies on the centre line: declare the sides in [drive]")
            (left if y > 0 else right).append(b.name)
        wheels = set(left + right)
        return Drive(tuple(left), tuple(right), tuple(j for j in joints if j not in wheels),
                     tuple(j for j in joints if j in wheels))
    ctx.table("drive", spec, KEYS, {"left", "right"})
    seen: dict = {}
    for key in ("left", "right", "manipulator"):
        names = spec.get(key, [])
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            ctx.fail(f"drive.{key}", f"expected a list of joint names, got {names!r}")
        for i, n in enumerate(names):
            if n not in joints:
                ctx.fail(f"drive.{key}[{i}]", f"unknown joint {n!r} (joints: {', '.join(joints)})")
            if n in seen:
                ctx.fail(f"drive.{key}[{i}]", f"{n!r} is already in drive.{seen[n]}")
            if key != "manipulator" and not is_wheel[n]:
                ctx.fail(f"drive.{key}[{i}]", f"{n!r} is not a wheel (a revolute joint with a rim contact)")
            seen[n] = key
    for key in ("left", "right"):
        if not spec[key]:
            ctx.fail(f"drive.{key}", "a skid-steer machine needs at least one wheel on each side")
    wheels = set(spec["left"]) | set(spec["right"])
    rest = [j for j in joints if j not in wheels]
    if "manipulator" in spec:
        missing = [j for j in rest if j not in spec["manipulator"]]
        if missing:
            ctx.fail("drive.manipulator", f"joint {missing[0]!r} is neither a wheel nor in the manipulator")
    order = {n: k for k, n in enumerate(joints)}
    return Drive(tuple(sorted(spec["left"], key=order.get)), tuple(sorted(spec["right"], key=order.get)),
                 tuple(rest), tuple(j for j in joints if j in wheels))
