"""A long log's signals a window of rows at a time (issue 30: memory ~ a window, not the file).

Every quantity of signals.py at a sample reads the log within a few smoothing windows of it
(Savitzky–Golay filters, a convolution over the wheel-lift window, row-wise kinematics and
inverse dynamics) — the exceptions (the active drive lag's recursion) are computed on the whole
grid first.  A window computes rows [lo, hi) and keeps [a, b): ``MARGIN`` smoothing windows on
each side that lie in the same stretch, never across a gap (the stretch's own edge is the edge
the whole computation has).  The kept rows are then the numbers of the whole computation, bit
for bit (tests/test_windows.py)."""
from __future__ import annotations

import numpy as np

ROWS = 1 << 15       # kept rows of a window
MARGIN = 4           # smoothing windows of margin on each side (the deepest chain reads ~3)


def spans(bounds, n: int, margin: int, rows: int | None = None):
    """[(lo, hi, a, b)]: windows computing rows [lo, hi) and keeping [a, b); the kept ranges
    tile [0, n).  A window's rows outside [a, b) extend at most `margin` rows into the stretches
    of a and b - 1, and stop at their edges (so the stretch pieces of a window are each at
    least `margin` rows long, or a whole stretch)."""
    rows = rows or ROWS
    if n <= rows:
        return [(0, n, 0, n)]
    starts = np.array([lo for lo, _ in bounds])
    ends = np.array([hi for _, hi in bounds])
    out = []
    for a in range(0, n, rows):
        b = min(a + rows, n)
        first, last = np.searchsorted(ends, a, "right"), np.searchsorted(ends, b - 1, "right")
        out.append((max(a - margin, int(starts[first])), min(b + margin, int(ends[last])), a, b))
    return out


def clipped(bounds, lo: int, hi: int):
    """The stretches' bounds within rows [lo, hi), relative to lo (the pieces overlapping it)."""
    return tuple((max(s, lo) - lo, min(e, hi) - lo) for s, e in bounds if s < hi and e > lo)


class Assembled:
    """Whole-length arrays filled a window's kept rows at a time (``put``); the first window's
    array gives each entry's shape and type."""

    def __init__(self, n: int):
        self.n, self.arrays = n, {}

    def put(self, key, x, a: int, b: int, skip: int):
        """Rows [a, b) of entry `key` from x's rows [skip, skip + b - a)."""
        if key not in self.arrays:
            self.arrays[key] = np.empty((self.n,) + np.shape(x)[1:], np.result_type(x))
        self.arrays[key][a:b] = x[skip:skip + b - a]
