"""acados on ssmm's NMPC problem, served over a pipe to bench/bench_acados.py.

Runs in the acados virtual environment (`make acados-venv`: its own casadi 3.6), never in
ssmm's: it imports nothing of ssmm but the generated CasADi module (generated/casadi/,
plain CasADi) and builds from the spec that bench_acados.py writes the same OCP as
ssmm/mpc/controller.py — x = the control state, u = torques / their limits, RK4 (one
step of dt, ERK with 4 stages), cost Σ |r_k|² (NONLINEAR_LS, Gauss–Newton, W = 2 I; acados
scales the stage cost by dt, so y = r / √dt), |u| <= 1, joint position and rate bounds,
loads >= margin for k >= 2 and traction at every stage (h, one-sided rows bounded at
±10 scaled units: this build does not mask infinite bounds) — with HPIPM on the partially
condensed QP (ric_alg 0: the GN Hessian is only semidefinite).

Two solvers: "sqp" (SQP, max_iter iterations, full steps) and "rti" (SQP_RTI: rti_phase 1
= preparation, 2 = feedback).  Protocol: one JSON line per request on stdin, one per
reply on the descriptor that was stdout (acados' C prints to fd 1: that is /dev/null
here).  Replies carry CPU time of the solve call (time.thread_time) and acados' own
time_tot.

Usage (bench_acados.py starts it): .venv-acados/bin/python bench/acados_server.py SPEC.json
"""
from __future__ import annotations

import importlib.util
import json
import math
import os
import sys
import time

import numpy as np

OUT = os.fdopen(os.dup(1), "w", buffering=1)        # the protocol's channel
_null = os.open(os.devnull, os.O_WRONLY)
os.dup2(_null, 1)                                    # acados' C (printf) and the build's output
sys.stdout = open(os.devnull, "w")

import acados                                        # noqa: E402
os.environ.setdefault("ACADOS_SOURCE_DIR", acados.DIR)
os.environ.setdefault("TERA_PATH", acados.TERA_PATH)
os.environ.setdefault("ACADOS_PYTHON_INTERFACE_PATH", acados.TEMPLATE_DIR)
import casadi as ca                                  # noqa: E402
from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver   # noqa: E402

BIG = 10.0          # the finite bound of one-sided rows (scaled units)


