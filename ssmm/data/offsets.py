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

The contact heights are split by wheel too (``by_wheel_height``): each wheel's nominal contact
point above the ground (the contact law's own point, less its static sink), relative to the
mean of all the wheels (the position's noise is common to them).  The nominal contact points
of a rigid chassis lie in one body-fixed plane, so on flat ground they can only tilt together;
a chassis standing on one smaller (or softer) tyre, or on one larger opposite it, leans along
a diagonal: the nominal point of one wheel of it sits below the ground, the other's above, by
the radius difference (one tyre 3 % smaller on the CAT: −12 / +12 mm against 0.03 mm without
it).  A wheel counts beyond 3 standard errors and ``HEIGHT_MIN``; ``wheel_pattern`` names the
wheel or the pair (a tilt of the whole machine, a ground slope, moves every wheel alike and
stands out nowhere).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtri, stdtrit

from derive.contact import static_sink

from .kernels import by_rows
from .statistics import n_effective

BLOCK = 2.0          # s: the block of the block-means standard error (identify's bootstrap block)
MIN_BLOCKS = 8       # fewer blocks: sigma / sqrt(n_eff) instead
OFFSET_MIN = 0.1     # × the noise floor: a smaller mean is no practical evidence
STABLE = 0.5        # the mean with the window ×½ and ×2 keeps this share of its size and its sign
WHEEL_RATIO = 2.0    # a wheel's offset this many times the next largest names that wheel
HEIGHT_MIN = 1e-3    # m: a wheel's contact-height offset below this is no evidence (~10 × the static sink)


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


def by_wheel_height(sig, mask, names, stiffness: float) -> dict:
    """Each wheel's nominal contact point above the ground less its static sink under its
    estimated load (the contact law's ``stiffness``), relative to the wheels' mean, where
    ``mask``: {wheel: {"mean", "se"}} (m)."""
    if mask.sum() < 20:
        return {}
    h = sig.wheel_height + static_sink(np.maximum(sig.N_hat, 0.0), stiffness)
    rel = h - h.mean(axis=1, keepdims=True)
    out = {}
    for k, w in enumerate(names):
        mean, se, _ = mean_and_se(rel[mask, k], sig.t[mask])
        out[w] = {"mean": mean, "se": se}
    return out


def wheel_pattern(per_wheel: dict, left, front, least: float = 0.0) -> dict | None:
    """The wheels whose offsets stand out (``WHEEL_RATIO`` × the rest, each beyond 3 standard
    errors): one wheel, or a pair named by how it lies — one side, one axle or a diagonal (a
    rigid chassis on one smaller or softer tyre stands on the other diagonal: the load, and with
    it the slip, moves between the diagonals); None when no wheel stands out.  A wheel's
    offset counts only above ``least`` too (the contact heights: ``HEIGHT_MIN``)."""
    names = list(per_wheel)
    if len(names) < 3:
        return None
    order = sorted(range(len(names)), key=lambda k: -abs(per_wheel[names[k]]["mean"]))
    size = [abs(per_wheel[names[k]]["mean"]) for k in order]
    real = [abs(per_wheel[names[k]]["mean"]) > max(3 * per_wheel[names[k]]["se"], least) for k in order]
    if real[0] and size[0] > WHEEL_RATIO * size[1]:
        return {"pattern": "wheel", "wheels": [names[order[0]]]}
    if real[0] and real[1] and size[1] > WHEEL_RATIO * size[2]:
        a, b = order[0], order[1]
        kind = "side" if left[a] == left[b] else "axle" if front[a] == front[b] else "diagonal"
        return {"pattern": kind, "wheels": [names[a], names[b]]}
    return None


SLIDE_LONGITUDINAL = 0.3   # a sliding wheel's slip direction with less longitudinal share: its torque carries little friction
WARP_MIN = 0.1             # the diagonal contrast below this is no practical evidence (2.5 % of a wheel's load moved)


def diagonal_loads(sig, use, names, channels: int, alpha: float) -> dict | None:
    """The wheel loads as each sliding wheel's own friction shows them, against the model's
    (``N_hat``: a rigid chassis on equal tyres, no warp), on a four-wheel machine.

    Where a wheel slides (skid steering), its longitudinal force (its own row: torque less the
    wheel's inertia, over the radius) is μ N times the slip direction's longitudinal part, so the
    ratio g_k of the measured force to μ N̂_k d_x,k is the share of the model's load the wheel
    really carries.  Equal tyres on a rigid chassis load the diagonals as the model does; a soft
    (or smaller) tyre carries less and so does the wheel diagonal to it, the other diagonal more
    — a warp, which the side, axle and total loads do not show (each sums one wheel of either
    diagonal).  The contrast c = Σ s_k g_k / mean(g) (s_k = +1 on the diagonal of the first wheel,
    −1 on the other; a common scale of g — a changed μ — cancels) with its standard error by a
    jackknife over ``BLOCK``-second blocks; it counts when significant as ``offset``'s test is
    (Student-t, blocks − 1 degrees of freedom, ``alpha`` / (2 channels)) and beyond ``WARP_MIN``.
    ``names``: the model's drive.wheels; ``light``: the diagonal that carries less.  None: not
    four wheels, or fewer than ``MIN_BLOCKS`` blocks with every wheel sliding."""
    N, fx = sig.N_hat, sig.wheel_force
    if N.shape[1] != 4:
        return None
    g = sig.geom
    sign = np.array([1.0 if (l == g.left[0]) == (f == g.front[0]) else -1.0 for l, f in zip(g.left, g.front)])
    mu, slide = sig.mu, sig.opts.slide_speed

    def products(N, fx, slip, on):
        """Per row and wheel: (f pred, pred²) where the wheel slides mostly along x1 (else 0, not
        summed: ``sel``); pred = −μ N d_x with d = slip / |slip| the slip direction."""
        speed = np.linalg.norm(slip, axis=2)
        dx = slip[..., 0] / np.maximum(speed, 1e-9)
        pred = -mu * N * dx
        sel = (speed > slide) & (np.abs(dx) > SLIDE_LONGITUDINAL) & on[:, None] & np.isfinite(fx) & np.isfinite(pred)
        return {"a": np.where(sel, fx * pred, 0.0), "b": np.where(sel, pred ** 2, 0.0), "sel": sel}
    # (each row from its own values: in chunks of rows, never the whole log's temporaries)
    rows = by_rows(products, N, fx, sig.slip, use & sig.loaded)
    sel = rows["sel"]
    b = np.floor((sig.t - sig.t[0]) / BLOCK).astype(int)
    A, B = np.zeros((b.max() + 1, 4)), np.zeros((b.max() + 1, 4))
    for k in range(4):
        m = sel[:, k]
        np.add.at(A[:, k], b[m], rows["a"][m, k])
        np.add.at(B[:, k], b[m], rows["b"][m, k])
    del rows, sel
    keep = (B > 0).all(axis=1)
    A, B = A[keep], B[keep]
    n = len(A)
    if n < MIN_BLOCKS:
        return None

    def contrast(a, bb):
        gain = a / bb
        return float(sign @ gain / np.mean(gain)), gain
    c, gain = contrast(A.sum(axis=0), B.sum(axis=0))
    jk = np.array([contrast(A.sum(axis=0) - A[i], B.sum(axis=0) - B[i])[0] for i in range(n)])
    se = float(np.sqrt((n - 1) / n * np.sum((jk - jk.mean()) ** 2)))
    z_min = float(stdtrit(n - 1, 1.0 - alpha / (2 * max(channels, 1))))
    z = abs(c) / se if se > 0 else 0.0
    light = [names[k] for k in range(4) if sign[k] * c < 0]          # the diagonal carrying less
    return {"contrast": c, "se": se, "z": z, "z_min": z_min, "blocks": n,
            "gains": dict(zip(names, gain.tolist())), "light": light,
            "significant": bool(z > z_min and abs(c) > WARP_MIN)}
