"""Wheels that spin and slip (default variant), tried as a driver would, at 1 ms and 10 ms.

References are independent of the model code: conservation of energy, the PAC2002
formulas re-evaluated in numpy (validation/pac2002_reference.py) for the friction bound
and the cornering stiffness, and comparisons between drives.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from singletrack import Simulator
from singletrack.params import load_vehicle
from singletrack.signals import INPUT_NAMES, N_OUTPUTS, OUTPUT_NAMES
from singletrack.validation import pac2002_reference as ref

COL = {n: i for i, n in enumerate(OUTPUT_NAMES)}
IN = {n: i for i, n in enumerate(INPUT_NAMES)}
DTS = (0.001, 0.01)
RPM = math.pi / 30.0


def wheeled(overrides=None):
    """The E90 (wheel spin states and PAC2002 tyres, as every default file)."""
    return load_vehicle("bmw_e90_320i").with_values(dict(overrides or {}))


def drive(fn, duration, dt, vehicle=None, initial=None, driver_aids=None):
    """Rows (edge units, as the CSV) of a drive whose inputs ``fn(t)`` returns as a dict."""
    sim = Simulator(vehicle=vehicle or wheeled(), dt=dt, initial=initial, driver_aids=driver_aids)
    if initial:
        u0 = np.zeros(len(INPUT_NAMES))
        u0[IN["contact_key"]] = 1.0
        for k, v in fn(0.0).items():
            u0[IN[k]] = v
        sim.set_initial(initial, u0)
    rows = np.empty((int(round(duration / dt)), N_OUTPUTS))
    u = np.zeros(len(INPUT_NAMES))
    for k in range(rows.shape[0]):
        u[:] = 0.0
        u[IN["contact_key"]] = 1.0
        for name, v in fn(k * dt).items():
            u[IN[name]] = v
        sim.step_array(u, rows[k])
    return rows


def col(rows, name):
    return rows[:, COL[name]]


def peak_mu(coeffs, fz_axle, mu):
    """mu_peak of an axle from the independent PAC2002 evaluation: the largest |F_x|/F_z
    and |F_y|/F_z of pure slip over a fine slip grid."""
    kappa = np.linspace(-1.0, 1.0, 801)
    alpha = np.radians(np.linspace(-30.0, 30.0, 601))
    fx = np.abs(ref.axle(coeffs, kappa, np.zeros_like(kappa), fz_axle, mu)[0]).max()
    fy = np.abs(ref.axle(coeffs, np.zeros_like(alpha), alpha, fz_axle, mu)[1]).max()
    return max(fx, fy) / fz_axle


@pytest.fixture(scope="module")
def coeffs():
    veh = load_vehicle("bmw_e90_320i")
    front, rear = veh.tyre_model.front, veh.tyre_model.rear
    return front, rear


@pytest.mark.parametrize("dt", DTS)
def test_power_on_drift_keeps_rear_side_force_and_answers_countersteer(dt):
    """A clutch kick at full throttle in 1st at 7 m/s with the wheel turned, TCS off: the
    rears spin (slip well past the peak) and still carry side force; countersteer lowers
    the yaw rate."""
    init = {"vx_mps": 7.0, "gear": 1}

    def turn(countersteer):
        def fn(t):
            steer = 0.35 if t < 1.2 or not countersteer else -0.25
            kick = 1.0 if 0.3 < t < 0.8 else 0.0
            return {
                "manual_gear_stick": 1,
                "throttle_pedal": float(t > 0.3),
                "clutch_pedal": kick,
                "steering_wheel": steer,
            }

        return fn

    aids = {"tcs": False, "abs": False}
    plain = drive(turn(False), 2.0, dt, initial=init, driver_aids=aids)
    counter = drive(turn(True), 2.0, dt, initial=init, driver_aids=aids)
    spinning = col(plain, "slip_ratio_rear") > 0.2
    assert spinning.sum() * dt > 0.3, "the rear wheels should spin under full throttle"
    fy = np.abs(col(plain, "fy_rear_n")[spinning])
    fz = col(plain, "fz_rear_n")[spinning]
    assert np.median(fy / fz) > 0.2, "a spinning rear tyre keeps side force"
    k = int(round(1.8 / dt))
    assert abs(col(counter, "yaw_rate_dps")[k]) < abs(col(plain, "yaw_rate_dps")[k]) - 5.0


@pytest.mark.parametrize("dt", DTS)
def test_wheelspin_past_the_peak_gives_less_force_than_at_the_peak(dt):
    """Clutch dump at high revs, TCS off: rows far past the peak slip have a smaller
    F_x/F_z than the best row near the peak."""
    rows = drive(
        lambda t: {"manual_gear_stick": 1, "clutch_pedal": 1.0 if t < 1.0 else 0.0, "throttle_pedal": 1.0},
        3.0,
        dt,
        driver_aids={"tcs": False},
    )
    kappa = col(rows, "slip_ratio_rear")
    mu_x = col(rows, "fx_rear_n") / col(rows, "fz_rear_n")
    near = (kappa > 0.05) & (kappa < 0.25)
    far = kappa > 0.6
    assert near.any() and far.any()
    assert mu_x[far].max() < mu_x[near].max() - 0.05


def kinetic_energy(rows, veh):
    v = veh.values
    m = v["body.mass_kg"]
    jz = v["body.yaw_inertia_kgm2"]
    jw = 2.0 * v["wheels.inertia_each_kgm2"]
    r = np.radians(col(rows, "yaw_rate_dps"))
    wf = col(rows, "wheel_speed_front_rpm") * RPM
    wr = col(rows, "wheel_speed_rear_rpm") * RPM
    u = col(rows, "vx_mps")
    vy = col(rows, "vy_mps")
    return 0.5 * m * (u * u + vy * vy) + 0.5 * jz * r * r + 0.5 * jw * (wf * wf + wr * wr)


@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("brake", [0.0, 0.6])
def test_energy_never_rises_in_spins_with_the_clutch_pressed(dt, brake):
    """A car thrown into a spin (sideways speed and yaw rate), clutch pressed, no throttle,
    braked or free: its kinetic energy (body, yaw, wheels) never rises, row to row."""
    veh = load_vehicle("bmw_e90_320i")
    rows = drive(
        lambda t: {"clutch_pedal": 1.0, "brake_pedal": brake, "steering_wheel": 0.5},
        4.0,
        dt,
        initial={"vx_mps": 25.0, "vy_mps": 6.0, "yaw_rate_dps": 120.0},
    )
    e = kinetic_energy(rows, veh)
    # Only the tyres' elastic deflection (not counted in e) may give some back: at most
    # F^2 / (2 k) with F ~ mu F_z of an axle and k = C_kappa / sigma ~ 2.5e5 N/m, < 300 J.
    rise = e - np.minimum.accumulate(e)
    assert rise.max() <= 300.0, f"energy rose by {rise.max():.3g} J"
    assert e[-1] < 0.8 * e[0]


def violent_drives(dt):
    yield drive(
        lambda t: {"manual_gear_stick": 1, "clutch_pedal": 1.0 if t < 0.5 else 0.0, "throttle_pedal": 1.0},
        2.0,
        dt,
        driver_aids={"tcs": False},
    )
    yield drive(
        lambda t: {"manual_gear_stick": 2, "throttle_pedal": 1.0, "steering_wheel": 0.6, "handbrake": float(t < 1.0)},
        3.0,
        dt,
        initial={"vx_mps": 15.0, "gear": 2},
        driver_aids={"tcs": False},
    )
    yield drive(
        lambda t: {"brake_pedal": 1.0, "clutch_pedal": 1.0, "steering_wheel": 0.3},
        3.0,
        dt,
        initial={"vx_mps": 27.0},
        driver_aids={"abs": False},
    )


@pytest.mark.parametrize("dt", DTS)
def test_every_axle_force_within_mu_peak_fz(dt, coeffs):
    """|F| <= mu_peak F_z on both axles, every row, mu_peak from the independent PAC2002
    evaluation (at the row's load; checked on a grid of loads, bound taken from above)."""
    front, rear = coeffs
    loads = np.linspace(500.0, 14000.0, 12)
    bounds = {ax: [peak_mu(c, fz, 1.0) for fz in loads] for ax, c in (("front", front), ("rear", rear))}
    for rows in violent_drives(dt):
        for ax in ("front", "rear"):
            fz = col(rows, f"fz_{ax}_n")
            f = np.hypot(col(rows, f"fx_{ax}_n"), col(rows, f"fy_{ax}_n"))
            # mu_peak falls with load: the bound at the next lower grid load is above the row's
            idx = np.clip(np.searchsorted(loads, fz) - 1, 0, len(loads) - 1)
            mu_max = np.array(bounds[ax])[idx]
            assert np.all(f <= mu_max * fz * (1.0 + 1e-6) + 1e-6), ax


def test_ice_keeps_most_of_the_dry_cornering_stiffness():
    """At road friction 0.1 the tyre still has most of its cornering stiffness: the slope
    F_y/alpha of the rear axle at a small slip angle in a gentle turn stays above 70 % of
    the dry one (it peaks at a few degrees instead of saturating at a tenth of the slope)."""
    dry = wheeled()
    ice = wheeled({"environment.road_friction": 0.1})
    slopes = []
    for veh in (dry, ice):
        rows = drive(lambda t: {"steering_wheel": 0.004}, 3.0, 0.001, vehicle=veh, initial={"vx_mps": 15.0})
        a = np.radians(col(rows, "alpha_rear_deg")[-1])
        slopes.append(col(rows, "fy_rear_n")[-1] / a)
        assert 0.0 < abs(math.degrees(a)) < 1.0
    assert slopes[1] > 0.7 * slopes[0]


@pytest.mark.parametrize("dt", DTS)
def test_abs_stops_shorter_than_locked_wheels_and_stays_steerable(dt):
    """From 100 km/h, full brake, clutch pressed, on the E90's brakes (which lock the wheels
    on dry, tests/test_brakes_torque.py): with ABS the car stops in a shorter distance than
    with locked wheels, and answers the steering wheel while braking (locked fronts do not).
    With ABS the steered car yaws as it stops, so u may pass zero by a few mm/s."""
    veh = wheeled()
    init = {"vx_mps": 100 / 3.6}

    def brake(t):
        return {"brake_pedal": 1.0, "clutch_pedal": 1.0, "steering_wheel": 0.15 if t > 0.5 else 0.0}

    runs = {aid: drive(brake, 8.0, dt, vehicle=veh, initial=init, driver_aids={"abs": aid}) for aid in (True, False)}
    stop = {}
    for aid, rows in runs.items():
        v = col(rows, "vx_mps")
        k = int(np.argmax(v <= 0.0))
        assert abs(v[k]) < 0.02 and k > 0
        stop[aid] = col(rows, "distance_m")[k]
    assert stop[True] < stop[False]
    assert col(runs[True], "abs_active").max() == 1.0
    k = int(round(1.5 / dt))
    assert abs(col(runs[True], "yaw_rate_dps")[k]) > 3.0 * abs(col(runs[False], "yaw_rate_dps")[k]) + 1.0


def test_driver_aids_switch_from_scenario_and_api_and_not_in_thesis():
    """The vehicle file's aids (on for the E90) act unless a scenario's [driver_aids] or the
    API switches them off; the thesis variant has none: the file's are ignored there and
    asking for one is an error naming it."""
    from singletrack import simulate
    from singletrack.errors import SingletrackError
    from singletrack.scenario import scenario_from_dict

    veh = wheeled()
    base = {
        "name": "panic_stop",
        "duration_s": 2.0,
        "initial": {"vx_mps": 25.0},
        "inputs": {"brake_pedal": 1.0, "clutch_pedal": 1.0},
    }
    on = simulate(scenario_from_dict(base), vehicle=veh)
    off = simulate(scenario_from_dict({**base, "driver_aids": {"abs": False}}), vehicle=veh)
    api_off = simulate(scenario_from_dict(base), vehicle=veh, driver_aids={"abs": False})
    assert on["abs_active"].max() == 1.0
    assert off["abs_active"].max() == 0.0 and api_off["abs_active"].max() == 0.0
    assert off["slip_ratio_front"].min() < -0.9  # locked fronts without ABS
    thesis = simulate(scenario_from_dict(base), vehicle=veh, variant="thesis")
    assert thesis["abs_active"].max() == 0.0
    with pytest.raises(SingletrackError, match="abs"):
        simulate(scenario_from_dict(base), vehicle=veh, variant="thesis", driver_aids={"abs": True})
    with pytest.raises(SingletrackError, match="tcs"):
        Simulator(vehicle=veh, variant="thesis", driver_aids={"tcs": True})
    with pytest.raises(SingletrackError, match="driver_aids"):
        scenario_from_dict({**base, "driver_aids": {"esp": True}})


@pytest.mark.parametrize("dt", DTS)
def test_clutch_state_is_open_with_the_pedal_pressed_and_locked_only_when_locked(dt):
    """Pedal fully down in gear: open. Released at idle in 1st: it slips, then locks once
    engine and gearbox input turn together (engine speed = wheel speed x i_g i_fd)."""
    veh = wheeled()
    v = veh.values
    i_total = v["gearbox.forward_ratios"][0] * v["final_drive.ratio"]
    rows = drive(lambda t: {"manual_gear_stick": 1, "clutch_pedal": 1.0 if t < 1.0 else 0.0}, 4.0, dt)
    state = col(rows, "clutch_state")
    k1 = int(round(0.9 / dt))
    assert np.all(state[1:k1] == 0.0)
    # a row holds the state at its start and the mode its step ended in: compare the rows
    # whose step began locked too
    locked = np.zeros_like(state, dtype=bool)
    locked[1:] = (state[1:] == 2.0) & (state[:-1] == 2.0)
    assert locked[-1]
    w_e = col(rows, "engine_speed_rpm")[locked]
    w_w = col(rows, "wheel_speed_rear_rpm")[locked] * i_total
    assert np.allclose(w_e, w_w, rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("grade", [0.15, -0.15])
def test_parked_in_gear_with_the_engine_off_holds_on_15_percent(dt, grade):
    """Key off, 1st gear, clutch released, foot brake let go after 1 s on a 15 % slope (up
    or down): the engine's breakaway torque through the gears holds the car. It moves only
    by the tyres' elastic deflection (F sigma / C_kappa ~ 1 cm), then stands exactly, and
    the clutch state never changes. Without the breakaway torque it rolls away downhill."""
    z = grade * 2.76

    def parked(t):
        return {"contact_key": 0.0, "manual_gear_stick": 1, "brake_pedal": float(t < 1.0), "z_fr": z, "z_fl": z}

    rows = drive(parked, 10.0, dt, initial={"gear": 1})
    x = col(rows, "x_m")
    assert np.abs(x).max() < 0.02
    k5 = int(round(5.0 / dt))
    assert np.all(col(rows, "vx_mps")[k5:] == 0.0)
    assert np.all(col(rows, "clutch_state")[1:] == col(rows, "clutch_state")[1])
    if grade < 0.0:
        free = drive(parked, 10.0, dt, vehicle=wheeled({"engine.breakaway_torque_nm": 0.0}), initial={"gear": 1})
        assert col(free, "x_m")[-1] > 1.0


# ---- traction control -----------------------------------------------------------------------


def launch(dt, tcs, clutch_back=None):
    """Clutch dump at 6000+ rpm in 1st, full throttle, from rest, the pedal let go over
    0.50-0.51 s as in ``singletrack validate``: rows of 2.5 s. With ``clutch_back`` the clutch
    is pressed again at that time (the wheels then run free)."""

    def fn(t):
        pedal = min(max((0.51 - t) / 0.01, 0.0), 1.0)
        if clutch_back is not None and t >= clutch_back:
            pedal = 1.0
        return {"manual_gear_stick": 1, "throttle_pedal": 1.0, "clutch_pedal": pedal}

    return drive(fn, 2.5, dt, vehicle=load_vehicle("bmw_e90_320i"), driver_aids={"tcs": tcs})


@pytest.fixture(scope="module")
def launches():
    return {(dt, tcs): launch(dt, tcs) for dt in DTS for tcs in (False, True)}


def launch_limit(coeffs):
    """Independent bound of a launch's acceleration [m/s^2]: the rear tyre's peak mu (numpy
    PAC2002 at the static rear load) with load transfer, mu g (a/L) / (1 - mu h/L), or what
    the engine's peak torque gives in 1st (inertia neglected), whichever is less."""
    v = load_vehicle("bmw_e90_320i").values
    m, g, L, a, h = (
        v[k]
        for k in (
            "body.mass_kg",
            "environment.gravity_mps2",
            "body.wheelbase_m",
            "body.cg_to_front_axle_m",
            "body.cg_height_m",
        )
    )
    fz2 = m * g * a / L
    kappa = np.linspace(0.0, 1.0, 2001)
    mu = np.abs(ref.axle(coeffs[1], kappa, np.zeros_like(kappa), fz2, v["environment.road_friction"])[0]).max() / fz2
    a_traction = mu * g * (a / L) / (1.0 - mu * h / L)
    i_1 = v["gearbox.forward_ratios"][0]
    a_engine = max(v["engine.full_load_torque_nm"]) * i_1 * v["final_drive.ratio"] * v["gearbox.efficiency"]
    return min(a_traction, a_engine / (v["wheels.dynamic_radius_m"] * m))


def slide_floor(coeffs):
    """Independent floor of a TCS launch [m/s^2]: the same traction balance at the rear tyre's
    sliding friction (numpy PAC2002 at kappa = 100, the flat end of the curve): what the tyres
    give spinning freely, which traction control must not fall below."""
    v = load_vehicle("bmw_e90_320i").values
    m, g, L, a, h = (
        v[k]
        for k in (
            "body.mass_kg",
            "environment.gravity_mps2",
            "body.wheelbase_m",
            "body.cg_to_front_axle_m",
            "body.cg_height_m",
        )
    )
    fz2 = m * g * a / L
    mu = abs(ref.axle(coeffs[1], np.array([100.0]), np.zeros(1), fz2, v["environment.road_friction"])[0][0]) / fz2
    return mu * g * (a / L) / (1.0 - mu * h / L)


def mean_launch_ax(rows):
    t = col(rows, "time_s")
    return float(np.mean(col(rows, "ax_mps2")[(t > 0.7) & (t < 1.5)]))


@pytest.mark.parametrize("dt", DTS)
def test_tcs_launch_is_at_least_as_fast_as_spinning_the_tyres(dt, launches, coeffs):
    """Traction control must not make a clutch-dump launch slower than wheelspin: mean a_x
    over 0.7-1.5 s with TCS >= without, both below the independent traction limit, and with
    TCS at least the traction balance at the tyre's sliding friction. (A 6000 rpm dump through
    the 320 N m clutch puts about 4.2 kN m on the rear wheels in 1st, more than the rear brake's
    2.3 kN m and the sliding tyres' 1.5 kN m together: the wheels flare whatever the TCS brake
    does, and the tyres then give their sliding force until the slip is back.)"""
    limit = launch_limit(coeffs)
    off = mean_launch_ax(launches[dt, False])
    on = mean_launch_ax(launches[dt, True])
    assert off <= limit and on <= limit
    assert on >= off, f"TCS on {on:.3f} < off {off:.3f} m/s^2"
    floor = slide_floor(coeffs)
    assert on >= floor, f"TCS on {on:.3f} < the sliding tyres' {floor:.3f} m/s^2"


@pytest.mark.parametrize("dt", DTS)
def test_tcs_launch_does_not_stall_the_engine(dt, launches):
    """After the dump the engine stays above the vehicle file's stall speed and running."""
    v = load_vehicle("bmw_e90_320i").values
    rows = launches[dt, True]
    after = col(rows, "time_s") > 0.5
    assert col(rows, "engine_speed_rpm")[after].min() > v["engine.stall_speed_rpm"]
    assert np.all(col(rows, "engine_running") == 1.0)
    assert col(rows, "vx_mps")[-1] > 8.0


@pytest.mark.parametrize("dt", DTS)
def test_tcs_active_while_it_brakes_and_never_without_tcs(dt, launches):
    """With the brake pedal up, brake force on a row is the TCS brake: tcs_active is 1 on
    every such row, the TCS brake does act in the launch (within the rear service brake's
    full capacity rear_torque_max_nm / r of the vehicle file), and nothing of it shows with TCS off."""
    v = load_vehicle("bmw_e90_320i").values
    on = launches[dt, True]
    fb = col(on, "brake_force_n")
    assert fb.max() > 0.0
    assert np.all(fb <= v["brakes.rear_torque_max_nm"] / v["wheels.dynamic_radius_m"] + 1e-6)
    assert np.all(col(on, "tcs_active")[fb > 0.0] == 1.0)
    off = launches[dt, False]
    assert np.all(col(off, "brake_force_n") == 0.0) and np.all(col(off, "tcs_active") == 0.0)


@pytest.mark.parametrize("dt", DTS)
def test_tcs_brake_never_does_positive_work(dt):
    """A clutch dump, the clutch pressed again 50 ms later while the rears still spin and the
    throttle stays down: the TCS brake keeps acting on the free wheels (brake force > 0),
    and the kinetic energy of body and wheels never rises, row to row (the tyres' elastic
    deflection may give back < 300 J, as in the spin test), so the brake's work
    sum(T_b omega dt) is never positive."""
    veh = load_vehicle("bmw_e90_320i")
    rows = launch(dt, True, clutch_back=0.55)
    t = col(rows, "time_s")
    free = t >= 0.55 + 2 * dt
    e = kinetic_energy(rows, veh)[free]
    assert (col(rows, "brake_force_n")[free] > 0.0).sum() >= 2
    assert np.all(col(rows, "tcs_active")[free][col(rows, "brake_force_n")[free] > 0.0] == 1.0)
    rise = e - np.minimum.accumulate(e)
    assert rise.max() <= 300.0, f"energy rose by {rise.max():.3g} J"


# ---- ringing of the wheel on the tyre's carcass spring (docs/model.md, "Carcass damping") ----


def wheel_mode(axle=1):
    """(omega_n [rad/s], zeta) of an axle's wheel J / r^2 on its tyre's carcass spring
    C_kappa / sigma, from the packed vehicle, with the carcass damping ratio of docs/model.md."""
    from singletrack._param_index import P
    from singletrack.params import pack

    p, _ = pack(wheeled())
    r = p[P.WHEEL_RADIUS]
    c, sigma, j = p[P.C_KAPPA_F + axle], p[P.SIGMA_F + axle], p[P.J_FRONT + axle]
    return math.sqrt(c * r * r / (j * sigma)), CARCASS_ZETA


def linear_mode_step(omega_n, zeta, dt, duration=0.5):
    """(overshoot, 5 % settling time [s]) of the force a spring and a damper in parallel pass
    to a unit mass under a unit step force (x'' = 1 - 2 zeta omega_n x' - omega_n^2 x, output
    omega_n^2 x + 2 zeta omega_n x'), advanced by backward Euler at ``dt`` as the model
    advances its wheel loop. With dt -> 0 the displacement overshoots exp(-pi zeta /
    sqrt(1 - zeta^2)) = 16 % at zeta = 0.5, the force (with the damper's zero) 30 %; backward
    Euler damps the 10 ms steps further (omega_n dt = 1)."""
    k, c = omega_n**2, 2.0 * zeta * omega_n
    inv = np.linalg.inv(np.array([[1.0, -dt], [k * dt, 1.0 + c * dt]]))
    x = np.zeros(2)
    f = np.empty(int(round(duration / dt)))
    for i in range(f.size):
        x = inv @ np.array([x[0], x[1] + dt])
        f[i] = k * x[0] + c * x[1]
    out = np.flatnonzero(np.abs(f - 1.0) > 0.05)
    return f.max() - 1.0, (out[-1] + 1) * dt


#: The carcass damping ratio docs/model.md states (the model's vehicle.CARCASS_ZETA).
CARCASS_ZETA = 0.5
#: The tyre's nonlinearity: PAC2002's secant stiffness F_x / kappa_eff, which the tyre formula
#: uses for spring and damper alike, may fall to this share of C_kappa in these manoeuvres
#: (checked below); it lowers omega_n and zeta by its square root.
SECANT_MIN = 0.8


def mode_bound(dt):
    """The worst (overshoot, settling) of the linear mode over secant stiffnesses SECANT_MIN ... 1
    of C_kappa (the slip relaxation |v| / sigma and the body's own inertia only add damping)."""
    omega_n, zeta = wheel_mode()
    worst = [linear_mode_step(omega_n * math.sqrt(s), zeta * math.sqrt(s), dt) for s in (SECANT_MIN, 0.9, 1.0)]
    return max(w[0] for w in worst), max(w[1] for w in worst)


@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("v0", [5.0, 10.0])
def test_brake_step_rings_no_more_than_the_carcass_damped_mode(dt, v0):
    """Coasting at v0, the brake pedal stepped to 0.15 (0.15 * (4830 + 2280) N m / 0.308 m =
    3.46 kN, about 2.5 m/s^2, the level the report's 0.9 F_z brakes gave at 0.3): a_x overshoots its braked level and
    settles within 5 % no more than the wheel's mode on the carcass spring with the carcass
    damping ratio (linear, backward Euler at dt), over the secant stiffnesses of SECANT_MIN.
    Without the damper (zeta = v / (2 sigma omega_n) only) it overshot 63-72 % at 1 ms, 23-26 %
    at 10 ms, and took 0.17-0.19 s to settle at 1 ms."""
    from singletrack._param_index import P
    from singletrack.params import pack

    t0 = 0.2
    rows = drive(lambda t: {"brake_pedal": 0.15 if t >= t0 - 1e-9 else 0.0}, 0.7, dt, initial={"vx_mps": v0})
    t, ax = np.arange(rows.shape[0]) * dt, col(rows, "ax_mps2")  # row k: inputs at k dt
    before = ax[t < t0 - 1e-9][-1]
    braked = ax[t > 0.55].mean()
    step = before - braked
    assert step > 2.0  # 0.15 pedal: about 2.5 m/s^2
    after = t >= t0 - 1e-9
    overshoot = (braked - ax[after].min()) / step
    outside = np.flatnonzero(after & (np.abs(ax - braked) > 0.05 * step))
    settling = t[outside[-1]] + dt - t0
    bound_os, bound_settle = mode_bound(dt)
    assert overshoot <= bound_os, f"overshoot {overshoot:.1%} > {bound_os:.1%}"
    assert settling <= bound_settle + dt, f"settling {settling:.3f} s > {bound_settle + dt:.3f} s"
    # the allowance holds: each axle's secant stiffness in the braked rows within SECANT_MIN ... 1
    p, _ = pack(wheeled())
    late = t > 0.55
    for axle, name in enumerate(("front", "rear")):
        secant = col(rows, f"fx_{name}_n")[late] / col(rows, f"slip_ratio_{name}")[late]
        assert np.all(secant >= SECANT_MIN * p[P.C_KAPPA_F + axle])
