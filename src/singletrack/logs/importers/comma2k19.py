"""comma2k19 segments (Schafer et al., "A Commute in Data: The comma2k19 Dataset",
arXiv:1812.05752): one minute of a car's CAN bus and a phone's IMU, as numpy arrays in
``processed_log/``.

The raw CAN frames (``processed_log/CAN/raw_can``) are decoded with opendbc's DBC of the car
through cantools (both imported only here: ``pip install singletrack[logs]``); the phone IMU
arrays are taken as they are; the road grade comes from the segment's fused camera pose
(``global_pose/``) where the segment has one. Every signal is put on one time base (0 at the
segment's first CAN frame), resampled to a uniform rate and converted to the log format's
names and units (docs/reference/logs.md lists each mapping).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...signals import RAD_TO_DEG
from ..format import COLUMNS, LogError, LogTable, check_log

#: The car -> opendbc's generated DBC that describes its powertrain bus (opendbc 0.3.1 maps the
#: 2017 RAV4 to it). The dataset's other car is not decoded yet.
CARS = {"toyota_rav4_2017": "toyota_new_mc_pt_generated"}
CAR = "toyota_rav4_2017"
#: The car's own powertrain bus in ``raw_can/src``; 128 and up are the frames the panda sent.
MAIN_BUS = 0
KMH = 1.0 / 3.6
#: A signal is NaN where its samples are further apart than this many of its median intervals.
GAP_FACTOR = 5.0

_RAW_CAN = ("t", "address", "data", "src")
#: The selector lever (GEAR_PACKET.GEAR's DBC choices) -> automatic_gear: D uses all 6 gears.
_SELECTOR = {0: 6.0, 8: 0.0, 16: -1.0, 32: 0.0}  # D, N, R, P; S (1) takes SPORT_GEAR
_NEEDED = ("STEER_ANGLE_SENSOR", "WHEEL_SPEEDS")


@dataclass(frozen=True)
class _Series:
    t: np.ndarray
    value: np.ndarray
    hold: bool  # a discrete signal: held from sample to sample, never interpolated


def _load(path: Path) -> np.ndarray:
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise LogError(f"{path}: not a numpy array file ({reason})") from None


def _segment_arrays(folder: Path) -> dict[str, np.ndarray]:
    if not folder.is_dir():
        raise LogError(f"{folder}: no such folder")
    base = folder / "processed_log" / "CAN" / "raw_can"
    for name in _RAW_CAN:
        if not (base / name).is_file():
            raise LogError(
                f"{folder}: not a comma2k19 segment (no processed_log/CAN/raw_can/{name}); "
                "give the segment folder that holds processed_log/"
            )
    raw = {name: _load(base / name) for name in _RAW_CAN}
    n = raw["t"].shape[0]
    for name, arr in raw.items():
        if arr.shape[0] != n:
            raise LogError(f"{base / name}: {arr.shape[0]} frames, but raw_can/t has {n}")
    if raw["data"].dtype.kind != "S":
        raise LogError(f"{base / 'data'}: dtype {raw['data'].dtype}, expected fixed-width bytes (S8)")
    return raw


def _database(car: str):
    try:
        import cantools
        import opendbc
    except ImportError as exc:
        raise LogError(
            f"log import comma2k19 needs opendbc and cantools ({exc.name} is not installed): "
            "pip install 'singletrack[logs]'"
        ) from None
    text = opendbc.get_generated_dbcs()[CARS[car]]
    return cantools.database.load_string(text, database_format="dbc", strict=False)


def _decode(raw: dict[str, np.ndarray], db, name: str) -> tuple[np.ndarray, dict[str, np.ndarray], int]:
    """(times, signal -> values, frames that did not decode) of message ``name`` on the main bus."""
    msg = db.get_message_by_name(name)
    rows = np.flatnonzero((raw["address"] == msg.frame_id) & (raw["src"] == MAIN_BUS))
    width = raw["data"].dtype.itemsize
    # numpy's fixed-width bytes drop trailing zero bytes on access; the buffer keeps them
    frames = np.frombuffer(np.ascontiguousarray(raw["data"]).tobytes(), dtype=np.uint8).reshape(-1, width)
    if width < msg.length:
        frames = np.pad(frames, ((0, 0), (0, msg.length - width)))
    times: list[float] = []
    values: dict[str, list[float]] = {s.name: [] for s in msg.signals}
    bad = 0
    for k in rows:
        try:
            decoded = msg.decode(frames[k, : msg.length].tobytes(), decode_choices=False)
        except Exception:  # cantools raises several kinds for a short or corrupt frame
            bad += 1
            continue
        times.append(float(raw["t"][k]))
        for key in values:
            values[key].append(float(decoded[key]))
    return np.asarray(times), {k: np.asarray(v) for k, v in values.items()}, bad


def _imu(folder: Path, name: str) -> tuple[np.ndarray, np.ndarray] | None:
    base = folder / "processed_log" / "IMU" / name
    if not ((base / "t").is_file() and (base / "value").is_file()):
        return None
    t, value = _load(base / "t"), _load(base / "value")
    if value.ndim != 2 or value.shape != (t.shape[0], 3):
        raise LogError(f"{base / 'value'}: shape {value.shape}, expected ({t.shape[0]}, 3)")
    return t, value


#: WGS84 ellipsoid: semi-major axis [m] and first eccentricity squared
_WGS84_A, _WGS84_E2 = 6378137.0, 6.69437999014e-3
#: below this speed [m/s] the pose's direction of travel, and so the grade, is noise
_GRADE_MIN_SPEED = 2.0


def _up(ecef: np.ndarray) -> np.ndarray:
    """The local vertical (the ellipsoid's normal, unit vectors) at ECEF positions [m]: the
    geodetic latitude by Bowring's one-step formula, good to far below a grade's resolution."""
    x, y, z = ecef[:, 0], ecef[:, 1], ecef[:, 2]
    p = np.hypot(x, y)
    b = _WGS84_A * math.sqrt(1.0 - _WGS84_E2)
    ep2 = _WGS84_E2 / (1.0 - _WGS84_E2)
    th = np.arctan2(z * _WGS84_A, p * b)
    lat = np.arctan2(z + ep2 * b * np.sin(th) ** 3, p - _WGS84_E2 * _WGS84_A * np.cos(th) ** 3)
    lon = np.arctan2(y, x)
    return np.column_stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])


def _grade(folder: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """(times, road grade in %) from the segment's fused camera pose (``global_pose/``: ECEF
    positions and velocities per video frame, GNSS-anchored): the climb rate over the speed
    along the ground, NaN below _GRADE_MIN_SPEED. None when the segment has no pose."""
    base = folder / "global_pose"
    names = ("frame_times", "frame_positions", "frame_velocities")
    if not all((base / n).is_file() for n in names):
        return None
    t, pos, vel = (_load(base / n) for n in names)
    for name, arr in (("frame_positions", pos), ("frame_velocities", vel)):
        if arr.ndim != 2 or arr.shape != (t.shape[0], 3):
            raise LogError(f"{base / name}: shape {arr.shape}, expected ({t.shape[0]}, 3)")
    climb = np.einsum("ij,ij->i", vel, _up(pos))
    ground = np.sqrt(np.maximum(np.einsum("ij,ij->i", vel, vel) - climb**2, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        grade = np.where(ground > _GRADE_MIN_SPEED, 100.0 * climb / ground, np.nan)
    return t, grade


#: standard gravity [m/s^2]: what the phone's accelerometer feels of the earth through its tilt
_G = 9.80665


def _gravity(folder: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(times, g along the device's forward axis, g along its right axis) [m/s^2] from the
    fused camera pose's orientation (quaternions w, x, y, z turning the device's [forward,
    right, down] axes into ECEF), the device being the phone whose IMU the segment holds:
    g times the up component of each axis. None without a pose."""
    base = folder / "global_pose"
    names = ("frame_times", "frame_positions", "frame_orientations")
    if not all((base / n).is_file() for n in names):
        return None
    t, pos, quat = (_load(base / n) for n in names)
    if quat.ndim != 2 or quat.shape != (t.shape[0], 4):
        raise LogError(f"{base / 'frame_orientations'}: shape {quat.shape}, expected ({t.shape[0]}, 4)")
    w, x, y, z = (quat / np.linalg.norm(quat, axis=1, keepdims=True)).T
    forward = np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w)])
    right = np.column_stack([2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w)])
    up = _up(pos)
    return t, _G * np.einsum("ij,ij->i", forward, up), _G * np.einsum("ij,ij->i", right, up)


