"""A custom vehicle file against the default car: load it, print what differs, race them.

python examples/custom_vehicle.py
"""

from pathlib import Path

import numpy as np

import singletrack as st
from singletrack.scenario import scenario_from_dict

HERE = Path(__file__).resolve().parent
mine = st.load_vehicle(HERE / "my_car.toml")
stock = st.load_vehicle("bmw_e90_320i")
print(f"{mine.name}: {mine.get('body.mass_kg'):.0f} kg against {stock.get('body.mass_kg'):.0f} kg")

# Full throttle from rest with the automatic gearbox, 20 s.
launch = scenario_from_dict(
    {
        "name": "launch",
        "duration_s": 20.0,
        "inputs": {"gear_type_switch": 1, "automatic_gear": 6, "throttle_pedal": [[0, 0], [0.5, 1]]},
    }
)


def time_to(result: st.Result, speed_kmh: float) -> float:
    reached = np.nonzero(result["vx_mps"] * 3.6 >= speed_kmh)[0]
    return float(result["time_s"][reached[0]]) if reached.size else float("nan")


for car in (stock, mine):
    run = st.simulate(launch, vehicle=car)
    print(f"{car.name:40s} 0-100 km/h in {time_to(run, 100):5.2f} s, {run['vx_mps'][-1] * 3.6:5.1f} km/h at 20 s")

assert time_to(st.simulate(launch, vehicle=mine), 100) < time_to(st.simulate(launch, vehicle=stock), 100)
