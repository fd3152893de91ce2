"""C99 (math.h): the shared walk (derive/emit/printers.py) with C's powers, functions and ternary."""
from __future__ import annotations

from ...printers import ATOM, _Printer


class CPrinter(_Printer):
    """C99 (math.h)."""
    fn = {"sin": "sin", "cos": "cos", "tan": "tan", "sqrt": "sqrt", "abs": "fabs", "exp": "exp",
          "log": "log", "tanh": "tanh", "atan2": "atan2"}
    # x**(3/2), x**(-3/2) through sqrt (a sqrt and a product cost a fraction of a libm pow;
    # the Hertz law f = K d^1.5 is such a power).  C only: its ternary evaluates one branch,
    # so the guard (d > 0 ? ... : 0) still keeps sqrt away from negative depths
    half_powers = True
    power_strength = ATOM

    def _power(self, b, n) -> str:
        return f"pow({self._p(b)[0]}, {self._float(float(n))})"

    def _undefined(self, name: str, a: list) -> str:
        if name == "smax":
            return f"fmax({a[0]}, {a[1]})"
        if name == "gt":
            return f"({a[0]} > {a[1]})"
        if name == "select":
            return f"(({a[0]}) ? ({a[1]}) : ({a[2]}))"
        raise ValueError(f"no C spelling for {name}()")
