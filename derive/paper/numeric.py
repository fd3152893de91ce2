"""The numeric side of the check: random points in the paper's symbols, the 21
quantities evaluated there by the general numeric code (the articulated-body
algorithm on floats, independent of the exact derivation) and the relative RMS
error that the report prints.
"""
from __future__ import annotations

import numpy as np

from .. import dynamics as dyn
from ..model import Model, build_tree
from .closed_forms import name_parts
from .config import NAMES


def _aba_split(tree, q, v, tau, f1, f6, zero):
    """The paper's split, as derive/emit/functions.py's forward_dynamics_split:
    vdot_c with tau and no fext; one part per body's fext (v = 0, tau = 0, g = 0).
    Gravity is zero, so the base pose (the quaternion) plays no part."""
    z6, g0 = [zero] * 6, [zero] * 3
    vc = dyn.aba(tree, q, np.array(v, dtype=object), np.array(tau, dtype=object),
                 np.array(z6 + z6, dtype=object), g0)
    v0, t0 = np.array([zero] * 7, dtype=object), np.array([zero], dtype=object)
    e1 = dyn.aba(tree, q, v0, t0, np.array(list(f1) + z6, dtype=object), g0)
    e6 = dyn.aba(tree, q, v0, t0, np.array(z6 + list(f6), dtype=object), g0)
    return name_parts(vc, e1, e6)


def random_points(n: int, seed: int) -> dict:
    """Symbol name -> array of n values: positive masses and lengths, base inertias of a
    solid box (so they satisfy the triangle inequality), c6, s6 of a random angle, and
    normal velocities, torque and forces.  The foreign symbols of the printed text (tau1,
    c1, s1, l1, w1, qd1z) are independent variables: 'as printed' means literally."""
    rng = np.random.default_rng(seed)
    p = {}
    p["m1"], p["m6"], p["l6"] = (rng.uniform(0.5, 2.0, n) for _ in range(3))
    a, b, c = (rng.uniform(0.5, 2.0, n) for _ in range(3))
    p["Ix1"], p["Iy1"], p["Iz1"] = (p["m1"] * (b * b + c * c) / 12, p["m1"] * (a * a + c * c) / 12,
                                    p["m1"] * (a * a + b * b) / 12)
    p["Iy6"] = rng.uniform(0.05, 1.0, n)
    t6, t1 = rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n)
    p["c6"], p["s6"], p["c1"], p["s1"] = np.cos(t6), np.sin(t6), np.cos(t1), np.sin(t1)
    p["l1"] = rng.uniform(0.5, 2.0, n)
    for name in ("wx", "wy", "wz", "vx", "vy", "vz", "qd6", "tau1", "tau6", "w1", "qd1z",
                 "n6x", "n6y", "n6z", "f6x", "f6y", "f6z", "n1x", "n1y", "n1z", "f1x", "f1y", "f1z"):
        p[name] = rng.normal(size=n)
    p["_q6"] = t6
    return p


PARAMS = ("m1", "m6", "l6", "Ix1", "Iy1", "Iz1", "Iy6")


def derive_numeric(model: Model, pts: dict) -> dict:
    """The 21 quantities evaluated by the numeric general code (ABA on floats) at the
    points: independent of the symbolic simplification."""
    n = len(pts["m1"])
    out = {name: np.empty(n) for name in NAMES}
    for i in range(n):
        tree = build_tree(model, values={k: pts[k][i] for k in PARAMS if any(
            s.name == k for s in model.parameters)})
        q = np.array([0, 0, 0, 1, 0, 0, 0, pts["_q6"][i]], dtype=float)
        get = lambda names: [float(pts[k][i]) for k in names]  # noqa: E731
        parts = _aba_split(tree, q, get(("wx", "wy", "wz", "vx", "vy", "vz", "qd6")), get(("tau6",)),
                           get(("n1x", "n1y", "n1z", "f1x", "f1y", "f1z")),
                           get(("n6x", "n6y", "n6z", "f6x", "f6y", "f6z")), 0.0)
        for name in NAMES:
            out[name][i] = float(parts[name])
    return out


def rel_error(values, ref) -> float:
    """RMS(values - ref) / RMS(ref) over the points; the absolute RMS when ref vanishes
    (round-off only: the inputs are of order 1)."""
    err = float(np.sqrt(np.mean((np.asarray(values, dtype=float) - ref) ** 2)))
    scale = float(np.sqrt(np.mean(np.asarray(ref) ** 2)))
    return err / scale if scale > 1e-9 else err


def significant(x, digits=6):
    """x rounded to `digits` significant digits (None stays None): the figures stored."""
    return None if x is None else float(f"{x:.{digits}g}")
