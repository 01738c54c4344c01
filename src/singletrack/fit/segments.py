"""A log on one uniform time grid, smoothed where a derivative is needed, and cut into the
stretches each estimator reads: gear locked, coasting, steering at speed."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..logs.format import LogError, LogTable

#: The grid every fit works on [Hz]: finer than any dynamics the linear fits resolve.
GRID_HZ = 50.0
#: Slowest speed a fit reads [m/s]: below it the wheel speeds and slip angles lose meaning.
MIN_SPEED = 5.0


@dataclass
class Grid:
    """The log's columns interpolated onto a uniform grid (NaN where the log had none)."""

    t: np.ndarray
    cols: dict[str, np.ndarray]
    source: str

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def has(self, name: str) -> bool:
        return name in self.cols and bool(np.isfinite(self.cols[name]).any())

    def get(self, name: str) -> np.ndarray:
        if name not in self.cols:
            raise LogError(f"{self.source}: the fit needs column {name!r}, which the log lacks")
        return self.cols[name]

    def part(self, mask: np.ndarray) -> Grid:
        """The same grid with every column NaN outside ``mask`` (a held-out part stays unseen)."""
        cols = {k: np.where(mask, v, np.nan) for k, v in self.cols.items()}
        return Grid(self.t, cols, self.source)


_HELD = ("automatic_gear", "gear_type_switch", "manual_gear_stick", "gear", "brake_pressed", "clutch_state")


def to_grid(log: LogTable, source: str, rate_hz: float = GRID_HZ) -> Grid:
    """Every column of ``log`` on a uniform ``rate_hz`` grid: linear between a signal's own
    samples, held for the discrete ones, NaN across gaps longer than 0.5 s."""
    t_log = log.column("time_s")
    n = int(math.floor((t_log[-1] - t_log[0]) * rate_hz)) + 1
    t = t_log[0] + np.arange(n) / rate_hz
    cols: dict[str, np.ndarray] = {}
    for name in log.columns[1:]:
        y = log.column(name)
        ok = np.isfinite(y)
        if ok.sum() < 2:
            cols[name] = np.full(n, np.nan)
            continue
        ts, ys = t_log[ok], y[ok]
        if name in _HELD:
            idx = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(ts) - 1)
            out = ys[idx]
        else:
            out = np.interp(t, ts, ys)
        k = np.searchsorted(ts, t)
        gap = np.ones(n, dtype=bool)
        inside = (k > 0) & (k < len(ts))
        gap[inside] = (ts[k[inside]] - ts[k[inside] - 1]) > 0.5
        exact = np.zeros(n, dtype=bool)
        kk = np.clip(k, 0, len(ts) - 1)
        exact = np.abs(ts[kk] - t) < 1e-9
        out = np.where(gap & ~exact, np.nan, out)
        cols[name] = out
    return Grid(t, cols, source)


def smooth(y: np.ndarray, dt: float, seconds: float) -> np.ndarray:
    """Centred moving average over ``seconds`` (NaN where any sample in the window is NaN)."""
    w = max(1, int(round(seconds / dt)) | 1)
    if w == 1:
        return y.copy()
    kernel = np.ones(w) / w
    filled = np.where(np.isfinite(y), y, 0.0)
    bad = np.convolve((~np.isfinite(y)).astype(float), np.ones(w), mode="same") > 0
    out = np.convolve(filled, kernel, mode="same")
    half = w // 2
    out[:half] = np.nan
    out[len(out) - half :] = np.nan
    return np.where(bad, np.nan, out)


def derivative(y: np.ndarray, dt: float, seconds: float = 0.5) -> np.ndarray:
    """dy/dt of ``y`` smoothed over ``seconds`` (central differences of the smoothed signal)."""
    ys = smooth(y, dt, seconds)
    d = np.full_like(ys, np.nan)
    d[1:-1] = (ys[2:] - ys[:-2]) / (2.0 * dt)
    return d


