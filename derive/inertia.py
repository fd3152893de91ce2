"""Rotational inertias from geometry — the one place where the paper's missing
inertias are derived (the paper's Table 1 gives only dimensions and masses).

* base: uniform solid box a × b × c (x, y, z);
* wheel: uniform solid cylinder of radius r and width w, axis along y;
* arm: uniform box ε × ε × l (cross-section ε, length l along the arm's x axis).

All inertias are about the centre of mass, in the body frame.  A model file may
override any of them with an explicit ``inertia`` entry.
"""
from __future__ import annotations

import numpy as np


def box(m, sx, sy, sz):
    """Uniform solid box with edges sx, sy, sz along x, y, z."""
    return np.diag(np.array([m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12,
                             m * (sx**2 + sy**2) / 12], dtype=object))


def cylinder(m, radius, length, axis="y"):
    """Uniform solid cylinder; `axis` is the symmetry axis: "x", "y", "z" or a unit
    3-vector (a wheel's joint axis): radial (I - a a^T) + axial a a^T."""
    radial = m * (3 * radius**2 + length**2) / 12
    axial = m * radius**2 / 2
    if not isinstance(axis, str):
        a = [float(x) for x in axis]
        k = [i for i in range(3) if a[i] != 0]
        if len(k) != 1:
            return np.array([[radial * ((i == j) - a[i] * a[j]) + axial * a[i] * a[j] for j in range(3)]
                             for i in range(3)], dtype=object)
        axis = "xyz"[k[0]]
    d = [radial, radial, radial]
    d["xyz".index(axis)] = axial
    return np.diag(np.array(d, dtype=object))


def rod_box(m, eps, length):
    """The arm: uniform box ε × ε × length with its long edge along x."""
    return box(m, length, eps, eps)


def full_from_components(ixx, iyy, izz, ixy=0, ixz=0, iyz=0):
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=object)


def physical_problem(I: np.ndarray, idealised: bool = False) -> str | None:
    """Why a numeric 3x3 rotational inertia is not physical, or None.

    A physical inertia is symmetric positive definite and its principal moments
    satisfy the triangle inequality I1 + I2 >= I3.  An idealised body (a point
    mass, a thin rod) may be positive semi-definite and sit on the triangle's
    boundary, but is still checked for symmetry and non-negative moments.
    """
    I = np.asarray(I, dtype=float)
    if not np.all(np.isfinite(I)):
        return "is not finite"
    if not np.allclose(I, I.T, rtol=0, atol=1e-12 * max(1.0, np.abs(I).max())):
        return "is not symmetric"
    p = np.linalg.eigvalsh(I)
    tol = 1e-12 * max(1.0, p.max())
    if idealised:
        if p.min() < -tol:
            return f"has a negative principal moment {p.min():.6g}"
        return None
    if p.min() <= tol:
        return f"is not positive definite (principal moments {', '.join(f'{x:.6g}' for x in p)})"
    if p[0] + p[1] < p[2] * (1 - 1e-12):
        return (f"violates the triangle inequality (I1 + I2 = {p[0] + p[1]:.6g} < I3 = {p[2]:.6g}); "
                "mark the body idealised = true if this is intended")
    return None
