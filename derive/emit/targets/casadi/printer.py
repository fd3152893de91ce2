"""Python building CasADi SX expressions: NumPy's printer with CasADi's function names.

The two Python targets print the same text but for the function names and how an input
element is read (``q[..., 3]`` against ``q[3]``), so CasADi's text is NumPy's with those
spelled over (``from_numpy``): one walk of the expressions for both.
"""
from __future__ import annotations

import re

from ..python.printer import NumPyPrinter


class CasadiPrinter(NumPyPrinter):
    """Python building CasADi SX expressions."""
    fn = {"sin": "ca.sin", "cos": "ca.cos", "tan": "ca.tan", "sqrt": "ca.sqrt", "abs": "ca.fabs",
          "exp": "ca.exp", "log": "ca.log", "tanh": "ca.tanh", "sign": "ca.sign", "atan2": "ca.atan2"}
    max_fn = "ca.fmax"
    where_fn = "ca.if_else"


# NumPy's spelling -> CasADi's, of every function either printer writes
_NAMES = {**{NumPyPrinter.fn[k]: CasadiPrinter.fn[k] for k in NumPyPrinter.fn},
          NumPyPrinter.max_fn: CasadiPrinter.max_fn, NumPyPrinter.where_fn: CasadiPrinter.where_fn}
_CALL = re.compile(r"(?<![\w.])np\.\w+(?=\()")
_READ = re.compile(r"\[\.\.\., (\d+)\]")        # NumPy's read of an input element (its target's last_axis)
if set(CasadiPrinter.fn) != set(NumPyPrinter.fn):      # no drift between the two tables
    raise ImportError("CasadiPrinter.fn and NumPyPrinter.fn name different functions")


def from_numpy(text: str) -> str:
    """CasADi's text of an expression from NumPy's: the same walk, CasADi's names (a NumPy name
    without a CasADi one is a KeyError, never a silent miss) and inputs read as ``q[3]``."""
    return _READ.sub(r"[\1]", _CALL.sub(lambda m: _NAMES[m.group(0)], text))
