"""The C of the generated sets compiled into the cache: one object per function, keyed by its
own preprocessed text, compiled in parallel and linked (``compile_functions``); a whole file
as one library (``compile_shared``)."""
from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shlex
import shutil
import subprocess
from pathlib import Path

from derive.emit import keys

from .. import cache
from ..cache import cache_dir
from .base import BackendError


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
# Jacobians), compiled alone: see LARGE_CFLAGS' measurement in bench/bench_derive.py;
# $SSMM_LARGE_CFLAGS overrides them (large_cflags: the test suite's -O0, the same code)
LARGE_CFLAGS = CFLAGS


def large_cflags() -> tuple:
    """The flags of the functions declared large: $SSMM_LARGE_CFLAGS when set, else LARGE_CFLAGS."""
    env = os.environ.get("SSMM_LARGE_CFLAGS", "").split()
    return tuple(env) if env else LARGE_CFLAGS


def compile_shared(source: Path, flags=CFLAGS, extra=()) -> Path:
    """Compile a C file into a shared library in the cache (once per source+flags); the
    library is verified (size, hash) on every use and rebuilt when it is not intact
    (ssmm/cache.py) — a truncated library is never loaded."""
    compiler, named = _compiler()                              # (the default cc keeps the keys it had)
    key = hashlib.sha256(source.read_bytes() + " ".join(named + list(flags + tuple(extra))).encode()
                         ).hexdigest()[:16]
    out = cache_dir() / f"{source.stem}_{key}.so"

    def build(tmp: Path):
        _run([*compiler, "-std=c99", *flags, "-shared", "-fPIC", str(source), "-o", str(tmp), "-lm", *extra],
             f"compiling {source.name}", compiler[0])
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
    text and the flags: an edit that leaves a function's text alone reuses its object.  The text's
    hash is remembered per source, header, function and defines (``_text_memo``): an unchanged
    file is not preprocessed again to find an object that is there."""
    compiler, named = _compiler()
    what = f"compiling {label or source.stem} ({fname})"
    command = [*compiler, "-E", "-P", "-std=c99", "-DSSMM_ONE", f"-DSSMM_ONE_{fname.upper()}", *defines, str(source)]
    memo = _text_memo(source, command)
    text, digest = None, _read_memo(memo)
    if digest is None or cache.problem(_object_path(digest, named, flags, fname)) is not None:
        text = _run(command, what, compiler[0])        # (an object to build, or none known: the text itself)
        digest = hashlib.sha256(text.encode()).hexdigest()
        keys.remember(memo, digest)
    out = _object_path(digest, named, flags, fname)
    if text is None:                  # (the remembered text's object, verified just now)
        return out
    out.parent.mkdir(parents=True, exist_ok=True)

    def build(tmp: Path):
        _run([*compiler, "-std=c99", *flags, "-fPIC", "-c", "-x", "c", "-", "-o", str(tmp)],
             what, compiler[0], stdin=text)
    return cache.entry(out, build, f"object {out.name}")


def _object_path(text_digest: str, named, flags, fname: str) -> Path:
    key = hashlib.sha256(text_digest.encode() + b"\0" + " ".join(named + list(flags)).encode()).hexdigest()[:20]
    return cache_dir() / "objects" / f"{fname}_{key}.o"


def _text_memo(source: Path, command: list[str]) -> Path:
    """Where the hash of a function's preprocessed text is remembered: keyed by the bytes of the
    source and of its header (what it includes besides the system's), the preprocessing command
    (function, defines, $CC), the compiler found on the path (its location and time) and the
    include-path variables."""
    header = source.with_suffix(".h")
    found = shutil.which(command[0])
    stamp = f"{found}:{os.stat(found).st_mtime_ns}" if found else command[0]
    paths = "\0".join(os.environ.get(v, "") for v in ("CPATH", "C_INCLUDE_PATH"))
    h = hashlib.sha256("\0".join([_file_digest(source), _file_digest(header), *command[:-1], stamp, paths]).encode())
    return cache_dir() / "keys" / "preprocessed" / h.hexdigest()[:32]


def _file_digest(path: Path) -> str:
    """sha256 of a file's bytes ("" when there is none), read once per version of the file
    (a library's functions share their source and header)."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return ""
    return _digest_of(path, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=64)
def _digest_of(path: Path, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _read_memo(memo: Path) -> str | None:
    """The remembered text hash, or None (missing, unreadable or not a sha256: preprocess again)."""
    try:
        digest = memo.read_bytes().decode("ascii").strip()
    except (OSError, UnicodeDecodeError):
        return None
    return digest if len(digest) == 64 and all(c in "0123456789abcdef" for c in digest) else None


def compile_functions(source: Path, functions, flags=CFLAGS, large=(), large_flags=None,
                      extra_sources=(), extra=(), defines=(), stem: str | None = None) -> Path:
    """A shared library of the named functions of a generated C file (and ``extra_sources``,
    compiled with ``flags`` and ``extra``), linked from one cached object per function, compiled
    in parallel on every core; the functions in ``large`` at ``large_flags`` (default: large_cflags()).  The library itself
    is cached under the hash of everything it is made of (verified on every use, ssmm/cache.py),
    named ``stem`` (default: the source's) and that hash."""
    compiler, named = _compiler()
    functions = list(functions)
    large_flags = large_cflags() if large_flags is None else tuple(large_flags)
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
