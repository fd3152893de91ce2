"""Other models are first-class in regeneration: `ssmm regenerate --model F` writes beside F
(never into the built-in generated/), `ssmm check --model F` compares that folder and names
the command that fixes a drift."""
from __future__ import annotations

import hashlib

from derive.model import GENERATED
from ssmm.cli import main

SMALL = """
name = "tiny"
[parameters]
m1 = 50.0
[gravity]
vector = [0.0, 0.0, -9.81]
[[body]]
name = "base"
joint = "free"
mass = "m1"
inertia = { box = [0.8, 0.5, 0.3] }
contact = { box_corners = [0.8, 0.5, 0.3] }
[[body]]
name = "left"
parent = "base"
joint = "continuous"
axis = "y"
origin = [0.0, 0.3, -0.1]
mass = 2.0
inertia = { cylinder = [0.15, 0.08] }
contact = { rim = 0.15 }
[[body]]
name = "right"
parent = "base"
joint = "continuous"
axis = "y"
origin = [0.0, -0.3, -0.1]
mass = 2.0
inertia = { cylinder = [0.15, 0.08] }
contact = { rim = 0.15 }
"""


def _tree_hash(folder):
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(folder)).encode() + p.read_bytes())
    return h.hexdigest()


def test_regenerate_and_check_another_model_beside_its_file(tmp_path, capsys):
    f = tmp_path / "tiny.toml"
    f.write_text(SMALL)
    builtin = _tree_hash(GENERATED)
    assert main(["regenerate", "--model", str(f)]) == 0
    out = tmp_path / "generated" / "tiny"
    assert (out / "manifest_tiny.json").is_file() and (out / "c" / "ssmm_tiny.c").is_file()
    assert _tree_hash(GENERATED) == builtin                     # the built-in set untouched
    assert main(["check", "--model", str(f)]) == 0
    capsys.readouterr()
    c = out / "c" / "ssmm_tiny.c"
    c.write_text(c.read_text() + "/* edited */\n")
    assert main(["check", "--model", str(f)]) == 1
    err = capsys.readouterr().err
    assert f"ssmm regenerate --model {f}" in err and "make regenerate" not in err, err
