"""The slip step (ssmm/sim/integrator.c slip_step): a sliding point's tangential state over a
step, with the sliding direction following the point's motion, at any D/K.

* one step against the exact solution of the contact law's relaxation (scipy's Radau at
  tight tolerance), both dampings, and the identity the step reads rho from;
* the analytic sliding case: a point sliding at a constant speed along a circle lags the
  motion by a steady angle (closed-form equations below); the held-direction step lags by
  ~24 degrees with the paper's D at dt = 2.5e-4, the slip step by the exact angle;
* the machine: the paper model's `turn_in_place` and `straight` with the slip step against the
  resolved relaxation at the same step (a short horizon: the paper model hops and is chaotic
  over seconds; bench/bench_slip.py compares ensembles, also with a 10x finer step);
* the time average of a chaotic run (bench/bench_slip_turn.py): its standard error on an AR(1)
  series of known autocorrelation, and the paper model's turn rate at dt against dt / 10 and
  the held step, with tolerances from the runs' own standard errors.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import lfilter

from derive.contact import contact_law
from derive.model import BUILTIN_MODELS
from ssmm.sim import scenario
from ssmm.sim.integrate import CSim
from ssmm.sim.simulate import run_scenario

K, MU, H = 6.89e9, 0.8, 2.5e-4          # the model files' K and mu, the scenarios' step
PAPER = BUILTIN_MODELS / "cat262c_paper.toml"


@pytest.fixture(scope="module")
def csim():
    return CSim()


def project(a, rho):
    r = np.linalg.norm(a)
    return a if r <= rho else a * rho / r


def exact_step(u, v, rho, lam, h):
    """The relaxation (integrator.c slip_step, (S)) with v held: u' = v - lam (a - P_rho(a)),
    a = u + v / lam, by Radau at tight tolerance."""
    def f(t, u):
        a = u + v / lam
        return v - lam * (a - project(a, rho))
    return solve_ivp(f, (0, h), u, method="Radau", rtol=1e-11, atol=1e-15 * rho).y[:, -1]


def sliding_points(lam, n, seed):
    """n random sliding points (u, udot, v, rho) at a step's start: states outside the disc
    |a| <= rho, speeds 1 mm/s .. 2 m/s, sinks 0.01 .. 0.3 mm (rho = mu delta)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        rho = MU * 10 ** rng.uniform(-5, -3.5)
        v = rng.normal(size=2) * 10 ** rng.uniform(-3, 0.3)
        u = rng.normal(size=2) * rho * rng.uniform(0.5, 2.0)
        a0 = u + v / lam                                 # the law at the step's start (same v)
        if np.linalg.norm(a0) > rho:                     # sticking: not the slip step's case
            out.append((u, v - lam * (a0 - project(a0, rho)), v, rho))
    return out


def force_error(u, ref, v, rho, lam) -> float:
    """The difference of the friction forces (P_rho(a), in units of rho) of two states."""
    return np.linalg.norm(project(u + v / lam, rho) - project(ref + v / lam, rho)) / rho


@pytest.mark.parametrize("D", [1e3, 1e7])
def test_one_step_against_the_exact_relaxation(csim, D):
    """Random sliding points: the friction force after a step (direction and size) agrees with
    the exact solution (Radau) to 1e-3 of the sliding force, with slip_step and with its RK4
    reference; on many more points slip_step agrees with that reference to 1e-3; the
    held-direction step does not for D = 1e3."""
    lam = K / D
    err = {"step": [], "resolved": [], "held": []}
    for u, udot, v, rho in sliding_points(lam, 8, 7):
        ref = exact_step(u, v, rho, lam, H)
        for mode in err:
            err[mode].append(force_error(csim.slip_step(u, udot, lam, v, H, mode), ref, v, rho, lam))
    assert max(err["step"]) < 1e-3 and max(err["resolved"]) < 1e-3, (max(err["step"]), max(err["resolved"]))
    many = [force_error(csim.slip_step(u, udot, lam, v, H), csim.slip_step(u, udot, lam, v, H, "resolved"),
                        v, rho, lam) for u, udot, v, rho in sliding_points(lam, 300, 8)]
    held = [force_error(csim.slip_step(u, udot, lam, v, H, "held"), csim.slip_step(u, udot, lam, v, H, "resolved"),
                        v, rho, lam) for u, udot, v, rho in sliding_points(lam, 300, 8)]
    assert max(many) < 1e-3, max(many)
    if D == 1e3:
        assert max(held) > 0.5 and np.median(held) > 1e-3     # the held direction: wrong where D/K << dt


