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
