"""Layers point one way (../shared/DESIGN.md): derive -> emit -> generated -> ssmm runtime
-> cli.  derive/ is pure derivation and never imports the runtime package ssmm, the
generated code imports neither ssmm nor derive, and nothing below the command line imports
it (ssmm/cli.py and the per-job ``cli`` modules) — not at the top of a file, not inside a
function, not through importlib with a module name written out."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DERIVE = ROOT / "derive"


def _module_name(root: Path, path: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(path: Path, module: str):
    """Every module a file imports, anywhere in it, relative imports resolved against
    ``module`` (its dotted name); ``importlib.import_module("x")`` and ``__import__("x")``
    with a written-out name count too."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
            base = base[:len(base) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            yield mod
            yield from (f"{mod}.{a.name}" for a in node.names)
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)
              and ((isinstance(node.func, ast.Attribute) and node.func.attr == "import_module")
                   or (isinstance(node.func, ast.Name) and node.func.id in ("__import__", "import_module")))):
            yield node.args[0].value


def _within(name: str, packages) -> bool:
    return any(name == p or name.startswith(p + ".") for p in packages)


def _is_cli(name: str) -> bool:
    """ssmm.cli and the per-job command-line modules (ssmm.mpc.cli, ssmm.data.cli, ...)."""
    parts = name.split(".")
    return parts[0] == "ssmm" and "cli" in parts[1:]


def upward_imports(root: Path) -> list[tuple[str, str]]:
    """(file, imported module) for every import that points up a layer in the tree at root."""
    found = []
    for pkg, forbidden in (("derive", ("ssmm",)), ("generated", ("ssmm", "derive")), ("ssmm", ())):
        for f in sorted((root / pkg).rglob("*.py")):
            module = _module_name(root, f)
            for name in _imported(f, module):
                if _within(name, forbidden) or (pkg == "ssmm" and _is_cli(name) and not _is_cli(module)):
                    found.append((f.relative_to(root).as_posix(), name))
    return found


def test_no_import_points_up_a_layer():
    assert len(list(DERIVE.rglob("*.py"))) > 10 and len(list((ROOT / "generated").rglob("*.py"))) >= 2
    assert upward_imports(ROOT) == []


def test_the_layer_check_sees_every_kind_of_upward_import(tmp_path):
    """The check fails on an upward import of each kind: a function-level import of the
    runtime in derive/, the derivation in generated code, a relative import of the CLI in
    the simulator, an importlib call naming ssmm."""
    files = {
        "derive/emit/writer.py": "def write(p, t):\n    from ssmm.io import write_atomic\n    write_atomic(p, t)\n",
        "derive/effects/x.py": "import importlib\nio = importlib.import_module('ssmm.io')\n",
        "generated/python/ssmm_m.py": "import numpy as np\nfrom derive.model import load_model\n",
        "ssmm/sim/run.py": "from ..cli import main\n",
        "ssmm/sim/fine.py": "from ..backends import load_model\nfrom derive.model import ROOT\n",
        "ssmm/mpc/cli.py": "from ..cli import main\n",             # the cli layer may import itself
        "ssmm/cli.py": "from .mpc.cli import add_parser\n",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    assert upward_imports(tmp_path) == [
        ("derive/effects/x.py", "ssmm.io"),
        ("derive/emit/writer.py", "ssmm.io"), ("derive/emit/writer.py", "ssmm.io.write_atomic"),
        ("generated/python/ssmm_m.py", "derive.model"), ("generated/python/ssmm_m.py", "derive.model.load_model"),
        ("ssmm/sim/run.py", "ssmm.cli"), ("ssmm/sim/run.py", "ssmm.cli.main"),
    ]


def _module_imports(root: Path, top_level_only: bool) -> dict[str, set[str]]:
    """module -> the project modules it imports (derive/ and ssmm/), relative imports resolved."""
    files = {}
    for pkg in ("derive", "ssmm"):
        for p in (root / pkg).rglob("*.py"):
            parts = list(p.relative_to(root).with_suffix("").parts)
            files[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    graph = {}
    for m, p in files.items():
        tree = ast.parse(p.read_text(encoding="utf-8"))
        deps = set()
        for node in (tree.body if top_level_only else ast.walk(tree)):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
                base = base[:len(base) - node.level + 1] if node.level else []
                mod = ".".join(base + ([node.module] if node.module else []))
                names = [mod] + [f"{mod}.{a.name}" for a in node.names]
            else:
                continue
            deps |= {n for n in names if n in files and n != m}
        graph[m] = deps
    return graph


def _cycle(graph):
    """One import cycle as a list of modules, or None."""
    state, stack = {}, []

    def visit(v):
        state[v] = 1
        stack.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                return stack[stack.index(w):] + [w]
            if w not in state:
                found = visit(w)
                if found:
                    return found
        state[v] = 2
        stack.pop()
        return None
    for v in sorted(graph):
        if v not in state:
            found = visit(v)
            if found:
                return found
    return None


def test_no_import_cycle_at_module_level():
    """The modules' top-level imports form no cycle (a cycle breaks at import time depending
    on which module is imported first); the simulator and the model variants share
    ssmm/sim/models.py instead of importing each other."""
    graph = _module_imports(DERIVE.parent, top_level_only=True)
    assert len(graph) > 50 and "ssmm.sim.models" in graph["ssmm.sim.variants"]
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]     # the detector works
