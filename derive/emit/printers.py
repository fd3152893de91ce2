"""One printer per target: SymPy expression -> source text.

Each printer knows how an input symbol is read (``q[3]``, ``q[..., 3]``) and how
the few functions the model needs are spelled in its language.
"""
from __future__ import annotations

from contextlib import contextmanager

import sympy as sp
import sympy.printing.codeprinter
import sympy.printing.str
from sympy.core.function import Function as _SymPyFunction
from sympy.printing.c import C99CodePrinter
from sympy.printing.precedence import PRECEDENCE, precedence
from sympy.printing.pycode import PythonCodePrinter


def fast_precedence(item):
    """SymPy's precedence(item), for a product without Mul.could_extract_minus_sign's test
    ``self == -self`` (a new product built for every query: a third of the printing time).
    The same value: a product whose leading factor is a negative number never equals its
    negation, and one whose leading factor is not has the precedence of a product either way."""
    if isinstance(item, sp.Mul) and not hasattr(item, "precedence"):
        args = item.args                              # sympy.printing.precedence.precedence_Mul
        if any(isinstance(a, _SymPyFunction) and hasattr(a, "precedence") and a.precedence < PRECEDENCE["Mul"]
               for a in args):
            return PRECEDENCE["Mul"]
        c = args[0]
        return PRECEDENCE["Add"] if c.is_Number and c.is_extended_negative else PRECEDENCE["Mul"]
    return precedence(item)


# the SymPy printer modules whose precedence() calls fast_precedence while printing
_PRECEDENCE_USERS = (sympy.printing.codeprinter, sympy.printing.str)


@contextmanager
def faster_printing():
    """Print with fast_precedence in SymPy's own _print_Add and _print_Mul (they call their
    module's precedence()): the built-in model's full set renders in 5.3 s instead of 7.3 s,
    the same text; restored on leaving."""
    saved = [m.precedence for m in _PRECEDENCE_USERS]
    for m in _PRECEDENCE_USERS:
        m.precedence = fast_precedence
    try:
        yield
    finally:
        for m, f in zip(_PRECEDENCE_USERS, saved):
            m.precedence = f


def _small_power(printer, expr):
    """x**2, x**3 as products (parenthesised: a power binds tighter than the Mul it
    may stand in, e.g. a denominator a/(x*x)); x**-1 as a division; sqrt as sqrt."""
    b, e = expr.base, expr.exp
    if e.is_Integer and 2 <= int(e) <= 4:
        s = printer.parenthesize(b, sp.printing.precedence.PRECEDENCE["Mul"])
        return "(" + "*".join([s] * int(e)) + ")"
    if e.is_Integer and int(e) == -1:
        return f"1.0/{printer.parenthesize(b, sp.printing.precedence.PRECEDENCE['Mul'])}"
    return None


def _half_power(printer, expr):
    """x**(3/2), x**(-1/2), x**(-3/2) through sqrt (a sqrt and a product cost a
    fraction of a libm pow; the Hertz law f = K d^1.5 and every normalisation 1/|x|
    are such powers).  C only: its ternary evaluates one branch, so the guard
    (d > 0 ? ... : 0) still keeps sqrt away from negative depths."""
    b, e = expr.base, expr.exp
    if not (e.is_Rational and e.q == 2 and e.p in (3, -1, -3)):
        return None
    s = printer.parenthesize(b, sp.printing.precedence.PRECEDENCE["Mul"])
    root = f"sqrt({printer._print(b)})"
    return {3: f"({s}*{root})", -1: f"(1.0/{root})", -3: f"(1.0/({s}*{root}))"}[int(e.p)]


