"""The ground: a tilted plane with an optional Gaussian bump (the authors' demo:
0.25 m high, σ = 2 m).  Parameters are a run-time input of the generated code:

    ground = [z0, slope_x, slope_y, bump_height, bump_x, bump_y, bump_sigma]

    h(x, y) = z0 + slope_x x + slope_y y + A exp(-((x - bx)^2 + (y - by)^2) / (2 σ^2))
"""
from __future__ import annotations

import numpy as np

from . import scalar as sc

NGROUND = 7
FLAT = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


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
