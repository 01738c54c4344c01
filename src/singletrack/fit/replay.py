"""The compiled model driven by a log's inputs, compared with what the log measured.

A whole minute simulated open loop drifts (an unmeasured grade, a driver closing the loop),
so the log is replayed in short windows (multiple shooting): each starts from the logged
speed, yaw rate and the gear the engine speed says, and runs the logged steering and pedal
for ``window_s``, the gear held to the one the engine speed says (a manual box with the clutch
engaged: the model's own shift map would choose other gears than the car's), on the logged
road grade where the log has one (as road heights under the front axle). The RMS errors
over the windows measure the model, not the drift.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import Vehicle
from ..scenario import scenario_from_dict
from ..simulation import simulate
from ..validation.theory import Car
from .estimators import closed_throttle
from .segments import MIN_SPEED, Grid, gears_from_log, smooth

RPM = math.pi / 30.0
#: the compared signals: log column -> (label, unit)
SIGNALS = {
    "yaw_rate_dps": ("yaw rate", "deg/s"),
    "ay_mps2": ("a_y", "m/s²"),
    "vx_mps": ("speed", "m/s"),
    "engine_speed_rpm": ("engine speed", "rpm"),
}
WINDOW_S = 10.0
#: engine torque [N m] the car makes with the pedal at 0 in more than CRUISE_SHARE of the log:
#: a cruise control drove, and the pedal the model gets is the one that gives the logged torque
CRUISE_TORQUE, CRUISE_SHARE = 20.0, 0.05


@dataclass
class Corrections:
    """What the fit found about the log's sensors, applied before comparing."""

    steering_offset_deg: float = 0.0
    yaw_rate_bias_dps: float = 0.0
    ay_bias_mps2: float = 0.0
    #: the hand-wheel signal's lag behind the car's motion [s]: the replay reads it this much later
    steering_delay_s: float = 0.0


@dataclass
class Replay:
    """Model outputs on the log's grid (NaN outside the replayed windows) and the windows."""

    t: np.ndarray
    model: dict[str, np.ndarray]
    logged: dict[str, np.ndarray]
    windows: list[tuple[float, float]]
    pedal_from_torque: bool

    def rms(self, name: str, mask: np.ndarray | None = None) -> float:
        e = self.model[name] - self.logged[name]
        ok = np.isfinite(e) if mask is None else np.isfinite(e) & mask
        return float(np.sqrt(np.mean(e[ok] ** 2))) if ok.any() else math.nan


def pedal_from_torque(grid: Grid) -> bool:
    """True when the log's pedal misses the torque the engine made (a cruise control drove)."""
    if not (grid.has("engine_torque_nm") and grid.has("throttle_pedal")):
        return False
    tq, th = grid.get("engine_torque_nm"), grid.get("throttle_pedal")
    ok = np.isfinite(tq) & np.isfinite(th)
    return bool(ok.any() and np.mean((th[ok] == 0) & (tq[ok] > CRUISE_TORQUE)) > CRUISE_SHARE)


def _pedal(grid: Grid, car: Car, invert: bool) -> np.ndarray:
    if invert:
        w = grid.get("engine_speed_rpm") * RPM
        tq = grid.get("engine_torque_nm")
        out = np.full(len(grid.t), np.nan)
        for k in np.flatnonzero(np.isfinite(w) & np.isfinite(tq)):
            tmax, tdrag = car.full_load(w[k]), car.drag(w[k])
            out[k] = min(max((tq[k] + tdrag) / (tmax + tdrag), 0.0), 1.0) if tmax + tdrag > 0 else 0.0
        # a torque estimate near 0 is a closed throttle: the engine drags then, which the estimate leaves out
        out[closed_throttle(grid)] = 0.0
        return out
    if grid.has("throttle_pedal"):
        return np.clip(grid.get("throttle_pedal"), 0.0, 1.0)
    return np.zeros(len(grid.t))


