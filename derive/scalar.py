"""Scalar functions for every scalar family the derivation runs on.

float / numpy arrays -> numpy; SymPy -> sympy (Piecewise, Max); CasADi -> casadi
(if_else, fmax).  The algorithms call these and never a library directly.
"""
from __future__ import annotations

import math

import numpy as np


def family(*xs):
    """'sympy', 'casadi' or 'numpy' for the first non-plain argument."""
    for x in xs:
        mod = type(x).__module__
        if mod.startswith("sympy"):
            return "sympy"
        if mod.startswith("casadi"):
            return "casadi"
    return "numpy"


def _lib(name):
    if name == "sympy":
        import sympy
        return sympy
    import casadi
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


def maximum(a, b):
    f = family(a, b)
    if f == "sympy":
        return _lib(f).Max(a, b)
    if f == "casadi":
        return _lib(f).fmax(a, b)
    return np.maximum(a, b)


def where(cond, a, b):
    """cond ? a : b, with cond built from `greater`."""
    f = family(cond, a, b)
    if f == "sympy":
        import sympy
        return sympy.Piecewise((a, cond), (b, True))
    if f == "casadi":
        return _lib(f).if_else(cond, a, b)
    return np.where(cond, a, b)


def greater(a, b):
    f = family(a, b)
    if f == "sympy":
        import sympy
        return sympy.StrictGreaterThan(a, b)
    return a > b
