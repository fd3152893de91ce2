"""The printed formulas as written: a parser of the text of derive/paper/printed.py
into a tree of sums and products that keeps every term as printed (no like terms
combined, nothing cancelled), its evaluation (exact with sympy, or numeric with
numpy), renaming of symbols and printing back to text.
"""
from __future__ import annotations

import ast
from dataclasses import dataclass

import sympy as sp

from .config import S


@dataclass(frozen=True)
class Sum:
    """A sum of terms, in printed order."""
    terms: tuple


@dataclass(frozen=True)
class Term:
    """A rational coefficient times a product of powers of symbols and sums."""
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
    """Names of the symbols in a Sum/Term."""
    if isinstance(node, Sum):
        return set().union(*(symbols_of(t) for t in node.terms)) if node.terms else set()
    return set().union(*((symbols_of(a) if isinstance(a, Sum) else {a}) for a, _ in node.factors)) \
        if node.factors else set()


def rename(node, mapping: dict):
    """The Sum/Term with its symbols renamed by `mapping` (old name -> new name)."""
    if isinstance(node, Sum):
        return Sum(tuple(rename(t, mapping) for t in node.terms))
    return Term(node.coef, tuple((rename(a, mapping) if isinstance(a, Sum) else mapping.get(a, a), p)
                                 for a, p in node.factors))


def _factor_str(atom, p):
    base = f"({sum_str(atom)})" if isinstance(atom, Sum) else atom
    return base if p == 1 else f"{base}**{p}"


def term_str(t: Term) -> str:
    """A term as text: coefficient, numerator factors, / denominator."""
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
    """A sum as text, terms in order, '0' for no terms."""
    out = ""
    for i, t in enumerate(s.terms):
        ts = term_str(t)
        if i == 0:
            out = ts
        else:
            out += " - " + ts[1:] if ts.startswith("-") else " + " + ts
    return out or "0"
