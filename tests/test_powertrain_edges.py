"""Powertrain edges of the default car (the wheel model): kickdown in
the automatic, the engine stalled on a slope, and a car parked in gear with the engine off
(docs/model.md).

References are hand calculations from the E90 file's numbers (below), not the model code:
the shift map against the gear ratios, the coasting resistance, the engine's torque over
its inertia, and the breakaway torque through the gears against the grade force.
"""

import math

import numpy as np
import pytest

from singletrack import Simulator
from singletrack.params import load_vehicle
from singletrack.signals import INPUT_NAMES, OUTPUT_NAMES

STEPS = [0.001, 0.01]
M, G = 1400.0, 9.81
R_DYN, I_FD = 0.308, 3.38
RATIOS = [4.35, 2.50, 1.66, 1.23, 1.00, 0.85]
J_E = 0.15  # engine inertia [kg m^2]
T_MAX_PEAK = 200.0  # the full-load curve's highest torque [N m]
T_BREAK = 60.0  # engine breakaway torque [N m]
F0, K_ROLL = 0.013, 5.2e-7
RHO, CX, CZ, AREA = 1.2, 0.29, 0.10, 2.18
M_APP_FREE = M + 4 * 1.2 / R_DYN**2  # wheels turn with the car, the engine stands
RPM = math.pi / 30.0
UP_FULL, DOWN_FULL = 6200.0 * RPM, 3000.0 * RPM  # shift map at full throttle [rad/s]
LOCKED, SLIPPING = 2, 1


def e90():
    return load_vehicle("bmw_e90_320i")


class Drive:
    """A simulator plus the cockpit state: ``hold(seconds, **changes)`` keeps the inputs
    (changed ones updated) for a while and returns the rows as a dict of columns."""

    def __init__(self, dt, variant="default", vehicle=None, **initial):
        self.sim = Simulator(vehicle=vehicle or e90(), variant=variant, dt=dt, initial=initial or None)
        self.u = np.zeros(len(INPUT_NAMES))
        self.u[INPUT_NAMES.index("contact_key")] = 1.0

    def hold(self, seconds, **changes):
        for k, v in changes.items():
            self.u[INPUT_NAMES.index(k)] = v
        n = max(1, int(round(seconds / self.sim.dt)))
        out = np.empty((n, len(OUTPUT_NAMES)))
        for i in range(n):
            self.sim.step_array(self.u, out[i])
        return {name: out[:, j] for j, name in enumerate(OUTPUT_NAMES)}


def input_speed(vx, gear):
    return vx / R_DYN * I_FD * RATIOS[gear - 1]


def kickdown_target(vx, gear):
    """Hand-applied shift map: step down while the engine is below the downshift speed
    and the lower gear lands below the upshift speed."""
    while gear > 1 and input_speed(vx, gear) < DOWN_FULL and input_speed(vx, gear - 1) < UP_FULL:
        gear -= 1
    return gear


def coasting_deceleration(vx):
    """Rolling resistance and drag over the mass: the car with no drive at all [m/s^2]."""
    roll = (F0 + K_ROLL * vx * vx) * (M * G - 0.5 * RHO * CZ * AREA * vx * vx)
    return (roll + 0.5 * RHO * CX * AREA * vx * vx) / M


def grade_height(grade):
    """Front wheels' height on a slope of ``grade`` (rise over run) for the 2.76 m wheelbase."""
    return grade * 2.76


#: Kickdowns tried: (speed [m/s], gear) -> the gear the shift map lands in, by hand:
#: 20 m/s: 6th..4th at 1782, 2096, 2578 rpm < 3000, 3rd at 3480; 25 m/s: 6th, 5th at 2228,
#: 2620 < 3000, 4th at 3223; 10 m/s: 4th..2nd at 1289, 1740, 2620 < 3000, 1st at 4559 < 6200.
KICKDOWNS = [(20.0, 6, 3), (25.0, 6, 4), (10.0, 4, 1)]
kickdowns = pytest.mark.parametrize("v0, gear0, target", KICKDOWNS)


