"""Spatial-algebra identities, on each scalar family derive.spatial supports:
float (numeric check), SymPy (simplified to exactly zero), SymEngine (the derivation's
engine: evaluated at random points) and CasADi SX (symbols in numpy object arrays, evaluated
by a casadi.Function at random points)."""
from __future__ import annotations

import numpy as np
import pytest
import symengine as se
import sympy as sp
from sympy.polys.fields import field
from scipy.spatial.transform import Rotation

from derive import spatial as sv

ca = pytest.importorskip("casadi")

# CasADi >= 3.7 notes, once, that numpy ran on casadi values (legacy mode, intended here)
pytestmark = pytest.mark.filterwarnings("ignore::FutureWarning:casadi.*")


class Float:
    """Random numbers; an identity holds to round-off."""
    name = "float"

    def __init__(self):
        self.rng = np.random.default_rng(3)

    def vec(self, name, n):
        return self.rng.normal(size=n)

    def eye(self, n):
        return np.eye(n)

    def zero(self, x, scale=1.0):
        x = np.asarray(x, dtype=float)
        assert np.abs(x).max() <= 1e-12 * scale, x


class Sympy:
    """Real symbols; an identity simplifies to exactly zero."""
    name = "sympy"

    def vec(self, name, n):
        return np.array(sp.symbols(f"{name}0:{n}", real=True), dtype=object)

    def eye(self, n):
        return np.eye(n, dtype=int).astype(object)      # exact 1s, no Floats

    def zero(self, x, scale=None):
        for e in np.asarray(x, dtype=object).ravel():
            e = sp.sympify(e)
            if not sp.expand(sp.numer(sp.together(e))).is_zero:   # rational identities
                assert sp.simplify(e).is_zero, e         # trigonometric ones


class Exact:
    """Elements of the field of rational functions over the rationals (SymPy's polys): exact
    arithmetic, so an identity comes out exactly zero — a proof, like the SymPy backend's,
    in a fifth of the time for the transform identities, whose SymPy expressions take
    seconds to simplify each."""
    name = "exact"

    def __init__(self):
        self.field, *self.gens = field(",".join(f"g{i}" for i in range(20)), sp.QQ)   # (18 used at most)
        self.used = 0

    def vec(self, name, n):
        out = np.array(self.gens[self.used:self.used + n], dtype=object)
        self.used += n
        return out

    def eye(self, n):
        return np.eye(n, dtype=int).astype(object)

    def zero(self, x, scale=None):
        for e in np.asarray(x, dtype=object).ravel():
            assert e == 0, e


class Symengine:
    """SymEngine symbols (derive/emit's engine); an identity evaluates to zero at random values
    of the symbols."""
    name = "symengine"

    def __init__(self):
        self.syms = []
        self.rng = np.random.default_rng(5)

    def vec(self, name, n):
        s = [se.Symbol(f"{name}{i}") for i in range(n)]
        self.syms += s
        return np.array(s, dtype=object)

    def eye(self, n):
        return np.eye(n, dtype=int).astype(object)

    def zero(self, x, scale=1.0):
        entries = [se.sympify(e) for e in np.asarray(x, dtype=object).ravel()]
        for _ in range(5):
            at = {s: se.RealDouble(float(v)) for s, v in zip(self.syms, self.rng.normal(size=len(self.syms)))}
            out = np.array([float(e.xreplace(at)) for e in entries])
            assert np.all(np.isfinite(out)) and np.abs(out).max() <= 1e-11 * scale, out


class Casadi:
    """SX symbols; an identity evaluates to zero at random values of the symbols."""
    name = "casadi"

    def __init__(self):
        self.syms = []
        self.rng = np.random.default_rng(4)

    def vec(self, name, n):
        s = [ca.SX.sym(f"{name}{i}") for i in range(n)]
        self.syms += s
        return np.array(s, dtype=object)

    def eye(self, n):
        return np.eye(n)

    def zero(self, x, scale=1.0):
        entries = np.asarray(x, dtype=object).ravel()
        assert any(isinstance(e, ca.SX) and not e.is_constant() for e in entries) or \
            all(float(e) == 0 for e in entries)
        f = ca.Function("f", [ca.vertcat(*self.syms)], [ca.vertcat(*[ca.SX(e) for e in entries])])
        for _ in range(5):
            out = np.array(f(self.rng.normal(size=len(self.syms)))).ravel()
            assert np.all(np.isfinite(out)) and np.abs(out).max() <= 1e-11 * scale, out


@pytest.fixture(params=[Float, Sympy, Symengine, Casadi], ids=lambda c: c.name)
def B(request):
    return request.param()


@pytest.fixture(params=[Float, Exact, Casadi], ids=lambda c: c.name)
def BX(request):
    """The backends of the transform identities: exact rational functions for the symbols."""
    return request.param()


# --- helpers written independently of derive.spatial ----------------------------------
def cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]],
                    dtype=object)


def smul(s, a):
    """s * a elementwise (a CasADi scalar times an array would give a CasADi matrix)."""
    return np.array([s * x for x in a], dtype=object)


