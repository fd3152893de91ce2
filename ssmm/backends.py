"""One face for the three generated targets.

``load_model(name, backend)`` returns a ``GeneratedModel`` whose methods
(``forward_dynamics``, ``mass_matrix``, ...) take and return NumPy arrays, for a
single state (shape (n,)) or a batch (shape (N, n)), whatever the backend:

* ``numpy``  — generated/python/ssmm_<name>.py, vectorised;
* ``c``      — generated/c/ssmm_<name>.c compiled on first use into a cache
  (``$SSMM_CACHE`` or ~/.cache/ssmm): one object per function, keyed by its own preprocessed
  text, compiled in parallel and linked (``compile_functions``), called by ctypes;
* ``casadi`` — generated/casadi/ssmm_<name>_casadi.py, SX functions.

Each is a ``Backend`` class (load, call, the target's own function objects) registered in
``BACKENDS`` under the name of its target in derive/emit/targets.py, which also says the
file it loads; a target without a class (or a class without a target) fails at import.
A backend that cannot be built or loaded raises ``BackendError`` (``ssmm`` prints one line
'backend failed: ...', exit 1); an unknown backend name is the user's ``UnknownBackend``.
"""
from __future__ import annotations

import abc
import ctypes
import hashlib
import importlib.util
import marshal
import os
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np

from derive.emit import registry
from derive.emit.targets import TARGETS
from derive.errors import InputError
from derive.model import GENERATED
from derive.validate import Fields

from . import cache
from .cache import cache_dir  # noqa: F401  (its home is ssmm/cache.py)
from .transaction import recover

class BackendError(RuntimeError):
    """A backend could not be built or loaded (a compiler failure, a generated file missing):
    ``ssmm`` prints it as one line 'backend failed: ...' and exits with status 1."""


class UnknownBackend(InputError):
    """A backend name that is not a target (derive/emit/targets.py): the user's choice."""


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


def _die_with_parent() -> None:
    """In the compiler's process (Linux): end it when we are killed, so that a build killed
    by a signal writes no file after the fact (prctl PR_SET_PDEATHSIG = SIGKILL)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, 9, 0, 0, 0)
    except (OSError, AttributeError):
        pass


# The flags of the libraries the runtime compiles from generated code (the C backend, the
# simulator): -O1 runs the emitted straight-line code about as fast as -O2 and compiles
# in less time (bench/bench_derive.py compares the flags, compile time against call time).
# `make lib` and the benchmarks keep their own flags.
CFLAGS = ("-O1",)
# the flags of the functions declared large (derive/emit/registry.py: the state and control-model
# Jacobians), compiled alone: see LARGE_CFLAGS' measurement in bench/bench_derive.py
LARGE_CFLAGS = CFLAGS


def compile_shared(source: Path, flags=CFLAGS, extra=()) -> Path:
    """Compile a C file into a shared library in the cache (once per source+flags); the
    library is verified (size, hash) on every use and rebuilt when it is not intact
    (ssmm/cache.py) — a truncated library is never loaded."""
    compiler = shlex.split(os.environ.get("CC") or "cc")      # $CC as make takes it, else cc
    named = [] if compiler == ["cc"] else compiler             # (the default keeps the keys it had)
    key = hashlib.sha256(source.read_bytes() + " ".join(named + list(flags + tuple(extra))).encode()
                         ).hexdigest()[:16]
    out = cache_dir() / f"{source.stem}_{key}.so"

    def build(tmp: Path):
        cmd = [*compiler, "-std=c99", *flags, "-shared", "-fPIC", str(source), "-o", str(tmp), "-lm", *extra]
        try:
            res = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=_die_with_parent)
        except OSError as exc:
            raise BackendError(f"compiling {source.name} failed: cannot run the C compiler "
                               f"{compiler[0]!r} ({exc.strerror or exc}; set CC)") from None
        if res.returncode != 0:
            first = (res.stderr.strip().splitlines() or [f"{compiler[0]} exited with status {res.returncode}"])[0]
            raise BackendError(f"compiling {source.name} failed: {first}")
    return cache.entry(out, build, f"library {out.name}")


def _compiler() -> tuple[list[str], list[str]]:
    """($CC as make takes it, else cc; the part of it that enters a cache key)."""
    compiler = shlex.split(os.environ.get("CC") or "cc")
    return compiler, ([] if compiler == ["cc"] else compiler)


def _run(cmd: list[str], what: str, compiler: str, stdin: str | None = None) -> str:
    try:
        res = subprocess.run(cmd, input=stdin, capture_output=True, text=True, preexec_fn=_die_with_parent)
    except OSError as exc:
        raise BackendError(f"{what} failed: cannot run the C compiler {compiler!r} "
                           f"({exc.strerror or exc}; set CC)") from None
    if res.returncode != 0:
        first = (res.stderr.strip().splitlines() or [f"{compiler} exited with status {res.returncode}"])[0]
        raise BackendError(f"{what} failed: {first}")
    return res.stdout


def function_object(source: Path, fname: str, flags=CFLAGS, defines=(), label: str | None = None) -> Path:
    """The object file of one function of a generated C file (its ``SSMM_ONE_<FUNCTION>`` part,
    ``"common"`` for what the functions share), in the cache under the hash of its preprocessed
    text and the flags: an edit that leaves a function's text alone reuses its object."""
    compiler, named = _compiler()
    what = f"compiling {label or source.stem} ({fname})"
    text = _run([*compiler, "-E", "-P", "-std=c99", "-DSSMM_ONE", f"-DSSMM_ONE_{fname.upper()}", *defines,
                 str(source)], what, compiler[0])
    key = hashlib.sha256(text.encode() + b"\0" + " ".join(named + list(flags)).encode()).hexdigest()[:20]
    out = cache_dir() / "objects" / f"{fname}_{key}.o"
    out.parent.mkdir(parents=True, exist_ok=True)

    def build(tmp: Path):
        _run([*compiler, "-std=c99", *flags, "-fPIC", "-c", "-x", "c", "-", "-o", str(tmp)],
             what, compiler[0], stdin=text)
    return cache.entry(out, build, f"object {out.name}")