def replay(
    grid: Grid,
    vehicle: Vehicle,
    steering_ratio: float,
    corr: Corrections,
    window_s: float = WINDOW_S,
    dt: float = 0.002,
) -> Replay:
    """Replay every window of ``grid`` where speed and hand wheel are logged, above MIN_SPEED."""
    car = Car.from_vehicle(vehicle)
    n = len(grid.t)
    v, sw = grid.get("vx_mps"), grid.get("steering_wheel_angle_deg")
    if corr.steering_delay_s:
        fin = np.isfinite(sw)
        sw = np.interp(grid.t + corr.steering_delay_s, grid.t[fin], sw[fin], left=np.nan, right=np.nan)
    w = grid.get("engine_speed_rpm") * RPM if grid.has("engine_speed_rpm") else np.full(n, np.nan)
    r = grid.get("yaw_rate_dps") if grid.has("yaw_rate_dps") else np.zeros(n)
    invert = pedal_from_torque(grid)
    pedal = _pedal(grid, car, invert)
    brake = np.clip(grid.get("brake_pedal"), 0, 1) if grid.has("brake_pedal") else np.zeros(n)
    lever = grid.get("automatic_gear") if grid.has("automatic_gear") else np.full(n, 6.0)
    gears = gears_from_log(car, v, w, lever, grid.dt)
    ok = np.isfinite(v) & (v > MIN_SPEED) & np.isfinite(sw) & np.isfinite(pedal)
    # the logged grade as road heights under the front axle (the rear's at 0): tan(grade) = dz / L
    rise = None
    if grid.has("road_grade_pct"):
        rise = grid.get("road_grade_pct") / 100.0 * car.L
        ok &= np.isfinite(rise)
    # and the logged bank as the left tyres' rise over the right ones': tan(bank) = dz / track
    tilt = None
    if grid.has("road_bank_deg"):
        tilt = np.tan(np.radians(grid.get("road_bank_deg")))
        ok &= np.isfinite(tilt)
    tracks = (vehicle.get("body.track_front_m"), vehicle.get("body.track_rear_m"))
    model = {k: np.full(n, np.nan) for k in SIGNALS}
    windows = []
    m_full = int(round(window_s / grid.dt))
    k = 0
    while k + m_full // 2 <= n:
        bad = np.flatnonzero(~ok[k : k + m_full])
        m = int(bad[0]) if bad.size else min(m_full, n - k)  # a window cut short by a gap or the log's end
        if m < m_full // 2:
            k += m + 1
            continue
        sl = slice(k, k + m)
        tt = grid.t[sl] - grid.t[k]
        delta = (sw[sl] - corr.steering_offset_deg) / steering_ratio
        gear = int(gears[k])
        data = {
            "name": "replay",
            "duration_s": float(tt[-1]),
            "inputs": {
                "steer_deg": np.column_stack([tt, delta]).tolist(),
                "throttle_pedal": np.column_stack([tt, pedal[sl]]).tolist(),
                "brake_pedal": np.column_stack([tt, brake[sl]]).tolist(),
                "gear_type_switch": 0,
                "clutch_pedal": 0,
                "manual_gear_stick": np.column_stack([tt, gears[sl]]).tolist(),
            },
            "initial": {
                "vx_mps": float(v[k]),
                "yaw_rate_dps": float(r[k] - corr.yaw_rate_bias_dps) if np.isfinite(r[k]) else 0.0,
                "gear": gear,
            },
        }
        if rise is not None or tilt is not None:
            zf = rise[sl] if rise is not None else np.zeros(m)
            half = [0.5 * tr * (tilt[sl] if tilt is not None else np.zeros(m)) for tr in tracks]
            heights = {"z_fl": zf + half[0], "z_fr": zf - half[0], "z_rl": half[1], "z_rr": -half[1]}
            data["inputs"].update({k: np.column_stack([tt, z]).tolist() for k, z in heights.items()})  # type: ignore[attr-defined]
        res = simulate(scenario_from_dict(data, "<replay>"), vehicle=vehicle, dt=dt)
        for name in SIGNALS:
            model[name][sl] = np.interp(tt, res["time_s"], res[name])
        windows.append((float(grid.t[k]), float(grid.t[k + m - 1])))
        k += m
    logged = {}
    for name in SIGNALS:
        col = grid.get(name) if grid.has(name) else np.full(n, np.nan)
        if name == "yaw_rate_dps":
            col = col - corr.yaw_rate_bias_dps
        elif name == "ay_mps2":
            col = col - corr.ay_bias_mps2
        logged[name] = col
    return Replay(grid.t, model, logged, windows, invert)


#: validate --log: a replay passes when its RMS error in each signal is at most this share
#: of the logged signal's own RMS about its mean (the model explains at least 75 % of its
#: variance over the replayed windows)
VALIDATE_SHARE = 0.5
#: the logged yaw rate and a_y are compared as centred means over this many seconds
SMOOTH_S = 0.5


