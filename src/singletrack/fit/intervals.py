"""95 % intervals of a least-squares fit from its Jacobian, widened for residuals that are
not independent from sample to sample (a log's residuals rarely are)."""

from __future__ import annotations

import math

import numpy as np

Z95 = 1.959963984540054


def effective_fraction(residuals: np.ndarray) -> float:
    """n_eff / n of a residual series from its lag-1 autocorrelation rho (an AR(1) view):
    (1 - rho) / (1 + rho), at most 1. Correlated residuals carry less information than their
    count says; without this the intervals would be far too narrow."""
    r = np.asarray(residuals, dtype=float)
    r = r[np.isfinite(r)]
    if r.size < 3:
        return 1.0
    r = r - r.mean()
    den = float(r @ r)
    if den == 0.0:
        return 1.0
    rho = float(r[1:] @ r[:-1]) / den
    rho = min(max(rho, 0.0), 0.999)
    return (1.0 - rho) / (1.0 + rho)


def covariance(
    jac: np.ndarray, residuals: np.ndarray, n_params: int, correlated: np.ndarray | None = None
) -> np.ndarray:
    """Parameter covariance s^2 (J^T J)^-1 with s^2 the residual variance, divided by the
    effective fraction of the residuals (``correlated``: the series to estimate it from, in
    time order; default ``residuals``). A singular J^T J gives infinite variances."""
    n = residuals.size
    dof = max(n - n_params, 1)
    s2 = float(residuals @ residuals) / dof
    frac = effective_fraction(residuals if correlated is None else correlated)
    jtj = jac.T @ jac
    try:
        cond = np.linalg.cond(jtj)
    except np.linalg.LinAlgError:
        cond = math.inf
    if not np.isfinite(cond) or cond > 1e14:
        return np.full((n_params, n_params), math.inf)
    return np.linalg.inv(jtj) * s2 / frac


def half_widths(cov: np.ndarray) -> np.ndarray:
    """95 % half-widths from a covariance's diagonal."""
    d = np.diag(cov)
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(d) & (d >= 0), Z95 * np.sqrt(np.abs(d)), math.inf)


def linear_fit(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x minimising |a x - b|, its 95 % half-widths and the residuals (rows in time order)."""
    x, *_ = np.linalg.lstsq(a, b, rcond=None)
    res = a @ x - b
    cov = covariance(a, res, a.shape[1])
    return x, half_widths(cov), res
