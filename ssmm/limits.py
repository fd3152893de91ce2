"""The size of a run, checked before it starts.

Every command that could run for hours or fill the memory estimates its size first
(integration steps, runs, bootstrap replicates, worker processes, bytes) and refuses,
in one line naming the option, its value and the estimate, a size above the limit.
A limit is raised explicitly with its environment variable::

    SSMM_MAX_STEPS=1e10 ssmm simulate --scenario long.toml --out long.csv

| limit | variable | default |
|---|---|---|
| integration steps of one simulation (settling included) | ``SSMM_MAX_STEPS`` | 1e8 |
| integration steps in one control period (the C loop returns between periods) | ``SSMM_MAX_STEPS_PER_PERIOD`` | 1e5 |
| runs of a sweep | ``SSMM_MAX_RUNS`` | 1e5 |
| bootstrap replicates of an identification | ``SSMM_MAX_BOOTSTRAP`` | 1e4 |
| worker processes of a local Dask cluster | ``SSMM_MAX_WORKERS`` | 4 per core |
| memory a run's arrays may take | ``SSMM_MAX_MEMORY`` (bytes) | half the machine's RAM |
"""
from __future__ import annotations

import math
import os

from .errors import UsageError


def _cores() -> int:
    return max(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1, 1)


def _ram() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8e9


DEFAULTS = {
    "steps": ("SSMM_MAX_STEPS", lambda: 1e8),
    "steps_per_period": ("SSMM_MAX_STEPS_PER_PERIOD", lambda: 1e5),
    "runs": ("SSMM_MAX_RUNS", lambda: 1e5),
    "bootstrap": ("SSMM_MAX_BOOTSTRAP", lambda: 1e4),
    "workers": ("SSMM_MAX_WORKERS", lambda: 4.0 * _cores()),
    "memory": ("SSMM_MAX_MEMORY", lambda: _ram() / 2),
}


def limit(kind: str) -> tuple[float, str]:
    """(the limit, its environment variable); a variable that is not a positive number
    is a UsageError naming it."""
    var, default = DEFAULTS[kind]
    text = os.environ.get(var)
    if text is None or not text.strip():
        return default(), var
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise UsageError(f"{var}: expected a positive number, got {text!r}")
    return value, var


def size(x: float) -> str:
    """A count as people write it: 4000, 3.5e+12."""
    return f"{x:.0f}" if x < 1e6 else f"{x:.3g}"


def nbytes(x: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if x >= scale:
            return f"{x / scale:.3g} {unit}"
    return f"{x:.0f} B"


def check(kind: str, where: str, estimate: float, what: str, shown=size) -> None:
    """Refuse ``estimate`` above the limit of ``kind``: ``where`` names the option and its
    value (``--bootstrap: 100000000``), ``what`` says what is counted."""
    top, var = limit(kind)
    if not estimate <= top:                       # nan and inf are refused too
        raise UsageError(f"{where}: {shown(estimate)} {what}, above the limit {shown(top)} "
                         f"(set {var} to raise it)")
