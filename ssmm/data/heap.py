"""Freed memory handed back to the system between the stages of a long log's analysis (issue 30:
its peak).  NumPy's arrays of a long log's columns (a few MB each) come from the C heap, and
glibc keeps what they free for reuse, in pieces the next stage's differently sized arrays do
not fit: ``trim`` returns the free pages (glibc's malloc_trim).  Elsewhere (no glibc) it does
nothing.  The numbers computed never depend on it."""
from __future__ import annotations

import ctypes


def _malloc_trim():
    try:
        return ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError, TypeError):      # not glibc (macOS, musl without it, Windows)
        return None


_TRIM = _malloc_trim()


def trim() -> None:
    """Return the heap's free pages to the system (when the C library can)."""
    if _TRIM is not None:
        _TRIM(0)
