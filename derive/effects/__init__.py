"""The effect library: terms a model may lack, each with a stable id.

A model file lists its active effects in an ``[effects]`` table::

    [effects.arm_viscous_friction]
    b = 120.0            # N m s/rad

    [effects.rolling_resistance]
    f_rr = 0.03
    eps = 0.05           # optional constant (default shown by `describe`)

``validate`` checks it (unknown effect id, unknown or missing parameter, value
outside the physical bounds -> ModelError naming the key); ``apply_to_model``
applies parameter changes (payload, friction) when the model is read; ``elements``
gives the force elements build_tree attaches to the tree (forces and extra states:
derive/forces.py, through which every algorithm adds them, so that the regenerated
C, NumPy and CasADi code carry them):

    H vdot + C = [0; tau + Q] + J^T (fext + F)

``ground`` gives the effective ground (ground slope).  What identification knows of an
effect (its residual channels, regressors, fit channels) is the runtime's, under the same id:
ssmm/data/effects/.  The sensor effects (imu_bias, time_offset, torque_time_offset) change
the measurements, not the machine: they are not model effects, live in the runtime only, and
a model file may not carry them.
"""
from __future__ import annotations

import importlib

from ..validate import Fields
from .base import Effect, Param  # noqa: F401

# The registry: each effect is a module derive/effects/<id>.py defining EFFECT, named here
# once, in the library's order (the order of the terms, of the force elements and their
# states, and of identification's candidates).  Every list of effects below derives from it.
LIBRARY = ("rolling_resistance", "arm_viscous_friction", "arm_coulomb_friction", "payload", "ground_slope",
           "drive_lag", "friction_change", "aero_drag", "wheel_radius", "turning_resistance")
EFFECTS: dict[str, Effect] = {e.id: e for e in (importlib.import_module(f"{__name__}.{m}").EFFECT for m in LIBRARY)}
# the runtime's sensor effects (ssmm/data/effects/<id>.py), after the model effects in its
# library: named here only so that a model file naming one is told why it may not
SENSORS = ("imu_bias", "time_offset", "torque_time_offset")
# the runtime's machine effects that the derived (rigid) tree cannot carry (ssmm/data/effects/<id>.py,
# base.Machine): identified and reported, never written into a model file
RUNTIME = ("arm_compliance",)


def validate(raw, fields: Fields, wheels: tuple = ()) -> dict:
    """The [effects] table -> {id: {name: value}} (constants filled with their defaults) on a
    machine with the wheels `wheels` (model.drive: per-wheel parameters, Effect.for_wheels);
    ``fields`` (derive/validate.py) raises the caller's error naming the key."""
    fields.table("effects", raw, expected="expected a table of [effects.<id>] tables")
    out = {}
    for eid, table in raw.items():
        key = f"effects.{eid}"
        if eid in SENSORS:
            fields.fail(key, "a measurement effect (a sensor property), not part of the machine model")
        if eid in RUNTIME:
            fields.fail(key, "identified from logs only: the derived model's joints are rigid (no term for it)")
        fields.known(key, eid, list(EFFECTS), what="effect", label="known")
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


def elements(model) -> tuple:
    """The force elements of the model's active effects (derive/forces.py), in library order:
    one per effect with a force or an extra state; attached to the tree by build_tree."""
    return tuple(e for e in (eff.element(p, model) for eff, p in active(model)) if e is not None)


def ground(model, g):
    for eff, p in active(model):
        g = eff.ground(p, g)
    return g
