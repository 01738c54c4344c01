"""Position, heading and roll-out distance (docs/reference/equations.md#position, eq. 2-1 ... 2-6)."""

import math

import numpy as np
import pytest

from singletrack import Simulator
from singletrack.params import load_vehicle
from singletrack.physics import position


def test_global_rates_rotate_by_the_heading():
    xd, yd = position.global_rates(10.0, 1.0, math.radians(30.0))
    assert xd == pytest.approx(10.0 * math.cos(math.pi / 6) - 1.0 * math.sin(math.pi / 6))
    assert yd == pytest.approx(10.0 * math.sin(math.pi / 6) + 1.0 * math.cos(math.pi / 6))
    assert position.path_speed(3.0, -4.0) == pytest.approx(5.0)


@pytest.mark.parametrize("variant", ["default", "thesis"])
def test_straight_run_along_the_heading(variant):
    """No resistance: x = v t cos(psi), y = v t sin(psi), distance = v t, heading constant."""
    veh = load_vehicle().with_values(
        {
            "aero.drag_coefficient": 0.0,
            "aero.lift_coefficient": 0.0,
            "rolling_resistance.f0": 0.0,
            "rolling_resistance.k_s2pm2": 0.0,
        }
    )
    sim = Simulator(vehicle=veh, variant=variant, initial={"vx_mps": 20.0, "heading_deg": 30.0, "x_m": 5.0})
    for _ in range(2000):
        y = sim.step({})
    t = y["time_s"]
    assert t == pytest.approx(1.999)
    assert y["x_m"] == pytest.approx(5.0 + 20.0 * t * math.cos(math.pi / 6), rel=1e-9)
    assert y["y_m"] == pytest.approx(20.0 * t * math.sin(math.pi / 6), rel=1e-9)
    assert y["distance_m"] == pytest.approx(20.0 * t, rel=1e-9)
    assert y["heading_deg"] == pytest.approx(30.0)


def test_distance_never_decreases_in_reverse():
    sim = Simulator(initial={"vx_mps": -2.0})
    d = [sim.step({})["distance_m"] for _ in range(500)]
    x = [sim.step({})["x_m"] for _ in range(10)]
    assert np.all(np.diff(d) > 0)
    assert x[-1] < 0.0
