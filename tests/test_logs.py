"""The log format of measured drives and the comma2k19 importer (docs/reference/logs.md).

The importer is checked on tests/data/comma2k19_segment (4 s cut from a real RAV4 segment)
against what the dataset computed itself (processed_log/CAN/*), against CAN frames decoded
here by hand from the DBC's bit layout, and against physics (a left turn: positive steering,
yaw rate and lateral acceleration, a_y = v r)."""

from __future__ import annotations

import math
import shutil
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from singletrack.cli import main
from singletrack.logs import COLUMNS, EXTRA_COLUMNS, UNITS, LogError, LogTable, read_log, write_log
from singletrack.logs.importers import import_log
from singletrack.params import load_vehicle
from singletrack.scenario import compile_channels, load_scenario
from singletrack.signals import INPUT_NAMES, INTEGER_INPUTS, OUTPUT_NAMES

SEGMENT = Path(__file__).parent / "data" / "comma2k19_segment"
PROCESSED = SEGMENT / "processed_log"


def _table() -> LogTable:
    t = np.array([0.0, 0.01, 0.03, 0.1])
    return LogTable(
        ["time_s", "throttle_pedal", "vx_mps", "steering_wheel_angle_deg", "gear"],
        np.column_stack([t, [0.0, 0.5, math.nan, 1.0], [10.0, 10.1, 10.2, math.nan], [-1.5, 0, 2.25, 3], [3, 3, 4, 4]]),
        {"source": "test"},
    )


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_write_then_read_gives_the_table_back_with_its_nans(tmp_path, suffix):
    table = _table()
    path = write_log(tmp_path / f"drive{suffix}", table)
    back = read_log(path)
    assert back.columns == table.columns
    np.testing.assert_array_equal(back.data, table.data)  # NaN in the same places, values bit for bit
    if suffix == ".parquet":
        assert back.meta == {"source": "test"}


def test_units_follow_the_signal_names():
    assert UNITS["time_s"] == "s" and UNITS["vx_mps"] == "m/s" and UNITS["ay_mps2"] == "m/s²"
    assert UNITS["yaw_rate_dps"] == "deg/s" and UNITS["engine_speed_rpm"] == "rpm"
    assert UNITS["steering_wheel_angle_deg"] == "deg" and UNITS["road_grade_pct"] == "%"
    assert UNITS["throttle_pedal"] == "–" and UNITS["z_fl"] == "m" and UNITS["engine_torque_nm"] == "N·m"
    assert set(INPUT_NAMES) | set(OUTPUT_NAMES) <= set(COLUMNS)


def test_a_run_csv_joined_with_its_scenario_inputs_is_a_valid_log(tmp_path):
    assert main(["run", "test1", "--duration", "0.5", "--out", str(tmp_path), "--quiet"]) == 0
    run = read_log(tmp_path / "test1.csv")
    assert run.columns == list(OUTPUT_NAMES) and len(run) == 501
    t = run.column("time_s")
    ch = compile_channels(load_scenario("test1"), load_vehicle("bmw_e90_320i"))
    inputs = []
    for c, name in enumerate(INPUT_NAMES):
        times, values = ch.times[ch.offsets[c] : ch.offsets[c + 1]], ch.values[ch.offsets[c] : ch.offsets[c + 1]]
        if name in INTEGER_INPUTS:
            inputs.append(values[np.clip(np.searchsorted(times, t, side="right") - 1, 0, None)])
        else:
            inputs.append(np.interp(t, times, values))
    joined = LogTable(
        run.columns[:1] + list(INPUT_NAMES) + run.columns[1:], np.column_stack([t, *inputs, run.data[:, 1:]])
    )
    back = read_log(write_log(tmp_path / "joined.parquet", joined))
    assert back.columns[:4] == ["time_s", "contact_key", "reset_button", "steering_wheel"]
    np.testing.assert_array_equal(back.data, joined.data)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("time_s,vx_mps,speed_kmh\n0,1,2\n1,2,3\n", "bad.csv: unknown column 'speed_kmh'"),
        ("vx_mps,time_s\n1,0\n2,1\n", "bad.csv: the first column must be 'time_s', not 'vx_mps'"),
        ("time_s,vx_mps\n0,1\n0.5,2\n0.5,3\n", "bad.csv: column 'time_s' row 3: 0.5 after 0.5; time must increase"),
        ("time_s,vx_mps\n0,1\n1,fast\n", "bad.csv: column 'vx_mps' row 2: 'fast' is not a number"),
        ("time_s,throttle_pedal\n0,0.5\n1,1.5\n", "bad.csv: column 'throttle_pedal' row 2: 1.5 outside [0, 1]"),
        ("time_s,vx_mps\n0,1\nnan,2\n", "bad.csv: column 'time_s' row 2: nan; time must be a finite number"),
        ("time_s,vx_mps\n0,1\n1,inf\n", "bad.csv: column 'vx_mps' row 2: inf; use NaN for a missing sample"),
        ("time_s,vx_mps,vx_mps\n0,1,1\n1,2,2\n", "bad.csv: column 'vx_mps' appears twice"),
        ("time_s,vx_mps\n0,1\n1\n", "bad.csv: row 2 has 1 values for 2 columns"),
    ],
)
def test_a_bad_log_is_one_line_naming_file_column_and_row(tmp_path, text, expected):
    path = tmp_path / "bad.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(LogError) as info:
        read_log(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(tmp_path / "bad.csv")[: -len("bad.csv")])
    assert expected in message


