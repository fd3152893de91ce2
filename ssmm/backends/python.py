"""The NumPy target's backend: generated/python/ssmm_<name>.py, vectorised by NumPy itself."""
from __future__ import annotations

from pathlib import Path

from .base import Backend, import_file


class NumPyBackend(Backend):
    """generated/python: vectorised over the batch axes by NumPy itself."""
    name = "numpy"

    def __init__(self, model: str, path: Path):
        super().__init__(model, path)
        self.module = import_file(path, f"ssmm_generated_{model}")

    def function(self, fname: str):
        return getattr(self.module, fname)

    def call(self, fname: str, arrays: list, outs) -> list:
        out = self.function(fname)(*arrays)
        return list(out) if isinstance(out, tuple) else [out]
