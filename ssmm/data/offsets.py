"""A channel's constant offset as evidence (identify's excess rule judges the spread; this the mean).

A residual whose mean stays away from zero is a missing effect as much as one whose spread
exceeds the sensors' floor: one tyre 3 % smaller leaves a constant traction offset, an arm's
joint compliance a constant torque offset, with a spread at the noise.  The mean of the final
residual of each channel is judged against its standard error over correlated samples —
the scatter of the means of contiguous blocks of ``BLOCK`` seconds (a smoothed, differentiated
noise has negative autocorrelation lobes that cancel in a mean; σ/√n_eff with Geyer's initial
positive sequence stops at the first and overstates the error 2–3× on the arm torque), or
σ/√n_eff for a log of fewer than ``MIN_BLOCKS`` blocks — and it counts when all hold:

* significant: |mean| / SE above the two-sided Student-t quantile (blocks − 1 degrees of
  freedom) of ``alpha`` / (number of channels) (the whiteness test's level, Bonferroni over
  the channels);
* practical: |mean| above ``OFFSET_MIN`` × the channel's noise floor (a long log makes any
  round-off offset significant).

* stable: with the smoothing window halved and doubled, the effects refitted, the mean
  keeps its sign and at least ``STABLE`` of its size (a constant of the machine does not
  depend on the differentiation; the smoothing's own bias does — products of smoothed
  states, kinks of a triangular arm profile: on a no-effect log with the arm at constant
  speed the arm's mean goes −83 / −103 / −1.4 N·m with the window ×½ / ×1 / ×2, an arm
  compliance's −21.1 / −21.3 / −21.8 N·m).  The IMU channels are not judged by their mean:
  a constant IMU offset is imu_bias, which the selection tries.

Only the channels no selected effect acts on are judged: an effect's own channels keep what
its estimate leaves (a payload's arm, a tyre radius's yaw balance), which its systematic
checks measure.

An offset in the rolling channel is split by wheel (each gripping wheel's slip): the wheel
or the pair of wheels whose offsets stand out (``WHEEL_RATIO`` × the others; a pair named by
side, axle or diagonal) is named, the per-wheel effects of the library (wheel_radius) having
been tried by the selection.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtri, stdtrit

from .statistics import n_effective

BLOCK = 2.0          # s: the block of the block-means standard error (identify's bootstrap block)
MIN_BLOCKS = 8       # fewer blocks: sigma / sqrt(n_eff) instead
OFFSET_MIN = 0.1     # × the noise floor: a smaller mean is no practical evidence
STABLE = 0.5        # the mean with the window ×½ and ×2 keeps this share of its size and its sign
WHEEL_RATIO = 2.0    # a wheel's offset this many times the next largest names that wheel


def mean_and_se(r: np.ndarray, t: np.ndarray, floor: float = 0.0) -> tuple[float, float, int]:
    """(mean, its standard error, degrees of freedom) of a residual r sampled at t: from the
    scatter of the means of contiguous ``BLOCK``-second blocks (their number less one), or
    σ/√n_eff (Geyer) when the log has fewer than ``MIN_BLOCKS`` (``floor``: σ never below it)."""
    n = len(r)
    if n < 20:
        return float(np.mean(r)) if n else 0.0, math.inf, 0
    b = np.floor((t - t[0]) / BLOCK).astype(int)
    _, start, count = np.unique(b, return_index=True, return_counts=True)
    keep = count >= max(count.max() // 2, 2)
    if keep.sum() >= MIN_BLOCKS:
        means = np.add.reduceat(r, start)[keep] / count[keep]
        return float(np.mean(r)), float(np.std(means, ddof=1)) / math.sqrt(keep.sum()), int(keep.sum()) - 1
    sd = max(float(np.std(r)), floor)
    return float(np.mean(r)), sd / math.sqrt(n_effective(r)), 0


def offset(r, t, floor: float, channels: int, alpha: float) -> dict:
    """The offset test of one channel's residual (module docstring)."""
    mean, se, dof = mean_and_se(r, t, floor)
    p = alpha / (2 * max(channels, 1))
    z_min = float(stdtrit(dof, 1.0 - p)) if dof > 0 else float(ndtri(1.0 - p))
    z = abs(mean) / se if se > 0 else 0.0
    return {"mean": mean, "se": se, "z": z, "z_min": z_min, "floor": floor,
            "significant": bool(z > z_min and floor > 0 and abs(mean) > OFFSET_MIN * floor)}


def stable(offset_of: dict, candidates, means_with) -> None:
    """Clear ``significant`` of the channels among `candidates` whose mean does not survive the
    smoothing window halved and doubled (``means_with(factor, channels)`` -> {channel: mean});
    IMU channels are never significant (module docstring)."""
    for c, o in offset_of.items():
        if c.startswith("imu_"):
            o["significant"] = False
    flagged = [c for c in candidates if offset_of[c]["significant"]]
    if not flagged:
        return
    for f in (0.5, 2.0):
        got = means_with(f, flagged)
        for c in flagged:
            m, o = got.get(c), offset_of[c]
            o.setdefault("window_means", {})[f"x{f:g}"] = m
            if m is None or m * o["mean"] <= 0 or abs(m) < STABLE * abs(o["mean"]):
                o["significant"] = False


def by_wheel(sig, mask, names) -> dict:
    """The rolling channel's offset per wheel (``names``: the model's drive.wheels): each
    wheel's mean slip where it grips."""
    out = {}
    for k, w in enumerate(names):
        m = mask & sig.gripping[:, k]
        if m.sum() >= 20:
            mean, se, _ = mean_and_se(sig.slip[m, k, 0], sig.t[m])
            out[w] = {"mean": mean, "se": se}
    return out


def wheel_pattern(per_wheel: dict, left, front) -> dict | None:
    """The wheels whose offsets stand out (``WHEEL_RATIO`` × the rest, each beyond 3 standard
    errors): one wheel, or a pair named by how it lies — one side, one axle or a diagonal (a
    rigid chassis on one smaller or softer tyre stands on the other diagonal: the load, and with
    it the slip, moves between the diagonals); None when no wheel stands out."""
    names = list(per_wheel)
    if len(names) < 3:
        return None
    order = sorted(range(len(names)), key=lambda k: -abs(per_wheel[names[k]]["mean"]))
    size = [abs(per_wheel[names[k]]["mean"]) for k in order]
    real = [abs(per_wheel[names[k]]["mean"]) > 3 * per_wheel[names[k]]["se"] for k in order]
    if real[0] and size[0] > WHEEL_RATIO * size[1]:
        return {"pattern": "wheel", "wheels": [names[order[0]]]}
    if real[0] and real[1] and size[1] > WHEEL_RATIO * size[2]:
        a, b = order[0], order[1]
        kind = "side" if left[a] == left[b] else "axle" if front[a] == front[b] else "diagonal"
        return {"pattern": kind, "wheels": [names[a], names[b]]}
    return None