def test_rho_from_the_law():
    """The identity slip_step reads rho from: for a slipping point u + udot / lam =
    -f_t / (K sqrt(delta)), of length mu f_n / (K sqrt(delta))."""
    D = 1e3
    p, pd, u = np.array([0.3, -0.2, -1.2e-4]), np.array([0.4, -0.7, 0.01]), np.array([9e-5, 1.1e-4])
    f, udot, fn, lam = contact_law(p, pd, u, K, D, MU)
    assert lam == K / D and fn > 0
    s = np.sqrt(1.2e-4)
    a = u + np.asarray(udot, dtype=float) / lam
    assert np.allclose(a, -np.asarray(f[:2], dtype=float) / (K * s), rtol=1e-9)
    assert np.isclose(np.linalg.norm(a), MU * fn / (K * s), rtol=1e-9)


def steady_lag(V, R, rho, lam):
    """The exact steady lag of a point sliding at speed V along a circle of radius R: in the
    frame turning with the velocity (rate W = V / R) the state a = r (cos t, sin t) of (S)
    is at rest, lam (r - rho) cos t - W r sin t = V and lam (r - rho) sin t + W r cos t =
    W V / lam (t: the angle from the velocity to a, the friction's direction).  Solved for
    (lam (r - rho), W r) (a rotation by t) and r eliminated: sin t = -(rho / R) / (1 + (W / lam)^2)."""
    W = V / R
    return -np.arcsin(rho / R / (1 + (W / lam) ** 2))


def turning_lag(csim, mode, D, V, R, delta, h, T=0.2):
    """The lag (rad) after T of the point sliding along the circle, stepped like the
    simulator's loop: the contact law (derive/contact.py) at the step's start, then the slip
    step with the tangential velocity at the step's end."""
    Om = V / R
    pos = lambda t: R * np.array([np.cos(Om * t), np.sin(Om * t), 0]) - [0, 0, delta]
    vel = lambda t: V * np.array([-np.sin(Om * t), np.cos(Om * t), 0])
    u = np.zeros(2)
    n = int(round(T / h))
    for k in range(n):
        f, udot, fn, lam = contact_law(pos(k * h), vel(k * h), u, K, D, MU)
        if lam > 0:
            u = csim.slip_step(u, np.asarray(udot, dtype=float), lam, vel((k + 1) * h)[:2], h, mode)
        else:
            u = u + h * vel((k + 1) * h)[:2]
    f, _, _, _ = contact_law(pos(n * h), vel(n * h), u, K, D, MU)
    ft, v = -np.asarray(f[:2], dtype=float), vel(n * h)[:2]     # friction opposes the state a
    return np.arctan2(v[0] * ft[1] - v[1] * ft[0], v @ ft)


@pytest.mark.parametrize("D", [1e3, 1e7])
def test_point_sliding_along_a_turning_path(csim, D):
    """1 m/s along a circle of 0.25 m at 0.1 mm sink (the issue's case): the friction lags
    the motion by 0.018 degrees with the paper's D (24 degrees with the direction held over a
    step of 2.5e-4 s); the slip step's lag is within 0.02 degrees of the exact one (a force
    direction within 3.5e-4) at dt and closer at dt / 10, for both dampings."""
    V, R, delta = 1.0, 0.25, 1e-4
    exact = steady_lag(V, R, MU * delta, K / D)
    got = turning_lag(csim, "step", D, V, R, delta, H)
    fine = turning_lag(csim, "step", D, V, R, delta, H / 10, T=0.05)
    held = turning_lag(csim, "held", D, V, R, delta, H)
    if D == 1e3:
        assert np.degrees(exact) == pytest.approx(-0.0183, abs=2e-4)
        assert np.degrees(held) < -20                         # the held direction lags by ~24 degrees
    assert abs(np.degrees(got - exact)) < 0.02, (np.degrees(got), np.degrees(exact))
    assert abs(fine - exact) < 0.2 * abs(got - exact) + 1e-6


def _turn(method, dt, duration, model=PAPER, name="turn_in_place"):
    scn = scenario.load(name)
    scn.method = method
    traj, _ = run_scenario(scn, model_path=model, dt=dt, duration=duration)
    assert traj.diverged is None
    return traj


