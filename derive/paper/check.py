"""The check against the paper: derive the paper's 21 closed forms with the general
code and compare them with the printed ones (derive/paper/printed.py).

1. The printed formulas describe a simplified machine.  Its assumptions, read off
   the formulas (ASSUMPTIONS), are expressed as a configuration of the general
   model: models/paper_closed_forms.toml.  The arm-angle convention is chosen by
   trying every candidate (``convention_scores``).
2. ``derive_closed_forms`` runs the general derivation on that configuration
   (``build_tree(model, symbolic=True)``, H from ``dynamics.crba``, right-hand sides
   from ``dynamics.bias_forces``, solved exactly by ``solve_on_circle``), split as
   the generated ``forward_dynamics_split`` splits vdot.  ``derive_numeric``
   evaluates the same split with ``dynamics.aba`` on floats; the two must agree.
3. Each printed formula is compared with its derivation: exact symbolic equality
   on the circle c6² + s6² = 1 (``equal_on_circle``), and the RMS relative error
   over random points.
4. Where they differ, ``find_correction`` searches the smallest edit of the
   printed text (as printed, term by term) that makes it exact: first the
   notation fixes that every symbol foreign to the model needs (tau1, c1, s1, l1,
   w1, qd1z -> a model symbol), then up to MAX_EDITS edits of the formula itself
   (change a coefficient, replace a factor, drop a term, insert a variant of a
   term).  Candidates are screened numerically, the winner is confirmed
   symbolically.  Nothing is ever fitted: the derivation does not know the
   printed formulas, and a correction counts only when it makes the printed
   formula *identical* to the derivation.

API: ASSUMPTIONS, run_check(), report_files(model), print_table().
"""
from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp
from sympy.polys.rings import ring

from .. import dynamics as dyn
from ..model import GENERATED, ROOT, Model, build_tree, load_model
from . import printed

PAPER_MODEL = ROOT / "models" / "paper_closed_forms.toml"
NAMES = tuple(printed.PRINTED)
S = printed.SYMBOLS
C6, S6 = S["c6"], S["s6"]
MAX_EDITS = 2          # edits of a formula (besides notation fixes) for "corrected"
N_POINTS = 200         # random points for the RMS errors
N_SCREEN = 6           # random points for screening correction candidates
SEED_POINTS, SEED_SCREEN, SEED_CONVENTION = 20240601, 20240602, 20240603

ASSUMPTIONS = [
    "Only the base (body 1) and the arm (body 6) are modelled; the wheels (bodies 2-5) are "
    "left out (equivalently: massless). Evidence: the only parameters in the 21 formulas are "
    "m1, Ix1, Iy1, Iz1, m6, Iy6 and l6; no wheel mass m2..m5, radius r, width w or wheel "
    "location d, e, f appears.",
    "The origin of the base frame F1 is the base's centre of mass and the base's rotational "
    "inertia is diagonal there, diag(Ix1, Iy1, Iz1). Evidence: no products of inertia and no "
    "base dimensions a, b, c appear, and a pure moment on the base about y1 gives "
    "alpha_1ext_y = n1y/Iy1 with no linear acceleration.",
    "The arm joint axis is parallel to y1 and passes through the origin of F1 (the base's "
    "centre of mass): no joint-location parameter (h, nor any length but l6) appears, and "
    "alpha_1c_y = ((Iz1 - Ix1) wx wz - tau)/Iy1 is the base's own Euler equation plus the "
    "joint reaction torque, which holds only if the joint force passes through the base's "
    "centre of mass.",
    "The arm's centre of mass lies on the arm at l6/2 from the joint: every arm-dependent "
    "denominator contains D = 4 Iy6 (m1 + m6) + m1 m6 l6^2 = 4 (m1 + m6) (Iy6 + m6 (l6/2)^2 "
    "- m6^2 (l6/2)^2/(m1 + m6)), the arm's pitch inertia about the joint for a centre of mass "
    "at l6/2, reduced by the base's recoil; the planar linear denominators are "
    "(m1 + m6) D.",
    "The arm is a thin rod: its rotational inertia about its centre of mass is Iy6 about the "
    "joint axis only (Ix6 = Iz6 = 0). Evidence: Ix6 and Iz6 never appear, and the roll/yaw "
    "denominator 4 Ix1 Iz1 (m1 + m6) + m1 m6 l6^2 (Ix1 c6^2 + Iz1 s6^2) (alpha_1c_x, "
    "alpha_1c_z, a_1c_y, the alpha_1ext and alpha_1/6ext formulas) is 4 (m1 + m6) times the "
    "determinant of the roll/yaw inertia of the base plus a point mass m1 m6/(m1 + m6) at "
    "l6/2 along the arm, without Iy6 or any other arm inertia.",
    "The arm angle q6 is zero with the arm along +x1 and grows by a right-hand rotation about "
    "+y1 (the tip moves towards -z1), as in models/cat262c.toml. Evidence: with n6y = 0 the "
    "printed a_1/6ext and alpha_1/6ext are exactly a_1ext and alpha_1ext with f1 = R f6, "
    "n1 = R n6, R = [[c6, 0, s6], [0, 1, 0], [-s6, 0, c6]] (arm coordinates into F1 for that "
    "rotation), and of all candidate conventions (arm along +-x or +-z at q6 = 0, rotation "
    "about +y1 or -y1) this one makes the most printed formulas exact (see the convention "
    "note).",
    "The external forces are spatial forces on each body in the body's own frame about its "
    "origin: (n1, f1) on the base at F1's origin, (n6, f6) on the arm at the joint, in arm "
    "coordinates. Evidence: the identity above (a force on the arm at the joint acts like the "
    "same force on the base there), and no lever arm other than the arm's l6/2 appears.",
    "There is no gravity: no g appears in any formula (gravity = [0, 0, 0]).",
    "Velocities are those of the base in F1, v = [wx, wy, wz; vx, vy, vz], and a_1 is the "
    "spatial acceleration of the base (dv/dt in F1), not the classical acceleration of its "
    "origin. Evidence: a_1c contains the -w x v terms, e.g. a_1c_x -> -(wy vz - wz vy) for "
    "m6 -> 0.",
    "The paper's split is the split of forward_dynamics_split: the 'velocity-product' parts "
    "(subscript c) are the accelerations with the joint torque and no external force, each "
    "'ext' part the acceleration due to one body's external force alone (zero velocity, zero "
    "torque). Evidence: the c formulas contain no n, f; the ext formulas are linear in n, f "
    "with no velocities; the c formulas contain the arm torque tau6 (printed partly as tau1: "
    "-tau1/Iy1 in alpha_1c_y is the joint's reaction on the base, and in a_1c_x, a_1c_z tau1 "
    "has exactly the coefficient n6y has in a_1/6ext_x, a_1/6ext_z).",
    "Contact plays no part: the formulas contain no contact law (contact forces enter only "
    "through the external forces n, f). The [contact] table of the model file carries the "
    "CAT constants only because the model loader requires one; no contact points are "
    "declared.",
]

