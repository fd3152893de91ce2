"""Spatial vector algebra (Featherstone, *Rigid Body Dynamics Algorithms*, ch. 2).

Written once for any scalar: float (numpy float arrays), SymPy expressions and
CasADi SX/MX scalars (numpy object arrays).  Motion vectors are [angular; linear],
force vectors are [moment; force].  Names follow Featherstone's spatial_v2.

Coordinate transforms follow the book: ``X = plux(E, r)`` maps motion vectors
from frame A to frame B, where B is at position r (A coordinates) and E rotates
A coordinates into B coordinates.
"""
from __future__ import annotations

import numpy as np

from .scalar import cos, sin, sqrt  # noqa: F401  (re-exported for the algorithms)


def array(rows) -> np.ndarray:
    """An array of the right dtype: float when every entry is a plain number."""
    if isinstance(rows, np.ndarray) and rows.dtype.kind in "fiub":
        return rows.astype(float)                 # numbers already (the numeric callers' case)
    if _plain_numbers(rows):
        return np.array(rows, dtype=float)        # the same values as through dtype=object, without its per-entry objects
    a = np.array(rows, dtype=object)
    try:
        f = a.astype(float)
    except (TypeError, ValueError, RuntimeError):    # RuntimeError: a SymEngine symbol
        return a
    # CasADi SX symbols convert to float silently (as nan): keep them as objects.
    if np.isnan(f).any() and any(type(x).__module__.startswith("casadi") for x in a.flat):
        return a
    return f


def _plain_numbers(rows) -> bool:
    """True for a list (of lists) of Python ints and floats only: no symbol to keep."""
    if not isinstance(rows, (list, tuple)):
        return False
    for r in rows:
        if isinstance(r, (list, tuple)):
            if not all(isinstance(x, (int, float)) for x in r):
                return False
        elif not isinstance(r, (int, float)):
            return False
    return True


def scale(s, A) -> np.ndarray:
    """s * A for a scalar s.  Elementwise for a CasADi scalar, whose product with a
    numpy array would otherwise be a CasADi matrix rather than an array (and for an element
    of SymPy's polynomial rings and fields, which do not multiply an array)."""
    if type(s).__module__.startswith(("casadi", "sympy.polys")):
        A = np.asarray(A)
        out = np.empty(A.shape, dtype=object)
        for idx, x in np.ndenumerate(A):
            out[idx] = s * x
        return out
    return s * A


def _zeros_like(x, shape):
    return np.zeros(shape) if np.asarray(x).dtype != object else np.full(shape, 0, dtype=object)


# --- 3D helpers ----------------------------------------------------------------
def skew(r) -> np.ndarray:
    """The cross-product matrix: skew(r) @ x == r × x."""
    x, y, z = r
    return array([[0, -z, y], [z, 0, -x], [-y, x, 0]])


def rx(t) -> np.ndarray:
    """3x3 coordinate rotation: frame rotated by t about x (Featherstone rx)."""
    c, s = cos(t), sin(t)
    return array([[1, 0, 0], [0, c, s], [0, -s, c]])


def ry(t) -> np.ndarray:
    c, s = cos(t), sin(t)
    return array([[c, 0, -s], [0, 1, 0], [s, 0, c]])


def rz(t) -> np.ndarray:
    c, s = cos(t), sin(t)
    return array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def _quat_entries(qw, qx, qy, qz) -> list:
    """The nine entries of the quaternion's rotation matrix (rows of lists), divided by |q|^2."""
    n = qw * qw + qx * qx + qy * qy + qz * qz
    return [
        [(qw * qw + qx * qx - qy * qy - qz * qz) / n, 2 * (qx * qy - qw * qz) / n, 2 * (qx * qz + qw * qy) / n],
        [2 * (qx * qy + qw * qz) / n, (qw * qw - qx * qx + qy * qy - qz * qz) / n, 2 * (qy * qz - qw * qx) / n],
        [2 * (qx * qz - qw * qy) / n, 2 * (qy * qz + qw * qx) / n, (qw * qw - qx * qx - qy * qy + qz * qz) / n],
    ]


