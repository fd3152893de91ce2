"""Layers point one way (../shared/DESIGN.md): derive -> emit -> generated -> ssmm runtime
-> cli.  derive/ is pure derivation and never imports the runtime package ssmm, the
generated code imports neither ssmm nor derive, and nothing below the command line imports
it (ssmm/cli.py and the per-job ``cli`` modules) — not at the top of a file, not inside a
function, not through importlib with a module name written out.  Inside the two packages the
layers point one way too: derive's core below derive/emit below derive/paper; in ssmm the
shared modules (backends, cache, io, transaction, ...) below the runtime packages, which stack
sim -> data -> view -> bag -> mpc -> fleet (a lower one names no higher one: where data/ needs
bags, the bag registers itself as a log source, ssmm/data/log_source.py).  The imports of
derive/ and ssmm/ form no cycle, at module level nor through an import inside a function, and
an import inside a function says why it is there."""
import ast
import re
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
    for node in ast.walk(_import_bearing(path.read_text(encoding="utf-8"))):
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


TOP_LEVEL_DEF = re.compile(r"^(def |class |@)", re.M)


def _import_bearing(text: str) -> ast.Module:
    """The syntax tree of the file's text up to the first top-level def/class after the last
    occurrence of "import" (every import statement and import call contains the word, so all
    of them lie there), or of the whole text when that part does not parse alone: the
    generated modules (1.3 MB, ~2 s of parsing each) have their imports in the first lines."""
    head = TOP_LEVEL_DEF.search(text, text.rfind("import") + 1)
    if head is not None:
        try:
            return ast.parse(text[:head.start()])
        except SyntaxError:               # the cut fell inside a string: parse everything
            pass
    return ast.parse(text)


def _within(name: str, packages) -> bool:
    return any(name == p or name.startswith(p + ".") for p in packages)


def _is_cli(name: str) -> bool:
    """ssmm.cli and the per-job command-line modules (ssmm.mpc.cli, ssmm.data.cli, ...), and the
    console script's entry above them (ssmm.entry)."""
    parts = name.split(".")
    return parts[0] == "ssmm" and ("cli" in parts[1:] or parts[1:] == ["entry"])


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


def plant(root, files: dict) -> None:
    """Write a planted tree: {relative path: text}."""
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)


def test_no_import_points_up_a_layer():
    assert len(list(DERIVE.rglob("*.py"))) > 10 and len(list((ROOT / "generated").rglob("*.py"))) >= 2
    assert upward_imports(ROOT) == []


def test_the_layer_check_sees_every_kind_of_upward_import(tmp_path):
    """The check fails on an upward import of each kind: a function-level import of the
    runtime in derive/, the derivation in generated code (also below a function), a relative
    import of the CLI in the simulator, an importlib call naming ssmm."""
    files = {
        "derive/emit/writer.py": "def write(p, t):\n    from ssmm.io import write_atomic\n    write_atomic(p, t)\n",
        "derive/effects/x.py": "import importlib\nio = importlib.import_module('ssmm.io')\n",
        "generated/python/ssmm_m.py": "import numpy as np\nfrom derive.model import load_model\n",
        "generated/c/late.py": "import numpy as np\n\n\ndef f():\n    return 1\n\n\nimport derive\n",
        "ssmm/sim/run.py": "from ..cli import main\n",
        "ssmm/sim/fine.py": "from ..backends import load_model\nfrom derive.model import ROOT\n",
        "ssmm/mpc/cli.py": "from ..cli import main\n",             # the cli layer may import itself
        "ssmm/cli.py": "from .mpc.cli import add_parser\n",
    }
    plant(tmp_path, files)
    assert upward_imports(tmp_path) == [
        ("derive/effects/x.py", "ssmm.io"),
        ("derive/emit/writer.py", "ssmm.io"), ("derive/emit/writer.py", "ssmm.io.write_atomic"),
        ("generated/c/late.py", "derive"),
        ("generated/python/ssmm_m.py", "derive.model"), ("generated/python/ssmm_m.py", "derive.model.load_model"),
        ("ssmm/sim/run.py", "ssmm.cli"), ("ssmm/sim/run.py", "ssmm.cli.main"),
    ]


