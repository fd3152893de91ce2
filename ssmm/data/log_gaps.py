"""Gaps and isolated spikes in a measured log (docs/identification.md, "Gaps and spikes"): the
stretches between gaps long enough for the residual's smoothing, the isolated spikes a sensor
fault leaves (each cut out like a one-sample gap), and the one notice line naming each.  Nothing
is interpolated: the residual smooths every stretch on its own (smoothing.py)."""
from __future__ import annotations

import math

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .errors import LogError
from .log_format import (GAP_FACTOR, GAP_MIN, IMU_COLUMNS, MOVING_MIN, MOVING_Z, SMOOTH_ORDER, SMOOTH_WINDOW,
                         SPIKE_ALONE, SPIKE_K, SPIKE_Z, STATE_COLUMNS, STRETCH_WINDOWS)


def _fail(path, msg):
    raise LogError(f"{path}: {msg}")


def smoothing_samples(dt: float, window: float = SMOOTH_WINDOW, polyorder: int = SMOOTH_ORDER) -> int:
    """The Savitzky-Golay window in samples (odd, at least polyorder + 2) of the residual's
    smoothing and differentiation (ssmm/data/smoothing.py)."""
    w = int(round(window / dt)) | 1
    return max(w, polyorder + 2 + ((polyorder + 2) % 2 == 0))


def samples_needed(dt: float, window: float = SMOOTH_WINDOW, polyorder: int = SMOOTH_ORDER) -> int:
    """Samples a stretch must hold to be smoothed on its own: STRETCH_WINDOWS windows (the
    filter's edges, half a window each side, are cut; most of the stretch stays)."""
    return STRETCH_WINDOWS * smoothing_samples(dt, window, polyorder)


def split_stretches(t, dt) -> tuple[list[tuple[int, int]], np.ndarray]:
    """([(lo, hi)] row ranges without a gap, the rows k after which a gap follows).  A gap: an
    interval over GAP_FACTOR median intervals and over GAP_MIN s."""
    med = float(np.median(dt))
    gaps = np.flatnonzero((dt > GAP_FACTOR * med) & (dt > GAP_MIN))
    bounds = [0, *(int(k) + 1 for k in gaps), len(t)]
    return list(zip(bounds[:-1], bounds[1:])), gaps


def _neighbour_line(t, x, k: int, idx=None):
    """The least-squares line through the 2k neighbours of interior samples i (k..n-k-1, or
    those of `idx`, positions into that range), i itself left out: (its value at t_i, the RMS
    of the neighbours about it with 2k - 2 degrees of freedom: the local roughness).  On a
    uniform grid the value is the neighbours' mean (symmetric positions), a linear filter; the
    roughness is computed where asked only (it costs a window per sample)."""
    n = len(x)
    if idx is None and np.ptp(np.diff(t)) <= 1e-3 * float(np.median(np.diff(t))):
        kern = np.r_[np.ones(k), 0.0, np.ones(k)] / (2 * k)
        return np.correlate(x, kern, mode="valid"), None
    nb = np.r_[0:k, k + 1:2 * k + 1]
    idx = np.arange(n - 2 * k) if idx is None else np.asarray(idx)
    X = sliding_window_view(x, 2 * k + 1)[idx]
    T = sliding_window_view(t - t[0], 2 * k + 1)[idx]
    xn, tn = X[:, nb], T[:, nb]
    xm, tm = xn.mean(axis=1, keepdims=True), tn.mean(axis=1, keepdims=True)
    dtn = tn - tm
    slope = np.sum(dtn * (xn - xm), axis=1, keepdims=True) / np.sum(dtn * dtn, axis=1, keepdims=True)
    r = np.sqrt(np.sum((xn - xm - slope * dtn) ** 2, axis=1) / (2 * k - 2))
    return (xm + slope * (T[:, [k]] - tm))[:, 0], r


