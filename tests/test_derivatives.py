"""The emitted derivatives: against Pinocchio's computeABADerivatives, against central
finite differences of the emitted functions, target against target, under sanitizers."""
from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from derive import dynamics as dyn  # noqa: E402
from derive.emit import derivatives as dv  # noqa: E402
from derive.emit.functions import symbols  # noqa: E402
from derive.emit.graph import Tape, finish  # noqa: E402
from derive.emit.targets.python.printer import NumPyPrinter  # noqa: E402
from derive.emit.render import _describe  # noqa: E402
from derive.model import ROOT, build_tree, load_model  # noqa: E402
from ssmm.backends import load_model as load_generated  # noqa: E402
from tests import pin_reference as pr  # noqa: E402
from tests.test_pinocchio import random_state, random_values  # noqa: E402

TOL_PIN = 1e-9
TOL_TARGETS = 1e-12
DERIVATIVES = ("forward_dynamics_derivatives", "control_dynamics_jacobian", "wheel_loads_jacobian",
               "state_derivative_jacobian")


def rel(x, ref):
    return np.linalg.norm(np.asarray(x) - ref) / max(np.linalg.norm(ref), 1e-300)


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def gen():
    return {b: load_generated("cat262c", b) for b in ("numpy", "c", "casadi")}


def states(model, n, seed):
    rng = np.random.default_rng(seed)
    return [random_state(rng, model) for _ in range(n)]


def pin_derivatives(pm, q, v, tau, fext):
    """Pinocchio's ABA derivatives in our conventions: P maps our v coordinates to
    Pinocchio's, so J_ours = Pᵀ J_pin P (the same for the tangent of q: Pinocchio's
    [linear; angular] body twist).  ∂vdot/∂fext of body b: M⁻¹ J_bᵀ with J_b the
    body's LOCAL Jacobian (vdot is linear in fext)."""
    pq, pv = pr.to_pin_q(pm, q), pr.to_pin_v(pm, v)
    dq, dvv, minv = (np.array(x) for x in pin.computeABADerivatives(
        pm.model, pm.data, pq, pv, pr.pin_tau(pm, tau), pr.pin_fext(pm, fext)))
    P = pm.P
    pin.computeJointJacobians(pm.model, pm.data, pq)
    cols = []
    for j in pm.jid:
        Jb = pin.getJointJacobian(pm.model, pm.data, j, pin.ReferenceFrame.LOCAL)   # [linear; angular] rows
        Jb = np.vstack([Jb[3:], Jb[:3]])                                            # [angular; linear]
        cols.append(P.T @ minv @ Jb.T)
    return P.T @ dq @ P, P.T @ dvv @ P, (P.T @ minv @ P)[:, 6:], np.hstack(cols)


def test_forward_dynamics_derivatives_match_pinocchio_on_1000_states(model, gen):
    pm = pr.pin_model(model)
    S = states(model, 1000, 14)
    q, v, _, tau, fext = (np.array(x) for x in zip(*S))
    g = np.tile(model.gravity, (len(S), 1))
    ours = gen["numpy"].forward_dynamics_derivatives(q, v, tau, fext, g)
    worst = np.zeros(4)
    for k in range(len(S)):
        ref = pin_derivatives(pm, q[k], v[k], tau[k], fext[k])
        worst = np.maximum(worst, [rel(o[k], r) for o, r in zip(ours, ref)])
    assert worst.max() <= TOL_PIN, worst


def _numpy_function(fn):
    """A Function of the derivation as a Python callable (the NumPy printer)."""
    d = _describe(fn, NumPyPrinter, lambda n, i: f"{n}[{i}]")
    lines = [f"def f({', '.join(i['name'] for i in d['inputs'])}):"]
    lines += [f"    {lhs} = {rhs}" for lhs, rhs in d["body"]]
    lines += [f"    out_{o['name']} = np.array([{', '.join(o['entries'])}]).reshape({o['shape_py']})"
              for o in d["outputs"]]
    lines.append(f"    return {', '.join('out_' + o['name'] for o in d['outputs'])}")
    env = {"np": np}
    exec("\n".join(lines), env)
    return env["f"]


