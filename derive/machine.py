"""The constant description of a machine (Pinocchio's model): bodies, contact constants,
named frames, effects and drive layout, as derive/model.py reads them from a model file."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from . import drive as drive_lib
from .fixed import Frame
from .joints import Joint
from .paths import DEFAULT_MODEL, GENERATED


def generated_dir(model) -> Path:
    """Where a model's generated code lives: generated/ for the built-in model, else
    generated/<name>/ beside its model file (never the built-in set)."""
    if Path(model.path).resolve() == DEFAULT_MODEL.resolve():
        return GENERATED
    return Path(model.path).parent / "generated" / model.name


@dataclass(frozen=True)
class Body:
    name: str
    parent: int                     # index into Model.bodies, -1 for the root
    joint: Joint
    origin: tuple                   # joint frame origin in the parent frame (exprs)
    rotation: tuple                 # fixed rotation of the joint frame: (axis, angle expr) pairs
    mass: sp.Expr
    com: tuple                      # centre of mass in the body frame (exprs)
    inertia: tuple                  # 3x3 about the com, body frame (exprs, row-major)
    idealised: bool
    contact_points: tuple           # contact points in the body frame (tuples of exprs)
    contact_kind: str               # "none", "box_corners", "rim", "points"
    rim_radius: sp.Expr | None = None   # for contact_kind == "rim"
    geometry: tuple = ()            # visual/collision shapes (derive/geometry.py); not in the dynamics


@dataclass(frozen=True)
class ContactParams:
    stiffness: float
    damping: float
    friction: float
    wheel_points: int
    wheel_contact: str


@dataclass(frozen=True)
class Model:
    """Constant description of a machine (Pinocchio's 'model'): no state."""
    name: str
    path: Path
    source_hash: str
    parameters: dict = field(repr=False)     # sympy.Symbol -> float
    gravity: tuple = (0.0, 0.0, -9.81)
    contact: ContactParams | None = None
    bodies: tuple = ()
    effects: dict = field(default_factory=dict, repr=False)   # [effects]: id -> {parameter: value}
    payload: tuple | None = None    # (body index, mass expr, position exprs in the body frame)
    runtime: tuple = ()             # [parameters] runtime: names read at run time (``params``)
    frames: tuple = ()              # named frames (derive/fixed.py): fixed bodies, [[frame]]
    drive: drive_lib.Drive = drive_lib.Drive()    # wheels, sides, manipulator (derive/drive.py)

    @property
    def joints(self):
        return [b for b in self.bodies if b.parent >= 0]

    @property
    def nq(self) -> int:
        return 7 + len(self.joints)

    @property
    def nv(self) -> int:
        return 6 + len(self.joints)

    @property
    def joint_names(self) -> tuple:
        """The joints' (bodies') names in model order: the order of tau, q[7:] and v[6:]."""
        return tuple(b.name for b in self.joints)

    def frame(self, name: str) -> Frame:
        """A named frame: a body's own frame or one of ``frames``."""
        for k, b in enumerate(self.bodies):
            if b.name == name:
                return Frame(name, k, (0, 0, 0), ())
        for f in self.frames:
            if f.name == name:
                return f
        raise KeyError(f"{self.path}: no body or frame named {name!r}")

    def joint_index(self, body: str) -> int:
        """Index of the joint of the body named `body` among the joints (body order):
        its entry in tau."""
        names = [b.name for b in self.joints]
        if body not in names:
            raise KeyError(f"{self.path}: no joint body named {body!r}")
        return names.index(body)

    def q_index(self, body: str) -> int:
        """Entry of the body's joint angle in q (after the base's position and quaternion)."""
        return self.nq - len(self.joints) + self.joint_index(body)

    def v_index(self, body: str) -> int:
        """Entry of the body's joint rate in v (after the base's angular and linear velocity)."""
        return self.nv - len(self.joints) + self.joint_index(body)

    def symbol(self, name: str) -> sp.Symbol:
        for s in self.parameters:
            if s.name == name:
                return s
        raise KeyError(name)

    def values(self) -> dict:
        """Parameter name -> float."""
        return {s.name: v for s, v in self.parameters.items()}

    def value_of(self, name: str) -> float:
        """The value of a parameter or of a contact constant (RUNTIME_CONTACT)."""
        vals = self.values()
        return float(vals[name]) if name in vals else float(getattr(self.contact, name))

    def runtime_defaults(self) -> list[float]:
        """The baked-in value of each run-time parameter (the default of ``params``)."""
        return [self.value_of(n) for n in self.runtime]