class _OncePrecedence:
    """SymPy's parenthesize with each item's precedence computed once (SymPy's own computes it
    up to twice a call; precedence() was ~40 % of a profile of the printing): the same text,
    printed ~9 % faster (the built-in model's full set, three targets: 9.0 s against 9.9 s)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._precedences = {}

    def parenthesize(self, item, level, strict=False):
        try:
            p = self._precedences.get(item)
        except TypeError:                             # an unhashable item
            p = None
        if p is None:
            p = fast_precedence(item)
            try:
                self._precedences[item] = p
            except TypeError:
                pass
        if p < level or (not strict and p <= level):
            return "(%s)" % self._print(item)
        return self._print(item)


class CPrinter(_OncePrecedence, C99CodePrinter):
    def __init__(self, inputs: dict, settings=None):
        super().__init__(settings or {})
        self.inputs = inputs

    def _print_Symbol(self, s):
        return self.inputs.get(s, s.name)

    def _print_Pow(self, expr):
        return _small_power(self, expr) or _half_power(self, expr) or super()._print_Pow(expr)

    def _print_Rational(self, expr):
        return f"{float(expr.p)!r}/{float(expr.q)!r}"

    def _print_Integer(self, expr):
        return f"{float(expr)!r}" if abs(int(expr)) < 2**53 else super()._print_Integer(expr)

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Function(self, expr):
        a = [self._print(x) for x in expr.args]
        name = type(expr).__name__
        if name == "smax":
            return f"fmax({a[0]}, {a[1]})"
        if name == "gt":
            return f"({a[0]} > {a[1]})"
        if name == "select":
            return f"(({a[0]}) ? ({a[1]}) : ({a[2]}))"
        return super()._print_Function(expr)


class NumPyPrinter(_OncePrecedence, PythonCodePrinter):
    """Vectorised NumPy: inputs are arrays with a leading batch axis."""
    fn = {"sin": "np.sin", "cos": "np.cos", "sqrt": "np.sqrt", "Abs": "np.abs",
          "exp": "np.exp", "tanh": "np.tanh", "sign": "np.sign", "atan2": "np.arctan2"}
    max_fn = "np.maximum"
    where_fn = "np.where"

    def __init__(self, inputs: dict, settings=None):
        super().__init__({"fully_qualified_modules": False, **(settings or {})})
        self.inputs = inputs

    def _print_Symbol(self, s):
        return self.inputs.get(s, s.name)

    def _print_Function(self, expr):
        name = type(expr).__name__
        if name in ("smax", "gt", "select"):
            a = [self._print(x) for x in expr.args]
            return {"smax": lambda: f"{self.max_fn}({a[0]}, {a[1]})",
                    "gt": lambda: f"({a[0]} > {a[1]})",
                    "select": lambda: f"{self.where_fn}({a[0]}, {a[1]}, {a[2]})"}[name]()
        if name in self.fn:
            return f"{self.fn[name]}({', '.join(self._print(a) for a in expr.args)})"
        return super()._print_Function(expr)

    _print_sin = _print_cos = _print_sqrt = _print_Abs = _print_exp = _print_tanh = _print_Function
    _print_sign = _print_atan2 = _print_Function

    def _print_Pow(self, expr, rational=False):
        if expr.exp == sp.S.Half:
            return f"{self.fn['sqrt']}({self._print(expr.base)})"
        if expr.exp == -sp.S.Half:
            return f"1.0/{self.fn['sqrt']}({self._print(expr.base)})"
        return _small_power(self, expr) or super()._print_Pow(expr, rational)

    def _print_Rational(self, expr):
        return f"{float(expr.p)!r}/{float(expr.q)!r}"

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Integer(self, expr):
        return f"{float(expr)!r}"


class CasadiPrinter(NumPyPrinter):
    """Python building CasADi SX expressions."""
    fn = {"sin": "ca.sin", "cos": "ca.cos", "sqrt": "ca.sqrt", "Abs": "ca.fabs",
          "exp": "ca.exp", "tanh": "ca.tanh", "sign": "ca.sign", "atan2": "ca.atan2"}
    max_fn = "ca.fmax"
    where_fn = "ca.if_else"
