"""Internal consistency of derive.dynamics: H, RNEA, bias forces and ABA agree with
each other and with the mechanics of a free-floating system (conservation laws)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from derive import dynamics as dyn
from derive import spatial as sv
from derive.model import build_tree, load_model

# CasADi >= 3.7 notes, once, that numpy ran on casadi values (legacy mode, intended here)
pytestmark = pytest.mark.filterwarnings("ignore::FutureWarning:casadi.*")

MODEL = load_model()
TREE = build_tree(MODEL)
NV, NJ, NB = MODEL.nv, MODEL.nv - 6, TREE.nb
MASS = sum(I[3, 3] for I in TREE.I)


def rel(x, ref):
    return np.linalg.norm(np.asarray(x) - ref) / np.linalg.norm(ref)


def random_state(rng):
    quat = rng.normal(size=4)
    q = np.concatenate([rng.normal(scale=3.0, size=3), quat / np.linalg.norm(quat),
                        rng.uniform(-np.pi, np.pi, size=NJ)])
    v = np.concatenate([rng.normal(size=3), rng.normal(scale=2.0, size=3), rng.normal(scale=5.0, size=NJ)])
    vdot = np.concatenate([rng.normal(size=3), rng.normal(scale=3.0, size=3), rng.normal(scale=10.0, size=NJ)])
    tau = rng.normal(scale=2e3, size=NJ)
    fext = (rng.normal(size=(NB, 6)) * np.array([1e3] * 3 + [1e4] * 3)).ravel()
    return q, v, vdot, tau, fext


STATES = [random_state(np.random.default_rng(100 + k)) for k in range(50)]


# --- an independent kinematics of the tree (no derive.dynamics) -----------------------
def rotation(q):
    quat = np.asarray(q[3:7]) / np.linalg.norm(q[3:7])
    return sv.quat_to_rot(*quat)


def body_kinematics(q, v):
    """Per body: ^iX_0 (world -> body i motion transform) and the body's spatial
    velocity in its own frame."""
    X0 = [sv.plux(rotation(q).T, q[:3])]
    vel = [np.asarray(v[:6], dtype=float)]
    for i in range(1, NB):
        joint = TREE.joints[i]
        E = (sv.rx, sv.ry, sv.rz)[joint.axis](q[6 + i])
        Xup = sv.Xrot(E) @ TREE.Xtree[i]
        p = TREE.parent[i]
        X0.append(Xup @ X0[p])
        vel.append(Xup @ vel[p] + joint.motion_subspace()[:, 0] * v[5 + i])
    return X0, vel


def world_momentum(q, v):
    """Spatial momentum [angular about the world origin; linear] in world coordinates."""
    X0, vel = body_kinematics(q, v)
    return sum(X0[i].T @ (TREE.I[i] @ vel[i]) for i in range(NB))


def kinetic_energy(q, v):
    _, vel = body_kinematics(q, v)
    return sum(0.5 * vel[i] @ TREE.I[i] @ vel[i] for i in range(NB))


def quat_rate(quat, omega):
    """d/dt of the unit quaternion [qw, qx, qy, qz] (body -> world) for the body-frame
    angular velocity omega: 0.5 q ⊗ [0, omega]."""
    w, u = quat[0], quat[1:]
    return 0.5 * np.concatenate([[-u @ omega], w * omega + np.cross(u, omega)])


def rhs(tau_of_t=None, gravity=(0.0, 0.0, 0.0)):
    def f(t, x):
        q, v = x[:MODEL.nq], x[MODEL.nq:]
        R = sv.quat_to_rot(*q[3:7])
        qd = np.concatenate([R @ v[3:6], quat_rate(q[3:7], v[:3]), v[6:]])
        tau = np.zeros(NJ) if tau_of_t is None else tau_of_t(t)
        return np.concatenate([qd, dyn.aba(TREE, q, v, tau, gravity=gravity)])
    return f


# --- mass matrix ----------------------------------------------------------------
@pytest.mark.parametrize("k", range(0, 50, 5))
def test_mass_matrix_symmetric_positive_definite(k):
    q = STATES[k][0]
    H = dyn.crba(TREE, q)
    assert H.shape == (NV, NV) and H.dtype == float
    assert np.abs(H - H.T).max() <= 1e-12 * np.abs(H).max()
    assert np.linalg.eigvalsh(H).min() > 1e-6 * np.abs(H).max()


@pytest.mark.parametrize("k", range(0, 50, 5))
def test_mass_matrix_is_sum_of_body_jacobians(k):
    """H = Σ J_iᵀ I_i J_i with J_i the body velocity Jacobians (kinetic energy)."""
    q = STATES[k][0]
    J = [np.zeros((6, NV)) for _ in range(NB)]
    for j, e in enumerate(np.eye(NV)):
        _, vel = body_kinematics(q, e)
        for i in range(NB):
            J[i][:, j] = vel[i]
    H_ref = sum(J[i].T @ TREE.I[i] @ J[i] for i in range(NB))
    assert rel(dyn.crba(TREE, q), H_ref) <= 1e-12
    v = STATES[k][1]
    assert 0.5 * v @ dyn.crba(TREE, q) @ v == pytest.approx(kinetic_energy(q, v), rel=1e-12)


def test_base_rows_of_H_are_the_system_momentum():
    """H[:6] v is the system's spatial momentum in F1; in world it is world_momentum."""
    for q, v, *_ in STATES[:10]:
        h_base = dyn.crba(TREE, q)[:6] @ v
        X10 = sv.plux(rotation(q).T, q[:3])
        assert rel(X10.T @ h_base, world_momentum(q, v)) <= 1e-12