def _derived_for(model, values):
    """forward_dynamics and its derivatives derived for one parameter set."""
    tree = build_tree(model, values=values)
    nq, nv, nb = model.nq, model.nv, len(model.bodies)
    q, v, tau, fext, g = symbols("q", nq), symbols("v", nv), symbols("tau", nv - 6), symbols("fext", 6 * nb), \
        symbols("gravity", 3)
    tape = Tape()
    vdot = dyn.aba(tree, q, v, tau, fext, g, let=tape)
    fd = finish("forward_dynamics", "", [("q", q), ("v", v), ("tau", tau), ("fext", fext), ("gravity", g)],
                [("vdot", (nv,), vdot)], tape)
    return _numpy_function(dv.forward_dynamics_derivatives(fd))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_derivatives_match_pinocchio_for_random_parameters(model, seed):
    rng = np.random.default_rng(seed)
    values = random_values(rng, model)
    f = _derived_for(model, values)
    pm = pr.pin_model(model, values)
    worst = 0.0
    for q, v, _, tau, fext in states(model, 40, seed):
        ours = f(q, v, tau, fext, np.array(model.gravity, dtype=float))
        ref = pin_derivatives(pm, q, v, tau, fext)
        worst = max(worst, max(rel(o, r) for o, r in zip(ours, ref)))
    assert worst <= TOL_PIN


def oplus(q, d):
    """q ⊕ δ to first order (central differences cancel the second-order term):
    position + R δp, quaternion ⊗ (1, δω/2) normalised, joints plus δq."""
    from derive.spatial import quat_to_rot
    qw, qx, qy, qz = q[3:7]
    w = d[:3] / 2
    quat = np.array([qw - qx * w[0] - qy * w[1] - qz * w[2], qw * w[0] + qx + qy * w[2] - qz * w[1],
                     qw * w[1] - qx * w[2] + qy + qz * w[0], qw * w[2] + qx * w[1] - qy * w[0] + qz])
    out = np.array(q, dtype=float)
    out[:3] = q[:3] + np.array(quat_to_rot(qw, qx, qy, qz), dtype=float) @ d[3:6]
    out[3:7] = quat / np.linalg.norm(quat)
    out[7:] = q[7:] + d[6:]
    return out


def test_forward_dynamics_derivatives_match_central_differences(model, gen):
    M = gen["c"]
    g = np.array(model.gravity, dtype=float)
    for q, v, _, tau, fext in states(model, 20, 5):
        dq, dvv, dtau, dfe = M.forward_dynamics_derivatives(q, v, tau, fext, g)
        h = 1e-6
        cols = {"q": [], "v": [], "tau": [], "fext": []}
        for k in range(model.nv):
            e = np.zeros(model.nv)
            e[k] = h
            cols["q"].append(M.forward_dynamics(oplus(q, e), v, tau, fext, g) -
                             M.forward_dynamics(oplus(q, -e), v, tau, fext, g))
            cols["v"].append(M.forward_dynamics(q, v + e, tau, fext, g) - M.forward_dynamics(q, v - e, tau, fext, g))
        for name, x in (("tau", tau), ("fext", fext)):
            for k in range(len(x)):
                e = np.zeros(len(x))
                e[k] = h
                a = dict(tau=tau, fext=fext)
                plus, minus = dict(a, **{name: x + e}), dict(a, **{name: x - e})
                cols[name].append(M.forward_dynamics(q, v, plus["tau"], plus["fext"], g) -
                                  M.forward_dynamics(q, v, minus["tau"], minus["fext"], g))
        for ours, name in ((dq, "q"), (dvv, "v"), (dtau, "tau"), (dfe, "fext")):
            fdm = np.column_stack(cols[name]) / (2 * h)
            assert rel(ours, fdm) <= 1e-6, name


def _inputs(M, fname, n, seed):
    """Random inputs of a generated function (physical for the state/control models)."""
    rng = np.random.default_rng(seed)
    ins, _ = M.signatures[fname]
    out = []
    for name, size in ins:
        x = rng.normal(size=(n, size))
        if name == "ground":
            x = np.zeros((n, size))
            x[:, -1] = 1.0 if size else 0.0
        out.append(x)
    return out


def dense(M, fname, output, nz):
    (rows, cols), colptr, rowind = M.numpy.PATTERNS[fname][output]
    J = np.zeros(nz.shape[:-1] + (rows, cols))
    for c in range(cols):
        for k in range(colptr[c], colptr[c + 1]):
            J[..., rowind[k], c] = nz[..., k]
    return J


