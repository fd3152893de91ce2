"""One expression graph, three targets, all agreeing with the derivation,
with Pinocchio, and with finite differences; deterministic, drift-checked output."""
import ctypes
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import symengine as se
import sympy as sp

import ssmm
from derive import dynamics as dyn
from derive.contact import contact_kinematics, contact_law
from derive.emit.functions import derive_functions
from derive.emit.pipeline import without_inputs   # a manifest's key of the sources that produced it: advisory
from derive.emit.targets.c.printer import CPrinter
from derive.emit.targets.casadi.printer import CasadiPrinter
from derive.emit.targets.python.printer import NumPyPrinter
from derive.ground import FLAT
from derive.model import ROOT, build_tree
from derive.scalar import greater, maximum, where
from tests.conftest import random_states

BACKENDS = ("numpy", "c", "casadi")
N = 1000


def rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1e-300)


@pytest.fixture(scope="module")
def models():
    return {b: ssmm.load_model("cat262c", backend=b) for b in BACKENDS}


@pytest.fixture(scope="module")
def states(cat):
    return random_states(cat, N, seed=3)


@pytest.mark.parametrize("backend", BACKENDS)
def test_forward_dynamics_matches_pinocchio(models, states, cat, backend):
    from tests.pin_reference import from_pin_v, pin_fext, pin_model, to_pin_q, to_pin_v
    import pinocchio as pin
    pm = pin_model(cat)
    q, v, tau, fext, g = states
    a = models[backend].forward_dynamics(q, v, tau, fext, g)
    worst = 0.0
    for k in range(N):
        ref = from_pin_v(pm, pin.aba(pm.model, pm.data, to_pin_q(pm, q[k]), to_pin_v(pm, v[k]),
                                     to_pin_v(pm, np.concatenate([np.zeros(6), tau[k]])),
                                     pin_fext(pm, fext[k])))
        worst = max(worst, rel(a[k], ref))
    assert worst <= 1e-10


@pytest.mark.parametrize("backend", ("c", "casadi"))
def test_targets_agree(models, states, backend):
    q, v, tau, fext, g = states
    ref, other = models["numpy"], models[backend]
    assert rel(other.forward_dynamics(q, v, tau, fext, g), ref.forward_dynamics(q, v, tau, fext, g)) <= 1e-12
    assert rel(other.mass_matrix(q), ref.mass_matrix(q)) <= 1e-12
    assert rel(other.bias_forces(q, v, fext, g), ref.bias_forces(q, v, fext, g)) <= 1e-12
    vd = ref.forward_dynamics(q, v, tau, fext, g)
    assert rel(other.inverse_dynamics(q, v, vd, fext, g), ref.inverse_dynamics(q, v, vd, fext, g)) <= 1e-12
    for a, b in zip(other.forward_dynamics_split(q[:50], v[:50], tau[:50], fext[:50], g[:50]),
                    ref.forward_dynamics_split(q[:50], v[:50], tau[:50], fext[:50], g[:50])):
        assert rel(a, b) <= 1e-12
    bump = np.array([0.1, 0.02, -0.03, 0.25, 1.0, 0.5, 2.0])
    for ground in (FLAT, bump):
        for a, b in zip(other.contact_kinematics(q, v, ground), ref.contact_kinematics(q, v, ground)):
            assert rel(a, b) <= 1e-12
        for a, b in zip(other.contact_gaps(q, v, ground), ref.contact_gaps(q, v, ground)):
            assert rel(a, b) <= 1e-12
        for a, b in zip(other.contact_linearization(q[:100], v[:100], ground),
                        ref.contact_linearization(q[:100], v[:100], ground)):
            assert rel(a, b) <= 1e-12
        p, pd = ref.contact_kinematics(q[:100], v[:100], ground)
        u = np.random.default_rng(5).normal(size=(100, 2)) * 1e-5
        pt = p[:, 8] - [0.0, 0.0, 2e-4]                       # a wheel's point, pushed into the ground
        for a, b in zip(other.contact_force_jacobian(pt, pd[:, 8], u, ground),
                        ref.contact_force_jacobian(pt, pd[:, 8], u, ground)):
            assert rel(a, b) <= 1e-12


