"""A measured log's sidecar: its name (``LOG.ssmm-meta.json``; the names it had before still
read), and its metadata validated (payload, ground) or, in a file of an old name that holds
none, ignored with a notice (docs/identification.md, "Measured logs")."""
from __future__ import annotations

import json
import math
from pathlib import Path

from .errors import LogError
from .log_format import META_KEYS, sidecar_name

IGNORED = "_ignored"                 # read_meta's key for the notice of an old-name file it ignored
MAX_PAYLOAD = 1e6                    # kg: above any machine's payload (a typo, or a hostile number)


def old_sidecars(path: Path) -> list[Path]:
    """The names sidecars had before (``LOG.json``, ``LOG.csv.json``): still read."""
    path = Path(path)
    return [p for p in (path.with_suffix(".json"), path.with_name(path.name + ".json")) if p != path]


def sidecar_path(path: Path) -> Path | None:
    """The sidecar a log is read with: ``LOG.ssmm-meta.json``, else an old name."""
    for p in (sidecar_name(path), *old_sidecars(path)):
        if p != Path(path) and p.is_file():
            return p
    return None


def read_meta(path: Path) -> dict:
    """The log's metadata (``{}`` without a sidecar).  A sidecar of the current name that
    is not a JSON object is an error; a file of an old name that is empty, not JSON, not an
    object or has none of the sidecar keys is someone else's file: ignored, with the notice
    under ``IGNORED`` (parse_log moves it to the log's notices)."""
    side = sidecar_path(path)
    if side is None:
        return {}
    old = side != sidecar_name(path)
    try:
        meta = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        if old:
            return _ignored(side, path, "empty" if _empty(side) else "not valid JSON")
        raise LogError(f"{side}: not valid JSON ({str(exc).splitlines()[0]})") from None
    if not isinstance(meta, dict):
        if old:
            return _ignored(side, path, "not a JSON object")
        raise LogError(f"{side}: expected a JSON object")
    if old and not set(meta) & META_KEYS:
        return _ignored(side, path, "none of the sidecar's keys")
    if "payload" in meta:
        p = meta["payload"]
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not math.isfinite(p) or p < 0:
            raise LogError(f"{side}: payload: expected a mass >= 0 in kg, got {p!r}")
        if p > MAX_PAYLOAD:
            raise LogError(f"{side}: payload: {p!r} kg is more than any machine carries (at most {MAX_PAYLOAD:g} kg)")
    if "ground" in meta:
        g = meta["ground"]
        if (not isinstance(g, list) or len(g) != 7
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in g)):
            raise LogError(f"{side}: ground: expected 7 numbers [z0, slope_x, slope_y, bump_height, "
                           "bump_x, bump_y, bump_sigma]")
    return meta


def _empty(p: Path) -> bool:
    try:
        return p.stat().st_size == 0
    except OSError:
        return False


def _ignored(side: Path, log: Path, why: str) -> dict:
    return {IGNORED: f"{side.name}: not this log's metadata ({why}); ignored (a sidecar is "
                     f"{sidecar_name(log).name})"}
