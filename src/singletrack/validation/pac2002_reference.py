"""An independent evaluation of the PAC2002 tyre formulas, for the validation battery.

Written again from Pacejka, *Tire and Vehicle Dynamics* (2006), sec. 4.3.2 (MF 5.2 without
camber and turn slip) in numpy, from the coefficient names, without the model's compiled
code: one tyre in the file's ISO signs with every term (S_Vyk included), and the axle as
that tyre plus its explicit mirror image, so that the cancellations the model relies on are
shown here, not assumed. No series, no shortcuts: plain atan/sin/cos everywhere.

The model's two additions (docs/tyres.md) are written here too: the combined-slip weights
at the slips divided by the road friction, and the axle's resultant bounded by
mu_peak F_z, with mu_peak the larger pure-slip peak D + |S_V| per unit load, and the load
the formulas see limited to the file's FZMAX.
"""

from __future__ import annotations

import numpy as np


def _mf(b, c, e, x):
    """C atan(B x - E (B x - atan(B x)))."""
    return c * np.arctan(b * x - e * (b * x - np.arctan(b * x)))


def tyre_iso(p: dict[str, float], kappa, alpha_iso, fz, mu_road):
    """(F_x, F_y, M_z, F_x0, F_y0, peak force) of one tyre: ISO slip angle, load fz [N]."""
    kappa, alpha_iso, fz = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (kappa, alpha_iso, fz)))
    fz = np.minimum(fz, p["FZMAX"])  # the data's load range
    a = np.tan(alpha_iso)  # alpha*
    cos_a = np.cos(alpha_iso)
    fz0 = p["FNOMIN"] * p["LFZO"]
    dfz = (fz - fz0) / fz0
    lmx, lmy = mu_road * p["LMUX"], mu_road * p["LMUY"]
    # pure longitudinal, eq. 4.E9-4.E18
    shx = (p["PHX1"] + p["PHX2"] * dfz) * p["LHX"]
    kx_ = kappa + shx
    cx = p["PCX1"] * p["LCX"]
    dx = (p["PDX1"] + p["PDX2"] * dfz) * lmx * fz
    ex = np.minimum(
        (p["PEX1"] + p["PEX2"] * dfz + p["PEX3"] * dfz**2) * (1 - p["PEX4"] * np.where(kx_ >= 0, 1, -1)) * p["LEX"], 1
    )
    kxk = fz * (p["PKX1"] + p["PKX2"] * dfz) * np.exp(p["PKX3"] * dfz) * p["LKX"]
    bx = kxk / (cx * dx + 1e-9)
    svx = fz * (p["PVX1"] + p["PVX2"] * dfz) * p["LVX"] * lmx
    fx0 = dx * np.sin(_mf(bx, cx, ex, kx_)) + svx
    # pure lateral, eq. 4.E19-4.E30
    shy = (p["PHY1"] + p["PHY2"] * dfz) * p["LHY"]
    ay = a + shy
    cy = p["PCY1"] * p["LCY"]
    muy = (p["PDY1"] + p["PDY2"] * dfz) * lmy
    dy = muy * fz
    ey = np.minimum((p["PEY1"] + p["PEY2"] * dfz) * (1 - p["PEY3"] * np.where(ay >= 0, 1, -1)) * p["LEY"], 1)
    kya = p["PKY1"] * fz0 * np.sin(2 * np.arctan(fz / (p["PKY2"] * fz0))) * p["LKY"]
    by = kya / (cy * dy + 1e-9)
    svy = fz * (p["PVY1"] + p["PVY2"] * dfz) * p["LVY"] * lmy
    fy0 = dy * np.sin(_mf(by, cy, ey, ay)) + svy
    # combined, eq. 4.E50-4.E67, at the slips over the road friction
    kn, an = kappa / mu_road, a / mu_road
    bxa = p["RBX1"] * np.cos(np.arctan(p["RBX2"] * kn)) * p["LXAL"]
    exa = np.minimum(p["REX1"] + p["REX2"] * dfz, 1)
    gxa = np.cos(_mf(bxa, p["RCX1"], exa, an + p["RHX1"])) / np.cos(_mf(bxa, p["RCX1"], exa, p["RHX1"]))
    fx = np.maximum(gxa, 0) * fx0
    byk = p["RBY1"] * np.cos(np.arctan(p["RBY2"] * (an - p["RBY3"]))) * p["LYKA"]
    eyk = np.minimum(p["REY1"] + p["REY2"] * dfz, 1)
    shyk = p["RHY1"] + p["RHY2"] * dfz
    gyk = np.cos(_mf(byk, p["RCY1"], eyk, kn + shyk)) / np.cos(_mf(byk, p["RCY1"], eyk, shyk))
    dvyk = muy * fz * (p["RVY1"] + p["RVY2"] * dfz) * np.cos(np.arctan(p["RVY4"] * an))
    svyk = dvyk * np.sin(p["RVY5"] * np.arctan(p["RVY6"] * kn)) * p["LVYKA"]
    fy_prime = np.maximum(gyk, 0) * fy0
    fy = fy_prime + svyk
    mz = _aligning(p, a, cos_a, kappa, fz, fz0, dfz, lmy, kxk, kya, by, cy, shy, svy, fx, fy, fy_prime)
    peak = np.maximum(_peak(cx, dx) + np.abs(svx), _peak(cy, dy) + np.abs(svy))
    return fx, fy, mz, fx0, fy0, peak


