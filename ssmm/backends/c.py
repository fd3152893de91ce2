"""The C target's backend: generated/c/ssmm_<name>.c compiled per function into the cache,
called row by row through ctypes."""
from __future__ import annotations

import ctypes
from pathlib import Path

from derive.emit import registry

from .base import FlatBatchBackend
from .compile import compile_functions


class CBackend(FlatBatchBackend):
    """generated/c compiled into a shared library in the cache, one call per row (ctypes),
    linked from one object per function (``compile_functions``).  The library leaves out the
    functions the registry declares large (the derivatives' Jacobians: most of the compile time,
    called by few); each of them is compiled into a library of its own on its first call."""
    name = "c"

    def __init__(self, model: str, path: Path, functions=()):
        super().__init__(model, path)
        self.path = path
        self.functions = [f for f in registry.EMITTED if f in set(functions)] if functions else list(registry.EMITTED)
        later = set(registry.later())
        self.lib = ctypes.CDLL(str(compile_functions(path, [f for f in self.functions if f not in later])))
        self.alone = {}

    def function(self, fname: str):
        symbol = f"ssmm_{self.model}_{fname}"
        if hasattr(self.lib, symbol):
            return getattr(self.lib, symbol)
        if fname not in self.alone:
            self.alone[fname] = ctypes.CDLL(str(compile_functions(self.path, [fname], large=(fname,))))
        return getattr(self.alone[fname], symbol)

    def evaluate(self, fname, flat, results, n):
        fn = self.function(fname)
        P = ctypes.POINTER(ctypes.c_double)
        for k in range(n):
            fn(*[a[k].ctypes.data_as(P) for a in flat], *[r[k].ctypes.data_as(P) for r in results])
