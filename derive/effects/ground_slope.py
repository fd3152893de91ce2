"""A ground that is tilted (and offset) against the declared one:
h(x, y) += z0 + slope_x x + slope_y y."""
from __future__ import annotations

from .base import Effect, Param


class GroundSlope(Effect):
    id = "ground_slope"
    title = "ground slope"
    kind = "ground"
    params = (Param("slope_x", "-", -0.7, 0.7, "dh/dx of the ground (world x)"),
              Param("slope_y", "-", -0.7, 0.7, "dh/dy of the ground (world y)"),
              Param("z0", "m", -10.0, 10.0, "ground height at the world origin (default 0)", 0.0))

    def ground(self, p, ground):
        g = list(ground)
        g[0] = g[0] + p["z0"]
        g[1] = g[1] + p["slope_x"]
        g[2] = g[2] + p["slope_y"]
        return g


EFFECT = GroundSlope()
