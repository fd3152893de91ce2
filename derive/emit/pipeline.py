"""Regeneration: model file -> derivation -> rendered files (in memory).

``render_model`` returns every file of the generated set (relative path -> text);
writing them is the runtime's job (``ssmm.io.regenerate``: one transaction, so
derive/ never imports the runtime).  ``check`` renders into memory and returns a
unified diff against generated/.
"""
from __future__ import annotations

import difflib
from pathlib import Path

from ..model import DEFAULT_MODEL, GENERATED, Model
from ..paper import report_files
from .functions import derive_functions
from .render import render_all


def render_model(model: Model, state_jacobian: bool = True, only=None, targets=None) -> dict[str, str]:
    """Every file of the generated set; state_jacobian=False leaves out
    state_derivative_jacobian; only / targets: just those functions / targets (None: all;
    the simulator's cached model variants: the functions its loop calls, in C and NumPy)."""
    return render_all(model, derive_functions(model, state_jacobian=state_jacobian, only=only),
                      extra=extra_files(model), targets=targets)


def extra_files(model: Model) -> dict[str, str]:
    """Reports produced beside the code: the paper check, for the built-in model only (it
    checks models/paper_closed_forms.toml whatever is generated: a cached model variant or
    another --model file does not need its own copy, nor the ~4 s it takes)."""
    if Path(model.path).resolve() != DEFAULT_MODEL.resolve():
        return {}
    return report_files(model)


def check(model: Model, out_dir: Path = GENERATED) -> str:
    """Unified diff between a fresh regeneration and out_dir ('' when equal)."""
    diff = []
    for rel, text in sorted(render_model(model).items()):
        p = out_dir / rel
        old = p.read_text(encoding="utf-8") if p.is_file() else ""
        if old != text:
            diff.extend(difflib.unified_diff(old.splitlines(True), text.splitlines(True),
                                             f"a/generated/{rel}", f"b/generated/{rel}", n=2))
    return "".join(diff)
