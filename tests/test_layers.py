"""Layers point one way (../shared/DESIGN.md): derive/ is pure derivation and never
imports the runtime package ssmm — not at the top of a file, not inside a function."""
import ast
from pathlib import Path

DERIVE = Path(__file__).resolve().parents[1] / "derive"


def _imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module


def test_derive_never_imports_the_runtime():
    files = sorted(DERIVE.rglob("*.py"))
    assert len(files) > 10
    upward = [(str(f.relative_to(DERIVE.parent)), m) for f in files for m in _imports(f)
              if m == "ssmm" or m.startswith("ssmm.")]
    assert upward == []
