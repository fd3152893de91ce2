"""The identification half of the effect library, under the ids of the model effects
(derive/effects: the terms, parameters and bounds) plus the sensor effects, which change the
measurements, not the machine, and live here only.

Each effect is a module ssmm/data/effects/<id>.py defining ``EFFECT`` (an ``Identified``:
ssmm/data/effects/base.py), in the library's order: the model effects' (derive.effects.LIBRARY),
the machine effects the rigid model cannot carry (derive.effects.RUNTIME: base.Machine), then
the sensors' (derive.effects.SENSORS).  Both are named there so that a model file naming one
is told why it may not.  That order is the order of identification's candidates.
"""
from __future__ import annotations

import importlib

from derive import effects as model_effects

from . import base  # noqa: F401  (base.cross_correlation)
from .base import JOINTS, Identified  # noqa: F401

LIBRARY = model_effects.LIBRARY + model_effects.RUNTIME + model_effects.SENSORS
EFFECTS: dict[str, Identified] = {e.id: e for e in (importlib.import_module(f"{__name__}.{m}").EFFECT
                                                    for m in LIBRARY)}
MEASUREMENT = [e for e in EFFECTS.values() if e.measurement]