def test_generated_matches_float_derivation(models, states, cat):
    """Each generated function against the scalar-generic derivation run on floats."""
    t = build_tree(cat)
    q, v, tau, fext, g = (x[:100] for x in states)
    M = models["numpy"]
    vd = M.forward_dynamics(q, v, tau, fext, g)
    H, C = M.mass_matrix(q), M.bias_forces(q, v, fext, g)
    p, pd = M.contact_kinematics(q, v, FLAT)
    c, ext = M.forward_dynamics_split(q, v, tau, fext, g)
    for k in range(100):
        assert rel(vd[k], dyn.aba(t, q[k], v[k], tau[k], fext[k], g[k])) <= 1e-12
        assert rel(H[k], dyn.crba(t, q[k])) <= 1e-12
        assert rel(C[k], dyn.bias_forces(t, q[k], v[k], fext[k], g[k])) <= 1e-12
        P, Pd = contact_kinematics(t, q[k], v[k])
        assert rel(p[k], P) <= 1e-12 and rel(pd[k], Pd) <= 1e-12
        # the split: parts sum to vdot; the c part has no external force
        assert rel(c[k] + ext[k].sum(axis=0), vd[k]) <= 1e-12
        assert rel(c[k], dyn.aba(t, q[k], v[k], tau[k], np.zeros(36), g[k])) <= 1e-12
    # H vdot + C = [0; tau]
    lhs = np.einsum("nij,nj->ni", H, vd) + C
    assert np.abs(lhs[:, :6]).max() <= 1e-8 * np.abs(C).max()
    assert rel(lhs[:, 6:], tau) <= 1e-10


def test_generated_matches_sympy_graph(models, states, cat):
    """The emitted code evaluates the expression graph it was printed from (SymEngine's,
    converted to SymPy and evaluated there to 30 digits)."""
    fns = {f.name: f for f in derive_functions(cat, only=["forward_dynamics"])}
    assert list(fns) == ["forward_dynamics"]
    q, v, tau, fext, g = (x[:3] for x in states)
    f = fns["forward_dynamics"]
    body = [(sp.sympify(s), sp.sympify(e)) for s, e in f.body]
    for k in range(3):
        values = {}
        for (name, syms), arr in zip(f.inputs, (q[k], v[k], tau[k], fext[k], g[k])):
            values.update({sp.sympify(s): sp.Float(float(x), 30) for s, x in zip(syms, arr)})
        for s, e in body:
            values[s] = e.xreplace(values).evalf(30)
        out = np.array([float(sp.sympify(e).xreplace(values).evalf(30)) for e in f.outputs[0][2]])
        assert rel(models["c"].forward_dynamics(q[k], v[k], tau[k], fext[k], g[k]), out) <= 1e-12


def test_contact_force_targets_agree(models, cat):
    rng = np.random.default_rng(5)
    n = 2000
    p = rng.normal(scale=1e-4, size=(n, 3))
    pd = rng.normal(scale=0.3, size=(n, 3))
    u = rng.normal(scale=1e-5, size=(n, 2))
    ref = [contact_law(p[k], pd[k], u[k], cat.contact.stiffness, cat.contact.damping, cat.contact.friction)
           for k in range(n)]
    F, U = np.array([r[0] for r in ref]), np.array([r[1] for r in ref])
    for b in BACKENDS:
        f, ud, fn, lam = models[b].contact_force(p, pd, u, FLAT)
        assert rel(f, F) <= 1e-12 and rel(ud, U) <= 1e-12, b
        assert rel(fn[:, 0], F[:, 2]) <= 1e-12   # flat ground: the normal is z
    # the branches are all exercised: in/out of contact, stick and slip
    fn = F[:, 2]
    mu_fn = cat.contact.friction * fn
    ft = np.hypot(F[:, 0], F[:, 1])
    assert (p[:, 2] > 0).any() and (fn > 0).any()
    assert np.isclose(ft[fn > 0], mu_fn[fn > 0], rtol=1e-9).any()          # slipping on the cone
    assert (ft[fn > 0] < mu_fn[fn > 0] * (1 - 1e-6)).any()                   # sticking inside it
    assert np.all(ft <= mu_fn * (1 + 1e-9) + 1e-12)                          # never outside