def _module_level(tree: ast.Module, inside_functions: bool = False):
    """The import statements that run when the module is imported: those at the top level,
    also under a module-level ``if``, ``try`` or ``with`` and in class bodies, not those
    inside a function (``inside_functions``: those too, every import that may run)."""
    todo = list(tree.body)
    while todo:
        node = todo.pop(0)
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.If) and _type_checking(node.test):
            todo.extend(node.orelse)                  # `if TYPE_CHECKING:` never runs
        elif inside_functions or not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            todo.extend(c for c in ast.iter_child_nodes(node) if isinstance(c, ast.stmt)
                        or isinstance(c, ast.excepthandler))


def _type_checking(test: ast.expr) -> bool:
    """``TYPE_CHECKING`` or ``typing.TYPE_CHECKING``: imports for annotations only."""
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def module_graph(root: Path, inside_functions: bool = False) -> dict[str, set[str]]:
    """module -> the modules of derive/ and ssmm/ its module-level imports load (a package
    counts for each of its submodules' imports; a module's own packages are skipped, they
    are loaded before it runs); ``inside_functions``: its imports inside functions too."""
    files = {}
    for pkg in ("derive", "ssmm"):
        for p in sorted((root / pkg).rglob("*.py")):
            files[_module_name(root, p)] = p
    graph = {}
    for m, p in files.items():
        deps = set()
        for node in _module_level(ast.parse(p.read_text(encoding="utf-8")), inside_functions):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                base = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
                base = base[:len(base) - node.level + 1] if node.level else []
                mod = ".".join(base + ([node.module] if node.module else []))
                names = [mod] + [f"{mod}.{a.name}" for a in node.names]
            for n in names:
                parts = n.split(".")
                deps |= {".".join(parts[:k]) for k in range(1, len(parts) + 1)}
        own = {".".join(m.split(".")[:k]) for k in range(1, m.count(".") + 2)}
        graph[m] = {d for d in deps if d in files} - own
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (each sorted), i.e. the
    import cycles, found with Tarjan's algorithm."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def test_no_import_cycle_at_module_level():
    """The modules' module-level imports form no cycle (a cycle breaks at import time
    depending on which module is imported first); the simulator and the model variants
    share ssmm/sim/models.py instead of importing each other."""
    graph = module_graph(ROOT)
    assert len(graph) > 50 and "ssmm.sim.models" in graph["ssmm.sim.variants"]
    assert import_cycles(graph) == []


def test_no_import_cycle_through_a_function_level_import():
    """Nor with the imports inside functions: a lazy import is no way around a cycle (the
    two modules still need each other; one of them holds what belongs to the other)."""
    graph = module_graph(ROOT, inside_functions=True)
    assert "ssmm.mpc.task" in graph["ssmm.mpc.layout"] and "ssmm.view.panels" in graph["ssmm.view.scene"]
    assert import_cycles(graph) == []


def test_the_cycle_check_sees_a_planted_cycle(tmp_path):
    """A cycle through an import under a module-level ``try``, a relative import and a
    package's ``__init__`` is found; an import inside a function is not part of the graph."""
    files = {
        "derive/__init__.py": "",
        "derive/a.py": "try:\n    from derive import b\nexcept ImportError:\n    b = None\n",
        "derive/b.py": "if True:\n    from .c import f\n",
        "derive/c.py": "def f():\n    from . import a\n",                  # no edge c -> a
        "derive/d.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .a import T\n",   # no edge
        "ssmm/__init__.py": "from .sim import run\n",
        "ssmm/sim/__init__.py": "",
        "ssmm/sim/run.py": "import derive.c\nclass R:\n    from ssmm.view import page\n",
        "ssmm/view/page.py": "from ..sim.run import R\nfrom derive import a\n",
    }
    plant(tmp_path, files)
    graph = module_graph(tmp_path)
    assert graph["derive.c"] == graph["derive.d"] == set() and graph["ssmm.view.page"] == {"ssmm.sim", "ssmm.sim.run", "derive", "derive.a"}
    assert import_cycles(graph) == [["ssmm.sim.run", "ssmm.view.page"]]
    deep = module_graph(tmp_path, inside_functions=True)        # c's function-level import counts
    assert deep["derive.c"] == {"derive.a"} and deep["derive.d"] == set()
    assert import_cycles(deep) == [["derive.a", "derive.b", "derive.c"], ["ssmm.sim.run", "ssmm.view.page"]]
    (tmp_path / "derive/c.py").write_text("from . import a\n")
    assert import_cycles(module_graph(tmp_path)) == [["derive.a", "derive.b", "derive.c"],
                                                     ["ssmm.sim.run", "ssmm.view.page"]]