def kickdown(dt, variant="default", v0=20.0, gear0=6):
    d = Drive(dt, variant, vx_mps=v0, gear=gear0)
    before = d.hold(1.0, gear_type_switch=1, automatic_gear=6, throttle_pedal=0.1)
    return before, d.hold(3.0, throttle_pedal=1.0)


# ---- kickdown ---------------------------------------------------------------------------------


@pytest.mark.parametrize("variant", ["default", "thesis"])
@pytest.mark.parametrize("dt", STEPS)
@kickdowns
def test_kickdown_is_one_shift_to_the_lowest_gear_the_map_allows(dt, variant, v0, gear0, target):
    """Flooring it: one shift to the lowest gear whose engine speed the map allows (e.g. in
    6th at 20 m/s, 6th, 5th and 4th turn the engine below the 3000 rpm downshift speed and
    3rd lands at 3480 rpm, below the 6200 rpm upshift speed: 6 -> 3). The gear logic is
    shared by both variants."""
    before, y = kickdown(dt, variant, v0, gear0)
    assert np.all(before["gear"] == gear0)
    assert kickdown_target(before["vx_mps"][-1], gear0) == target
    g = np.concatenate([before["gear"], y["gear"]])
    k_up = int(np.argmax(np.diff(y["gear"]) > 0)) if np.any(np.diff(y["gear"]) > 0) else len(y["gear"]) - 1
    gears = g[: len(before["gear"]) + k_up + 1]
    assert np.count_nonzero(np.diff(gears)) == 1
    assert y["gear"][0] == target


def until_upshift(y):
    """Rows of ``y`` before the first upshift after the kickdown."""
    ups = np.nonzero(np.diff(y["gear"]) > 0)[0]
    return ups[0] + 1 if len(ups) else len(y["gear"])


@pytest.mark.parametrize("dt", STEPS)
@kickdowns
def test_kickdown_has_no_deceleration_spike(dt, v0, gear0, target):
    """While the clutch is open the car coasts; when it closes in the new gear the engine
    already turns at the gear's speed, so a_x up to the next upshift is never below the
    coasting deceleration at the kickdown speed (less a 0.1 m/s^2 margin). Before, the
    re-lock in 3rd from 20 m/s jolted at -4.3 m/s^2. (At an upshift the wheel model's rear
    tyres give back their drive deflection, a ring of the wheel on the tyre's spring.)"""
    before, y = kickdown(dt, "default", v0, gear0)
    bound = -coasting_deceleration(before["vx_mps"][-1]) - 0.1
    assert y["ax_mps2"][: until_upshift(y)].min() >= bound
    # and it drives: in 3rd at full throttle the car speeds up by the end
    assert y["vx_mps"][-1] > before["vx_mps"][-1] + 2.0


@pytest.mark.parametrize("dt", STEPS)
@kickdowns
def test_kickdown_flare_revs_the_engine_up_continuously(dt, v0, gear0, target):
    """The engine is brought to the new gear's input speed during the 0.3 s shift by its own
    torque: up to the next upshift no step of the engine speed exceeds dt T_max / J_e (the
    most its full-load torque can give it), and when the shift ends it turns at the new
    gear's input speed (the driven wheels' speed through the gears: with wheel spin states
    they turn faster than u / r by the tyre's drive slip) with the clutch locked."""
    before, y = kickdown(dt, "default", v0, gear0)
    ups = np.nonzero(np.diff(y["gear"]) > 0)[0]
    n = len(before["gear"]) + (ups[0] if len(ups) else len(y["gear"]))
    w_e = np.concatenate([before["engine_speed_rpm"], y["engine_speed_rpm"]])[:n] * RPM
    assert np.abs(np.diff(w_e)).max() <= dt * T_MAX_PEAK / J_E * (1.0 + 1e-9)
    k_end = int(round(0.3 / dt)) + 1
    w_in = input_speed(y["vx_mps"][k_end], target)
    w_wheels = y["wheel_speed_rpm"][k_end] * RPM * I_FD * RATIOS[target - 1]
    assert y["engine_speed_rpm"][k_end] * RPM == pytest.approx(w_wheels, rel=1e-9)
    assert w_wheels == pytest.approx(w_in, rel=0.05)
    assert y["clutch_state"][k_end] == LOCKED
    # the flare takes the engine up from the old gear's speed: it is needed, not a coincidence
    assert before["engine_speed_rpm"][-1] * RPM < 0.8 * w_in


