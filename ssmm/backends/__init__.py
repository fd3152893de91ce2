"""One face for the three generated targets.

``load_model(name, backend)`` returns a ``GeneratedModel`` whose methods
(``forward_dynamics``, ``mass_matrix``, ...) take and return NumPy arrays, for a
single state (shape (n,)) or a batch (shape (N, n)), whatever the backend:

* ``numpy``  — generated/python/ssmm_<name>.py, vectorised;
* ``c``      — generated/c/ssmm_<name>.c compiled on first use into a cache
  (``$SSMM_CACHE`` or ~/.cache/ssmm): one object per function, keyed by its own preprocessed
  text, compiled in parallel and linked (``compile_functions``), called by ctypes;
* ``casadi`` — generated/casadi/ssmm_<name>_casadi.py, SX functions.

Each is a ``Backend`` class (load, call, the target's own function objects: one module a
target here, ssmm/backends/<target folder>.py, beside derive/emit/targets/<target folder>/)
registered in ``BACKENDS`` under the name of its target in derive/emit/targets/, which also
says the file it loads; a target without a class (or a class without a target) fails at
import.  What they share: base.py (``Backend``, the errors, generated modules' bytecode) and
compile.py (the C compiled per function into the cache).
A backend that cannot be built or loaded raises ``BackendError`` (``ssmm`` prints one line
'backend failed: ...', exit 1); an unknown backend name is the user's ``UnknownBackend``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from derive.emit.targets import TARGETS
from derive.model import GENERATED
from derive.validate import Fields

from ..cache import cache_dir  # noqa: F401  (its home is ssmm/cache.py)
from ..transaction import recover
from .base import Backend, BackendError, FlatBatchBackend, UnknownBackend, bytecode, import_file  # noqa: F401
from .c import CBackend
from .casadi import CasadiBackend
from .compile import CFLAGS, LARGE_CFLAGS, compile_functions, compile_shared, function_object  # noqa: F401
from .python import NumPyBackend


def _registry(*classes) -> dict:
    """name -> backend class, one for every target of derive/emit/targets/ and no other."""
    out = {c.name: c for c in classes}
    if set(out) != set(TARGETS):
        raise ImportError(f"backends {sorted(out)} do not match the targets {sorted(TARGETS)} "
                          "(derive/emit/targets/)")
    return out


BACKENDS: dict[str, type[Backend]] = _registry(NumPyBackend, CBackend, CasadiBackend)


class GeneratedModel:
    """A generated model behind one interface; see the module docstring."""

    def __init__(self, name: str, backend: str, generated: Path = GENERATED):
        Fields(UnknownBackend).choice("backend", backend, BACKENDS)
        self.name, self.backend = name, backend
        recover(generated)          # a write a killed process left half-done: roll back / finish
        # the NumPy module carries the signatures and sizes for every backend
        numpy = NumPyBackend(name, generated / TARGETS["numpy"].path(name))
        self.numpy = numpy.module
        self.signatures = self.numpy.SIGNATURES
        self.nq, self.nv, self.nb = self.numpy.NQ, self.numpy.NV, self.numpy.NB
        self.ncontact = self.numpy.NCONTACT
        # [parameters] runtime: names and baked-in values of the trailing `params` input
        self.parameters = tuple(getattr(self.numpy, "PARAMETERS", ()))
        self.params_default = np.array(getattr(self.numpy, "PARAMS_DEFAULT", ()), dtype=float)
        cls = BACKENDS[backend]
        path = generated / TARGETS[backend].path(name)
        self._backend = numpy if cls is NumPyBackend else \
            cls(name, path, functions=tuple(self.signatures)) if cls is CBackend else cls(name, path)
        for fname in self.signatures:
            setattr(self, fname, self._method(fname))

    def _method(self, fname):
        def call(*args):
            return self.call(fname, *args)
        call.__name__ = fname
        call.__doc__ = getattr(self.numpy, fname).__doc__
        return call

    def call(self, fname: str, *args):
        ins, outs = self.signatures[fname]
        if ins and ins[-1][0] == "params" and len(args) == len(ins) - 1:
            args = args + (self.params_default,)          # params left out: the baked-in values
        if len(args) != len(ins):
            raise TypeError(f"{fname} takes {len(ins)} arguments ({', '.join(n for n, _ in ins)})")
        arrays = []
        for (n, size), a in zip(ins, args):
            a = np.asarray(a, dtype=float)
            if a.shape[-1:] != (size,):
                raise ValueError(f"{fname}: {n} must have a last axis of size {size}, got shape {a.shape}")
            finite = np.isfinite(a)
            if not finite.all():       # NaN in, NaN out, silently: refuse it, naming the element
                k = tuple(int(i) for i in np.argwhere(~finite)[0])
                raise ValueError(f"{fname}: {n}{list(k)} is {float(a[k])} (inputs must be finite)")
            arrays.append(a)
        results = self._backend.call(fname, arrays, outs)
        return results[0] if len(results) == 1 else tuple(results)

    def casadi_function(self, fname: str):
        """The casadi.Function of one generated function (casadi backend)."""
        if not isinstance(self._backend, CasadiBackend):
            raise BackendError("casadi_function needs backend='casadi'")
        return self._backend.function(fname)


def load_model(name: str = "cat262c", backend: str = "numpy", generated: Path | str = GENERATED):
    return GeneratedModel(name, backend, Path(generated))
