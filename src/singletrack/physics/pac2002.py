"""PAC2002 (Magic Formula 5.2) tyres for a single-track axle: pure and combined slip.

Pacejka, *Tire and Vehicle Dynamics*, 2nd ed. (2006), ch. 4 (sec. 4.3.2, eq. 4.E1-4.E78),
without camber and turn slip (gamma = 0, all zeta = 1). Documentation: ``docs/tyres.md``.

API (all compiled; ``c`` a flat float64 coefficient array in ``TC`` order, read at
offset ``o``, so a standalone array (o = 0) and a slice of a larger table both work):

- ``axle_forces(kappa, alpha, fz_axle, mu_road, c, o) -> (fx_axle, fy_axle, mz_axle)``:
  combined slip of the axle's mirrored pair [N, N, N m], model signs; 0 for fz_axle <= 0
  or mu_road <= 0.
- ``axle_forces_tan(kappa, tan_alpha, fz_axle, mu_road, c, o)``: the same with tan(alpha).
- ``axle_forces_split(kappa, tan_alpha, fz_axle, dfz_lat, mu_road, c, o, with_mz)``: the same
  with the axle's lateral load transfer, each tyre at its own load.
- ``axle_forces_xy(kappa, alpha, fz_axle, mu_road, c, o) -> (fx_axle, fy_axle)``: the same
  without M_z (cheaper, e.g. for the rear axle).
- ``axle_fx0(kappa, fz_axle, mu_road, c, o)``, ``axle_fy0(alpha, fz_axle, mu_road, c, o)``:
  pure slip [N].
- ``axle_slip_stiffness(fz_axle, c, o) -> (c_kappa_n, c_alpha_n_per_rad)``: dFx/dkappa and
  dFy/dalpha of the axle at zero slip (independent of mu_road).
- ``axle_peak_mu(fz_axle, mu_road, c, o)``: the larger of peak |Fx|/Fz and peak |Fy|/Fz
  (mu_peak; an upper bound: D + |S_V| of the Magic Formula).
- ``relaxation_lengths(fz_axle, c, o) -> (sigma_kappa_m, sigma_alpha_m)``;
  ``lateral_relaxation_length(fz_axle, c, o) -> sigma_alpha_m`` alone.
- ``axle_lateral_peak(fz_axle, dfz_lat, mu_road, c, o)``: the axle's peak side force [N].
- ``tyre_forces_iso(kappa, alpha_star, fz, mu_road, c, o) -> (fx, fy, mz)``: one tyre as
  the file describes it (ISO signs, alpha_star = tan of the ISO slip angle).

Model signs: kappa > 0 driving gives Fx > 0; alpha > 0 gives Fy > 0 (to the left), the
opposite of the ISO slip angle; Mz about z up. The file's formulas are ISO (TYDEX W axes,
PKY1 < 0): alpha_iso = -alpha, kappa, Fx, Fy and Mz unchanged.

Axle = two identical tyres at half the axle load: the left one as in the file, the right
one its mirror image (Fx_R(a) = Fx_L(-a), Fy_R(a) = -Fy_L(-a), Mz_R(a) = -Mz_L(-a)), so
the asymmetric shifts cancel and a straight car pulls neither way. The kappa-induced side
force S_Vyk is even in alpha and cancels in the pair's Fy exactly (it stays in the SSZ2
moment arm). Road friction scales the peak only: lambda_mu = mu_road * LMU, slip stiffness
unchanged. The combined-slip weights are clipped at 0.

Additions to MF 5.2 (docs/tyres.md):
- similarity of the combined-slip weights (inactive in pure slip): G_xa, G_yk and S_Vyk are evaluated at the
  slips divided by mu_road (on a road of friction mu the peak slips shrink by mu, and so
  does the slip range of the interaction; MF already scales the trail this way, B_t ~
  LKY / lambda_mu). At mu_road = 1 the formulas are PAC2002's exactly.
- the load range: the formulas see at most the file's FZMAX per tyre (as MF-Tyre limits its
  inputs to the data's range); above it the forces stop growing with the load.
- the friction bound: where the data's combined weights would give a resultant above
  mu_peak F_z (up to 3 % for the reference tyre), F_x and F_y of the axle are scaled
  together onto it, so |F| <= axle_peak_mu * F_z holds for every slip.
"""

from __future__ import annotations

import math
from enum import IntEnum

from .._jit import jit


