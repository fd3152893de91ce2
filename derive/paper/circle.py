"""Exact algebra on the circle c6^2 + s6^2 = 1 (c6 = cos q6, s6 = sin q6): reduction of
polynomials modulo the circle, the exact solve H X = B of the closed-form derivation
(sparse polynomial arithmetic, block split, Bareiss elimination) and the zero test
that decides whether a printed formula equals its derivation.
"""
from __future__ import annotations

import sympy as sp
from sympy.polys.rings import ring

from .config import C6, S6


def reduce_circle(e):
    """A polynomial in s6 reduced modulo s6^2 + c6^2 - 1 (degree <= 1 in s6)."""
    e = sp.expand(e)
    if not e.has(S6):
        return e
    out = 0
    for (k,), coeff in sp.Poly(e, S6).terms():
        out += coeff * S6 ** (k % 2) * (1 - C6 ** 2) ** (k // 2)
    return sp.expand(out)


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
