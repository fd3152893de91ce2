"""The registry of code-generation targets: one entry a target, keyed by the name the
runtime loads it by (``ssmm.load_model(name, backend=...)``).

A target says how its code is printed (printer, how element i of an input is read), which
templates render which files (paths relative to generated/, ``{model}`` the model's name),
and which of those files the runtime loads.  derive/emit/render.py renders every target;
ssmm/backends.py gives each one a backend class under the same name (and refuses a
target without one), so a new target is one entry here, its templates and its class.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .printers import CasadiPrinter, CPrinter, NumPyPrinter


@dataclass(frozen=True)
class Target:
    name: str
    printer: type
    read: Callable[[str, int], str]      # (input name, element index) -> the code that reads it
    outputs: tuple                       # (template under templates/, output path pattern) pairs
    loads: str                           # the output path pattern the runtime loads

    def path(self, model: str, pattern: str | None = None) -> str:
        """The path (relative to generated/) of the loaded file, or of ``pattern``, for a model."""
        return (pattern or self.loads).format(model=model)


def _indexed(name: str, i: int) -> str:
    return f"{name}[{i}]"


def _last_axis(name: str, i: int) -> str:          # vectorised: a batch of inputs along the leading axes
    return f"{name}[..., {i}]"


TARGETS: dict[str, Target] = {t.name: t for t in (
    Target("c", CPrinter, _indexed,
           (("c/model.h.j2", "c/ssmm_{model}.h"), ("c/model.c.j2", "c/ssmm_{model}.c")),
           loads="c/ssmm_{model}.c"),
    Target("numpy", NumPyPrinter, _last_axis,
           (("python/model.py.j2", "python/ssmm_{model}.py"),),
           loads="python/ssmm_{model}.py"),
    Target("casadi", CasadiPrinter, _indexed,
           (("casadi/model.py.j2", "casadi/ssmm_{model}_casadi.py"),),
           loads="casadi/ssmm_{model}_casadi.py"),
)}
