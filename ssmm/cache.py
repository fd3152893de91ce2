"""The cache (``$SSMM_CACHE`` or ~/.cache/ssmm): entries that heal.

Every cached file (a compiled library, a generated module's bytecode, a synthetic log) is written atomically
(temporary file + rename) and has a record beside it, ``<name>.sha256``: JSON with
its size and sha256.  ``entry(path, build, what)`` returns the path of a verified
entry: when the file is missing, its record missing, or size or hash disagree (a
truncated, 0-byte or overwritten file), the entry is rebuilt — with a one-line
notice on stderr when something was there — and never loaded as it is.  Builders
of one entry are serialised by a lock file (``<name>.lock``, flock), so two
processes building it at once do not corrupt it; the second finds it built.  A builder
killed by a signal leaves no entry (only the renamed, recorded file is one) and its
temporary file is removed by the next builder.

Model variants (folders) are verified by their manifest (ssmm/sim/variants.py).

``ssmm cache --info`` lists the entries and checks each; ``--clear`` empties the cache.
"""
from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

from derive.errors import InputError

from .transaction import write_atomic

RECORD = ".sha256"


class CacheError(InputError):
    """The cache folder cannot be one (the environment variable that chose it is named)."""


def cache_dir() -> Path:
    """$SSMM_CACHE (made absolute: a compiled library is loaded by its full path) or
    ~/.cache/ssmm when it is unset or empty; a path that exists and is no folder is a
    CacheError naming the variable."""
    env = os.environ.get("SSMM_CACHE")
    root = Path(env or Path.home() / ".cache" / "ssmm").absolute()
    if root.exists() and not root.is_dir():
        where = f"SSMM_CACHE={env}" if env else str(root)
        raise CacheError(f"{where}: exists and is not a folder (the cache needs a folder: set SSMM_CACHE to one)")
    return root


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def record_path(path: Path) -> Path:
    return path.with_name(path.name + RECORD)


def problem(path: Path) -> str | None:
    """None when path is a verified entry, else what is wrong with it."""
    path = Path(path)
    if not path.is_file():
        return "missing"
    try:
        rec = json.loads(record_path(path).read_text(encoding="utf-8"))
        size, sha = int(rec["size"]), str(rec["sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return "no valid record of its size and hash"
    st = path.stat().st_size
    if st != size:
        return f"{st} bytes, {size} recorded (truncated or overwritten)"
    if _digest(path) != sha:
        return "content hash differs from the record"
    return None


def record(path: Path) -> None:
    """Write the record of path (its size and hash), atomically."""
    path = Path(path)
    write_atomic(record_path(path), json.dumps({"size": path.stat().st_size, "sha256": _digest(path)}) + "\n")


def notice(what: str, why: str):
    print(f"ssmm: note: cached {what} is unusable ({why}); rebuilding it", file=sys.stderr)


@contextlib.contextmanager
def lock(path: Path):
    """An exclusive lock for building the entry at path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path.with_name(path.name + ".lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _remove_stale_temporaries(path: Path) -> None:
    """A builder killed by a signal leaves its temporary file (``.<name>.<random>``); with the
    entry's lock held no other builder is writing one, so any such file is litter."""
    for p in path.parent.glob(f".{path.name}.*"):
        with contextlib.suppress(OSError):
            p.unlink()


def _remove_any(path: Path) -> None:
    """Whatever stands at path (a file, a link, a whole folder), so that an entry can be put there."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink()


def entry(path: Path, build, what: str) -> Path:
    """The verified cache file at path; build(tmp_path) writes it when needed (into a
    temporary file that is renamed into place and recorded)."""
    path = Path(path)
    if problem(path) is None:
        return path
    with lock(path):
        why = problem(path)
        if why is None:                 # another process built it meanwhile
            return path
        if why != "missing":
            notice(what, why)
        elif path.exists() or path.is_symlink():     # a folder, a dangling link ... where a file belongs
            notice(what, "not a regular file")
            _remove_any(path)
        _remove_stale_temporaries(path)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
        os.close(fd)
        try:
            build(Path(tmp))
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.chmod(tmp, 0o644)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(record_path(path))
            os.replace(tmp, path)
            record(path)
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
    return path


def usable(paths, what: str) -> bool:
    """True when every file of a cache entry (e.g. a log and its sidecar) is verified;
    a damaged one gets the notice (the caller rebuilds and calls ``record``)."""
    whys = [problem(p) for p in paths]
    bad = [w for w in whys if w not in (None, "missing")]
    if bad:
        notice(what, bad[0])
    return not any(whys)


# --- ssmm cache ---------------------------------------------------------------------------

def info(root: Path | None = None) -> list[dict]:
    """One dict per entry: kind, name, size, status ('ok' or the problem)."""
    root = Path(root) if root is not None else cache_dir()
    out = []
    if not root.is_dir():
        return out
    for p in sorted(root.rglob("*")):
        if not p.is_file() or p.name.endswith((RECORD, ".lock")) or p.name.startswith("."):
            continue
        rel = p.relative_to(root)
        if rel.parts[0] == "regenerate":        # which content each source hash produced (ssmm/io.py)
            continue
        if rel.parts[0] == "variants":
            if rel.parts[1] == "models":
                continue
            if p.name.startswith("manifest_"):
                ok = _variant_ok(p.parent)
                size = sum(f.stat().st_size for f in p.parent.rglob("*") if f.is_file())
                out.append({"kind": "model variant", "name": rel.parent.as_posix(), "size": size,
                            "status": "ok" if ok else "incomplete (manifest and files differ)"})
            continue
        if p.suffix == ".c":
            continue
        kind = ("library" if p.suffix == ".so" else "bytecode" if p.suffix == ".marshal"
                else "result" if rel.parts[0] == "fleet" else "log" if p.suffix in (".csv", ".json") else "file")
        out.append({"kind": kind, "name": rel.as_posix(), "size": p.stat().st_size,
                    "status": problem(p) or "ok"})
    return out


def _variant_ok(folder: Path) -> bool:
    from derive.emit.render import verified_manifest   # lazy: the emitter (Jinja2) only for `ssmm cache`
    return any(verified_manifest(mf) is not None for mf in folder.glob("manifest_*.json"))


def clear(root: Path | None = None) -> int:
    """Remove every entry; returns the number of files removed."""
    root = Path(root) if root is not None else cache_dir()
    if not root.is_dir():
        return 0
    n = sum(1 for p in root.rglob("*") if p.is_file())
    for p in root.iterdir():
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
    return n


def add_parser(sub, add):
    c = add("cache", cmd_cache, "show (--info) or empty (--clear) the cache of compiled code, "
            "model variants, synthetic logs and fleet identification results")
    g = c.add_mutually_exclusive_group()
    g.add_argument("--info", action="store_true", help="list the entries and verify each (default)")
    g.add_argument("--clear", action="store_true", help="remove every entry")


def cmd_cache(args) -> int:
    root = cache_dir()
    if args.clear:
        n = clear(root)
        print(f"cache {root}: removed {n} file(s)")
        return 0
    rows = info(root)
    bad = [r for r in rows if r["status"] != "ok"]
    print(f"cache {root}: {len(rows)} entr{'y' if len(rows) == 1 else 'ies'}, "
          f"{sum(r['size'] for r in rows) / 1e6:.1f} MB, {len(bad)} unusable (rebuilt on next use)")
    for r in rows:
        print(f"  {r['kind']:13s} {r['size'] / 1e6:8.2f} MB  {r['status']:4s}  {r['name']}")
    return 0