# symbols of the printed formulas that are not variables of the model, and what
# each may stand for (in order of preference)
NOTATION = {
    "tau1": ("tau6",),
    "c1": ("c6",),
    "s1": ("s6",),
    "l1": ("l6",),
    "w1": ("wx", "wy", "wz"),
    "qd1z": ("qd6", "wx", "wy", "wz"),
}
# a factor may be replaced by another symbol of its class
CLASSES = (
    ("wx", "wy", "wz", "qd6"), ("vx", "vy", "vz"), ("c6", "s6"), ("m1", "m6"),
    ("Ix1", "Iy1", "Iz1", "Iy6"), ("n1x", "n1y", "n1z"), ("f1x", "f1y", "f1z"),
    ("n6x", "n6y", "n6z"), ("f6x", "f6y", "f6z"),
)
ALTERNATIVES = {s: tuple(x for x in cls if x != s) for cls in CLASSES for s in cls}
COEFFICIENTS = (1, 2, 4, 8, 16)


# ============================================================================ the model
def paper_model() -> Model:
    return load_model(PAPER_MODEL)


def _state_symbols():
    v = [S[n] for n in ("wx", "wy", "wz", "vx", "vy", "vz", "qd6")]
    f1 = [S[n] for n in ("n1x", "n1y", "n1z", "f1x", "f1y", "f1z")]
    f6 = [S[n] for n in ("n6x", "n6y", "n6z", "f6x", "f6y", "f6z")]
    return v, f1, f6


def _split(tree, q, v, tau, f1, f6, zero):
    """The paper's split, as derive/emit/functions.py's forward_dynamics_split:
    vdot_c with tau and no fext; one part per body's fext (v = 0, tau = 0, g = 0).
    Gravity is zero, so the base pose (the quaternion) plays no part."""
    z6, g0 = [zero] * 6, [zero] * 3
    vc = dyn.aba(tree, q, np.array(v, dtype=object), np.array(tau, dtype=object),
                 np.array(z6 + z6, dtype=object), g0)
    v0, t0 = np.array([zero] * 7, dtype=object), np.array([zero], dtype=object)
    e1 = dyn.aba(tree, q, v0, t0, np.array(list(f1) + z6, dtype=object), g0)
    e6 = dyn.aba(tree, q, v0, t0, np.array(z6 + list(f6), dtype=object), g0)
    return _name_parts(vc, e1, e6)


def _name_parts(vc, e1, e6):
    out = {}
    for pre, vec, qdd in (("1c", vc, "qdd_6c"), ("1ext", e1, "qdd_61ext"), ("16ext", e6, "qdd_6ext")):
        for k, ax in enumerate("xyz"):
            out[f"alpha_{pre}_{ax}"] = vec[k]
            out[f"a_{pre}_{ax}"] = vec[3 + k]
        out[qdd] = vec[6]
    return {n: out[n] for n in NAMES}


def _check_model(model: Model):
    if [b.name for b in model.bodies] != ["base", "arm"] or model.nv != 7:
        raise ValueError(f"{model.path}: expected two bodies, base and arm (one joint)")


def _rational(e):
    e = sp.sympify(e)
    return e.xreplace({f: sp.Rational(f) for f in e.atoms(sp.Float)})


