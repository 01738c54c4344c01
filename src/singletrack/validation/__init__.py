"""``singletrack validate``: the model against independent references.

``run_battery(vehicle, variant, quick)`` runs the checks of :mod:`.checks` and
returns their results; :func:`.report.write_report` writes ``report.md``,
``report.html`` and one figure per check. Every reference is computed in
:mod:`.theory` from the vehicle file and docs/reference/equations.md, never from the model code.
"""

from __future__ import annotations

import time

from ..params import Vehicle, load_vehicle
from .core import CheckResult, Context, Metric

__all__ = ["run_battery", "CheckResult", "Metric", "Context"]


def run_battery(
    vehicle: str | Vehicle | None = None,
    variant: str = "default",
    quick: bool = False,
    only: tuple[str, ...] | None = None,
    progress=None,
) -> list[CheckResult]:
    """Run the checks (all, or those whose name contains one of ``only``) and return their results.

    ``quick`` runs every check with fewer speeds, gears and steps (the pytest subset).
    """
    from .checks import ALL_CHECKS

    ctx = Context(load_vehicle(vehicle), variant, 0.001, quick)
    results = []
    for fn in ALL_CHECKS:
        key = fn.__name__.removeprefix("check_")
        if only is not None and not any(key.startswith(o) or o in key for o in only):
            continue
        t0 = time.perf_counter()
        res = fn(ctx)
        if progress is not None:
            progress(res, time.perf_counter() - t0)
        results.append(res)
    return results
