"""What every backend is (``Backend``, ``FlatBatchBackend``), the errors a backend raises, and
the import of a generated Python module through its cached bytecode."""
from __future__ import annotations

import abc
import hashlib
import importlib.util
import marshal
from pathlib import Path

import numpy as np

from derive.errors import InputError

from .. import cache
from ..cache import cache_dir


class BackendError(RuntimeError):
    """A backend could not be built or loaded (a compiler failure, a generated file missing):
    ``ssmm`` prints it as one line 'backend failed: ...' and exits with status 1."""


class UnknownBackend(InputError):
    """A backend name that is not a target (derive/emit/targets/): the user's choice."""


def import_file(path: Path, modname: str):
    """Import a generated Python module from its file (its code object from the cache)."""
    if not path.is_file():
        raise BackendError(f"{path}: not generated (run `make regenerate`)")
    spec = importlib.util.spec_from_file_location(modname, path)
    mod = importlib.util.module_from_spec(spec)
    exec(bytecode(path), mod.__dict__)
    return mod


def bytecode(path: Path):
    """The compiled code of a generated Python module, kept in the cache (marshal data keyed
    by the interpreter, the file's path and its content): compiling a large generated module
    costs far more than loading its marshalled code; and Python keeps no
    .pyc of its own under PYTHONDONTWRITEBYTECODE (set in many containers) or in a folder
    it cannot write, so every load_model() compiled it again."""
    source = path.read_bytes()
    key = hashlib.sha256(importlib.util.MAGIC_NUMBER + str(path.resolve()).encode() + b"\0" + source).hexdigest()

    def compiled():                   # as the import system compiles it (no __future__ of this file)
        return compile(source, str(path), "exec", dont_inherit=True)
    try:
        out = cache.entry(cache_dir() / "bytecode" / f"{path.stem}_{key[:24]}.marshal",
                          lambda tmp: tmp.write_bytes(marshal.dumps(compiled())), f"bytecode of {path.name}")
        return marshal.loads(out.read_bytes())
    except (OSError, ValueError, EOFError):      # an unwritable cache (or a bad read): compile here
        return compiled()


class Backend(abc.ABC):
    """The generated functions of one target, loaded in ``__init__`` from the target's file
    and called: ``call(fname, arrays)`` takes validated float arrays (each with its input's
    size on the last axis, any broadcastable batch shape in front) and returns the list of
    the function's outputs in that batch shape; ``function(fname)`` is the target's own
    callable object."""
    name = ""

    def __init__(self, model: str, path: Path):
        self.model = model

    @abc.abstractmethod
    def function(self, fname: str):
        ...

    @abc.abstractmethod
    def call(self, fname: str, arrays: list, outs) -> list:
        ...


class FlatBatchBackend(Backend):
    """A backend that evaluates one flat batch of rows (``evaluate``): the batch axes are
    broadcast, flattened and restored here."""

    def call(self, fname: str, arrays: list, outs) -> list:
        batch = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
        flat = [np.ascontiguousarray(np.broadcast_to(a, batch + a.shape[-1:]).reshape(-1, a.shape[-1]))
                for a in arrays]
        n = flat[0].shape[0] if flat else 1
        results = [np.empty((n,) + tuple(shape)) for _, shape in outs]
        self.evaluate(fname, flat, results, n)
        return [r.reshape(batch + r.shape[1:]) for r in results]

    @abc.abstractmethod
    def evaluate(self, fname: str, flat: list, results: list, n: int) -> None:
        """Fill results[j][k] with output j at the k-th of the n rows of flat."""
