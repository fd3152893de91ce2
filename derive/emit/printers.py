"""The walk every target's printer shares: SymEngine expression -> source text.

A target's printer (derive/emit/targets/<target>/printer.py) subclasses ``_Printer``: it knows
how the few functions the model needs are spelled in its language (how an input symbol is read,
``q[3]`` or ``q[..., 3]``, is the target's ``read``).  The expression
trees are SymEngine's (derive/emit/graph.py): Add, Mul, Pow, numbers, symbols, the
elementary functions and derive/scalar.py's unevaluated stand-ins smax, gt, select.
One walk prints them for every target: the language differs only in powers, function
names and the conditional.
"""
from __future__ import annotations

import symengine as se

# binding strength of what a printed expression is (higher binds tighter)
ATOM, POW, NEG, MUL, ADD = 100, 60, 50, 40, 30


class _Printer:
    """The shared walk; subclasses spell powers, functions and the conditional."""
    fn: dict = {}            # SymEngine function name -> this language's
    half_powers = False      # b**(±3/2) through sqrt (see CPrinter)

    def __init__(self, inputs: dict, settings=None):
        self.inputs = inputs
        self._memo: dict = {}

    def _print(self, e) -> str:
        return self._p(se.sympify(e))[0]

    def _p(self, e) -> tuple[str, int]:
        """(text, binding strength) of e, memoised (a program repeats its small terms)."""
        out = self._memo.get(e)
        if out is None:
            out = self._memo[e] = self._dispatch(e)
        return out

    def _paren(self, e, level: int, strict: bool = False) -> str:
        """e's text, in parentheses when it binds less tightly than level (strict: or as tightly)."""
        text, p = self._p(e)
        return f"({text})" if p < level or (strict and p == level) else text

    def _dispatch(self, e) -> tuple[str, int]:
        if e.is_Symbol:
            return self.inputs.get(e, e.name), ATOM
        if e.is_Number:
            return self._number(e)
        if e.is_Add:
            return self._add(e)
        if e.is_Mul:
            return self._mul(e)
        if e.is_Pow:
            return self._pow(e)
        if isinstance(e, se.AppliedUndef):
            return self._undefined(e.get_name(), [self._p(a)[0] for a in e.args]), ATOM
        if e.is_Function:
            name = type(e).__name__.lower()
            if name not in self.fn:
                raise ValueError(f"no {type(self).__name__} spelling for {name}()")
            return f"{self.fn[name]}({', '.join(self._p(a)[0] for a in e.args)})", ATOM
        if e.is_number:                                 # a constant (pi)
            return self._float(float(e)), ATOM
        raise ValueError(f"{type(self).__name__} cannot print {e!r}")

    # --- numbers -------------------------------------------------------------------------
    def _float(self, x: float) -> str:
        return repr(float(x))

    def _number(self, e) -> tuple[str, int]:
        neg = float(e) < 0
        if e.is_Integer:
            n = int(e)
            text = self._float(n) if abs(n) < 2**53 else str(n)
        elif e.is_Rational:
            p, q = (int(x) for x in e.get_num_den())
            return f"{self._float(p)}/{self._float(q)}", NEG if neg else MUL
        else:
            text = self._float(float(e))
        return text, NEG if neg else ATOM

    # --- sums and products ---------------------------------------------------------------
    def _add(self, e) -> tuple[str, int]:
        """a + b - c: the terms in SymEngine's order, a positive one first; a term with a
        negative coefficient as a subtraction."""
        terms = [self._signed(t) for t in e.args]
        first = next((k for k, (neg, _) in enumerate(terms) if not neg), 0)
        terms.insert(0, terms.pop(first))
        neg, text = terms[0]
        out = ["-" + text if neg else text]
        out += [(" - " if neg else " + ") + text for neg, text in terms[1:]]
        return "".join(out), ADD

    def _signed(self, t) -> tuple[bool, str]:
        """(t < 0 by its sign, |t|'s text as a term of a sum)."""
        if t.is_Mul:
            neg, text = self._product(t.args)
            return neg, text
        if t.is_Number and float(t) < 0:
            return True, self._paren(-t, ADD, strict=True)
        return False, self._paren(t, ADD, strict=True)

    def _mul(self, e) -> tuple[str, int]:
        neg, text = self._product(e.args)
        return ("-" + text, NEG) if neg else (text, MUL)

    def _product(self, args) -> tuple[bool, str]:
        """(sign, text of the product's magnitude): c*a*b/(d*f), the numeric coefficient first,
        factors with a negative power as the denominator."""
        coef, num, den = None, [], []
        for a in args:
            if a.is_Number:
                coef = a
            elif a.is_Pow and (n := a.args[1]).is_Number and float(n) < 0:
                den.append(a.args[0] ** (-n))
            else:
                num.append(a)
        neg = coef is not None and float(coef) < 0
        coef = -coef if neg else coef
        parts = [] if coef is None or coef == 1 else \
            [self._paren(coef, MUL, strict=coef.is_Rational and not coef.is_Integer)]
        parts += [self._paren(a, MUL) for a in num]
        text = "*".join(parts) or self._float(1)
        if den:
            text += "/" + (self._paren(den[0], MUL, strict=True) if len(den) == 1 else
                           "(" + "*".join(self._paren(a, MUL) for a in den) + ")")
        return neg, text

    # --- powers --------------------------------------------------------------------------
    def _pow(self, e) -> tuple[str, int]:
        """x**2..x**4 as products (parenthesised: a power binds tighter than the product it
        stands in), x**-n as a division, x**(±1/2) through sqrt, exp(u) (E**u in SymEngine)."""
        b, n = e.args
        if b == se.E:
            return f"{self.fn['exp']}({self._p(n)[0]})", ATOM
        if n.is_Integer and 2 <= abs(int(n)) <= 4 or n == -1:
            k = abs(int(n))
            s = self._paren(b, MUL) if k > 1 else self._paren(b, MUL, strict=True)
            text = "(" + "*".join([s] * k) + ")" if k > 1 else s
            return (f"{self._float(1)}/{text}", MUL) if int(n) < 0 else (text, ATOM)
        if n.is_Rational and not n.is_Integer and int(n.get_num_den()[1]) == 2:
            p = int(n.get_num_den()[0])
            root = f"{self.fn['sqrt']}({self._p(b)[0]})"
            if p == 1:
                return root, ATOM
            if p == -1:
                return f"{self._float(1)}/{root}", MUL
            if self.half_powers and p in (3, -3):
                s = f"({self._paren(b, MUL)}*{root})"
                return (s, ATOM) if p == 3 else (f"{self._float(1)}/{s}", MUL)
        return self._power(b, n), self.power_strength

    power_strength = POW

    def _power(self, b, n) -> str:
        """b**n (Python)."""
        exponent = self._p(n)[0] if n.is_Integer else self._float(float(n))
        if float(n) < 0:
            exponent = f"({exponent})"
        return f"{self._paren(b, POW, strict=True)}**{exponent}"

    def _undefined(self, name: str, a: list) -> str:
        raise NotImplementedError