# ---- stall on a slope -------------------------------------------------------------------------


def stalled_on(grade, dt):
    """1st gear on the slope, brakes held, clutch dumped: the engine stalls; then the brakes
    are let go. Returns the 4.5 s after the release."""
    z = grade_height(grade)
    d = Drive(dt)
    d.hold(0.5, manual_gear_stick=1, clutch_pedal=1.0, brake_pedal=1.0, z_fr=z, z_fl=z)
    stall = d.hold(0.5, clutch_pedal=0.0)
    assert stall["engine_speed_rpm"][-1] == 0.0
    return d.hold(4.5, brake_pedal=0.0)


@pytest.mark.parametrize("dt", STEPS)
def test_stalled_uphill_the_car_settles_without_chatter(dt):
    """Stalled in 1st on 10 %: the standing engine's breakaway through 1st holds
    60 * 4.35 * 3.38 / 0.308 = 2864 N, more than the grade's m g sin(atan 0.1) = 1367 N, so the
    car stands, the clutch state does not change, and a_x is exactly 0. Before: 1,685 clutch
    toggles in 4.5 s and 1.9 m/s^2 RMS of a_x at 1 ms."""
    hold = T_BREAK * RATIOS[0] * I_FD / R_DYN
    assert M * G * math.sin(math.atan(0.10)) < hold
    y = stalled_on(0.10, dt)
    assert np.count_nonzero(np.diff(y["clutch_state"])) <= 2
    assert np.sqrt(np.mean(y["ax_mps2"] ** 2)) < 0.05
    assert np.all(y["vx_mps"] == 0.0)
    assert y["clutch_state"][-1] == LOCKED


@pytest.mark.parametrize("dt", STEPS)
def test_key_off_while_climbing_stops_once_and_stays(dt):
    """Key off at 2 m/s in 1st up a 10 % slope: the car slows, stops once and stands (the
    engine's breakaway holds it); u changes sign at most once and the clutch state at most
    twice; once stopped a_x is exactly 0. (Before, on the wheel model: the hold was refused
    when the front wheel's momentum exceeded its rolling resistance, and the car rocked back
    on its tyres to -0.10 m/s; the engine's breakaway also braked it while turning.)"""
    z = grade_height(0.10)
    d = Drive(dt, vx_mps=2.0, gear=1)
    d.hold(1.0, manual_gear_stick=1, throttle_pedal=0.3, z_fr=z, z_fl=z)
    y = d.hold(4.5, contact_key=0, throttle_pedal=0.0)
    vx = y["vx_mps"]
    assert np.count_nonzero(np.diff(np.sign(vx))) <= 1
    assert np.count_nonzero(np.diff(y["clutch_state"])) <= 2
    k = int(np.argmax(vx == 0.0))
    assert vx[k] == 0.0 and np.all(vx[k:] == 0.0)
    assert np.all(y["ax_mps2"][k + 1 :] == 0.0)
    # slowing down it never pulls forward
    assert np.all(y["ax_mps2"][:k] < 0.0)


@pytest.mark.parametrize("dt", STEPS)
def test_stalled_on_a_slope_steeper_than_the_hold_rolls_back_smoothly(dt):
    """On 25 % the grade (3333 N) beats the breakaway hold (2864 N) and the rolling resistance:
    the car rolls back at the constant a = -(m g sin - hold - f0 m g cos) / m_app, the engine
    standing against a slipping clutch; no chatter. m_app = m + J_wheels / r^2
    (the engine stands, the wheels turn with the car); with wheel spin states the rear tyre
    carries the hold at a constant slip kappa ~ 0.02, so the wheels turn (1 + kappa) u / r and
    their share of m_app grows by J_wheels kappa / r^2 ~ 1 kg: 0.07 %, within the 1 %.
    (Before, on the wheel model at 10 ms: 149 clutch toggles, a_x between -1.5 and +3.4.)"""
    theta = math.atan(0.25)
    hold = T_BREAK * RATIOS[0] * I_FD / R_DYN
    a_hand = -(M * G * math.sin(theta) - hold - F0 * M * G * math.cos(theta)) / M_APP_FREE
    y = stalled_on(0.25, dt)
    ax = y["ax_mps2"]
    k1 = int(round(0.5 / dt))
    assert ax[k1:] == pytest.approx(a_hand, rel=0.01)
    assert np.count_nonzero(np.diff(y["clutch_state"])) <= 2
    assert np.all(y["engine_speed_rpm"] == 0.0)


