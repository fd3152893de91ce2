"""Simulator physics: static load shares at rest, free flight conservation,
turning in place, lift-off."""
import numpy as np
import pytest

from ssmm.backends import load_model
from ssmm.sim import scenario
from ssmm.sim.simulate import Simulator, run_scenario

K = 6.89e9


@pytest.fixture(scope="module")
def npm():
    return load_model("cat262c", "numpy")


@pytest.fixture(scope="module")
def rest():
    traj, sim = run_scenario(scenario.load("rest"), duration=1.0)
    assert traj.diverged is None
    return traj, sim


def _com_x_world(npm, q):
    """x of the overall centre of mass in the world, from the generated mass matrix:
    H[0:3, 3:6] = M [c]x with c the centre of mass in F1."""
    H = npm.mass_matrix(q)
    M = H[3, 3]
    S = H[0:3, 3:6] / M
    c = np.array([S[2, 1], S[0, 2], S[1, 0]])
    w, xq, yq, zq = q[3:7]
    R = np.array([[1 - 2 * (yq * yq + zq * zq), 2 * (xq * yq - w * zq), 2 * (xq * zq + w * yq)],
                  [2 * (xq * yq + w * zq), 1 - 2 * (xq * xq + zq * zq), 2 * (yq * zq - w * xq)],
                  [2 * (xq * zq - w * yq), 2 * (yq * zq + w * xq), 1 - 2 * (xq * xq + yq * yq)]])
    return M, q[0] + (R @ c)[0]


def test_rest_load_shares(rest, npm):
    """Each wheel's normal force = its static share: total weight split front/rear by
    moment balance about the contact points, left = right (within 1e-3)."""
    traj, sim = rest
    q = traj.q[-1]
    M, xc = _com_x_world(npm, q)
    W = M * 9.81
    p, _ = npm.contact_kinematics(q, traj.v[-1], sim.ground)
    # the deepest point of each wheel carries its load
    xs = {}
    for b in sim.wheel_bodies:
        idx = [k for k, pb in enumerate(sim.point_body) if pb == b]
        xs[b] = p[idx[int(np.argmin(p[idx, 2]))], 0]
    fl, fr, rl, rr = sim.wheel_bodies
    x_front, x_rear = (xs[fl] + xs[fr]) / 2, (xs[rl] + xs[rr]) / 2
    front = W / 2 * (xc - x_rear) / (x_front - x_rear)
    rear = W / 2 - front
    fn = traj.fn_wheels[-1]
    expected = np.array([front, front, rear, rear])
    np.testing.assert_allclose(fn, expected, rtol=1e-3)
    assert abs(fn.sum() - W) / W < 1e-4
    assert 0.6 < front / (W / 2) < 0.65          # arm forward: the front carries ~63 %
    # steady over the whole run (no hopping, no drift of the load)
    assert np.all(np.abs(traj.fn_wheels - expected) < 2e-3 * expected)


PAPER_MODEL = scenario.ROOT / "models" / "cat262c_paper.toml"


@pytest.mark.parametrize("model_file", [None, PAPER_MODEL], ids=["round_tyres", "paper_32_points"])
def test_rest_penetration_point_contact(model_file):
    """One point per wheel carries the load, K δ^1.5 = fn at the deepest point: the
    moving lowest rim point of the built-in round tyre, or — on the paper's 32-point rim —
    one vertex, with the next point clear of the ground."""
    traj, sim = run_scenario(scenario.load("rest"), duration=0.5, model_path=model_file)
    assert traj.diverged is None
    gm = load_model(sim.name, "numpy", generated=sim.generated)
    q, v = traj.q[-1], traj.v[-1]
    p, _ = gm.contact_kinematics(q, v, sim.ground)
    for j, b in enumerate(sim.wheel_bodies):
        idx = [k for k, pb in enumerate(sim.point_body) if pb == b]
        depth = np.sort(-p[idx, 2])[::-1]              # flat ground at z = 0
        assert depth[0] > 0 and (len(depth) == 1) == (model_file is None)
        if len(depth) > 1:
            assert depth[1] < 0
        fn = traj.fn_wheels[-1, j]
        assert abs(K * depth[0] ** 1.5 - fn) / fn < 1e-3
        assert 0.9e-4 < depth[0] < 1.5e-4            # ~0.1 mm static sink


