"""Position, heading and roll-out distance. docs/reference/equations.md#position, eq. 2-1 ... 2-6."""

import math

from .._jit import jit


@jit
def global_rates(vx, vy, heading):
    """X' = u cos(psi) - v sin(psi), Y' = u sin(psi) + v cos(psi) [m/s]."""
    c = math.cos(heading)
    s = math.sin(heading)
    return vx * c - vy * s, vx * s + vy * c


@jit
def path_speed(vx, vy):
    """s' = sqrt(u^2 + v^2) [m/s]: the roll-out distance never decreases."""
    return math.sqrt(vx * vx + vy * vy)
