"""The registry of generated functions, the build graph keyed by content, the paper check as a
product of its own and the C compiled per function (issue 28)."""
import json
import re
import shutil
from pathlib import Path

import pytest

import ssmm
from derive.emit import build, keys, registry
from derive.emit.pipeline import render_model
from derive.model import ROOT, load_model

SMALL = ROOT / "models" / "paper_closed_forms.toml"     # two bodies: a derivation of a second or two


def test_the_registry_is_the_one_list_of_functions():
    """The built-in set emits exactly the registry's functions in its order, with the declared
    outputs; the runtime's subsets are the registry's."""
    from ssmm.mpc.controller import CONTROLLER
    from ssmm.sim import integrate
    gm = ssmm.load_model("cat262c", "numpy")
    assert list(gm.signatures) == list(registry.EMITTED)
    for name, (ins, outs) in gm.signatures.items():
        d = registry.declaration(name)
        assert [o for o, _ in outs][-len(d.outputs):] == [o for o, _ in d.outputs], name
        if d.of is None:
            assert [i for i, _ in ins if i != "params"] == [i for i, _ in d.inputs], name
    assert integrate.SIMULATOR[0] == registry.subset("simulator")
    assert integrate.MODEL_CALLS == registry.subset("loop") and set(integrate.MODEL_CALLS) < set(integrate.SIMULATOR[0])
    assert integrate.IMPLICIT_CALLS == registry.subset("implicit")
    # the loop's functions are the ones ssmm/sim/integrator.c calls (a macro each), no more
    loop = re.sub(r"/\*.*?\*/", "", integrate.INTEGRATOR_C.read_text(), flags=re.S)
    called = set(re.findall(r"\bSSMM_([A-Z_]+)\(", loop))
    assert {f.upper() for f in integrate.MODEL_CALLS + integrate.IMPLICIT_CALLS} == called, called
    assert CONTROLLER[0] == registry.subset("controller")
    with pytest.raises(ValueError, match="unknown subset"):
        registry.subset("planner")


def test_layout_facts_are_header_defines():
    """The simulator reads the state layout from #defines, not from a comment."""
    from ssmm.sim.integrate import _header_sizes
    text = (ROOT / "generated" / "c" / "ssmm_cat262c.h").read_text()
    s = _header_sizes(ROOT / "generated" / "c" / "ssmm_cat262c.h", "cat262c")
    assert f"#define SSMM_CAT262C_NX {s['NX']}" in text
    assert s["NX"] == s["NQ"] + s["NV"] + 2 * s["NC"] + s["NZ"]


def test_a_comment_or_docstring_edit_keeps_the_key(tmp_path):
    src = tmp_path / "m.py"
    src.write_text('"""Doc."""\ndef f(x):\n    """Doc."""\n    return 2 * x   # twice\n')
    key = keys.code_hash(src)
    src.write_text('"""Other doc."""\n\n# a comment\ndef f(x):\n    """More."""\n    return 2 * x\n')
    assert keys.code_hash(src) == key
    src.write_text('"""Doc."""\ndef f(x):\n    return 3 * x\n')
    assert keys.code_hash(src) != key


def _edited(tmp_path, old, new) -> Path:
    text = SMALL.read_text()
    assert old in text
    p = tmp_path / SMALL.name
    p.write_text(text.replace(old, new, 1))
    return p


def test_an_edit_derives_only_what_depends_on_it(tmp_path):
    """With a store: a second build derives nothing and renders the same files; a mass edit
    re-derives the functions whose program holds the mass, not the contact law's."""
    store = tmp_path / "store"
    model = load_model(SMALL)
    first, again, none = {}, {}, {}
    files = render_model(model, store=store, jobs=1, stats=first)
    assert first["derived"] and not first["reused"]
    assert render_model(model, store=store, jobs=2, stats=again) == files
    assert again["derived"] == [] and sorted(again["reused"]) == sorted(first["derived"])
    assert render_model(model, store=None, jobs=1, stats=none) == files   # the store changes no byte
    edited = {}
    text = SMALL.read_text()
    mass = next(line for line in text.splitlines() if line.startswith("m1 ="))
    render_model(load_model(_edited(tmp_path, mass, "m1 = 1234.5")), store=store, jobs=1, stats=edited)
    assert "mass_matrix" in edited["derived"] and "forward_dynamics" in edited["derived"]
    assert "contact_force" in edited["reused"]


def test_check_verifies_by_keys_and_deep_re_derives(tmp_path, capsys, monkeypatch):
    from ssmm.cli import main
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "gen"
    assert main(["regenerate", "--model", str(SMALL), "--out", str(out)]) == 0
    manifest = json.loads((out / "manifest_paper_closed_forms.json").read_text())
    from derive.emit.render import input_hash
    assert manifest["inputs"] == input_hash(load_model(SMALL))
    capsys.readouterr()
    assert main(["check", "--model", str(SMALL), "--out", str(out)]) == 0
    assert "keys match" in capsys.readouterr().out
    assert main(["check", "--deep", "--model", str(SMALL), "--out", str(out)]) == 0
    assert "matches a fresh regeneration" in capsys.readouterr().out


