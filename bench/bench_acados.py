#!/usr/bin/env python3
"""ssmm's NMPC against acados, in the same run, on the same problem.

acados runs in its own virtual environment (`make acados-venv`; its wheel ships a casadi 3.6
of its own, so never in ssmm's) as a subprocess (bench/acados_server.py) that builds the OCP
of ssmm/mpc/controller.py from ssmm's generated CasADi module: N = 25, dt = 40 ms, RK4,
Gauss–Newton, HPIPM, the same constraints.  Before anything is timed, the server's model
functions are checked against ssmm's at sample points (xdot, residuals, loads).

Four closed loops of the default task against the full simulator (continuous rim wheels),
each driven by one solver with the other of its pair solving the same step as a shadow —
from the same guess (the driver's last plan shifted), the same measured state and the same
parameters — so that every step gives both solvers' CPU time and the difference of their
first torques (u0, N m):

    ssmm sqp (condensed Gauss–Newton SQP, DAQP, 2 iterations)   /  acados SQP, 2 iterations
    ssmm rti (ssmm/mpc/rti.py)                                  /  acados SQP_RTI

For the RTI pairs the step is preparation + feedback, and the feedback alone is the latency
that the closed loop applies to the plant (as ssmm's rti does).  CPU is the calling thread's
(time.thread_time: ssmm's in this process, acados' in the server around its solve call).
Printed: per configuration CPU per step median / p95 (and feedback for RTI), the u0 difference
(median / max), tracking rms, violations; build times; the ratios ssmm / acados.

Without the acados venv: one line saying so, exit 0.

Usage: python bench/bench_acados.py [--duration S] [--venv DIR] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from derive.emit.targets import TARGETS  # noqa: E402
from ssmm.mpc.controller import ACCEPT_VIOLATION, FIRST_LOAD_STAGE, LOAD_SCALE, MPC, ControlModel  # noqa: E402
from ssmm.mpc.run import run  # noqa: E402
from ssmm.mpc.task import load_task  # noqa: E402

VENV = ROOT / ".venv-acados"          # `make acados-venv`; --venv elsewhere
SERVER = ROOT / "bench" / "acados_server.py"


def spec(mpc: MPC, cm: ControlModel, rng) -> dict:
    """What the server needs to build the same OCP, and sample values to check it against."""
    task, N = mpc.task, mpc.N
    W = task.weights
    lo, hi = mpc.lbw[mpc.ix[1]], mpc.ubw[mpc.ix[1]]
    bounded = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
    module = (Path(cm.generated) / TARGETS["casadi"].path(cm.name)).resolve()
    nr = mpc.lay.nr
    if mpc.lay.end_effector is not None:
        raise SystemExit("bench_acados: tasks with an end effector are not built on the acados side")
    samples = []
    x_eq, _, _ = cm.equilibrium([task.arm.start], task.payload)
    for _ in range(4):
        x = x_eq + 0.01 * rng.standard_normal(cm.nx)
        u = rng.uniform(-0.5, 0.5, cm.nu)
        ref, ubar = rng.standard_normal(nr), rng.uniform(-0.5, 0.5, cm.nu)
        fext = 100 * rng.standard_normal(6)
        p = np.concatenate([ref, ubar, [task.payload], fext])
        xdot = np.asarray(cm.f(x, u * mpc.tau_max, task.payload, fext, cm.gravity, mpc.ground)[0]).ravel()
        r = np.asarray(mpc.rs(x, u, ref, ubar)).ravel()
        samples.append({"x": x.tolist(), "u": u.tolist(), "p": p.tolist(), "xdot": xdot.tolist(),
                        "r": r.tolist(), "fn": cm.wheel_loads(x, mpc.ground).tolist()})
    return {"casadi_module": str(module), "N": N, "dt": mpc.dt, "nx": cm.nx, "nu": cm.nu, "nw": cm.nw, "nr": nr,
            "max_iter": task.mpc.max_iter, "gravity": cm.gravity.tolist(), "ground": mpc.ground.tolist(),
            "tau_max": mpc.tau_max.tolist(), "ix": cm.ix, "iq": cm.iq, "iv": cm.iv, "wheel_u": cm.wheel_u,
            "weights": {k: getattr(W, k) for k in ("position", "heading", "speed", "arm", "arm_rate",
                                                   "pitch_rate", "roll_rate", "torque", "torque_change",
                                                   "terminal")},
            "bounded": bounded.tolist(), "xlo": np.maximum(lo[bounded], -1e4).tolist(),
            "xhi": np.minimum(hi[bounded], 1e4).tolist(), "margin": task.limits.load_margin,
            "rmu": (task.limits.traction * cm.radius).tolist(), "load_scale": LOAD_SCALE,
            "first_load_stage": FIRST_LOAD_STAGE, "samples": samples}


class Server:
    """The acados subprocess: one JSON line per request and per reply."""

    def __init__(self, spec_path: Path, log, venv: Path = VENV):
        env = dict(os.environ)              # the solver's library loads libacados' neighbours by name
        libs = [str(p) for p in venv.glob("lib/python*/site-packages/acados/install/lib")]
        env["LD_LIBRARY_PATH"] = os.pathsep.join(libs + [env.get("LD_LIBRARY_PATH", "")]).rstrip(os.pathsep)
        self.p = subprocess.Popen([str(venv / "bin" / "python"), str(SERVER), str(spec_path)], stdin=subprocess.PIPE,
                                  stdout=subprocess.PIPE, stderr=log, text=True, bufsize=1, env=env)
        self.hello = self._read()

    def _read(self):
        line = self.p.stdout.readline()
        if not line:
            raise RuntimeError("acados server ended (see its log)")
        return json.loads(line)

    def __call__(self, **q):
        self.p.stdin.write(json.dumps(q, default=lambda a: np.asarray(a).tolist()) + "\n")
        return self._read()

    def close(self):
        try:
            self.p.stdin.write(json.dumps({"cmd": "quit"}) + "\n")
            self.p.stdin.flush()
            self.p.wait(timeout=30)
        except (BrokenPipeError, subprocess.TimeoutExpired):
            self.p.kill()


def stage_params(mpc, ref, ubar, payload, fext):
    """(N+1, nr + nu + 7) per-stage parameters of the acados model: ref, ubar, payload, fext."""
    N = mpc.N
    ub = np.vstack([ubar, np.zeros((1, mpc.cm.nu))])
    return np.hstack([ref.T, ub, np.full((N + 1, 1), payload), np.tile(fext, (N + 1, 1))])


def pair(server: Server, driver: str):
    """An MPC class whose steps are solved by ssmm and by acados from the same guess; the
    driver's plan is applied, the other's first torque compared with it."""

    class Pair(MPC):
        log: list

        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            self.log = []

        def _acados_w(self, r):
            return np.array(r["X"]), np.array(r["U"])

        def _accept(self, X, U, x0, payload, fext, ref, ubar):
            w = self.gn.pack(X, U)
            g, cost = self.gn.evaluate(X, U, payload, fext, ref, ubar)
            viol = max(np.max(self.lbg - g, initial=0), np.max(g - self.ubg, initial=0))
            return w, cost, viol

        # --- SQP: both solve from the same guess --------------------------------------
        def solve(self, t, x0, payload, warm=True):
            if self.rti is not None or not (warm and self.w is not None):
                return super().solve(t, x0, payload, warm)
            x0 = np.asarray(x0, dtype=float)
            _, ref, ubar = self.params(t, payload, x0)
            w0 = np.clip(self.shifted_guess(x0), self.lbw, self.ubw)
            X0, U0 = self.gn.unpack(w0, x0)
            P = stage_params(self, ref, ubar, payload, self.fext)
            r = server(cmd="solve", solver="sqp", x0=x0, X=X0, U=U0, P=P)
            c0, t0 = time.thread_time(), time.perf_counter()
            done, status, w, g, cost, st = self.gn.solve(w0, x0, payload, self.fext, ref, ubar, self.task.mpc.max_iter)
            ssmm_cpu, ssmm_ms = (time.thread_time() - c0) * 1e3, (time.perf_counter() - t0) * 1e3
            Xa, Ua = self._acados_w(r)
            Xs, Us = self.gn.unpack(w, x0)
            self.log.append({"ssmm_cpu": ssmm_cpu, "acados_cpu": r["cpu_ms"], "acados_tot": r["time_tot_ms"],
                             "du0": float(np.abs((Ua[0] - Us[0]) * self.tau_max).max()),
                             "dw": float(max(np.abs(Ua - Us).max(), np.abs(Xa - Xs).max())),
                             "acados_status": r["status"]})
            if driver == "ssmm":
                viol = max(np.max(self.lbg - g, initial=0), np.max(g - self.ubg, initial=0))
                ok = done and bool(np.isfinite(w).all()) and viol < ACCEPT_VIOLATION
                self.last_cpu_ms = ssmm_cpu
                ms = ssmm_ms
            else:
                w, cost, viol = self._accept(Xa, Ua, x0, payload, self.fext, ref, ubar)
                ok = r["status"] in (0, 2) and bool(np.isfinite(w).all()) and viol < ACCEPT_VIOLATION
                self.last_cpu_ms = ms = r["cpu_ms"]
                status = f"acados status {r['status']}"
                st = {"iter_count": r["sqp_iter"]}
            if ok:
                self.x0_last, self.w = x0, w
                self.lam_w, self.lam_g = np.zeros(self.nw), np.zeros(self.ng)
            return ok, status, w, st, ms, cost, viol

        # --- RTI: both prepare at the same guess, both feed back the same x0 ------------
        def prepare(self, t, payload):
            prep = super().prepare(t, payload)
            P = stage_params(self, prep.args[2], prep.args[3], payload, prep.args[1])
            r = server(cmd="prepare", solver="rti", X=prep.X, U=prep.U, P=P)
            self._acados_prepare, self._ssmm_prepare = r, prep.prepare_ms
            if driver == "acados":
                prep.prepare_ms = r["cpu_ms"]
            return prep

        def _feedback(self, prep, x0):
            x0 = np.asarray(x0, dtype=float)
            r = server(cmd="feedback", solver="rti", x0=x0)
            t0 = time.perf_counter()
            ok, status, Xs, Us, cpu = self.rti.feedback(prep, x0)
            ms = (time.perf_counter() - t0) * 1e3
            if not ok:
                return None
            Xa, Ua = self._acados_w(r)
            pa = self._acados_prepare
            self.log.append({"ssmm_feedback": cpu, "acados_feedback": r["cpu_ms"],
                             "ssmm_prepare": self._ssmm_prepare, "acados_prepare": pa["cpu_ms"],
                             "du0": float(np.abs((Ua[0] - Us[0]) * self.tau_max).max()),
                             "dw": float(max(np.abs(Ua - Us).max(), np.abs(Xa - Xs).max())),
                             "acados_status": r["status"]})
            payload, fext, ref, ubar = prep.args
            if driver == "acados":
                Xs, Us, cpu, ms = Xa, Ua, r["cpu_ms"], r["cpu_ms"]
                ok = r["status"] in (0, 2)
            w, cost, viol = self._accept(Xs, Us, x0, payload, fext, ref, ubar)
            self._check_ms = 0.0
            self.last_cpu_ms = cpu
            st = {"iter_count": 1, "t_proc_feedback": cpu / 1e3}
            if ok and bool(np.isfinite(w).all()) and viol < ACCEPT_VIOLATION:
                self.x0_last, self.w = x0, w
                self.lam_w, self.lam_g = np.zeros(self.nw), np.zeros(self.ng)
                return True, status, w, st, ms, cost, viol
            return False, status, w, st, ms, cost, viol

    return Pair


def pct(a, q):
    a = np.asarray(a, dtype=float)
    return float(np.percentile(a, q)) if len(a) else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--scenario", default="default")
    ap.add_argument("--plant", default="rim")
    ap.add_argument("--json", default=None)
    ap.add_argument("--venv", type=Path, default=VENV, help="acados' virtual environment (default: .venv-acados)")
    a = ap.parse_args(argv)
    venv = a.venv if a.venv.is_absolute() else ROOT / a.venv
    if not (venv / "bin" / "python").is_file():
        print(f"bench_acados: skipped: no acados environment at {venv} (make acados-venv)")
        return 0
    task = load_task(a.scenario)
    cm = ControlModel()
    t0 = time.perf_counter()
    probe = MPC(task, cm, solver="rti", ground=task.model_ground())
    ssmm_build_s = time.perf_counter() - t0
    work = Path(tempfile.mkdtemp(prefix="ssmm_acados_"))
    spec_path = work / "spec.json"
    spec_path.write_text(json.dumps(spec(probe, cm, np.random.default_rng(0))))
    load = os.getloadavg()[0]
    print(f"ssmm vs acados: scenario {a.scenario}, plant {a.plant}, {a.duration:g} s closed loop per "
          f"configuration, N = {probe.N}, dt = {probe.dt} s; load average {load:.1f} on {os.cpu_count()} CPUs")
    with open(work / "server.log", "w") as log:
        t0 = time.perf_counter()
        server = Server(spec_path, log, venv)
        hello = server.hello
        print(f"acados (casadi {hello['casadi']} in {venv.name}): build SQP {hello['build_s']['sqp']:.1f} s, "
              f"RTI {hello['build_s']['rti']:.1f} s; ssmm MPC build (warm cache) {ssmm_build_s:.1f} s")
        ck = hello["checks"]
        print(f"same model: max |xdot| diff {ck['xdot']:.2e}, residual {ck['residual']:.2e}, loads {ck['loads']:.2e} N")
        rows, out = [], {}
        try:
            for solver, driver in (("sqp", "ssmm"), ("sqp", "acados"), ("rti", "ssmm"), ("rti", "acados")):
                Cls = pair(server, driver)
                res = run(task, solver=solver, plant_kind=a.plant, duration=a.duration, cm=cm, controller=Cls)
                mpc, s = res.extra["mpc"], res.summary
                L = mpc.log
                if solver == "sqp":
                    step = {"ssmm": [x["ssmm_cpu"] for x in L], "acados": [x["acados_cpu"] for x in L]}
                    feed = {}
                else:
                    step = {k: [x[f"{k}_feedback"] + x[f"{k}_prepare"] for x in L] for k in ("ssmm", "acados")}
                    feed = {k: [x[f"{k}_feedback"] for x in L] for k in ("ssmm", "acados")}
                r = {"solver": solver, "driver": driver, "steps": len(res.steps), "compared": len(L),
                     "tracking_rms_m": s["tracking_rms_m"], "violations": s["violations"], "status": s["steps"],
                     "du0_median": pct([x["du0"] for x in L], 50), "du0_max": pct([x["du0"] for x in L], 100),
                     "dw_median": pct([x["dw"] for x in L], 50),
                     "acados_failed": sum(1 for x in L if x["acados_status"] not in (0, 2))}
                for k in ("ssmm", "acados"):
                    r[f"{k}_cpu_median"], r[f"{k}_cpu_p95"] = pct(step[k], 50), pct(step[k], 95)
                    if feed:
                        r[f"{k}_feedback_median"], r[f"{k}_feedback_p95"] = pct(feed[k], 50), pct(feed[k], 95)
                rows.append(r)
                print(f"  ran {solver} driven by {driver}: {len(res.steps)} steps, {len(L)} compared", flush=True)
        finally:
            server.close()
    hdr = (f"{'solver':6s} {'driven by':9s} | {'ssmm cpu med':>12s} {'p95':>6s} | {'acados med':>10s} {'p95':>6s} | "
           f"{'ratio':>5s} | {'fb ssmm':>7s} {'fb acados':>9s} | {'|du0| med':>9s} {'max':>7s} N m | "
           f"{'rms m':>6s} {'viol':>4s}")
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        fb = (f"{r['ssmm_feedback_median']:7.3f} {r['acados_feedback_median']:9.3f}" if "ssmm_feedback_median" in r
              else f"{'':7s} {'':9s}")
        print(f"{r['solver']:6s} {r['driver']:9s} | {r['ssmm_cpu_median']:12.2f} {r['ssmm_cpu_p95']:6.2f} | "
              f"{r['acados_cpu_median']:10.2f} {r['acados_cpu_p95']:6.2f} | "
              f"{r['ssmm_cpu_median'] / r['acados_cpu_median']:5.2f} | {fb} | {r['du0_median']:9.2e} "
              f"{r['du0_max']:7.2e}     | {r['tracking_rms_m']:6.4f} {r['violations']:4d}")
    for solver, target in (("sqp", 0.8), ("rti", 0.8)):
        rs = [r for r in rows if r["solver"] == solver]
        ratio = np.median([r["ssmm_cpu_median"] / r["acados_cpu_median"] for r in rs])
        print(f"{solver}: ssmm / acados CPU per step {ratio:.2f} (target <= {target}: "
              f"{'met' if ratio <= target else 'NOT met'})")
    fbs = [r["ssmm_feedback_median"] for r in rows if "ssmm_feedback_median" in r]
    print(f"rti: ssmm feedback latency median {np.median(fbs):.3f} ms (target <= 0.5 ms: "
          f"{'met' if np.median(fbs) <= 0.5 else 'NOT met'})")
    if a.json:
        Path(a.json).write_text(json.dumps({"rows": rows, "build_s": hello["build_s"], "checks": ck,
                                            "ssmm_build_s": ssmm_build_s, "load_average": load}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