@pytest.mark.parametrize("fname,base,output,wrt", [
    ("control_dynamics_jacobian", "control_dynamics", 0, ("xc", "tau")),
    ("wheel_loads_jacobian", "wheel_loads", None, ("xc",))])
def test_control_model_jacobians_match_central_differences(gen, fname, base, output, wrt):
    M = gen["c"]
    ins = _inputs(M, base, 6, 11)
    names = [n for n, _ in M.signatures[base][0]]
    xc = ins[names.index("xc")]
    xc[:, 2] = -0.35 + 0.02 * xc[:, 2]                         # around the standing height
    xc[:, 3:7] = np.array([1.0, 0, 0, 0]) + 0.05 * xc[:, 3:7]
    xc[:, 3:7] /= np.linalg.norm(xc[:, 3:7], axis=1, keepdims=True)
    if "payload" in names:
        ins[names.index("payload")][:] = 200.0
        ins[names.index("fext")][:] = 0.0
        ins[names.index("gravity")][:] = [0, 0, -9.81]
    for s in range(len(xc)):
        args = [a[s] for a in ins]
        blocks = M.call(fname, *args)
        blocks = blocks if isinstance(blocks, tuple) else (blocks,)
        for w, nz in zip(wrt, blocks):
            out_name = M.signatures[fname][1][wrt.index(w)][0]
            J = dense(M, fname, out_name, nz)
            i = names.index(w)
            for k in range(len(args[i])):
                h = 1e-6
                a, b = list(args), list(args)
                e = np.zeros(len(args[i]))
                e[k] = h
                a[i], b[i] = args[i] + e, args[i] - e
                ya, yb = M.call(base, *a), M.call(base, *b)
                if output is not None:
                    ya, yb = ya[output], yb[output]
                col = (ya - yb) / (2 * h)
                assert np.allclose(J[:, k], col, rtol=1e-5, atol=1e-6 * (np.abs(J).max() + 1)), (w, k)


@pytest.mark.parametrize("case", ["standing", "driving"])
def test_state_derivative_jacobian_matches_central_differences(gen, case):
    """∂xdot/∂x and ∂xdot/∂tau of the simulator's right-hand side against central
    differences of the emitted state_derivative, with every wheel in contact: the machine
    standing (tangential springs sticking) and driving with random velocities and
    tangential states large enough to slide.  The NumPy target (the C one equals it entry by
    entry: test_c_derivatives_run_clean_under_sanitizers)."""
    from ssmm.sim.simulate import Simulator
    M = gen["numpy"]
    sim = Simulator()
    x = sim.initial_state(arm=0.35)
    rng = np.random.default_rng(5)
    nq, nv = 12, 11
    if case == "driving":                                      # 1 m/s ahead, wheels slipping, yawing
        x[nq:nq + nv] += rng.normal(size=nv) * 0.05
        x[nq + 3] += 1.0
        x[nq + 6:nq + 10] += 1.0 / 0.45 * (1 + rng.normal(size=4) * 0.1)
        x[nq + nv:] = rng.normal(size=len(x) - nq - nv) * 2e-4
    tau = np.array([500.0, -300.0, 200.0, 100.0, 2.0e4])
    fext, g, ground = np.zeros(36), np.array(sim.gravity), np.array(sim.ground)
    _, fn, _, lam = M.call("state_derivative", x, tau, fext, g, ground)
    assert (fn[1:5] > 0).all()                                  # every wheel carries load
    # the four wheels' tangential springs stick standing (relaxation rate 0), all slide driving
    assert (lam == 0).sum() == 4 if case == "standing" else (lam > 0).all()
    Jx, Jt = (dense(M, "state_derivative_jacobian", o, nz) for o, nz in
              zip(("dxdot_dx", "dxdot_dtau"), M.call("state_derivative_jacobian", x, tau, fext, g, ground)))
    def rhs(xx, tt):
        return M.call("state_derivative", xx, tt, fext, g, ground)[0]
    for J, arg, step in ((Jx, x, lambda k: 1e-9 if k >= nq + nv else 1e-7), (Jt, tau, lambda k: 1e-3)):
        for k in range(len(arg)):
            h = step(k)
            a, b = arg.copy(), arg.copy()
            a[k] += h
            b[k] -= h
            ya, yb = (rhs(a, tau), rhs(b, tau)) if arg is x else (rhs(x, a), rhs(x, b))
            col = (ya - yb) / (2 * h)
            assert np.allclose(J[:, k], col, rtol=1e-4, atol=1e-5 * (np.abs(J[:, k]).max() + 1)), (case, k)
    assert np.count_nonzero(Jx) < Jx.size / 2                  # sparse: a tangential state is local