def _momentum_energy(npm, q, v):
    H = npm.mass_matrix(q)
    h = H[:6] @ v                         # [L; p] of the whole system at the F1 origin, F1 coordinates
    w, xq, yq, zq = q[3:7]
    R = np.array([[1 - 2 * (yq * yq + zq * zq), 2 * (xq * yq - w * zq), 2 * (xq * zq + w * yq)],
                  [2 * (xq * yq + w * zq), 1 - 2 * (xq * xq + zq * zq), 2 * (yq * zq - w * xq)],
                  [2 * (xq * zq - w * yq), 2 * (yq * zq + w * xq), 1 - 2 * (xq * xq + yq * yq)]])
    pw = R @ h[3:]
    Lw = R @ h[:3] + np.cross(q[:3], pw)
    return Lw, pw, 0.5 * v @ H @ v


@pytest.mark.parametrize("method, dt, tol_energy, tol_momentum", [
    ("euler", 1e-4, 1e-4, 3e-4),      # first order: errors O(dt) (measured 2e-5, 8e-5)
    ("rk4", 1e-3, 1e-11, 1e-11),      # fourth order (measured ~4e-15)
])
def test_free_flight_conservation(npm, method, dt, tol_energy, tol_momentum):
    """No ground (z0 = -1000), no gravity, no torques: linear and angular momentum
    and kinetic energy are conserved (contact damping never acts)."""
    sim = Simulator(gravity=(0, 0, 0), ground=(-1000.0, 0, 0, 0, 0, 0, 1.0), dt=dt, method=method,
                    control_period=1e-3)
    rng = np.random.default_rng(1)
    x0 = sim.initial_state(z=1.0, arm=0.3)
    x0[sim.nq:sim.nq + sim.nv] = np.concatenate([rng.normal(0, 0.5, 3), rng.normal(0, 1.0, 3),
                                                 rng.normal(0, 2.0, 5)])
    traj = sim.run(x0, 1.0, None, log_rate=100)
    assert traj.diverged is None
    L0, p0, E0 = _momentum_energy(npm, traj.q[0], traj.v[0])
    errL = errp = errE = 0.0
    for q, v in zip(traj.q, traj.v):
        L, p, E = _momentum_energy(npm, q, v)
        errL = max(errL, np.linalg.norm(L - L0) / np.linalg.norm(L0))
        errp = max(errp, np.linalg.norm(p - p0) / np.linalg.norm(p0))
        errE = max(errE, abs(E - E0) / E0)
    assert errp < tol_momentum and errL < tol_momentum and errE < tol_energy, (errp, errL, errE)


def test_free_flight_euler_error_is_first_order(npm):
    """Halving the step halves the energy error of the symplectic Euler (order 1)."""
    errs = []
    for dt in (2e-4, 1e-4):
        sim = Simulator(gravity=(0, 0, 0), ground=(-1000.0, 0, 0, 0, 0, 0, 1.0), dt=dt)
        x0 = sim.initial_state(z=1.0, arm=0.3)
        x0[sim.nq:sim.nq + sim.nv] = [0.3, -0.2, 0.4, 1.0, 0.5, -0.3, 2.0, -1.0, 1.5, 0.5, 1.0]
        traj = sim.run(x0, 0.5, None, log_rate=100)
        E = [_momentum_energy(npm, q, v)[2] for q, v in zip(traj.q, traj.v)]
        errs.append(max(abs(e - E[0]) for e in E) / E[0])
    assert 1.6 < errs[0] / errs[1] < 2.5, errs


def test_turn_in_place():
    """Left wheels back, right wheels forward: a positive yaw rate (a left turn), and
    no net drift: the machine turns about a fixed point of its footprint (its mean
    instantaneous centre of rotation, which sits ahead of F1 towards the more
    loaded front axle; F1 itself therefore moves on a small circle)."""
    traj, sim = run_scenario(scenario.load("turn_in_place"), duration=4.0)
    assert traj.diverged is None
    t, q, v = traj.t, traj.q, traj.v
    yaw = 2 * np.arctan2(q[:, 6], q[:, 3])
    late = t > 1.5
    wz = v[late, 2]
    assert wz.mean() > 0.1 and np.mean(wz > 0) > 0.95     # yaw rate (wz in F1 = world for a level base)
    assert yaw[-1] > 0.5
    a, b = -v[late, 4].mean() / wz.mean(), v[late, 3].mean() / wz.mean()   # centre of rotation in F1
    assert abs(a) < 0.5 and abs(b) < 0.5                 # inside the wheelbase x track footprint
    c = q[:, :2] + np.stack([np.cos(yaw) * a - np.sin(yaw) * b, np.sin(yaw) * a + np.cos(yaw) * b], 1)
    drift = np.hypot(*(c - c[0]).T)
    assert drift.max() < 0.15, drift.max()               # while the wheels roll ~3 m of rim
    assert np.all(np.abs(q[:, 2] - q[0, 2]) < 0.02)      # and it stays on the ground


