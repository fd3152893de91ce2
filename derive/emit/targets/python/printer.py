"""Vectorised NumPy: the shared walk (derive/emit/printers.py) with NumPy's functions."""
from __future__ import annotations

from ...printers import _Printer


class NumPyPrinter(_Printer):
    """Vectorised NumPy: inputs are arrays with a leading batch axis."""
    fn = {"sin": "np.sin", "cos": "np.cos", "tan": "np.tan", "sqrt": "np.sqrt", "abs": "np.abs",
          "exp": "np.exp", "log": "np.log", "tanh": "np.tanh", "sign": "np.sign", "atan2": "np.arctan2"}
    max_fn = "np.maximum"
    where_fn = "np.where"

    def _undefined(self, name: str, a: list) -> str:
        if name == "smax":
            return f"{self.max_fn}({a[0]}, {a[1]})"
        if name == "gt":
            return f"({a[0]} > {a[1]})"
        if name == "select":
            return f"{self.where_fn}({a[0]}, {a[1]}, {a[2]})"
        raise ValueError(f"no Python spelling for {name}()")