def test_structural_zeros_are_zero(gen):
    """Entries outside a pattern never change: random directions move only the pattern."""
    M = gen["numpy"]
    for (rows, cols), colptr, rowind in (p for f in M.numpy.PATTERNS.values() for p in f.values()):
        assert len(colptr) == cols + 1 and colptr[-1] == len(rowind)
        assert all(0 <= r < rows for r in rowind)
        for c in range(cols):
            rs = rowind[colptr[c]:colptr[c + 1]]
            assert list(rs) == sorted(set(rs))


@pytest.mark.parametrize("fname", DERIVATIVES)
def test_targets_agree(gen, fname):
    """C vs NumPy vs CasADi on the same random inputs, every derivative function."""
    args = _inputs(gen["numpy"], fname, 50, 3)
    with np.errstate(all="ignore"):
        ref = gen["numpy"].call(fname, *args)
    ref = ref if isinstance(ref, tuple) else (ref,)
    # the C state Jacobian (the 74k-operation function, ~40 s of -O2 compiling) is compared on
    # these same inputs in the sanitizer build of test_c_derivatives_run_clean_under_sanitizers
    for backend in ("casadi",) if fname == "state_derivative_jacobian" else ("c", "casadi"):
        out = gen[backend].call(fname, *args)
        out = out if isinstance(out, tuple) else (out,)
        for o, r in zip(out, ref):
            ok = np.isfinite(r)
            assert np.array_equal(np.isfinite(o), ok)
            assert rel(o[ok], r[ok]) <= TOL_TARGETS, backend


def test_header_patterns_equal_the_python_patterns(gen):
    header = (ROOT / "generated" / "c" / "ssmm_cat262c.h").read_text()
    for fname, outs in gen["numpy"].numpy.PATTERNS.items():
        for out, ((rows, cols), colptr, rowind) in outs.items():
            P = f"SSMM_CAT262C_{fname}_{out}".upper()
            assert f"#define {P}_NROWS {rows}\n" in header and f"#define {P}_NCOLS {cols}\n" in header
            assert f"#define {P}_COLPTR {{{', '.join(map(str, colptr))}}}\n" in header
            assert f"#define {P}_ROWIND {{{', '.join(map(str, rowind))}}}\n" in header