class TC(IntEnum):
    """Indices of a PAC2002 coefficient array (the .tir names)."""

    UNLOADED_RADIUS = 0
    FNOMIN = 1
    LFZO = 2
    LCX = 3
    LMUX = 4
    LEX = 5
    LKX = 6
    LHX = 7
    LVX = 8
    LCY = 9
    LMUY = 10
    LEY = 11
    LKY = 12
    LHY = 13
    LVY = 14
    LTR = 15
    LRES = 16
    LXAL = 17
    LYKA = 18
    LVYKA = 19
    LS = 20
    LSGKP = 21
    LSGAL = 22
    PCX1 = 23
    PDX1 = 24
    PDX2 = 25
    PEX1 = 26
    PEX2 = 27
    PEX3 = 28
    PEX4 = 29
    PKX1 = 30
    PKX2 = 31
    PKX3 = 32
    PHX1 = 33
    PHX2 = 34
    PVX1 = 35
    PVX2 = 36
    PTX1 = 37
    PTX2 = 38
    PTX3 = 39
    PCY1 = 40
    PDY1 = 41
    PDY2 = 42
    PEY1 = 43
    PEY2 = 44
    PEY3 = 45
    PKY1 = 46
    PKY2 = 47
    PHY1 = 48
    PHY2 = 49
    PVY1 = 50
    PVY2 = 51
    PTY1 = 52
    PTY2 = 53
    RBX1 = 54
    RBX2 = 55
    RCX1 = 56
    REX1 = 57
    REX2 = 58
    RHX1 = 59
    RBY1 = 60
    RBY2 = 61
    RBY3 = 62
    RCY1 = 63
    REY1 = 64
    REY2 = 65
    RHY1 = 66
    RHY2 = 67
    RVY1 = 68
    RVY2 = 69
    RVY4 = 70
    RVY5 = 71
    RVY6 = 72
    QBZ1 = 73
    QBZ2 = 74
    QBZ3 = 75
    QBZ9 = 76
    QBZ10 = 77
    QCZ1 = 78
    QDZ1 = 79
    QDZ2 = 80
    QDZ6 = 81
    QDZ7 = 82
    QEZ1 = 83
    QEZ2 = 84
    QEZ3 = 85
    QEZ4 = 86
    QHZ1 = 87
    QHZ2 = 88
    SSZ1 = 89
    SSZ2 = 90
    FZMAX = 91  # [VERTICAL_FORCE_RANGE]: the load the formulas see is at most this (inf: none)
    N = 92


#: Coefficient names in ``TC`` order (the .tir spelling).
NAMES: tuple[str, ...] = tuple(m.name for m in TC if m is not TC.N)

EPS = 1e-9  # epsilon_x, epsilon_y of eq. 4.E12: keeps B finite when D = 0
TWO_OVER_PI = 2.0 / math.pi


@jit
def _theta(b, e, x):
    """B x - E (B x - atan(B x)): the Magic Formula's argument of the outer atan."""
    bx = b * x
    return bx - e * (bx - math.atan(bx))


SERIES_BELOW = 1e-3  # |B x| below which the Magic Formula is summed as a series (error < 1e-20)


@jit
def _phi_series(b, c, e, x):
    """C atan(theta(x)) for |B x| < SERIES_BELOW by Taylor series (no transcendental)."""
    bx = b * x
    b2 = bx * bx
    th = bx - e * bx * b2 * (1.0 / 3.0 - 0.2 * b2)
    t2 = th * th
    return c * th * (1.0 - t2 * (1.0 / 3.0 - 0.2 * t2))


@jit
def _mf_sin(b, c, d, e, x):
    """D sin(C atan(theta(x))): the Magic Formula (eq. 4.E9, 4.E19)."""
    if abs(b * x) < SERIES_BELOW:
        p = _phi_series(b, c, e, x)
        p2 = p * p
        return d * p * (1.0 - p2 / 6.0 * (1.0 - p2 / 20.0 * (1.0 - p2 / 42.0)))
    return d * math.sin(c * math.atan(_theta(b, e, x)))


@jit
def _mf_cos(b, c, e, x):
    """cos(C atan(theta(x))): the combined-slip weighting shape (eq. 4.E53, 4.E61)."""
    if abs(b * x) < SERIES_BELOW:
        p = _phi_series(b, c, e, x)
        p2 = p * p
        return 1.0 - p2 / 2.0 * (1.0 - p2 / 12.0 * (1.0 - p2 / 30.0))
    return math.cos(c * math.atan(_theta(b, e, x)))


