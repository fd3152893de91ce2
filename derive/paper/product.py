"""The paper check as a product of its own (``ssmm check-paper``): generated/paper_check.{json,md}
and their manifest, keyed by what the check is made from (all of derive/ by syntax tree, and
models/paper_closed_forms.toml: derive/emit/keys.py), independent of any model's regeneration."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

from ..emit import keys
from ..emit.render import verified_manifest
from .report import report_files

MANIFEST = "manifest_paper_check.json"


def paper_key() -> str:
    return keys.tree_hash(keys.paper_files())


def product_files() -> dict[str, str]:
    """The reports and their manifest (relative path -> text): runs the check."""
    files = report_files()
    manifest = {"product": "paper check (derive/paper)", "inputs": paper_key(),
                "files": {p: hashlib.sha256(t.encode()).hexdigest() for p, t in sorted(files.items())}}
    return {**files, MANIFEST: json.dumps(manifest, indent=2, sort_keys=True) + "\n"}


def is_current(out_dir: Path) -> bool:
    """True when out_dir holds the reports, intact, that the current sources produce (the key matches)."""
    manifest = verified_manifest(Path(out_dir) / MANIFEST)
    return bool(manifest) and manifest.get("inputs") == paper_key()
