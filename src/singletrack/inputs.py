"""Ranges and checks of what a run starts from: the fixed step and the scenario ``[initial]`` table.

The step range is checked here for every door that takes a step (``simulate``,
``Simulator``, scenario and sweep files, the FMU, the gym). The ``[initial]`` table
is used by every door that sets an initial state: scenario files,
``Simulator(initial=...)``, ``Simulator.set_initial``, ``Simulator.restart_from``,
the real-time server's init datagram and the FMU's ``initial.*`` parameters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .errors import ScenarioError, SingletrackError
from .signals import S

#: The fixed step [s] when neither the caller nor the scenario gives one.
DEFAULT_DT = 0.001
#: The allowed fixed step [s] (docs/reference/equations.md, "The step").
DT_MIN_S = 1e-5
DT_MAX_S = 0.05


def dt_problem(dt: Any) -> str | None:
    """Why ``dt`` cannot be the fixed step [s], or None."""
    if not _is_number(dt) or not math.isfinite(dt):
        return "must be a finite number of seconds"
    if not DT_MIN_S <= dt <= DT_MAX_S:
        return f"out of range, allowed [{DT_MIN_S:g}, {DT_MAX_S:g}] s"
    return None


def check_dt(dt: Any, name: str = "dt", error: type[SingletrackError] = ScenarioError) -> float:
    """``dt`` as a float if it is an allowed fixed step, else a one-line ``error``
    ``"<name> = <value>: <what is allowed>"`` (``name`` may carry a file label)."""
    problem = dt_problem(dt)
    if problem is not None:
        raise error(f"{name} = {dt!r}: {problem}")
    return float(dt)


#: key: (lowest, highest, whole number only), in the units the key names.
INITIAL_RANGES: dict[str, tuple[float, float, bool]] = {
    "vx_mps": (-100.0, 100.0, False),
    "vy_mps": (-100.0, 100.0, False),
    "yaw_rate_dps": (-1e4, 1e4, False),
    "x_m": (-1e7, 1e7, False),
    "y_m": (-1e7, 1e7, False),
    "heading_deg": (-1e4, 1e4, False),
    "gear": (-1.0, 6.0, True),
}
INITIAL_KEYS = frozenset(INITIAL_RANGES)

#: The same ranges on the state array (SI: rad/s, rad) for ``restart_from``.
STATE_RANGES: dict[int, tuple[str, float, float, bool]] = {
    S.VX: ("vx", -100.0, 100.0, False),
    S.VY: ("vy", -100.0, 100.0, False),
    S.YAW_RATE: ("yaw_rate", -math.radians(1e4), math.radians(1e4), False),
    S.X: ("x", -1e7, 1e7, False),
    S.Y: ("y", -1e7, 1e7, False),
    S.HEADING: ("heading", -math.radians(1e4), math.radians(1e4), False),
    S.GEAR: ("gear", -1.0, 6.0, True),
}


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def initial_value_problem(key: str, value: Any, toml_int: bool = False) -> str | None:
    """Why ``value`` cannot be ``initial.<key>`` (the key must be known), or None.
    ``toml_int``: a scenario file must write the gear as an integer (``2``, not ``2.0``)."""
    lo, hi, whole = INITIAL_RANGES[key]
    if whole:
        ok = _is_number(value) and math.isfinite(value) and value == math.floor(value) and lo <= value <= hi
        if toml_int and not isinstance(value, int):
            ok = False
        return None if ok else f"must be an integer in {lo:g} ... {hi:g}"
    if not _is_number(value) or not math.isfinite(value):
        return "must be a finite number"
    if not lo <= value <= hi:
        return f"out of range, allowed [{lo:g}, {hi:g}]"
    return None


def check_initial(initial: Mapping | None, label: str = "initial", toml_int: bool = False) -> dict[str, float]:
    """The ``[initial]`` table as floats, every key known and every value in range;
    else a one-line ScenarioError naming ``label``, the key and the value."""
    if initial is None:
        return {}
    if not isinstance(initial, Mapping):
        raise ScenarioError(f"{label}: [initial] must be a table (a mapping of {', '.join(INITIAL_RANGES)})")
    out: dict[str, float] = {}
    for k, v in initial.items():
        if k not in INITIAL_RANGES:
            raise ScenarioError(f"{label}: unknown key initial.{k} (allowed: {', '.join(sorted(INITIAL_KEYS))})")
        problem = initial_value_problem(k, v, toml_int)
        if problem is not None:
            raise ScenarioError(f"{label}: initial.{k} = {v!r}: {problem}")
        out[k] = float(v)
    return out


def check_state(state: np.ndarray, n_state: int) -> np.ndarray:
    """A full state array for ``restart_from``: the right size, finite, and the
    velocities, position, heading and gear within the ``[initial]`` ranges."""
    if not isinstance(state, np.ndarray) or state.dtype != np.float64 or state.shape != (n_state,):
        size = getattr(state, "size", "?")
        raise ScenarioError(f"state has {size} values, the model has {n_state} (a float64 array)")
    bad = np.flatnonzero(~np.isfinite(state))
    if bad.size:
        raise ScenarioError(f"state[{int(bad[0])}] = {float(state[bad[0]])!r}: every state value must be finite")
    for i, (name, lo, hi, whole) in STATE_RANGES.items():
        v = float(state[i])
        if not lo <= v <= hi or (whole and v != math.floor(v)):
            kind = "a whole number in" if whole else "within"
            raise ScenarioError(f"state {name} = {v!r}: must be {kind} [{lo:g}, {hi:g}] (the [initial] ranges, SI)")
    return state
