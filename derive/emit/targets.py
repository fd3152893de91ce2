"""The registry of code-generation targets: one entry a target, keyed by the name the
runtime loads it by (``ssmm.load_model(name, backend=...)``).

A target says how its code is printed (printer, how element i of an input is read), which
templates render which files (by role: "source", "header"; paths relative to generated/,
``{model}`` the model's name), and which of those files the runtime loads.  Whoever needs
a generated file's path asks ``TARGETS[name].path(model, role)``.  derive/emit/render.py renders every target;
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
    outputs: dict                        # role -> (template under templates/, output path pattern)
    loads: str = "source"                # the role of the output the runtime loads

    def path(self, model: str, role: str | None = None) -> str:
        """The path (relative to generated/) of one output (default: the loaded one) for a model."""
        return self.outputs[role or self.loads][1].format(model=model)


def _indexed(name: str, i: int) -> str:
    return f"{name}[{i}]"


def _last_axis(name: str, i: int) -> str:          # vectorised: a batch of inputs along the leading axes
    return f"{name}[..., {i}]"


TARGETS: dict[str, Target] = {t.name: t for t in (
    Target("c", CPrinter, _indexed, {"header": ("c/model.h.j2", "c/ssmm_{model}.h"),
                                     "source": ("c/model.c.j2", "c/ssmm_{model}.c")}),
    Target("numpy", NumPyPrinter, _last_axis, {"source": ("python/model.py.j2", "python/ssmm_{model}.py")}),
    Target("casadi", CasadiPrinter, _indexed, {"source": ("casadi/model.py.j2", "casadi/ssmm_{model}_casadi.py")}),
)}
