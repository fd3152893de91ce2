"""File output.

* ``write_atomic(path, data)``: temporary file beside the target, fsync, rename;
* ``Transaction`` / ``recover`` (ssmm/transaction.py): several files together or none;
* ``regenerate(model, out_dir)``: derive/emit's rendering written as one transaction
  (``ssmm regenerate``, ``ssmm demo``, ``identify --apply`` with the model file too);
* ``output_file`` / ``output_dir``: check an output path the user named before any work.
"""
from __future__ import annotations

import os
from pathlib import Path

from .transaction import Transaction, recover, write_atomic  # noqa: F401


def regenerate(model, out_dir: Path, force: bool = False, also: dict | None = None,
               files: dict | None = None) -> tuple[bool, list[str]]:
    """(changed, paths written relative to out_dir).  Renders the model (unless `files`,
    relative path -> text, is given) and writes the set and ``also`` ({path: text}, e.g.
    the model file) in one transaction: all of it or nothing, also when interrupted."""
    from derive.emit.pipeline import render_model
    from derive.emit.render import input_hash, up_to_date
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise NotADirectoryError(f"{out_dir}: exists and is not a folder")
    recover(out_dir)
    if files is None:
        if not force and not also and up_to_date(out_dir, model, input_hash(model)):
            return False, []
        files = render_model(model)
    tx = Transaction(out_dir)
    for rel, text in files.items():
        tx.stage(out_dir / rel, text)
    for p, text in (also or {}).items():
        tx.stage(Path(p), text)
    rels = []
    for p in tx.commit():
        try:
            rels.append(p.relative_to(out_dir).as_posix())
        except ValueError:
            rels.append(str(p))
    return True, rels