# --- RNEA / bias forces / ABA -------------------------------------------------------
def test_equation_of_motion():
    """H vdot + C(q, v, fext) == rnea(q, v, vdot, fext)."""
    for q, v, vdot, _, fext in STATES:
        lhs = dyn.crba(TREE, q) @ vdot + dyn.bias_forces(TREE, q, v, fext)
        assert rel(lhs, dyn.rnea(TREE, q, v, vdot, fext)) <= 1e-12


def test_aba_solves_the_equation_of_motion():
    for q, v, _, tau, fext in STATES:
        H, C = dyn.crba(TREE, q), dyn.bias_forces(TREE, q, v, fext)
        ref = np.linalg.solve(H, np.concatenate([np.zeros(6), tau]) - C)
        assert rel(dyn.aba(TREE, q, v, tau, fext), ref) <= 1e-10


def test_forward_of_inverse():
    """aba(rnea(vdot)) == vdot, the base wrench of rnea applied as an external force."""
    for q, v, vdot, _, fext in STATES:
        tau_full = dyn.rnea(TREE, q, v, vdot, fext)
        assert np.linalg.norm(tau_full[:6]) > 1.0          # a real base wrench
        fext_b = fext.copy()
        fext_b[:6] += tau_full[:6]
        assert rel(dyn.aba(TREE, q, v, tau_full[6:], fext_b), vdot) <= 1e-10
        # without the base wrench the motion is a different one
        assert rel(dyn.aba(TREE, q, v, tau_full[6:], fext), vdot) > 1e-6


def test_inverse_of_forward():
    """rnea(aba(tau)) == [0 (no base actuation); tau]."""
    for q, v, _, tau, fext in STATES:
        vdot = dyn.aba(TREE, q, v, tau, fext)
        out = dyn.rnea(TREE, q, v, vdot, fext)
        assert np.abs(out[:6]).max() <= 1e-10 * np.abs(out).max()
        assert rel(out[6:], tau) <= 1e-10


def test_gravity_load_is_the_weight():
    """At rest, the base wrench holding the machine is -M g through the centre of mass."""
    g = np.array(MODEL.gravity)
    for q, *_ in STATES[:10]:
        C = dyn.bias_forces(TREE, q, np.zeros(NV))
        R = rotation(q)
        assert rel(R @ C[3:6], -MASS * g) <= 1e-12
        # moment about F1's origin, in world: (R c) x (-M g), c the centre of mass in F1
        IC = dyn.crba(TREE, q)[:6, :6]
        c = np.array([IC[2, 4], IC[0, 5], IC[1, 3]]) / MASS
        assert rel(R @ C[:3], np.cross(R @ c, -MASS * g)) <= 1e-12
    # and it is what aba cancels: holding that wrench keeps a resting machine at rest
    q = STATES[0][0]
    C = dyn.bias_forces(TREE, q, np.zeros(NV))
    fext = np.concatenate([C[:6], np.zeros(6 * (NB - 1))])
    a = dyn.aba(TREE, q, np.zeros(NV), C[6:], fext)
    assert np.abs(a).max() <= 1e-10


# --- conservation laws ---------------------------------------------------------------
def initial_state(seed):
    rng = np.random.default_rng(seed)
    q, v, *_ = random_state(rng)
    v = v * np.concatenate([[0.5] * 3, [1.0] * 3, [0.4] * NJ])
    return np.concatenate([q, v])