def reduce_circle(e):
    """A polynomial in s6 reduced modulo s6^2 + c6^2 - 1 (degree <= 1 in s6)."""
    e = sp.expand(e)
    if not e.has(S6):
        return e
    out = 0
    for (k,), coeff in sp.Poly(e, S6).terms():
        out += coeff * S6 ** (k % 2) * (1 - C6 ** 2) ** (k // 2)
    return sp.expand(out)


def derive_closed_forms(model: Model | None = None) -> dict:
    """The 21 quantities from the general derivation, as rational functions of the
    paper's symbols (c6 = cos q6, s6 = sin q6): H(q) from the CRBA and the right-hand
    sides from the RNEA (bias forces), H vdot = [0; tau] - C, split as
    forward_dynamics_split (tau with no fext; each body's fext alone, v = 0, tau = 0).
    Gravity is zero, so the base pose (the quaternion) plays no part."""
    model = model or paper_model()
    _check_model(model)
    tree = build_tree(model, symbolic=True)
    q6 = sp.Symbol("q6", real=True)
    q = np.array([0, 0, 0, 1, 0, 0, 0, q6], dtype=object)
    v, f1, f6 = _state_symbols()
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
    return _name_parts(*(np.array([X[i][j] for i in range(len(X))], dtype=object) for j in range(3)))


def solve_on_circle(A, B):
    """X = A^-1 B for a symmetric positive-definite A with polynomial entries in c6, s6
    and other symbols, exactly, as rational functions valid on c6^2 + s6^2 = 1.

    Sparse polynomial arithmetic: entries reduced modulo s6^2 + c6^2 - 1, A split into
    its independent diagonal blocks (the connected components of its non-zero
    pattern), each block solved by fraction-free (Bareiss) elimination, each result
    cancelled to lowest terms."""
    gens = {s for row in A + B for e in row for s in e.free_symbols} - {S6, C6}
    R, *_ = ring([S6, C6] + sorted(gens, key=str), sp.QQ)
    circle = R(S6 ** 2 + C6 ** 2 - 1)
    conv = lambda e: R.from_expr(sp.expand(e)).rem([circle]) if e != 0 else R(0)  # noqa: E731
    A = [[conv(e) for e in row] for row in A]
    B = [[conv(e) for e in row] for row in B]
    n, m = len(A), len(B[0])
    X = [[None] * m for _ in range(n)]
    todo = set(range(n))
    while todo:
        block, stack = set(), [min(todo)]
        while stack:
            i = stack.pop()
            if i not in block:
                block.add(i)
                stack.extend(j for j in range(n) if A[i][j] != 0 and j not in block)
        todo -= block
        idx = sorted(block)
        nums, det = _bareiss([[A[i][j] for j in idx] for i in idx], [B[i] for i in idx], R)
        det = det.rem([circle])
        for k, i in enumerate(idx):
            for c in range(m):
                p, d = nums[k][c].rem([circle]).cancel(det)
                X[i][c] = p.as_expr() / d.as_expr()
    return X


def _bareiss(A, B, R):
    """Fraction-free elimination: (numerators N, denominator det) with A^-1 B = N / det."""
    k = len(A)
    M = [list(A[i]) + list(B[i]) for i in range(k)]
    prev = R(1)
    for p in range(k):
        if M[p][p] == 0:
            r = next((r for r in range(p + 1, k) if M[r][p] != 0), None)
            if r is None:
                raise ValueError("singular mass matrix")
            M[p], M[r] = M[r], M[p]
        for i in range(p + 1, k):
            for j in range(p + 1, len(M[i])):
                M[i][j] = (M[i][j] * M[p][p] - M[i][p] * M[p][j]).exquo(prev)
            M[i][p] = R(0)
        prev = M[p][p]
    det = M[k - 1][k - 1]
    N = [[None] * len(B[0]) for _ in range(k)]
    for c in range(len(B[0])):
        for i in range(k - 1, -1, -1):
            acc = M[i][k + c] * det
            for j in range(i + 1, k):
                acc -= M[i][j] * N[j][c]
            N[i][c] = acc.exquo(M[i][i])
    return N, det


def equal_on_circle(a, b) -> bool:
    """Exact equality of two rational functions given c6^2 + s6^2 = 1."""
    na, da = sp.fraction(sp.together(sp.sympify(a)))
    nb, db = sp.fraction(sp.together(sp.sympify(b)))
    return reduce_circle(na * db - nb * da) == 0


# ====================================================================== random points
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
        parts = _split(tree, q, get(("wx", "wy", "wz", "vx", "vy", "vz", "qd6")), get(("tau6",)),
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


def _sig(x, digits=6):
    return None if x is None else float(f"{x:.{digits}g}")


# ============================================================ the printed text, literally
@dataclass(frozen=True)
class Sum:
    terms: tuple


@dataclass(frozen=True)
class Term:
    coef: sp.Rational
    factors: tuple          # ((atom, power), ...) in printed order; atom: symbol name or Sum


def parse_literal(text: str) -> Sum:
    """The printed string as a tree of sums and products, term by term as printed (no
    like terms combined, nothing cancelled)."""
    return _sum(ast.parse(text, mode="eval").body)


def _sum(node) -> Sum:
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub)):
        right = _sum(node.right).terms
        if isinstance(node.op, ast.Sub):
            right = tuple(_scale(t, -1) for t in right)
        return Sum(_sum(node.left).terms + right)
    return Sum((_term(node),))


def _scale(t: Term, k) -> Term:
    return Term(t.coef * k, t.factors)


def _term(node) -> Term:
    if isinstance(node, ast.Constant) and isinstance(node.value, int):
        return Term(sp.Integer(node.value), ())
    if isinstance(node, ast.Name):
        if node.id not in S:
            raise ValueError(f"unknown symbol {node.id!r}")
        return Term(sp.Integer(1), ((node.id, 1),))
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        t = _term(node.operand)
        return _scale(t, -1) if isinstance(node.op, ast.USub) else t
    if isinstance(node, ast.BinOp):
        if isinstance(node.op, (ast.Add, ast.Sub)):
            return Term(sp.Integer(1), ((_sum(node), 1),))
        a = _term(node.left)
        if isinstance(node.op, ast.Mult):
            b = _term(node.right)
            return Term(a.coef * b.coef, a.factors + b.factors)
        if isinstance(node.op, ast.Div):
            b = _term(node.right)
            return Term(a.coef / b.coef, a.factors + tuple((x, -p) for x, p in b.factors))
        if isinstance(node.op, ast.Pow) and isinstance(node.right, ast.Constant):
            k = node.right.value
            if not a.factors:
                return Term(a.coef ** k, ())
            if a.coef == 1 and len(a.factors) == 1:
                return Term(a.coef, ((a.factors[0][0], a.factors[0][1] * k),))
    raise ValueError(f"unsupported construct in a printed formula: {ast.dump(node)[:60]}")


def evaluate(node, env, exact=False):
    """Value of a Sum/Term: sympy (exact=True, env: name -> Symbol) or numpy (env: name -> array)."""
    if isinstance(node, Sum):
        return sum((evaluate(t, env, exact) for t in node.terms), sp.Integer(0) if exact else 0.0)
    val = node.coef if exact else float(node.coef)
    for atom, p in node.factors:
        val = val * (evaluate(atom, env, exact) if isinstance(atom, Sum) else env[atom]) ** p
    return val


