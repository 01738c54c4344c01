"""The fixed step's range is one rule: every door that takes a step refuses the same values
with the same words, and accepts both ends."""

import pytest

from singletrack import Simulator
from singletrack.batch import sweep_from_dict
from singletrack.errors import ScenarioError
from singletrack.fmu.build import FmuBuildError, _check_settings
from singletrack.gym.core import CarCore, GymError
from singletrack.scenario import scenario_from_dict
from singletrack.simulation import resolve_run

BAD = [0.0, -0.001, 9.9e-6, 0.0501, 1.0, float("nan"), float("inf"), True, "0.001", None]
WORDS = r"dt(_s)? = .*: (out of range, allowed \[1e-05, 0\.05\] s|must be a finite number of seconds)"


def _doors(dt):
    yield ScenarioError, lambda: Simulator(dt=dt)
    if dt is not None:  # None asks resolve_run for the scenario's own step
        yield ScenarioError, lambda: resolve_run("test1", None, None, dt)
    yield ScenarioError, lambda: scenario_from_dict({"name": "x", "duration_s": 1.0, "dt_s": dt})
    yield ScenarioError, lambda: sweep_from_dict({"scenario": "test1", "dt_s": dt, "grid": {"body.mass_kg": [1500]}})
    yield FmuBuildError, lambda: _check_settings("default", dt, 2)
    yield GymError, lambda: CarCore(1, "path_follow", dt=dt)


@pytest.mark.parametrize("dt", BAD)
def test_every_door_refuses_the_same_step_in_the_same_words(dt):
    for error, door in _doors(dt):
        with pytest.raises(error, match=WORDS):
            door()


@pytest.mark.parametrize("dt", [1e-5, 0.05])
def test_both_ends_are_allowed(dt):
    assert Simulator(dt=dt).dt == dt
    assert resolve_run("test1", None, None, dt)[3] == dt
    assert scenario_from_dict({"name": "x", "duration_s": 1.0, "dt_s": dt}).dt_s == dt
    _check_settings("default", dt, 2)
