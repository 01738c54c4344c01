"""Path-following driver for scenario files (``path = [[x_m, y_m], ...]``).

Pure-pursuit steering about the rear axle, plus a feed-forward of the
understeer gradient so that the kinematic law is not left behind at speed: the
road-wheel angle is delta = atan(L kappa) + K_us V^2 kappa, with kappa =
2 sin(eta) / l_d the curvature of the arc from the rear axle through the
look-ahead point, eta the bearing of that point relative to the heading and
l_d = max(LOOKAHEAD_MIN_M, LOOKAHEAD_TIME_S |V|). It sits outside the car
like the speed-holding driver: it only produces the ``steering_wheel`` input,
and it keeps its place on the path (the segment index) in a state of its own.

Pure numeric and compiled; the path is given as two float64 arrays (x, y),
and driver parameters as a small float64 array (see :func:`driver_params`).
Beyond the last point the path continues straight along its last segment.
Forward driving only (a reversing car is steered as if driving forwards).
"""

import math

import numpy as np

from ._jit import jit
from .derived import understeer_gradient
from .params import P
from .tracks import nearest_segment

#: Look-ahead distance = max(LOOKAHEAD_MIN_M, LOOKAHEAD_TIME_S * speed).
LOOKAHEAD_TIME_S = 0.55
LOOKAHEAD_MIN_M = 3.0
#: Yaw-rate feedback: delta += YAW_FEEDBACK * (delta_ss(kappa) - delta_ss(r / V)).
YAW_FEEDBACK = 1.0
#: How far along the path beyond the end of its last segment the driver searches for the
#: nearest one [m], never back (:func:`tracks.nearest_segment`), so a closed or self-crossing
#: path is followed in order.
SEARCH_DISTANCE_M = 30.0

# indices into the parameter array
PD_WHEELBASE = 0
PD_CG_TO_REAR = 1
PD_DELTA_MAX = 2
PD_UNDERSTEER = 3  # K_us [rad / (m/s^2)]
PD_LOOKAHEAD_TIME = 4
PD_LOOKAHEAD_MIN = 5
PD_YAW_FEEDBACK = 6  # share of the steady-state yaw-rate error fed back (speeds up the yaw response)
PD_N = 7


def driver_params(
    p: np.ndarray,
    lookahead_time_s: float = LOOKAHEAD_TIME_S,
    lookahead_min_m: float = LOOKAHEAD_MIN_M,
    yaw_feedback: float = YAW_FEEDBACK,
) -> np.ndarray:
    """The driver's parameter array for a packed vehicle ``p``."""
    q = np.zeros(PD_N)
    q[PD_WHEELBASE] = p[P.WHEELBASE]
    q[PD_CG_TO_REAR] = p[P.CG_B]
    q[PD_DELTA_MAX] = p[P.DELTA_MAX]
    q[PD_UNDERSTEER] = float(understeer_gradient(p))
    q[PD_LOOKAHEAD_TIME] = lookahead_time_s
    q[PD_LOOKAHEAD_MIN] = lookahead_min_m
    q[PD_YAW_FEEDBACK] = yaw_feedback
    return q


@jit
def lookahead_point(path_x, path_y, seg, t, distance):
    """The point a path length ``distance`` ahead of the point at ``t`` in [0, 1] along
    segment ``seg``; past the end, straight on along the last segment."""
    n = path_x.shape[0]
    x0 = path_x[seg]
    y0 = path_y[seg]
    dx = path_x[seg + 1] - x0
    dy = path_y[seg + 1] - y0
    seg_len = math.sqrt(dx * dx + dy * dy)
    left = (1.0 - t) * seg_len
    i = seg
    while distance > left and i + 2 < n:
        distance -= left
        i += 1
        x0 = path_x[i]
        y0 = path_y[i]
        dx = path_x[i + 1] - x0
        dy = path_y[i + 1] - y0
        seg_len = math.sqrt(dx * dx + dy * dy)
        left = seg_len
        t = 0.0
    s = t * seg_len + distance  # from the start of segment i, may run past its end on the last one
    return x0 + dx * s / seg_len, y0 + dy * s / seg_len


@jit
def pure_pursuit(path_x, path_y, q, x, y, heading, speed, yaw_rate, state):
    """Normalised steering-wheel input (-1 ... 1) that follows the path.

    ``state[0]`` is the driver's segment index (starts at 0, carried between calls).
    """
    L = q[PD_WHEELBASE]
    xr = x - q[PD_CG_TO_REAR] * math.cos(heading)
    yr = y - q[PD_CG_TO_REAR] * math.sin(heading)
    seg, t = nearest_segment((path_x, path_y), False, int(state[0]), xr, yr, 0.0, SEARCH_DISTANCE_M, True)
    state[0] = seg
    ld = max(q[PD_LOOKAHEAD_MIN], q[PD_LOOKAHEAD_TIME] * abs(speed))
    tx, ty = lookahead_point(path_x, path_y, seg, t, ld)
    ex = tx - xr
    ey = ty - yr
    dist = math.sqrt(ex * ex + ey * ey)
    if dist < 1e-9:
        return 0.0
    eta = math.atan2(ey, ex) - heading
    kappa = 2.0 * math.sin(eta) / dist
    k_us = q[PD_UNDERSTEER] * speed * speed
    delta = math.atan(L * kappa) + k_us * kappa
    if abs(speed) > 1.0:
        kappa_now = yaw_rate / speed
        delta += q[PD_YAW_FEEDBACK] * (delta - math.atan(L * kappa_now) - k_us * kappa_now)
    s = delta / q[PD_DELTA_MAX]
    if s > 1.0:
        return 1.0
    if s < -1.0:
        return -1.0
    return s
