"""The exact derivation of the paper's 21 closed forms with the general code:
H(q) from the CRBA, the right-hand sides from the RNEA (bias forces), solved exactly
on the circle c6^2 + s6^2 = 1 (derive/paper/circle.py), split as the generated
``forward_dynamics_split`` splits vdot (the paper's Section 2: velocity-product part
with the joint torque, one part per body's external force).
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from .. import dynamics as dyn
from ..model import Model, build_tree
from .circle import solve_on_circle
from .config import C6, NAMES, S, S6, check_model, paper_model


def state_symbols():
    """The paper's velocities [w; v; qd6] and the external forces (n1, f1), (n6, f6)."""
    v = [S[n] for n in ("wx", "wy", "wz", "vx", "vy", "vz", "qd6")]
    f1 = [S[n] for n in ("n1x", "n1y", "n1z", "f1x", "f1y", "f1z")]
    f6 = [S[n] for n in ("n6x", "n6y", "n6z", "f6x", "f6y", "f6z")]
    return v, f1, f6


def name_parts(vc, e1, e6):
    """The 21 named quantities (in the paper's order) from the three parts of vdot:
    velocity-product part vc, base-force part e1, arm-force part e6."""
    out = {}
    for pre, vec, qdd in (("1c", vc, "qdd_6c"), ("1ext", e1, "qdd_61ext"), ("16ext", e6, "qdd_6ext")):
        for k, ax in enumerate("xyz"):
            out[f"alpha_{pre}_{ax}"] = vec[k]
            out[f"a_{pre}_{ax}"] = vec[3 + k]
        out[qdd] = vec[6]
    return {n: out[n] for n in NAMES}


def _rational(e):
    """e with its floats (model parameters read from the file) as exact rationals."""
    e = sp.sympify(e)
    return e.xreplace({f: sp.Rational(f) for f in e.atoms(sp.Float)})


def derive_closed_forms(model: Model | None = None) -> dict:
    """The 21 quantities from the general derivation, as rational functions of the
    paper's symbols (c6 = cos q6, s6 = sin q6): H(q) from the CRBA and the right-hand
    sides from the RNEA (bias forces), H vdot = [0; tau] - C, split as
    forward_dynamics_split (tau with no fext; each body's fext alone, v = 0, tau = 0).
    Gravity is zero, so the base pose (the quaternion) plays no part."""
    model = model or paper_model()
    check_model(model)
    tree = build_tree(model, symbolic=True)
    q6 = sp.Symbol("q6", real=True)
    q = np.array([0, 0, 0, 1, 0, 0, 0, q6], dtype=object)
    v, f1, f6 = state_symbols()
    z = sp.Integer(0)
    z6, g0, v0 = [z] * 6, [z] * 3, np.array([z] * 7, dtype=object)
    H = dyn.crba(tree, q)
    tau = np.array([z] * 6 + [S["tau6"]], dtype=object)
    cols = [tau - dyn.bias_forces(tree, q, np.array(v, dtype=object), None, g0),
            -dyn.bias_forces(tree, q, v0, np.array(list(f1) + z6, dtype=object), g0),
            -dyn.bias_forces(tree, q, v0, np.array(z6 + list(f6), dtype=object), g0)]
    trig = {sp.cos(q6): C6, sp.sin(q6): S6}
    ex = lambda e: _rational(sp.sympify(e).xreplace(trig))  # noqa: E731
    X = solve_on_circle([[ex(x) for x in row] for row in H],
                        [[ex(c[i]) for c in cols] for i in range(len(H))])
    return name_parts(*(np.array([X[i][j] for i in range(len(X))], dtype=object) for j in range(3)))
