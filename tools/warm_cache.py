"""Compile the kernels the test suite uses, once, before its workers start.

With a cold numba cache every pytest-xdist worker would compile the same loops at the same
time (each worker the whole model, N times the work on N cores, and a test that waits on a
server or a browser then waits on a compile). This runs each entry point of the public API
once, in one process, so that the workers and the timed tests only load from the cache. Only
the public API is used, so the list keeps working whatever the kernels look like inside.

    python tools/warm_cache.py      # a few seconds on a warm cache, about a minute or two cold
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))  # this checkout's code, not an installed one


def warm(log=print) -> None:
    """Run every compiled entry point once (default and thesis variant where both exist);
    nothing to do when ``SINGLETRACK_JIT=0`` (no compiled code)."""
    if os.environ.get("SINGLETRACK_JIT", "1") == "0":
        return
    import numpy as np

    import singletrack
    from singletrack.batch import Job

    t0 = time.perf_counter()

    def done(what: str) -> None:
        log(f"warm_cache: {what} ({time.perf_counter() - t0:.0f} s)")

    for variant in (None, "thesis"):
        singletrack.simulate("reverse", variant=variant, dt=0.01)
        sim = singletrack.Simulator(variant=variant) if variant else singletrack.Simulator()
        sim.step({"throttle_pedal": 0.1})
        sim.step_array(np.zeros(len(singletrack.INPUT_NAMES)), np.empty(len(singletrack.OUTPUT_NAMES)))
        sim.outputs_array(np.zeros(len(singletrack.INPUT_NAMES)), np.empty(len(singletrack.OUTPUT_NAMES)))
    done("simulate, Simulator")
    sc = singletrack.load_scenario("reverse")
    singletrack.simulate_many([Job(sc, dt=0.05)], executor="local", traces=False)  # the prange kernel
    singletrack.simulate_many([Job(sc, dt=0.05)], executor="local", traces=True)
    with ThreadPoolExecutor(1) as pool:  # the single-threaded kernel a pool's workers run
        singletrack.simulate_many([Job(sc, dt=0.05)], executor=pool, traces=False)
    done("simulate_many")
    try:
        import gymnasium

        import singletrack.gym  # noqa: F401  (registers the environments)
    except ImportError:
        return
    # the plain and the by-wire, randomised kernels; a few cars (serial) and many (prange)
    for options in ({}, {"action_mode": "by_wire", "randomisation": True}):
        for env_id in singletrack.gym.ENV_IDS:
            env = gymnasium.make(env_id, **options)
            env.reset(seed=0)
            env.step(env.action_space.sample())
            env.close()
            for n in (2, 64):
                envs = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **options)
                envs.reset(seed=0)
                envs.step(envs.action_space.sample())
                envs.close()
    done("gym")


if __name__ == "__main__":
    warm()
