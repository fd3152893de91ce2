#!/usr/bin/env python3
"""The NMPC's QP, dense condensed (DAQP) against stage-wise (HPIPM through CasADi's conic):
CPU per Gauss–Newton step on the same linearisation, per machine.

For each task (default: the built-in loader's `default`, and `husky_ur5`: a six-joint arm,
nx = 25, nu = 10) an rti controller runs 20 steps on its control model as plant; at the
prepared linearisation (the shifted plan) both QPs are built and solved:

* condensed — ssmm/mpc/condensed.py: condensing (Bock & Plitt 1984) into the N·nu input
  steps, then DAQP on the dense QP (what sqp and rti use);
* stage-wise — ssmm/mpc/stagewise.py: the QP over [Δu_0, Δx_1, ..., Δx_N] with the
  dynamics as equality rows, HPIPM (tolerance 1e-8).

Both from the same horizon sensitivities (their time, shared, is printed apart).  The steps
must agree (max |Δ| printed); CPU is the calling thread's on one BLAS thread, median of
--repeat calls.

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
    print(f"NMPC QP per Gauss-Newton step, condensed (DAQP) vs stage-wise (HPIPM via CasADi conic); load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    hdr = (f"{'task':10s} {'nx':>3s} {'nu':>3s} {'N':>3s} | {'sensitivities':>13s} | {'condense':>8s} {'DAQP':>6s} "
           f"{'sum':>6s} | {'stage-wise build':>16s} {'HPIPM':>6s} {'sum':>6s} | {'ratio':>5s} | {'max |step diff|':>15s}")
    print(hdr)
    print("-" * len(hdr))
    for name in a.tasks:
        task, cm, m = warm_controller(name)
        gn, p = m.gn, m.prepared
        payload, fext, ref, ubar = p.args
        X, U = p.X, p.U
        sw = StagewiseQP(gn, m, tol=1e-8, iter_max=50)
        with gn.blas.limit(limits=1, user_api="blas"):
            def lin():
                xn, A, B, fn, dfn = gn.horizon(X, U * gn.tau_max, payload, fext)
                r, rN, Jx, Ju, JxN = gn.residuals(X, U, ref, ubar)
                return xn, A, B * gn.tau_max, fn, dfn, r, rN, Jx, Ju, JxN
            t_lin, L = cpu_ms(lin, a.repeat)
            times = {"jacobian": 0.0, "condense": 0.0}
            t_qp, Q = cpu_ms(lambda: gn.qp(X, U, payload, fext, ref, ubar, times), a.repeat)
            t_cond = max(t_qp - t_lin, 0.0)          # gn.qp includes the sensitivities
            t_daqp, sol = cpu_ms(lambda: daqp.solve(Q.Hu, Q.fu, Q.Au, Q.upper, Q.lower), a.repeat)
            du = sol[0]
            t_sw, out = cpu_ms(lambda: sw.step(X, U, L), a.repeat)
            ok, dX, dU = out
            t_hp = float(sw.solver.stats().get("t_proc_solver", float("nan"))) * 1e3
        diff = max(np.abs(dU.ravel() - du).max(), np.abs(dX - (Q.E @ du + Q.e)).max()) if ok else float("nan")
        t_build = t_sw - t_hp if np.isfinite(t_hp) else float("nan")
        print(f"{name:10s} {cm.nx:3d} {cm.nu:3d} {m.N:3d} | {t_lin:13.2f} | {t_cond:8.2f} {t_daqp:6.2f} "
              f"{t_cond + t_daqp:6.2f} | {t_build:16.2f} {t_hp:6.2f} {t_sw:6.2f} | "
              f"{t_sw / (t_cond + t_daqp):5.2f} | {diff:15.2e}{'' if ok else '  (HPIPM failed)'}", flush=True)
    print("ratio: stage-wise / condensed, QP part only (sensitivities excluded)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