def _resample(series: _Series, grid: np.ndarray) -> np.ndarray:
    """``series`` at the times ``grid``: linear (or held) between samples, NaN before the first,
    after the last and inside a gap of more than GAP_FACTOR median intervals."""
    t, v = series.t, series.value
    out = np.full(grid.shape, np.nan)
    if t.size == 0:
        return out
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    if t.size == 1:
        out[np.isclose(grid, t[0])] = v[0]
        return out
    limit = GAP_FACTOR * float(np.median(np.diff(t)))
    k = np.searchsorted(t, grid, side="right") - 1  # the sample at or before each grid time
    inside = (k >= 0) & (grid <= t[-1] + (limit if series.hold else 0.0))
    kk = np.clip(k, 0, t.size - 1)
    nxt = np.clip(kk + 1, 0, t.size - 1)
    if series.hold:
        gap = (grid - t[kk]) > limit
        out[inside & ~gap] = v[kk][inside & ~gap]
        return out
    gap = (t[nxt] - t[kk]) > limit
    ok = inside & ~gap
    out[ok] = np.interp(grid[ok], t, v)
    return out


def _selector(gear: np.ndarray, sport_on: np.ndarray, sport_gear: np.ndarray) -> np.ndarray:
    out = np.array([_SELECTOR.get(int(g), math.nan) for g in gear])
    out[gear == 1] = 6.0
    sport = (gear == 1) & (sport_on == 1) & (sport_gear >= 1) & (sport_gear <= 6)
    out[sport] = sport_gear[sport]
    return out