def test_paper_model_against_the_resolved_relaxation():
    """The paper model (D = 1e3, D/K = 1.5e-7 s), 1.5 s of `turn_in_place` and `straight`:
    the yaw angle and the mean speed over 1 .. 1.5 s with the slip step within 1 % of the
    resolved relaxation (every sliding point's relaxation solved in sub-steps of D/K) at the
    same step.  (A finer step is no reference over a short horizon: the polygon hops and the
    runs part within a second, bench/bench_slip.py compares ensembles.)"""
    for name in ("turn_in_place", "straight"):
        step, resolved = (_turn(m, H, 1.5, name=name) for m in ("euler", "euler_resolved_slip"))
        for t in (step, resolved):
            assert np.mean(np.any(t.fn_wheels <= 0, axis=1)) > 0.3       # hopping: a wheel unloaded
        yaw = [np.trapezoid(t.v[:, 2], t.t) for t in (step, resolved)]   # v[2]: yaw rate (F1 about z)
        speed = [t.v[t.t >= 1.0, 3].mean() for t in (step, resolved)]
        val = yaw if name == "turn_in_place" else speed
        assert abs(val[0] / val[1] - 1) < 0.01, (name, val)


def _bench():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    import bench_slip_turn
    return bench_slip_turn


def test_time_average_of_a_correlated_series():
    """bench/bench_slip_turn.py's statistic on an AR(1) series x_k = phi x_(k-1) + e_k (phi = 0.9,
    2e5 samples): the integrated autocorrelation time (1 + phi) / (1 - phi) samples within 15 %
    and the standard error of the mean sigma sqrt(tau / n) within 12 % (both estimates: batch
    means, ~500 batches of 20 tau, and sigma / sqrt(n_eff)) — over 40 seeds the estimates
    scatter by 3.8 % (tau), 2.8 % (batch means) and 2.1 % (n_eff), so the bounds are 4 of those;
    with batches of 10 tau the batch-means error came out 2 % low on average.  The mean within
    4 standard errors of 0; the naive sigma / sqrt(n) is 4.4x too small."""
    tm = _bench()
    phi, n, h = 0.9, 200_000, 0.01
    e = np.random.default_rng(3).normal(size=n)
    e[0] /= np.sqrt(1 - phi ** 2)                            # stationary from the start
    x = lfilter([1.0], [1.0, -phi], e)
    tau = (1 + phi) / (1 - phi) * h
    se = np.sqrt(1 / (1 - phi ** 2) * tau / h / n)
    got = tm.time_average(x, h)
    assert got["tau"] == pytest.approx(tau, rel=0.15)
    assert got["batch"] >= tm.BATCH_TAUS * got["tau"] - h and got["batches"] > 400
    for key in ("se", "se_batch", "se_neff"):
        assert got[key] == pytest.approx(se, rel=0.12), (key, got[key], se)
    assert abs(got["mean"]) < 4 * got["se"]
    assert x.std() / np.sqrt(n) < se / 4


def test_paper_model_turn_time_average_against_a_finer_step():
    """The paper model's `turn_in_place` (chaotic: bench/bench_slip_turn.py) as time averages of
    the world yaw rate after 5 s: slip_step over 200 s against dt / 10 over 40 s within 1 % plus
    three standard errors of the ratio (batch means; ~2 %), and the held-direction step over
    100 s turning more slowly than slip_step by more than 5 standard errors (13 % measured)."""
    tm = _bench()
    res = {}
    for lab, method, div, length in (("step", "euler", 1, 200), ("fine", "euler", 10, 40),
                                     ("held", "euler_held_slip", 1, 100)):
        traj, _ = tm.long_run("turn_in_place", method, H / div, length)
        res[lab] = tm.time_average(*tm.series("turn_in_place", traj))
    assert res["step"]["se"] < 0.01 * res["step"]["mean"]             # 200 s: ~0.75 %
    r, dr = tm.ratio(res["step"], res["fine"])
    assert abs(r - 1) < 0.01 + 3 * dr, (r, dr)
    gap = res["step"]["mean"] - res["held"]["mean"]
    assert gap > 5 * np.hypot(res["step"]["se"], res["held"]["se"]) and gap > 0.05 * res["step"]["mean"], res
