"""Python building CasADi SX expressions: NumPy's printer with CasADi's function names."""
from __future__ import annotations

from ..python.printer import NumPyPrinter


class CasadiPrinter(NumPyPrinter):
    """Python building CasADi SX expressions."""
    fn = {"sin": "ca.sin", "cos": "ca.cos", "tan": "ca.tan", "sqrt": "ca.sqrt", "abs": "ca.fabs",
          "exp": "ca.exp", "log": "ca.log", "tanh": "ca.tanh", "sign": "ca.sign", "atan2": "ca.atan2"}
    max_fn = "ca.fmax"
    where_fn = "ca.if_else"
