"""Identification of many logs on a Dask cluster, resumable.

Every log is identified exactly as ``ssmm identify LOG --json`` does it alone
(``read_log`` -> ``identify`` -> ``public``, ssmm/data/identify/), one task per
log on a worker; the per-log JSON text is the single-log command's output, byte
for byte.  Results are cached in ``$SSMM_CACHE/fleet/identify/`` (verified records
and build locks of ssmm/cache.py), keyed by

    sha256(log file bytes, its sidecar's bytes,
           the model's input hash (model file, derive/, templates),
           the identification settings, the identification code ssmm/data/**/*.py)

and written by the client as each task returns, so a run killed half-way (or a
worker lost) keeps every finished log, and a rerun — or a run with new logs —
submits only what is missing.  A log whose identification fails (a bad file, a
worker that dies on it) is reported with its error; it is not cached (a rerun
tries it again) and does not stop the others.
"""
from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from derive.emit.render import input_hash
from derive.model import load_model

from .. import bag as _bag, cache  # noqa: F401  (bag: registers the ROS 2 bag as a log source in the workers)
from ..cache import _digest as _file_digest, cache_dir
from ..data.identify import identify, public
from ..data.log_sidecar import sidecar_path
from ..data.logs import read_log
from ..errors import UsageError
from .cluster import describe_error, run

LOG_GLOB = "*.csv"
CODE_DIR = Path(__file__).resolve().parents[1] / "data"


@dataclass
class LogResult:
    path: Path
    machine: str
    key: str
    json: str | None = None            # the single-log --json text (without the newline)
    error: str | None = None
    notices: list = field(default_factory=list)
    cached: bool = False
    seconds: float = 0.0

    @property
    def result(self) -> dict | None:
        return json.loads(self.json) if self.json is not None else None


# --- which logs ----------------------------------------------------------------------------
def find_logs(paths, exclude: Path | None = None) -> list[Path]:
    """The logs named: files as given, folders searched for *.csv (recursively; hidden
    entries, identify reports and ``exclude`` — the output folder — left out)."""
    out, seen = [], set()
    ex = Path(exclude).resolve() if exclude is not None else None
    for p in map(Path, paths):
        if p.is_dir():
            found = []
            for f in sorted(p.rglob(LOG_GLOB)):
                rel = f.relative_to(p).parts
                if (not f.is_file() or any(s.startswith(".") or s.endswith(".report") for s in rel)
                        or (ex is not None and ex in f.resolve().parents)):
                    continue
                found.append(f)
            if not found:
                raise UsageError(f"{p}: no logs ({LOG_GLOB}) in this folder")
        elif p.is_file():
            found = [p]
        else:
            raise UsageError(f"{p}: no such log file or folder")
        for f in found:
            r = f.resolve()
            if r not in seen:
                seen.add(r)
                out.append(f)
    return out


def machine_id(path: Path) -> str:
    """The sidecar's "machine" (or "machine_id") when it has one, else the file name's stem."""
    side = sidecar_path(Path(path))
    if side is not None:
        try:
            meta = json.loads(side.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError):
            meta = None            # the log's own read reports the broken sidecar
        if isinstance(meta, dict):
            for k in ("machine", "machine_id"):
                if isinstance(meta.get(k), (str, int)) and str(meta[k]).strip():
                    return str(meta[k]).strip()
    return Path(path).stem