def test_a_parquet_column_of_text_is_one_line_naming_it(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = tmp_path / "words.parquet"
    pq.write_table(pa.table({"time_s": [0.0, 1.0], "vx_mps": ["slow", "fast"]}), path)
    with pytest.raises(LogError, match=r"words.parquet: column 'vx_mps' is string, not numbers"):
        read_log(path)


def test_nan_and_empty_fields_are_missing_samples(tmp_path):
    path = tmp_path / "gaps.csv"
    path.write_text("\ufefftime_s,vx_mps,yaw_rate_dps\n0,1,\n0.5,nan,2\n2,3,NaN\n", encoding="utf-8")
    table = read_log(path)
    np.testing.assert_array_equal(table.data, [[0, 1, np.nan], [0.5, np.nan, 2], [2, 3, np.nan]])


# --- the comma2k19 importer on the shipped 4 s segment ---------------------------------------


@pytest.fixture(scope="module")
def imported() -> dict[str, np.ndarray]:
    table = import_log("comma2k19", SEGMENT, 100.0)
    assert table.meta["car"] == "toyota_rav4_2017" and table.meta["frames_not_decoded"] == {}
    return {c: table.column(c) for c in table.columns}


def _arr(name: str) -> tuple[np.ndarray, np.ndarray]:
    return np.load(PROCESSED / name / "t"), np.load(PROCESSED / name / "value")


def _boot_time(log: dict[str, np.ndarray]) -> np.ndarray:
    return log["time_s"] + float(np.load(PROCESSED / "CAN" / "raw_can" / "t").min())


def _inside(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    return (t >= times[0]) & (t <= times[-1])


def test_importer_writes_the_expected_columns_on_a_uniform_grid(imported):
    assert list(imported) == [
        "time_s",
        "throttle_pedal",
        "gear_type_switch",
        "automatic_gear",
        "vx_mps",
        "ax_mps2",
        "ay_mps2",
        "roll_rate_dps",
        "pitch_rate_dps",
        "yaw_rate_dps",
        "engine_speed_rpm",
        "engine_torque_nm",
        "steering_wheel_angle_deg",
        "road_grade_pct",
        "road_bank_deg",
        "wheel_speed_front_mps",
        "wheel_speed_rear_mps",
        "brake_pressed",
    ]
    t = imported["time_s"]
    assert t[0] == 0 and 3.9 < t[-1] <= 4.0
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-12)


def test_speed_and_wheel_speeds_equal_the_datasets_processed_arrays(imported):
    """The dataset's processed speed is the mean of its four wheel speeds (FL, FR, RL, RR, m/s)."""
    t = _boot_time(imported)
    st, speed = _arr("CAN/speed")
    wt, wheels = _arr("CAN/wheel_speed")
    ok = _inside(t, st)
    assert ok.sum() > 380
    np.testing.assert_allclose(imported["vx_mps"][ok], np.interp(t[ok], st, speed[:, 0]), rtol=0, atol=1e-9)
    front = np.interp(t[ok], wt, wheels[:, :2].mean(axis=1))
    rear = np.interp(t[ok], wt, wheels[:, 2:].mean(axis=1))
    np.testing.assert_allclose(imported["wheel_speed_front_mps"][ok], front, rtol=0, atol=1e-9)
    np.testing.assert_allclose(imported["wheel_speed_rear_mps"][ok], rear, rtol=0, atol=1e-9)
    assert np.all(np.isnan(imported["vx_mps"][t < st[0]]))  # before the first frame: missing, not made up
    assert 8 < np.nanmin(imported["vx_mps"]) and np.nanmax(imported["vx_mps"]) < 20


def test_steering_angle_equals_the_datasets_processed_array(imported):
    t = _boot_time(imported)
    st, angle = _arr("CAN/steering_angle")
    ok = _inside(t, st)
    np.testing.assert_allclose(imported["steering_wheel_angle_deg"][ok], np.interp(t[ok], st, angle.ravel()), atol=1e-9)
    assert np.nanmax(np.abs(imported["steering_wheel_angle_deg"])) > 3  # the window turns the wheel


def test_engine_speed_equals_the_frames_decoded_by_hand(imported):
    """ENGINE_RPM (0x1c4): bytes 0-1, big endian, signed, 0.78125 rpm per bit."""
    raw = {n: np.load(PROCESSED / "CAN" / "raw_can" / n) for n in ("t", "address", "src", "data")}
    rows = (raw["address"] == 0x1C4) & (raw["src"] == 0)
    frames = np.frombuffer(raw["data"].tobytes(), dtype=np.uint8).reshape(-1, 8)[rows]
    rpm = (frames[:, 0].astype(np.int16) << 8 | frames[:, 1]).astype(np.int16) * 0.78125
    t = _boot_time(imported)
    ok = _inside(t, raw["t"][rows])
    np.testing.assert_allclose(imported["engine_speed_rpm"][ok], np.interp(t[ok], raw["t"][rows], rpm), atol=1e-9)
    assert 900 < np.nanmin(imported["engine_speed_rpm"]) and np.nanmax(imported["engine_speed_rpm"]) < 3000


def test_imu_axes_become_the_models_x_forward_y_left_z_up(tmp_path):
    """Without a pose the accelerometer is taken as it is, in the model's axes."""
    folder = tmp_path / "seg"
    shutil.copytree(SEGMENT / "processed_log", folder / "processed_log")
    table = import_log("comma2k19", folder, 100.0)
    bare = {c: table.column(c) for c in table.columns}
    t = _boot_time(bare)
    gt, gyro = _arr("IMU/gyro")
    at, acc = _arr("IMU/accelerometer")
    ok, oka = _inside(t, gt), _inside(t, at)
    np.testing.assert_allclose(bare["yaw_rate_dps"][ok], -np.degrees(np.interp(t[ok], gt, gyro[:, 2])), atol=1e-9)
    np.testing.assert_allclose(bare["ay_mps2"][oka], -np.interp(t[oka], at, acc[:, 1]), atol=1e-9)
    np.testing.assert_allclose(bare["ax_mps2"][oka], np.interp(t[oka], at, acc[:, 0]), atol=1e-9)


def test_the_poses_tilt_takes_gravity_out_of_the_accelerometer(imported):
    """With the pose the phone's a_x follows the wheel speeds' dv/dt and its a_y follows v r
    (a car that does not slide) far better than the raw specific force does, whose share of g
    through the grade (about 4 % here) and the mount's tilt is gone."""
    t = _boot_time(imported)
    at, acc = _arr("IMU/accelerometer")
    raw_x, raw_y = np.interp(t, at, acc[:, 0]), -np.interp(t, at, acc[:, 1])

    def smooth(x):
        return np.convolve(x, np.ones(51) / 51, mode="valid")

    ok = np.all([np.isfinite(imported[n]) for n in ("vx_mps", "ax_mps2", "ay_mps2", "yaw_rate_dps")], axis=0)
    ok &= _inside(t, at)
    v = smooth(imported["vx_mps"][ok])
    vdot = np.gradient(v, 0.01)
    v_r = smooth(imported["vx_mps"][ok] * np.radians(imported["yaw_rate_dps"][ok]))

    def rms(x):
        return float(np.sqrt(np.mean(x[5:-5] ** 2)))

    assert rms(smooth(imported["ax_mps2"][ok]) - vdot) < 0.5 * rms(smooth(raw_x[ok]) - vdot)
    assert rms(smooth(imported["ay_mps2"][ok]) - v_r) < rms(smooth(raw_y[ok]) - v_r)


def test_a_left_turn_is_positive_in_steering_yaw_rate_and_lateral_acceleration(imported):
    """Independent of the axis mapping: CAN steering (+ left) and the IMU must agree, and
    a_y = v r holds for the smoothed signals of a car that does not slide."""
    names = ("vx_mps", "steering_wheel_angle_deg", "yaw_rate_dps", "ay_mps2")
    ok = np.all([~np.isnan(imported[n]) for n in names], axis=0)
    assert ok.sum() > 380

    def smooth(x):
        return np.convolve(x[ok], np.ones(50) / 50, mode="valid")

    steer, yaw = smooth(imported["steering_wheel_angle_deg"]), smooth(imported["yaw_rate_dps"])
    v_r = smooth(imported["vx_mps"] * np.radians(imported["yaw_rate_dps"]))
    assert np.corrcoef(steer, yaw)[0, 1] > 0.8
    assert np.corrcoef(smooth(imported["ay_mps2"]), v_r)[0, 1] > 0.8


def test_pedal_and_gear_are_in_the_models_units(imported):
    throttle = imported["throttle_pedal"][~np.isnan(imported["throttle_pedal"])]
    assert throttle.size > 100 and np.all((throttle >= 0) & (throttle <= 1))
    gear = imported["automatic_gear"]
    assert set(gear[~np.isnan(gear)]) == {6.0}  # the lever in D: all six gears
    assert np.all(np.isnan(gear[imported["time_s"] < 0.3]))  # the 1 Hz GEAR_PACKET had not come yet


def test_cli_import_writes_a_log_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "rav4.parquet"
    assert main(["log", "import", "comma2k19", str(SEGMENT), "--out", str(out), "--rate", "50"]) == 0
    table = read_log(out)
    assert len(table) == 200 and table.meta["rate_hz"] == 50.0
    capsys.readouterr()
    assert main(["log", "import", "comma2k19", str(SEGMENT), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists; add --force" in err
    assert main(["log", "import", "comma2k19", str(SEGMENT), "--out", str(out), "--force"]) == 0


@pytest.mark.parametrize("case", ["missing", "empty", "no_raw_can_data"])
def test_a_folder_that_is_not_a_segment_is_exit_2_and_one_line(tmp_path, capsys, case):
    folder = tmp_path / "seg"
    if case != "missing":
        folder.mkdir()
    if case == "no_raw_can_data":
        shutil.copytree(SEGMENT / "processed_log", folder / "processed_log")
        (folder / "processed_log" / "CAN" / "raw_can" / "data").unlink()
    assert main(["log", "import", "comma2k19", str(folder), "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("singletrack: error: ")
    if case == "missing":
        assert "no such folder" in err
    else:
        missing = "data" if case == "no_raw_can_data" else "t"
        assert f"not a comma2k19 segment (no processed_log/CAN/raw_can/{missing})" in err
    assert not (tmp_path / "x.csv").exists()


def test_road_grade_is_the_poses_climb_over_its_ground_distance(imported):
    """The grade from the camera pose's velocities (the importer) against its positions: the
    height gained over the ground covered in the excerpt, up along the ellipsoid's normal
    (x / a^2, y / a^2, z / b^2), a reference the importer does not use."""
    pose = SEGMENT / "global_pose"
    pos = np.load(pose / "frame_positions")
    a, b = 6378137.0, 6356752.314245
    n = pos.mean(axis=0) / np.array([a * a, a * a, b * b])
    n /= np.linalg.norm(n)
    step = np.diff(pos, axis=0)
    climb = step @ n
    ground = np.sqrt(np.einsum("ij,ij->i", step, step) - climb**2).sum()
    want = 100.0 * climb.sum() / ground
    grade = imported["road_grade_pct"]
    assert np.isfinite(grade).mean() > 0.9
    assert -5.0 < want < -1.0  # the excerpt runs downhill
    assert np.nanmean(grade) == pytest.approx(want, abs=0.3)


def test_a_segment_without_a_pose_has_no_grade_column(tmp_path):
    folder = tmp_path / "seg"
    shutil.copytree(SEGMENT / "processed_log", folder / "processed_log")
    assert "road_grade_pct" not in import_log("comma2k19", folder, 100.0).columns


def test_a_cut_array_file_is_one_line_naming_it(tmp_path):
    folder = tmp_path / "seg"
    shutil.copytree(SEGMENT / "processed_log", folder / "processed_log")
    (folder / "processed_log" / "CAN" / "raw_can" / "src").write_bytes(b"")
    with pytest.raises(LogError, match=r"raw_can/src: not a numpy array file"):
        import_log("comma2k19", folder)


def test_a_gap_in_the_frames_is_missing_samples_not_a_straight_line(tmp_path):
    """Wheel-speed frames dropped for 0.5 s (the bus at 82 Hz, the gap limit 5 intervals)."""
    folder = tmp_path / "seg"
    shutil.copytree(SEGMENT / "processed_log", folder / "processed_log")
    base = folder / "processed_log" / "CAN" / "raw_can"
    raw = {n: np.load(base / n) for n in ("t", "address", "data", "src")}
    t0 = float(raw["t"].min())
    cut = (raw["address"] == 0xAA) & (raw["t"] > t0 + 1.5) & (raw["t"] < t0 + 2.0)
    assert cut.sum() > 30
    for name, arr in raw.items():
        with open(base / name, "wb") as f:
            np.save(f, arr[~cut])
    log = import_log("comma2k19", folder, 100.0)
    t, vx, steer = log.column("time_s"), log.column("vx_mps"), log.column("steering_wheel_angle_deg")
    assert np.all(np.isnan(vx[(t > 1.52) & (t < 1.98)]))
    assert np.all(np.isfinite(vx[(t > 0.1) & (t < 1.49)])) and np.all(np.isfinite(vx[(t > 2.01) & (t < 3.9)]))
    assert np.all(np.isfinite(steer[(t > 0.1) & (t < 3.9)]))  # the other signals are untouched


def test_a_segment_of_another_car_is_named_as_such(tmp_path):
    folder = tmp_path / "seg"
    shutil.copytree(SEGMENT / "processed_log", folder / "processed_log")
    address = folder / "processed_log" / "CAN" / "raw_can" / "address"
    elsewhere = np.full_like(np.load(address), 0x7FF)
    with open(address, "wb") as f:
        np.save(f, elsewhere)
    with pytest.raises(LogError, match=r"no STEER_ANGLE_SENSOR frames \(0x25\) on bus 0.*toyota_rav4_2017"):
        import_log("comma2k19", folder)


def test_missing_decoder_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "cantools", None)  # import cantools raises ImportError
    with pytest.raises(LogError, match=r"needs opendbc and cantools .*pip install 'singletrack\[logs\]'"):
        import_log("comma2k19", SEGMENT)


def test_unknown_source_and_bad_rate_are_refused(tmp_path, capsys):
    with pytest.raises(LogError, match="unknown source"):
        import_log("nuscenes", SEGMENT)
    with pytest.raises(LogError, match="--rate"):
        import_log("comma2k19", SEGMENT, 0.0)
    with pytest.raises(SystemExit) as info:
        main(["log", "import", "comma2k19", str(SEGMENT), "--out", str(tmp_path / "x.csv"), "--rate", "-5"])
    assert info.value.code == 2


# --- the shipped RAV4 minute -----------------------------------------------------------------


def test_the_shipped_rav4_log_covers_the_minute_with_its_licence():
    folder = resources.files("singletrack") / "data" / "logs"
    with resources.as_file(folder / "comma2k19_rav4_2017.csv") as path:
        assert path.stat().st_size < 400_000
        log = read_log(path)
    t, vx = log.column("time_s"), log.column("vx_mps")
    assert 59.5 < t[-1] - t[0] < 60.5
    np.testing.assert_allclose(np.diff(t), 0.02, atol=1e-9)
    assert np.isnan(vx).sum() <= 2 and 7.9 <= np.nanmin(vx) < 9 and 19 < np.nanmax(vx) <= 20
    for name in ("steering_wheel_angle_deg", "yaw_rate_dps", "ay_mps2", "ax_mps2", "engine_speed_rpm"):
        assert np.isfinite(log.column(name)).mean() > 0.99, name
    licence = (folder / "LICENSE-comma2k19").read_text(encoding="utf-8")
    assert licence.startswith("MIT License") and "comma.ai" in licence
    provenance = (folder / "README.md").read_text(encoding="utf-8")
    assert "b0c9d2329ad1606b|2018-08-02--08-34-47/40" in provenance and "arXiv:1812.05752" in provenance


def test_the_reference_page_names_every_extra_column_and_is_in_the_nav():
    root = Path(__file__).resolve().parents[1]
    page = (root / "docs" / "reference" / "logs.md").read_text(encoding="utf-8")
    for name, (unit, _) in EXTRA_COLUMNS.items():
        assert f"| `{name}` | {unit} |" in page, name
    assert "reference/logs.md" in (root / "mkdocs.yml").read_text(encoding="utf-8")


def test_the_selector_lever_maps_to_automatic_gear():
    """GEAR_PACKET.GEAR's DBC choices: 0 D, 1 S, 8 N, 16 R, 32 P; an unknown value is missing."""
    from singletrack.logs.importers.comma2k19 import _selector

    lever = np.array([0, 1, 1, 1, 8, 16, 32, 99])
    sport_on = np.array([0, 0, 1, 1, 0, 0, 0, 0])
    sport_gear = np.array([0, 0, 3, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(_selector(lever, sport_on, sport_gear), [6, 6, 3, 6, 0, -1, 0, np.nan])
