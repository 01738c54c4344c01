"""Validation of the wheels that spin and slip (the default variant's wheel model).

References use no model code: straight-line stopping distances integrated with load transfer
and drag, the tyre's sliding (kappa = -1) and peak force taken from the independent numpy
evaluation of the PAC2002 formulas (:mod:`.pac2002_reference`, :func:`.theory.pac_stopping_distance`);
the traction balance of a
launch, mu_peak g (a / L) / (1 - mu_peak h / L), from the same; energy conservation (the
car's kinetic energy with its wheels never rises without a source); and the friction
bound |F| <= mu_peak F_z with mu_peak from the reference's pure-slip curves.
"""

from __future__ import annotations

import math

import numpy as np

from . import pac2002_reference as ref
from . import theory
from .core import CheckResult, Context, Metric, grid_and_legend

V0 = 100.0 / 3.6
#: Brakes strong enough to lock the wheels on dry asphalt, for a file with the report's
#: coefficients only (0.9 F_z cannot lock them); a file with brake torques is checked as it is.
PANIC_BRAKES = {"brakes.front_coefficient": 2.0, "brakes.rear_coefficient": 2.0}
RPM = math.pi / 30.0


def _static_loads(v):
    m, g, L, a = v["body.mass_kg"], v["environment.gravity_mps2"], v["body.wheelbase_m"], v["body.cg_to_front_axle_m"]
    return m, g, m * g * (L - a) / L, m * g * a / L


def _pure_mu(coeffs, fz, mu):
    """(sliding mu at kappa = -1, peak mu of F_x, peak mu of F_x or F_y) of an axle."""
    kappa = np.linspace(-1.0, 1.0, 2001)
    alpha = np.radians(np.linspace(-30.0, 30.0, 1201))
    fx = ref.axle(coeffs, kappa, np.zeros_like(kappa), fz, mu)[0]
    fy = ref.axle(coeffs, np.zeros_like(alpha), alpha, fz, mu)[1]
    return abs(fx[0]) / fz, np.abs(fx).max() / fz, max(np.abs(fx).max(), np.abs(fy).max()) / fz


def veh_ratio_1(v) -> float:
    """First-gear ratio of the vehicle file (manual list or geometric calculator, eq. 1-2)."""
    if v.get("gearbox.forward_ratios"):
        return float(v["gearbox.forward_ratios"][0])
    return float(v["gearbox.geometric_top_ratio"]) * float(v["gearbox.geometric_step"]) ** 5


