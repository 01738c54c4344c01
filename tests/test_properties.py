"""Random cockpit input sequences (hypothesis) never give NaN or inf, in both variants and at
1 ms and 10 ms; a few invariants hold along the way (docs/reference/inputs-outputs.md#inputs, #outputs,
docs/reference/equations.md#the-step). Hypothesis derandomized, no example database: every run
tries the same examples (and the listed ones that once failed)."""

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from singletrack import Simulator
from singletrack.signals import INPUT_NAMES, INPUTS, OUTPUT_NAMES

SIMS = {}
IDX = {n: i for i, n in enumerate(OUTPUT_NAMES)}


def _sim(variant, dt):
    """One simulator per (variant, dt), reset for each example (construction compiles)."""
    key = (variant, dt)
    if key not in SIMS:
        SIMS[key] = Simulator(variant=variant, dt=dt)
    sim = SIMS[key]
    sim.reset()
    return sim


def _value(sig):
    if sig.name.startswith("z_"):
        return st.one_of(st.floats(-0.5, 0.5), st.floats(-50.0, 50.0), st.sampled_from([sig.lo, sig.hi, 0.0]))
    if sig.discrete:
        return st.integers(int(sig.lo), int(sig.hi)).map(float)
    return st.one_of(st.floats(sig.lo, sig.hi), st.sampled_from([float(sig.lo), float(sig.hi)]))


#: Every input at rest, the road's friction 1.
_QUIET = {s.name: 1.0 if s.name.startswith("road_friction") else 0.0 for s in INPUTS}

segment = st.tuples(st.fixed_dictionaries({s.name: _value(s) for s in INPUTS}), st.integers(1, 400))


def _check_run(variant, dt, segments):
    sim = _sim(variant, dt)
    u = np.zeros(len(INPUT_NAMES))
    out = np.empty(len(OUTPUT_NAMES))
    dist = 0.0
    reset_prev = 0.0
    for values, n in segments:
        for i, name in enumerate(INPUT_NAMES):
            u[i] = values[name]
        if values["reset_button"] > reset_prev:
            dist = 0.0  # a reset puts the car back, roll-out distance included
        reset_prev = values["reset_button"]
        for _ in range(n):
            sim.step_array(u, out)
            assert np.all(np.isfinite(out)), [OUTPUT_NAMES[j] for j in np.flatnonzero(~np.isfinite(out))]
            assert np.all(np.isfinite(sim.x))
            assert out[IDX["engine_speed_rpm"]] >= 0.0
            assert out[IDX["distance_m"]] >= dist
            dist = out[IDX["distance_m"]]
            assert -1 <= out[IDX["gear"]] <= 6 and out[IDX["clutch_state"]] in (0.0, 1.0, 2.0)


SETTINGS = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True, database=None
)


@SETTINGS
@given(segments=st.lists(segment, min_size=1, max_size=8), dt=st.sampled_from([0.001, 0.01]))
def test_random_cockpit_sequences_stay_finite_default(segments, dt):
    _check_run("default", dt, segments)


@SETTINGS
@given(segments=st.lists(segment, min_size=1, max_size=8), dt=st.sampled_from([0.001, 0.01]))
def test_random_cockpit_sequences_stay_finite_thesis(segments, dt):
    _check_run("thesis", dt, segments)


@settings(max_examples=20, deadline=None, derandomize=True, database=None)
@given(
    v0=st.floats(-30.0, 60.0),
    vy0=st.floats(-10.0, 10.0),
    r0=st.floats(-90.0, 90.0),
    gear=st.integers(-1, 6),
    variant=st.sampled_from(["default", "thesis"]),
    segments=st.lists(segment, min_size=1, max_size=4),
)
@example(  # the start state once divided a side speed by the smallest normal forward speed (inf)
    v0=2.2250738585072014e-308, vy0=1.0, r0=0.0, gear=0, variant="default", segments=[(_QUIET, 1)]
).via("a failure found in CI")
@example(v0=-5e-324, vy0=-1.0, r0=0.0, gear=0, variant="default", segments=[(_QUIET, 1)]).via("the same, backwards")
def test_random_initial_motion_stays_finite(v0, vy0, r0, gear, variant, segments):
    """Start moving (sliding, spinning, in any gear the speed allows) and keep driving at random."""
    from singletrack.errors import ScenarioError

    try:
        sim = Simulator(
            variant=variant, dt=0.01, initial={"vx_mps": v0, "vy_mps": vy0, "yaw_rate_dps": r0, "gear": gear}
        )
    except ScenarioError:
        return  # that gear cannot be engaged at that speed: rejected, as docs/reference/scenarios.md#format asks
    u = np.zeros(len(INPUT_NAMES))
    out = np.empty(len(OUTPUT_NAMES))
    for values, n in segments:
        for i, name in enumerate(INPUT_NAMES):
            u[i] = values[name]
        for _ in range(n):
            sim.step_array(u, out)
            assert np.all(np.isfinite(out))
