"""Derivatives as straight-line programs: reverse-mode differentiation of a tape.

A generated function is a straight-line program (``graph.Function``: a body of
assignments s_k = e_k(inputs, s_<k) and output expressions).  Its Jacobian is
obtained by the adjoint sweep of reverse-mode automatic differentiation
(Griewank & Walther, *Evaluating Derivatives*, 2nd ed., ch. 3), carried out
symbolically on that program, so the result is again a straight-line program
in the same SymEngine graph, emitted through the same printers and templates:

* every output y_i gets the adjoint vector ȳ_i = e_i (one component per output);
* walking the body backwards, each assignment s = e passes s̄ · ∂e/∂x to every
  argument x (partials by ``partial``; contributions summed once, when x's own
  assignment is reached);
* the Jacobian column of input x is x̄.

One sweep gives all columns at the cost of about one function evaluation per
output row; zeros propagate symbolically, so the structural sparsity is exact.

Non-smooth primitives (the contact law's max, select, comparisons) get their
one-sided derivatives: d max(a, b) = select(a > b, da, db), d select(c, a, b) =
select(c, da, db), d (a > b) = 0, d √u = select(u > 0, du / (2√u), 0) (0 at u = 0,
where max(δ, 0) has made it so).  A branch that is not taken is masked, never
multiplied by 0 (an infinite partial in the untaken branch, such as 1/max(f, 1e-300)²,
would give 0 · inf = NaN): an adjoint of the form select(c, A, 0) stays a select
when it is scaled.
"""
from __future__ import annotations

import numpy as np
import symengine as se

from ..scalar import symengine_function
from ..simulation import quaternion_rate
from ..spatial import quat_to_rot
from .graph import Function, Tape, by_name, finish, substitute

ZERO, ONE = se.Integer(0), se.Integer(1)


def undefined(e) -> str | None:
    """The name of one of derive/scalar.py's stand-ins (smax, gt, select), else None."""
    return e.get_name() if isinstance(e, se.AppliedUndef) else None


def select(c, a, b):
    return symengine_function("select", c, a, b)


def gt(a, b):
    return symengine_function("gt", a, b)


def partial(e, x):
    """∂e/∂x for one symbol x (the rules above; SymEngine's for the smooth functions)."""
    if x not in e.free_symbols:
        return ZERO
    if e == x:
        return ONE
    if e.is_Add:
        return se.Add(*[partial(a, x) for a in e.args])
    if e.is_Mul:
        args, terms = e.args, []
        for i, a in enumerate(args):
            da = partial(a, x)
            if da != 0:
                terms.append(se.Mul(*(args[:i] + (da,) + args[i + 1:])))
        return se.Add(*terms)
    if e.is_Pow:
        b, n = e.args
        if x in n.free_symbols:                               # exp(u) is E**u in SymEngine
            return e * partial(n, x) if b == se.E else e.diff(x)
        db = partial(b, x)
        if n.is_Integer:
            return n * b ** (n - 1) * db
        return select(gt(b, 0), n * b ** (n - 1) * db, ZERO)   # √u and kin at u = 0: one-sided
    name = undefined(e)
    if name == "select":
        return select(e.args[0], partial(e.args[1], x), partial(e.args[2], x))
    if name == "smax":
        a, b = e.args
        return select(gt(a, b), partial(a, x), partial(b, x))
    if name == "gt":
        return ZERO
    if isinstance(e, (se.sin, se.cos, se.tanh)):
        a = e.args[0]
        outer = se.cos(a) if isinstance(e, se.sin) else -se.sin(a) if isinstance(e, se.cos) else 1 - e * e
        return outer * partial(a, x)
    return e.diff(x)


class _Masks:
    """Scaling that keeps masked (select(c, A, 0)) factors masked."""

    def __init__(self, tape: Tape):
        self.defs = {}
        self.tape = tape

    def name(self, e):
        s = self.tape(e)
        if s.is_Symbol and s not in self.defs and undefined(e) == "select":
            self.defs[s] = e
        return s

    def scale(self, p, a):
        """p · a, with a masked factor's select moved outward."""
        for u, w in ((p, a), (a, p)):
            m = self.defs.get(u, u) if u.is_Symbol else u
            if undefined(m) == "select":
                c, A, B = m.args
                if B == 0:
                    return select(c, self.scale(A, w), ZERO)
                if A == 0:
                    return select(c, ZERO, self.scale(B, w))
        if p == 1:
            return a
        if a == 1:
            return p
        return p * a


