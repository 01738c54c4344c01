"""The server's lateness statistics are bounded (a fixed-bin histogram) and report the
same percentiles as the exact values to within one bin."""

import numpy as np
import pytest

from singletrack.realtime.clock import LatenessStats


def _samples(n, seed):
    rng = np.random.default_rng(seed)
    base = rng.exponential(40e-6, n)  # typical wake-up lateness
    spikes = rng.random(n) < 0.003
    base[spikes] += rng.exponential(3e-3, spikes.sum())  # rare long stalls
    base[rng.random(n) < 0.0005] += 0.2  # very rare huge ones
    return base


def test_memory_does_not_grow_with_ticks():
    stats = LatenessStats(1e-3)
    for v in _samples(1000, 1):
        stats.add(float(v))
    small = stats.memory_bytes
    for v in _samples(300_000, 2):
        stats.add(float(v))
    assert stats.memory_bytes == small < 300_000
    assert stats.n == 301_000


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_percentiles_within_one_bin_of_the_exact_ones(seed):
    v = _samples(200_000, seed)
    stats = LatenessStats(1e-3)
    for x in v:
        stats.add(float(x))
    s = stats.summary()
    us = np.sort(v * 1e6)
    exact = np.percentile(us, [50.0, 99.0, 99.9])
    for key, q, ex in zip(("p50_us", "p99_us", "p999_us"), (50.0, 99.0, 99.9), exact, strict=True):
        k = int(q / 100.0 * (us.size - 1))  # the exact value lies between order statistics k and k + 1
        one_bin = max(stats.bin_width_us(us[k]), stats.bin_width_us(us[k + 1]))
        assert abs(s[key] - ex) <= one_bin + 1e-9, (key, s[key], ex)
    assert s["max_us"] == pytest.approx(v.max() * 1e6)
    assert s["overruns"] == int(np.count_nonzero(v > 1e-3)) and s["ticks"] == v.size


def test_window_since_the_last_mark():
    stats = LatenessStats(1e-3)
    for x in _samples(5000, 6):
        stats.add(float(x))
    stats.mark()
    late = np.full(1000, 500e-6)
    for x in late:
        stats.add(float(x))
    w = stats.summary_since_mark()
    assert w["ticks"] == 1000 and abs(w["p50_us"] - 500.0) <= stats.bin_width_us(500.0)
    assert stats.summary()["ticks"] == 6000


def test_worst_ticks_are_kept():
    stats = LatenessStats(1e-3)
    for k in range(10_000):
        stats.add(0.05 if k == 1234 else 1e-5)
    (t, us), *_ = stats.worst()
    assert t == pytest.approx(1.234) and us == pytest.approx(50_000.0)
