"""Compile the kernels the test suite uses, once, before its workers start.

With a cold numba cache every pytest-xdist worker would compile the same loops at the same
time (each worker the whole model, N times the work on N cores, and a test that waits on a
server or a browser then waits on a compile). This runs each entry point of the public API
once, so that the workers and the timed tests only load from the cache. Only the public API is
used, so the list keeps working whatever the kernels look like inside.

    python tools/warm_cache.py           # all parts, one after the other, in this process
    python tools/warm_cache.py --lanes [--ready FILE]
                                         # the model first, then the other parts side by side,
                                         # one process each (numba compiles on one core); FILE
                                         # written once what the clock tests use is cached

With ``--lanes`` the parts the clock tests do not use compile at the lowest CPU priority, so
that the clock tests ``.ci/test`` starts on ``--ready`` are not slowed by them.

A few seconds on a warm cache; a few minutes cold (the gym's kernels are the largest).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))  # this checkout's code, not an installed one


def _model() -> None:
    """simulate and Simulator, default and thesis: the kernels every other part calls."""
    import numpy as np

    import singletrack

    for variant in (None, "thesis"):
        singletrack.simulate("reverse", variant=variant, dt=0.01)
        sim = singletrack.Simulator(variant=variant) if variant else singletrack.Simulator()
        sim.step({"throttle_pedal": 0.1})
        sim.step_array(np.zeros(len(singletrack.INPUT_NAMES)), np.empty(len(singletrack.OUTPUT_NAMES)))
        sim.outputs_array(np.zeros(len(singletrack.INPUT_NAMES)), np.empty(len(singletrack.OUTPUT_NAMES)))


def _batch() -> None:
    """simulate_many: the prange kernel ("local") and the single-threaded one a pool's workers run."""
    import singletrack
    from singletrack.batch import Job

    sc = singletrack.load_scenario("reverse")
    singletrack.simulate_many([Job(sc, dt=0.05)], executor="local", traces=False)
    singletrack.simulate_many([Job(sc, dt=0.05)], executor="local", traces=True)
    with ThreadPoolExecutor(1) as pool:
        singletrack.simulate_many([Job(sc, dt=0.05)], executor=pool, traces=False)


def _edges() -> None:
    """The kernels of the doors beside the model's loop: the motion cue (classical and
    optimal, as a run and live), a track's projection, the cockpit's and the FMU's input
    samplers, and simulate_many on the report's model."""
    import numpy as np

    import singletrack
    from singletrack.batch import Job
    from singletrack.fmu.inputs import fmpy_inputs
    from singletrack.motion.cue import Cue
    from singletrack.motion.mpc import MpcCue
    from singletrack.realtime.cockpit import scenario_inputs
    from singletrack.simulation import PreparedRun
    from singletrack.tracks import load_track

    rows = singletrack.simulate("reverse", dt=0.01).data[:100]
    Cue(0.01).run(rows)
    Cue(0.01).step(np.ascontiguousarray(rows[0]))
    MpcCue(0.01).run(rows[:10])
    load_track("handling_circuit").project(0.0, 0.0)
    sc = singletrack.load_scenario("reverse")
    scenario_inputs(PreparedRun(sc, None, "default", 0.01))
    fmpy_inputs(sc, dt=0.01)
    singletrack.simulate_many([Job(sc, dt=0.05, variant="thesis")], executor="local", traces=False)


def _gym(single: bool, counts: tuple[int, ...], option_sets: tuple[dict, ...]) -> None:
    try:
        import gymnasium

        import singletrack.gym
    except ImportError:  # the gym extra is not installed: no gym tests either
        return
    for options in option_sets:
        for env_id in singletrack.gym.ENV_IDS:
            if single:
                env = gymnasium.make(env_id, **options)
                env.reset(seed=0)
                env.step(env.action_space.sample())
                env.close()
            for n in counts:  # a few cars run the serial kernel, many the prange one
                envs = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **options)
                envs.reset(seed=0)
                envs.step(envs.action_space.sample())
                envs.close()


PLAIN: dict = {}
BY_WIRE = {"action_mode": "by_wire", "randomisation": True}

#: The parts, in the order the sequential run takes them; "model" first (the others call it).
PARTS: dict[str, Callable[[], None]] = {
    "model": _model,
    "gym-single": lambda: _gym(True, (), (PLAIN,)),
    "batch": _batch,
    "edges": _edges,
    "gym-by-wire": lambda: _gym(True, (2,), (BY_WIRE, PLAIN)),
    "gym-many": lambda: _gym(False, (64,), (PLAIN, BY_WIRE)),
}
#: What the tests that time a real clock use beside the model (the cue, the cockpit's and the
#: tracks' kernels): ``--ready FILE`` is written once it and the model are in the cache.
CLOCK_PART = "edges"
#: --lanes: the gym's single-car kernels before the other gym parts, which call them.
GYM_FIRST = "gym-single"


def warm(parts=tuple(PARTS), log=print) -> None:
    """Run the given parts in this process; nothing to do when ``SINGLETRACK_JIT=0``."""
    if os.environ.get("SINGLETRACK_JIT", "1") == "0":
        return
    t0 = time.perf_counter()
    for name in parts:
        PARTS[name]()
        log(f"warm_cache: {name} ({time.perf_counter() - t0:.0f} s)")


def _lowest_priority() -> None:
    """This process at nice 19 and SCHED_IDLE (.ci/test's ``low``), where the system has them."""
    os.nice(19)
    if hasattr(os, "sched_setscheduler") and hasattr(os, "SCHED_IDLE"):
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))


def _lane(name: str, low: bool) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, "--part", name], preexec_fn=_lowest_priority if low else None)


def warm_in_lanes(ready: Path | None = None) -> int:
    """The model here; then the clock tests' part beside the others (those at the lowest
    priority), each in a process of its own; ``ready`` written once the clock tests' part is done."""
    warm(("model",))
    clock = _lane(CLOCK_PART, low=False)
    gym_first = _lane(GYM_FIRST, low=True)
    others = [
        _lane(name, low=True) for name in PARTS if name not in ("model", CLOCK_PART) and not name.startswith("gym")
    ]
    status = clock.wait()
    if ready is not None:
        ready.write_text("the model's and the clock tests' kernels are in the cache\n", encoding="utf-8")
    status = max(status, gym_first.wait())
    others += [_lane(name, low=True) for name in PARTS if name.startswith("gym") and name != GYM_FIRST]
    return max(status, *(p.wait() for p in others))


if __name__ == "__main__":
    args = sys.argv[1:]
    if args == ["--lanes"]:
        sys.exit(warm_in_lanes())
    if len(args) == 3 and args[:2] == ["--lanes", "--ready"]:
        sys.exit(warm_in_lanes(Path(args[2])))
    if len(args) == 2 and args[0] == "--part" and args[1] in PARTS:
        warm((args[1],))
    elif args:
        allowed = f"--lanes [--ready FILE], --part {'|'.join(PARTS)}"
        sys.exit(f"warm_cache.py: unknown arguments {' '.join(args)} (allowed: {allowed})")
    else:
        warm()
