"""Real-time pacing: hybrid sleep-then-spin to absolute deadlines, and lateness figures.

Deadlines are ``t0 + k * dt`` from the start time, never "last wake-up + dt",
so the loop cannot drift: a late tick is followed by shorter waits until the
loop is back on its grid. Sleeping alone wakes 50-500 us late on Linux
(timer slack, vCPU wake-up); spinning alone burns a core. So we sleep until
``spin_s`` before the deadline and spin the rest.
"""

from __future__ import annotations

import math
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


#: Histogram bins: 1 us wide up to LINEAR_US, then each LOG_RATIO times wider, up to about 2000 s.
LINEAR_US = 2000
LOG_RATIO = 1.01
N_LOG_BINS = 1400


class LatenessStats:
    """Lateness of every tick in a fixed-bin histogram (1 us bins up to 2 ms, then
    bins 1 % wide): constant memory however long the server runs, and percentiles
    within one bin of the exact ones. Ticks, maximum, overruns (ticks later than one
    dt) and the few worst ticks are kept exactly."""

    def __init__(self, dt: float, keep_worst: int = 8):
        self.dt = dt
        n_bins = LINEAR_US + N_LOG_BINS + 1
        self._n_bins = n_bins
        # plain lists: incrementing a list item costs a tenth of a numpy element's
        self._counts = [0] * n_bins
        self._window = [0] * n_bins
        self._window_max_us = 0.0
        self._window_overruns = 0
        self._ln_ratio = math.log(LOG_RATIO)
        self.n = 0
        self.overruns = 0
        self.max_s = 0.0
        self._keep = keep_worst
        self._worst: list[tuple[float, int]] = []  # (lateness us, tick), worst first

    @property
    def memory_bytes(self) -> int:
        """An upper bound of the histograms' memory (two lists of ``n_bins`` counts, each
        a pointer and an int object), fixed at construction."""
        return 2 * self._n_bins * (8 + 32)

    def _bin(self, us: float) -> int:
        if us < LINEAR_US:
            return int(us) if us > 0.0 else 0
        return min(LINEAR_US + 1 + int(math.log(us / LINEAR_US) / self._ln_ratio), self._n_bins - 1)

    def _edges(self, i: int) -> tuple[float, float]:
        if i < LINEAR_US:
            return float(i), float(i + 1)
        j = i - LINEAR_US - 1
        return LINEAR_US * LOG_RATIO**j, LINEAR_US * LOG_RATIO ** (j + 1)

    def bin_width_us(self, us: float) -> float:
        """Width of the bin that holds ``us``: how far a percentile may be from the exact one."""
        lo, hi = self._edges(self._bin(us))
        return hi - lo

    def add(self, lateness_s: float) -> None:
        us = lateness_s * 1e6
        if 0.0 < us < LINEAR_US:
            i = int(us)
        else:
            i = self._bin(us)
        self._counts[i] += 1
        self._window[i] += 1
        if us > self._window_max_us:
            self._window_max_us = us
        if lateness_s > self.max_s:
            self.max_s = lateness_s
        if lateness_s > self.dt:
            self.overruns += 1
            self._window_overruns += 1
        if len(self._worst) < self._keep or us > self._worst[-1][0]:
            self._worst.append((us, self.n))
            self._worst.sort(reverse=True)
            del self._worst[self._keep :]
        self.n += 1

    def mark(self) -> None:
        """Start a new window (the server's once-a-second status line)."""
        self._window = [0] * self._n_bins
        self._window_max_us = 0.0
        self._window_overruns = 0

    def _percentiles(self, counts, qs) -> list[float]:
        """Percentiles by numpy's linear rule between the two order statistics around
        each rank; an order statistic is placed inside its bin by its place among the
        bin's count, so each is within one bin of the exact one."""
        counts = np.asarray(counts, dtype=np.int64)
        cum = np.cumsum(counts)
        total = int(cum[-1])

        def order_stat(r: int) -> float:  # the r-th smallest value (0-based)
            i = int(np.searchsorted(cum, r + 1, side="left"))
            lo, hi = self._edges(i)
            before = int(cum[i] - counts[i])
            return lo + (hi - lo) * (r - before + 0.5) / int(counts[i])

        out = []
        for q in qs:
            rank = q / 100.0 * (total - 1)
            r0 = int(math.floor(rank))
            r1 = min(r0 + 1, total - 1)
            v0 = order_stat(r0)
            out.append(v0 + (order_stat(r1) - v0) * (rank - r0))
        return out

    def _summary(self, counts, max_us: float, overruns: int) -> dict[str, float]:
        ticks = int(sum(counts))
        if ticks == 0:
            return {"ticks": 0, "p50_us": 0.0, "p99_us": 0.0, "p999_us": 0.0, "max_us": 0.0, "overruns": 0}
        p50, p99, p999 = (min(p, max_us) for p in self._percentiles(counts, (50.0, 99.0, 99.9)))
        return {
            "ticks": ticks,
            "p50_us": float(p50),
            "p99_us": float(p99),
            "p999_us": float(p999),
            "max_us": float(max_us),
            "overruns": int(overruns),
        }

    def summary(self, start: int = 0) -> dict[str, float]:
        """p50, p99, p99.9 and max lateness [us], ticks and overruns of the whole run."""
        return self._summary(self._counts, self.max_s * 1e6, self.overruns)

    def summary_since_mark(self) -> dict[str, float]:
        """The same for the ticks since the last :meth:`mark`."""
        return self._summary(self._window, self._window_max_us, self._window_overruns)

    def worst(self, n: int = 3) -> list[tuple[float, float]]:
        """(time of the tick [s], lateness [us]) of the n latest wake-ups, worst first."""
        return [(float(k * self.dt), float(us)) for us, k in self._worst[:n]]

    def format(self, start: int = 0) -> str:
        s = self.summary(start)
        text = (
            f"lateness p50 {s['p50_us']:.1f} us, p99 {s['p99_us']:.1f} us, p99.9 {s['p999_us']:.1f} us, "
            f"max {s['max_us']:.1f} us; {s['overruns']} overruns (> dt) in {s['ticks']} ticks"
        )
        if start == 0 and s["ticks"]:
            text += "; worst at " + ", ".join(f"t={t:.3f} s ({us / 1000:.2f} ms)" for t, us in self.worst())
        return text