def reverse_jacobian(fn: Function, outputs: list[str], tape: Tape) -> tuple[dict, list]:
    """Adjoint sweep over ``fn`` (see the module doc).

    Returns (columns, rows, primal): columns maps every input symbol of fn to
    {row index: ∂y_row/∂symbol} (structural non-zeros only), rows lists the output
    entries differentiated, in order (name, flat index), primal maps fn's body symbols
    to their names in ``tape``.  The primal body is copied into ``tape`` first; every
    new expression is named there."""
    prim, known = {}, {s for s, _ in tape.assignments}
    for s, e in fn.body:                                   # primal program, renamed into this tape
        prim[s] = tape(substitute(e, prim))
    defs = dict(tape.assignments)
    masks = _Masks(tape)
    rows, seeds = [], []
    for name, _, exprs in fn.outputs:
        if name in outputs:
            for i, e in enumerate(exprs):
                rows.append((name, i))
                seeds.append(substitute(se.sympify(e), prim))
    # the assignments to sweep: the primal body (in tape order) and one per seeded output
    body = [(s, defs[s]) for s, _ in tape.assignments if s not in known]
    pending: dict = {}                                     # symbol -> row -> [contributions]

    def pass_back(e, adj: dict):
        for x in by_name(e.free_symbols):
            p = partial(e, x)
            if p == 0:
                continue
            p = masks.name(p)
            slot = pending.setdefault(x, {})
            for r, a in adj.items():
                slot.setdefault(r, []).append(masks.scale(p, a))

    for r, e in enumerate(seeds):
        pass_back(e, {r: ONE})
    for s, e in reversed(body):
        contrib = pending.pop(s, None)
        if not contrib:
            continue
        adj = {r: masks.name(se.Add(*terms)) for r, terms in sorted(contrib.items())}
        adj = {r: a for r, a in adj.items() if a != 0}
        if adj:
            pass_back(e, adj)
    columns = {}
    for _, syms in fn.inputs:
        for s in syms:
            contrib = pending.get(s, {})
            col = {r: masks.name(se.Add(*t)) for r, t in sorted(contrib.items())}
            columns[s] = {r: a for r, a in col.items() if a != 0}
    return columns, rows, prim


def forward_jacobian(fn: Function, outputs: list[str], wrt: str | list[str], tape: Tape) -> tuple[dict, list, dict]:
    """Tangent sweep over ``fn`` with respect to its input(s) ``wrt`` (forward mode: one
    sweep carrying all of wrt's directions; the cheap side when wrt has few entries and the
    outputs many, e.g. the velocities of many contact points with respect to v, or when most
    directions stay local, e.g. a contact point's tangential state).

    Returns (columns, rows, primal) as ``reverse_jacobian`` does, columns for wrt's symbols."""
    prim = {}
    for s, e in fn.body:
        prim[s] = tape(substitute(e, prim))
    masks = _Masks(tape)
    ins = dict(fn.inputs)
    syms = [w for name in ([wrt] if isinstance(wrt, str) else wrt) for w in ins[name]]
    index = {w: k for k, w in enumerate(syms)}
    tangents: dict = {}                                    # tape symbol -> {direction: ∂/∂wrt_k}

    def tangent(e) -> dict:
        parts: dict = {}
        for x in by_name(e.free_symbols):
            d = {index[x]: ONE} if x in index else tangents.get(x)
            if not d:
                continue
            p = partial(e, x)
            if p == 0:
                continue
            p = masks.name(p)
            for k, a in d.items():
                parts.setdefault(k, []).append(masks.scale(p, a))
        out = {k: masks.name(se.Add(*t)) for k, t in sorted(parts.items())}
        return {k: a for k, a in out.items() if a != 0}

    defs = dict(tape.assignments)
    for s, _ in fn.body:
        t = prim[s]
        if t.is_Symbol and t in defs and t not in tangents:
            tangents[t] = tangent(defs[t])
    rows, columns = [], {w: {} for w in syms}
    for name, _, exprs in fn.outputs:
        if name in outputs:
            for i, e in enumerate(exprs):
                r = len(rows)
                rows.append((name, i))
                for k, a in tangent(substitute(se.sympify(e), prim)).items():
                    columns[syms[k]][r] = a
    return columns, rows, prim


def dense(columns: dict, symbols, nrows: int) -> np.ndarray:
    """The Jacobian block of the given input symbols as a dense object matrix."""
    J = np.full((nrows, len(symbols)), ZERO, dtype=object)
    for k, s in enumerate(symbols):
        for r, a in columns.get(s, {}).items():
            J[r, k] = a
    return J


