"""The effect library: terms a model may lack, each with a stable id.

A model file lists its active effects in an ``[effects]`` table::

    [effects.arm_viscous_friction]
    b = 120.0            # N m s/rad

    [effects.rolling_resistance]
    f_rr = 0.03
    eps = 0.05           # optional constant (default shown by `describe`)

``validate`` checks it (unknown effect id, unknown or missing parameter, value
outside the physical bounds -> ModelError naming the key); ``apply_to_model``
applies parameter changes (payload, friction); the derivation (derive/emit/
functions.py, derive/simulation.py) adds the other terms through the hooks below,
so that the regenerated C, NumPy and CasADi code carry them:

    H vdot + C = [0; tau + Q_joint] + J^T (fext + F_body)

``joint_force`` / ``body_force`` give Q_joint and F_body (summed over the active
effects), ``ground`` the effective ground, ``state_rate`` the state extension
(drive lag).  Measurement effects (imu_bias, time_offset, torque_time_offset) belong to the sensors,
not the machine: identification reports them, a model file may not carry them.
"""
from __future__ import annotations

import importlib

import numpy as np

from .. import dynamics as dyn
from ..validate import Fields
from .base import Effect, Param  # noqa: F401

# The registry: each effect is a module derive/effects/<id>.py defining EFFECT, named here
# once, in the library's order (the order of the terms, of the state extension and of the
# identification's candidates).  Every list of effects below derives from it.
LIBRARY = ("rolling_resistance", "arm_viscous_friction", "arm_coulomb_friction", "payload", "ground_slope",
           "drive_lag", "friction_change", "aero_drag", "wheel_radius", "turning_resistance", "imu_bias",
           "time_offset", "torque_time_offset")
EFFECTS: dict[str, Effect] = {e.id: e for e in (importlib.import_module(f"{__name__}.{m}").EFFECT for m in LIBRARY)}
PHYSICAL = [e for e in EFFECTS.values() if not e.measurement]
MEASUREMENT = [e for e in EFFECTS.values() if e.measurement]
# the effects whose whole term is a force (generalized or at the contacts): a simulator adds them as one
FORCES = [e for e in PHYSICAL if e.kind in ("generalized_force", "contact_force")]


def validate(raw, fields: Fields, wheels: tuple = ()) -> dict:
    """The [effects] table -> {id: {name: value}} (constants filled with their defaults) on a
    machine with the wheels `wheels` (model.drive: per-wheel parameters, Effect.for_wheels);
    ``fields`` (derive/validate.py) raises the caller's error naming the key."""
    fields.table("effects", raw, expected="expected a table of [effects.<id>] tables")
    out = {}
    for eid, table in raw.items():
        key = f"effects.{eid}"
        if eid in EFFECTS and EFFECTS[eid].measurement:
            fields.fail(key, "a measurement effect (a sensor property), not part of the machine model")
        fields.known(key, eid, [e.id for e in PHYSICAL], what="effect", label="known")
        eff = EFFECTS[eid].for_wheels(wheels)
        known = {p.name: p for p in eff.params + eff.constants}
        fields.table(key, table, {**known, **{o: o for o in eff.options}}, what="parameter",
                     expected="expected a table of parameter values")
        vals = {}
        for p in eff.params:
            if p.name not in table and p.default is None:
                fields.fail(f"{key}.{p.name}", f"missing parameter [{p.unit}]")
            vals[p.name] = p.check(f"{key}.{p.name}", table.get(p.name, p.default), fields)
        for p in eff.constants:
            vals[p.name] = p.check(f"{key}.{p.name}", table.get(p.name, p.default), fields)
        for o in eff.options:              # a joint's name (JointEffect), checked against the model's joints
            if o in table:
                if not isinstance(table[o], str):
                    fields.fail(f"{key}.{o}", f"expected a joint name, got {table[o]!r}")
                vals[o] = table[o]
        out[eid] = vals
    return out


def active(model):
    """[(effect, values)] in library order."""
    fx = getattr(model, "effects", None) or {}
    return [(EFFECTS[eid].for_model(model), fx[eid]) for eid in EFFECTS if eid in fx]


