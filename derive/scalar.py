"""Scalar functions for every scalar family the derivation runs on.

float / numpy arrays -> numpy; SymEngine -> symengine (the derivation's expression engine:
derive/emit); SymPy -> sympy (the paper check's algebra); CasADi -> casadi (if_else, fmax).
The algorithms call these and never a library directly.
"""
from __future__ import annotations

import math
import sys

import numpy as np


_NUMERIC = frozenset((float, int, bool, np.float64, np.ndarray))     # plain: 'numpy' without a lookup


def family(*xs):
    """'symengine', 'sympy', 'casadi' or 'numpy' for the first non-plain argument."""
    basic = sys.modules["sympy"].Basic if "sympy" in sys.modules else ()
    for x in xs:
        if type(x) in _NUMERIC:        # (the numeric simulators call this every control period)
            continue
        mod = type(x).__module__
        if mod.startswith("symengine"):
            return "symengine"
        if mod.startswith("sympy") or isinstance(x, basic):
            return "sympy"
        if mod.startswith("casadi"):
            return "casadi"
    return "numpy"


def _lib(name):
    if name == "symengine":
        import symengine  # lazy: SymEngine only for the derivation's symbols
        return symengine
    if name == "sympy":
        import sympy  # lazy: SymPy only for symbolic scalars (numeric callers stay light)
        return sympy
    import casadi  # lazy: CasADi only for CasADi scalars
    return casadi


def sin(x):
    f = family(x)
    return _lib(f).sin(x) if f != "numpy" else (math.sin(x) if np.isscalar(x) else np.sin(x))


def cos(x):
    f = family(x)
    return _lib(f).cos(x) if f != "numpy" else (math.cos(x) if np.isscalar(x) else np.cos(x))


def sqrt(x):
    f = family(x)
    return _lib(f).sqrt(x) if f != "numpy" else (math.sqrt(x) if np.isscalar(x) else np.sqrt(x))


def exp(x):
    f = family(x)
    return _lib(f).exp(x) if f != "numpy" else (math.exp(x) if np.isscalar(x) else np.exp(x))


def tanh(x):
    f = family(x)
    return _lib(f).tanh(x) if f != "numpy" else np.tanh(x)


def _sympy_functions():
    """Unevaluated SymPy stand-ins for max, a > b and cond ? a : b.  SymPy's own
    Max and Piecewise re-evaluate (with costly assumption queries) whenever an
    expression is rebuilt; these never do.  The printers spell them per target."""
    global smax, gt, select
    import sympy  # lazy: SymPy only for symbolic scalars (numeric callers stay light)

    class smax(sympy.Function):      # noqa: N801
        nargs = 2

    class gt(sympy.Function):        # noqa: N801
        nargs = 2

    class select(sympy.Function):    # noqa: N801
        nargs = 3
    return smax, gt, select


smax = gt = select = None


def sympy_function(name):
    if smax is None:
        _sympy_functions()
    return {"smax": smax, "gt": gt, "select": select}[name]


# SymEngine's stand-ins for max, a > b and cond ? a : b: applied undefined functions of these
# names (never evaluated; the printers spell them per target, derive/emit/derivatives.py
# differentiates them)
SYMENGINE_FUNCTIONS = ("smax", "gt", "select")


def symengine_function(name, *args):
    """name(*args) as an unevaluated SymEngine function (one of SYMENGINE_FUNCTIONS)."""
    return _lib("symengine").function_symbol(name, *args)


def maximum(a, b):
    f = family(a, b)
    if f == "symengine":
        return symengine_function("smax", a, b)
    if f == "sympy":
        return sympy_function("smax")(a, b)
    if f == "casadi":
        return _lib(f).fmax(a, b)
    return np.maximum(a, b)


def where(cond, a, b):
    """cond ? a : b, with cond built from `greater`."""
    f = family(cond, a, b)
    if f == "symengine":
        return symengine_function("select", cond, a, b)
    if f == "sympy":
        return sympy_function("select")(cond, a, b)
    if f == "casadi":
        return _lib(f).if_else(cond, a, b)
    return np.where(cond, a, b)


def greater(a, b):
    f = family(a, b)
    if f == "symengine":
        return symengine_function("gt", a, b)
    if f == "sympy":
        return sympy_function("gt")(a, b)
    return a > b