@jit
def _sq(x):
    return x * x


@jit
def _sgn(x):
    return 1.0 if x >= 0.0 else -1.0


@jit
def _mf_slope(b, c, d, e, x):
    """d/dx of D sin(C atan(theta(x))) [force per unit slip]."""
    bx = b * x
    th = bx - e * (bx - math.atan(bx))
    dth = b * (1.0 - e) + e * b / (1.0 + bx * bx)
    return d * math.cos(c * math.atan(th)) * c * dth / (1.0 + th * th)


@jit
def _tyre_load(fz_axle, c, o):
    """Load of one tyre of the pair [N] as the formulas see it: half the axle's, at most
    FZMAX (beyond the data's range the load terms would extrapolate to negative friction)."""
    return min(0.5 * fz_axle, c[o + TC.FZMAX])


@jit
def _load(fz, c, o):
    """(F_z0', df_z): nominal load FNOMIN * LFZO [N] and the load increment (eq. 4.E1-2)."""
    fz0p = c[o + TC.FNOMIN] * c[o + TC.LFZO]
    return fz0p, (fz - fz0p) / fz0p


@jit
def _long_terms(fz, dfz, lmux, c, o):
    """Pure longitudinal factors of one tyre (eq. 4.E9-4.E18): (B, C, D, E0, S_H, S_V, K)."""
    cx = c[o + TC.PCX1] * c[o + TC.LCX]
    dx = (c[o + TC.PDX1] + c[o + TC.PDX2] * dfz) * lmux * fz
    kx = fz * (c[o + TC.PKX1] + c[o + TC.PKX2] * dfz) * math.exp(c[o + TC.PKX3] * dfz) * c[o + TC.LKX]
    bx = kx / (cx * dx + EPS)
    shx = (c[o + TC.PHX1] + c[o + TC.PHX2] * dfz) * c[o + TC.LHX]
    svx = fz * (c[o + TC.PVX1] + c[o + TC.PVX2] * dfz) * c[o + TC.LVX] * lmux
    ex0 = (c[o + TC.PEX1] + c[o + TC.PEX2] * dfz + c[o + TC.PEX3] * dfz * dfz) * c[o + TC.LEX]
    return bx, cx, dx, ex0, shx, svx, kx


@jit
def _lat_terms(fz, fz0p, dfz, lmuy, c, o):
    """Pure lateral factors of one tyre, ISO signs (eq. 4.E19-4.E30):
    (B, C, D, E0, S_H, S_V, K, mu_y). sin(2 atan q) is written 2q / (1 + q^2)."""
    cy = c[o + TC.PCY1] * c[o + TC.LCY]
    muy = (c[o + TC.PDY1] + c[o + TC.PDY2] * dfz) * lmuy
    dy = muy * fz
    q = fz / (c[o + TC.PKY2] * fz0p)
    ky = c[o + TC.PKY1] * fz0p * (2.0 * q / (1.0 + q * q)) * c[o + TC.LKY]
    by = ky / (cy * dy + EPS)
    shy = (c[o + TC.PHY1] + c[o + TC.PHY2] * dfz) * c[o + TC.LHY]
    svy = fz * (c[o + TC.PVY1] + c[o + TC.PVY2] * dfz) * c[o + TC.LVY] * lmuy
    ey0 = (c[o + TC.PEY1] + c[o + TC.PEY2] * dfz) * c[o + TC.LEY]
    return by, cy, dy, ey0, shy, svy, ky, muy


@jit
def _fx0(kappa, bx, cx, dx, ex0, shx, svx, c, o):
    """F_x0 = D sin(C atan(theta(kappa_x))) + S_V, kappa_x = kappa + S_H (eq. 4.E9)."""
    kx_ = kappa + shx
    ex = min(ex0 * (1.0 - c[o + TC.PEX4] * _sgn(kx_)), 1.0)
    return _mf_sin(bx, cx, dx, ex, kx_) + svx


@jit
def _fy0(a_star, by, cy, dy, ey0, shy, svy, c, o):
    """F_y0 = D sin(C atan(theta(alpha_y))) + S_V, alpha_y = alpha* + S_H (eq. 4.E19)."""
    ay = a_star + shy
    ey = min(ey0 * (1.0 - c[o + TC.PEY3] * _sgn(ay)), 1.0)
    return _mf_sin(by, cy, dy, ey, ay) + svy