def test_casadi_jacobian_matches_finite_differences(models, states):
    import casadi as ca
    f = models["casadi"].casadi_function("forward_dynamics")
    q, v, tau, fext, g = (x[0] for x in states)
    qs, vs = ca.SX.sym("q", 12), ca.SX.sym("v", 11)
    J = ca.Function("J", [qs, vs], [ca.jacobian(f(qs, vs, tau, fext, g), ca.vertcat(qs, vs))])
    Jn = np.array(J(q, v))
    x0 = np.concatenate([q, v])
    h = 1e-6
    Jfd = np.zeros_like(Jn)
    for i in range(23):
        e = np.zeros(23)
        e[i] = h
        fp = np.array(f(*(np.split(x0 + e, [12])), tau, fext, g)).ravel()
        fm = np.array(f(*(np.split(x0 - e, [12])), tau, fext, g)).ravel()
        Jfd[:, i] = (fp - fm) / (2 * h)
    assert rel(Jn, Jfd) <= 1e-6


def test_casadi_function_serialises(models, states, tmp_path):
    import casadi as ca
    f = models["casadi"].casadi_function("forward_dynamics")
    f.save(str(tmp_path / "fd.casadi"))
    g = ca.Function.load(str(tmp_path / "fd.casadi"))
    q, v, tau, fext, grav = (x[0] for x in states)
    assert rel(np.array(g(q, v, tau, fext, grav)).ravel(), np.array(f(q, v, tau, fext, grav)).ravel()) == 0
    assert f.name_in() == ["q", "v", "tau", "fext", "gravity"] and f.name_out() == ["vdot"]


def test_c_compiles_strictly_and_runs_clean_under_sanitizers(tmp_path, states, models):
    cc = shutil.which("cc") or shutil.which("gcc")
    src = ROOT / "generated" / "c" / "ssmm_cat262c.c"
    warnings = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
    # strictly and optimised (-O1: the flow analyses behind -Wmaybe-uninitialized run), without
    # the 74k-operation state Jacobian (~25 s more at -O1; test_derivatives.py compiles it
    # and the derivatives it runs strictly at -O0, under the sanitizers); the sanitizer build below: -O0
    # (an -O1 sanitizer build of this file takes ~45 s), without the derivatives (sanitized
    # there: 2.7 s instead of 6.1 s)
    subprocess.run([cc, "-O1", *warnings, "-DSSMM_NO_STATE_JACOBIAN", "-c", str(src), "-o", str(tmp_path / "x.o")],
                   check=True)
    q, v, tau, fext, g = (x[:200] for x in states)
    np.savetxt(tmp_path / "in.txt", np.hstack([q, v, tau, fext, g]))
    driver = tmp_path / "drv.c"
    driver.write_text(r'''
#include <stdio.h>
#include "ssmm_cat262c.h"
int main(void) {
    double x[12 + 11 + 5 + 36 + 3], vd[11], H[121], P[SSMM_CAT262C_NCONTACT * 3], Pd[SSMM_CAT262C_NCONTACT * 3];
    const double ground[7] = {0, 0, 0, 0, 0, 0, 1};
    for (;;) {
        for (int i = 0; i < 67; ++i) if (scanf("%lf", &x[i]) != 1) return 0;
        ssmm_cat262c_forward_dynamics(x, x + 12, x + 23, x + 28, x + 64, vd);
        ssmm_cat262c_mass_matrix(x, H);
        ssmm_cat262c_contact_kinematics(x, x + 12, ground, P, Pd);
        for (int i = 0; i < 11; ++i) printf("%.17g ", vd[i]);
        printf("%.17g %.17g\n", H[60], P[SSMM_CAT262C_NCONTACT * 3 - 1]);
    }
}
''')
    exe = tmp_path / "drv"
    subprocess.run([cc, *warnings, "-g", "-O0", "-DSSMM_NO_DERIVATIVES", "-fsanitize=address,undefined",
                    "-fno-sanitize-recover=all", f"-I{src.parent}", str(driver), str(src), "-o", str(exe), "-lm"],
                   check=True)
    with open(tmp_path / "in.txt") as fh:
        res = subprocess.run([str(exe)], stdin=fh, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "runtime error" not in res.stderr and "AddressSanitizer" not in res.stderr
    out = np.loadtxt(res.stdout.splitlines())
    assert out.shape == (200, 13)
    M = models["numpy"]
    assert rel(out[:, :11], M.forward_dynamics(q, v, tau, fext, g)) <= 1e-12
    assert rel(out[:, 11], M.mass_matrix(q)[:, 5, 5]) <= 1e-12


def _regen(out, seed, model=None):
    env = dict(os.environ, PYTHONHASHSEED=str(seed))
    cmd = [sys.executable, "-m", "ssmm.cli", "regenerate", "--force", "--out", str(out)]
    if model:
        cmd += ["--model", str(model)]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)


