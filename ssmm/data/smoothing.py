"""The log on a uniform grid, stretch by stretch (a gap is never crossed), smoothed and
differentiated by Savitzky–Golay, and the first-order lag the drive's torques pass through."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.signal import lfilter, savgol_filter

from .errors import LogError
from .log_gaps import smoothing_samples
from .logs import Log

if TYPE_CHECKING:                 # (the options' home is the signals built on this module)
    from .signals import Options


def sg_window(dt, opts) -> int:
    """The Savitzky–Golay window in samples for the options' window and order."""
    return smoothing_samples(dt, opts.window, opts.polyorder)


def each_stretch(bounds, f, x):
    """f applied to every stretch [lo, hi) of x (axis 0) on its own, concatenated: no filter,
    lag or shift reaches across a gap."""
    if len(bounds) == 1:
        return f(x)
    return np.concatenate([f(x[lo:hi]) for lo, hi in bounds], axis=0)


def savgol(x, dt, opts, deriv=0):
    """Savitzky–Golay smoothing (derivative `deriv`) of x along axis 0: one stretch."""
    w = sg_window(dt, opts)
    return savgol_filter(x, w, opts.polyorder, deriv=deriv, delta=dt, axis=0, mode="interp")


def first_order_lag(u, T, dt):
    """y with T y' + y = u along axis 0, exact for u linear between samples; y(0) = u(0).
    Continuous in T: T -> 0 gives y = u."""
    if T <= 1e-12:
        return u.copy()
    a = math.exp(-dt / T)
    g = T / dt * (1 - a)
    b = [1 - g, g - a]
    zi = (1 - b[0]) * u[0]                   # steady state at u[0]: y = u[0]
    y, _ = lfilter(b, [1, -a], u, axis=0, zi=np.broadcast_to(zi, (1,) + u.shape[1:]).copy())
    return y


def uniform(log: Log, med: float | None = None):
    """(t, q, v, tau, acc, dt) of one stretch on a uniform grid of interval `med` (default its
    median interval; linear interpolation when its samples are not within 1 % of it)."""
    t = log.t
    dt = np.diff(t)
    med = float(np.median(dt)) if med is None else med
    if np.max(np.abs(dt - med)) <= 0.01 * med:
        return t, log.q, log.v, log.tau, log.acc, med
    tu = np.arange(t[0], t[-1] + 0.5 * med, med)
    tu = tu[tu <= t[-1]]

    def rs(a):
        return None if a is None else np.column_stack([np.interp(tu, t, a[:, k]) for k in range(a.shape[1])])
    q = rs(log.q)
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    return tu, q, rs(log.v), rs(log.tau), rs(log.acc), med


def stretches(log: Log, opts: Options):
    """(t, q, v, tau, acc, dt, bounds): the log's stretches without a gap, each on a uniform grid
    of the log's median interval (``uniform``), concatenated; bounds [(lo, hi)] locate them.
    A stretch shorter than three smoothing windows is left out (the reader already left out
    those too short for the default window; a longer --window needs more); none long enough:
    LogError."""
    dt = log.dt
    w = sg_window(dt, opts)
    parts = [uniform(log.slice(slice(lo, hi)), dt) for lo, hi in log.stretches]
    long = [p for p in parts if len(p[0]) >= 3 * w]
    if not long:
        n = max(len(p[0]) for p in parts)
        where = " in the longest stretch between gaps" if len(parts) > 1 else ""
        raise LogError(f"{log.path}: too few samples for the smoothing window: {n} rows{where}, at least {3 * w} "
                       f"needed (window {opts.window:g} s = {w} samples; see --window)")
    if len(long) == 1:
        t, q, v, tau, acc, _ = long[0]
        return t, q, v, tau, acc, dt, [(0, len(t))]
    ends = np.cumsum([len(p[0]) for p in long])
    cat = [None if long[0][k] is None else np.concatenate([p[k] for p in long]) for k in range(5)]
    return (*cat, dt, list(zip([0, *ends[:-1]], ends)))