@jit
def _g_ky(kappa, a_star, dfz, c, o):
    """G_yk (eq. 4.E58-4.E63) at one tyre's alpha*, clipped at 0 (slips already divided
    by mu_road)."""
    byk = c[o + TC.RBY1] * c[o + TC.LYKA] / math.sqrt(1.0 + _sq(c[o + TC.RBY2] * (a_star - c[o + TC.RBY3])))
    cyk = c[o + TC.RCY1]
    eyk = min(c[o + TC.REY1] + c[o + TC.REY2] * dfz, 1.0)
    shyk = c[o + TC.RHY1] + c[o + TC.RHY2] * dfz
    g = _mf_cos(byk, cyk, eyk, kappa + shyk) / _mf_cos(byk, cyk, eyk, shyk)
    return g if g > 0.0 else 0.0


@jit
def _svyk(kappa, a_star, fz, dfz, muy, c, o):
    """S_Vyk: kappa-induced side force of one tyre (eq. 4.E64-4.E65), slips divided by mu_road."""
    dvyk = muy * fz * (c[o + TC.RVY1] + c[o + TC.RVY2] * dfz) / math.sqrt(1.0 + _sq(c[o + TC.RVY4] * a_star))
    return dvyk * math.sin(c[o + TC.RVY5] * math.atan(c[o + TC.RVY6] * kappa)) * c[o + TC.LVYKA]


@jit
def _align_terms(fz, fz0p, dfz, lmuy, by, cy, c, o):
    """Pneumatic trail and residual torque factors of one tyre (eq. 4.E31-4.E49):
    (B_t, C_t, D_t, E_t0, S_Ht, B_r, D_r)."""
    r0 = c[o + TC.UNLOADED_RADIUS]
    lky_lmuy = c[o + TC.LKY] / lmuy
    bt = (c[o + TC.QBZ1] + c[o + TC.QBZ2] * dfz + c[o + TC.QBZ3] * dfz * dfz) * lky_lmuy
    ct = c[o + TC.QCZ1]
    dt = fz * (c[o + TC.QDZ1] + c[o + TC.QDZ2] * dfz) * (r0 / fz0p) * c[o + TC.LTR]
    et0 = c[o + TC.QEZ1] + c[o + TC.QEZ2] * dfz + c[o + TC.QEZ3] * dfz * dfz
    sht = c[o + TC.QHZ1] + c[o + TC.QHZ2] * dfz
    br = c[o + TC.QBZ9] * lky_lmuy + c[o + TC.QBZ10] * by * cy
    dr = fz * r0 * (c[o + TC.QDZ6] + c[o + TC.QDZ7] * dfz) * c[o + TC.LRES] * lmuy
    return bt, ct, dt, et0, sht, br, dr


@jit
def _g_xa(a_star, bxa, cxa, exa, shxa, gxa0):
    """G_xa (eq. 4.E50-4.E57) at one tyre's alpha* / mu_road, clipped at 0."""
    g = _mf_cos(bxa, cxa, exa, a_star + shxa) / gxa0
    return g if g > 0.0 else 0.0


@jit
def _mz(a_star, cos_a, kk, fy_prime, fy, fx, bt, ct, dt, et0, sht, br, dr, shf, fz0p, c, o):
    """M_z = -t F_y' + M_zr + s F_x of one tyre, combined slip (eq. 4.E71-4.E78):
    the trail and the residual torque at the equivalent slips sqrt(alpha^2 + (K_x/K_y kappa)^2)."""
    at = a_star + sht
    ateq = math.copysign(math.sqrt(at * at + kk), at)
    et = min(et0 * (1.0 + c[o + TC.QEZ4] * TWO_OVER_PI * math.atan(bt * ct * ateq)), 1.0)
    trail = dt * _mf_cos(bt, ct, et, ateq) * cos_a
    ar = a_star + shf
    areq = math.copysign(math.sqrt(ar * ar + kk), ar)
    mzr = dr * cos_a / math.sqrt(1.0 + _sq(br * areq))
    s = c[o + TC.UNLOADED_RADIUS] * (c[o + TC.SSZ1] + c[o + TC.SSZ2] * fy / fz0p) * c[o + TC.LS]
    return -trail * fy_prime + mzr + s * fx