def find_spikes(t, cols: dict, stretches, k: int = SPIKE_K) -> list[tuple[int, str, float, float]]:
    """Isolated spikes: [(row, column, value, value its neighbours give)], by row.

    A Hampel-type test, column by column, within each stretch (never across a gap): the
    deviation e of a sample from the least-squares line through its 2k neighbours (a line, not
    a running median: on a monotone stretch -- a wheel angle -- the median is the sample itself
    and the deviations' scale collapses to zero), against the robust scale
    s = max(r, 1.4826 MAD(e) / sqrt(1 + 1/(2k))): r the neighbours' own roughness about their
    line (a burst, a step or ringing makes it large), the MAD over the stretch the column's
    noise (never below the CSV's 9-digit resolution).  A spike is |e| > SPIKE_Z s.  A physical
    transient (a wheel slipping, an impact, the controller answering it) moves several streams
    at once, a sensor fault one: a candidate is dropped when MOVING_MIN other columns deviate by
    more than MOVING_Z of their own MAD scale within one sample; and it must be alone in its
    column: no other sample within SPIKE_ALONE s (beyond the k its own deviation reaches)
    deviates by MOVING_Z (a train of contact impacts in an IMU is the machine's own).  Steps
    are no spikes (the neighbours do not lie on a line).  Only isolated spikes are found (two
    faulty samples within k of each other hide each other); the first and last k samples of a
    stretch are not tested."""
    out = []
    for lo, hi in stretches:
        if hi - lo < 2 * k + 3:
            continue
        tt = t[lo:hi]
        alone = max(int(round(SPIKE_ALONE / float(np.median(np.diff(tt))))), k + 1)
        # per column only its scale, where it moves and where it deviates: a column's deviations
        # are computed again (the same numbers) only where a candidate survives the veto, so that
        # a long log holds no deviation series of all its columns at once
        scale, moving, over = {}, {}, {}
        for c, x in cols.items():
            dev, scale[c] = _deviation(tt, x[lo:hi], k)
            g = dev / scale[c]
            moving[c] = np.maximum(g, np.maximum(np.r_[0.0, g[:-1]], np.r_[g[1:], 0.0])) > MOVING_Z
            over[c] = np.flatnonzero(dev > SPIKE_Z * scale[c])
        busy = np.sum(list(moving.values()), axis=0)
        for c, x in cols.items():
            cand = over[c][(busy - moving[c])[over[c]] < MOVING_MIN]
            if not cand.size:
                continue
            dev, _, fit = _deviation(tt, x[lo:hi], k, fit=True)
            _, r = _neighbour_line(tt, x[lo:hi], k, cand)
            g = dev / scale[c]
            for i in cand[dev[cand] > SPIKE_Z * np.maximum(r, scale[c])]:
                if not _alone(g, int(i), k, alone):
                    continue
                row = lo + k + int(i)
                out.append((row, c, float(x[row]), float(fit[i])))
    return sorted(out)


def _deviation(t, x, k: int, fit: bool = False):
    """(|e|, the robust scale s) of one column in one stretch (``find_spikes``): e the deviation
    of each interior sample from its neighbours' line; with `fit`, (|e|, s, the line's values)."""
    line, _ = _neighbour_line(t, x, k)
    e = x[k:len(x) - k] - line
    sc = 1.4826 * float(np.median(np.abs(e - np.median(e)))) / math.sqrt(1 + 1 / (2 * k))
    s = max(sc, 1e-9 * (1.0 + float(np.median(np.abs(x)))))
    return (np.abs(e), s, line) if fit else (np.abs(e), s)


def _alone(g, i: int, k: int, w: int) -> bool:
    """No deviation over MOVING_Z (scale units g) within w samples of i, beyond the k each side
    that i's own deviation reaches as a neighbour."""
    near = np.r_[g[max(i - w, 0):max(i - k, 0)], g[i + k + 1:i + w + 1]]
    return not (near > MOVING_Z).any()


def gap_free(path, t, dt, min_samples, window, notices):
    """(stretches used, samples a stretch needs): every stretch between gaps that holds
    ``samples_needed``; shorter ones are left out and named in the gap notice (one line).
    Nothing is interpolated: the residual smooths each stretch on its own."""
    med = float(np.median(dt))
    need = max(min_samples, samples_needed(med, window))
    stretches, gaps = split_stretches(t, dt)
    used, short = _long_enough(path, stretches, need, min_samples)
    if gaps.size:
        notices.append(_gap_notice(path, t, dt, gaps, used, short, need, med))
    return used, need