def quat_to_rot(qw, qx, qy, qz) -> np.ndarray:
    """Rotation matrix R (body -> world coordinates) of the quaternion, divided by
    |q|^2 so that a slightly non-unit quaternion still gives a rotation-like matrix."""
    return array(_quat_entries(qw, qx, qy, qz))


def rotations(q) -> np.ndarray:
    """quat_to_rot row by row: quaternions (..., 4) [qw, qx, qy, qz] -> float rotation
    matrices (..., 3, 3), body -> world (for logs and batches of states; the entries filled
    in place, the same numbers as through quat_to_rot's array)."""
    q = np.asarray(q, dtype=float)
    e = _quat_entries(*np.moveaxis(q, -1, 0))
    out = np.empty(q.shape[:-1] + (3, 3))
    for i in range(3):
        for j in range(3):
            out[..., i, j] = e[i][j]
    return out


def block(A, B, C, D) -> np.ndarray:
    """The 6x6 matrix [[A, B], [C, D]] of four 3x3 blocks (np.block's result, without its
    bookkeeping per call: the numeric callers build thousands a second)."""
    blocks = [np.asarray(X) for X in (A, B, C, D)]
    out = np.empty((6, 6), dtype=np.result_type(*blocks))
    out[:3, :3], out[:3, 3:], out[3:, :3], out[3:, 3:] = blocks
    return out


# --- spatial cross products (eqs. 2.31-2.32) -----------------------------------
def crm(v) -> np.ndarray:
    """Motion cross product matrix: crm(v) @ m == v ×  m."""
    w, u = skew(v[:3]), skew(v[3:])
    return block(w, _zeros_like(w, (3, 3)), u, w)


def crf(v) -> np.ndarray:
    """Force cross product matrix: crf(v) @ f == v ×* f  (= -crm(v).T)."""
    return -crm(v).T


# --- Plücker transforms (eqs. 2.24-2.28) ----------------------------------------
def plux(E, r) -> np.ndarray:
    """Motion transform from A to B: B at r in A, E rotates A coords into B coords."""
    E = array(E)
    Z = _zeros_like(E, (3, 3))
    return block(E, Z, -E @ skew(r), E)


def Xrot(E) -> np.ndarray:
    return plux(E, [0, 0, 0])


def Xtrans(r) -> np.ndarray:
    """Pure translation by r (spatial_v2 ``xlt``)."""
    return plux(np.eye(3), r)


def Xroty(t) -> np.ndarray:
    """Rotation by t about y (spatial_v2 ``roty``)."""
    return Xrot(ry(t))


def origin_axes(X) -> tuple[np.ndarray, np.ndarray]:
    """(r, E^T) of X = plux(E, r): the origin of frame B in A and B's axes as columns in A."""
    E = X[:3, :3]
    rx = -E.T @ X[3:, :3]                      # skew(r)
    return np.array([rx[2, 1], rx[0, 2], rx[1, 0]]), E.T


def inv_plux(X) -> np.ndarray:
    """Inverse of a Plücker motion transform without a general inverse."""
    E = X[:3, :3]
    Et = E.T
    # X = [[E,0],[-E rx, E]] => rx = -E^T X[3:,:3]
    rx = -Et @ X[3:, :3]
    Z = _zeros_like(E, (3, 3))
    return block(Et, Z, rx @ Et, Et)


def force_transform(X) -> np.ndarray:
    """X* = X^{-T}: transform of force vectors matching the motion transform X."""
    return inv_plux(X).T


def transform_point(X, p):
    """Coordinates in B of a point given in A (inverse of the translation part)."""
    E = X[:3, :3]
    r = -E.T @ X[3:, :3]  # = skew(r)
    rvec = array([r[2, 1], r[0, 2], r[1, 0]])
    return E @ (array(p) - rvec)


# --- spatial inertia (eq. 2.63) ------------------------------------------------
def mcI(m, c, Ic) -> np.ndarray:
    """Spatial inertia of a body with mass m, centre of mass c and rotational
    inertia Ic about the centre of mass (all in the body frame)."""
    C = skew(c)
    Ic = array(Ic)
    return block(Ic + scale(m, C @ C.T), scale(m, C), scale(m, C.T), scale(m, np.eye(3)))