@jit
def _combined_x_terms(kappa, dfz, c, o):
    """(B_xa, C_xa, E_xa, S_Hxa, G_xa0): the kappa-only part of G_xa, shared by the pair
    (kappa already divided by mu_road)."""
    bxa = c[o + TC.RBX1] * c[o + TC.LXAL] / math.sqrt(1.0 + _sq(c[o + TC.RBX2] * kappa))
    cxa = c[o + TC.RCX1]
    exa = min(c[o + TC.REX1] + c[o + TC.REX2] * dfz, 1.0)
    shxa = c[o + TC.RHX1]
    gxa0 = _mf_cos(bxa, cxa, exa, shxa)
    return bxa, cxa, exa, shxa, gxa0


@jit
def _has_mz(c, o):
    return (
        c[o + TC.QDZ1] != 0.0
        or c[o + TC.QDZ2] != 0.0
        or c[o + TC.QDZ6] != 0.0
        or c[o + TC.QDZ7] != 0.0
        or c[o + TC.SSZ1] != 0.0
        or c[o + TC.SSZ2] != 0.0
    )


@jit
def axle_forces_tan(kappa, tan_alpha, fz_axle, mu_road, c, o):
    """(F_x, F_y, M_z) of an axle's mirrored pair [N, N, N m], combined slip, model signs.

    ``tan_alpha`` = tan of the model slip angle (alpha* of eq. 4.E3 with the sign flipped:
    the left tyre sees alpha* = -tan_alpha, the mirrored right one +tan_alpha).
    """
    return _axle(kappa, tan_alpha, fz_axle, mu_road, c, o, True)


@jit
def axle_forces_tan_xy(kappa, tan_alpha, fz_axle, mu_road, c, o):
    """(F_x, F_y, 0) of an axle from tan of the slip angle: ``axle_forces_tan`` without the
    aligning torque, for an axle whose M_z nothing uses (the rear of a single-track model)."""
    return _axle(kappa, tan_alpha, fz_axle, mu_road, c, o, False)


@jit
def axle_forces_xy(kappa, alpha, fz_axle, mu_road, c, o):
    """(F_x, F_y) of an axle [N], as ``axle_forces`` without the aligning torque (cheaper:
    for an axle whose M_z nothing uses)."""
    fx, fy, _ = _axle(kappa, math.tan(alpha), fz_axle, mu_road, c, o, False)
    return fx, fy


@jit
def _axle(kappa, tan_alpha, fz_axle, mu_road, c, o, with_mz):
    """The mirrored pair's (F_x, F_y, M_z); M_z = 0 unless ``with_mz``.

    The load terms are evaluated once for both tyres (they share F_z / 2). At alpha = 0
    (straight running, most of a drive) the pair is :func:`_straight`.
    """
    if fz_axle <= 0.0 or mu_road <= 0.0:
        return 0.0, 0.0, 0.0
    fz = _tyre_load(fz_axle, c, o)
    fz0p, dfz = _load(fz, c, o)
    lmux = mu_road * c[o + TC.LMUX]
    lmuy = mu_road * c[o + TC.LMUY]
    bx, cx, dx, ex0, shx, svx, kx = _long_terms(fz, dfz, lmux, c, o)
    by, cy, dy, ey0, shy, svy, ky, muy = _lat_terms(fz, fz0p, dfz, lmuy, c, o)
    fx0 = _fx0(kappa, bx, cx, dx, ex0, shx, svx, c, o)
    f_max = 2.0 * _peak_force(cx, dx, svx, cy, dy, svy)
    t = tan_alpha
    if t == 0.0:
        return _straight(fx0, f_max)
    kn = kappa / mu_road
    tn = t / mu_road
    fx_l, fx_r = _pair_fx(fx0, kn, tn, dfz, c, o)
    fy_l = _fy0(-t, by, cy, dy, ey0, shy, svy, c, o)
    fy_r = _fy0(t, by, cy, dy, ey0, shy, svy, c, o)
    if kappa != 0.0:  # G_yk = 1 exactly at kappa = 0
        fy_l *= _g_ky(kn, -tn, dfz, c, o)
        fy_r *= _g_ky(kn, tn, dfz, c, o)
    fx, fy = _friction_bound(fx_l + fx_r, fy_l - fy_r, f_max)
    if not with_mz or not _has_mz(c, o):
        return fx, fy, 0.0
    svk = _svyk(kn, tn, fz, dfz, muy, c, o) if c[o + TC.SSZ2] != 0.0 else 0.0
    bt, ct, dt, et0, sht, br, dr = _align_terms(fz, fz0p, dfz, lmuy, by, cy, c, o)
    kk = _sq(kx / ky * kappa)
    cos_a = 1.0 / math.sqrt(1.0 + t * t)
    shf = shy + svy / ky
    mz_l = _mz(-t, cos_a, kk, fy_l, fy_l + svk, fx_l, bt, ct, dt, et0, sht, br, dr, shf, fz0p, c, o)
    mz_r = _mz(t, cos_a, kk, fy_r, fy_r + svk, fx_r, bt, ct, dt, et0, sht, br, dr, shf, fz0p, c, o)
    return fx, fy, mz_l - mz_r


