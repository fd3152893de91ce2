"""File output.

* ``write_atomic(path, data)``: temporary file beside the target, fsync, rename;
* ``Transaction`` / ``recover`` (ssmm/transaction.py): several files together or none;
* ``regenerate(model, out_dir)``: derive/emit's rendering written as one transaction
  (``ssmm regenerate``, ``ssmm demo``, ``identify --apply`` with the model file too);
  skipped when ``fresh``: the cache remembers which content hash each source hash
  (model file, derive/, templates) produced, so a set is known current without deriving;
  a derivation whose output equals what is there writes nothing;
* ``output_file`` / ``output_dir``: check an output path the user named before any work.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from derive.emit import keys as _keys, pipeline, render
from derive.model import generated_dir

from .cache import cache_dir
from .transaction import Transaction, recover, write_atomic  # noqa: F401

_keys.MEMO = lambda: cache_dir() / "keys"     # derive/'s syntax-tree keys remembered in the cache


def _produced(source: str):
    """Where the cache remembers the content hash that the sources with this hash produced."""
    return cache_dir() / "regenerate" / f"{source}.content"


def store_dir() -> Path:
    """Where the functions' products are kept (derive/emit/build.py), by content key."""
    return cache_dir() / "functions"


def fresh(out_dir: Path, model, source: str | None = None) -> bool:
    """True when out_dir holds, intact, the set that the current sources produce: its manifest
    records their key (derive/emit/keys.py), or an earlier regeneration's record says so."""
    source = source or render.input_hash(model)
    if render.manifest_inputs(Path(out_dir), model) == source:
        return True
    try:
        known = _produced(source).read_text().strip()
    except OSError:
        return False
    return render.manifest_content(Path(out_dir), model) == known


def subset_source(model, only=None, targets=None) -> str:
    """The key under which a reduced set of a model (no state Jacobian; only: just those
    functions, targets: just those targets; a cached model variant's) is remembered: the
    sources' hash, marked."""
    mark = "+simulation"
    if only is not None or targets is not None:
        what = f"{sorted(only) if only is not None else 'all'}|{list(targets) if targets is not None else 'all'}"
        mark += "+" + hashlib.sha256(what.encode()).hexdigest()[:16]
    return render.input_hash(model) + mark


def remember(model, content: str, source: str | None = None) -> None:
    """Record that the current sources produce the set with this content hash."""
    try:
        record = _produced(source or render.input_hash(model))
        record.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(record, content + "\n")
    except OSError:
        pass                          # an unwritable cache only costs a derivation next time


def code_key(model) -> str:
    """A key for what the generated code of this model is: the content hash of generated/
    when it is the current set of this model (a derive/ refactor that emits the same code
    keeps the key), else the hash of the sources."""
    source = render.input_hash(model)
    if fresh(generated_dir(model), model, source):
        return "content:" + str(render.manifest_content(generated_dir(model), model))
    return "source:" + source


def regenerate(model, out_dir: Path, force: bool = False, also: dict | None = None,
               files: dict | None = None, state_jacobian: bool = True, only=None,
               targets=None) -> tuple[bool, list[str]]:
    """(changed, paths written relative to out_dir).  Renders the model (unless `files`,
    relative path -> text, is given) and writes the set and ``also`` ({path: text}, e.g.
    the model file) in one transaction: all of it or nothing, also when interrupted.
    state_jacobian=False: a set without state_derivative_jacobian (simulation variants),
    remembered under ``subset_source`` (not as the model's full set); only / targets:
    just those functions / targets (likewise remembered under their own key)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise NotADirectoryError(f"{out_dir}: exists and is not a folder")
    recover(out_dir)
    if files is None:
        full = state_jacobian and only is None and targets is None
        source = render.input_hash(model) if full else subset_source(model, only, targets)
        if not force and not also and fresh(out_dir, model, source):
            return False, []
        files = pipeline.render_model(model, state_jacobian, only, targets, store=store_dir(), inputs=source)
        content = json.loads(files[f"manifest_{model.name}.json"])["content_hash"]
        remember(model, content, source)
        if not force and not also and render.manifest_content(out_dir, model) == content:
            return False, []          # the sources changed, the output did not (the manifest keeps
                                      # the key of the sources that first produced it: still true)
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
