"""The CasADi target's backend: generated/casadi/ssmm_<name>_casadi.py, SX functions mapped
over the rows of a batch."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .base import FlatBatchBackend, import_file


class CasadiBackend(FlatBatchBackend):
    """generated/casadi: SX functions, mapped over the rows of a batch."""
    name = "casadi"

    def __init__(self, model: str, path: Path):
        super().__init__(model, path)
        self.module = import_file(path, f"ssmm_generated_{model}_casadi")
        self.functions = {}

    def function(self, fname: str):
        """The casadi.Function of one generated function (built once)."""
        if fname not in self.functions:
            self.functions[fname] = getattr(self.module, fname)()
        return self.functions[fname]

    def evaluate(self, fname, flat, results, n):
        f = self.function(fname)
        res = (f.map(n) if n > 1 else f)(*[a.T for a in flat])
        for r, val in zip(results, res if isinstance(res, (list, tuple)) else [res]):
            val = np.asarray(val)
            if r.ndim == 2:
                r[...] = val.T.reshape(r.shape)
            else:  # map stacks matrices horizontally: (rows, n*cols)
                r[...] = val.reshape(r.shape[1], n, r.shape[2]).transpose(1, 0, 2)