@jit
def axle_forces_split(kappa, tan_alpha, fz_axle, dfz_lat, mu_road, c, o, with_mz):
    """(F_x, F_y, M_z) of the axle with its lateral load transfer [N, N, N m].

    One tyre carries F_z / 2 - dfz_lat, the other F_z / 2 + dfz_lat, |dfz_lat| at most F_z / 2
    (beyond that the inner wheel has lifted and carries nothing). Each tyre counts as its
    mirrored pair's mean at its own load, half of :func:`axle_forces_tan` at twice that load:
    the load sensitivity of the formulas (PDY2, PKY1-2, ...) gives the axle less force than
    two tyres at F_z / 2, and the data's asymmetric shifts (conicity, ply steer of one test
    tyre) cancel as in the pair, so the transfer acts in even powers of dfz_lat
    (docs/model.md "Limit balance"). With dfz_lat = 0 this is :func:`axle_forces_tan`
    exactly; ``with_mz`` False gives M_z = 0.
    """
    if dfz_lat == 0.0:
        return _axle(kappa, tan_alpha, fz_axle, mu_road, c, o, with_mz)
    d = min(abs(dfz_lat), 0.5 * fz_axle)
    fx_i, fy_i, mz_i = _axle(kappa, tan_alpha, fz_axle - 2.0 * d, mu_road, c, o, with_mz)
    fx_o, fy_o, mz_o = _axle(kappa, tan_alpha, fz_axle + 2.0 * d, mu_road, c, o, with_mz)
    return 0.5 * (fx_i + fx_o), 0.5 * (fy_i + fy_o), 0.5 * (mz_i + mz_o)


@jit
def _straight(fx0, f_max):
    """The pair at alpha = 0 (straight running): both tyres see the same slips, alpha* = -0
    and +0 entering the formulas only through alpha* + S_H and squares. So G_xa = 1
    (eq. 4.E50 at alpha_S = S_Hxa: the weight over itself), and the two tyres' side forces
    and aligning torques, the same numbers, cancel exactly: nothing but F_x0 is evaluated."""
    fx, fy = _friction_bound(fx0 + fx0, 0.0, f_max)
    return fx, fy, 0.0


@jit
def _pair_fx(fx0, kn, tn, dfz, c, o):
    """(F_x of the left tyre, of the right) = G_xa(-+alpha* / mu_road) F_x0. Where F_x0 = 0
    (no slip) the weights are not evaluated: G_xa is finite and >= 0, so G_xa F_x0 is
    that zero itself."""
    if fx0 == 0.0:
        return fx0, fx0
    bxa, cxa, exa, shxa, gxa0 = _combined_x_terms(kn, dfz, c, o)
    return _g_xa(-tn, bxa, cxa, exa, shxa, gxa0) * fx0, _g_xa(tn, bxa, cxa, exa, shxa, gxa0) * fx0


@jit
def _peak_force(cx, dx, svx, cy, dy, svy):
    """max(peak |F_x0|, peak |F_y0|) of one tyre [N]: D + |S_V|, D sin(C pi/2) where C < 1."""
    px = (dx if cx >= 1.0 else dx * math.sin(cx * 0.5 * math.pi)) + abs(svx)
    py = (dy if cy >= 1.0 else dy * math.sin(cy * 0.5 * math.pi)) + abs(svy)
    return max(px, py)


@jit
def _friction_bound(fx, fy, f_max):
    """(F_x, F_y) scaled together onto |F| = f_max where they exceed it (a part in 1e15
    inside, so that rounding never puts the result above the bound)."""
    f2 = fx * fx + fy * fy
    if f2 <= f_max * f_max:
        return fx, fy
    k = f_max / math.sqrt(f2) * (1.0 - 1e-15)
    return fx * k, fy * k


@jit
def axle_forces(kappa, alpha, fz_axle, mu_road, c, o):
    """(F_x, F_y, M_z) of an axle [N, N, N m], combined slip; alpha [rad], |alpha| < pi/2."""
    return axle_forces_tan(kappa, math.tan(alpha), fz_axle, mu_road, c, o)


