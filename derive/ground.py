"""The ground: a tilted plane with an optional Gaussian bump (the authors' demo:
0.25 m high, σ = 2 m).  Parameters are a run-time input of the generated code:

    ground = [z0, slope_x, slope_y, bump_height, bump_x, bump_y, bump_sigma]

    h(x, y) = z0 + slope_x x + slope_y y + A exp(-((x - bx)^2 + (y - by)^2) / (2 σ^2))
"""
from __future__ import annotations

import numpy as np

from . import scalar as sc

PARAMETERS = ("z0", "slope_x", "slope_y", "bump_height", "bump_x", "bump_y", "bump_sigma")
NGROUND = len(PARAMETERS)
FLAT = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def ground_vector(**values) -> tuple:
    """The parameter vector of the ground with the named PARAMETERS set, the others FLAT's."""
    unknown = sorted(set(values) - set(PARAMETERS))
    if unknown:
        raise KeyError(f"ground parameters: unknown {', '.join(unknown)} (known: {', '.join(PARAMETERS)})")
    return tuple(float(values[n]) if n in values else FLAT[i] for i, n in enumerate(PARAMETERS))


def parameter(ground, name: str) -> float:
    """One named entry of a ground parameter vector."""
    return float(ground[PARAMETERS.index(name)])


def is_flat(ground) -> bool:
    """No slope and no bump: level ground at the height z0."""
    return all(parameter(ground, n) == 0 for n in ("slope_x", "slope_y", "bump_height"))


def height_and_slope(ground, x, y):
    """h(x, y) and its gradient (h_x, h_y)."""
    z0, sx, sy, A, bx, by, sig = ground
    dx, dy = x - bx, y - by
    e = A * sc.exp(-(dx * dx + dy * dy) / (2 * sig * sig))
    return z0 + sx * x + sy * y + e, sx - e * dx / (sig * sig), sy - e * dy / (sig * sig)


def frame(hx, hy):
    """Unit normal n and tangents t1 (along x), t2 = n × t1 of the surface."""
    n1 = sc.sqrt(1 + hx * hx + hy * hy)
    n = np.array([-hx / n1, -hy / n1, 1 / n1], dtype=object)
    m1 = sc.sqrt(1 + hx * hx)
    t1 = np.array([1 / m1, 0 * hx, hx / m1], dtype=object)
    t2 = np.array([n[1] * t1[2] - n[2] * t1[1], n[2] * t1[0] - n[0] * t1[2], n[0] * t1[1] - n[1] * t1[0]],
                  dtype=object)
    return n, t1, t2