def apply_to_model(model):
    for eff, p in active(model):
        model = eff.modify_model(p, model)
    return model


def _sum(parts):
    parts = [p for p in parts if p is not None]
    if not parts:
        return None
    out = list(parts[0])
    for p in parts[1:]:
        out = [a + b for a, b in zip(out, p)]
    return out


def joint_force(model, tree, q, v, let=lambda x: x):
    """Sum of the active effects' generalized joint forces (nv - 6) or None."""
    return _sum(eff.joint_force(p, model, tree, q, v, let) for eff, p in active(model))


def body_force(model, tree, q, v, fn_body=None, let=lambda x: x):
    """Sum of the active effects' external body forces (6 nb) or None."""
    return _sum(eff.body_force(p, model, tree, q, v, fn_body, let) for eff, p in active(model))


def ground(model, g):
    for eff, p in active(model):
        g = eff.ground(p, g)
    return g


def n_states(model) -> int:
    return sum(eff.n_states(model) for eff, _ in active(model) if eff.kind == "state")


def state_rate(model, tree, z, tau, let=lambda x: x):
    """(applied tau, dz/dt) for the state extension z (n_states entries)."""
    zdot, k = [], 0
    for eff, p in active(model):
        if eff.kind != "state":
            continue
        n = eff.n_states(model)
        tau, zd = eff.state_rate(p, model, tree, list(z[k:k + n]), tau, let)
        zdot.extend(zd)
        k += n
    return tau, zdot


# --- the one place the effect terms enter the equations of motion ---------------------------
#     H vdot + C = [0; tau + Q_joint] + J^T (fext + F_body)
def applied(model, tree, q, v, tau, fext, fn_body=None, let=lambda x: x):
    """(tau + Q_joint, fext + F_body): the joint torques and body wrenches the model's active
    effects add.  ``fn_body`` (the total normal contact force per body) is given inside the
    simulator's right-hand side and None in the contact-free functions, where the effects that
    need it (rolling resistance) add nothing.  The inputs themselves come back when no active
    effect has a term, so that the code of a model without effects is unchanged."""
    tq = joint_force(model, tree, q, v, let)
    fb = body_force(model, tree, q, v, fn_body, let)
    if tq is not None:
        tau = _add(tau, tq)
    if fb is not None:
        fext = _add(fext, fb)
    return tau, fext


def rnea(model, tree, q, v, vdot, fext, gravity, let=lambda x: x):
    """Inverse dynamics with the active effects: [base wrench; joint torques] tau such that
    H vdot + C = [0; tau + Q_joint] + J^T (fext + F_body), i.e. RNEA with F_body minus Q_joint."""
    q_joint, fext = applied(model, tree, q, v, np.zeros(len(v) - 6, dtype=int), fext, None, let)
    out = dyn.rnea(tree, q, v, vdot, fext, gravity, let)
    if not any(_nonzero(e) for e in q_joint):
        return out
    return np.concatenate([out[:6], _add(out[6:], [-e for e in q_joint])])


def bias_forces(model, tree, q, v, fext, gravity, let=lambda x: x):
    """C(q, v) with the active effects: H vdot + C = [0; tau]."""
    v = np.asarray(v)
    return rnea(model, tree, q, v, np.zeros(len(v), dtype=v.dtype), fext, gravity, let)


def _add(a, b):
    """a + b elementwise, as an object array when either holds symbols, else as floats."""
    return np.array([x + y for x, y in zip(a, b)], dtype=object if _symbolic(a, b) else float)


def _nonzero(e) -> bool:
    return not (isinstance(e, (int, float, np.integer, np.floating)) and e == 0)


def _symbolic(*xs) -> bool:
    for x in xs:
        a = np.asarray(x, dtype=object)
        if any(not isinstance(e, (int, float)) and not np.isscalar(e) or
               type(e).__module__.startswith(("sympy", "casadi")) for e in a.ravel()):
            return True
    return False
