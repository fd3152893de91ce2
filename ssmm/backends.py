"""One face for the three generated targets.

``load_model(name, backend)`` returns a ``GeneratedModel`` whose methods
(``forward_dynamics``, ``mass_matrix``, ...) take and return NumPy arrays, for a
single state (shape (n,)) or a batch (shape (N, n)), whatever the backend:

* ``numpy``  — generated/python/ssmm_<name>.py, vectorised;
* ``c``      — generated/c/ssmm_<name>.c compiled on first use into a cache
  (``$SSMM_CACHE`` or ~/.cache/ssmm, keyed by the source's hash), called by ctypes;
* ``casadi`` — generated/casadi/ssmm_<name>_casadi.py, SX functions.
"""
from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from derive.model import GENERATED

from . import cache
from .cache import cache_dir  # noqa: F401  (its home is ssmm/cache.py)
from .transaction import recover

BACKENDS = ("numpy", "c", "casadi")


class BackendError(RuntimeError):
    pass


def import_file(path: Path, modname: str):
    """Import a generated Python module from its file."""
    if not path.is_file():
        raise BackendError(f"{path}: not generated (run `make regenerate`)")
    spec = importlib.util.spec_from_file_location(modname, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _die_with_parent() -> None:
    """In the compiler's process (Linux): end it when we are killed, so that a build killed
    by a signal writes no file after the fact (prctl PR_SET_PDEATHSIG = SIGKILL)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, 9, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def compile_shared(source: Path, flags=("-O2",), extra=()) -> Path:
    """Compile a C file into a shared library in the cache (once per source+flags); the
    library is verified (size, hash) on every use and rebuilt when it is not intact
    (ssmm/cache.py) — a truncated library is never loaded."""
    key = hashlib.sha256(source.read_bytes() + " ".join(flags + tuple(extra)).encode()).hexdigest()[:16]
    out = cache_dir() / f"{source.stem}_{key}.so"

    def build(tmp: Path):
        cmd = ["cc", "-std=c99", *flags, "-shared", "-fPIC", str(source), "-o", str(tmp), "-lm", *extra]
        res = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=_die_with_parent)
        if res.returncode != 0:
            first = (res.stderr.strip().splitlines() or ["(no message)"])[0]
            raise BackendError(f"compiling {source.name} failed: {first}")
    return cache.entry(out, build, f"library {out.name}")


class GeneratedModel:
    """A generated model behind one interface; see the module docstring."""

    def __init__(self, name: str, backend: str, generated: Path = GENERATED):
        if backend not in BACKENDS:
            raise BackendError(f"unknown backend {backend!r} (choose from {', '.join(BACKENDS)})")
        self.name, self.backend = name, backend
        recover(generated)          # a write a killed process left half-done: roll back / finish
        self.numpy = import_file(generated / "python" / f"ssmm_{name}.py", f"ssmm_generated_{name}")
        self.signatures = self.numpy.SIGNATURES
        self.nq, self.nv, self.nb = self.numpy.NQ, self.numpy.NV, self.numpy.NB
        self.ncontact = self.numpy.NCONTACT
        # [parameters] runtime: names and baked-in values of the trailing `params` input
        self.parameters = tuple(getattr(self.numpy, "PARAMETERS", ()))
        self.params_default = np.array(getattr(self.numpy, "PARAMS_DEFAULT", ()), dtype=float)
        if backend == "c":
            self._lib = ctypes.CDLL(str(compile_shared(generated / "c" / f"ssmm_{name}.c")))
        elif backend == "casadi":
            self._casadi = import_file(generated / "casadi" / f"ssmm_{name}_casadi.py",
                                   f"ssmm_generated_{name}_casadi")
            self._ca_fns = {}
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
        if self.backend == "numpy":
            return getattr(self.numpy, fname)(*arrays)
        batch = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
        flat = [np.ascontiguousarray(np.broadcast_to(a, batch + a.shape[-1:]).reshape(-1, a.shape[-1]))
                for a in arrays]
        n = flat[0].shape[0] if flat else 1
        results = [np.empty((n,) + tuple(shape)) for _, shape in outs]
        if self.backend == "c":
            fn = getattr(self._lib, f"ssmm_{self.name}_{fname}")
            P = ctypes.POINTER(ctypes.c_double)
            for k in range(n):
                ptrs = [a[k].ctypes.data_as(P) for a in flat] + [r[k].ctypes.data_as(P) for r in results]
                fn(*ptrs)
        else:
            f = self.casadi_function(fname)
            fm = f.map(n) if n > 1 else f
            res = fm(*[a.T for a in flat])
            res = res if isinstance(res, (list, tuple)) else [res]
            for r, val, (_, shape) in zip(results, res, outs):
                val = np.asarray(val)
                if len(shape) == 1:
                    r[...] = val.T.reshape(r.shape)
                else:  # map stacks matrices horizontally: (rows, n*cols)
                    r[...] = val.reshape(shape[0], n, shape[1]).transpose(1, 0, 2)
        results = [r.reshape(batch + r.shape[1:]) for r in results]
        return results[0] if len(results) == 1 else tuple(results)

    def casadi_function(self, fname: str):
        """The casadi.Function of one generated function (casadi backend)."""
        if self.backend != "casadi":
            raise BackendError("casadi_function needs backend='casadi'")
        if fname not in self._ca_fns:
            self._ca_fns[fname] = getattr(self._casadi, fname)()
        return self._ca_fns[fname]


def load_model(name: str = "cat262c", backend: str = "numpy", generated: Path | str = GENERATED):
    return GeneratedModel(name, backend, Path(generated))
