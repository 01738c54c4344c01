"""A scenario's inputs as FMPy's structured input array (and CSV), for driving the FMU.

The channels are sampled at the model's step times with the same compiled
sampler the offline run uses, so the FMU sees bit-for-bit the inputs that
``singletrack.simulate`` sees. FMPy interpolates linearly between rows and
treats a repeated time stamp as a step: where a held (discrete) channel
changes, a second row at the same time carries the old value before the new.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from singletrack.errors import ScenarioError
from singletrack.files import replaced_when_complete
from singletrack.inputs import check_dt
from singletrack.params import load_vehicle
from singletrack.scenario import compile_channels, load_scenario
from singletrack.signals import INPUT_NAMES, INTEGER_INPUTS, N_INPUTS
from singletrack.simulation import DEFAULT_DT, check_run_size, n_rows_for, sample_grid


def fmpy_inputs(scenario, vehicle=None, dt: float | None = None) -> np.ndarray:
    """Structured array ``time, contact_key, ...`` for ``fmpy.simulate_fmu(input=...)``.

    ``dt`` must be the FMU's step (default: the scenario's, else 1 ms). A
    scenario with ``target_speed_mps`` drives with a closed-loop speed
    controller, which an open-loop input table cannot express: it is refused.
    """
    sc = load_scenario(scenario)
    if sc.uses_driver:
        raise ScenarioError(
            f"scenario {sc.name}: inputs.target_speed_mps is a closed-loop driver, which the FMU "
            "does not contain; give throttle_pedal and brake_pedal instead"
        )
    veh = load_vehicle(vehicle if vehicle is not None else sc.vehicle)
    step = check_dt(dt if dt is not None else (sc.dt_s or DEFAULT_DT))
    n_rows = n_rows_for(sc.duration_s, step)
    check_run_size(n_rows, sc.source, width=2 * N_INPUTS + 1)
    ch = compile_channels(sc, veh)
    grid = np.empty((n_rows, N_INPUTS))
    sample_grid(ch.times, ch.values, ch.offsets, ch.hold, n_rows, step, grid)
    t = np.arange(n_rows) * step
    held = np.asarray([name in INTEGER_INPUTS for name in INPUT_NAMES])
    jumps = np.flatnonzero(np.any(grid[1:, held] != grid[:-1, held], axis=1)) + 1
    # Rows at a jump: (t_k, held channels still old, continuous ones at t_k), then (t_k, new).
    extra = grid[jumps].copy()
    extra[:, held] = grid[jumps - 1][:, held]
    rows = np.insert(grid, jumps, extra, axis=0)
    times = np.insert(t, jumps, t[jumps])
    dtype = [("time", np.float64)] + [(name, np.float64) for name in INPUT_NAMES]
    signals = np.empty(len(times), dtype=dtype)
    signals["time"] = times
    for c, name in enumerate(INPUT_NAMES):
        signals[name] = rows[:, c]
    return signals


def fmu_start_values(scenario) -> dict[str, float]:
    """The FMU parameters that reproduce a scenario's [initial] table."""
    sc = load_scenario(scenario)
    return {f"initial.{k}": (int(v) if k == "gear" else float(v)) for k, v in sc.initial.items()}


def write_inputs_csv(signals: np.ndarray, path: str | Path) -> Path:
    """The input array as the CSV that ``fmpy simulate --input-file`` reads."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = signals.dtype.names
    if names is None:
        raise TypeError("fmu inputs: expected a structured array with named fields")
    with replaced_when_complete(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write(",".join(names) + "\n")
        cols = [signals[n] for n in names]
        for i in range(len(signals)):
            f.write(",".join(repr(float(c[i])) for c in cols) + "\n")
    return path