def symbols_of(node) -> set:
    if isinstance(node, Sum):
        return set().union(*(symbols_of(t) for t in node.terms)) if node.terms else set()
    return set().union(*((symbols_of(a) if isinstance(a, Sum) else {a}) for a, _ in node.factors)) \
        if node.factors else set()


def rename(node, mapping: dict):
    if isinstance(node, Sum):
        return Sum(tuple(rename(t, mapping) for t in node.terms))
    return Term(node.coef, tuple((rename(a, mapping) if isinstance(a, Sum) else mapping.get(a, a), p)
                                 for a, p in node.factors))


def _factor_str(atom, p):
    base = f"({sum_str(atom)})" if isinstance(atom, Sum) else atom
    return base if p == 1 else f"{base}**{p}"


def term_str(t: Term) -> str:
    c = t.coef
    sign, c = ("-" if c < 0 else ""), abs(c)
    num = [_factor_str(a, p) for a, p in t.factors if p > 0]
    den = [_factor_str(a, -p) for a, p in t.factors if p < 0]
    if c.p != 1 or not num:
        num.insert(0, str(c.p))
    if c.q != 1:
        den.insert(0, str(c.q))
    s = "*".join(num)
    if den:
        s += "/" + (den[0] if len(den) == 1 else "(" + "*".join(den) + ")")
    return sign + s


def sum_str(s: Sum) -> str:
    out = ""
    for i, t in enumerate(s.terms):
        ts = term_str(t)
        if i == 0:
            out = ts
        else:
            out += " - " + ts[1:] if ts.startswith("-") else " + " + ts
    return out or "0"


# ================================================================ edits of the printed text
def _nodes(root: Sum, path=()):
    """(path, Sum) for every sum in the tree; a path is ((term, factor), ...)."""
    yield path, root
    for ti, t in enumerate(root.terms):
        for fi, (a, _) in enumerate(t.factors):
            if isinstance(a, Sum):
                yield from _nodes(a, path + ((ti, fi),))


def _get(root: Sum, path) -> Sum:
    for ti, fi in path:
        root = root.terms[ti].factors[fi][0]
    return root


def _put(root: Sum, path, new: Sum) -> Sum:
    if not path:
        return new
    (ti, fi), rest = path[0], path[1:]
    t = root.terms[ti]
    a, p = t.factors[fi]
    factors = t.factors[:fi] + ((_put(a, rest, new), p),) + t.factors[fi + 1:]
    return Sum(root.terms[:ti] + (Term(t.coef, factors),) + root.terms[ti + 1:])


def _role(root: Sum, path) -> str:
    if not path:
        return "formula"
    ti, fi = path[0]
    role = "numerator" if root.terms[ti].factors[fi][1] > 0 else "denominator"
    return role if len(path) == 1 else role + " factor"


def _replaced(t: Term, fi: int, new: str, whole: bool) -> Term:
    """t with factor fi (a symbol) replaced by `new`: the whole power, or one unit of it."""
    a, p = t.factors[fi]
    if whole or p == 1:
        return Term(t.coef, t.factors[:fi] + ((new, p),) + t.factors[fi + 1:])
    return Term(t.coef, t.factors[:fi] + ((a, p - 1),) + t.factors[fi + 1:] + ((new, 1),))


@dataclass(frozen=True)
class Edit:
    path: tuple
    term: int            # index of the term in the sum at path (as printed)
    kind: str            # "coef", "drop", "replace", "insert"
    arg: tuple = ()      # coef: (new,); replace/insert: (factor index, new symbol, whole)

    @property
    def modifies(self) -> bool:
        return self.kind != "insert"

    def new_term(self, t: Term) -> Term | None:
        if self.kind == "coef":
            return Term(self.arg[0], t.factors)
        if self.kind == "drop":
            return None
        return _replaced(t, *self.arg)


def candidate_edits(root: Sum, path) -> list:
    out = []
    node = _get(root, path)
    for ti, t in enumerate(node.terms):
        k = t.coef
        coefs = [-k, 2 * k, k / 2] + [sp.sign(k) * m * (1 if k.q == 1 else sp.Rational(1, k.q))
                                      for m in COEFFICIENTS]
        seen = {k}
        for c in coefs:
            if c not in seen and c != 0:
                seen.add(c)
                out.append(Edit(path, ti, "coef", (c,)))
        out.append(Edit(path, ti, "drop"))
        for kind in ("replace", "insert"):
            for fi, (a, p) in enumerate(t.factors):
                if isinstance(a, Sum) or p < 1:
                    continue
                for b in ALTERNATIVES.get(a, ()):
                    out.append(Edit(path, ti, kind, (fi, b, True)))
                    if p > 1:
                        out.append(Edit(path, ti, kind, (fi, b, False)))
    return out


def apply_edits(root: Sum, edits) -> Sum:
    """Apply edits (each refers to the printed term indices of its sum), deepest sums first."""
    by_path = {}
    for e in edits:
        by_path.setdefault(e.path, []).append(e)
    for path in sorted(by_path, key=len, reverse=True):
        node = _get(root, path)
        terms = []
        for ti, t in enumerate(node.terms):
            es = [e for e in by_path[path] if e.term == ti]
            mods = [e for e in es if e.modifies]
            if len(mods) > 1:
                raise ValueError("two edits of one term")
            new = mods[0].new_term(t) if mods else t
            if new is not None:
                terms.append(new)
            terms.extend(e.new_term(t) for e in es if not e.modifies)
        root = _put(root, path, Sum(tuple(terms)))
    return root