@jit
def tyre_forces_iso(kappa, alpha_star, fz, mu_road, c, o):
    """(F_x, F_y, M_z) of one tyre as the file describes it: ISO signs, alpha_star = tan
    of the ISO slip angle, F_z of the tyre [N]. Includes S_Vyk; no friction bound."""
    if fz <= 0.0 or mu_road <= 0.0:
        return 0.0, 0.0, 0.0
    fz = min(fz, c[o + TC.FZMAX])
    fz0p, dfz = _load(fz, c, o)
    lmux = mu_road * c[o + TC.LMUX]
    lmuy = mu_road * c[o + TC.LMUY]
    bx, cx, dx, ex0, shx, svx, kx = _long_terms(fz, dfz, lmux, c, o)
    by, cy, dy, ey0, shy, svy, ky, muy = _lat_terms(fz, fz0p, dfz, lmuy, c, o)
    kn = kappa / mu_road
    an = alpha_star / mu_road
    bxa, cxa, exa, shxa, gxa0 = _combined_x_terms(kn, dfz, c, o)
    fx = _g_xa(an, bxa, cxa, exa, shxa, gxa0) * _fx0(kappa, bx, cx, dx, ex0, shx, svx, c, o)
    fy_prime = _g_ky(kn, an, dfz, c, o) * _fy0(alpha_star, by, cy, dy, ey0, shy, svy, c, o)
    fy = fy_prime + _svyk(kn, an, fz, dfz, muy, c, o)
    bt, ct, dt, et0, sht, br, dr = _align_terms(fz, fz0p, dfz, lmuy, by, cy, c, o)
    kk = _sq(kx / ky * kappa)
    cos_a = 1.0 / math.sqrt(1.0 + alpha_star * alpha_star)
    mz = _mz(alpha_star, cos_a, kk, fy_prime, fy, fx, bt, ct, dt, et0, sht, br, dr, shy + svy / ky, fz0p, c, o)
    return fx, fy, mz


@jit
def axle_fx0(kappa, fz_axle, mu_road, c, o):
    """Pure longitudinal force of the axle [N]: 2 F_x0(kappa, F_z/2)."""
    if fz_axle <= 0.0 or mu_road <= 0.0:
        return 0.0
    fz = _tyre_load(fz_axle, c, o)
    fz0p, dfz = _load(fz, c, o)
    bx, cx, dx, ex0, shx, svx, kx = _long_terms(fz, dfz, mu_road * c[o + TC.LMUX], c, o)
    return 2.0 * _fx0(kappa, bx, cx, dx, ex0, shx, svx, c, o)


@jit
def axle_fy0(alpha, fz_axle, mu_road, c, o):
    """Pure lateral force of the axle [N], model signs: F_y0(-tan a) - F_y0(tan a)."""
    if fz_axle <= 0.0 or mu_road <= 0.0:
        return 0.0
    fz = _tyre_load(fz_axle, c, o)
    fz0p, dfz = _load(fz, c, o)
    by, cy, dy, ey0, shy, svy, ky, muy = _lat_terms(fz, fz0p, dfz, mu_road * c[o + TC.LMUY], c, o)
    t = math.tan(alpha)
    return _fy0(-t, by, cy, dy, ey0, shy, svy, c, o) - _fy0(t, by, cy, dy, ey0, shy, svy, c, o)


@jit
def axle_slip_stiffness(fz_axle, c, o):
    """(dF_x/dkappa, dF_y/dalpha) of the axle at zero slip [N, N/rad] (mu_road = 1;
    the stiffness K of the formula does not depend on mu, the slope at the shifted zero
    only to second order in B S_H)."""
    if fz_axle <= 0.0:
        return 0.0, 0.0
    fz = _tyre_load(fz_axle, c, o)
    fz0p, dfz = _load(fz, c, o)
    bx, cx, dx, ex0, shx, svx, kx = _long_terms(fz, dfz, c[o + TC.LMUX], c, o)
    by, cy, dy, ey0, shy, svy, ky, muy = _lat_terms(fz, fz0p, dfz, c[o + TC.LMUY], c, o)
    ex = min(ex0 * (1.0 - c[o + TC.PEX4] * _sgn(shx)), 1.0)
    ey = min(ey0 * (1.0 - c[o + TC.PEY3] * _sgn(shy)), 1.0)
    return 2.0 * _mf_slope(bx, cx, dx, ex, shx), -2.0 * _mf_slope(by, cy, dy, ey, shy)


