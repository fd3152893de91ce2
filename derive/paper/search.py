"""The correction search: the smallest edit of a printed formula that makes it
identical to its derivation.  First the notation fixes every symbol foreign to the
model needs (NOTATION), then up to MAX_EDITS edits of the formula (derive/paper/edits.py).
Candidates are screened numerically at a few random points (one edit, or two in the
same or different sums, found by matching the value each sum must take), the winner
is confirmed symbolically: nothing is fitted.
"""
from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from .circle import equal_on_circle
from .config import S
from .edits import Edit, apply_edits, candidate_edits, describe, sum_at, sums_in
from .formula import Sum, evaluate, parse_literal, rename, symbols_of

MAX_EDITS = 2          # edits of a formula (besides notation fixes) for "corrected"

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
        self.node = sum_at(root, path)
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
    nodes = [_Node(root, path, env) for path, _ in sums_in(root)]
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
    """Every mapping of the foreign symbols in `root` to model symbols, preferred first."""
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
    """The correction in words, as the report prints it (None for no correction)."""
    parts = [f"{a} -> {b} (notation)" for a, b in mapping.items()]
    parts += [describe(root, e, literal) for e in edits]
    return "; ".join(parts) if parts else None