# bottom -> top inside each package; a module not in a named subpackage is in the lowest layer
INNER_LAYERS = {"derive": ("", "emit", "paper"),
                "ssmm": ("", "sim", "data", "view", "bag", "mpc", "fleet")}


def _inner_layer(name: str) -> tuple[str, int] | None:
    parts = name.split(".")
    layers = INNER_LAYERS.get(parts[0])
    if layers is None:
        return None
    sub = parts[1] if len(parts) > 1 and parts[1] in layers else ""
    return parts[0], layers.index(sub)


def inner_upward_imports(root: Path) -> list[tuple[str, str]]:
    """(file, imported module) for every import, anywhere in a file, from a lower layer of
    derive/ or ssmm/ to a higher one of the same package.  The command-line modules sit above
    every layer and may import any of them, but a job's command line (ssmm/data/cli.py) not
    another job's (ssmm/fleet/cli.py): ssmm/cli.py wires the jobs together."""
    found = []
    for pkg in INNER_LAYERS:
        for f in sorted((root / pkg).rglob("*.py")):
            module = _module_name(root, f)
            mine = _inner_layer(module)
            for name in _imported(f, module):
                theirs = _inner_layer(name)
                if _is_cli(module):
                    up = (_is_cli(name) and name.split(".")[:2] != module.split(".")[:2]
                          and module not in ("ssmm.cli", "ssmm.entry") and not _within(name, ("ssmm.cli",)))
                else:
                    up = theirs is not None and theirs[0] == mine[0] and theirs[1] > mine[1]
                if up:
                    found.append((f.relative_to(root).as_posix(), name))
    return found


def test_no_import_points_up_inside_a_package():
    """derive's core never imports derive/emit or the paper check; ssmm's shared modules no
    runtime package; sim no data, view, bag ...; the fleet's command line is wired into
    ssmm identify by ssmm/cli.py, not by ssmm/data/cli.py."""
    assert _inner_layer("ssmm.data.logs") < _inner_layer("ssmm.bag.source") and _inner_layer("ssmm.io") == ("ssmm", 0)
    assert inner_upward_imports(ROOT) == []


def test_the_inner_layer_check_sees_an_upward_import(tmp_path):
    """The data layer reading bags directly, the simulator writing the 3-D view inside a
    function, the shared cache importing the simulator, derive's core the emitter, one job's
    command line another's: each is found; a command-line module importing any layer is not,
    nor ssmm/cli.py the jobs' command lines, nor an import downwards."""
    files = {
        "ssmm/data/logs.py": "from ..bag.read import is_bag\nfrom ..sim.log import short\n",
        "ssmm/sim/simulate.py": "def demo():\n    from ..view.page import view_of_log  # lazy: x\n",
        "ssmm/cache.py": "import ssmm.sim.models\n",
        "derive/model.py": "from .emit import registry\nfrom . import spatial\n",
        "ssmm/data/cli.py": "from ..fleet.cli import many_logs\n",
        "ssmm/fleet/sweep.py": "from ..sim.simulate import run_scenario\nfrom .. import bag\n",
        "ssmm/sim/cli.py": "from ..view.page import view_of_log\nfrom .simulate import demo\n",
        "ssmm/cli.py": "from .fleet.cli import many_logs\nfrom .data.cli import cmd_identify\n",
    }
    plant(tmp_path, files)
    assert inner_upward_imports(tmp_path) == [
        ("derive/model.py", "derive.emit"), ("derive/model.py", "derive.emit.registry"),
        ("ssmm/cache.py", "ssmm.sim.models"),
        ("ssmm/data/cli.py", "ssmm.fleet.cli"), ("ssmm/data/cli.py", "ssmm.fleet.cli.many_logs"),
        ("ssmm/data/logs.py", "ssmm.bag.read"), ("ssmm/data/logs.py", "ssmm.bag.read.is_bag"),
        ("ssmm/sim/simulate.py", "ssmm.view.page"), ("ssmm/sim/simulate.py", "ssmm.view.page.view_of_log"),
    ]