def _tree_bytes(d: Path):
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def test_output_is_deterministic_across_hash_seeds(tmp_path):
    """A fresh regeneration under PYTHONHASHSEED=0 equals, byte for byte, the committed
    generated/ (made under a random seed), and CI's `make check` regenerates under yet
    another random seed: three hash seeds, byte-identical files.  (One derivation here:
    a second seed in this test would re-prove what `make check` does.)"""
    out = tmp_path / "gen0"
    res = _regen(out, 0)
    assert res.returncode == 0, res.stderr
    fresh, committed = _tree_bytes(out), _tree_bytes(ROOT / "generated")
    paper = {"paper_check.json", "paper_check.md", "manifest_paper_check.json"}   # ssmm check-paper's product
    committed = {p: b for p, b in committed.items() if p not in paper}
    assert "c/ssmm_cat262c.c" in fresh and sorted(fresh) == sorted(committed)
    for rel_path, data in fresh.items():
        assert without_inputs(rel_path, committed[rel_path].decode()) == without_inputs(rel_path, data.decode()), \
            rel_path


# The regeneration mechanics (drift, repair, skip) on the paper check's two-body model: one
# derivation of ~3 s each instead of the machine's ~25 s; the committed generated/ of the
# machine is compared byte for byte above and by `make check`.
SMALL = ROOT / "models" / "paper_closed_forms.toml"


@pytest.fixture(scope="module")
def small_set(tmp_path_factory):
    """The two-body model's generated set, rendered once (a folder not to be changed)."""
    from derive.model import load_model
    from ssmm.io import regenerate
    out = tmp_path_factory.mktemp("small") / "gen"
    regenerate(load_model(SMALL), out, force=True)
    return out


def test_check_reports_drift_with_a_diff(small_set, tmp_path, capsys):
    """One character changed in one file of a copy of a generated set: `ssmm check` exits 1
    with a unified diff of that file alone (the rest of the copy matches the fresh derivation)."""
    copy = tmp_path / "gen"
    shutil.copytree(small_set, copy)
    from ssmm.cli import main
    assert main(["check", "--model", str(SMALL), "--out", str(copy)]) == 0
    src = copy / "c" / "ssmm_paper_closed_forms.c"
    src.write_text(src.read_text().replace("x0", "x0 ", 1))
    capsys.readouterr()
    assert main(["check", "--model", str(SMALL), "--out", str(copy)]) == 1
    out = capsys.readouterr().out
    name = "generated/c/ssmm_paper_closed_forms.c"
    assert out.startswith(f"--- a/{name}\n+++ b/{name}\n")
    assert [line for line in out.splitlines() if line.startswith("--- ")] == [f"--- a/{name}"]
    removed = [line[1:] for line in out.splitlines() if line.startswith("-") and not line.startswith("---")]
    added = [line[1:] for line in out.splitlines() if line.startswith("+") and not line.startswith("+++")]
    assert len(removed) == len(added) == 1 and removed[0] == added[0].replace("x0", "x0 ", 1)