def load_module(path):
    spec = importlib.util.spec_from_file_location("ssmm_generated_casadi", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def expressions(S):
    """SX x, u, p and the model's expressions (S: the spec)."""
    mod = load_module(S["casadi_module"])
    f, loads = mod.control_dynamics(), mod.wheel_loads()
    nx, nu, nr = S["nx"], S["nu"], S["nr"]
    x, u, xdot = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("xdot", nx)
    p = ca.SX.sym("p", nr + nu + 7)                  # ref, ubar, payload, fext
    ref, ubar, payload, fext = p[:nr], p[nr:nr + nu], p[nr + nu], p[nr + nu + 1:]
    grav, ground = ca.DM(S["gravity"]), ca.DM(S["ground"])
    tau = u * ca.DM(S["tau_max"])
    fx = f(x, tau, payload, fext, grav, ground)[0]
    fn = loads(x, ground)
    W, ix = S["weights"], S["ix"]
    q = x[ix["qw"]:ix["qz"] + 1]
    hx, hy = 1 - 2 * (q[2] ** 2 + q[3] ** 2), 2 * (q[1] * q[2] + q[0] * q[3])
    rows = [math.sqrt(W["position"]) * (x[ix["x"]] - ref[0]), math.sqrt(W["position"]) * (x[ix["y"]] - ref[1]),
            math.sqrt(W["heading"]) * (ref[2] * hy - ref[3] * hx), math.sqrt(W["speed"]) * (x[ix["vx"]] - ref[4])]
    rows += [math.sqrt(W["arm"]) * (x[k] - ref[5 + i]) for i, k in enumerate(S["iq"])]
    rows += [math.sqrt(W["arm_rate"]) * x[k] for k in S["iv"]]
    rows += [math.sqrt(W["pitch_rate"]) * x[ix["wy"]], math.sqrt(W["roll_rate"]) * x[ix["wx"]]]
    track = ca.vertcat(*rows)
    effort = ca.vertcat(math.sqrt(W["torque"]) * u, math.sqrt(W["torque_change"]) * (u - ubar))
    r = ca.vertcat(track, effort)                   # ssmm's r_k / √dt
    rN = math.sqrt(W["terminal"]) * track
    wu, LS = S["wheel_u"], S["load_scale"]
    rmu = ca.DM(S["rmu"])
    tw = ca.vertcat(*[tau[k] for k in wu])
    h = ca.vertcat((fn - S["margin"]) * LS, (tw - rmu * fn) * LS, (tw + rmu * fn) * LS)
    hN = (fn - S["margin"]) * LS
    return dict(x=x, u=u, p=p, xdot=xdot, fx=fx, r=r, rN=rN, h=h, hN=hN, fn=fn)


def build(S, e, kind: str, max_iter: int, code_dir: str):
    N, nx, nu, nw = S["N"], S["nx"], S["nu"], S["nw"]
    m = AcadosModel()
    m.name = f"ssmm_{kind}"
    m.x, m.u, m.p, m.xdot = e["x"], e["u"], e["p"], e["xdot"]
    m.f_expl_expr = e["fx"]
    m.f_impl_expr = e["xdot"] - e["fx"]
    m.cost_y_expr, m.cost_y_expr_e = e["r"], e["rN"]
    m.con_h_expr, m.con_h_expr_e = e["h"], e["hN"]
    ocp = AcadosOcp()
    ocp.model = m
    ocp.code_export_directory = os.path.join(code_dir, f"c_generated_{kind}")
    ocp.dims.N = N
    ny, nyN = e["r"].shape[0], e["rN"].shape[0]
    ocp.cost.cost_type = ocp.cost.cost_type_e = "NONLINEAR_LS"
    ocp.cost.W, ocp.cost.W_e = 2 * np.eye(ny), 2 * np.eye(nyN)
    ocp.cost.yref, ocp.cost.yref_e = np.zeros(ny), np.zeros(nyN)
    ocp.parameter_values = np.zeros(e["p"].shape[0])
    c = ocp.constraints
    c.x0 = np.zeros(nx)
    c.idxbu, c.lbu, c.ubu = np.arange(nu), -np.ones(nu), np.ones(nu)
    b = np.array(S["bounded"], dtype=int)
    c.idxbx, c.lbx, c.ubx = b, np.array(S["xlo"]), np.array(S["xhi"])
    c.idxbx_e, c.lbx_e, c.ubx_e = b, np.array(S["xlo"]), np.array(S["xhi"])
    c.lh = np.concatenate([np.zeros(nw), np.full(nw, -BIG), np.zeros(nw)])
    c.uh = np.concatenate([np.full(nw, BIG), np.zeros(nw), np.full(nw, BIG)])
    c.lh_e, c.uh_e = np.zeros(nw), np.full(nw, BIG)
    o = ocp.solver_options
    o.tf = N * S["dt"]
    o.integrator_type = "ERK"
    o.sim_method_num_stages, o.sim_method_num_steps = 4, 1
    o.hessian_approx = "GAUSS_NEWTON"
    o.qp_solver = "PARTIAL_CONDENSING_HPIPM"
    o.qp_solver_cond_ric_alg = 0
    o.qp_solver_iter_max = 50
    o.qp_tol = 1e-9
    o.nlp_solver_type = "SQP" if kind == "sqp" else "SQP_RTI"
    o.nlp_solver_max_iter = max_iter
    o.globalization = "FIXED_STEP"
    o.print_level = 0
    t0 = time.perf_counter()
    solver = AcadosOcpSolver(ocp, json_file=os.path.join(code_dir, f"ocp_{kind}.json"), verbose=False)
    build_s = time.perf_counter() - t0
    for k in range(min(S["first_load_stage"], N)):          # loads at x_0, x_1: not constrained
        solver.constraints_set(k, "lh", np.concatenate([np.full(nw, -BIG), np.full(nw, -BIG), np.zeros(nw)]))
    return solver, build_s


def checks(S, e):
    """Max |acados expression - ssmm's value| at the spec's sample points: the same problem."""
    F = ca.Function("F", [e["x"], e["u"], e["p"]], [e["fx"]])
    R = ca.Function("R", [e["x"], e["u"], e["p"]], [e["r"] * math.sqrt(S["dt"])])
    L = ca.Function("L", [e["x"]], [e["fn"]])
    out = {"xdot": 0.0, "residual": 0.0, "loads": 0.0}
    for s in S["samples"]:
        x, u, p = (np.array(s[k]) for k in ("x", "u", "p"))
        out["xdot"] = max(out["xdot"], float(np.abs(np.array(F(x, u, p)).ravel() - s["xdot"]).max()))
        out["residual"] = max(out["residual"], float(np.abs(np.array(R(x, u, p)).ravel() - s["r"]).max()))
        out["loads"] = max(out["loads"], float(np.abs(np.array(L(x)).ravel() - s["fn"]).max()))
    return out


def set_guess(solver, S, X, U, P):
    N = S["N"]
    for k in range(N + 1):
        solver.set(k, "x", np.asarray(X[k], dtype=float))
        solver.set(k, "p", np.asarray(P[k], dtype=float))
        if k < N:
            solver.set(k, "u", np.asarray(U[k], dtype=float))


def set_x0(solver, x0):
    solver.constraints_set(0, "lbx", x0)
    solver.constraints_set(0, "ubx", x0)


def result(solver, S, cpu_ms, status):
    N = S["N"]
    X = [solver.get(k, "x").tolist() for k in range(N + 1)]
    U = [solver.get(k, "u").tolist() for k in range(N)]
    return {"X": X, "U": U, "cpu_ms": cpu_ms, "status": int(status),
            "time_tot_ms": 1e3 * float(np.ravel(solver.get_stats("time_tot"))[0]),
            "sqp_iter": int(np.ravel(solver.get_stats("sqp_iter"))[0])}


def main():
    S = json.load(open(sys.argv[1]))
    code_dir = os.path.dirname(os.path.abspath(sys.argv[1]))
    os.chdir(code_dir)
    e = expressions(S)
    solvers, build_s = {}, {}
    for kind, it in (("sqp", S["max_iter"]), ("rti", 1)):
        solvers[kind], build_s[kind] = build(S, e, kind, it, code_dir)
    OUT.write(json.dumps({"ready": True, "build_s": build_s, "checks": checks(S, e),
                          "casadi": ca.__version__}) + "\n")
    for line in sys.stdin:
        q = json.loads(line)
        cmd, solver = q["cmd"], solvers[q.get("solver", "sqp")]
        if cmd == "quit":
            break
        if cmd in ("solve", "prepare"):
            set_guess(solver, S, q["X"], q["U"], q["P"])
        if cmd in ("solve", "feedback"):
            set_x0(solver, np.asarray(q["x0"], dtype=float))
        if cmd == "prepare":
            solver.options_set("rti_phase", 1)
        elif cmd == "feedback":
            solver.options_set("rti_phase", 2)
        c0 = time.thread_time()
        status = solver.solve()
        cpu = (time.thread_time() - c0) * 1e3
        if cmd == "prepare":
            OUT.write(json.dumps({"cpu_ms": cpu, "time_tot_ms": 1e3 * float(np.ravel(solver.get_stats("time_tot"))[0]),
                                  "status": int(status)}) + "\n")
        else:
            OUT.write(json.dumps(result(solver, S, cpu, status)) + "\n")


if __name__ == "__main__":
    main()