def integrate(x0, T, tau_of_t=None, gravity=(0.0, 0.0, 0.0)):
    sol = solve_ivp(rhs(tau_of_t, gravity), (0.0, T), x0, method="DOP853",
                    rtol=1e-10, atol=1e-10, t_eval=np.linspace(0.0, T, 11))
    assert sol.success, sol.message
    return sol.t, sol.y.T


def split(x):
    return x[:MODEL.nq], x[MODEL.nq:]


def test_free_floating_conserves_momentum_and_energy():
    x0 = initial_state(5)
    t, xs = integrate(x0, 3.0)
    h0, E0 = world_momentum(*split(x0)), kinetic_energy(*split(x0))
    moved = 0.0
    for x in xs:
        q, v = split(x)
        h = world_momentum(q, v)
        assert np.linalg.norm(h[:3] - h0[:3]) <= 1e-7 * np.linalg.norm(h0[:3])
        assert np.linalg.norm(h[3:] - h0[3:]) <= 1e-7 * np.linalg.norm(h0[3:])
        assert kinetic_energy(q, v) == pytest.approx(E0, rel=1e-7)
        assert 0.5 * v @ dyn.crba(TREE, q) @ v == pytest.approx(E0, rel=1e-7)
        assert abs(np.linalg.norm(q[3:7]) - 1.0) <= 1e-7
        moved = max(moved, np.abs(q[7:] - x0[7:MODEL.nq]).max())
    assert moved > 0.5          # the joints really moved: the test is not vacuous
    # the base velocity itself is not conserved: the bodies exchange momentum
    assert rel(split(xs[-1])[1][:6], split(x0)[1][:6]) > 1e-3


def test_joint_torques_are_internal():
    """Torques on the joints only: momentum (linear and angular) is still conserved;
    kinetic energy is not."""
    rng = np.random.default_rng(11)
    amp, om, ph = rng.normal(scale=300.0, size=NJ), rng.uniform(1.0, 4.0, NJ), rng.uniform(0, 2 * np.pi, NJ)
    x0 = initial_state(6)
    t, xs = integrate(x0, 2.0, lambda s: amp * np.sin(om * s + ph))
    h0, E0 = world_momentum(*split(x0)), kinetic_energy(*split(x0))
    for x in xs:
        h = world_momentum(*split(x))
        assert np.linalg.norm(h[3:] - h0[3:]) <= 1e-7 * np.linalg.norm(h0[3:])
        assert np.linalg.norm(h[:3] - h0[:3]) <= 1e-7 * np.linalg.norm(h0[:3])
    assert max(abs(kinetic_energy(*split(x)) - E0) for x in xs) > 1e-3 * E0


def test_gravity_changes_linear_momentum_by_weight():
    """With gravity and no contact, d(linear momentum)/dt = M g."""
    g = np.array(MODEL.gravity)
    x0 = initial_state(7)
    t, xs = integrate(x0, 1.0, gravity=g)
    L0 = world_momentum(*split(x0))[3:]
    for s, x in zip(t, xs):
        L = world_momentum(*split(x))[3:]
        assert np.linalg.norm(L - (L0 + MASS * g * s)) <= 1e-7 * np.linalg.norm(L0 + MASS * g)


# --- the same algorithms on CasADi SX scalars -------------------------------------------
def test_casadi_scalars_give_the_float_results():
    """rnea, crba and aba traced with CasADi SX symbols evaluate to the float results."""
    ca = pytest.importorskip("casadi")

    def syms(name, n):
        return np.array([ca.SX.sym(f"{name}{i}") for i in range(n)], dtype=object)

    q, v, vd, tau, fe = syms("q", MODEL.nq), syms("v", NV), syms("a", NV), syms("t", NJ), syms("f", 6 * NB)
    outs = {"rnea": dyn.rnea(TREE, q, v, vd, fe), "crba": dyn.crba(TREE, q), "aba": dyn.aba(TREE, q, v, tau, fe)}
    for out in outs.values():
        assert isinstance(out, np.ndarray) and out.dtype == object
    args = [ca.vertcat(*x) for x in (q, v, vd, tau, fe)]
    F = {k: ca.Function(k, args, [ca.vertcat(*[ca.SX(x) for x in out.ravel()])]) for k, out in outs.items()}
    for qn, vn, vdn, taun, fen in STATES[:5]:
        ref = {"rnea": dyn.rnea(TREE, qn, vn, vdn, fen), "crba": dyn.crba(TREE, qn).ravel(),
               "aba": dyn.aba(TREE, qn, vn, taun, fen)}
        for k in F:
            got = np.array(F[k](qn, vn, vdn, taun, fen)).ravel()
            assert rel(got, ref[k]) <= 1e-12, k
