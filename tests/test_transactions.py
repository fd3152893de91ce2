"""``regenerate`` and ``identify --apply`` write all or nothing.

A model file and its generated set are rendered once (the paper check's two-body model:
what is tested is how a set is written, not what it holds; ~3 s instead of ~15 s each); then the write phase is
interrupted at every step (a hook raising before the k-th staged write and the
k-th rename, with and without the in-process rollback, i.e. as if killed), and
by real signals (SIGTERM / SIGINT through ``ssmm.cli.main``, SIGKILL followed by
the next run's recovery).  After each, the model file and generated set form a
consistent pair: every file the manifest lists has its recorded hash, and the
manifest's input hash is the model file's.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from derive.emit.pipeline import render_model
from derive.model import ROOT, load_model
from ssmm import transaction as tx
from ssmm.io import regenerate


def write_set(out, files, also):
    return regenerate(None, out, also=also, files=files)


MODEL = ROOT / "models" / "paper_closed_forms.toml"
NAME = "paper_closed_forms"
MANIFEST = f"manifest_{NAME}.json"


DIGESTS = {}


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """(folder with m.toml + generated/ consistent, new model text, new rendered files)."""
    d = tmp_path_factory.mktemp("txn")
    old_text = MODEL.read_text()
    (d / "m.toml").write_text(old_text)
    regenerate(load_model(d / "m.toml"), d / "generated", force=True, state_jacobian=False)
    DIGESTS[old_text] = json.loads((d / "generated" / MANIFEST).read_text())["content_hash"]
    new_text = re.sub(r"(?m)^\[contact\].*$", "[contact]\n# edited", old_text, count=1)
    new_text = re.sub(r"(?m)^friction\s*=.*$", "friction = 0.7", new_text, count=1)
    nd = d / "new"
    nd.mkdir()
    (nd / "m.toml").write_text(new_text)
    new_files = render_model(load_model(nd / "m.toml"), state_jacobian=False)
    DIGESTS[new_text] = json.loads(new_files[MANIFEST])["content_hash"]
    snap = d / "snapshot"
    shutil.copytree(d / "generated", snap / "generated")
    shutil.copy(d / "m.toml", snap / "m.toml")
    return d, new_text, new_files


def _reset(d):
    shutil.rmtree(d / "generated")
    shutil.copytree(d / "snapshot" / "generated", d / "generated")
    shutil.copy(d / "snapshot" / "m.toml", d / "m.toml")


def _state(d) -> str:
    """'old' or 'new' when the pair is consistent; else an assertion."""
    gen = d / "generated"
    manifest = json.loads((gen / MANIFEST).read_text())
    for rel, sha in manifest["files"].items():
        assert hashlib.sha256((gen / rel).read_bytes()).hexdigest() == sha, f"{rel}: not from the manifest's set"
    # (the digests of the two model texts, taken once: derive/ may change while the test runs)
    assert manifest["content_hash"] == DIGESTS[(d / "m.toml").read_text()], "model file and code out of step"
    leftovers = [p.name for p in [*gen.rglob(".*txn-*"), *d.glob(".*txn-*")]]
    assert not leftovers, leftovers
    assert not (gen / tx.JOURNAL).exists()
    return "new" if "# edited" in (d / "m.toml").read_text() else "old"


def _hook_at(kind, k, exc=RuntimeError):
    def hook(kind_, i):
        if kind_ == kind and i == k:
            raise exc(f"hook at {kind} {k}")
    return hook


def test_every_interruption_point_is_rolled_back(pair, monkeypatch):
    d, new_text, new_files = pair
    nrenames = len(new_files) + 1
    seen = 0
    for kind in ("write", "rename"):
        for k in range(nrenames):
            for rollback in (True, False):       # False: as if killed -> the next run recovers
                _reset(d)
                monkeypatch.setattr(tx, "HOOK", _hook_at(kind, k))
                monkeypatch.setattr(tx, "ROLLBACK", rollback)
                try:
                    write_set(d / "generated", new_files, {d / "m.toml": new_text})
                except RuntimeError as exc:
                    assert rollback is False or "rolled back" in exc.ssmm_note
                    seen += 1
                else:                            # fewer entries than k: it completed
                    assert _state(d) == "new"
                    continue
                monkeypatch.setattr(tx, "HOOK", None)
                if not rollback:
                    assert tx.pending(d / "generated")
                    assert tx.recover(d / "generated") is not None
                assert _state(d) == "old", (kind, k, rollback)
    assert seen >= 2 * 2 * 5


def test_crash_after_commit_is_finished_by_the_next_run(pair, monkeypatch):
    d, new_text, new_files = pair
    _reset(d)
    monkeypatch.setattr(tx, "HOOK", _hook_at("finish", 0))
    with pytest.raises(RuntimeError):
        write_set(d / "generated", new_files, {d / "m.toml": new_text})
    monkeypatch.setattr(tx, "HOOK", None)
    assert "finished" in tx.recover(d / "generated")
    assert _state(d) == "new"
    _reset(d)


def test_a_target_that_is_a_folder_changes_nothing(pair):
    d, new_text, new_files = pair
    _reset(d)
    victim = d / "generated" / "python" / f"ssmm_{NAME}.py"
    victim.unlink()
    victim.mkdir()
    before = {p: p.read_bytes() for p in (d / "generated").rglob("*") if p.is_file()}
    with pytest.raises(IsADirectoryError):
        write_set(d / "generated", new_files, {d / "m.toml": new_text})
    assert {p: p.read_bytes() for p in (d / "generated").rglob("*") if p.is_file()} == before
    assert "# edited" not in (d / "m.toml").read_text()
    _reset(d)


DRIVER = textwrap.dedent("""
    import json, os, signal, sys
    sys.path.insert(0, {root!r})
    import derive.emit.pipeline as pl
    import ssmm.io
    import ssmm.transaction as tx
    files = json.load(open({files!r}))
    pl.render_model = lambda model, *a, **kw: files
    kind, k, sig = sys.argv[1], int(sys.argv[2]), getattr(signal, sys.argv[3])
    # Ctrl-C's handler even when started with SIGINT ignored (a background job of a shell)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    def hook(kind_, i):
        if kind_ == kind and i == k:
            os.kill(os.getpid(), sig)
    tx.HOOK = hook
    from ssmm.cli import main
    if sys.argv[4] == "apply":          # model file + generated set, as identify --apply writes them
        text = open({new_model!r}).read()
        ssmm.io.regenerate(None, {gen!r}, also={{{model!r}: text}}, files=files)
        sys.exit(0)
    sys.exit(main(["regenerate", "--model", {model!r}, "--out", {gen!r}, "--force"]))
