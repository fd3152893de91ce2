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


def put_window(out: Assembled, grid, s, a: int, b: int, skip: int, extras=None) -> None:
    """The computed arrays of a window's signals s (its rows [skip, skip + b - a), the log's [a, b))
    into `out`: the states (``Grid.computed``) and, of the derived quantities, `extras` (None: all)."""
    for name in grid.computed:
        out.put(name, getattr(s, name), a, b, skip)
    for k, x in s.extras.items():
        if extras is None or k in extras:
            for i, xi in (enumerate(x) if isinstance(x, tuple) else ((None, x),)):
                out.put((k, i), xi, a, b, skip)


def assembled(out: Assembled, grid, model, geom):
    """The whole log's Signals (signals.py) from the windows' arrays (``put_window``); `grid`: its ``Grid``."""
    A = out.arrays
    ex = {}
    for key, x in A.items():
        if isinstance(key, tuple):          # an extra (k, None), or the i-th array of a tuple (k, i)
            k, i = key
            ex[k] = x if i is None else ex.get(k, ()) + (x,)
    return grid.signals(model, geom, A["v"], A["vdot"], A.get("tau", A["tau_logged"]), A["tau_logged"],
                        A["id"], A.get("acc"), ex, 0, grid.n)