LAZY = "# lazy:"          # the comment that gives a function-level import its reason
# Files allowed some function-level imports without a reason (none today; the number only goes down).
UNREASONED_ALLOWED: dict[str, int] = {}


def function_level_imports(root: Path):
    """(file, line, has a reason) for every import inside a function of derive/, ssmm/ and
    bench/; the reason is a ``# lazy: ...`` comment on the statement's lines."""
    for pkg in ("derive", "ssmm", "bench"):
        for f in sorted((root / pkg).rglob("*.py")):
            text = f.read_text(encoding="utf-8")
            lines = text.splitlines()
            seen = set()
            for fn in ast.walk(ast.parse(text)):
                if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    continue
                for node in ast.walk(fn):
                    if isinstance(node, (ast.Import, ast.ImportFrom)) and node.lineno not in seen:
                        seen.add(node.lineno)
                        reason = any(LAZY in ln for ln in lines[node.lineno - 1:node.end_lineno])
                        yield f.relative_to(root).as_posix(), node.lineno, reason


def unreasoned_imports(root: Path, allowed: dict[str, int]) -> list[str]:
    """``file:line`` of the function-level imports without a reason, beyond a file's allowance."""
    found = {}
    for rel, line, reason in function_level_imports(root):
        if not reason:
            found.setdefault(rel, []).append(f"{rel}:{line}")
    return [where for rel, lines in sorted(found.items()) if len(lines) > allowed.get(rel, 0) for where in lines]


def test_imports_sit_at_the_top_of_their_files():
    """An import inside a function needs a reason on its line (``# lazy: ...``): a heavy
    engine that a command not using it should not load (``ssmm --help`` stays fast), the
    Matplotlib backend chosen before pyplot.  Everything else is imported at the top."""
    found = list(function_level_imports(ROOT))
    assert len(found) > 20 and any(reason for *_, reason in found)
    assert unreasoned_imports(ROOT, UNREASONED_ALLOWED) == []


def test_the_import_placement_check_sees_an_import_without_a_reason(tmp_path):
    """A function-level import without a reason is reported, with or without a comment of
    another kind; one with a reason, one at the top, one under a module-level ``try`` are not;
    an allowlisted file is reported once it holds more than its allowance."""
    files = {
        "derive/a.py": "try:\n    import numpy\nexcept ImportError:\n    numpy = None\n\n\n"
                       "def f():\n    import sympy  # lazy: SymPy only for symbols\n    return sympy\n",
        "ssmm/b.py": "import os\n\n\ndef g():\n    from .c import h  # the helper\n    return h\n",
        "bench/d.py": "def k():\n    def inner():\n        import json\n        from os import (\n"
                      "            path)\n        return json, path\n    return inner\n",
    }
    plant(tmp_path, files)
    assert unreasoned_imports(tmp_path, {}) == ["bench/d.py:3", "bench/d.py:4", "ssmm/b.py:5"]
    assert unreasoned_imports(tmp_path, {"bench/d.py": 2}) == ["ssmm/b.py:5"]
    assert unreasoned_imports(tmp_path, {"bench/d.py": 1, "ssmm/b.py": 1}) == ["bench/d.py:3", "bench/d.py:4"]