def import_segment(folder: Path, rate_hz: float, car: str = CAR) -> LogTable:
    """The log of one comma2k19 segment ``folder`` (the one holding ``processed_log/``)."""
    folder = Path(folder)
    raw = _segment_arrays(folder)
    db = _database(car)
    msgs = {}
    bad: dict[str, int] = {}
    for name in (*_NEEDED, "ENGINE_RPM", "GAS_PEDAL", "BRAKE_MODULE", "GEAR_PACKET"):
        t, values, n_bad = _decode(raw, db, name)
        msgs[name] = (t, values)
        if n_bad:
            bad[name] = n_bad
    for name in _NEEDED:
        if msgs[name][0].size == 0:
            raise LogError(
                f"{folder}: no {name} frames (0x{db.get_message_by_name(name).frame_id:x}) on bus {MAIN_BUS}; "
                f"the importer decodes only these cars: {', '.join(CARS)}"
            )

    series: dict[str, _Series] = {}
    t, v = msgs["STEER_ANGLE_SENSOR"]
    series["steering_wheel_angle_deg"] = _Series(t, v["STEER_ANGLE"] + v["STEER_FRACTION"], False)
    t, v = msgs["WHEEL_SPEEDS"]
    front = 0.5 * (v["WHEEL_SPEED_FL"] + v["WHEEL_SPEED_FR"]) * KMH
    rear = 0.5 * (v["WHEEL_SPEED_RL"] + v["WHEEL_SPEED_RR"]) * KMH
    series["vx_mps"] = _Series(t, 0.5 * (front + rear), False)
    series["wheel_speed_front_mps"] = _Series(t, front, False)
    series["wheel_speed_rear_mps"] = _Series(t, rear, False)
    t, v = msgs["ENGINE_RPM"]
    if t.size:
        series["engine_speed_rpm"] = _Series(t, v["RPM"], False)
    t, v = msgs["GAS_PEDAL"]
    if t.size:
        series["throttle_pedal"] = _Series(t, v["GAS_PEDAL"] / 100.0, False)
        series["engine_torque_nm"] = _Series(t, v["ETQREAL"], False)
    t, v = msgs["BRAKE_MODULE"]
    if t.size:
        series["brake_pressed"] = _Series(t, v["BRAKE_PRESSED"], True)
    t, v = msgs["GEAR_PACKET"]
    if t.size:
        series["gear_type_switch"] = _Series(t, np.ones_like(t), True)
        series["automatic_gear"] = _Series(t, _selector(v["GEAR"], v["SPORT_GEAR_ON"], v["SPORT_GEAR"]), True)

    # the phone's axes are [forward, right, down]; the model's are x forward, y left, z up
    acc = _imu(folder, "accelerometer")
    if acc is not None:
        fx, fy = acc[1][:, 0], acc[1][:, 1]
        # an accelerometer feels the earth's pull through its tilt (the road's grade and bank,
        # the body's pitch and roll, the mount): taken out where the pose gives the tilt
        grav = _gravity(folder)
        if grav is not None:
            gt, gx, gy = grav
            fx = fx - np.interp(acc[0], gt, gx, left=np.nan, right=np.nan)
            fy = fy - np.interp(acc[0], gt, gy, left=np.nan, right=np.nan)
        series["ax_mps2"] = _Series(acc[0], fx, False)
        series["ay_mps2"] = _Series(acc[0], -fy, False)
    gyro = _imu(folder, "gyro")
    if gyro is not None:
        series["roll_rate_dps"] = _Series(gyro[0], gyro[1][:, 0] * RAD_TO_DEG, False)
        series["pitch_rate_dps"] = _Series(gyro[0], -gyro[1][:, 1] * RAD_TO_DEG, False)
        series["yaw_rate_dps"] = _Series(gyro[0], -gyro[1][:, 2] * RAD_TO_DEG, False)

    grade = _grade(folder)
    if grade is not None:
        series["road_grade_pct"] = _Series(grade[0], grade[1], False)
    tilt = _gravity(folder)
    if tilt is not None:
        # the camera's roll, right side down +, about its mean: the mount's own roll and the
        # road's mean crossfall, which the pose cannot tell apart, are left out
        roll = -np.degrees(np.arcsin(np.clip(tilt[2] / _G, -1.0, 1.0)))
        series["road_bank_deg"] = _Series(tilt[0], roll - float(np.mean(roll)), False)

    t0 = float(np.min(raw["t"]))
    t_end = max(float(np.max(s.t)) for s in series.values() if s.t.size)
    grid = np.arange(int(math.floor((t_end - t0) * rate_hz + 1e-9)) + 1) / rate_hz
    columns = ["time_s"] + [c for c in COLUMNS if c in series]
    data = np.column_stack([grid] + [_resample(series[c], grid + t0) for c in columns[1:]])
    meta = {
        "source": "comma2k19",
        "segment": folder.resolve().name,
        "car": car,
        "dbc": CARS[car],
        "t0_boot_s": t0,
        "rate_hz": rate_hz,
        "frames_not_decoded": bad,
    }
    return check_log(LogTable(columns, data, meta), str(folder))
