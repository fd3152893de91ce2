"""The NMPC: multiple shooting on the generated control model, solved by an SQP
method (default: warm steps by the condensed Gauss–Newton SQP of ssmm/mpc/condensed.py,
cold starts by CasADi's sqpmethod with HPIPM), fatrop or IPOPT, warm-started between
steps, with a safe fallback.

The control model: ssmm/mpc/control_model.py; the optimal control problem over the
horizon, its residuals, constraints and the NLP solvers: ssmm/mpc/ocp.py; the check before
a run that the machine can hold its manipulator at rest: ssmm/mpc/feasibility.py.  This
module runs it: warm starts, plan bookkeeping, real-time iterations, the safe fallback.

Per step (``MPC.step``): a warm start from the previous solution shifted by one
step, ``max_iter`` SQP iterations (the result is used if it converged, or if it
stopped at the iteration limit with no constraint violated by more than
ACCEPT_VIOLATION); cold starts (first step, after a fallback) start from a rollout
and get COLD_MAX_ITER iterations.  A failed solve reuses the previous plan
(shifted) for up to REUSE_STEPS steps; after that, or with no plan, the safe
action: brake the wheels and hold the joints (gravity compensation + PD, within the
torque limits).  Every step reports its status and the solver's.

``rti`` (real-time iteration, ssmm/mpc/rti.py): after each step the next one is prepared
(the plan shifted, linearised and condensed before the state is measured); the step itself
is the feedback (one QP given x0) followed by the constraint check above.  Cold starts and
a failed feedback take the full solve.  ``StepInfo.latency_ms`` is the feedback's wall
time, which the closed loop (ssmm/mpc/run.py) applies to the plant as the torque's delay.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from derive.ground import FLAT

from .compiled import jacobians, rk4_step
from .control_model import CONTROLLER, ControlModel, pitch_roll, quaternion_heading, yaw  # noqa: F401  (re-exported)
from .estimator import DisturbanceEstimator
from .feasibility import Infeasible, quasi_static_check  # noqa: F401  (re-exported)
from .layout import bind
from .ocp import (COLD_MAX_ITER, FIRST_LOAD_STAGE, FULL_STEPS, IP_MAX_ITER, LOAD_SCALE,  # noqa: F401
                  OCP, SQP)
from .task import Task

REUSE_STEPS = 3
ACCEPT_VIOLATION = 1e-2    # an iterate at the iteration limit is used if no constraint is violated by more
                           # (state units: m, rad, m/s; loads in 10 kN)


@dataclass
class StepInfo:
    status: str            # "ok", "reused_plan", "safe_fallback"
    solver_status: str     # the solver's own return status
    solve_ms: float
    iterations: int
    cost: float
    message: str = ""
    cpu_ms: float = 0.0        # CPU time of this thread in the solver call
    breakdown: dict = None     # solver stats: CPU ms per part (t_proc_*)
    latency_ms: float = 0.0    # wall time from the measurement to the torque (rti: the feedback phase)


class MPC(OCP):
    """Multiple-shooting NMPC on the control model (see the module docstring)."""

    def __init__(self, task: Task, cm: ControlModel | None = None, solver: str | None = None,
                 horizon: int | None = None, dt: float | None = None, ground=FLAT, verbose=False):
        self.task = task
        self.cm = cm or ControlModel()
        self.solver_name = solver or task.mpc.solver
        self.N = horizon or task.mpc.horizon
        self.dt = dt or task.mpc.dt
        self.ground = np.asarray(ground, dtype=float)
        self.lay = bind(self.cm, task)          # joints' references and limits, torque limits, end effector
        self.tau_max = self.lay.tau_max
        self.verbose = verbose
        if self.solver_name == "rti" and jacobians() != "emitted":
            raise ValueError("solver rti: needs the emitted derivatives (SSMM_MPC_JACOBIANS=emitted)")
        self._build()
        weight = (self.cm.layout.mass + task.payload) * float(np.linalg.norm(self.cm.gravity))
        self.estimator = DisturbanceEstimator(rk4_step(self.cm.f, self.dt, self.cm.gravity, self.ground),
                                              task.mpc.disturbance_gain, weight, self.cm.contact_height, self.cm.ix)
        self.reset()

    # --- running -------------------------------------------------------------------
    def reset(self):
        self.w = None
        self.lam_w = None
        self.lam_g = None
        self.u_last = np.zeros(self.cm.nu)
        self.plan_u = None          # (N, self.cm.nu) scaled, the last good plan
        self.plan_age = 0
        self.t0_plan = 0.0
        self.fext = np.zeros(6)     # the disturbance estimate (the control model's fext)
        self._prev = None           # (x, tau) of the last step, for the estimator
        self.prepared = None        # rti: the next step's linearisation (ssmm/mpc/rti.py)
        self.estimator.reset()

    def reference(self, t):
        """Reference rows at the times t (n, nr): ssmm/mpc/layout.py's."""
        return self.lay.reference(self.task, t)

    def params(self, t: float, payload: float, x0):
        ref = self.reference(t + self.dt * np.arange(self.N + 1)).T           # (nr, N+1)
        if self.plan_u is not None:
            ubar = np.vstack([self.u_last, self.plan_u[1 + self.plan_age:],
                              np.repeat(self.plan_u[-1:], 1 + self.plan_age, axis=0)])[:self.N]
        else:
            ubar = np.tile(self.u_last, (self.N, 1))
        glob = np.concatenate([[payload], self.fext, self.cm.gravity, self.ground])
        return np.concatenate([x0, glob, ref.ravel(order="F"), ubar.T.ravel(order="F")]), ref, ubar

    def initial_guess(self, x0, payload):
        """Cold start: a rollout of the control model with the joints at their hold torques
        and no wheel torque (so the shooting gaps start closed)."""
        w = np.zeros(self.nw)
        u = np.zeros(self.cm.nu)
        a = self.cm.joint_u
        u[a] = np.clip(self.cm.hold_torque(x0, payload) / self.tau_max[a], -1, 1)
        x = np.asarray(x0, dtype=float)
        for k in range(self.N):
            w[self.iu[k]] = u
            x = np.asarray(self.F(x, u * self.tau_max, payload, self.fext)).ravel()
            if not np.isfinite(x).all():
                x = np.asarray(x0, dtype=float)
            w[self.ix[k + 1]] = x
        return w

    def shifted_guess(self, x0):
        w = self.w.copy()
        for k in range(1, self.N):
            w[self.ix[k]] = self.w[self.ix[k + 1]]
        for k in range(self.N - 1):
            w[self.iu[k]] = self.w[self.iu[k + 1]]
        return w

    def solve(self, t: float, x0, payload: float, warm: bool = True):
        """One OCP solve from the measured control state x0 at time t.
        Returns (success, solver status, w, stats, ms, cost, violation).  Warm starts with
        the emitted derivatives take the condensed Gauss–Newton SQP (ssmm/mpc/condensed.py);
        cold starts, and a warm step it fails, CasADi's sqpmethod."""
        x0 = np.asarray(x0, dtype=float)
        p, ref, ubar = self.params(t, payload, x0)
        lbw, ubw = self.lbw, self.ubw
        warm = warm and self.w is not None
        if warm:
            w0 = self.shifted_guess(x0)
            lam_w0, lam_g0 = self.lam_w, self.lam_g
        else:
            w0 = self.initial_guess(x0, payload)
            lam_w0, lam_g0 = np.zeros(self.nw), np.zeros(self.ng)
        w0 = np.clip(w0, lbw, ubw)
        c0, t0 = time.thread_time(), time.perf_counter()
        done = False
        if warm and self.gn is not None:
            done, status, w, gval, cost, st = self.gn.solve(w0, x0, payload, self.fext, ref, ubar,
                                                            self.task.mpc.max_iter)
            success = bool(st["success"])
            lam_x, lam_g = np.zeros(self.nw), np.zeros(self.ng)
        if not done:
            solver = self.solver if warm else self.solver_cold
            sol = solver(x0=w0, p=p, lbx=lbw, ubx=ubw, lbg=self.lbg, ubg=self.ubg, lam_x0=lam_w0, lam_g0=lam_g0)
            st = solver.stats()
            status = str(st.get("return_status", ""))
            success = bool(st.get("success", False))
            w, gval = np.asarray(sol["x"]).ravel(), np.asarray(sol["g"]).ravel()
            lam_x, lam_g = np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()
            cost = float(sol["f"])
        ms = (time.perf_counter() - t0) * 1e3
        self.last_cpu_ms = (time.thread_time() - c0) * 1e3
        viol = max(np.max(self.lbg - gval, initial=0), np.max(gval - self.ubg, initial=0))
        # converged, or (a real-time iterate) stopped at the iteration limit with every
        # constraint met to ACCEPT_VIOLATION
        ok = bool(np.isfinite(w).all()) and ((success and viol < 1e-4)
                                             or (_acceptable(status) and viol < ACCEPT_VIOLATION))
        if ok:
            self.x0_last = x0
            self.w = w
            self.lam_w, self.lam_g = lam_x, lam_g
        return ok, status, w, st, ms, cost, viol

    def plan(self, w=None):
        """(X (N+1, self.cm.nx), U torques (N, self.cm.nu)) of a solution vector."""
        w = self.w if w is None else w
        Xp = np.array([self.x0_last] + [w[i] for i in self.ix[1:]])
        Up = np.array([w[i] for i in self.iu]) * self.tau_max
        return Xp, Up

    def safe_action(self, x, payload: float, hold=None) -> np.ndarray:
        """Brake (wheel torque against the rolling speed of each wheel's hub and the yaw
        rate) and hold the joints at ``hold`` (default: where they are) by gravity
        compensation + PD, within the limits.  Gains per unit of each torque limit: the
        brake 4/3 s/m of hub speed (≈ a critically damped stop within ~1 s), the joints
        2/3 per rad (or m) and 1/3 s."""
        x = np.asarray(x, dtype=float)
        cm, tmax = self.cm, self.tau_max
        ix, a = cm.ix, cm.joint_u
        w, v = x[ix["wx"]:ix["wx"] + 3], x[ix["vx"]:ix["vx"] + 3]
        tau = np.zeros(cm.nu)
        for k, wh in zip(cm.wheel_u, cm.layout.wheels):
            vh = v + np.cross(w, wh.hub)
            tau[k] = -(4 * tmax[k] / 3) * vh[0] * wh.radius
        q, dq = x[cm.iq], x[cm.iv]
        q_hold = q if hold is None else np.asarray(hold, dtype=float)
        tau[a] = cm.hold_torque(x, payload) + (2 * tmax[a] / 3) * (q_hold - q) - (tmax[a] / 3) * dq
        return np.clip(tau, -tmax, tmax)

    def step(self, t: float, x0, payload: float, force_safe: str = ""):
        """The torque to apply now, and what happened (StepInfo).  When this step
        follows the last one by dt, the disturbance estimate is first updated from
        the last step's prediction error (a restart or a gap skips the update)."""
        if self._prev is not None:
            t_prev, x_prev, tau_prev = self._prev
            if abs(t - t_prev - self.dt) <= 1e-6 * self.dt:
                self.estimator.update(x_prev, tau_prev, payload, x0)
                self.fext = self.estimator.fext
        tau, info = self._step(t, x0, payload, force_safe)
        self._prev = (float(t), np.array(x0, dtype=float), np.array(tau, dtype=float))
        return tau, info

    def _step(self, t: float, x0, payload: float, force_safe: str = ""):
        if force_safe:
            tau = self.safe_action(x0, payload, self._hold)
            self._last_status = "safe_fallback"
            return tau, StepInfo("safe_fallback", "not solved", 0.0, 0, float("nan"), force_safe)
        if self.rti is None:
            return self._solved(*self.solve(t, x0, payload), x0, payload)
        prep, self.prepared = self.prepared, None
        fed = self._feedback(prep, x0) if prep is not None else None
        if fed is None or not fed[0]:       # a cold start, or a failed feedback: a full solve
            fed, result = None, self.solve(t, x0, payload)
        else:
            result = fed
        tau, info = self._solved(*result, x0, payload)
        if fed:
            info.latency_ms = result[4]
            info.breakdown = dict(info.breakdown, check=self._check_ms)
            info.cpu_ms += self._check_ms
        if self.w is not None and info.status == "ok":
            self.prepared = self.prepare(t + self.dt, payload)
            info.breakdown = dict(info.breakdown or {}, prepare=self.prepared.prepare_ms)
            info.cpu_ms += self.prepared.prepare_ms
        return tau, info

    def prepare(self, t: float, payload: float):
        """rti: the linearisation for the step at time t, from the current plan shifted by one
        step (its predicted x_1 as the initial state): ssmm/mpc/rti.py."""
        Xp, Up = self.w[self._IX], self.w[self._IU]                # x_1..x_N, u_0..u_{N-1} of the plan
        X = np.vstack([Xp, Xp[-1:]])
        X[1:] = np.clip(X[1:], self.lbw[self._IX[0]], self.ubw[self._IX[0]])
        U = np.clip(np.vstack([Up[1:], Up[-1:]]), -1.0, 1.0)
        _, ref, ubar = self.params(t, payload, X[0])
        return self.rti.prepare(X, U, payload, self.fext.copy(), ref, ubar)

    def _feedback(self, prep, x0):
        """rti: the feedback phase for the measured x0, as ``solve`` returns it (None: the QP
        failed).  Its time (ms) is the feedback alone; the constraint check after it is not."""
        t0 = time.perf_counter()
        ok, status, X, U, cpu = self.rti.feedback(prep, x0)
        ms = (time.perf_counter() - t0) * 1e3
        if not ok:
            return None
        c0 = time.thread_time()
        payload, fext, ref, ubar = prep.args
        w = self.gn.pack(X, U)
        gval, cost = self.gn.evaluate(X, U, payload, fext, ref, ubar)
        self._check_ms = (time.thread_time() - c0) * 1e3
        viol = max(np.max(self.lbg - gval, initial=0), np.max(gval - self.ubg, initial=0))
        self.last_cpu_ms = cpu
        st = {"iter_count": 1, "t_proc_feedback": cpu / 1e3}
        if bool(np.isfinite(w).all()) and viol < ACCEPT_VIOLATION:
            self.x0_last = np.asarray(x0, dtype=float)
            self.w = w
            self.lam_w, self.lam_g = np.zeros(self.nw), np.zeros(self.ng)
            return True, status, w, st, ms, cost, viol
        return False, status, w, st, ms, cost, viol

    def _solved(self, ok, status, w, st, ms, cost, viol, x0, payload):
        """The torque and StepInfo of a solve's outcome: its plan's first input, else a reused
        plan or the safe action."""
        iters = int(st.get("iter_count", -1))
        if ok:
            Xp, Up = self.plan()
            self.plan_u = Up / self.tau_max
            self.plan_age = 0
            self._hold = None
            tau = Up[0]
            self.u_last = self.plan_u[0]
            return tau, StepInfo("ok", status, ms, iters, cost, cpu_ms=self.last_cpu_ms, breakdown=_breakdown(st))
        # failure: reuse the previous plan for a few steps, then the safe action
        msg = f"solver: {status} (constraint violation {viol:.3g})"
        if self.plan_u is not None and self.plan_age + 1 < min(REUSE_STEPS + 1, self.N):
            self.plan_age += 1
            u = self.plan_u[self.plan_age]
            self.u_last = u
            return u * self.tau_max, StepInfo("reused_plan", status, ms, iters, cost, msg, self.last_cpu_ms,
                                              _breakdown(st))
        if getattr(self, "_hold", None) is None:
            self._hold = np.asarray(x0, dtype=float)[self.cm.iq]
        self.plan_u = None
        self.w = None            # cold start next time
        tau = self.safe_action(x0, payload, self._hold)
        self.u_last = tau / self.tau_max
        return tau, StepInfo("safe_fallback", status, ms, iters, cost, msg, self.last_cpu_ms, _breakdown(st))

    _hold = None


def _breakdown(st: dict) -> dict:
    """CPU ms per solver part (CasADi's t_proc_* statistics)."""
    return {k[len("t_proc_"):]: 1e3 * float(v) for k, v in st.items()
            if k.startswith("t_proc_") and isinstance(v, (int, float)) and v > 0}


def _acceptable(status: str) -> bool:
    s = status.lower()
    return any(k in s for k in ("solve_succeeded", "solved_to_acceptable", "success", "acceptable",
                                "maximum_iter", "max_iter"))

