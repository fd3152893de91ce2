"""No machine's names in the code (issue: any skid-steer machine, end to end): the runtime and
the derivation take joint and wheel names from the model (its joints, model.drive), so a string
constant naming the built-in CAT 262C's joints (``wheel_fl`` ... ``arm``) or their log columns
(``q_fl``, ``tau_arm``, ``fn_rr``) may stand only where the built-in machine itself is meant —
each such file listed below with its reason.  Docstrings and comments are documentation;
models/, scenarios/, tests/, docs/ and the paper check (derive/paper/: the paper's own machine)
are outside the scan."""
from __future__ import annotations

import ast
import re
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WHOLE = re.compile(r"^(arm|fl|fr|rl|rr)$")          # a constant that is a CAT joint's (short) name
INSIDE = re.compile(r"(?<![A-Za-z0-9_])(wheel_(fl|fr|rl|rr)|(q|dq|tau|fn)_(fl|fr|rl|rr|arm))(?![A-Za-z0-9_])")

# file -> (constants, why the built-in machine is meant there)
ALLOWED = {
    # 'arm' as a word of a file format, not a joint's name:
    "ssmm/mpc/task.py": (2, "the task file's [arm] table (the lead manipulator joint's reference; "
                            "the joint is the table's `joint` or the model's first manipulator joint)"),
    "ssmm/mpc/layout.py": (1, "the task file's [arm] table"),
}


def _docstrings(tree) -> set:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def machine_literals(root: Path) -> dict:
    """file -> [(line, constant)] of the string constants naming a CAT joint or its columns."""
    found = {}
    for pkg in ("derive", "ssmm"):
        for f in sorted((root / pkg).rglob("*.py")):
            rel = f.relative_to(root).as_posix()
            if rel.startswith("derive/paper/"):
                continue
            tree = ast.parse(f.read_text(encoding="utf-8"))
            docs = _docstrings(tree)
            for node in ast.walk(tree):
                if (isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs
                        and (WHOLE.match(node.value) or INSIDE.search(node.value))):
                    found.setdefault(rel, []).append((node.lineno, node.value))
    return found


def test_no_machine_names_outside_their_allowed_places():
    found = machine_literals(ROOT)
    over = {rel: hits for rel, hits in found.items() if len(hits) > ALLOWED.get(rel, (0, ""))[0]}
    assert over == {}, "a CAT joint name in code (take it from the model): " + "; ".join(
        f"{rel}:{line} {text!r}" for rel, hits in over.items() for line, text in hits)
    stale = [rel for rel, (n, _) in ALLOWED.items() if len(found.get(rel, ())) < n]
    assert stale == [], f"allowances larger than needed (lower them): {stale}"


def test_the_scan_sees_a_planted_name(tmp_path):
    """A joint name in a call, a column name inside an f-string, a bare short name are found;
    a docstring, an effect id with 'arm' in it and a word containing 'fl' are not."""
    (tmp_path / "ssmm" / "x").mkdir(parents=True)
    (tmp_path / "derive" / "paper").mkdir(parents=True)
    (tmp_path / "ssmm" / "x" / "a.py").write_text(
        '"""wheel_fl in a docstring"""\n'
        'def f(m, k):\n    """q_arm"""\n    return m.joint_index("wheel_rr"), f"{k}: tau_arm", "fl", "arm_spring", "flat"\n')
    (tmp_path / "derive" / "paper" / "b.py").write_text('X = "wheel_fl"\n')
    assert {rel: sorted(t for _, t in hits) for rel, hits in machine_literals(tmp_path).items()} == {
        "ssmm/x/a.py": [": tau_arm", "fl", "wheel_rr"]}