def without_spikes(path, cols, stretches, need, min_samples, notices, state=STATE_COLUMNS):
    """(rows used, breaks): the stretches cut at their isolated spikes (``find_spikes``; the
    spike's row left out, like a gap), the pieces shorter than `need` left out too; one
    notice line naming them."""
    spikes = find_spikes(cols["t"], {c: cols[c] for c in state[1:] + IMU_COLUMNS if c in cols}, stretches)
    if spikes:
        stretches, short = _long_enough(path, _cut(stretches, [r for r, *_ in spikes]), need, min_samples)
        notices.append(_spike_notice(path, spikes, short, need))
    rows = np.concatenate([np.arange(lo, hi) for lo, hi in stretches])
    breaks = tuple(int(b) for b in np.cumsum([hi - lo for lo, hi in stretches])[:-1])
    return rows, breaks


def _cut(stretches, rows):
    """The stretches with the given rows taken out (each such row ends one and starts the next)."""
    out = []
    rows = sorted(set(rows))
    for lo, hi in stretches:
        a = lo
        for r in rows:
            if lo <= r < hi:
                out.append((a, r))
                a = r + 1
        out.append((a, hi))
    return [(a, b) for a, b in out if b > a]


def _long_enough(path, stretches, need, min_samples):
    """(used, short): the stretches with at least `need` samples, the rest.  When none has,
    the longest is used alone if it has min_samples (the residual then names the window it
    lacks); else the log is refused."""
    used = [s for s in stretches if s[1] - s[0] >= need]
    if not used:
        lo, hi = max(stretches, key=lambda s: s[1] - s[0])
        if hi - lo < min_samples:
            _fail(path, f"column 't': no stretch between gaps has {min_samples} samples "
                        f"(longest: {hi - lo}, lines {lo + 2}..{hi + 1})")
        used = [(lo, hi)]
    return used, [s for s in stretches if s not in used]


def _lines(ranges, most: int = 4) -> str:
    """'lines 2..101, 103..300' (the first `most`, then how many more)."""
    txt = ", ".join(f"{lo + 2}..{hi + 1}" for lo, hi in ranges[:most])
    more = f" and {len(ranges) - most} more" if len(ranges) > most else ""
    return f"line{'s' if len(ranges) > 1 or ranges[0][1] - ranges[0][0] > 1 else ''} {txt}{more}"


def _gap_notice(path, t, dt, gaps, used, short, need, med) -> str:
    where = ", ".join(f"{float(dt[k]):.3g} s after line {k + 2} (t = {float(t[k]):.6g} s)" for k in gaps[:3])
    where += f" and {gaps.size - 3} more" if gaps.size > 3 else ""
    n_used = sum(hi - lo for lo, hi in used)
    out = (f"{path.name}: {gaps.size} gap(s) in the recording (median interval {med:.3g} s): {where}; "
           f"using {len(used)} stretch(es) without a gap, {_lines(used)} ({n_used} of {len(t)} samples), "
           "each smoothed and differentiated on its own, not interpolated across a gap")
    if short:
        out += f"; left out, shorter than {need} samples: {_lines(short)}"
    return out


def _spike_notice(path, spikes, short, need) -> str:
    per = {}
    for _, c, _, _ in spikes:
        per[c] = per.get(c, 0) + 1
    row, c, x, fit = spikes[0]
    out = (f"{path.name}: {len(spikes)} isolated spike(s) (over {SPIKE_Z:g} robust sigma off the line through "
           f"{2 * SPIKE_K} neighbours, no other stream moving) in " + ", ".join(f"{k} ({n})" for k, n in per.items())
           + f"; the first at line {row + 2}, column {c!r} = {x:.6g} (its neighbours give {fit:.6g}); "
           "left out of the fit like gaps (the stretch is cut there, not interpolated)")
    if short:
        out += f"; left out with them, shorter than {need} samples: {_lines(short)}"
    return out
