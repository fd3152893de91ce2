"""Content keys of the build: what a product is made from, hashed so that an edit that cannot
change the product does not change its key.

A Python source enters by its syntax tree without docstrings (``ast.dump`` of the parsed
module: comments, blank lines and docstrings are not in it), so a comment or docstring edit
in derive/ re-derives nothing; a template or a model file by its bytes.  The engine's and the
template engine's versions enter every key (their output is the product).
"""
from __future__ import annotations

import ast
import functools
import hashlib
import os
import sys
from pathlib import Path

import jinja2
import symengine

from ..model import ROOT

DERIVE = ROOT / "derive"
VERSIONS = (f"python {sys.version_info[0]}.{sys.version_info[1]}; symengine {symengine.__version__}; "
            f"jinja2 {jinja2.__version__}")
# where a file's syntax-tree key is remembered under the hash of its bytes (parsing derive/ costs
# more than the rest of an up-to-date check): a callable giving a folder, installed by the
# runtime (ssmm/io.py: its cache); None: nothing remembered
MEMO = None


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return tree


@functools.lru_cache(maxsize=None)
def _code(path: Path, mtime_ns: int, size: int) -> str:
    data = path.read_bytes()
    memo = None
    if MEMO is not None:
        memo = Path(MEMO()) / f"{hashlib.sha256(VERSIONS.encode() + data).hexdigest()}.ast"
        try:
            key = memo.read_text().strip()
            if len(key) == 64:
                return key
        except OSError:
            pass
    key = _syntax_key(path, data.decode("utf-8"))
    if memo is not None:
        remember(memo, key)
    return key


def remember(memo: Path, key: str) -> None:
    """A key written to its memo file by rename; an unwritable memo only costs computing the key
    again next time (here a parse; ssmm/backends/compile.py: a preprocessing)."""
    try:
        memo.parent.mkdir(parents=True, exist_ok=True)
        tmp = memo.with_name(f".{memo.name}.{os.getpid()}")
        tmp.write_text(key + "\n")
        os.replace(tmp, memo)
    except OSError:
        pass


def _syntax_key(path: Path, text: str) -> str:
    try:
        tree = _strip_docstrings(ast.parse(text, str(path)))
    except SyntaxError:                        # not ours to judge here: the text itself is the key
        return hashlib.sha256(text.encode()).hexdigest()
    return hashlib.sha256(ast.dump(tree, include_attributes=False).encode()).hexdigest()


def code_hash(path: Path) -> str:
    """sha256 of a Python file's syntax tree without docstrings."""
    st = path.stat()
    return _code(path, st.st_mtime_ns, st.st_size)


def tree_hash(files, root: Path = ROOT) -> str:
    """sha256 over files (relative name and content key: the syntax tree of a .py, else the bytes)."""
    h = hashlib.sha256(VERSIONS.encode() + b"\0")
    for f in sorted(files):
        key = code_hash(f) if f.suffix == ".py" else hashlib.sha256(f.read_bytes()).hexdigest()
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + key.encode() + b"\0")
    return h.hexdigest()


def derivation_files() -> list[Path]:
    """The derivation's code (derive/ but the paper check, a product of its own) and the templates
    (derive/emit/targets/<target>/*.j2, derive/emit/docs/)."""
    paper = DERIVE / "paper"
    return [f for f in DERIVE.rglob("*.py") if paper not in f.parents] + list((DERIVE / "emit").rglob("*.j2"))


def emitter_files() -> list[Path]:
    """What turns a function's program into its printed product: the tape, CSE, the derivative
    sweeps, the printers, the targets, the registry, the scalar stand-ins."""
    emit = DERIVE / "emit"
    return [emit / n for n in ("graph.py", "derivatives.py", "printers.py", "registry.py", "render.py")] + \
        sorted((emit / "targets").rglob("*.py")) + [DERIVE / "scalar.py"]


def paper_files() -> list[Path]:
    """The paper check's inputs: all of derive/ (it derives the closed forms) and its configuration."""
    return list(DERIVE.rglob("*.py")) + [ROOT / "models" / "paper_closed_forms.toml"]


def digest(*parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update((p if isinstance(p, bytes) else str(p).encode()) + b"\0")
    return h.hexdigest()