def test_a_function_object_is_keyed_by_its_own_text(tmp_path, monkeypatch):
    """One object per function: a change elsewhere in the file (here a comment) keeps it; the
    library links the objects and calls like the NumPy target."""
    import numpy as np

    from ssmm.backends import compile_functions, function_object
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path / "cache"))
    gen = tmp_path / "gen"
    shutil.copytree(_small_set(tmp_path), gen)
    src = gen / "c" / "ssmm_paper_closed_forms.c"
    obj = function_object(src, "mass_matrix")
    src.write_text(src.read_text() + "/* a comment */\n")
    assert function_object(src, "mass_matrix") == obj
    c = ssmm.load_model("paper_closed_forms", "c", generated=gen)
    n = ssmm.load_model("paper_closed_forms", "numpy", generated=gen)
    q = np.random.default_rng(1).normal(size=n.nq)
    assert np.allclose(c.mass_matrix(q), n.mass_matrix(q), rtol=1e-13, atol=0)
    lib = compile_functions(src, ["mass_matrix"])
    assert lib.is_file() and compile_functions(src, ["mass_matrix"]) == lib


def test_an_unchanged_source_is_not_preprocessed_again(tmp_path, monkeypatch):
    """The hash of a function's preprocessed text is remembered per source: asking again for an
    object that is there runs no compiler at all; a comment edit preprocesses once more and
    finds the same object; a damaged memo is preprocessed again, never trusted."""
    from ssmm.backends import compile as cc
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path / "cache"))
    src = _small_set(tmp_path) / "c" / "ssmm_paper_closed_forms.c"
    calls = tmp_path / "calls"
    wrapper = tmp_path / "cc.sh"
    wrapper.write_text(f'#!/bin/sh\necho "$@" >> {calls}\nexec cc "$@"\n')
    wrapper.chmod(0o755)
    monkeypatch.setenv("CC", str(wrapper))

    def runs():
        lines = calls.read_text().splitlines() if calls.exists() else []
        calls.unlink(missing_ok=True)
        return sum(" -E " in f" {x} " for x in lines), len(lines)
    obj = cc.function_object(src, "mass_matrix")
    assert runs() == (1, 2)                              # preprocessed, compiled
    assert cc.function_object(src, "mass_matrix") == obj and runs() == (0, 0)
    src.write_text(src.read_text() + "/* a comment */\n")
    assert cc.function_object(src, "mass_matrix") == obj and runs() == (1, 1)
    for damage in ("0" * 64 + "\n", b"\xff\xfe not text"):   # a hash of no object there; not a hash at all
        for memo in (tmp_path / "cache" / "keys" / "preprocessed").iterdir():
            memo.write_bytes(damage if isinstance(damage, bytes) else damage.encode())
        assert cc.function_object(src, "mass_matrix") == obj and runs() == (1, 1)
    obj.write_bytes(b"truncated")                       # an object that fails its record: made again
    assert cc.function_object(src, "mass_matrix") == obj and runs() == (1, 2) and obj.stat().st_size > 100


def test_the_large_functions_flags_follow_the_environment(tmp_path, monkeypatch):
    """$SSMM_LARGE_CFLAGS sets the flags of the functions compiled as large (unset or blank:
    LARGE_CFLAGS); another level is another library under another key, with the same values (to
    rounding: a compiler may contract floating-point operations at some levels)."""
    import ctypes

    import numpy as np

    from ssmm.backends.compile import LARGE_CFLAGS, compile_functions, large_cflags
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path / "cache"))
    src = _small_set(tmp_path) / "c" / "ssmm_paper_closed_forms.c"
    q = np.random.default_rng(2).normal(size=load_model(SMALL).nq)
    libs, values = [], []
    for level in ("-O0", "-O2", " "):
        monkeypatch.setenv("SSMM_LARGE_CFLAGS", level)
        assert large_cflags() == (tuple(level.split()) or LARGE_CFLAGS)
        libs.append(compile_functions(src, ["mass_matrix"], large=("mass_matrix",)))
        H = np.empty((len(q) - 1, len(q) - 1))
        P = ctypes.POINTER(ctypes.c_double)
        ctypes.CDLL(str(libs[-1])).ssmm_paper_closed_forms_mass_matrix(q.ctypes.data_as(P), H.ctypes.data_as(P))
        values.append(H)
    assert len(set(libs)) == 3
    assert all(np.allclose(values[0], v, rtol=1e-13, atol=0) for v in values[1:])    # (equal with gcc on x86-64)


def _small_set(tmp_path) -> Path:
    out = tmp_path / "small"
    if not out.exists():
        from ssmm.io import regenerate
        regenerate(load_model(SMALL), out, force=True)
    return out


def test_the_paper_check_is_a_product_of_its_own(tmp_path, monkeypatch):
    """Not part of a model's set; its reports carry their own key."""
    from derive.paper import product
    files = render_model(load_model(ROOT / "models" / "cat262c.toml"), only=["configuration_rate"],
                         targets=("numpy",), jobs=1)
    assert not any(p.startswith("paper_check") for p in files)
    made = product.product_files()
    assert set(made) == {"paper_check.json", "paper_check.md", product.MANIFEST}
    for rel, text in made.items():
        (tmp_path / rel).write_text(text)
    assert product.is_current(tmp_path)
    (tmp_path / "paper_check.md").write_text("edited\n")
    assert not product.is_current(tmp_path)