def check_log_replay(path, vehicle: Vehicle):
    """``singletrack validate --log``: the log's inputs replayed on ``vehicle`` (no sensor
    corrections: a validation takes the log as measured) against its yaw rate, a_y, speed and
    engine speed."""
    from ..logs import read_log
    from ..validation.core import CheckResult, Metric
    from .segments import to_grid

    name = getattr(path, "name", str(path))
    grid = to_grid(read_log(path), name)
    if not (grid.has("vx_mps") and grid.has("steering_wheel_angle_deg")):
        from ..logs.format import LogError

        raise LogError(f"{path}: validate --log needs vx_mps and steering_wheel_angle_deg to replay the log")
    rp = replay(grid, vehicle, vehicle.get("steering.steering_ratio"), Corrections())
    for col in ("yaw_rate_dps", "ay_mps2"):  # an inertial sensor's vibration is not the car's motion
        rp.logged[col] = smooth(rp.logged[col], grid.dt, SMOOTH_S)
    # the model's a_y is v_y' + v r: where the log's own a_y and v r disagree, no model matches both
    own = np.full(len(grid.t), np.nan)
    if grid.has("yaw_rate_dps"):
        v_r = grid.get("vx_mps") * np.radians(grid.get("yaw_rate_dps"))
        own = rp.logged["ay_mps2"] - smooth(v_r, grid.dt, SMOOTH_S)
    metrics = []
    floors = {}
    for col, (label, unit) in SIGNALS.items():
        logged = rp.logged[col]
        ok = np.isfinite(rp.model[col]) & np.isfinite(logged)
        if not ok.any():
            continue
        spread = float(np.std(logged[ok]))
        limit = VALIDATE_SHARE * spread
        if col == "ay_mps2" and np.isfinite(own[ok]).mean() > 0.9:
            gap = own[ok][np.isfinite(own[ok])]
            floors[label] = float(np.std(gap))
            limit = math.hypot(limit, floors[label])
        err = rp.model[col][ok] - logged[ok]
        if col in ("yaw_rate_dps", "ay_mps2"):
            # a constant offset is the sensor's (its mount, its drift), not the car's: shown, not counted
            metrics.append(Metric(f"{label} mean error", 0.0, float(err.mean()), 0.0, unit, "abs", advisory=True))
            err = err - err.mean()
        rms = float(np.sqrt(np.mean(err**2)))
        metrics.append(Metric(f"{label} RMS error", limit, rms, 0.0, unit, "max"))

    def plot(plt):
        fig, axes = plt.subplots(len(SIGNALS), 1, figsize=(9, 2.0 * len(SIGNALS)), sharex=True)
        for ax, (col, (label, unit)) in zip(axes, SIGNALS.items(), strict=True):
            ax.plot(rp.t, rp.logged[col], color="0.6", lw=0.8, label="log")
            ax.plot(rp.t, rp.model[col], color="tab:blue", lw=1.0, label="model")
            ax.set_ylabel(f"{label} [{unit}]")
        axes[0].legend(loc="upper right", fontsize=7)
        axes[-1].set_xlabel("time [s]")
        fig.tight_layout()
        return fig

    return CheckResult(
        key="log_replay",
        title=f"Replay of the log {name}",
        reference=f"the measured drive {name}",
        justification=[
            f"The log's steering, pedal and gear replayed in windows of {WINDOW_S:g} s, each from the logged "
            "speed, yaw rate and gear (docs/fit.md#replay); the log's sensors taken as they are, the yaw rate "
            f"and a_y as {SMOOTH_S:g} s centred means (a sensor's vibration is not the car's motion) and their "
            "errors about their mean (a constant offset is the sensor's bias; it is shown, not counted).",
            f"Each RMS error at most {VALIDATE_SHARE:g} of the logged signal's RMS about its mean: the model "
            "explains at least 75 % of each signal's variance. For a_y that share is added in quadrature to how far "
            "the log's own a_y and v r (its speed times its yaw rate, as means alike) stray from each other about "
            "their mean"
            + (f" ({', '.join(f'{v:.3g} m/s²' for v in floors.values())})" if floors else "")
            + ": the model's a_y is v_y' + v r, so no model can match an a_y that its own log's kinematics do not.",
        ],
        metrics=metrics,
        plot=plot,
        notes=["pedal from the logged engine torque (a cruise control drove)"] if rp.pedal_from_torque else [],
    )