def describe(root: Sum, e: Edit, literal: Sum | None = None) -> str:
    """One edit in words; `literal` is the formula before the notation fixes."""
    node = _get(root, e.path)
    t = node.terms[e.term]
    shown = term_str(t)
    if literal is not None and term_str(_get(literal, e.path).terms[e.term]) != shown:
        shown += " after the notation fixes"
    role = _role(root, e.path)
    same = [i for i, x in enumerate(node.terms) if x == t]
    where = f"{role} term {e.term + 1} '{shown}'" if "after" not in shown else \
        f"{role} term {e.term + 1} ('{term_str(t)}' after the notation fixes)"
    if len(same) > 1:
        where += f" ({_ordinal(same.index(e.term) + 1)} of {len(same)} identical)"
    if role == "formula" and len(node.terms) == 1 and e.kind == "coef":
        return f"overall factor {t.coef} -> {e.arg[0]}"
    if e.kind == "coef":
        return f"{where}: coefficient {t.coef} -> {e.arg[0]}"
    if e.kind == "drop":
        return f"{where} dropped"
    new = term_str(e.new_term(t))
    if e.kind == "replace":
        return f"{where} -> '{new}'"
    return f"{role}: insert '{new}' (a variant of {where.split(' ', 1)[1]})"


def _ordinal(k):
    return {1: "1st", 2: "2nd", 3: "3rd"}.get(k, f"{k}th")


# ==================================================================== correction search
def _ones(env):
    return np.ones_like(env["m1"])


def _values(node: Sum, env):
    """Term values, shape (terms, points)."""
    return np.array([evaluate(t, env) * _ones(env) for t in node.terms]).reshape(len(node.terms), -1)


def _required(root: Sum, path, target, env):
    """The value the sum at `path` must take for the whole formula to equal `target`
    (only through factors with power +-1), or None."""
    need = target
    node = root
    with np.errstate(all="ignore"):
        for ti, fi in path:
            vals = _values(node, env)
            tval = vals[ti]
            tneed = need - (vals.sum(axis=0) - tval)
            atom, p = node.terms[ti].factors[fi]
            aval = evaluate(atom, env)
            rest = tval / aval ** p
            x = tneed / rest
            if p == 1:
                need = x
            elif p == -1:
                need = 1 / x
            else:
                return None
            node = atom
    return need if np.all(np.isfinite(need)) else None


class _Node:
    """Screening data for one sum: its candidate edits and their value changes."""

    def __init__(self, root: Sum, path, env):
        self.path = path
        self.node = _get(root, path)
        self.edits = candidate_edits(root, path)
        vals = _values(self.node, env)
        self.scale = np.abs(vals).sum(axis=0) if len(vals) else 0 * _ones(env)
        self.current = vals.sum(axis=0) if len(vals) else 0 * _ones(env)
        rows = []
        for e in self.edits:
            t = self.node.terms[e.term]
            new = e.new_term(t)
            nv = evaluate(new, env) * _ones(env) if new is not None else 0 * _ones(env)
            rows.append(nv - vals[e.term] if e.modifies else nv)
        self.delta = np.array(rows).reshape(len(self.edits), len(_ones(env)))


def _close(a, b, scale, tol=1e-7):
    """a == b up to tol relative to the magnitudes involved (inputs are of order 1, so
    an absolute 1e-12 covers the round-off of quantities that vanish)."""
    return np.all(np.abs(a - b) <= tol * (scale + np.abs(b)) + 1e-12, axis=-1)


def _singles(nd: _Node, need):
    if need is None or not len(nd.edits):
        return []
    hit = _close(nd.delta, need - nd.current, nd.scale)
    return [(nd.edits[i],) for i in np.nonzero(hit)[0]]


def _pairs_same(nd: _Node, need):
    if need is None or len(nd.edits) < 2:
        return []
    want = need - nd.current
    d0 = nd.delta[:, 0]
    order = np.argsort(d0, kind="stable")
    s0 = d0[order]
    tol0 = 1e-7 * (nd.scale[0] + abs(want[0]) + 1e-30) * 2
    tg = want[0] - d0
    lo = np.searchsorted(s0, tg - tol0, "left")
    hi = np.searchsorted(s0, tg + tol0, "right")
    out = []
    for i in np.nonzero(hi > lo)[0]:
        for j in order[lo[i]:hi[i]]:
            if j <= i:
                continue
            a, b = nd.edits[i], nd.edits[j]
            if a.term == b.term and a.modifies and b.modifies:
                continue
            if _close(nd.delta[i] + nd.delta[j], want, nd.scale):
                out.append((a, b))
    return sorted(out, key=lambda ab: (nd.edits.index(ab[0]), nd.edits.index(ab[1])))


def _screen(root: Sum, target, env, n_edits: int) -> list:
    """Edit tuples (of length n_edits) whose result matches target at the screening points."""
    if n_edits == 0:
        return [()] if np.all(_close(evaluate(root, env) * np.ones_like(target), target, np.abs(target))) else []
    nodes = [_Node(root, path, env) for path, _ in _nodes(root)]
    need = {nd.path: _required(root, nd.path, target, env) for nd in nodes}
    if n_edits == 1:
        return [m for nd in nodes for m in _singles(nd, need[nd.path])]
    out = [m for nd in nodes for m in _pairs_same(nd, need[nd.path])]
    # one edit in a small sum, one in another sum
    for a in nodes:
        if len(a.edits) > 400:
            continue
        for e in a.edits:
            r1 = apply_edits(root, [e])
            for b in nodes:
                path = b.path if b is not a else None
                if path is not None and path[:len(a.path)] == a.path and len(path) > len(a.path):
                    path = _shifted(path, len(a.path), e)       # b inside a: indices may move
                if path is None:
                    continue
                nb = _Node(r1, path, env) if a.path[:len(path)] == path else b
                for (f,) in _singles(nb, _required(r1, path, target, env)):
                    out.append((e, dataclasses.replace(f, path=b.path)))
    return out