def _peak(c, d):
    """Largest value of D sin(C atan(x)) over x: D, or D sin(C pi/2) for C < 1 (at x = inf)."""
    return d if c >= 1 else d * np.sin(c * np.pi / 2)


def _aligning(p, a, cos_a, kappa, fz, fz0, dfz, lmy, kxk, kya, by, cy, shy, svy, fx, fy, fy_prime):
    """M_z = -t F_y' + M_zr + s F_x at the equivalent slips (eq. 4.E31-4.E49, 4.E71-4.E78)."""
    r0 = p["UNLOADED_RADIUS"]
    ratio2 = (kxk / kya * kappa) ** 2
    at = a + p["QHZ1"] + p["QHZ2"] * dfz
    at_eq = np.sqrt(at**2 + ratio2) * np.where(at >= 0, 1, -1)
    bt = (p["QBZ1"] + p["QBZ2"] * dfz + p["QBZ3"] * dfz**2) * p["LKY"] / lmy
    ct = p["QCZ1"]
    dt = fz * (p["QDZ1"] + p["QDZ2"] * dfz) * r0 / fz0 * p["LTR"]
    et = np.minimum(
        (p["QEZ1"] + p["QEZ2"] * dfz + p["QEZ3"] * dfz**2) * (1 + p["QEZ4"] * (2 / np.pi) * np.arctan(bt * ct * at_eq)),
        1,
    )
    t = dt * np.cos(_mf(bt, ct, et, at_eq)) * cos_a
    ar = a + shy + svy / kya
    ar_eq = np.sqrt(ar**2 + ratio2) * np.where(ar >= 0, 1, -1)
    br = p["QBZ9"] * p["LKY"] / lmy + p["QBZ10"] * by * cy
    dr = fz * r0 * (p["QDZ6"] + p["QDZ7"] * dfz) * p["LRES"] * lmy
    mzr = dr * np.cos(np.arctan(br * ar_eq)) * cos_a
    s = r0 * (p["SSZ1"] + p["SSZ2"] * fy / fz0) * p["LS"]
    return -t * fy_prime + mzr + s * fx


def axle(p: dict[str, float], kappa, alpha, fz_axle, mu_road):
    """(F_x, F_y, M_z, F_x0, F_y0, mu_peak) of an axle in model signs (alpha > 0 gives
    F_y > 0): the left tyre at alpha_iso = -alpha and half the load, the right tyre its mirror
    image (its own slip angle +alpha in mirrored axes, its F_y and M_z mirrored back)."""
    fz = 0.5 * np.asarray(fz_axle, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    lx, ly, lm, lx0, ly0, peak = tyre_iso(p, kappa, -alpha, fz, mu_road)
    rx, ry, rm, rx0, ry0, _ = tyre_iso(p, kappa, alpha, fz, mu_road)
    fx, fy = lx + rx, ly - ry
    scale = np.minimum(1.0, 2 * peak / np.maximum(np.hypot(fx, fy), 1e-300))
    return fx * scale, fy * scale, lm - rm, lx0 + rx0, ly0 - ry0, peak / fz  # fz: the real half load


def lateral_relaxation_length(p: dict[str, float], fz_tyre):
    """sigma_alpha [m] of one tyre at load ``fz_tyre`` (MF-Tyre 5.2 without camber, the load
    limited to FZMAX as above): PTY1 sin(2 atan(F_z / (PTY2 F_z0'))) R0 LFZO LSGAL."""
    fz = np.minimum(np.asarray(fz_tyre, dtype=float), p["FZMAX"])
    fz0 = p["FNOMIN"] * p["LFZO"]
    return p["PTY1"] * np.sin(2 * np.arctan(fz / (p["PTY2"] * fz0))) * p["UNLOADED_RADIUS"] * p["LFZO"] * p["LSGAL"]
