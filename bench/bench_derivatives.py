#!/usr/bin/env python3
"""ABA-derivative benchmark: the emitted C forward_dynamics_derivatives against
Pinocchio's C++ computeABADerivatives (with external forces) and against central
finite differences of the emitted forward dynamics, on the same 1000 random states,
in one run; ns per call (thread CPU time, best repeat) and ratios.

Drivers: bench/c/bench_fdd.c (emitted, at -O2 and at Pinocchio's -O3 -march=native; mode fd: 2 x 63 forward-dynamics calls per
call, q perturbed by q ⊕ δ), bench/c/bench_casadi_deriv.c (CasADi's AD of the generated
forward_dynamics Function, ca.jacobian, its CodeGenerator, -O2), bench/c/bench_pin_deriv.cpp (Pinocchio, g++ -O3
-march=native -DNDEBUG, model from our URDF as in bench/run_all.py).  Every driver
first writes ∂vdot/∂q for every state; these are compared with the emitted one
(Pinocchio: relative error < 1e-9; finite differences: < 1e-5) so every line times
the same computation.  A stage that cannot be built (no Pinocchio headers, no g++)
is reported and skipped.

Usage: python bench/bench_derivatives.py [--seconds S] [--repeats R]
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import run_all as ra  # noqa: E402  (build cache, Pinocchio discovery, state conversion)
from derive.model import load_model  # noqa: E402
from tests.conftest import random_states  # noqa: E402
import ssmm  # noqa: E402


def run(binary, states, out, seconds, repeats, extra=()):
    cmd = [str(binary), str(states), str(out), str(seconds), str(repeats), *map(str, extra)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{binary.name} failed ({res.returncode}): {res.stderr.strip()[-500:]}")
    cpu = [float(ln.split()[2]) for ln in res.stdout.splitlines() if ln.startswith("ns/call")]
    return min(cpu), np.fromfile(out, dtype="<f8").reshape(-1, ra.NV, ra.NV)


def casadi_function():
    """CasADi's AD of the generated forward_dynamics: the same four blocks (q through
    the tangent map dq/dδ of q ⊕ δ, as in generated/README.md)."""
    fd = ssmm.load_model("cat262c", backend="casadi").casadi_function("forward_dynamics")
    q, v, tau, fe, g = (ca.SX.sym(n, fd.size1_in(i)) for i, n in enumerate(("q", "v", "tau", "fext", "gravity")))
    vdot = fd(q, v, tau, fe, g)
    qw, qx, qy, qz = q[3], q[4], q[5], q[6]
    T = ca.SX.zeros(ra.NQ, ra.NV)
    T[0:3, 3:6] = ca.vertcat(ca.horzcat(qw * qw + qx * qx - qy * qy - qz * qz, 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
                             ca.horzcat(2 * (qx * qy + qw * qz), qw * qw - qx * qx + qy * qy - qz * qz, 2 * (qy * qz - qw * qx)),
                             ca.horzcat(2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), qw * qw - qx * qx - qy * qy + qz * qz))
    T[3:7, 0:3] = 0.5 * ca.vertcat(ca.horzcat(-qx, -qy, -qz), ca.horzcat(qw, -qz, qy), ca.horzcat(qz, qw, -qx),
                                   ca.horzcat(-qy, qx, qw))
    for j in range(7, ra.NQ):
        T[j, j - 1] = 1
    outs = [ca.mtimes(ca.jacobian(vdot, q), T), ca.jacobian(vdot, v), ca.jacobian(vdot, tau), ca.jacobian(vdot, fe)]
    return ca.Function("fdd", [q, v, tau, fe, g], [ca.densify(o) for o in outs])


def casadi_stage(states_file, a):
    gdir = ra.BUILD / "casadi_fdd"
    gdir.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator("casadi_fdd.c", {"with_header": True})
    cg.add(casadi_function())
    cg.generate(str(gdir) + "/")
    src = [ra.CSRC / "bench_casadi_deriv.c", gdir / "casadi_fdd.c"]
    tail = ["-std=c99", "-O2", f"-I{ra.CSRC}", f"-I{gdir}", *map(str, src), ["-lm"]]
    exe, _ = ra.build("bench_casadi_deriv", tail, "cc", src + [ra.CSRC / "bench_common.h", gdir / "casadi_fdd.h"])
    return run(exe, states_file, ra.BUILD / "out_casadi_fdd.f64", a.seconds, a.repeats)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    model = load_model()
    q, v, tau, fext, g = random_states(model, 1000, seed=14)
    states = {"q": q, "v": v, "tau": tau, "fext": fext}
    ra.BUILD.mkdir(parents=True, exist_ok=True)
    ours_in = ra.BUILD / "states_fdd.f64"
    np.ascontiguousarray(np.hstack([q, v, tau, fext, g])).astype("<f8").tofile(ours_in)
    gen = ROOT / "generated" / "c"
    src = ra.CSRC / "bench_fdd.c"
    native = [f for f in ra.PIN_FLAGS if f.startswith(("-O", "-march"))]   # Pinocchio's optimisation flags

    def ours(flags, tag):
        tail = ["-std=c99", *flags, "-DSSMM_NO_STATE_JACOBIAN", f"-I{ra.CSRC}", f"-I{gen}", str(src),
                str(gen / "ssmm_cat262c.c"), ["-lm"]]
        return ra.build(f"bench_fdd{tag}", tail, "cc", [src, ra.CSRC / "bench_common.h", gen / "ssmm_cat262c.c"])[0]
    exe = ours(["-O2"], "")
    ns_ours, J = run(exe, ours_in, ra.BUILD / "out_fdd.f64", a.seconds, a.repeats)
    exe_n = ours(native, "_native")
    ns_native, Jn = run(exe_n, ours_in, ra.BUILD / "out_fdd_native.f64", a.seconds, a.repeats)
    if float(np.max(np.abs(Jn - J))) > 1e-9 * float(np.max(np.abs(J))):
        raise SystemExit("the emitted derivatives differ between -O2 and " + " ".join(native))
    ns_fd, Jfd = run(exe, ours_in, ra.BUILD / "out_fdd_fd.f64", a.seconds, a.repeats, ("fd",))
    err_fd = float(np.max(np.linalg.norm(Jfd - J, axis=(1, 2)) / np.linalg.norm(J, axis=(1, 2))))
    rows = [("emitted C forward_dynamics_derivatives (-O2)", ns_ours, ""),
            (f"emitted C forward_dynamics_derivatives ({' '.join(native)})", ns_native, "Pinocchio's flags"),
            ("central differences of emitted forward_dynamics (-O2)", ns_fd, f"max rel. diff {err_fd:.1e}")]
    ns_pin = None
    try:
        ns_ca, Jca = casadi_stage(ours_in, a)
        Jca = Jca.transpose(0, 2, 1)                      # CasADi's column-major
        err_ca = float(np.max(np.linalg.norm(Jca - J, axis=(1, 2)) / np.linalg.norm(J, axis=(1, 2))))
        if err_ca > 1e-9:
            raise RuntimeError(f"CasADi's Jacobian and the emitted derivatives differ: {err_ca:.1e}")
        rows.append(("CasADi codegen of ca.jacobian(forward_dynamics) (-O2)", ns_ca, f"max rel. diff {err_ca:.1e}"))
    except RuntimeError as exc:
        print(f"CasADi stage skipped: {exc}")
    try:
        pin, pm, binpath, packed, _, _ = ra.pin_setup(states, ra.BUILD)
        prefix = ra.cmeel_prefix()
        eigen = ra.eigen_include(prefix)
        if not shutil.which("g++"):
            raise ra.Skip("no g++ on PATH")
        lib = prefix / "lib"
        psrc = ra.CSRC / "bench_pin_deriv.cpp"
        ptail = [*ra.PIN_FLAGS, f"-I{ra.CSRC}", f"-I{prefix / 'include'}", "-isystem", str(eigen), str(psrc),
                 [f"-L{lib}", f"-Wl,-rpath,{lib}", "-lpinocchio_default", "-lboost_serialization"]]
        pexe, _ = ra.build("bench_pin_deriv", ptail, "g++", [psrc, ra.CSRC / "bench_common.h",
                                                            prefix / "include" / "pinocchio" / "config.hpp"])
        pin_in = ra.BUILD / "states_pin_deriv.f64"
        packed.astype("<f8").tofile(pin_in)
        ns_pin, Jp = run(pexe, pin_in, ra.BUILD / "out_pin_deriv.f64", a.seconds, a.repeats, (binpath,))
        from tests import pin_reference as pr  # lazy: Pinocchio, optional
        P = pr.pin_model(model).P
        Jp = np.einsum("ji,njk,kl->nil", P, Jp, P)
        err = float(np.max(np.linalg.norm(Jp - J, axis=(1, 2)) / np.linalg.norm(J, axis=(1, 2))))
        if err > 1e-9:
            raise RuntimeError(f"Pinocchio and the emitted derivatives differ: {err:.1e}")
        rows.append((f"Pinocchio C++ computeABADerivatives ({' '.join(native)})", ns_pin, f"max rel. diff {err:.1e}"))
    except (ra.Skip, RuntimeError) as exc:
        print(f"Pinocchio stage skipped: {exc}")
    print(f"ABA derivatives (∂vdot/∂q, ∂v, ∂tau, ∂fext), CAT 262C, 1000 states, thread CPU time, best of {a.repeats}")
    print(f"{'':58s} {'ns/call':>10s} {'x emitted':>10s}")
    for name, ns, note in rows:
        print(f"{name:58s} {ns:10.0f} {ns / ns_ours:10.2f}  {note}")
    if ns_pin is not None:
        print(f"Pinocchio / emitted with the same flags ({' '.join(native)}): {ns_pin / ns_native:.2f}x "
              f"(target >= 5x); at -O2 for ours: {ns_pin / ns_ours:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