def _shifted(path, depth, e: Edit):
    """path (below the sum edited by e, at `depth`) after e dropped or inserted a term."""
    ti, fi = path[depth]
    if e.kind == "drop":
        if ti == e.term:
            return None
        ti -= ti > e.term
    elif e.kind == "insert":
        ti += ti > e.term
    return path[:depth] + ((ti, fi),) + path[depth + 1:]


def notation_choices(root: Sum):
    foreign = [s for s in NOTATION if s in symbols_of(root)]
    for combo in itertools.product(*(NOTATION[s] for s in foreign)):
        yield dict(zip(foreign, combo))


def find_correction(text: str, derived, target, env, max_edits: int = MAX_EDITS):
    """Smallest correction of the printed `text` that makes it equal to `derived`:
    (notation mapping, edits, corrected Sum) or None.  Minimises the number of edits,
    then prefers the notation choices and edits in their listed order."""
    literal = parse_literal(text)
    for n_edits in range(max_edits + 1):
        for mapping in notation_choices(literal):
            root = rename(literal, mapping)
            tried = 0
            for edits in _screen(root, target, env, n_edits):
                fixed = apply_edits(root, edits)
                if equal_on_circle(evaluate(fixed, S, exact=True), derived):
                    return mapping, edits, root, fixed
                tried += 1
                if tried >= 20:
                    break
    return None


def correction_text(mapping: dict, edits, root: Sum, literal: Sum | None = None) -> str | None:
    parts = [f"{a} -> {b} (notation)" for a, b in mapping.items()]
    parts += [describe(root, e, literal) for e in edits]
    return "; ".join(parts) if parts else None


# ========================================================= diagnoses of formulas not reproduced
def _qdd_6c_form(M, k):
    """q̈6c written with the total mass M and k times the base's reaction tau6/Iy1."""
    m1, m6, l6, Ix1, Iy1, Iz1, Iy6, wx, wz, tau6 = (
        S[n] for n in ("m1", "m6", "l6", "Ix1", "Iy1", "Iz1", "Iy6", "wx", "wz", "tau6"))
    D = 4 * Iy6 * M + m1 * m6 * l6 ** 2
    vel = (Ix1 - Iz1) * wx * wz * D + Iy1 * l6 ** 2 * m1 * m6 * (
        (C6 ** 2 - S6 ** 2) * wx * wz + C6 * S6 * (wx ** 2 - wz ** 2))
    return (vel + tau6 * (4 * Iy1 * M + k * D)) / (Iy1 * D)


# name -> (statement, [(expression the derivation must equal, expression the printed formula
# after its notation fixes must equal)]): shown only when every identity holds symbolically
DIAGNOSES = {
    "qdd_6c": ("The printed formula (after the notation fixes) is the derived one with the total "
               "mass m1 + m6 replaced by m1 + 2 m6 wherever it enters and the base's reaction term "
               "tau6/Iy1 doubled: derived = F(m1 + m6, 1), printed = F(m1 + 2 m6, 2) with F(M, k) "
               "= ((Ix1 - Iz1) wx wz D + Iy1 l6^2 m1 m6 ((c6^2 - s6^2) wx wz + c6 s6 (wx^2 - wz^2)) "
               "+ tau6 (4 Iy1 M + k D)) / (Iy1 D), D = 4 Iy6 M + m1 m6 l6^2. A systematic error, "
               "not a misprint.",
               lambda: (_qdd_6c_form(S["m1"] + S["m6"], 1), _qdd_6c_form(S["m1"] + 2 * S["m6"], 2))),
}


def _diagnosis(name, derived, literal: Sum):
    if name not in DIAGNOSES:
        return None
    text, build = DIAGNOSES[name]
    want_derived, want_printed = build()
    notated = evaluate(rename(literal, next(notation_choices(literal))), S, exact=True)
    ok = equal_on_circle(derived, want_derived) and equal_on_circle(notated, want_printed)
    return text if ok else None


# ======================================================================= conventions
CONVENTIONS = (
    # (label, fixed rotation of the arm's joint frame, com)
    ("arm along +x1 at q6 = 0, rotation about +y1", (), ("l6/2", 0, 0)),
    ("arm along -x1 at q6 = 0, rotation about +y1", (), ("-l6/2", 0, 0)),
    ("arm along +z1 at q6 = 0, rotation about +y1", (), (0, 0, "l6/2")),
    ("arm along -z1 at q6 = 0, rotation about +y1", (), (0, 0, "-l6/2")),
    ("arm along +x1 at q6 = 0, rotation about -y1 (frame turned about x1)", ((0, "pi"),), ("l6/2", 0, 0)),
    ("arm along -x1 at q6 = 0, rotation about -y1 (frame turned about x1)", ((0, "pi"),), ("-l6/2", 0, 0)),
    ("arm along +z1 at q6 = 0, rotation about -y1 (frame turned about x1)", ((0, "pi"),), (0, 0, "-l6/2")),
    ("arm along -z1 at q6 = 0, rotation about -y1 (frame turned about x1)", ((0, "pi"),), (0, 0, "l6/2")),
    ("arm along -x1 at q6 = 0, rotation about -y1 (frame turned about z1)", ((2, "pi"),), ("l6/2", 0, 0)),
    ("arm along +x1 at q6 = 0, rotation about -y1 (frame turned about z1)", ((2, "pi"),), ("-l6/2", 0, 0)),
    ("arm along +z1 at q6 = 0, rotation about -y1 (frame turned about z1)", ((2, "pi"),), (0, 0, "l6/2")),
    ("arm along -z1 at q6 = 0, rotation about -y1 (frame turned about z1)", ((2, "pi"),), (0, 0, "-l6/2")),
)


