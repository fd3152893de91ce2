"""Regeneration: model file -> derivation -> rendered files (in memory).

``render_model`` returns every file of the generated set (relative path -> text), made from
the functions' products (derive/emit/build.py: each derived only when its program is not in
the store); writing them is the runtime's job (``ssmm.io.regenerate``: one transaction, so
derive/ never imports the runtime).  ``check`` renders into memory and returns a unified diff
against generated/.  The paper check is a product of its own (derive/paper, ``ssmm check-paper``).
"""
from __future__ import annotations

import difflib
import json
from pathlib import Path

from ..model import GENERATED, Model
from .build import products
from .render import input_hash, render_all


def render_model(model: Model, state_jacobian: bool = True, only=None, targets=None, store: Path | None = None,
                 jobs: int | None = None, stats: dict | None = None, inputs: str | None = None) -> dict[str, str]:
    """Every file of the generated set; state_jacobian=False leaves out
    state_derivative_jacobian; only / targets: just those functions / targets (None: all;
    the simulator's cached model variants: the functions its loop calls, in C and NumPy);
    store: the folder of the functions' products (None: derive every one); jobs: worker
    processes (None: every core); inputs: the set's key for its manifest (None: the full set's,
    ``input_hash``; a reduced set's caller names its own)."""
    made = products(model, targets, store, state_jacobian=state_jacobian, only=only, jobs=jobs, stats=stats)
    full = state_jacobian and only is None and targets is None
    inputs = inputs if inputs is not None else (input_hash(model) if full else None)
    return render_all(model, made, targets=targets, inputs=inputs)


def without_inputs(rel: str, text: str) -> str:
    """A manifest's text without its inputs key (what the set was made from, not what it is)."""
    if not (rel.startswith("manifest_") and rel.endswith(".json")):
        return text
    try:
        data = json.loads(text)
    except ValueError:
        return text
    data.pop("inputs", None) if isinstance(data, dict) else None
    return json.dumps(data, indent=2, sort_keys=True) + "\n"


def diff_files(files: dict[str, str], out_dir: Path) -> str:
    """Unified diff between files (relative path -> text) and out_dir ('' when equal; a
    manifest's inputs key is not compared: the same content from other sources is current)."""
    diff = []
    for rel, text in sorted(files.items()):
        p = out_dir / rel
        old = p.read_text(encoding="utf-8") if p.is_file() else ""
        if without_inputs(rel, old) != without_inputs(rel, text):
            diff.extend(difflib.unified_diff(old.splitlines(True), text.splitlines(True),
                                             f"a/generated/{rel}", f"b/generated/{rel}", n=2))
    return "".join(diff)


def check(model: Model, out_dir: Path = GENERATED, store: Path | None = None, jobs: int | None = None) -> str:
    """Unified diff between a fresh regeneration and out_dir ('' when equal); store: reuse
    the functions' products found there (None: derive every one)."""
    return diff_files(render_model(model, store=store, jobs=jobs), out_dir)
