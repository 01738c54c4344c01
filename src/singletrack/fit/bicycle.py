"""The lateral fit's linear single track, compiled: the fit calls it some thousand times per
log (every residual of the least-squares search, every cross-validation fold), so its RK4
loop runs in numba, one window after another, instead of one numpy call per operation.

Its equations are the model's own, from their subsystem modules: the report's small-angle
slip angles (eq. 1-28, 1-29, ``physics.tyre``) on linear tyres, and the single track's lateral
and yaw motion (eq. 1-32, 1-33, ``physics.lateral``)."""

from __future__ import annotations

from .._jit import jit
from ..physics import lateral, tyre


@jit
def _rhs(vy, r, f1, f2, dl, u, fx, gs, m, jz, a, b, cf, cr, s1, s2):
    """(v_y', r', F_1', F_2', a_y) of one window at one instant (``gs``: g sin(bank)): each
    axle's side force its steady value (``s1`` <= 0) or lagging it on its relaxation length;
    a_y the kinematic v_y' + u r."""
    alpha1, alpha2 = tyre.slip_angles_small(u, vy, r, a, b, dl, u)
    ss1 = cf * alpha1
    ss2 = cr * alpha2
    if s1 <= 0.0:
        ff, fr = ss1 + fx * dl, ss2
    else:
        ff, fr = f1 + fx * dl, f2
    df1 = (ss1 - f1) * u / s1 if s1 > 0.0 else 0.0 * f1
    df2 = (ss2 - f2) * u / s2 if s2 > 0.0 else 0.0 * f2
    vy_dot, r_dot = lateral.lateral_rates(m, jz, a, b, u, r, ff, fr, m * gs)
    return vy_dot, r_dot, df1, df2, vy_dot + u * r


@jit
def bicycle_rk4(delta, v, fx1, gb, vy0, r0, f10, f20, m, jz, a, b, cf, cr, s1, s2, h, r_out, ay_out):
    """RK4 on the log's grid ``h`` for every window (rows of the ``(windows, samples)`` inputs:
    road-wheel angle, speed, front axle's F_x, g sin(bank); linear between samples) from its
    start state ``vy0, r0, f10, f20``; writes the yaw rate and a_y of every sample."""
    nw, ns = v.shape
    for w in range(nw):
        vy, r, f1, f2 = vy0[w], r0[w], f10[w], f20[w]
        for k in range(ns):
            k1 = _rhs(vy, r, f1, f2, delta[w, k], v[w, k], fx1[w, k], gb[w, k], m, jz, a, b, cf, cr, s1, s2)
            r_out[w, k] = r
            ay_out[w, k] = k1[4]
            if k == ns - 1:
                break
            dm = 0.5 * (delta[w, k] + delta[w, k + 1])
            um = 0.5 * (v[w, k] + v[w, k + 1])
            fm = 0.5 * (fx1[w, k] + fx1[w, k + 1])
            gm = 0.5 * (gb[w, k] + gb[w, k + 1])
            hh = 0.5 * h
            k2 = _rhs(
                vy + hh * k1[0], r + hh * k1[1], f1 + hh * k1[2], f2 + hh * k1[3],
                dm, um, fm, gm, m, jz, a, b, cf, cr, s1, s2,
            )  # fmt: skip
            k3 = _rhs(
                vy + hh * k2[0], r + hh * k2[1], f1 + hh * k2[2], f2 + hh * k2[3],
                dm, um, fm, gm, m, jz, a, b, cf, cr, s1, s2,
            )  # fmt: skip
            k4 = _rhs(
                vy + h * k3[0], r + h * k3[1], f1 + h * k3[2], f2 + h * k3[3],
                delta[w, k + 1], v[w, k + 1], fx1[w, k + 1], gb[w, k + 1], m, jz, a, b, cf, cr, s1, s2,
            )  # fmt: skip
            c = h / 6.0
            vy = vy + c * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            r = r + c * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            f1 = f1 + c * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            f2 = f2 + c * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