def _variant(model: Model, rotation, com) -> Model:
    ex = lambda x: sp.sympify(x, locals={"l6": model.symbol("l6")})  # noqa: E731
    arm = model.bodies[1]
    arm = dataclasses.replace(arm, rotation=tuple((ax, ex(a)) for ax, a in rotation),
                              com=tuple(ex(c) for c in com))
    return dataclasses.replace(model, bodies=(model.bodies[0], arm))


def _matches_file(model: Model, rotation, com) -> bool:
    arm = _variant(model, rotation, com).bodies[1]
    return arm.rotation == model.bodies[1].rotation and tuple(map(sp.sympify, arm.com)) == \
        tuple(map(sp.sympify, model.bodies[1].com))


def convention_scores(model: Model, literal: dict) -> list:
    """(label, number of printed formulas exact at random points, is the file's) per candidate."""
    pts = random_points(3, SEED_CONVENTION)
    rows = []
    for label, rot, com in CONVENTIONS:
        vals = derive_numeric(_variant(model, rot, com), pts)
        n = sum(rel_error(evaluate(literal[k], pts) * np.ones(3), vals[k]) < 1e-9 for k in NAMES)
        rows.append((label, n, _matches_file(model, rot, com)))
    return rows


# ========================================================================== the check
def _input_hash() -> str:
    h = hashlib.sha256()
    files = sorted((ROOT / "derive").rglob("*.py")) + [PAPER_MODEL]
    for f in files:
        h.update(f.relative_to(ROOT).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=2)
def _run(digest: str) -> dict:
    model = paper_model()
    derived = derive_closed_forms(model)
    literal = {n: parse_literal(printed.PRINTED[n]) for n in NAMES}
    pts, scr = random_points(N_POINTS, SEED_POINTS), random_points(N_SCREEN, SEED_SCREEN)
    num, num_scr = derive_numeric(model, pts), derive_numeric(model, scr)
    equations, details = [], {}
    for n in NAMES:
        expr = evaluate(literal[n], S, exact=True)
        err_printed = rel_error(evaluate(literal[n], pts) * np.ones(N_POINTS), num[n])
        info = {"derived": derived[n]}
        if equal_on_circle(expr, derived[n]):
            _assert_small(n, err_printed)
            verdict, corr, e0, e1 = "exact", None, 0.0, None
        else:
            found = find_correction(printed.PRINTED[n], derived[n], num_scr[n], scr)
            if found:
                mapping, edits, root, fixed = found
                _assert_small(n, rel_error(evaluate(fixed, pts) * np.ones(N_POINTS), num[n]))
                verdict, corr, e0, e1 = "corrected", correction_text(mapping, edits, root, literal[n]), \
                    err_printed, 0.0
                info.update(mapping=mapping, edits=edits, corrected=sum_str(fixed))
            else:
                verdict, corr, e0, e1 = "not_reproduced", None, err_printed, None
                info["diagnosis"] = _diagnosis(n, derived[n], literal[n])
            mapping = next(notation_choices(literal[n]))
            if mapping:
                notated = rename(literal[n], mapping)
                info["notation_only"] = (mapping, rel_error(evaluate(notated, pts) * np.ones(N_POINTS), num[n]))
        equations.append({"name": n, "verdict": verdict, "correction": corr,
                          "rel_error_as_printed": _sig(e0), "rel_error_after_correction": _sig(e1)})
        details[n] = info
    result = {"assumptions": list(ASSUMPTIONS), "equations": equations}
    return {"result": result, "details": details, "conventions": convention_scores(model, literal)}


def corrections() -> dict:
    """name -> (notation mapping, edits) for every corrected equation; apply with
    ``apply_correction``."""
    det = _run(_input_hash())["details"]
    return {n: (dict(d["mapping"]), tuple(d["edits"])) for n, d in det.items() if "edits" in d}


def apply_correction(name: str, mapping: dict, edits) -> sp.Expr:
    """The printed formula `name` with a correction applied, as a sympy expression."""
    root = rename(parse_literal(printed.PRINTED[name]), mapping)
    return evaluate(apply_edits(root, edits), S, exact=True)


def _assert_small(name, err):
    if not err < 1e-9:
        raise AssertionError(f"{name}: symbolically exact but numeric error {err:g}: "
                             "the symbolic and numeric derivations disagree")


def run_check() -> dict:
    """{"assumptions": [...], "equations": [{name, verdict, correction,
    rel_error_as_printed, rel_error_after_correction}, ...]} in the paper's order."""
    return json.loads(json.dumps(_run(_input_hash())["result"]))


def _json_text(result: dict) -> str:
    return json.dumps(result, indent=2, sort_keys=False) + "\n"


def _fmt(x):
    return "-" if x is None else ("0" if x == 0 else f"{x:.3g}")


def table_lines(result: dict) -> list:
    rows = [("name", "verdict", "error as printed", "after correction", "correction")]
    for e in result["equations"]:
        rows.append((e["name"], e["verdict"], _fmt(e["rel_error_as_printed"]),
                     _fmt(e["rel_error_after_correction"]), e["correction"] or ""))
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    return ["  ".join(r[i].ljust(w[i]) for i in range(4)) + "  " + r[4] for r in rows]


