"""Streams of different rates and stamps -> one uniform time grid, with the recording's
faults counted.

Grid: from the latest first stamp to the earliest last stamp of all streams, one sample
every 1/rate (the map's ``[clock] rate``; 0: the shorter median interval of the pose and joint
streams), in
integer nanoseconds.  Each stream is interpolated linearly between its two bracketing
messages — the attitude by slerp (scipy.spatial.transform) — and a grid time that falls on
a message's stamp takes that message's values unchanged (a bag written from a uniform log
comes back exactly).

Faults, per stream (the interval thresholds are the measured-log reader's, ssmm/data/logs.py):

* dropped messages: an interval longer than 1.5 median intervals but not a gap; the
  missing messages (interval / median - 1, rounded) are interpolated across;
* gaps: an interval longer than GAP_FACTOR medians and GAP_MIN seconds; grid times inside it
  are left out of the log (the log reader then uses its longest gap-free stretch);
* clock jumps: the header stamp advances by more than the gap threshold more or less than
  the record time does (a clock set or skewed while recording).  Stamps going backwards
  are refused when read (ssmm/bag/read.py).
"""
from __future__ import annotations

import numpy as np

from ..data.log_format import GAP_FACTOR, GAP_MIN
from .errors import BagError

DROP_FACTOR = 1.5


def _median_interval(stamp: np.ndarray) -> int:
    return int(np.median(np.diff(stamp))) if len(stamp) > 1 else 0


def faults(table: str, s) -> dict:
    """Dropped messages, gaps and clock jumps of one stream (times in s)."""
    d = np.diff(s.stamp)
    med = _median_interval(s.stamp)
    gap_ns = max(GAP_FACTOR * med, GAP_MIN * 1e9)
    gap = d > gap_ns
    hole = (d > DROP_FACTOR * med) & ~gap
    dropped = int(np.sum(np.rint(d[hole] / med) - 1)) if med else 0
    jumps = []
    if s.header is not None:
        skew = np.diff(s.header) - np.diff(s.receive)
        for k in np.flatnonzero(np.abs(skew) > gap_ns):
            jumps.append({"at": float(s.stamp[k + 1] / 1e9), "jump": float(skew[k] / 1e9)})
    return {"table": table, "topic": s.topic, "messages": int(len(s.stamp)),
            "rate": float(1e9 / med) if med else 0.0,
            "dropped": dropped, "holes": int(hole.sum()),
            "gaps": [{"at": float(s.stamp[k] / 1e9), "length": float(d[k] / 1e9)} for k in np.flatnonzero(gap)],
            "clock_jumps": jumps}


# samples of a resampled log above which an import is refused before it allocates (each
# sample holds some 40 columns, interpolated per stream: ~4 kB of work memory a sample)
MAX_SAMPLES = 10_000_000


def grid(streams: dict, rate: float, where: str) -> np.ndarray:
    """Uniform grid (int64 ns) over the time all streams cover; refused in one line when it
    would exceed MAX_SAMPLES."""
    start = max(int(s.stamp[0]) for s in streams.values())
    stop = min(int(s.stamp[-1]) for s in streams.values())
    # default: the faster of the pose and the joints (the torques are what identification reads most)
    period = round(1e9 / rate) if rate > 0 else min(
        (p for p in (_median_interval(streams[t].stamp) for t in ("pose", "joints") if t in streams) if p > 0),
        default=0)
    if period <= 0:
        raise BagError(f"{where}: the pose topic has a single message; nothing to resample")
    if stop < start:
        raise BagError(f"{where}: the topics do not overlap in time (the latest starts at {start / 1e9:.9f} s, "
                       f"the earliest ends at {stop / 1e9:.9f} s)")
    n = (stop - start) // period + 1
    if n > MAX_SAMPLES:
        raise BagError(f"--rate: {1e9 / period:.6g} Hz over {(stop - start) / 1e9:.6g} s is {n:.3g} samples "
                       f"(~{n * 4e3 / 2**30:.3g} GiB to resample), above the limit of {MAX_SAMPLES:.3g}: "
                       "choose a lower rate")
    return start + period * np.arange(n, dtype=np.int64)


def brackets(stamp: np.ndarray, g: np.ndarray):
    """(i, w, inside_gap): g lies between stamp[i] and stamp[i + 1] at fraction w."""
    i = np.clip(np.searchsorted(stamp, g, side="right") - 1, 0, max(len(stamp) - 2, 0))
    if len(stamp) == 1:
        return i, np.zeros(len(g)), np.zeros(len(g), dtype=bool)
    span = stamp[i + 1] - stamp[i]
    w = (g - stamp[i]) / span
    gap_ns = max(GAP_FACTOR * _median_interval(stamp), GAP_MIN * 1e9)
    return i, w, (span > gap_ns) & (w > 0) & (w < 1)


def linear(v: np.ndarray, i: np.ndarray, w: np.ndarray) -> np.ndarray:
    v0, v1 = v[i], v[np.minimum(i + 1, len(v) - 1)]
    out = v0 + w[:, None] * (v1 - v0)
    out[w == 1] = v1[w == 1]
    return out


def slerp(q: np.ndarray, i: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) along the shortest arc between the bracketing messages;
    at a message's stamp its own quaternion, sign included."""
    from scipy.spatial.transform import Rotation  # lazy: SciPy only when a bag is resampled
    q0, q1 = q[i], q[np.minimum(i + 1, len(q) - 1)]
    out = q0.copy()
    out[w == 1] = q1[w == 1]
    mid = (w > 0) & (w < 1)
    if mid.any():
        r0 = Rotation.from_quat(q0[mid])
        rel = (r0.inv() * Rotation.from_quat(q1[mid])).as_rotvec()
        qm = (r0 * Rotation.from_rotvec(w[mid, None] * rel)).as_quat()
        qm[np.sum(qm * q0[mid], axis=1) < 0] *= -1          # the hemisphere of the earlier message
        out[mid] = qm
    return out


def resample(streams: dict, rate: float, where: str) -> tuple[np.ndarray, dict]:
    """(grid stamps in ns, {table: {role: (M, k)}}) with the grid times inside a gap of any
    stream left out."""
    g = grid(streams, rate, where)
    keep = np.ones(len(g), dtype=bool)
    parts = {}
    for table, s in streams.items():
        i, w, in_gap = brackets(s.stamp, g)
        keep &= ~in_gap
        parts[table] = (i, w)
    g = g[keep]
    out = {}
    for table, s in streams.items():
        i, w = (x[keep] for x in parts[table])
        out[table] = {role: (slerp if role == "orientation" else linear)(v, i, w) for role, v in s.values.items()}
    return g, out