def test_regenerate_repairs_edits_then_skips(small_set, tmp_path, capsys):
    """A hand-edited file is put back by one derivation (only that file written), after which
    the set is known current: the next run skips without deriving."""
    from ssmm.cli import main
    out = tmp_path / "gen"
    shutil.copytree(small_set, out)
    (out / "python" / "ssmm_paper_closed_forms.py").write_text("# edited by hand\n")
    capsys.readouterr()
    assert main(["regenerate", "--model", str(SMALL), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "python/ssmm_paper_closed_forms.py" in text and "c/ssmm_paper_closed_forms.c" not in text
    assert _tree_bytes(out) == _tree_bytes(small_set)
    assert main(["regenerate", "--model", str(SMALL), "--out", str(out)]) == 0
    assert "up to date" in capsys.readouterr().out


def test_failed_regeneration_leaves_old_files(tmp_path, monkeypatch):
    from derive.emit import pipeline
    out = tmp_path / "gen"
    shutil.copytree(ROOT / "generated", out)
    before = _tree_bytes(out)

    def boom(*a, **k):
        raise RuntimeError("derivation failed")
    monkeypatch.setattr(pipeline, "products", boom)
    from derive.model import load_model
    from ssmm.io import regenerate
    with pytest.raises(RuntimeError):
        regenerate(load_model(), out, force=True)
    assert _tree_bytes(out) == before


def test_bad_model_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "models" / "cat262c.toml").read_text().replace('mass = "m1"', 'mass = -1'))
    out = tmp_path / "gen"
    res = _regen(out, 0, bad)
    assert res.returncode == 2
    assert "mass" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_bucket_enabled_end_to_end(tmp_path, monkeypatch):
    """Turning the bucket on is a model-file change only: derive, emit (every function but
    the state Jacobian, in every target: the model variant a tool renders for a model file
    of its own), load, agree with Pinocchio.  (The whole set through `ssmm regenerate`:
    the determinism test, test_data_apply and the model without wheels below.)"""
    from derive.model import load_model
    from ssmm.sim.variants import variant
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "cat262c.toml"
    path.write_text((ROOT / "models" / "cat262c.toml").read_text().replace("enabled = false", "enabled = true"))
    model = load_model(path)
    assert [b.name for b in model.bodies][-1] == "bucket" and model.nv == 12
    out, name, _ = variant(path)
    assert out.is_relative_to(tmp_path / "cache") and name == "cat262c"
    header = (out / "c" / "ssmm_cat262c.h").read_text()
    assert "forward_dynamics_derivatives" in header and "control_dynamics_jacobian" in header
    for b in BACKENDS:
        M = ssmm.load_model("cat262c", backend=b, generated=out)
        assert M.nv == 12 and M.ncontact == 8 + 4 + 1 + 1     # corners, round tyres, arm and bucket tips
        assert _worst_vs_pinocchio(model, M, 50, seed=9) <= 1e-10


def _worst_vs_pinocchio(model, M, n, seed):
    """Largest relative difference of M.forward_dynamics from Pinocchio's ABA on n random states."""
    from tests.pin_reference import from_pin_v, pin_fext, pin_model, to_pin_q, to_pin_v
    import pinocchio as pin
    pm = pin_model(model)
    q, v, tau, fext, g = random_states(model, n, seed=seed)
    a = M.forward_dynamics(q, v, tau, fext, g)
    return max(rel(a[k], from_pin_v(pm, pin.aba(pm.model, pm.data, to_pin_q(pm, q[k]), to_pin_v(pm, v[k]),
                                                to_pin_v(pm, np.concatenate([np.zeros(6), tau[k]])),
                                                pin_fext(pm, fext[k]))))
               for k in range(n))


def test_a_model_without_wheels_regenerates_without_a_control_model(tmp_path):
    """models/paper_closed_forms.toml (base and arm, no wheels) has no control model: its
    package is emitted without control_dynamics / wheel_loads (and their Jacobians) and
    its forward dynamics agree with Pinocchio."""
    from derive.model import load_model
    path = ROOT / "models" / "paper_closed_forms.toml"
    out = tmp_path / "gen"
    res = _regen(out, 0, path)
    assert res.returncode == 0, res.stderr
    assert not (out / "paper_check.md").exists()          # the paper check: the built-in model's set only
    assert (ROOT / "generated" / "paper_check.md").is_file()
    header = (out / "c" / "ssmm_paper_closed_forms.h").read_text()
    assert "forward_dynamics" in header and "control_dynamics" not in header and "wheel_loads" not in header
    model = load_model(path)
    for b in BACKENDS:
        M = ssmm.load_model("paper_closed_forms", backend=b, generated=out)
        assert not hasattr(M, "control_dynamics")
        assert _worst_vs_pinocchio(model, M, 20, seed=4) <= 1e-10