def csc(J: np.ndarray) -> tuple[tuple, tuple, list]:
    """Compressed sparse column pattern (colptr, rowind) of the structural non-zeros
    of J, and those entries in CSC order."""
    colptr, rowind, nz = [0], [], []
    for k in range(J.shape[1]):
        for r in range(J.shape[0]):
            if J[r, k] != 0:
                rowind.append(r)
                nz.append(J[r, k])
        colptr.append(len(rowind))
    return tuple(colptr), tuple(rowind), nz


def tangent_map(q) -> np.ndarray:
    """dq/dδ at δ = 0 for q ⊕ δ (δ = [δω; δp; δq_joints], the coordinates of v):
    the base moves with body twist δ for unit time, q_pos' = q_pos + R δp,
    quaternion' = quaternion ⊗ (1, δω/2); joints plainly.  (nq x nv)"""
    nq = len(q)
    T = np.full((nq, nq - 1), ZERO, dtype=object)
    T[:3, 3:6] = quat_to_rot(q[3], q[4], q[5], q[6])
    for k in range(3):
        w = [ONE if j == k else ZERO for j in range(3)]
        T[3:7, k] = quaternion_rate(q[3], q[4], q[5], q[6], w)
    for j in range(7, nq):
        T[j, j - 1] = ONE
    return T


def _entries(tape: Tape, M: np.ndarray) -> np.ndarray:
    return np.array([[tape(se.Add(*row_k)) if isinstance(row_k, list) else row_k for row_k in row]
                     for row in M], dtype=object)


def _matmul(tape: Tape, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B for object matrices, skipping structural zeros, each entry named."""
    out = np.full((A.shape[0], B.shape[1]), ZERO, dtype=object)
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            terms = [A[i, k] * B[k, j] for k in range(A.shape[1]) if A[i, k] != 0 and B[k, j] != 0]
            if terms:
                out[i, j] = tape(se.Add(*terms))
    return out


def forward_dynamics_derivatives(fd: Function, cse: bool = True) -> Function:
    """∂vdot/∂(q, v, tau, fext) of ``forward_dynamics``; q in the tangent space
    (``tangent_map``: the coordinates of v)."""
    tape = Tape("d")
    cols, rows, _ = reverse_jacobian(fd, ["vdot"], tape)
    ins = dict(fd.inputs)
    n = len(rows)
    blocks = {name: dense(cols, ins[name], n) for name in ("q", "v", "tau", "fext")}
    dq = _matmul(tape, blocks["q"], tangent_map(np.array(ins["q"], dtype=object)))
    outs = [("dvdot_dq", dq.shape, dq)] + [(f"dvdot_d{k}", blocks[k].shape, blocks[k]) for k in ("v", "tau", "fext")]
    return finish("forward_dynamics_derivatives",
                  "∂vdot/∂q (tangent space: q ⊕ δ, δ in the coordinates of v), ∂vdot/∂v, ∂vdot/∂tau, "
                  "∂vdot/∂fext of forward_dynamics (reverse-mode differentiation of its program)",
                  fd.inputs, outs, tape, cse=cse, rename=False)


def sparse_jacobian(fn: Function, name: str, output: str | list, wrt: list[str], doc: str, cse: bool = True,
                    primal: tuple = (), forward: bool = False) -> Function:
    """∂output/∂(each input of wrt) of ``fn`` (for each output named), plainly in the
    inputs' coordinates; each block returned as its structural non-zeros in CSC order
    (the pattern is part of the Function), after the ``primal`` outputs of fn itself
    (one program: what they share is computed once).  forward=True: tangent sweep (few
    input entries, or directions that stay local; many output rows), else the adjoint sweep."""
    tape = Tape("d")
    names = [output] if isinstance(output, str) else list(output)
    if forward:
        cols, rows, prim = forward_jacobian(fn, names, list(wrt), tape)
    else:
        cols, rows, prim = reverse_jacobian(fn, names, tape)
    ins = dict(fn.inputs)
    outs = [(n, shape, np.array([substitute(se.sympify(e), prim) for e in np.asarray(es, dtype=object).ravel()],
                                dtype=object).reshape(shape))
            for n, shape, es in fn.outputs if n in primal]
    patterns = []
    for o in names:
        mine = [r for r, (n, _) in enumerate(rows) if n == o]
        for w in wrt:
            J = dense(cols, ins[w], len(rows))[mine]
            colptr, rowind, nz = csc(J)
            oname = f"d{o}_d{w}"
            outs.append((oname, (len(nz),), np.array(nz, dtype=object)))
            patterns.append((oname, J.shape[0], J.shape[1], colptr, rowind))
    return finish(name, doc, fn.inputs, outs, tape, cse=cse, patterns=patterns, rename=False)