def compile_functions(source: Path, functions, flags=CFLAGS, large=(), large_flags=LARGE_CFLAGS,
                      extra_sources=(), extra=(), defines=(), stem: str | None = None) -> Path:
    """A shared library of the named functions of a generated C file (and ``extra_sources``,
    compiled with ``flags`` and ``extra``), linked from one cached object per function, compiled
    in parallel on every core; the functions in ``large`` at ``large_flags``.  The library itself
    is cached under the hash of everything it is made of (verified on every use, ssmm/cache.py),
    named ``stem`` (default: the source's) and that hash."""
    compiler, named = _compiler()
    functions = list(functions)
    header = source.with_suffix(".h")
    h = hashlib.sha256(source.read_bytes() + (header.read_bytes() if header.is_file() else b""))
    for part in (functions, sorted(large), flags, large_flags, extra, defines, named):
        h.update(repr(list(part)).encode() + b"\0")
    for f in extra_sources:
        h.update(Path(f).read_bytes() + b"\0")
    stem = stem or source.stem
    out = cache_dir() / f"{stem}_{h.hexdigest()[:16]}.so"

    def build(tmp: Path):
        from concurrent.futures import ThreadPoolExecutor  # lazy: only when a library is built
        jobs = [(f, tuple(large_flags) if f in large else tuple(flags)) for f in ["common", *functions]]
        jobs.sort(key=lambda j: j[0] not in large)            # the large ones first: they bound the wall time
        with ThreadPoolExecutor(os.cpu_count() or 1) as pool:
            objs = list(pool.map(lambda j: function_object(source, j[0], j[1], defines, stem), jobs))
            objs += list(pool.map(lambda f: _extra_object(Path(f), tuple(flags) + tuple(extra), stem), extra_sources))
        _run([*compiler, "-shared", *map(str, objs), "-o", str(tmp), "-lm"], f"compiling {stem} (linking)",
             compiler[0])
    return cache.entry(out, build, f"library {out.name}")


def _extra_object(source: Path, flags, label: str) -> Path:
    """The object of a hand-written C file (the simulator's loop), cached under its text and flags."""
    compiler, named = _compiler()
    key = hashlib.sha256(source.read_bytes() + b"\0" + " ".join(named + list(flags)).encode()).hexdigest()[:20]
    out = cache_dir() / "objects" / f"{source.stem}_{key}.o"
    out.parent.mkdir(parents=True, exist_ok=True)

    def build(tmp: Path):
        _run([*compiler, "-std=c99", *flags, "-fPIC", "-c", str(source), "-o", str(tmp)],
             f"compiling {label} ({source.name})", compiler[0])
    return cache.entry(out, build, f"object {out.name}")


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


def _registry(*classes) -> dict:
    """name -> backend class, one for every target of derive/emit/targets.py and no other."""
    out = {c.name: c for c in classes}
    if set(out) != set(TARGETS):
        raise ImportError(f"backends {sorted(out)} do not match the targets {sorted(TARGETS)} "
                          "(derive/emit/targets.py)")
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
