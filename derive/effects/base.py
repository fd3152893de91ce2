"""What an effect is, on the model's side: a stable id, named parameters with units and
physical bounds (checked where a model file sets them), and the term it adds to the
derivation.  Its identification half (regressors, fit channels, what a log shows of it) is
the runtime's, under the same id: ssmm/data/effects/.

Terms (any subset; every hook is scalar-generic: float, SymPy, SymEngine, CasADi):

* ``joint_force(p, model, q, v, let)`` -> generalized force on the joints
  (nv - 6 entries, added to tau: H vdot + C = [0; tau + Q]);
* ``body_force(p, model, q, v, fn_body, let)`` -> external spatial forces
  (6 per body, [moment; force] in the body frame, added to fext).  ``fn_body`` is
  the total normal contact force per body inside ``state_derivative`` and None
  elsewhere: an effect that needs it returns None when it is missing;
* ``n_states(model)`` / ``state_rate(p, model, q, v, z, tau, let)`` -> (tau applied, zdot):
  extra states appended to the simulator state after the contact states;
* ``modify_model(p, model)`` -> Model (a parameter change: payload, friction);
* ``ground(p, ground)`` -> ground parameters (derive/ground.py layout).

An active effect with a force or a state becomes a force element of the model's tree
(``element``; derive/forces.py), through which every algorithm adds it.
"""
from __future__ import annotations

from dataclasses import dataclass

from .. import scalar as sc
from ..errors import ModelError
from ..forces import ForceElement
from ..validate import Fields


@dataclass(frozen=True)
class Param:
    name: str
    unit: str
    lo: float
    hi: float
    doc: str
    default: float | None = None       # value when the model file omits it (None: required)

    def check(self, where: str, value, fields: Fields) -> float:
        """value as a float within the physical bounds; else ``fields``' error naming ``where``."""
        return fields.number(where, value, lo=self.lo, hi=self.hi, unit=self.unit, bounds="the physical bounds")


class Effect:
    id: str = ""
    title: str = ""
    kind: str = ""               # generalized_force | contact_force | parameter | ground | state
    params: tuple = ()           # parameters (Param), identified or set in the model file
    constants: tuple = ()        # fixed constants with defaults (Param), may be set in the model file
    options: tuple = ()          # named non-numeric options of the model file's table (JointEffect: "joint")
    nstates: int = 0             # extra states (``n_states``)

    def applies(self, model) -> bool:
        """Whether the effect can describe this machine (default: any)."""
        return True

    def for_wheels(self, wheels: tuple) -> "Effect":
        """This effect on a machine with the wheels `wheels` (model.drive order): itself, unless
        its parameters are per wheel (then an instance with one parameter per wheel)."""
        return self

    def for_model(self, model) -> "Effect":
        """``for_wheels`` with the model's declared wheels (model.drive)."""
        return self.for_wheels(tuple(getattr(getattr(model, "drive", None), "wheels", ())))

    # --- model terms (defaults: none) -------------------------------------------------
    def joint_force(self, p, model, q, v, let):
        return None

    def body_force(self, p, model, q, v, fn_body, let):
        return None

    def modify_model(self, p, model):
        return model

    def ground(self, p, ground):
        return ground

    def n_states(self, model) -> int:
        return self.nstates

    def state_rate(self, p, model, q, v, z, tau, let):
        raise NotImplementedError

    def has_force(self) -> bool:
        """Whether the effect overrides a force hook (joint_force or body_force)."""
        return any(getattr(type(self), h) is not getattr(Effect, h) for h in ("joint_force", "body_force"))

    def element(self, p, model) -> ForceElement | None:
        """The force element of this effect with the values `p` on `model` (derive/forces.py):
        its forces and its extra states bound to them; None when it adds neither."""
        n = self.n_states(model)
        if not (self.has_force() or n):
            return None
        return ForceElement(self.id,
                            joint_force=lambda q, v, let: self.joint_force(p, model, q, v, let),
                            body_force=lambda q, v, fn_body, let: self.body_force(p, model, q, v, fn_body, let),
                            nstates=n,
                            state_rate=(lambda q, v, z, tau, let: self.state_rate(p, model, q, v, z, tau, let))
                            if n else None)


# --- helpers shared by the effects --------------------------------------------------------
tanh = sc.tanh          # SymPy, CasADi or NumPy by the argument (derive/scalar.py)


class JointEffect(Effect):
    """An effect in one manipulator joint: the option ``joint`` names it (default the model's
    first manipulator joint, model.drive.manipulator; the CAT's ``arm``)."""
    options = ("joint",)

    def joint_of(self, p, model) -> str:
        """The joint the effect acts in: its ``joint`` option, else the first manipulator joint."""
        j = (p or {}).get("joint")
        if j is not None:
            return j
        manip = tuple(model.drive.manipulator)
        if not manip:
            raise ModelError(f"{model.path}: effects.{self.id}: the model has no manipulator joint "
                             "(drive.manipulator) to act in")
        return manip[0]

    def modify_model(self, p, model):
        """(no change of the model: checks that ``joint`` names a manipulator joint)"""
        j = p.get("joint")
        manip = model.drive.manipulator
        if j is not None and j not in manip:
            raise ModelError(f"{model.path}: effects.{self.id}.joint: {j!r} is not a manipulator joint "
                             f"(drive.manipulator: {', '.join(manip) or 'none'})")
        return model


def joint_index(model, name: str) -> int:
    """Index of a joint (body name) in tau (0-based over the non-root bodies)."""
    names = [b.name for b in model.bodies]
    if name not in names or names.index(name) == 0:
        raise KeyError(name)
    return names.index(name) - 1


def wheels(model) -> list:
    """(body index, rim radius) of every wheel (a body with a rim contact)."""
    hit = _WHEELS.get((id(model.bodies), id(model.parameters)))
    if hit is not None and hit[0] is model.bodies and hit[1] is model.parameters:
        return list(hit[2])
    vals = model.parameters
    out = []
    for i, b in enumerate(model.bodies):
        if b.contact_kind == "rim":
            out.append((i, float(b.rim_radius.xreplace(vals))))
    if len(_WHEELS) >= 16:
        _WHEELS.pop(next(iter(_WHEELS)))
    _WHEELS[(id(model.bodies), id(model.parameters))] = (model.bodies, model.parameters, tuple(out))
    return out


# the numeric effect terms ask for the wheels every control period (a simulator's hook): the
# last few answers by the bodies and parameters they were computed from (held, so that their
# ids stay theirs; a Model is never changed in place)
_WHEELS: dict = {}


def zeros(n):
    return [0] * n
