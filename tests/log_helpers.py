"""Synthetic logs for the fit's tests: a simulated drive sampled as a car's logger writes it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from singletrack.fit.segments import to_grid
from singletrack.logs import LogTable, read_log, write_log

#: The logger's rate in the fit's tests [Hz] (the RAV4 log's CAN rate).
LOG_HZ = 83.0


def coast_in_d_log(path: Path, res, seed: int, start_s: float = 0.0):
    """The closed-throttle coast ``res`` (a ``simulate`` result) as logged in D (gear 6 shown):
    sampled at :data:`LOG_HZ` from ``start_s``, the speed rounded to mm/s with 1 cm/s noise,
    engine speed and torque with 3 rpm and 1.5 N m noise (seeded); written to ``path`` and read
    back onto the fit's grid, as ``singletrack fit`` reads a log."""
    rng = np.random.default_rng(seed)
    t = np.arange(start_s, res["time_s"][-1], 1.0 / LOG_HZ)
    cols = {
        "time_s": t,
        "automatic_gear": np.full(t.size, 6.0),
        "vx_mps": np.round(np.interp(t, res["time_s"], res["vx_mps"]) + rng.normal(0, 0.01, t.size), 3),
        "engine_speed_rpm": np.interp(t, res["time_s"], res["engine_speed_rpm"]) + rng.normal(0, 3.0, t.size),
        "engine_torque_nm": np.interp(t, res["time_s"], res["engine_torque_nm"]) + rng.normal(0, 1.5, t.size),
    }
    write_log(path, LogTable(list(cols), np.column_stack(list(cols.values()))))
    return to_grid(read_log(path), path.name)
