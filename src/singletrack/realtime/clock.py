"""Real-time pacing: hybrid sleep-then-spin to absolute deadlines, and lateness figures.

Deadlines are ``t0 + k * dt`` from the start time, never "last wake-up + dt",
so the loop cannot drift: a late tick is followed by shorter waits until the
loop is back on its grid. Sleeping alone wakes 50-500 us late on Linux
(timer slack, vCPU wake-up); spinning alone burns a core. So we sleep until
``spin_s`` before the deadline and spin the rest.
"""

from __future__ import annotations

import time

import numpy as np


def reduce_timer_slack() -> bool:
    """Ask Linux for 1 ns timer slack (default 50 us) so sleeps end closer to
    their target; harmless where unsupported. Returns whether it worked."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_TIMERSLACK = 29
        return libc.prctl(PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0
    except Exception:  # pragma: no cover - not Linux
        return False


class Pacer:
    """Waits for deadline k = t0 + k * dt; ``wait(k)`` returns the lateness [s]
    of the wake-up (>= 0: a deadline already passed is not waited for)."""

    def __init__(self, dt: float, spin_s: float = 300e-6, clock=time.perf_counter, sleep=time.sleep):
        self.dt = float(dt)
        self.spin_s = float(spin_s)
        self.clock = clock
        self.sleep = sleep
        self.t0 = clock()

    def deadline(self, k: int) -> float:
        return self.t0 + k * self.dt

    def wait(self, k: int) -> float:
        deadline = self.t0 + k * self.dt
        clock = self.clock
        now = clock()
        remaining = deadline - now - self.spin_s
        if remaining > 0.0:
            self.sleep(remaining)
        now = clock()
        while now < deadline:
            now = clock()
        return now - deadline


class LatenessStats:
    """Every tick's lateness kept (float32 us, grows as needed) for exact
    percentiles at the end, plus the overrun count (ticks later than one dt)."""

    def __init__(self, dt: float, capacity: int = 1 << 16):
        self.dt = dt
        self._data = np.empty(capacity, dtype=np.float32)
        self.n = 0
        self.overruns = 0
        self.max_s = 0.0

    def add(self, lateness_s: float) -> None:
        if self.n == self._data.shape[0]:
            self._data = np.concatenate([self._data, np.empty_like(self._data)])
        self._data[self.n] = lateness_s * 1e6
        self.n += 1
        if lateness_s > self.max_s:
            self.max_s = lateness_s
        if lateness_s > self.dt:
            self.overruns += 1

    def values_us(self, start: int = 0) -> np.ndarray:
        return self._data[start : self.n]

    def summary(self, start: int = 0) -> dict[str, float]:
        """p50, p99, p99.9 and max lateness [us], ticks and overruns (from tick ``start``)."""
        v = self.values_us(start)
        if v.size == 0:
            return {"ticks": 0, "p50_us": 0.0, "p99_us": 0.0, "p999_us": 0.0, "max_us": 0.0, "overruns": 0}
        p50, p99, p999 = np.percentile(v, [50.0, 99.0, 99.9])
        return {
            "ticks": int(v.size),
            "p50_us": float(p50),
            "p99_us": float(p99),
            "p999_us": float(p999),
            "max_us": float(v.max()),
            "overruns": int(np.count_nonzero(v > self.dt * 1e6)),
        }

    def worst(self, n: int = 3) -> list[tuple[float, float]]:
        """(time of the tick [s], lateness [us]) of the n latest wake-ups, worst first."""
        v = self.values_us()
        idx = np.argsort(v)[::-1][:n]
        return [(float(i * self.dt), float(v[i])) for i in idx]

    def format(self, start: int = 0) -> str:
        s = self.summary(start)
        text = (
            f"lateness p50 {s['p50_us']:.1f} us, p99 {s['p99_us']:.1f} us, p99.9 {s['p999_us']:.1f} us, "
            f"max {s['max_us']:.1f} us; {s['overruns']} overruns (> dt) in {s['ticks']} ticks"
        )
        if start == 0 and s["ticks"]:
            text += "; worst at " + ", ".join(f"t={t:.3f} s ({us / 1000:.2f} ms)" for t, us in self.worst())
        return text
