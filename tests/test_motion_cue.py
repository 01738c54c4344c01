"""``singletrack cue`` end to end (test3, a full-brake stop from 100 km/h, a server
log in CSV and Parquet), the head lever arm by hand, and determinism."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import singletrack
import singletrack.files
from extras_helpers import need
from singletrack.cli import main
from singletrack.errors import ParameterError
from singletrack.motion.commands import cue_drive
from singletrack.motion.cue import CUE_COLUMNS, E90_HEAD_POSITION_M, Cue, CueSettings, head_position
from singletrack.params import load_vehicle
from singletrack.signals import N_INPUTS, OUTPUT_NAMES

BRAKE_100 = """
name = "brake_100"
duration_s = 20.0
[initial]
vx_mps = 27.77777777777778
[inputs]
brake_pedal = [[0, 0], [1, 0], [1.05, 1]]
"""
C = {n: i for i, n in enumerate(CUE_COLUMNS)}


def check_acceptance(summary: dict, table: np.ndarray, excited: tuple[str, ...]) -> None:
    assert summary["leg_min_m"] == 0.8 and summary["leg_max_m"] == 1.2
    assert summary["legs_inside_stroke"]
    legs = table[:, C["leg1_m"] : C["leg6_m"] + 1]
    assert legs.min() > summary["leg_min_m"] and legs.max() < summary["leg_max_m"]
    p = summary["perception"]
    assert p["tilt_rate_max_dps"] <= p["tilt_rate_limit_dps"] * (1 + 1e-9)
    assert p["share_over_tilt_rate_limit"] == 0.0
    for axis in excited:
        e = p["axes"][axis]
        assert e["excited"], axis
        assert e["rms_error"] < e["rms_error_no_motion"], axis
    assert all(p["beats_no_motion"].values())


def read_cue(path) -> np.ndarray:
    header = path.read_text().split("\n", 1)[0].split(",")
    assert tuple(header) == CUE_COLUMNS and header[0] == "time_s"
    return np.loadtxt(path, delimiter=",", skiprows=1)


def test_cue_command_on_test3_and_a_full_brake_stop(tmp_path, capsys):
    assert main(["run", "test3", "--out", str(tmp_path), "--quiet"]) == 0
    scen = tmp_path / "brake_100.toml"
    scen.write_text(BRAKE_100)
    assert main(["run", str(scen), "--out", str(tmp_path), "--quiet"]) == 0
    for name, excited in (("test3", ("surge", "yaw")), ("brake_100", ("surge",))):
        out = tmp_path / "cue"
        assert main(["cue", str(tmp_path / f"{name}.csv"), "--out", str(out)]) == 0
        for suffix in (
            "_cue.csv",
            "_cue.json",
            "_cue_specific_force.png",
            "_cue_perceived.png",
            "_cue_legs.png",
            "_cue_workspace.png",
        ):
            assert (out / f"{name}{suffix}").stat().st_size > 1000
        summary = json.loads((out / f"{name}_cue.json").read_text())
        table = read_cue(out / f"{name}_cue.csv")
        assert table.shape[0] == summary["rows"]
        check_acceptance(summary, table, excited)
        assert abs(summary["surge_final_m"]) < 0.01 < summary["surge_max_abs_m"]  # washed out after moving
    text = capsys.readouterr().out
    assert "RMS perceived error" in text and "wrote" in text
    brake = read_cue(tmp_path / "cue" / "brake_100_cue.csv")
    assert brake[:, C["pitch_deg"]].max() > 5.0  # braking pitches the nose down (ISO +)


def test_cue_of_a_server_log_csv_and_parquet_equals_the_run(tmp_path):
    need("pyarrow", "dask")
    from singletrack.realtime.log import open_log

    res = singletrack.simulate("test3")
    rows = res.data[:4000]
    sim = singletrack.Simulator()
    for name in ("log.csv", "log.parquet"):
        log = open_log(tmp_path / name, {"vehicle": "bmw_e90_320i", "dt_s": 0.001}, sim.x0)
        for r in rows:
            log.row(0.0, 1, 0, np.zeros(N_INPUTS), r)
        log.close()
    np.savetxt(tmp_path / "run4000.csv", rows, delimiter=",", header=",".join(OUTPUT_NAMES), comments="", fmt="%.17g")
    ref = read_cue(cue_drive(tmp_path / "run4000.csv", out=tmp_path / "a", plot=False)[0])
    for name in ("log.csv", "log.parquet"):
        got = read_cue(cue_drive(tmp_path / name, out=tmp_path / "b", plot=False)[0])
        assert np.array_equal(got, ref), name


def test_head_lever_arm_by_hand():
    """Yaw acceleration rd and yaw rate r at head (hx, hy, hz): a = rd x h + r x (r x h)."""
    hx, hy, hz = E90_HEAD_POSITION_M
    r_dps, rd_dps2 = 20.0, 50.0
    row = np.zeros(len(OUTPUT_NAMES))
    row[OUTPUT_NAMES.index("yaw_rate_dps")] = r_dps
    row[OUTPUT_NAMES.index("yaw_acc_dps2")] = rd_dps2
    row[OUTPUT_NAMES.index("ax_mps2")] = 1.0
    r, rd = math.radians(r_dps), math.radians(rd_dps2)
    out = Cue(0.001).step(row)
    assert out[C["car_fx_mps2"]] == pytest.approx(1.0 - rd * hy - r * r * hx, rel=1e-12)
    assert out[C["car_fy_mps2"]] == pytest.approx(rd * hx - r * r * hy, rel=1e-12)
    assert out[C["car_fz_mps2"]] == pytest.approx(9.81, rel=1e-12)


def test_head_position_from_the_vehicle_file(tmp_path):
    ref = singletrack.files.builtin_text("vehicles", "bmw_e90_320i")
    assert head_position(load_vehicle()) == E90_HEAD_POSITION_M
    p = tmp_path / "car.toml"
    p.write_text(ref + "\n[driver]\nhead_position_m = [0.1, 0.4, 0.7]\n")
    assert head_position(load_vehicle(str(p))) == (0.1, 0.4, 0.7)
    p.write_text(ref + "\n[driver]\nhead_position_m = [0.1, 0.4]\n")
    with pytest.raises(ParameterError, match=r"driver.head_position_m = \[0.1, 0.4\]: must be \[x, y, z\]"):
        head_position(load_vehicle(str(p)))
    p.write_text(ref + "\n[driver]\nhead_position_m = [0.1, 0.4, 70]\n")
    with pytest.raises(ParameterError, match=r"driver.head_position_m\[2\] = 70: must be a number in \[-10, 10\]"):
        load_vehicle(str(p))


def test_same_rows_same_cue_bit_for_bit():
    rows = singletrack.simulate("test3").data[29000:39000]
    a = Cue(0.001).run(rows)
    b = Cue(0.001).run(rows.copy())
    assert np.array_equal(a.view(np.uint64), b.view(np.uint64))
    assert np.abs(a[:, C["sway_m"]]).max() > 0.01


def test_the_compiled_run_is_the_step_row_by_row_bit_for_bit():
    """``Cue.run`` loops ``cue_step`` in one compiled kernel; ``Cue.step`` (the live server's
    door) calls it once per row: the same cue to the bit, fresh and after a smooth reset, with
    the limits and without, and the state left the same for the next row."""
    rows = singletrack.simulate("test3").data[29000:33000]
    for settings in (None, CueSettings(limits=False)):
        whole, stepped = Cue(0.001, settings=settings), Cue(0.001, settings=settings)
        for after_reset in (False, True):
            a = whole.run(rows, after_reset=after_reset)
            stepped.reset(smooth=after_reset)
            b = np.array([stepped.step(np.ascontiguousarray(r)).copy() for r in rows])
            assert np.array_equal(a.view(np.uint64), b.view(np.uint64))
            assert np.array_equal(whole.s.view(np.uint64), stepped.s.view(np.uint64))
            assert np.array_equal(whole.out, stepped.out)
        assert np.abs(a[:, C["sway_m"]]).max() > 0.01


def test_cue_bad_inputs_one_line(tmp_path, capsys):
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    assert main(["cue", str(tmp_path / "x.csv"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no column 'time_s'" in err
    assert main(["cue", str(tmp_path / "missing.csv"), "--out", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["cue", str(tmp_path / "x.csv"), "--platform", str(tmp_path / "p.toml")]) == 2
