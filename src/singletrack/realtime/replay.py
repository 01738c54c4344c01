"""Re-run a server log offline: the logged inputs through a fresh ``Simulator``,
from the logged initial state(s), compared with the logged outputs bit for bit."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SingletrackError
from ..names import name_problem
from ..results import Result
from ..signals import OUTPUT_NAMES
from ..simulation import Simulator
from . import protocol as pr
from .log import read_log


class ReplayError(SingletrackError, ValueError):
    """A log that cannot be replayed with this installation."""


@dataclass
class ReplayReport:
    result: Result
    rows: int
    mismatches: int
    first_mismatch: str | None
    torn_tail: bool
    code_changed: bool = False  # the model code differs from the code that wrote the log

    @property
    def identical(self) -> bool:
        return self.mismatches == 0


def replay(path: str | Path, vehicle=None) -> ReplayReport:
    """Replay a CSV log file or Parquet log folder; ``vehicle`` overrides the logged one."""
    log = read_log(path)
    meta = log.meta
    sim = Simulator(vehicle=vehicle or meta["vehicle"], dt=float(meta["dt_s"]), variant=meta["variant"])
    digest = sim.parameter_digest().hex()
    if digest != meta.get("digest"):
        raise ReplayError(
            f"{path}: vehicle {meta['vehicle']!r} / variant {meta['variant']!r} here packs to "
            f"digest {digest}, the log was written with {meta.get('digest')}: the vehicle file "
            "changed (pass --vehicle with the file the server used)"
        )
    outputs = []
    mismatches = 0
    first = None
    row0 = 0
    y = np.empty(len(OUTPUT_NAMES))
    for seg in log.segments:
        sim.restart_from(seg.x0)
        got = np.empty_like(seg.outputs)
        for k in range(seg.data.shape[0]):
            sim.step_array(np.ascontiguousarray(seg.inputs[k]), y)
            got[k] = y
        diff = got != seg.outputs
        bad_rows = np.flatnonzero(diff.any(axis=1))
        if bad_rows.size:
            mismatches += int(bad_rows.size)
            if first is None:
                k = int(bad_rows[0])
                j = int(np.flatnonzero(diff[k])[0])
                first = f"row {row0 + k}: {OUTPUT_NAMES[j]} logged {seg.outputs[k, j]!r}, replayed {got[k, j]!r}"
        outputs.append(got)
        row0 += seg.data.shape[0]
    data = np.vstack(outputs) if outputs else np.empty((0, len(OUTPUT_NAMES)))
    name = Path(path).stem
    if name_problem(name) is not None:  # the log's file name is not a safe output name
        name = "replay"
    code_changed = meta.get("code") not in (None, pr.model_digest().hex())
    return ReplayReport(Result(data, name, {"log": str(path)}), row0, mismatches, first, log.torn_tail, code_changed)
