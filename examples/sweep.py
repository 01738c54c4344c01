"""A parameter sweep: stopping distance from 100 km/h over mass and road friction.

Each job is (scenario, vehicle, overrides), the overrides in the vehicle file's keys and
units. ``executor="local"`` runs the batch compiled in this process (no worker start-up).

    python examples/sweep.py
"""

import singletrack as st
from singletrack.scenario import scenario_from_dict

stop = scenario_from_dict(
    {
        "name": "brake_100",
        "duration_s": 8.0,
        "dt_s": 0.001,
        "initial": {"vx_mps": 100 / 3.6, "gear": 0},
        "inputs": {"clutch_pedal": 1, "brake_pedal": [[0, 0], [0.5, 0], [0.7, 1]]},
    }
)
masses = (1200.0, 1400.0, 1600.0)
frictions = (0.5, 0.8, 1.0)
jobs = [
    (stop, "bmw_e90_320i", {"body.mass_kg": m, "environment.road_friction": mu}) for m in masses for mu in frictions
]

if __name__ == "__main__":  # needed for the process-pool executor; harmless with "local"
    results = st.simulate_many(jobs, executor="local")
    print("stopping distance [m]   " + "".join(f"mu = {mu:<6}" for mu in frictions))
    for i, m in enumerate(masses):
        row = results[i * len(frictions) : (i + 1) * len(frictions)]
        print(f"mass {m:6.0f} kg          " + "".join(f"{r.summary['stopping_distance_m']:<11.2f}" for r in row))
    first, last = results[0].summary["stopping_distance_m"], results[2].summary["stopping_distance_m"]
    assert first > last  # less grip, longer stop