# ---- parked in gear, engine off -----------------------------------------------------------------


@pytest.mark.parametrize("dt", STEPS)
@pytest.mark.parametrize("grade", [0.15, -0.15, 0.03, -0.03])
def test_parked_in_gear_with_the_engine_off_holds(dt, grade):
    """Key off with the clutch pressed (the engine stops), 1st gear, the clutch released on
    the foot brake, then the brake let go: on 15 % the grade asks m g sin(atan 0.15) = 2036 N,
    within the 2864 N the breakaway holds through 1st, so the car stands for 20 s (before: it
    rolled 111 m downhill, and chattered uphill). With the clutch released while the engine
    still turned, its 320 N m would push the car against the foot brake (4234 N m at the rear
    wheels, more than their brakes' 1903 N m)."""
    assert M * G * math.sin(math.atan(abs(grade))) < T_BREAK * RATIOS[0] * I_FD / R_DYN
    z = grade_height(grade)
    d = Drive(dt, gear=1)
    stop = d.hold(6.0, contact_key=0, manual_gear_stick=1, brake_pedal=1.0, clutch_pedal=1.0, z_fr=z, z_fl=z)
    assert stop["engine_speed_rpm"][-1] == 0.0  # its drag has stopped it (in about 5.3 s)
    d.hold(0.5, clutch_pedal=0.0)
    y = d.hold(20.0, brake_pedal=0.0)
    assert np.all(y["vx_mps"] == 0.0)
    assert np.abs(y["x_m"]).max() == 0.0
    assert np.all(y["clutch_state"] == LOCKED)


@pytest.mark.parametrize("dt", STEPS)
def test_without_breakaway_torque_a_parked_car_rolls_downhill(dt):
    """The same car with ``engine.breakaway_torque_nm = 0`` rolls down 15 %: it is the
    breakaway torque that holds, nothing else."""
    vehicle = e90().with_values({"engine.breakaway_torque_nm": 0.0})
    z = grade_height(-0.15)
    d = Drive(dt, vehicle=vehicle, gear=1)
    d.hold(1.0, contact_key=0, manual_gear_stick=1, brake_pedal=1.0, z_fr=z, z_fl=z)
    y = d.hold(5.0, brake_pedal=0.0)
    assert y["x_m"][-1] > 5.0


@pytest.mark.parametrize("dt", STEPS)
def test_clutch_let_in_at_speed_with_the_engine_off_turns_it_up_through_the_clutch(dt):
    """Rolling at 5 m/s in 2nd with the engine off and the clutch pressed, then released: the
    slipping clutch brings the engine up to the input speed (5 / 0.308 * 3.38 * 2.5 = 137 rad/s)
    over several steps, each no larger than dt (T_cl,max + T_drag) / J_e, not in one jump."""
    d = Drive(dt, vx_mps=5.0, gear=2)
    d.hold(0.5, contact_key=0, manual_gear_stick=2, clutch_pedal=1.0)
    y = d.hold(1.0, clutch_pedal=0.0)
    w_e = y["engine_speed_rpm"] * RPM
    assert np.abs(np.diff(w_e)).max() <= dt * (320.0 + 50.0) / J_E
    # locked: the engine turns with the driven wheels through the gears; with wheel spin
    # states they turn slower than u / r by the tyre's braking slip under the engine's drag
    # (about 14 N m * 8.45 / 0.308 m over C_kappa = 149 kN: 0.3 %)
    w_wheels = y["wheel_speed_rpm"][-1] * RPM * I_FD * RATIOS[1]
    assert w_e[-1] == pytest.approx(w_wheels, rel=1e-9)
    assert w_wheels == pytest.approx(input_speed(y["vx_mps"][-1], 2), rel=0.01)