# --- the cache key -------------------------------------------------------------------------
def fingerprint(model, settings) -> str:
    """What every log's result depends on besides the log: model, settings, code."""
    h = hashlib.sha256(b"identify\0" + input_hash(model).encode() + b"\0" + repr(settings).encode())
    for f in sorted(CODE_DIR.rglob("*.py")):        # (ssmm/data/ and its packages: identify/)
        h.update(f.relative_to(CODE_DIR).as_posix().encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def log_key(path: Path, fp: str) -> str:
    side = sidecar_path(Path(path))
    parts = [fp, _file_digest(path), _file_digest(side) if side is not None else "-"]
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()


def cache_path(key: str) -> Path:
    return cache_dir() / "fleet" / "identify" / key[:2] / f"{key}.json"


def load_cached(key: str) -> dict | None:
    p = cache_path(key)
    if not cache.usable([p], f"identification result {p.name}"):
        return None
    try:
        rec = json.loads(p.read_text(encoding="utf-8"))
        return rec if isinstance(rec.get("json"), str) else None
    except (OSError, ValueError, AttributeError):
        return None


def store(key: str, rec: dict) -> None:
    """The result as a verified cache entry (atomic write + record, under the entry's lock)."""
    text = json.dumps(rec, sort_keys=True)
    cache.entry(cache_path(key), lambda tmp: tmp.write_text(text, encoding="utf-8"),
                "identification result")


# --- the task (runs on a worker) ----------------------------------------------------------
_MODELS: dict = {}


def identify_log(path: str, model_path: str, model_digest: str, settings) -> dict:
    """One log, as ``ssmm identify LOG --json``: {"json": text, "notices": [...], "seconds"},
    or {"error": "Class: message"} when it fails (a bad log is a result, not a task failure)."""
    t0 = time.perf_counter()
    try:
        return {**_identify(path, model_path, model_digest, settings), "seconds": time.perf_counter() - t0}
    except Exception as exc:
        return {"error": describe_error(exc)}


def _identify(path, model_path, model_digest, settings) -> dict:
    key = (model_path, model_digest)
    if key not in _MODELS:
        _MODELS.clear()
        _MODELS[key] = load_model(model_path)
    log = read_log(path, model=_MODELS[key], extra=False)
    res = identify(log, _MODELS[key], settings)
    return {"json": json.dumps(public(res), sort_keys=True), "notices": list(log.notices)}


# --- the run -------------------------------------------------------------------------------
def identify_many(logs: list[Path], model_path: Path, settings, client=None, progress=None) -> list[LogResult]:
    """Identify every log (cached ones from the cache); results in the order of ``logs``.
    ``client``: a callable returning a context manager that gives a distributed.Client
    (``cluster.client``; entered only when something is left to do), or None: serially
    in this process.  ``progress(total, already_done)`` returns a callable(ok) or None."""
    model = load_model(model_path)
    fp = fingerprint(model, settings)
    digest = hashlib.sha256(Path(model_path).read_bytes()).hexdigest()
    results = [LogResult(Path(p), machine_id(p), log_key(p, fp)) for p in logs]
    todo = []
    for r in results:
        rec = load_cached(r.key)
        if rec is not None:
            r.json, r.notices, r.seconds, r.cached = rec["json"], rec.get("notices", []), rec.get("seconds", 0.0), True
        else:
            todo.append(r)
    if not todo:
        return results
    args = ([str(r.path) for r in todo], str(model_path), digest, settings)

    def bar():          # drawn once the cluster is up (an unreachable scheduler prints one line)
        return progress(len(results), len(results) - len(todo)) if progress else None
    if client is None:
        _collect(todo, _serial(*args), bar())
    else:
        with client() as c:
            _collect(todo, run(c, identify_log, *args, key_prefix=f"identify-{fp[:8]}"), bar())
    return results


def _collect(todo, outcomes, bar):
    """Record each outcome as it arrives (a finished log is cached at once)."""
    for i, (status, value) in outcomes:
        r = todo[i]
        if status == "ok" and "error" not in value:
            r.json, r.notices, r.seconds = value["json"], value["notices"], value["seconds"]
            store(r.key, value)
        else:
            r.error = value["error"] if status == "ok" else value
        if bar is not None:
            bar(r.error is None)


def _serial(paths, model_path, digest, settings):
    for i, path in enumerate(paths):
        yield i, ("ok", identify_log(path, model_path, digest, settings))
