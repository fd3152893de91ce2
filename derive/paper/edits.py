"""Edits of a printed formula, term by term as printed: the candidate edits of one sum
(change a coefficient, drop a term, replace a factor by another symbol of its class,
insert a variant of a term), applying a set of edits, and describing an edit in words
for the report.  A path names a sum inside the formula: ((term, factor), ...).
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .formula import Sum, Term, term_str

# a factor may be replaced by another symbol of its class
CLASSES = (
    ("wx", "wy", "wz", "qd6"), ("vx", "vy", "vz"), ("c6", "s6"), ("m1", "m6"),
    ("Ix1", "Iy1", "Iz1", "Iy6"), ("n1x", "n1y", "n1z"), ("f1x", "f1y", "f1z"),
    ("n6x", "n6y", "n6z"), ("f6x", "f6y", "f6z"),
)
ALTERNATIVES = {s: tuple(x for x in cls if x != s) for cls in CLASSES for s in cls}
COEFFICIENTS = (1, 2, 4, 8, 16)


def sums_in(root: Sum, path=()):
    """(path, Sum) for every sum in the tree; a path is ((term, factor), ...)."""
    yield path, root
    for ti, t in enumerate(root.terms):
        for fi, (a, _) in enumerate(t.factors):
            if isinstance(a, Sum):
                yield from sums_in(a, path + ((ti, fi),))


def sum_at(root: Sum, path) -> Sum:
    """The sum at `path` in `root`."""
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
    """Every single edit of the sum at `path` (in a fixed order: the search prefers earlier ones)."""
    out = []
    node = sum_at(root, path)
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
        node = sum_at(root, path)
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
    node = sum_at(root, e.path)
    t = node.terms[e.term]
    shown = term_str(t)
    if literal is not None and term_str(sum_at(literal, e.path).terms[e.term]) != shown:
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