def det3(M):
    return (M[0, 0] * (M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1])
            - M[0, 1] * (M[1, 0] * M[2, 2] - M[1, 2] * M[2, 0])
            + M[0, 2] * (M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]))


def rotation(B, name="q", general=False):
    """A general rotation: quat_to_rot of a (not necessarily unit) quaternion.  For
    SymPy, [1, x, y, z] unless ``general`` (every rotation but the half turns, with
    smaller expressions to simplify)."""
    if B.name in ("sympy", "exact") and not general:
        return sv.quat_to_rot(1, *B.vec(name, 3))
    return sv.quat_to_rot(*B.vec(name, 4))


def transform(B, name="X"):
    return sv.plux(rotation(B, name + "q"), B.vec(name + "r", 3))


def sym_inertia(B, name="I"):
    a = B.vec(name, 6)
    return np.array([[a[0], a[3], a[4]], [a[3], a[1], a[5]], [a[4], a[5], a[2]]], dtype=object)


# --- cross products --------------------------------------------------------------
def test_crf_is_minus_crm_transpose(B):
    v = B.vec("v", 6)
    B.zero(sv.crf(v) + sv.crm(v).T)


def test_crm_and_crf_are_the_spatial_cross_products(B):
    v, m, f = B.vec("v", 6), B.vec("m", 6), B.vec("f", 6)
    w, u = v[:3], v[3:]
    # v × m = [w × m_w; w × m_u + u × m_w],  v ×* f = [w × n + u × f; w × f]
    B.zero(sv.crm(v) @ m - np.concatenate([cross(w, m[:3]), cross(w, m[3:]) + cross(u, m[:3])]))
    B.zero(sv.crf(v) @ f - np.concatenate([cross(w, f[:3]) + cross(u, f[3:]), cross(w, f[3:])]))


def test_crm_of_itself_is_zero(B):
    v = B.vec("v", 6)
    B.zero(sv.crm(v) @ v)


def test_crm_transforms_by_conjugation(BX):
    v, X = BX.vec("v", 6), transform(BX)
    BX.zero(sv.crm(X @ v) - X @ sv.crm(v) @ sv.inv_plux(X), scale=100)


def test_power_of_velocity_product_is_zero(B):
    """v · (v ×* I v) = 0: the velocity-product force does no work."""
    v = B.vec("v", 6)
    I = sv.mcI(B.vec("m", 1)[0], B.vec("c", 3), sym_inertia(B))
    B.zero(v @ (sv.crf(v) @ (I @ v)), scale=100)


# --- Plücker transforms ----------------------------------------------------------------
def test_inv_plux_is_the_inverse(BX):
    X = sv.plux(rotation(BX, general=True), BX.vec("r", 3))
    Xi = sv.inv_plux(X)
    BX.zero(Xi @ X - BX.eye(6), scale=10)
    BX.zero(X @ Xi - BX.eye(6), scale=10)
    if BX.name == "float":
        BX.zero(Xi - np.linalg.inv(X), scale=10)


def test_the_exact_backend_refuses_a_wrong_identity():
    """Exact.zero is a test: X's transpose is not its inverse (the translation part)."""
    B = Exact()
    X = transform(B)
    B.zero(sv.inv_plux(X) @ X - B.eye(6))
    with pytest.raises(AssertionError):
        B.zero(X.T @ X - B.eye(6))


def test_force_transform_is_inverse_transpose(BX):
    X = transform(BX)
    Xf = sv.force_transform(X)
    BX.zero(Xf @ X.T - BX.eye(6), scale=10)
    # power is frame-invariant: (X* f) · (X m) == f · m
    f, m = BX.vec("f", 6), BX.vec("m", 6)
    BX.zero((Xf @ f) @ (X @ m) - f @ m, scale=100)
    if BX.name == "float":
        BX.zero(Xf - np.linalg.inv(X).T, scale=10)


def test_plux_composition(BX):
    """A -> BX (E1 at r1 in A), BX -> C (E2 at r2 in BX): C is at r1 + E1ᵀ r2 in A."""
    E1, E2 = rotation(BX, "a"), rotation(BX, "b")
    r1, r2 = BX.vec("r", 3), BX.vec("s", 3)
    BX.zero(sv.plux(E2, r2) @ sv.plux(E1, r1) - sv.plux(E2 @ E1, r1 + E1.T @ r2), scale=10)


def test_plux_block_structure(B):
    E, r = rotation(B), B.vec("r", 3)
    X = sv.plux(E, r)
    B.zero(X[:3, :3] - E)
    B.zero(X[:3, 3:])
    B.zero(X[3:, :3] + E @ sv.skew(r), scale=10)
    B.zero(sv.skew(r) @ r)


def test_inertia_transform_and_transform_point(BX):
    """I_A = Xᵀ I_B X is the same body's mcI with com and inertia expressed in A."""
    E, r = rotation(BX), BX.vec("r", 3)
    X = sv.plux(E, r)                                 # A -> BX
    m, c, Ic = BX.vec("m", 1)[0], BX.vec("c", 3), sym_inertia(BX)
    c_A = r + E.T @ c
    BX.zero(X.T @ sv.mcI(m, c, Ic) @ X - sv.mcI(m, c_A, E.T @ Ic @ E), scale=1000)
    BX.zero(sv.transform_point(X, c_A) - c, scale=10)