def test_a_source_change_that_emits_the_same_code_changes_nothing(small_set, tmp_path, monkeypatch):
    """The files carry the hash of the model file and the generated set, not of derive/'s
    sources: sources that hash differently (a comment, a refactor) but emit the same code
    are derived once, write nothing, and are remembered as producing this set."""
    import ssmm.io as writer
    from derive.emit import render
    from derive.model import load_model
    cat = load_model(SMALL)
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "gen"
    shutil.copytree(small_set, out)
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.rglob("*") if p.is_file()}
    monkeypatch.setattr(render, "input_hash", lambda model: "5" * 64)     # "edited" sources
    assert not writer.fresh(out, cat)                                     # unknown sources: not known fresh
    assert writer.regenerate(cat, out) == (False, [])
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.rglob("*") if p.is_file()} == before
    assert writer.fresh(out, cat)                                         # remembered: the next run skips
    (out / "c" / "ssmm_paper_closed_forms.c").write_text("/* edited */\n")
    assert not writer.fresh(out, cat)                                     # a damaged set is never fresh


def test_cached_logs_are_keyed_by_the_generated_code_not_its_sources(tmp_path, monkeypatch, cat):
    """ssmm.io.code_key (the key of cached synthetic logs): generated/'s content hash once
    that set is known to be current (after `ssmm check` or a regeneration), the source hash
    before; sources that emit the same code keep the key."""
    import ssmm.io as writer
    from derive.emit import render
    monkeypatch.setenv("SSMM_CACHE", str(tmp_path / "cache"))
    content = render.manifest_content(ROOT / "generated", cat)
    assert render.manifest_inputs(ROOT / "generated", cat) == render.input_hash(cat)
    assert writer.code_key(cat) == "content:" + content                   # the manifest records these sources
    monkeypatch.setattr(render, "input_hash", lambda model: "5" * 64)     # "edited" sources
    assert writer.code_key(cat) == "source:" + "5" * 64                   # not yet known to emit the same
    writer.remember(cat, content)
    assert writer.code_key(cat) == "content:" + content


def test_a_subset_of_the_functions_is_the_same_code():
    """derive_functions(only=...) (the simulator's model variants) derives just those
    functions, each the same program as in the whole set (a derivative's base is derived,
    not emitted); render_all(targets=...) renders just those targets."""
    from derive.emit.render import render_all
    from derive.model import load_model
    model = load_model(SMALL)
    full = {f.name: f for f in derive_functions(model)}
    only = ("contact_force_jacobian", "mass_matrix", "contact_linearization")
    part = derive_functions(model, only=only)
    assert [f.name for f in part] == [n for n in full if n in only]
    for f in part:
        assert f == full[f.name], f.name
    files = render_all(model, part, targets=("c",))
    assert sorted(files) == ["README.md", "c/ssmm_paper_closed_forms.c", "c/ssmm_paper_closed_forms.h",
                             "manifest_paper_closed_forms.json"]
    assert "contact_force_jacobian" in files["c/ssmm_paper_closed_forms.h"]
    assert "forward_dynamics" not in files["c/ssmm_paper_closed_forms.h"]


def _random_expressions(n: int, seed: int):
    """Nested sums, differences, products, quotients, powers (integral, half-integral, other)
    and functions of three symbols, with negative, rational and float coefficients."""
    rng = np.random.default_rng(seed)
    a, b, c = se.symbols("a b c")

    def gen(depth):
        if depth == 0 or rng.random() < 0.2:
            return [a, b, c, se.Integer(int(rng.integers(-3, 4)) or 2), se.Rational(-2, 3), se.RealDouble(1.7)][
                rng.integers(6)]
        x, y = gen(depth - 1), gen(depth - 1)
        k = rng.integers(12)
        return [x + y, x - y, x * y, -x * y, x / (1.5 + y * y),      # (powers of bases in [a, a + 1]: no swell)
                (a + se.sin(x) ** 2) ** se.Rational(int(rng.choice([-3, -1, 1, 3])), 2),
                (b + se.cos(x) ** 2) ** int(rng.choice([-5, -4, -2, -1, 2, 3, 4, 5])), (c + se.tanh(x) ** 2) ** 1.3,
                se.sin(x) - se.cos(y), se.exp(-x * x) * se.tanh(y), maximum(x, y) - 2 * x,
                where(greater(x, y), x * y, -y)][k]
    return (a, b, c), [gen(4) for _ in range(n)]


