"""The registry of code-generation targets: one entry a target, keyed by the name the
runtime loads it by (``ssmm.load_model(name, backend=...)``).

A target is one folder here (derive/emit/targets/<folder>/, named as its files' folder in
generated/): its printer (``printer.py``, a subclass of derive/emit/printers.py's shared walk),
its templates (``*.j2``, layout only), its configuration (``__init__.py``: a ``Target`` saying
how element i of an input is read, which templates render which files by role — "source",
"header" — with paths relative to generated/ and ``{model}`` the model's name, and which of
those files the runtime loads) and a README.  Whoever needs a generated file's path asks
``TARGETS[name].path(model, role)``.  derive/emit/render.py renders every target;
ssmm/backends/ gives each one a backend class under the same name (and refuses a target
without one).  Adding a target: docs/extending.md.
"""
from __future__ import annotations

from . import c, casadi, python
from .base import FOLDER, Target, indexed, last_axis  # noqa: F401  (their home is base.py)

TARGETS: dict[str, Target] = {t.name: t for t in (c.TARGET, python.TARGET, casadi.TARGET)}
