"""The lateral fit's linear single track, compiled: the fit calls it some thousand times per
log (every residual of the least-squares search, every cross-validation fold), so its RK4
loop runs in numba, one window after another, instead of one numpy call per operation.

The arithmetic is the same, operation for operation, as a numpy loop over the samples with
the windows as the arrays' axis would do (IEEE float64, no fast-math): the results are the
same bits. The module imports nothing of the package but the compiler switch, so its cache
entry survives edits of the model."""

from __future__ import annotations

from .._jit import jit


@jit
def _rhs(vy, r, f1, f2, dl, u, fx, gs, m, jz, a, b, cf, cr, s1, s2):
    """(v_y', r', F_1', F_2', a_y) of one window at one instant: each axle's side force its
    steady value (``s1`` <= 0) or lagging it on its relaxation length."""
    ss1 = cf * (dl - (vy + a * r) / u)
    ss2 = cr * (-(vy - b * r) / u)
    if s1 <= 0.0:
        ff, fr = ss1 + fx * dl, ss2
    else:
        ff, fr = f1 + fx * dl, f2
    df1 = (ss1 - f1) * u / s1 if s1 > 0.0 else 0.0 * f1
    df2 = (ss2 - f2) * u / s2 if s2 > 0.0 else 0.0 * f2
    return (ff + fr) / m - gs - u * r, (a * ff - b * fr) / jz, df1, df2, (ff + fr) / m - gs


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