def _markdown(run: dict) -> str:
    res, det = run["result"], run["details"]
    counts = {v: sum(e["verdict"] == v for e in res["equations"]) for v in ("exact", "corrected", "not_reproduced")}
    md = ["# Check of the paper's closed forms", "",
          "Generated by `derive/paper/check.py` (do not edit). The 21 closed forms printed in "
          "Section 2 of Aguilera, Torres-Torriti and Auat Cheein, *Forward Dynamics Equations for the "
          "Caterpillar CAT 262 Skid-Steer Loader* (transcribed literally in `derive/paper/printed.py`) "
          "are compared with the general derivation (`derive/dynamics.py`: CRBA and RNEA solved "
          "exactly for the symbolic comparison, ABA on floats for the errors; split as "
          "`forward_dynamics_split`) on the configuration `models/paper_closed_forms.toml`. The check "
          "does not depend on the model being generated.", "",
          f"Result: **{counts['exact']} exact, {counts['corrected']} corrected, "
          f"{counts['not_reproduced']} not reproduced** (of {len(res['equations'])}).", "",
          "## Assumptions read off the printed formulas", ""]
    md += [f"{i}. {a}" for i, a in enumerate(res["assumptions"], 1)]
    md += ["", "## Arm-angle convention", "",
           "Every candidate convention was derived with the general code and the printed formulas "
           f"compared with it at random points (as printed); the model file uses the one marked.", "",
           "| convention | printed formulas exact | |", "|---|---|---|"]
    for label, n, mine in run["conventions"]:
        md.append(f"| {label} | {n} of {len(NAMES)} | {'**model file**' if mine else ''} |")
    best = max(n for _, n, _ in run["conventions"])
    mine = [n for _, n, m in run["conventions"] if m]
    unique = sum(n == best for _, n, _ in run["conventions"]) == 1
    found = next(label for label, n, _ in run["conventions"] if n == best)
    md += ["", f"Found: {found}" + (" (q6 > 0 turns the tip towards -z1)." if found.startswith(
        "arm along +x1 at q6 = 0, rotation about +y1") else "."), "",
           "The model file's convention is the unique best candidate." if mine == [best] and unique
           else "**Warning: the model file does not use the unique best candidate.**"]
    md += ["", "## Verdicts", "",
           "Exact: the printed formula equals the derivation symbolically (given c6² + s6² = 1). "
           "Corrected: it does after notation fixes (every symbol that is not a variable of the "
           "model — tau1, c1, s1, l1, w1, qd1z — mapped to one that is) and at most "
           f"{MAX_EDITS} edits of the formula (a coefficient, a factor, a dropped or inserted "
           "term; terms numbered as printed, from 1), the smallest such correction found; confirmed "
           "symbolically, hence the 0 error after correction. Errors: RMS(printed − derived)/RMS(derived) over "
           f"{N_POINTS} random points (positive masses and lengths, box-shaped base inertias, "
           "symbols foreign to the model taken as independent variables).", "",
           "| name | verdict | error as printed | after correction | correction |",
           "|---|---|---|---|---|"]
    for e in res["equations"]:
        corr = (e["correction"] or "").replace("|", "\\|")
        md.append(f"| `{e['name']}` | {e['verdict']} | {_fmt(e['rel_error_as_printed'])} | "
                  f"{_fmt(e['rel_error_after_correction'])} | {corr} |")
    notes = [n for n in NAMES if "notation_only" in det[n] or res["equations"][NAMES.index(n)]["verdict"] == "not_reproduced"]
    if notes:
        md += ["", "## Notes on the formulas that differ", ""]
        for n in notes:
            e = res["equations"][NAMES.index(n)]
            md.append(f"### `{n}` ({e['verdict']})")
            md.append("")
            if "notation_only" in det[n]:
                mapping, err = det[n]["notation_only"]
                fix = ", ".join(f"{a} -> {b}" for a, b in mapping.items())
                if e["verdict"] == "corrected" and not det[n]["edits"] and mapping == det[n]["mapping"]:
                    md.append(f"- The notation fixes alone ({fix}) make it exact.")
                else:
                    md.append(f"- With the notation fixes alone ({fix}): error {_fmt(_sig(err))}.")
            if "corrected" in det[n]:
                md.append(f"- Corrected formula: `{det[n]['corrected']}`")
            if e["verdict"] == "not_reproduced":
                md.append(f"- No correction with at most {MAX_EDITS} edits makes it exact. Derived: "
                          f"`{sp.sstr(sp.factor(det[n]['derived']))}`")
                if det[n].get("diagnosis"):
                    md.append(f"- Diagnosis (verified symbolically): {det[n]['diagnosis']}")
            md.append("")
    md += ["## Suspicious spots noted in the transcription", "",
           "From `derive/paper/printed.py` (SUSPICIOUS); the verdicts above decide them by derivation.", ""]
    for s in printed.SUSPICIOUS:
        md.append(f"- `{s['equation']}` — {s['spot']}: {s['note']}")
    md += [""]
    return "\n".join(md)


def report_files(model: Model | None = None) -> dict:
    """{"paper_check.json": ..., "paper_check.md": ...} for generated/.  `model` is the
    model being generated; the check itself always uses models/paper_closed_forms.toml."""
    digest = _input_hash()
    run = _run(digest)
    return {"paper_check.json": _json_text(run["result"]), "paper_check.md": _markdown(run)}


def _saved_result(out_dir: Path = GENERATED) -> dict | None:
    """The verdicts stored in out_dir/paper_check.json (None when missing or unreadable)."""
    try:
        result = json.loads((out_dir / "paper_check.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return result if isinstance(result, dict) and "equations" in result else None


def print_table(out_dir: Path = GENERATED, saved_is_fresh: bool = False) -> None:
    """Print the verdict table: from out_dir/paper_check.json when the caller knows the set
    there is what the current sources produce (``saved_is_fresh``: ssmm.io.fresh), else
    from a new run."""
    result = (_saved_result(out_dir) if saved_is_fresh else None) or run_check()
    counts = {v: sum(e["verdict"] == v for e in result["equations"]) for v in ("exact", "corrected", "not_reproduced")}
    print(f"check against the paper (models/paper_closed_forms.toml): {counts['exact']} exact, "
          f"{counts['corrected']} corrected, {counts['not_reproduced']} not reproduced")
    for line in table_lines(result):
        print("  " + line.rstrip())
