#!/usr/bin/env python3
"""The NMPC's QP three ways — the Riccati step, dense condensed (DAQP), stage-wise (HPIPM
through CasADi's conic): CPU per Gauss–Newton step on the same linearisation, per machine.

For each task (default: the built-in loader's `default`, and `husky_ur5`: a six-joint arm,
nx = 25, nu = 10) an rti controller runs 20 steps on its control model as plant; at the
prepared linearisation (the shifted plan) the QP is solved:

* Riccati — ssmm/mpc/condensed.py's unconstrained step (the Riccati recursion and the
  rollout with its row check, in C): what sqp and rti take when no row binds;
* condensed — ssmm/mpc/condensed.py: condensing (Bock & Plitt 1984) into the N·nu input
  steps, then DAQP on the dense QP (what sqp and rti take when a row binds);
* stage-wise — ssmm/mpc/stagewise.py: the QP over [Δu_0, Δx_1, ..., Δx_N] with the
  dynamics as equality rows, HPIPM (tolerance 1e-8).

All from the same horizon sensitivities (their time, shared, is printed apart).  The steps
must agree (max |Δ| from the condensed step printed); CPU is the calling thread's on one BLAS thread, median of
--repeat calls.

Then the QPs where rows bind, per task: the prepared linearisation with one wheel's load margin
raised above its linearised load (one row), and with random residual offsets (seeded; tens of
rows: input bounds, loads, traction) — solved by

* active set — ssmm/mpc/condensed.py's ``constrained`` (``ssmm_mpc_activeset`` in C: the dual
  active-set method on the stage-wise form, each H⁻¹a one Riccati solve; what sqp and rti take);
* condensed — condensing and DAQP (the fallback), at its default tolerance;

with the number of rows at a bound and the largest difference of the steps from DAQP's at a
tight primal tolerance (1e-10; DAQP's default 1e-6 leaves rows violated by up to that much).

Usage: python bench/bench_mpc_qp.py [--tasks default husky_ur5] [--repeat 30]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import daqp
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from ssmm.mpc.controller import MPC, ControlModel  # noqa: E402
from ssmm.mpc.stagewise import StagewiseQP  # noqa: E402
from ssmm.mpc.task import load_task  # noqa: E402


def warm_controller(name: str):
    task = load_task(name)
    cm = ControlModel(task.model_file())
    m = MPC(task, cm, solver="rti", ground=task.model_ground())
    lay = m.lay
    x, _, _ = cm.equilibrium(lay.joint_array("start"), task.payload)
    for k in range(20):
        tau, info = m.step(k * m.dt, x, task.payload)
        x = cm.rk4(x, tau, task.payload, m.dt)
    return task, cm, m


def cpu_ms(f, repeat):
    out, ts = None, []
    for _ in range(repeat):
        c = time.thread_time()
        out = f()
        ts.append((time.thread_time() - c) * 1e3)
    return float(np.median(ts)), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=["default", "husky_ur5"])
    ap.add_argument("--repeat", type=int, default=30)
    a = ap.parse_args(argv)
    print(f"NMPC QP per Gauss-Newton step: Riccati, condensed (DAQP), stage-wise (HPIPM via CasADi conic); "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    hdr = (f"{'task':10s} {'nx':>3s} {'nu':>3s} {'N':>3s} | {'sensitivities':>13s} | {'Riccati':>7s} {'rollout':>7s} "
           f"{'sum':>6s} | {'condense':>8s} {'DAQP':>6s} {'sum':>6s} | {'stage-wise build':>16s} {'HPIPM':>6s} "
           f"{'sum':>6s} | {'max |step diff|':>15s} {'HPIPM':>8s}")
    print(hdr)
    print("-" * len(hdr))
    warmed = {}
    for name in a.tasks:
        task, cm, m = warmed[name] = warm_controller(name)
        gn, p = m.gn, m.prepared
        payload, fext, ref, ubar = p.args
        X, U = p.X, p.U
        sw = StagewiseQP(gn, m, tol=1e-8, iter_max=50)
        times = {"jacobian": 0.0, "condense": 0.0}
        with gn.blas.limit(limits=1, user_api="blas"):
            def lin():
                xn, A, B, fn, dfn = gn.horizon(X, U * gn.tau_max, payload, fext)
                r, rN, Jx, Ju, JxN = gn.residuals(X, U, ref, ubar)
                return xn, A, B * gn.tau_max, fn, dfn, r, rN, Jx, Ju, JxN
            t_lin, L = cpu_ms(lin, a.repeat)
            t_linearise, G = cpu_ms(lambda: gn.linearise(X, U, payload, fext, ref, ubar, times), a.repeat)
            t_ric = max(t_linearise - t_lin, 0.0)   # linearise = the sensitivities + the Riccati recursion
            t_roll, fast = cpu_ms(lambda: gn.unconstrained(G), a.repeat)
            t_cond, Q = cpu_ms(lambda: gn.condense(G, times), a.repeat)
            t_daqp, sol = cpu_ms(lambda: daqp.solve(Q.Hu, Q.fu, Q.Au, Q.upper, Q.lower), a.repeat)
            du = sol[0]
            t_sw, out = cpu_ms(lambda: sw.step(X, U, L), a.repeat)
            ok, dX, dU = out
            t_hp = float(sw.solver.stats().get("t_proc_solver", float("nan"))) * 1e3
        dXc = Q.E @ du + Q.e
        d_ric = (max(np.abs(fast[1].ravel() - du).max(), np.abs(fast[0] - dXc).max()) if fast is not None
                 else float("nan"))
        diff = max(np.abs(dU.ravel() - du).max(), np.abs(dX - dXc).max()) if ok else float("nan")
        t_build = t_sw - t_hp if np.isfinite(t_hp) else float("nan")
        print(f"{name:10s} {cm.nx:3d} {cm.nu:3d} {m.N:3d} | {t_lin:13.2f} | {t_ric:7.2f} {t_roll:7.2f} "
              f"{t_ric + t_roll:6.2f} | {t_cond:8.2f} {t_daqp:6.2f} {t_cond + t_daqp:6.2f} | {t_build:16.2f} "
              f"{t_hp:6.2f} {t_sw:6.2f} | {d_ric:15.2e} {diff:8.2e}{'' if ok else '  (HPIPM failed)'}"
              f"{'' if fast is not None else '  (a row binds: no Riccati step)'}", flush=True)
    print("step diff: the Riccati step's and HPIPM's from the condensed (DAQP) step")
    print()
    print("QPs where rows bind: the stage-wise active set (C) against condensing + DAQP, CPU ms median")
    hdr = (f"{'task':10s} {'problem':14s} | {'rows at bound':>13s} | {'active set':>10s} | {'condense':>8s} "
           f"{'DAQP':>6s} {'sum':>6s} | {'ratio':>5s} | {'max |step diff|':>15s} {'DAQP default':>12s}")
    print(hdr)
    print("-" * len(hdr))
    for name in a.tasks:
        task, cm, m = warmed[name]
        gn, lin = m.gn, m.prepared.lin
        rng = np.random.default_rng(3)
        problems = [("load margin", lin, gn.margin + 0.0)]
        fast = gn.unconstrained(lin)
        if fast is not None:
            fl = lin.fn + np.einsum("kxw,kx->kw", lin.dfn, fast[0])
            problems = [("load margin", lin, float(fl[gn.first_load_stage:].min()) + 1.0)]
        problems += [(f"offsets {s:g}", offset(gn, lin, rng, s), gn.margin) for s in (0.02, 0.05, 0.2)]
        margin = gn.margin
        for label, L, mg in problems:
            gn.margin = mg
            try:
                with gn.blas.limit(limits=1, user_api="blas"):
                    t_as, out = cpu_ms(lambda: gn.constrained(L), a.repeat)
                    rows = gn.active_rows
                    t_cond, Q = cpu_ms(lambda: gn.condense(L, times), a.repeat)
                    t_daqp, sol = cpu_ms(lambda: daqp.solve(Q.Hu, Q.fu, Q.Au, Q.upper, Q.lower), a.repeat)
                    tight = daqp.solve(Q.Hu, Q.fu, Q.Au, Q.upper, Q.lower, primal_tol=1e-10)[0]
            finally:
                gn.margin = margin
            diff = np.abs(out[1].ravel() - tight).max() if out is not None else float("nan")
            dd = np.abs(sol[0] - tight).max()
            print(f"{name:10s} {label:14s} | {rows:13d} | {t_as:10.3f} | {t_cond:8.2f} {t_daqp:6.2f} "
                  f"{t_cond + t_daqp:6.2f} | {t_as / (t_cond + t_daqp):5.2f} | {diff:15.2e} {dd:12.2e}"
                  f"{'' if out is not None else '  (active set: no solution)'}", flush=True)
    print("ratio: active set / (condense + DAQP); step diff: from DAQP's at primal tolerance 1e-10 "
          "(DAQP default: DAQP's own at its default tolerance)")
    return 0


def offset(gn, lin, rng, scale):
    """The linearisation with random residual offsets of the given scale, its Riccati factors redone."""
    r, Jx, Ju, rN, JxN = (x.copy() for x in lin.res)
    r += rng.normal(scale=scale, size=r.shape)
    rN += rng.normal(scale=scale, size=rN.shape)
    return gn.with_residuals(lin, (r, Jx, Ju, rN, JxN))

if __name__ == "__main__":
    sys.exit(main())
