"""The synthetic logs' manoeuvre (ssmm/data/synth.py): the wheel-speed references of the
drive cycle and the manipulator joints' references (sines or a triangle)."""
from __future__ import annotations

import bisect
import functools

import numpy as np

# (duration, left wheel speed, right wheel speed) [s, rad/s]: forward, turns both ways,
# reverse, spot turns both ways, several speeds
CYCLE = [(1.5, 0.0, 0.0), (3.0, 2.5, 2.5), (3.0, 1.0, 3.5), (2.5, 5.0, 5.0), (2.0, 7.0, 7.0), (1.5, 0.0, 0.0),
         (3.0, -3.0, -3.0), (3.0, 3.5, 1.0), (2.5, -2.0, 2.0), (2.5, 2.0, -2.0), (2.0, 1.5, 1.5),
         (2.5, -6.0, -6.0), (1.5, 0.0, 0.0)]


def wheel_reference(t, cycle=CYCLE, ramp=4.0):
    """(left, right) wheel-speed references, rate limited to `ramp` rad/s^2 (exactly: the
    piecewise-constant profile convolved with a ramp)."""
    return _reference(t, _cycle_table(tuple(tuple(c) for c in cycle)), ramp)


def _reference(t, table, ramp):
    """wheel_reference on a cycle's table (``_cycle_table``): in the segment k under way, the
    step from the previous segment's value (the last one's before the first), clipped by the
    ramp over the time since the segment began."""
    T, ts, sides = table
    tc = t % T
    k = bisect.bisect_right(ts, tc, 0, len(sides[0])) - 1      # ts[0] = 0 <= tc: k >= 0
    out = []
    for vals in sides:
        before = vals[k - 1] if k > 0 else vals[-1]
        step = vals[k] - before
        dur = abs(step) / ramp if step else 0.0
        frac = 1.0 if dur == 0 else min(1.0, (tc - ts[k]) / dur)
        out.append(before + step * frac)
    return out


@functools.lru_cache(maxsize=16)
def _cycle_table(cycle: tuple) -> tuple:
    """(period, segment start times, (left values, right values)) of a manoeuvre cycle: what
    wheel_reference reads at every control period (computed once per cycle)."""
    return (sum(c[0] for c in cycle), tuple(np.cumsum([0.0] + [c[0] for c in cycle]).tolist()),
            tuple(tuple(c[side] for c in cycle) for side in (1, 2)))


def arm_reference(t, scale=1.0, profile="sines"):
    """The single arm joint's angle reference (rad) and its rate.  "sines": two sines, speeds up to ~0.55 rad/s
    both ways (speeds vary: viscous and Coulomb friction separate); "triangle": between
    -0.5 and 0.1 rad at a constant 0.3 rad/s (|speed| constant: they do not)."""
    if profile == "triangle":
        T = 4.0
        ph = (t % T) / T
        if ph < 0.5:
            return -0.5 + 1.2 * ph * scale, 0.3 * scale
        return 0.1 - 1.2 * (ph - 0.5) * scale, -0.3 * scale
    w1, w2 = 2 * np.pi * 0.13, 2 * np.pi * 0.41
    q = -0.2 + scale * (0.3 * np.sin(w1 * t) + 0.12 * np.sin(w2 * t + 1.0))
    qd = scale * (0.3 * w1 * np.cos(w1 * t) + 0.12 * w2 * np.cos(w2 * t + 1.0))
    return q, qd



def joint_reference(t, k: int, limits, prismatic: bool, sc) -> tuple:
    """(q, q̇) reference of manipulator joint k: the first joint follows ``arm_reference``'s
    profile (sines or triangle) about the centre of its limits, the others sines at their own
    frequencies (incommensurate, so that every joint's speed varies on its own); amplitudes a
    fraction of the limits' range (0.42 rad or 0.2 m without limits)."""
    lo, hi = limits.lower, limits.upper
    full = 0.2 if prismatic else 0.42
    if lo is not None and hi is not None:
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        amp = min(full, 0.6 * half)
    else:
        centre, amp = 0.0, full
    if k == 0:
        qa, qad = arm_reference(t, sc.arm_scale, sc.arm_profile)
        return centre + amp / 0.42 * (qa + 0.2), amp / 0.42 * qad
    w1, w2 = 2 * np.pi * 0.13 * (1 + 0.37 * k), 2 * np.pi * 0.41 * (1 + 0.23 * k)
    a1, a2 = amp * 0.3 / 0.42, amp * 0.12 / 0.42
    return (centre + sc.arm_scale * (a1 * np.sin(w1 * t + k) + a2 * np.sin(w2 * t + 1.0 + k)),
            sc.arm_scale * (a1 * w1 * np.cos(w1 * t + k) + a2 * w2 * np.cos(w2 * t + 1.0 + k)))
