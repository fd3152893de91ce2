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
* ``n_states(model)`` / ``state_rate(p, model, z, tau, let)`` -> (tau applied, zdot):
  extra states appended to the simulator state after the contact states;
* ``modify_model(p, model)`` -> Model (a parameter change: payload, friction);
* ``ground(p, ground)`` -> ground parameters (derive/ground.py layout).

An active effect with a force or a state becomes a force element of the model's tree
(``element``; derive/forces.py), through which every algorithm adds it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import scalar as sc
from ..errors import ModelError
from ..forces import ForceElement
from ..validate import Fields


# in an effect's ``channels``: the channel of each manipulator joint (named after the joint)
JOINTS = "joints"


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
    params: tuple = ()           # identified parameters (Param)
    constants: tuple = ()        # fixed constants with defaults (Param), may be set in the model file
    channels: tuple = ()         # residual channels the effect shows in (JOINTS: the manipulator joints', channels_on)
    options: tuple = ()          # named non-numeric options of the model file's table (JointEffect: "joint")
    # the channels whose data determine the parameters (None: all of ``channels``); the others
    # carry the effect's prediction at those values but do not pull the estimate (a channel
    # whose first-order regressor is biased)
    fit_channels: tuple | None = None
    linear: bool = True
    measurement: bool = False    # a sensor effect: reported apart, never written into the model
    in_inverse_dynamics: bool = False   # its term is part of the derived inverse dynamics
    nstates: int = 0
    excite: str = ""             # the manoeuvre that shows this effect most clearly
    theta0: tuple = ()           # nonlinear effects: starting point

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

    def unit_of(self, name: str) -> str:
        """The unit of the parameter `name` ("" if it has none of that name)."""
        return next((p.unit for p in self.params + self.constants if p.name == name), "")

    def channels_on(self, joints, const=None) -> tuple:
        """The residual channels on a machine with the manipulator joints `joints`: ``channels``
        with JOINTS standing for every manipulator joint's channel (each named after its joint)."""
        out = []
        for c in self.channels:
            out += list(joints) if c == JOINTS else [c]
        return tuple(out)

    def fits_on(self, channel: str) -> bool:
        """Whether the data of this channel take part in fixing the parameters (fit_channels)."""
        return self.fit_channels is None or channel in self.fit_channels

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

    def state_rate(self, p, model, z, tau, let):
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
                            state_rate=(lambda z, tau, let: self.state_rate(p, model, z, tau, let)) if n else None)

    # --- identification ----------------------------------------------------------------
    def regressors(self, sig, const) -> dict:
        raise NotImplementedError

    def contribution(self, sig, theta, const) -> dict:
        """Channel contributions for parameters theta (linear effects: X theta + x0)."""
        out = {}
        for ch, (X, x0) in self.regressors(sig, const).items():
            y = X @ np.asarray(theta, dtype=float)
            out[ch] = y if x0 is None else y + x0
        return out

    def resolution(self, sig) -> dict:
        """{parameter: the smallest magnitude a log sampled like sig resolves at all} (default
        none): an estimate below it is negligible, whatever its statistics."""
        return {}

    def negligible(self, values: dict, sig) -> bool:
        res = self.resolution(sig)
        return any(abs(values[k]) < r for k, r in res.items())

    def model_values(self, theta, model) -> dict:
        """Identified theta -> the parameter values written into the model file."""
        return {p.name: float(x) for p, x in zip(self.params, theta)}

    def describe(self) -> dict:
        return {"id": self.id, "title": self.title, "kind": self.kind,
                "parameters": {p.name: {"unit": p.unit, "bounds": [p.lo, p.hi], "doc": p.doc}
                               for p in self.params},
                "constants": {p.name: {"unit": p.unit, "default": p.default, "doc": p.doc}
                              for p in self.constants},
                "channels": list(self.channels), "measurement": self.measurement}


# --- helpers shared by the effects --------------------------------------------------------
tanh = sc.tanh          # SymPy, CasADi or NumPy by the argument (derive/scalar.py)


class JointEffect(Effect):
    """An effect in one manipulator joint: the option ``joint`` names it (default the model's
    first manipulator joint, model.drive.manipulator; the CAT's ``arm``).  Its only channel is
    that joint's."""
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

    def channels_on(self, joints, const=None) -> tuple:
        j = (const or {}).get("joint") or (joints[0] if joints else None)
        return (j,) if j in joints else ()

    def modify_model(self, p, model):
        """(no change of the model: checks that ``joint`` names a manipulator joint)"""
        j = p.get("joint")
        manip = model.drive.manipulator
        if j is not None and j not in manip:
            raise ModelError(f"{model.path}: effects.{self.id}.joint: {j!r} is not a manipulator joint "
                             f"(drive.manipulator: {', '.join(manip) or 'none'})")
        return model

    def joint_channel(self, sig, const) -> str:
        """The channel (= joint name) of this effect on the log's machine."""
        return (const or {}).get("joint") or sig.geom.joints[0]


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


def cross_correlation(a, b, maxlag: int):
    """(lags, c): c[k] = Σ_t a(t) b(t - lags[k]) / (|a| |b|) for lags -maxlag … maxlag
    (FFT, zero-padded; a peak at lag L means a follows b by L samples)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    size = 1 << int(np.ceil(np.log2(2 * len(a))))
    xc = np.fft.irfft(np.fft.rfft(a, size) * np.conj(np.fft.rfft(b, size)), size)
    lags = np.arange(-maxlag, maxlag + 1)
    norm = math.sqrt(float(np.dot(a, a)) * float(np.dot(b, b))) or 1.0
    return lags, xc[lags % size] / norm