def runs(mask: np.ndarray, t: np.ndarray, min_s: float = 0.0) -> list[tuple[float, float]]:
    """The (start, end) times of the stretches where ``mask`` holds, each at least ``min_s`` long."""
    m = np.asarray(mask, dtype=bool)
    out = []
    edges = np.flatnonzero(np.diff(np.concatenate(([0], m.astype(np.int8), [0]))))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if t[b - 1] - t[a] >= min_s:
            out.append((float(t[a]), float(t[b - 1])))
    return out


def ratio_clusters(
    rho: np.ndarray, steady: np.ndarray, dt: float, min_s: float = 2.0
) -> list[tuple[float, np.ndarray]]:
    """Engine-to-road speed ratios the log holds for at least ``min_s``: (centre, mask) of each
    group of steady samples whose ratios lie within 1 % of the next. A locked gear is such a
    group; a slipping converter or a shift spreads out and forms none."""
    idx = np.flatnonzero(steady & np.isfinite(rho))
    if idx.size == 0:
        return []
    order = idx[np.argsort(rho[idx])]
    vals = rho[order]
    breaks = np.flatnonzero(np.diff(vals) > 0.01 * vals[:-1]) + 1
    out = []
    for group in np.split(order, breaks):
        if group.size * dt < min_s:
            continue
        centre = float(np.median(rho[group]))
        mask = np.zeros(rho.shape, dtype=bool)
        mask[group] = True
        out.append((centre, mask))
    return out


def locked_mask(grid: Grid, driven_rear: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(rho, steady): the engine speed over the driven wheels' circumferential speed (the
    car's speed where the log has no wheel speeds) [rad/s per m/s], and where it holds still
    within 1 % over a second, the engine running and the car above MIN_SPEED. Over the
    driven wheels the ratio is the gearing's own, whatever the tyres' drive slip."""
    wheel = "wheel_speed_rear_mps" if driven_rear else "wheel_speed_front_mps"
    v = grid.get(wheel) if grid.has(wheel) else grid.get("vx_mps")
    w = grid.get("engine_speed_rpm") * (math.pi / 30.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.where((v > MIN_SPEED) & (w > 50.0), w / v, np.nan)
    mean = smooth(rho, grid.dt, 1.0)
    sq = smooth(rho * rho, grid.dt, 1.0)
    with np.errstate(invalid="ignore"):
        spread = np.sqrt(np.maximum(sq - mean * mean, 0.0))
        steady = np.isfinite(spread) & (spread < 0.01 * mean)
    if grid.has("gear"):
        steady &= grid.get("gear") != 0
    if grid.has("automatic_gear"):
        steady &= grid.get("automatic_gear") != 0
    return rho, steady


def neutral_mask(grid: Grid) -> np.ndarray:
    """Where the log says no gear drives the wheels (lever or gear in N)."""
    n = len(grid.t)
    out = np.zeros(n, dtype=bool)
    for name in ("gear", "automatic_gear"):
        if grid.has(name):
            out |= grid.get(name) == 0
    return out


def gears_from_log(car, v: np.ndarray, w: np.ndarray, lever: np.ndarray, dt: float) -> np.ndarray:
    """The gear engaged at each sample: the car's gear whose overall ratio lies nearest the
    logged engine speed over road speed (a log carries the lever, not the gear), a change
    kept only when it lasts 0.5 s, 0 where the lever is in N; held where the ratio is unknown."""
    ratios = np.array([i * car.i_fd / car.r for i in car.ratios])
    n = len(v)
    raw = np.zeros(n, dtype=int)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = w / v
    ok = np.isfinite(rho) & (v > MIN_SPEED)
    raw[ok] = np.argmin(np.abs(np.log(ratios[None, :] / rho[ok, None])), axis=1) + 1
    out = np.zeros(n, dtype=int)
    cur = next((int(x) for x in raw if x > 0), 1)
    hold = int(round(0.5 / dt))
    for k in range(n):
        if raw[k] > 0 and raw[k] != cur and (raw[k : k + hold] == raw[k]).all():
            cur = int(raw[k])
        out[k] = cur
    out[np.nan_to_num(lever, nan=1.0) <= 0] = 0
    return out
