"""Make the two comma2k19 excerpts the repository ships, from a copy of the dataset's segment
``b0c9d2329ad1606b|2018-08-02--08-34-47/40`` (a 2017 Toyota RAV4, one minute on a highway):

- src/singletrack/data/logs/comma2k19_rav4_2017.csv: the whole minute converted by
  ``singletrack log import comma2k19`` at 50 Hz, each column rounded to its sensor's resolution;
- tests/data/comma2k19_segment/: a few seconds of the segment's own arrays (the CAN frames of
  the messages the importer decodes, the processed CAN signals, the phone IMU and
  the camera's fused pose), for the importer's tests.

Usage: python tools/comma2k19_excerpts.py SEGMENT_DIR
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from singletrack.logs.format import write_log  # noqa: E402
from singletrack.logs.importers import import_log  # noqa: E402
from singletrack.logs.importers.comma2k19 import CAR, _database  # noqa: E402

SHIPPED = ROOT / "src" / "singletrack" / "data" / "logs" / "comma2k19_rav4_2017.csv"
TINY = ROOT / "tests" / "data" / "comma2k19_segment"
RATE_HZ = 50.0
#: The shipped log keeps what the sensors resolve (the DBC scales: 0.01 km/h, 0.1 deg, 0.78 rpm).
DECIMALS = {
    "time_s": 2,
    "throttle_pedal": 3,
    "vx_mps": 4,
    "wheel_speed_front_mps": 4,
    "wheel_speed_rear_mps": 4,
    "ax_mps2": 3,
    "ay_mps2": 3,
    "roll_rate_dps": 3,
    "pitch_rate_dps": 3,
    "yaw_rate_dps": 3,
    "engine_speed_rpm": 2,
    "engine_torque_nm": 3,
    "steering_wheel_angle_deg": 3,
    "road_grade_pct": 2,
    "road_bank_deg": 3,
}
TINY_SECONDS = 4.0
_DECODED = ("STEER_ANGLE_SENSOR", "WHEEL_SPEEDS", "ENGINE_RPM", "GAS_PEDAL", "BRAKE_MODULE", "GEAR_PACKET")
_POSE = ("frame_times", "frame_positions", "frame_velocities", "frame_orientations")
_PROCESSED = ("CAN/speed", "CAN/steering_angle", "CAN/wheel_speed", "IMU/accelerometer", "IMU/gyro")


def _save(path: Path, arr: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:  # a file object: np.save adds no .npy suffix, as in the dataset
        np.save(f, arr, allow_pickle=False)


def shipped_log(segment: Path) -> None:
    table = import_log("comma2k19", segment, RATE_HZ)
    table.meta["segment"] = "b0c9d2329ad1606b|2018-08-02--08-34-47/40"
    write_log(SHIPPED, table, DECIMALS)
    print(f"wrote {SHIPPED} ({SHIPPED.stat().st_size // 1024} kB)")


def tiny_segment(segment: Path) -> None:
    """The TINY_SECONDS window where the steering wheel moves most, so that signs can be checked."""
    log = segment / "processed_log"
    st, sa = np.load(log / "CAN/steering_angle/t"), np.load(log / "CAN/steering_angle/value").ravel()
    starts = np.arange(st[0] + 1.0, st[-1] - TINY_SECONDS - 1.0, 0.5)
    span = [np.ptp(sa[(st >= a) & (st < a + TINY_SECONDS)]) for a in starts]
    a = float(starts[int(np.argmax(span))])
    b = a + TINY_SECONDS
    if TINY.exists():
        shutil.rmtree(TINY)
    raw = {n: np.load(log / "CAN/raw_can" / n) for n in ("t", "address", "data", "src")}
    db = _database(CAR)
    ids = [db.get_message_by_name(n).frame_id for n in _DECODED]
    keep = (raw["t"] >= a) & (raw["t"] < b) & np.isin(raw["address"], ids)
    for n, arr in raw.items():
        _save(TINY / "processed_log/CAN/raw_can" / n, arr[keep])
    for name in _PROCESSED:
        t, v = np.load(log / name / "t"), np.load(log / name / "value")
        sel = (t >= a) & (t < b)
        _save(TINY / "processed_log" / name / "t", t[sel])
        _save(TINY / "processed_log" / name / "value", v[sel])
    pose = segment / "global_pose"
    ft = np.load(pose / "frame_times")
    sel = (ft >= a) & (ft < b)
    for name in _POSE:
        _save(TINY / "global_pose" / name, np.load(pose / name)[sel])
    shutil.copyfile(segment / "LICENSE", TINY / "LICENSE")
    (TINY / "README.md").write_text(
        f"{TINY_SECONDS:g} s (boot clock {a:.3f} … {b:.3f} s) cut from the comma2k19 segment\n"
        "`b0c9d2329ad1606b|2018-08-02--08-34-47/40` (2017 Toyota RAV4) by tools/comma2k19_excerpts.py:\n"
        "the CAN frames of the messages the importer decodes (all buses), the processed CAN signals and\n"
        "the phone's accelerometer and gyro, and the camera's fused pose (times, ECEF positions,\n"
        "velocities and orientations).\n"
        "Licence: MIT, in LICENSE here (copyright 2018 comma.ai).\n",
        encoding="utf-8",
    )
    size = sum(p.stat().st_size for p in TINY.rglob("*") if p.is_file())
    print(f"wrote {TINY} ({size // 1024} kB, window {a:.2f} .. {b:.2f} s)")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    shipped_log(Path(sys.argv[1]))
    tiny_segment(Path(sys.argv[1]))
