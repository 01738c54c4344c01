"""Drive off and shift with the clutch, one step at a time, as a cockpit would.

Manual gearbox: press the clutch, select 1st, let the clutch out while opening the throttle,
accelerate, then shift into 2nd (throttle off, clutch in, stick to 2, clutch out, throttle on).

    python examples/drive_off_and_shift.py
"""

import singletrack as st

DT = 0.001
sim = st.Simulator(vehicle="bmw_e90_320i", dt=DT)
CLUTCH = {0: "open", 1: "slipping", 2: "locked"}


def hold(seconds: float, **inputs: float) -> st.Outputs:
    """Keep these inputs for ``seconds`` (inputs left out keep their value) and return the last outputs."""
    out = None
    for _ in range(round(seconds / DT)):
        out = sim.step(inputs)
    return out


def show(what: str, out) -> None:
    print(
        f"{what:34s} t {out['time_s']:5.2f} s  v {out['vx_mps']:5.2f} m/s  gear {out['gear']:+.0f}  "
        f"engine {out['engine_speed_rpm']:5.0f} rpm  clutch {CLUTCH[int(out['clutch_state'])]}"
    )


show("key on, idling in neutral", hold(1.0, contact_key=1, clutch_pedal=1.0, manual_gear_stick=0))
show("clutch pressed, 1st selected", hold(0.5, manual_gear_stick=1))
for k in range(1, 11):  # let the clutch out over a second with some throttle
    out = hold(0.1, clutch_pedal=1.0 - 0.1 * k, throttle_pedal=0.35)
show("clutch out: driving off", out)
show("full throttle in 1st", hold(2.0, throttle_pedal=1.0))
hold(0.1, throttle_pedal=0.0)
hold(0.2, clutch_pedal=1.0)
show("clutch in, stick to 2nd", hold(0.2, manual_gear_stick=2))
for k in range(1, 6):
    out = hold(0.1, clutch_pedal=1.0 - 0.2 * k, throttle_pedal=0.2 * k)
show("clutch out in 2nd", out)
final = hold(3.0, throttle_pedal=1.0)
show("full throttle in 2nd", final)

assert final["gear"] == 2 and final["clutch_state"] == 2 and final["vx_mps"] > 10.0