""")


@pytest.mark.parametrize("sig,code", [("SIGTERM", 143), ("SIGINT", 130)])
def test_real_signal_during_regenerate(pair, tmp_path, sig, code):
    d, new_text, new_files = pair
    _reset(d)
    (d / "m.toml").write_text(new_text)              # the user edited the model, then regenerates
    files = tmp_path / "files.json"
    files.write_text(json.dumps(new_files))
    script = tmp_path / "driver.py"
    script.write_text(DRIVER.format(root=str(ROOT), files=str(files), model=str(d / "m.toml"),
                                    gen=str(d / "generated"), new_model=str(d / "m.toml")))
    changed = [r for r, t in new_files.items() if (d / "generated" / r).read_text() != t]
    assert len(changed) >= 4
    for k in (0, 2, len(changed) - 1):
        _reset(d)
        (d / "m.toml").write_text(new_text)
        old_manifest = (d / "generated" / MANIFEST).read_bytes()
        r = subprocess.run([sys.executable, str(script), "rename", str(k), sig, "regenerate"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == code, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "interrupted" in lines[0] and "rolled back" in lines[0], r.stderr
        assert "Traceback" not in r.stderr
        assert (d / "generated" / MANIFEST).read_bytes() == old_manifest
        (d / "m.toml").write_text((d / "snapshot" / "m.toml").read_text())
        assert _state(d) == "old"
    _reset(d)


def test_sigkill_during_apply_write_is_recovered(pair, tmp_path):
    d, new_text, new_files = pair
    files = tmp_path / "files.json"
    files.write_text(json.dumps(new_files))
    new_model = tmp_path / "new.toml"
    new_model.write_text(new_text)
    script = tmp_path / "driver.py"
    script.write_text(DRIVER.format(root=str(ROOT), files=str(files), model=str(d / "m.toml"),
                                    gen=str(d / "generated"), new_model=str(new_model)))
    changed = [r for r, t in new_files.items() if (d / "generated" / r).read_text() != t]
    for k in (0, 2, len(changed)):                  # len(changed): the model file's rename
        _reset(d)
        r = subprocess.run([sys.executable, str(script), "rename", str(k), "SIGKILL", "apply"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == -signal.SIGKILL, r.stderr
        assert tx.pending(d / "generated")
        from ssmm.backends import load_model as load_generated
        load_generated(NAME, "numpy", d / "generated")      # any later loader recovers first
        assert not tx.pending(d / "generated")
        assert _state(d) == "old"
    _reset(d)


def test_a_closed_pipe_is_no_error(capsys, monkeypatch):
    """`ssmm urdf | head -1`: the reader leaves early; ssmm stops quietly with 141 (as cat does)."""
    import io
    import sys

    from ssmm.cli import main

    class ClosedPipe(io.TextIOBase):
        def write(self, s):
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    assert main(["urdf"]) == 141
    assert capsys.readouterr().err == ""