def test_casadi_text_is_numpys_spelled_over():
    """The CasADi target's code is the NumPy printer's text with CasADi's names and reads
    (derive/emit/targets/casadi/printer.py: one walk for both): equal to CasadiPrinter's own
    text for random expressions, inputs read as each target reads them; a NumPy name without
    a CasADi spelling fails."""
    from derive.emit.targets import TARGETS
    from derive.emit.targets.casadi.printer import from_numpy
    syms, exprs = _random_expressions(300, 5)
    py = NumPyPrinter({s: TARGETS["numpy"].read("q", i) for i, s in enumerate(syms)})
    cs = CasadiPrinter({s: TARGETS["casadi"].read("q", i) for i, s in enumerate(syms)})
    spelled = [from_numpy(py._print(e)) for e in exprs]
    assert spelled == [cs._print(e) for e in exprs]
    assert any("ca.if_else(" in t for t in spelled) and any("q[2]" in t for t in spelled)
    with pytest.raises(KeyError):
        from_numpy("np.frobnicate(q[..., 0])")


def test_printers_read_as_the_expressions(tmp_path):
    """Each target's text of random expressions (derive/emit/printers.py: precedence,
    subtraction, division, powers, the stand-ins) evaluates to the value of its tree."""
    import casadi as ca
    syms, exprs = _random_expressions(300, 11)
    vals = {s: x for s, x in zip(syms, (0.7, 1.3, 0.4))}

    def value(e):                    # the tree's value, walked in plain floats
        x = [value(y) for y in e.args]
        if isinstance(e, se.AppliedUndef):
            return {"smax": lambda: max(x[0], x[1]), "gt": lambda: float(x[0] > x[1]),
                    "select": lambda: x[1] if x[0] else x[2]}[e.get_name()]()
        if e.is_Symbol:
            return vals[e]
        if e.is_Add:
            return math.fsum(x)
        if e.is_Mul:
            return math.prod(x)
        if e.is_Pow:
            return x[0] ** x[1]
        if not x:
            return float(e)
        return {"sin": math.sin, "cos": math.cos, "tanh": math.tanh}[type(e).__name__](x[0])

    ref = np.array([value(e) for e in exprs])
    names = {s: s.name for s in syms}
    py = NumPyPrinter(names)
    env = {s.name: x for s, x in vals.items()}
    got = np.array([float(eval(py._print(e), {"np": np, **env})) for e in exprs])       # noqa: S307
    assert np.allclose(got, ref, rtol=1e-12, atol=0)
    cs = CasadiPrinter(names)
    got = np.array([float(eval(cs._print(e), {"ca": ca, **env})) for e in exprs])       # noqa: S307
    assert np.allclose(got, ref, rtol=1e-12, atol=0)
    cp = CPrinter(names)
    src = tmp_path / "e.c"
    src.write_text("#include <math.h>\nvoid f(double a, double b, double c, double *out)\n{\n"
                   + "".join(f"    out[{k}] = {cp._print(e)};\n" for k, e in enumerate(exprs)) + "}\n")
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    subprocess.run([cc, "-std=c99", "-O0", "-Wall", "-Werror", "-shared", "-fPIC", str(src), "-o",
                    str(tmp_path / "e.so"), "-lm"], check=True)
    out = np.zeros(len(exprs))
    lib = ctypes.CDLL(str(tmp_path / "e.so"))
    lib.f(*(ctypes.c_double(vals[s]) for s in syms), out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
    assert np.allclose(out, ref, rtol=1e-12, atol=0)
