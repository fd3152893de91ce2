"""ssmm runtime: load generated models, simulate, close the loop with data."""
from __future__ import annotations

__all__ = ["load_model"]


def load_model(name: str = "cat262c", backend: str = "numpy", **kwargs):
    """A generated model with one face for every backend ("c", "numpy", "casadi")."""
    from .backends import load_model as _load  # lazy: every ssmm submodule runs this file; the loader when called
    return _load(name, backend=backend, **kwargs)
