"""The cache heals: a truncated, 0-byte, overwritten or unrecorded entry is
rebuilt with one notice and never loaded; concurrent builders of one entry do not
corrupt it; model variants whose files differ from their manifest are re-rendered;
``ssmm cache --info / --clear``."""
from __future__ import annotations

import ctypes
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from derive.model import DEFAULT_MODEL, ROOT
from ssmm import cache
from ssmm.backends import compile_shared
from ssmm.cli import main

SOURCE = "double ssmm_test_twice(double x) { return 2.0 * x; }\n" + "".join(
    f"double ssmm_pad_{i}(double x) {{ return x * {i}.0 + {i}; }}\n" for i in range(400))


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv("SSMM_CACHE", str(root))
    src = tmp_path / "twice.c"
    src.write_text(SOURCE)
    return root, src


def _twice(so):
    lib = ctypes.CDLL(str(so))
    lib.ssmm_test_twice.restype = ctypes.c_double
    lib.ssmm_test_twice.argtypes = [ctypes.c_double]
    return lib.ssmm_test_twice(21.0)


@pytest.mark.parametrize("damage", ["truncate", "empty", "overwrite", "no_record", "folder", "dangling_link"])
def test_damaged_library_is_rebuilt_with_one_notice(fresh_cache, capsys, damage):
    root, src = fresh_cache
    so = compile_shared(src)
    assert so.parent == root and cache.problem(so) is None
    assert capsys.readouterr().err == ""
    data = so.read_bytes()
    if damage == "truncate":
        so.write_bytes(data[:len(data) // 3])
    elif damage == "empty":
        so.write_bytes(b"")
    elif damage == "overwrite":
        mid = len(data) // 2
        so.write_bytes(data[:mid] + bytes(b ^ 0xFF for b in data[mid:mid + 8]) + data[mid + 8:])
    elif damage == "folder":                       # a folder where the library belongs
        so.unlink()
        (so / "inside").mkdir(parents=True)
        (so / "inside" / "x").write_text("x")
    elif damage == "dangling_link":
        so.unlink()
        so.symlink_to(root / "nowhere.so")
    else:
        cache.record_path(so).unlink()
    assert cache.problem(so) is not None
    again = compile_shared(src)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ssmm: note: cached library") and "rebuilding" in err[0]
    assert str(root) not in err[0]                 # named by entry, not by cache path
    assert again == so and cache.problem(so) is None and so.read_bytes() == data
    assert _twice(so) == 42.0


def test_truncated_library_in_a_new_process_is_not_loaded(fresh_cache):
    """The SIGBUS of the issue: a truncated library from an earlier run."""
    root, src = fresh_cache
    so = compile_shared(src)
    so.write_bytes(so.read_bytes()[:4096])
    code = textwrap.dedent(f"""
        import ctypes, sys
        from pathlib import Path
        from ssmm.backends import compile_shared
        lib = ctypes.CDLL(str(compile_shared(Path({str(src)!r}))))
        lib.ssmm_test_twice.restype = ctypes.c_double
        lib.ssmm_test_twice.argtypes = [ctypes.c_double]
        print(lib.ssmm_test_twice(4.0))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env={**__import__("os").environ, "SSMM_CACHE": str(root)}, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "8.0"
    assert len(r.stderr.strip().splitlines()) == 1 and "rebuilding" in r.stderr


def test_concurrent_builders_do_not_corrupt(fresh_cache):
    root, src = fresh_cache
    code = textwrap.dedent(f"""
        from pathlib import Path
        from ssmm.backends import compile_shared
        print(compile_shared(Path({str(src)!r})))
    """)
    env = {**__import__("os").environ, "SSMM_CACHE": str(root)}
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=env, cwd=ROOT) for _ in range(4)]
    outs = [p.communicate(timeout=180) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    paths = {o[0].strip() for o in outs}
    assert len(paths) == 1 and all(o[1] == "" for o in outs)
    so = Path(paths.pop())
    assert cache.problem(so) is None and _twice(so) == 42.0
    assert not [p for p in root.iterdir() if p.name.startswith(".")]     # no temporary files left


def _fake_renderer(monkeypatch):
    """ssmm.io.regenerate replaced by a renderer of one file with its manifest (fast); returns
    the list of the folders it was called for."""
    import hashlib

    import ssmm.io as writer
    calls = []

    def fake_regenerate(model, out, force=False, **kw):
        calls.append(out)
        (out / "x.txt").write_text("code\n")
        manifest = {"content_hash": "c0de", "files": {"x.txt": hashlib.sha256(b"code\n").hexdigest()}}
        (out / f"manifest_{model.name}.json").write_text(json.dumps(manifest))
        writer._produced(writer.subset_source(model)).parent.mkdir(parents=True, exist_ok=True)
        writer._produced(writer.subset_source(model)).write_text("c0de\n")
        return True, ["x.txt"]
    monkeypatch.setattr(writer, "regenerate", fake_regenerate)
    return calls


def test_variant_with_damaged_files_is_rendered_again(fresh_cache, monkeypatch, capsys):
    """A variant folder is verified by its manifest (a fake renderer keeps this fast)."""
    from ssmm.sim import variants
    calls = _fake_renderer(monkeypatch)
    over = {"parameters": {"payload": 123.0}} if "payload" in DEFAULT_MODEL.read_text() else \
        {"contact": {"friction": 0.55}}
    out, name, src = variants.variant(DEFAULT_MODEL, over)
    assert len(calls) == 1 and (out / "x.txt").read_text() == "code\n"
    assert variants.variant(DEFAULT_MODEL, over)[0] == out and len(calls) == 1     # reused
    (out / "x.txt").write_text("")                                                  # damaged
    capsys.readouterr()
    variants.variant(DEFAULT_MODEL, over)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(calls) == 2 and (out / "x.txt").read_text() == "code\n"
    assert len(err) == 1 and "model variant" in err[0] and "rebuilding" in err[0]
    rows = cache.info()
    assert [r["status"] for r in rows if r["kind"] == "model variant"] == ["ok"]


def test_a_model_file_of_its_own_renders_into_an_empty_cache(fresh_cache, monkeypatch):
    """The paper's model file, no overrides, as the first use of an empty cache: its variant
    folder is made (once the overrides' copy of a model file was what created it)."""
    from ssmm.sim import variants
    calls = _fake_renderer(monkeypatch)
    root, _ = fresh_cache
    assert not root.exists()
    out, name, src = variants.variant(ROOT / "models" / "cat262c_paper.toml")
    assert name == "cat262c_paper" and src == ROOT / "models" / "cat262c_paper.toml"
    assert len(calls) == 1 and out.parent == root / "variants" and (out / "x.txt").is_file()


def test_invalid_overrides_name_the_model_and_leave_no_cache_file(fresh_cache):
    from ssmm.sim import variants
    from ssmm.sim.errors import ScenarioError
    root, _ = fresh_cache
    with pytest.raises(ScenarioError) as e:
        variants.variant(DEFAULT_MODEL, {"contact": {"friction": -1.0}})
    msg = str(e.value)
    assert "contact.friction" in msg and str(DEFAULT_MODEL) in msg and str(root) not in msg
    assert not list((root / "variants" / "models").glob("*.toml"))


def test_cache_info_and_clear(fresh_cache, capsys):
    root, src = fresh_cache
    so = compile_shared(src)
    assert main(["cache", "--info"]) == 0
    out = capsys.readouterr().out
    assert "1 entry" in out and "0 unusable" in out and so.name in out
    so.write_bytes(b"")
    assert main(["cache"]) == 0
    assert "1 unusable" in capsys.readouterr().out
    assert main(["cache", "--clear"]) == 0
    assert "removed" in capsys.readouterr().out and not list(root.iterdir())


def test_synthetic_log_entry_is_verified(tmp_path, capsys):
    """make_log's entry (a log and its sidecar) is used only when both match their records."""
    log, side = tmp_path / "log_x.csv", tmp_path / "log_x.json"
    assert not cache.usable((log, side), "synthetic log log_x.csv")
    assert capsys.readouterr().err == ""                     # simply missing: no notice
    log.write_text("t,x\n0,1\n")
    side.write_text("{}\n")
    cache.record(log), cache.record(side)
    assert cache.usable((log, side), "synthetic log log_x.csv")
    log.write_text("t,x\n0,")                                # a partial write of an old version
    assert not cache.usable((log, side), "synthetic log log_x.csv")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "synthetic log log_x.csv" in err[0] and "rebuilding" in err[0]


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGKILL"])
def test_a_builder_killed_by_a_signal_leaves_no_entry(fresh_cache, sig):
    """A real signal at several moments of a library build (compiling, then after the
    compiler is done): the entry is either complete and verified or absent, never loaded
    half-made; the next build succeeds, says nothing, and leaves no temporary file."""
    import signal
    import time
    root, src = fresh_cache
    big = src.with_name("big.c")                       # ~2 s of compiling at -O2 (unrolled loops)
    big.write_text(SOURCE + "".join(f"double ssmm_more_{i}(double x) {{ double s = 0; for (int k = 0; k < {i % 17 + 3}; ++k) "
                                    f"s += x * k + {i}; return s; }}\n" for i in range(600)))
    code = f"from pathlib import Path; from ssmm.backends import compile_shared; compile_shared(Path({str(big)!r}))"
    env = {**os.environ, "SSMM_CACHE": str(root)}
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, check=True, timeout=300)
    build_time = time.monotonic() - t0
    for so in root.glob("big_*.so"):
        so.unlink()
        cache.record_path(so).unlink()
    for frac in (0.3, 0.7):
        p = subprocess.Popen([sys.executable, "-c", code], env=env, cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(frac * build_time)
        p.send_signal(getattr(signal, sig))
        p.communicate(timeout=120)
        entries = list(root.glob("big_*.so"))
        assert all(cache.problem(e) is None for e in entries), (frac, [cache.problem(e) for e in entries])
    r = subprocess.run([sys.executable, "-c", code + "; print('ok')"], env=env, cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok" and r.stderr == "", r.stderr
    (so,) = root.glob("big_*.so")
    assert cache.problem(so) is None and _twice(so) == 42.0
    assert not [x.name for x in root.iterdir() if x.name.startswith(".")]


def test_the_cache_folder_is_absolute_and_an_empty_setting_is_unset(tmp_path, monkeypatch):
    """A relative $SSMM_CACHE is taken from the working folder and made absolute (ctypes
    would search the library path for a bare library name); an empty one means unset."""
    from ssmm.cache import cache_dir
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SSMM_CACHE", "rel")
    assert cache_dir() == tmp_path / "rel" and cache_dir().is_absolute()
    monkeypatch.setenv("SSMM_CACHE", "")
    assert cache_dir() == Path.home() / ".cache" / "ssmm"


_AT_ONCE = textwrap.dedent('''
    import sys, time
    from pathlib import Path
    go = Path(sys.argv[1])
    from ssmm.data import synth
    from ssmm.sim.variants import variant
    simulate = synth.simulate

    def counted(sc):
        print("simulated", flush=True)
        return simulate(sc)
    synth.simulate = counted
    print("ready", flush=True)
    while not go.exists():
        time.sleep(0.01)
    out, _, _ = variant(sys.argv[2], progress=lambda msg: print("rendered", flush=True))
    print("variant", out.name)
    print("log", synth.make_log(synth.Scenario(duration=0.4, seed=int(sys.argv[3]))).name)
''')


def test_concurrent_requests_render_a_variant_and_simulate_a_log_once(tmp_path):
    """Two processes asking at the same moment for the same model variant (the paper check's
    two-body model) and the same synthetic log: one renders and simulates, the other waits for
    it and finds the finished entry (a lock per entry; both get the same folder and log)."""
    go = tmp_path / "go"
    model = ROOT / "models" / "paper_closed_forms.toml"
    env = {**os.environ, "SSMM_CACHE": str(tmp_path / "cache")}    # empty: neither exists yet
    procs = [subprocess.Popen([sys.executable, "-c", _AT_ONCE, str(go), str(model), "5"], cwd=ROOT, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    try:
        for p in procs:
            assert p.stdout.readline().strip() == "ready"
        go.write_text("")
        outs = [p.communicate(timeout=300) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    assert all(p.returncode == 0 for p in procs), [err for _, err in outs]
    lines = [out.split() for out, _ in outs]
    assert sum(ln.count("rendered") for ln in lines) == 1
    assert sum(ln.count("simulated") for ln in lines) == 1
    for key in ("variant", "log"):
        assert len({ln[ln.index(key) + 1] for ln in lines}) == 1


def test_a_cache_setting_that_is_a_file_is_one_line_naming_the_variable(tmp_path, monkeypatch, capsys):
    f = tmp_path / "not_a_folder"
    f.write_text("x")
    monkeypatch.setenv("SSMM_CACHE", str(f))
    assert main(["cache", "--info"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"ssmm: error: SSMM_CACHE={f}: exists and is not a folder (the cache needs a folder: set SSMM_CACHE to one)"
