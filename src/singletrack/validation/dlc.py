"""ISO 3888-1 double lane change: cone layout, the driver's path, cone hits.

Layout (ISO 3888-1, lane change to the left; x along the track, y to the left,
w the vehicle width):

====== =========== ===================== ==========================================
section length [m] lane width [m]        lateral position
====== =========== ===================== ==========================================
1      15          1.1 w + 0.25          centred on y = 0
2      30          (free)
3      25          1.2 w + 0.25          right edge 3.5 m left of lane 1's right edge
4      25          (free)
5      15          1.3 w + 0.25          right edge in line with lane 1's right edge
====== =========== ===================== ==========================================

The 3.5 m offset is read as the distance between the right-hand edges of lanes 1
and 3; some implementations measure it from lane 1's centre line (half a lane
more: the path-following driver then touches cones at 80 km/h). Lane 3 uses the
narrower of the two widths in circulation (1.2 w + 0.25 rather than w + 1).

Cones stand on both edges of lanes 1, 3 and 5, at most 2.5 m apart. A cone is
hit when it lies inside the car's body outline (wheelbase plus overhangs, width
w) at any recorded instant.
"""

from __future__ import annotations

import math

import numpy as np

OFFSET_M = 3.5
CONE_SPACING_M = 2.5
#: The parameter files have no body dimensions: overhang beyond each axle, from
#: the E90's 4.52 m length and 2.76 m wheelbase ((4.52 - 2.76) / 2).
OVERHANG_M = 0.88


class DoubleLaneChange:
    def __init__(self, vehicle_width: float, overhang: float = OVERHANG_M):
        w = vehicle_width
        self.width = w
        self.overhang = overhang
        self.width_a = 1.1 * w + 0.25
        self.width_b = 1.2 * w + 0.25
        self.width_c = 1.3 * w + 0.25
        right_a = -self.width_a / 2.0
        self.lanes = (  # (x start, x end, y right edge, y left edge)
            (0.0, 15.0, right_a, right_a + self.width_a),
            (45.0, 70.0, right_a + OFFSET_M, right_a + OFFSET_M + self.width_b),
            (95.0, 110.0, right_a, right_a + self.width_c),
        )
        self.length = 110.0

    def cones(self) -> tuple[np.ndarray, np.ndarray]:
        xs, ys = [], []
        for x0, x1, yr, yl in self.lanes:
            n = int(math.ceil((x1 - x0) / CONE_SPACING_M)) + 1
            for x in np.linspace(x0, x1, n):
                xs += [x, x]
                ys += [yr, yl]
        return np.asarray(xs), np.asarray(ys)

    def path(
        self, step: float = 0.5, lead: float = 1.0, lead2: float = 0.0, bias_b: float = 0.25, bias_c: float = 0.7
    ) -> list[tuple[float, float]]:
        """The driver's reference path for the CoG: lane centres joined by
        smooth (cosine) transitions that use the whole free sections."""
        (a0, a1, ar, al), (b0, b1, br, bl), (c0, c1, cr, cl) = self.lanes
        half = self.width / 2.0
        y_a = 0.5 * (ar + al)
        y_b = br + half + bias_b * (self.width_b - self.width)  # the lane's right half: less to travel
        y_c = cr + half + bias_c * (self.width_c - self.width)

        def blend(x, xs, xe, ys, ye):
            s = np.clip((x - xs) / (xe - xs), 0.0, 1.0)
            return ys + (ye - ys) * 0.5 * (1.0 - np.cos(np.pi * s))

        x = np.arange(-120.0, self.length + 120.0 + step / 2, step)
        y = np.where(x < b0, blend(x, a1 - lead, b0 + lead, y_a, y_b), blend(x, b1 - lead2, c0 + lead2, y_b, y_c))
        return list(zip(x.tolist(), y.tolist(), strict=True))

    def _cones_in_body_frame(self, x, y, heading, a, b):
        """Every cone's position in the body frame at every sample, and the outline's extents."""
        cx, cy = self.cones()
        c = np.cos(heading)[:, None]
        s = np.sin(heading)[:, None]
        dx = cx[None, :] - x[:, None]
        dy = cy[None, :] - y[:, None]
        return dx * c + dy * s, -dx * s + dy * c, a + self.overhang, b + self.overhang, self.width / 2.0

    def cones_hit(self, x: np.ndarray, y: np.ndarray, heading: np.ndarray, a: float, b: float) -> list[int]:
        """Indices of the cones that the body outline touched."""
        lon, lat, front, rear, half = self._cones_in_body_frame(x, y, heading, a, b)
        inside = (lon <= front) & (lon >= -rear) & (np.abs(lat) <= half)
        return [int(i) for i in np.nonzero(inside.any(axis=0))[0]]

    def clearance(self, x: np.ndarray, y: np.ndarray, heading: np.ndarray, a: float, b: float) -> float:
        """Smallest distance between the body outline and any cone over the run [m]
        (negative: a cone inside the outline)."""
        lon, lat, front, rear, half = self._cones_in_body_frame(x, y, heading, a, b)
        ex = np.maximum(np.maximum(lon - front, -rear - lon), 0.0)
        ey = np.maximum(np.abs(lat) - half, 0.0)
        out = np.hypot(ex, ey)
        inside = (ex == 0.0) & (ey == 0.0)
        depth = np.minimum(np.minimum(front - lon, lon + rear), half - np.abs(lat))
        d = np.where(inside, -depth, out)
        return float(d.min())