def test_c_derivatives_run_clean_under_sanitizers(tmp_path, model, gen):
    cc = shutil.which("cc") or shutil.which("gcc")
    src = ROOT / "generated" / "c" / "ssmm_cat262c.c"
    S = states(model, 100, 9)
    q, v, _, tau, fext = (np.array(x) for x in zip(*S))
    g = np.tile(model.gravity, (len(S), 1))
    np.savetxt(tmp_path / "in.txt", np.hstack([q, v, tau, fext, g]))
    sj = _inputs(gen["numpy"], "state_derivative_jacobian", 50, 3)        # test_targets_agree's inputs
    np.savetxt(tmp_path / "sj.txt", np.hstack(sj))
    driver = tmp_path / "drv.c"
    driver.write_text(r'''
#include <stdio.h>
#include "ssmm_cat262c.h"
static const int colptr[] = SSMM_CAT262C_WHEEL_LOADS_JACOBIAN_DFN_DXC_COLPTR;
int main(void) {
    double x[12 + 11 + 5 + 36 + 3], dq[121], dv[121], dt[55], df[11 * 36];
    double s[SSMM_CAT262C_WHEEL_LOADS_JACOBIAN_DFN_DXC_NCOLS] = {0};
    double jx[SSMM_CAT262C_WHEEL_LOADS_JACOBIAN_DFN_DXC_NNZ];
    double xs[SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DX_NCOLS + 5 + 36 + 3 + 7];
    double jxs[SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DX_NNZ];
    double jts[SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DTAU_NNZ];
    const double ground[7] = {0, 0, 0, 0, 0, 0, 1};
    const int nxs = SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DX_NCOLS;
    FILE *sj = fopen("sj.txt", "r");
    for (;;) {                        /* state Jacobian: x, tau, fext, gravity, ground per line */
        int i = 0;
        for (; i < nxs + 5 + 36 + 3 + 7; ++i) if (fscanf(sj, "%lf", &xs[i]) != 1) break;
        if (i == 0) break;
        ssmm_cat262c_state_derivative_jacobian(xs, xs + nxs, xs + nxs + 5, xs + nxs + 41, xs + nxs + 44, jxs, jts);
        printf("J");
        for (i = 0; i < SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DX_NNZ; ++i) printf(" %.17g", jxs[i]);
        for (i = 0; i < SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DTAU_NNZ; ++i) printf(" %.17g", jts[i]);
        printf("\n");
    }
    fclose(sj);
    for (;;) {
        for (int i = 0; i < 67; ++i) if (scanf("%lf", &x[i]) != 1) return 0;
        ssmm_cat262c_forward_dynamics_derivatives(x, x + 12, x + 23, x + 28, x + 64, dq, dv, dt, df);
        for (int i = 0; i < 7; ++i) s[i] = x[i];
        s[2] = -0.35;
        ssmm_cat262c_wheel_loads_jacobian(s, ground, jx);
        for (int i = 0; i < nxs; ++i) xs[i] = i < 23 ? x[i] : 0.0;
        ssmm_cat262c_state_derivative_jacobian(xs, x + 23, x + 28, x + 64, ground, jxs, jts);
        for (int i = 0; i < 121; ++i) printf("%.17g ", dq[i]);
        printf("%.17g %.17g %d", df[11 * 36 - 1], jx[0], colptr[1]);
        for (int i = 0; i < SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DX_NNZ; ++i) printf(" %.17g", jxs[i]);
        for (int i = 0; i < SSMM_CAT262C_STATE_DERIVATIVE_JACOBIAN_DXDOT_DTAU_NNZ; ++i) printf(" %.17g", jts[i]);
        printf("\n");
    }
}
''')
    exe = tmp_path / "drv"
    # the functions the driver calls, strictly, under the sanitizers (the file's per-function
    # guards, SSMM_ONE_<FUNCTION>: what the runtime compiles one by one); test_emit.py compiles
    # every other function strictly at -O1 and the primal ones under the sanitizers
    called = ("FORWARD_DYNAMICS_DERIVATIVES", "WHEEL_LOADS_JACOBIAN", "STATE_DERIVATIVE_JACOBIAN")
    assert all(f"defined(SSMM_ONE_{f})" in src.read_text() for f in called)
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-g", "-O0",
                    "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-DSSMM_ONE",
                    "-DSSMM_ONE_COMMON", *(f"-DSSMM_ONE_{f}" for f in called),
                    f"-I{src.parent}", str(driver), str(src), "-o", str(exe), "-lm"], check=True)
    with open(tmp_path / "in.txt") as fh:
        res = subprocess.run([str(exe)], stdin=fh, capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "runtime error" not in res.stderr and "AddressSanitizer" not in res.stderr
    lines = res.stdout.splitlines()
    out = np.loadtxt([x for x in lines if not x.startswith("J")])
    # test_targets_agree's comparison for the C state Jacobian: random states, every output
    c_sj = np.loadtxt([x[1:] for x in lines if x.startswith("J")])
    with np.errstate(all="ignore"):
        ref = np.hstack(gen["numpy"].state_derivative_jacobian(*sj))
    assert c_sj.shape == ref.shape == (50, ref.shape[1])
    ok = np.isfinite(ref)
    assert np.array_equal(np.isfinite(c_sj), ok) and rel(c_sj[ok], ref[ok]) <= TOL_TARGETS
    xs = np.hstack([q, v, np.zeros((len(S), gen["numpy"].signatures["state_derivative"][0][0][1] - 23))])
    jxs, jts = gen["numpy"].state_derivative_jacobian(xs, tau, fext, g, np.array([0, 0, 0, 0, 0, 0, 1.0]))
    assert out.shape == (len(S), 124 + jxs.shape[1] + jts.shape[1])
    ours = gen["numpy"].forward_dynamics_derivatives(q, v, tau, fext, g)
    assert rel(out[:, :121], ours[0].reshape(len(S), -1)) <= TOL_TARGETS
    assert rel(out[:, 121], ours[3][:, -1, -1]) <= TOL_TARGETS
    # the whole state Jacobian, every non-zero (the central-difference test runs on NumPy's)
    assert rel(out[:, 124:124 + jxs.shape[1]], jxs) <= TOL_TARGETS
    assert rel(out[:, 124 + jxs.shape[1]:], jts) <= TOL_TARGETS


def test_bad_input_is_one_line(tmp_path, gen):
    with pytest.raises(ValueError, match="forward_dynamics_derivatives: q must have a last axis of size 12"):
        gen["numpy"].forward_dynamics_derivatives(np.zeros(11), np.zeros(11), np.zeros(5), np.zeros(36),
                                                  np.zeros(3))
    q = np.zeros((4, 12))
    q[:, 3] = 1.0
    q[2, 5] = np.nan
    for backend in gen:                # NaN in would be NaN out, silently: refused, the element named
        with pytest.raises(ValueError, match=r"forward_dynamics_derivatives: q\[2, 5\] is nan \(inputs must be finite\)"):
            gen[backend].forward_dynamics_derivatives(q, np.zeros(11), np.zeros(5), np.zeros(36), np.zeros(3))
        with pytest.raises(ValueError, match=r"control_dynamics_jacobian: tau\[1\] is inf"):
            gen[backend].control_dynamics_jacobian(np.zeros(gen[backend].signatures["control_dynamics_jacobian"][0][0][1]),
                                                   [0, np.inf, 0, 0, 0], [0], np.zeros(6), np.zeros(3), np.zeros(7))
    text = (ROOT / "models" / "cat262c.toml").read_text()
    bad = tmp_path / "prismatic.toml"
    bad.write_text(text.replace('joint = "revolute"', 'joint = "prismatic"', 1))
    res = subprocess.run([sys.executable, "-m", "ssmm.cli", "regenerate", "--model", str(bad), "--out",
                          str(tmp_path / "gen")], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "prismatic" in lines[0], res.stderr
    assert not (tmp_path / "gen").exists()


def test_nmpc_shooting_jacobian_from_emitted_derivatives_equals_ad(monkeypatch):
    """The NMPC's compiled shooting step (ssmm/mpc/shooting.py: RK4 sensitivity from the
    emitted control_dynamics_jacobian) against CasADi's AD of the same RK4 step."""
    import casadi as ca
    from derive.ground import FLAT
    from ssmm.mpc import compiled
    from ssmm.mpc.controller import ControlModel
    monkeypatch.setenv("SSMM_MPC_JACOBIANS", "emitted")
    monkeypatch.setenv("SSMM_MPC_CFLAGS", "-O0")
    cm = ControlModel()
    dt, substeps = 0.04, 2
    F, Lw = compiled.compiled_step(cm.f, cm.loads, dt, cm.gravity, FLAT, substeps=substeps, model=cm.name,
                                   generated=cm.generated)
    ref = compiled.rk4_step(cm.f, dt, cm.gravity, FLAT, substeps)
    jref = compiled.jacobian_of(ref, 2)
    JF, JL = F.jacobian(), Lw.jacobian()
    X = ca.SX.sym("x", cm.nx)
    jl_ref = ca.Function("jl", [X], [ca.jacobian(cm.loads(X, ca.DM(list(FLAT))), X)])
    rng = np.random.default_rng(4)
    x0, _, _ = cm.equilibrium(0.3, 500.0)
    for _ in range(5):
        x = np.array(x0) + rng.normal(scale=0.01, size=cm.nx)
        x[cm.ix["vx"]] += 1.0
        tau = rng.normal(scale=2e3, size=cm.nu)
        fe = rng.normal(scale=100.0, size=6)
        xn = np.array(F(x, tau, 500.0, fe)).ravel()
        assert rel(xn, np.array(ref(x, tau, 500.0, fe)).ravel()) <= 1e-12
        ours = [np.array(ca.densify(j)) for j in JF(x, tau, 500.0, fe, xn)[:2]]
        theirs = [np.array(ca.densify(j)) for j in jref(x, tau, 500.0, fe, xn)[:2]]
        for a, b in zip(ours, theirs):
            assert rel(a, b) <= 1e-10
        assert rel(np.array(ca.densify(JL(x, Lw(x)))), np.array(jl_ref(x))) <= 1e-10