def test_mcI_is_the_spatial_inertia(B):
    """h = I v: linear momentum m (v_O + w × c), angular about O: Ic w + c × m v_C."""
    m, c, Ic = B.vec("m", 1)[0], B.vec("c", 3), sym_inertia(B)
    v = B.vec("v", 6)
    w, vO = v[:3], v[3:]
    vC = vO + cross(w, c)
    h = sv.mcI(m, c, Ic) @ v
    B.zero(h[3:] - smul(m, vC), scale=10)
    B.zero(h[:3] - (Ic @ w + cross(c, smul(m, vC))), scale=100)


# --- rotations ---------------------------------------------------------------
@pytest.mark.parametrize("rot", [sv.rx, sv.ry, sv.rz], ids=["rx", "ry", "rz"])
def test_axis_rotations_are_proper(B, rot):
    t = B.vec("t", 1)[0]
    R = rot(t)
    B.zero(R @ R.T - B.eye(3))
    B.zero(det3(R) - 1)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_axis_rotations_are_coordinate_rotations(axis):
    """Featherstone's rx/ry/rz rotate coordinates: the transpose of the active rotation."""
    for t in (0.3, -1.2, 2.9):
        active = Rotation.from_rotvec(t * np.eye(3)[axis]).as_matrix()
        assert np.allclose((sv.rx, sv.ry, sv.rz)[axis](t), active.T, atol=1e-15)
        assert np.allclose(sv.Xroty(t)[:3, :3], Rotation.from_rotvec([0, t, 0]).as_matrix().T)


def test_quat_to_rot_proper(B):
    R = rotation(B, general=True)     # any quaternion, normalised inside
    B.zero(R @ R.T - B.eye(3))
    B.zero(R.T @ R - B.eye(3))
    B.zero(det3(R) - 1)


def test_quat_to_rot_matches_scipy_and_is_scale_free():
    rng = np.random.default_rng(5)
    for _ in range(20):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        R = sv.quat_to_rot(*quat)
        ref = Rotation.from_quat([quat[1], quat[2], quat[3], quat[0]]).as_matrix()   # body -> world
        assert np.abs(R - ref).max() <= 1e-14
        assert np.abs(sv.quat_to_rot(*(3.7 * quat)) - R).max() <= 1e-14
        assert np.abs(sv.quat_to_rot(*(-quat)) - R).max() <= 1e-14


def test_rotations_are_quat_to_rot_row_by_row():
    """sv.rotations: quaternions (..., 4) -> rotation matrices (..., 3, 3), each exactly
    quat_to_rot of its row (the residual's and logs' batched rotation)."""
    q = np.random.default_rng(8).normal(size=(2, 5, 4))
    R = sv.rotations(q)
    assert R.shape == (2, 5, 3, 3) and R.dtype == float
    for i in range(2):
        for k in range(5):
            assert np.array_equal(R[i, k], np.asarray(sv.quat_to_rot(*q[i, k]), dtype=float))
    assert sv.rotations(q[0, 0]).shape == (3, 3)


def test_array_keeps_symbols_and_converts_numbers():
    assert sv.array([[1, 0], [0.5, 2]]).dtype == float
    assert sv.array([sp.Integer(1), sp.Rational(1, 2)]).dtype == float
    x = sp.Symbol("x")
    assert sv.array([x, 1]).dtype == object
    s = ca.SX.sym("s")
    a = sv.array([s, 1.0])          # an SX symbol must not become nan
    assert a.dtype == object and isinstance(a[0], ca.SX) and not a[0].is_constant()
    assert sv.array([ca.SX(2.0), 1.0]).dtype == float


def test_numbers_in_numbers_out():
    """Float inputs give float arrays (the numeric path never falls back to objects)."""
    rng = np.random.default_rng(6)
    v, r, c = rng.normal(size=6), rng.normal(size=3), rng.normal(size=3)
    E = sv.quat_to_rot(*rng.normal(size=4))
    X = sv.plux(E, r)
    for out in (sv.crm(v), sv.crf(v), X, sv.inv_plux(X), sv.force_transform(X), sv.ry(0.4),
                sv.mcI(2.0, c, np.eye(3)), sv.transform_point(X, c), sv.skew(r), E):
        assert np.asarray(out).dtype == float


def test_scale_is_elementwise_for_casadi():
    s = ca.SX.sym("s")
    A = np.arange(6.0).reshape(2, 3)
    out = sv.scale(s, A)
    assert isinstance(out, np.ndarray) and out.shape == (2, 3) and out.dtype == object
    f = ca.Function("f", [s], [ca.vertcat(*out.ravel())])
    assert np.allclose(np.array(f(2.5)).ravel(), 2.5 * A.ravel())
    assert np.array_equal(sv.scale(2.0, A), 2.0 * A)