def check_wheels(ctx: Context) -> CheckResult:
    if ctx.variant != "default" or ctx.vehicle.tyre_model is None:
        return CheckResult(
            "wheels",
            "Wheels: braking, launch, energy, friction bound",
            "-",
            [],
            [],
            None,
            ["the thesis variant has no wheel spin states"],
        )
    veh = ctx.vehicle  # every file runs the wheel model in the default variant
    # a file with brake torques brakes as it is (the E90's lock its wheels on dry); one with the
    # report's coefficients cannot lock them, and is checked with PANIC_BRAKES
    torques = "brakes.front_torque_max_nm" in veh.values
    strong = veh if torques else veh.with_values(PANIC_BRAKES)
    v = veh.values
    mu_road = v["environment.road_friction"]
    m, g, fz1, fz2 = _static_loads(v)
    tm = veh.tyre_model
    if tm is None:
        raise ValueError(f"vehicle {ctx.vehicle.name}: no PAC2002 tyre model to check (tyre_model is None)")
    _, _, peak1 = _pure_mu(tm.front, fz1, mu_road)
    _, px2, peak2 = _pure_mu(tm.rear, fz2, mu_road)
    car = theory.Car.from_vehicle(strong)
    s_peak = theory.pac_stopping_distance(car, V0, locked=False)
    s_slide = theory.pac_stopping_distance(car, V0, locked=True)
    sigma = max(car.relaxation_length(True), car.relaxation_length(False))
    metrics = []
    traces = {}
    for dt in (0.001, 0.01):
        stops = {}
        for aid in (False, True):
            res = ctx.run_with(
                strong,
                f"brake_abs_{aid}",
                8.0,
                {"brake_pedal": 1.0, "clutch_pedal": 1.0},
                {"vx_mps": V0},
                {"abs": aid},
                dt,
            )
            vx = res["vx_mps"]
            k = int(np.argmax(vx <= 0.0))
            if dt == 0.001:
                traces[aid] = res
            stops[aid] = float(res["distance_m"][k]) if k > 0 else float("nan")
            ms = f"dt {dt * 1e3:g} ms"
            if aid:
                metrics.append(
                    Metric(
                        f"ABS, {ms}: stop from 100 km/h within [0.99, 1.05] x the tyres' peak stop (load transfer)",
                        (0.99 * s_peak, 1.05 * s_peak),
                        stops[aid],
                        0.0,
                        "m",
                        "band",
                    )
                )
                metrics.append(Metric(f"ABS, {ms}: abs_active reaches 1", 1.0, float(res["abs_active"].max()), 0.0))
                shorter = f"ABS, {ms}: stops shorter than the locked wheels"
                metrics.append(Metric(shorter, stops[False], stops[aid], 0.0, "m", "max"))
            else:
                metrics.append(
                    Metric(
                        f"locked wheels, {ms}: stop from 100 km/h within [0.95, 1] x the sliding stop + sigma_kappa",
                        (0.95 * s_slide, s_slide + sigma),
                        stops[aid],
                        0.0,
                        "m",
                        "band",
                    )
                )
                t = res["time_s"]
                stood = (res["wheel_speed_front_rpm"] <= 0.0) & (res["wheel_speed_rear_rpm"] <= 0.0)
                t_lock = float(t[int(np.argmax(stood))]) if stood.any() else float("inf")
                metrics.append(
                    Metric(f"no ABS, {ms}: both axles' wheels stop turning within", 1.0, t_lock, 0.0, "s", "max")
                )
    # launch: traction balance with load transfer, limited by the rear tyre's peak mu
    h = v["body.cg_height_m"]
    L = v["body.wheelbase_m"]
    a_cg = v["body.cg_to_front_axle_m"]
    a_traction = px2 * g * (a_cg / L) / (1.0 - px2 * h / L)
    # and what the engine's peak torque gives in 1st (wheel and engine inertia neglected: an upper bound)
    ratio = veh_ratio_1(v)
    a_engine = max(v["engine.full_load_torque_nm"]) * ratio * v["final_drive.ratio"] * v["gearbox.efficiency"]
    a_engine /= v["wheels.dynamic_radius_m"] * m
    a_max = min(a_traction, a_engine)
    # the driven axle's traction balance at its tyre's sliding friction (kappa = 100, the curve's flat end)
    if v["final_drive.driven_axle"] == "rear":
        mu_slide = abs(float(ref.axle(tm.rear, np.array([100.0]), np.zeros(1), fz2, mu_road)[0][0])) / fz2
        a_slide = mu_slide * g * (a_cg / L) / (1.0 - mu_slide * h / L)
    else:
        mu_slide = abs(float(ref.axle(tm.front, np.array([100.0]), np.zeros(1), fz1, mu_road)[0][0])) / fz1
        a_slide = mu_slide * g * (1.0 - a_cg / L) / (1.0 + mu_slide * h / L)
    a_off = float("nan")  # the launch without TCS, the first of the two
    for aid in (False, True):
        res = ctx.run_with(
            veh,
            f"launch_tcs_{aid}",
            2.5,
            {"manual_gear_stick": 1, "throttle_pedal": 1.0, "clutch_pedal": [[0, 1], [0.5, 1], [0.51, 0]]},
            None,
            {"tcs": aid},
        )
        t = res["time_s"]
        sel = (t > 0.7) & (t < 1.5)
        a_mean = float(np.mean(res["ax_mps2"][sel]))
        metrics.append(
            Metric(
                f"launch in 1st, TCS {'on' if aid else 'off'}: mean a_x 0.7-1.5 s <= traction/torque limit",
                a_max,
                a_mean,
                0.0,
                "m/s^2",
                "max",
            )
        )
        if aid:
            floors = (
                ("mean a_x >= the traction balance at the sliding friction", a_slide, a_mean, "m/s^2"),
                ("mean a_x >= the launch without TCS (wheels spinning)", a_off, a_mean, "m/s^2"),
                (
                    "lowest engine speed after the clutch dump >= the stall speed",
                    v["engine.stall_speed_rpm"],
                    float(np.min(res["engine_speed_rpm"][t > 0.5])),
                    "rpm",
                ),
            )
            for name, floor, value, unit in floors:
                metrics.append(Metric(f"launch with TCS: {name}", floor, value, 0.0, unit, "min"))
        else:
            a_off = a_mean
    # energy in spins, clutch pressed, no throttle, at 1 ms and 10 ms
    jz = v["body.yaw_inertia_kgm2"]
    jw = 2.0 * v["wheels.inertia_each_kgm2"]
    worst_f = 0.0
    for dt in (0.001, 0.01):
        for brake in (0.0, 0.6):
            res = ctx.run_with(
                veh,
                "spin",
                4.0,
                {"clutch_pedal": 1.0, "brake_pedal": brake, "steering_wheel": 0.5},
                {"vx_mps": 25.0, "vy_mps": 6.0, "yaw_rate_dps": 120.0},
                None,
                dt,
            )
            r = np.radians(res["yaw_rate_dps"])
            wf = res["wheel_speed_front_rpm"] * RPM
            wr = res["wheel_speed_rear_rpm"] * RPM
            e = 0.5 * m * (res["vx_mps"] ** 2 + res["vy_mps"] ** 2) + 0.5 * jz * r * r + 0.5 * jw * (wf * wf + wr * wr)
            rise = float(np.max(e - np.minimum.accumulate(e)))
            metrics.append(
                Metric(f"spin, brake {brake:g}, dt {dt * 1e3:g} ms: largest energy rise", 0.0, rise, 300.0, "J", "max")
            )
            for axle, pk in (("front", peak1), ("rear", peak2)):
                fz = res[f"fz_{axle}_n"]
                f = np.hypot(res[f"fx_{axle}_n"], res[f"fy_{axle}_n"])
                worst_f = max(worst_f, float(np.max(f / (1.05 * pk * np.maximum(fz, 1.0)))))
    metrics.append(
        Metric(
            "every row: |F| / (mu_peak F_z), mu_peak at the static load + 5 % for load", 1.0, worst_f, 0.0, "", "max"
        )
    )

    def plot(plt):
        fig, axs = plt.subplots(1, 2, figsize=(12, 4.5))
        for aid, res in traces.items():
            axs[0].plot(res["time_s"], res["vx_mps"], "-", label=f"ABS {'on' if aid else 'off'}")
            axs[1].plot(res["time_s"], res["slip_ratio_front"], "-", label=f"ABS {'on' if aid else 'off'}")
        axs[0].set_ylabel("u [m/s]")
        axs[1].set_ylabel("front slip ratio")
        grid_and_legend(axs, "time [s]", fontsize=7)
        fig.suptitle("Straight-line braking from 100 km/h, brakes that can lock the wheels")
        return fig

    return CheckResult(
        "wheels",
        "Wheels: braking with and without ABS, launch with and without TCS, energy, friction bound",
        "stops integrated with load transfer and with mu from the independent PAC2002 evaluation; energy conservation",
        [
            "straight-line stops from 100 km/h at 1 ms and 10 ms, full pedal, clutch pressed (a file without "
            "[brakes] torques is checked with coefficients of 2.0, which lock the wheels): the references "
            "integrate m D = F_1(F_z1) + F_2(F_z2) + drag with the loads' transfer, F the independent PAC2002 "
            "axle's at kappa = -1 (locked) or its largest |F_x| (ABS). Locked wheels pass their peak while they "
            "spin down (about 0.1 s at the front, 0.25 s at the rear for the E90), which may shorten the stop by "
            "up to 5 %, and the force builds over sigma_kappa; ABS cannot beat the peak (1 % for the tyres' "
            "transient) and must hold it within 5 %; the launch cannot exceed the rear tyre's "
            "peak with load transfer, and TCS is not slower than spinning the tyres nor than the same balance at "
            "the tyre's sliding friction (a 6000 rpm dump through the clutch flares the rear wheels past what the "
            "TCS brake holds, so the tyres slide until the slip is back); "
            "the tyres' elastic deflection may give "
            "back up to F^2 / (2 C / sigma) < 300 J; mu_peak grows by a few % at the lighter loads of a spin."
        ],
        metrics,
        plot,
        [
            "brakes as torques ([brakes] front/rear_torque_max_nm, docs/model.md): the E90's lock its wheels on "
            "dry asphalt at full pedal"
            if torques
            else "this file's brakes (coefficient x F_z) cannot lock the wheels on dry asphalt: the braking runs "
            "use 2.0 F_z",
            "TCS on a clutch-dump launch brakes the driven wheels (pressure rate limited, PI on the measured "
            "slip around the peak slip) while the clutch still slips, and the engine comes down on the clutch, "
            "not into a stall; the engine torque is cut only with the clutch "
            "locked and the brake at full pressure, never below what keeps the engine above idle (docs/model.md).",
        ],
    )