@jit
def axle_peak_mu(fz_axle, mu_road, c, o):
    """mu_peak = max(peak |F_x|, peak |F_y|) / F_z of the axle: D + |S_V| per tyre, with D
    sin(C pi/2) where C < 1 (the curve then peaks at infinite slip)."""
    if fz_axle <= 0.0 or mu_road <= 0.0:
        return 0.0
    fz = _tyre_load(fz_axle, c, o)
    fz0p, dfz = _load(fz, c, o)
    bx, cx, dx, ex0, shx, svx, kx = _long_terms(fz, dfz, mu_road * c[o + TC.LMUX], c, o)
    by, cy, dy, ey0, shy, svy, ky, muy = _lat_terms(fz, fz0p, dfz, mu_road * c[o + TC.LMUY], c, o)
    return _peak_force(cx, dx, svx, cy, dy, svy) / (0.5 * fz_axle)


@jit
def relaxation_lengths(fz_axle, c, o):
    """(sigma_kappa, sigma_alpha) [m] of the axle's tyres at F_z = fz_axle / 2 (MF-Tyre 5.2):
    sigma_k = F_z (PTX1 + PTX2 df_z) exp(-PTX3 df_z) R0 / FNOMIN LSGKP,
    sigma_a = PTY1 sin(2 atan(F_z / (PTY2 F_z0'))) R0 LFZO LSGAL."""
    if fz_axle <= 0.0:
        return 0.0, 0.0
    fz = _tyre_load(fz_axle, c, o)
    fz0p, dfz = _load(fz, c, o)
    r0 = c[o + TC.UNLOADED_RADIUS]
    sk = (
        fz
        * (c[o + TC.PTX1] + c[o + TC.PTX2] * dfz)
        * math.exp(-c[o + TC.PTX3] * dfz)
        * r0
        / c[o + TC.FNOMIN]
        * c[o + TC.LSGKP]
    )
    return sk, lateral_relaxation_length(fz_axle, c, o)


@jit
def lateral_relaxation_length(fz_axle, c, o):
    """sigma_alpha [m] of the axle's tyres at F_z = fz_axle / 2 (MF-Tyre 5.2, without camber):
    PTY1 sin(2 atan(F_z / (PTY2 F_z0'))) R0 LFZO LSGAL, the sine written as 2 q / (1 + q^2)
    (no transcendental call: the wheel model evaluates it at every step's load)."""
    if fz_axle <= 0.0:
        return 0.0
    fz = _tyre_load(fz_axle, c, o)
    fz0p = c[o + TC.FNOMIN] * c[o + TC.LFZO]
    q = fz / (c[o + TC.PTY2] * fz0p)
    return c[o + TC.PTY1] * (2.0 * q / (1.0 + q * q)) * c[o + TC.UNLOADED_RADIUS] * c[o + TC.LFZO] * c[o + TC.LSGAL]


@jit
def _lateral_peak(fz_tyre, mu_road, c, o):
    """D_y + |S_Vy| of one tyre at its own load [N] (eq. 4.E22, 4.E29): what its side force
    never exceeds in pure slip."""
    if fz_tyre <= 0.0:
        return 0.0
    fz = min(fz_tyre, c[o + TC.FZMAX])
    fz0p, dfz = _load(fz, c, o)
    lmuy = mu_road * c[o + TC.LMUY]
    dy = (c[o + TC.PDY1] + c[o + TC.PDY2] * dfz) * lmuy * fz
    svy = fz * (c[o + TC.PVY1] + c[o + TC.PVY2] * dfz) * c[o + TC.LVY] * lmuy
    return abs(dy) + abs(svy)


@jit
def axle_lateral_peak(fz_axle, dfz_lat, mu_road, c, o):
    """Peak side force of the axle [N] with its lateral load transfer (the tyres at
    F_z / 2 -+ dfz_lat, as :func:`axle_forces_split`): the bound of a transient side force,
    polynomial in the loads (no Magic Formula call)."""
    if fz_axle <= 0.0 or mu_road <= 0.0:
        return 0.0
    d = min(abs(dfz_lat), 0.5 * fz_axle)
    return _lateral_peak(0.5 * fz_axle - d, mu_road, c, o) + _lateral_peak(0.5 * fz_axle + d, mu_road, c, o)