def test_lift_wheel():
    """Pushing the bucket tip down lifts the front wheels: fn_fl and fn_fr are zero for
    over a second while the rear wheels and the tip carry the machine."""
    traj, sim = run_scenario(scenario.load("lift_wheel"))
    assert traj.diverged is None
    t, fn = traj.t, traj.fn_wheels
    before = t < 0.5
    lifted = (t > 3.2) & (t < 4.4)
    assert np.all(fn[before] > 5e3)
    assert np.all(fn[lifted, 0] == 0) and np.all(fn[lifted, 1] == 0)
    assert np.all(fn[lifted, 2:] > 5e3)
    base_body = 0
    assert np.all(traj.fn[lifted, base_body] == 0)     # the rear box corners stay clear
    assert np.all(fn[-20:] > 0)                          # back on four wheels at the end


def _sliding_turn(damping, dt):
    """Loaded machine (500 kg, bucket low) on continuous rims driving at 1 m/s and
    asked to yaw at 0.3 rad/s: every wheel slides sideways.  Returns the wheel
    loads after the turn has set in (t > 2.5 s) and the mean yaw rate."""
    from ssmm.sim.variants import simulation_variant
    contact = {"wheel_contact": "rim"}
    if damping is not None:
        contact["damping"] = damping
    gen, name, mpath = simulation_variant(None, {"parameters": {"payload": 500.0}, "contact": contact})
    sim = Simulator(gen, name, mpath, dt=dt, control_period=1e-3)
    x = sim.initial_state(arm=0.3)
    ctl = sim.program()
    ctl.set(4, kp=2e5, kd=5e4, gravity_compensation=1, qref=0.3, limit=6e4)
    v, w, r, e = 1.0, 0.3, 0.45, 1.0
    for j, side in enumerate((-1, 1, -1, 1)):              # fl, fr, rl, rr
        ctl.set(j, kd=2000.0, vref=([0, 0.5, 1.5, 2.0], [0, v / r, v / r, (v + side * w * e) / r]), limit=3000)
    sim.settle(x, ctl, 0.5)
    traj = sim.run(x, 4.0, ctl, log_rate=1000)
    assert traj.diverged is None
    late = traj.t > 2.5
    return traj.fn_wheels[late], traj.v[late, 2].mean()


def test_sliding_turn_flutters_with_the_papers_damping():
    """The paper's contact damping (D = 1e3, damping ratio ~2e-5 of the wheels' 45-80 Hz
    vertical modes) lets friction feed those modes while the wheels slide sideways: the
    lightly loaded rear wheels bounce off the ground.  The same at a 5x smaller step, so
    it is the model, not the integrator.  A tyre-like damping (D = 1e7, ratio ~0.2)
    removes it — the reason the built-in model file carries tyre damping."""
    fn_a, wz_a = _sliding_turn(1e3, 2.5e-4)
    fn_b, wz_b = _sliding_turn(1e3, 5e-5)
    share_a, share_b = (fn_a[:, 2] <= 0).mean(), (fn_b[:, 2] <= 0).mean()
    assert share_a > 0.1 and share_b > 0.1, (share_a, share_b)          # rear-left off the ground
    assert abs(share_a - share_b) < 0.1
    assert np.all(fn_a[:, :2] > 5e3) and wz_a > 0.1 and abs(wz_a - wz_b) < 0.01
    fn_d, wz_d = _sliding_turn(1e7, 2.5e-4)
    assert fn_d.min() > 2e3 and wz_d > 0.1                              # all wheels loaded
    np.testing.assert_allclose(fn_d.mean(axis=0), fn_a.mean(axis=0), rtol=0.1)   # same mean loads


def test_turn_in_place_chatter_is_the_papers_damping():
    """turn_in_place on the continuous rim: with the paper's D a wheel is off the ground part
    of the time (rear right ~1/3 of it, the others 5-10 %); with D = 1e7 never, and the
    machine turns faster (0.55 against 0.49 rad/s).  (With the slip direction held over a
    step, the simulator's step before integrator.c slip_step, the paper's D gave 42-62 %
    and 0.22 rad/s, at dt / 5 too: that step is wrong where D/K << dt, tests/test_sim_slip.py.)"""
    out = {}
    for D in (1e3, 1e7):
        scn = scenario.load("turn_in_place")
        scn.model = {"contact": {"wheel_contact": "rim", "damping": D}}
        traj, _ = run_scenario(scn, duration=4.0)
        assert traj.diverged is None
        late = traj.t > 1.5
        out[D] = ((traj.fn_wheels[late] <= 0).mean(axis=0), traj.v[late, 2].mean())
    share, wz = out[1e3]
    assert share.max() > 0.2, share
    share_d, wz_d = out[1e7]
    assert share_d.max() == 0 and wz_d > 1.05 * wz and wz > 0.4, (wz_d, wz)
