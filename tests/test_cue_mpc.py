"""``--cueing mpc`` (motion/mpc.py): the Riccati solution against scipy's, the stroke
guard, determinism, the classical fallback, perceived error against the classical
washout on a short drive, and the ``cue`` command."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import singletrack
from extras_helpers import need
from singletrack.cli import main
from singletrack.errors import ParameterError
from singletrack.motion.cue import CUE_COLUMNS, Cue
from singletrack.motion.mpc import MpcCue, MpcSettings, dare, lqr, safe_acceleration, zoh
from singletrack.motion.perception import PerceptionParams, perception_figures

C = {n: i for i, n in enumerate(CUE_COLUMNS)}
DRIVE = """
name = "short_mix"
duration_s = 8.0
[initial]
vx_mps = 15.0
gear = 3
[inputs]
manual_gear_stick = 3
throttle_pedal = [[0, 0.6], [2.5, 0.6], [2.6, 0]]
brake_pedal = [[0, 0], [5.5, 0], [5.7, 0.7]]
steering_wheel = [[0, 0], [2.5, 0], [3.0, 0.8], [3.8, -0.8], [4.6, 0]]
"""


@pytest.fixture(scope="module")
def drive(tmp_path_factory) -> tuple[Path, np.ndarray]:
    path = tmp_path_factory.mktemp("drive") / "short_mix.toml"
    path.write_text(DRIVE)
    return path, np.ascontiguousarray(singletrack.simulate(str(path)).data)


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def test_riccati_solution_and_gain_match_scipy():
    linalg = need("scipy.linalg", "test")
    rng = np.random.default_rng(3)
    # a double integrator with a stable perception-like part and a cross term, as the groups have
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, -0.5]])
    B = np.array([[0.0], [1.0], [0.3]])
    Ad, Bd = zoh(A, B, 0.01)
    Q = np.diag([2.0, 0.1, 5.0])
    R = np.array([[0.01]])
    N = rng.normal(size=(3, 1)) * 1e-3
    P = dare(Ad, Bd, Q, R, N)
    ref = linalg.solve_discrete_are(Ad, Bd, Q, R, s=N)
    assert np.allclose(P, ref, rtol=1e-8, atol=1e-10)
    K = lqr(Ad, Bd, Q, R, N)
    assert np.allclose(K, np.linalg.solve(R + Bd.T @ ref @ Bd, Bd.T @ ref @ Ad + N.T), rtol=1e-8)
    # and the gains of the cue's own groups (8 to 7 states, two inputs)
    for g in MpcCue(0.001).groups:
        assert np.max(np.abs(np.linalg.eigvals(g.Ad - g.Bd @ g.K))) < 1.0, g.name  # the loop is stable


def test_zoh_matches_scipy_cont2discrete():
    signal = need("scipy.signal", "test")
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([[0.0], [2.0]])
    Ad, Bd = zoh(A, B, 0.05)
    ref = signal.cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), 0.05, method="zoh")
    assert np.allclose(Ad, ref[0], rtol=1e-12) and np.allclose(Bd, ref[1], rtol=1e-12)


def test_safe_acceleration_keeps_a_double_integrator_inside_its_box():
    box, brake, T, dt = 0.1, 3.0, 0.01, 0.001
    p = v = 0.0
    worst = 0.0
    for k in range(300):  # 3 s of holds: a wish to accelerate outwards at 2 m/s^2, then inwards at 5
        wish = 2.0 if k < 200 else -5.0
        a = safe_acceleration(p, v, wish, box, brake, T)
        for _ in range(10):
            p += v * dt + 0.5 * a * dt * dt
            v += a * dt
        worst = max(worst, abs(p))
    assert worst <= box * (1.0 + 1e-9)
    assert worst > 0.95 * box  # it used the box, not stopped short
    assert safe_acceleration(0.0, 0.0, 0.7, box, brake, T) == 0.7  # far from the edge: untouched


def test_mpc_cue_feels_closer_than_the_classical_washout_and_keeps_its_limits(drive):
    _, rows = drive
    per = PerceptionParams()
    classical = Cue(0.001).run(rows)
    cue = MpcCue(0.001)
    mpc = cue.run(rows)
    fc = perception_figures(classical, CUE_COLUMNS, 3.0, per)
    fm = perception_figures(mpc, CUE_COLUMNS, 3.0, per)
    excited = [a for a in ("surge", "sway", "yaw") if fc["axes"][a]["excited"]]
    assert excited == ["surge", "sway", "yaw"]
    for axis in excited:
        assert fm["axes"][axis]["rms_error"] < fc["axes"][axis]["rms_error"], axis
    legs = mpc[:, C["leg1_m"] : C["leg6_m"] + 1]
    assert legs.min() > 0.8 and legs.max() < 1.2
    assert fm["tilt_rate_max_dps"] <= 3.0 * (1 + 1e-9)
    assert cue.fallbacks == 0
    # the controller runs at 100 Hz: its accelerations are held for ten 1 ms rows
    assert cue.every == 10 and cue.dt_mpc == pytest.approx(0.01)


def test_mpc_legs_stay_smooth_at_a_force_step():
    """A step of the car's force (a gear's clunk, a kerb) is where the unconstrained optimum
    commands a pulse of tens of m/s^2; the held acceleration is bounded in size and change, so
    the legs stay under the 10 m/s^2 the classical cue keeps (motion_limits' bound)."""
    from singletrack.signals import OUTPUT_NAMES

    n = 3000
    rows = np.zeros((n, len(OUTPUT_NAMES)))
    rows[:, OUTPUT_NAMES.index("time_s")] = np.arange(n) * 0.001
    step = np.where(np.arange(n) >= 500, 1.0, 0.0) - np.where(np.arange(n) >= 1800, 1.0, 0.0)
    rows[:, OUTPUT_NAMES.index("ax_mps2")] = -8.0 * step
    rows[:, OUTPUT_NAMES.index("ay_mps2")] = 4.0 * step
    settings = MpcSettings()
    cue = MpcCue(0.001, mpc=settings)
    table = cue.run(rows)
    legs = table[:, C["leg1_m"] : C["leg6_m"] + 1]
    assert np.max(np.abs(np.diff(legs, 2, axis=0))) / 0.001**2 < 10.0
    # the unbounded controller (both bounds lifted) jolts the legs on the same steps
    loose = MpcCue(0.001, mpc=replace(settings, acc_max_mps2=100.0, jerk_max_mps3=1e5)).run(rows)
    loose_legs = loose[:, C["leg1_m"] : C["leg6_m"] + 1]
    assert np.max(np.abs(np.diff(loose_legs, 2, axis=0))) / 0.001**2 > 10.0
    assert cue.fallbacks == 0


def test_mpc_cue_is_deterministic_bit_for_bit(drive):
    _, rows = drive
    rows = rows[:3000]
    a = MpcCue(0.001).run(rows)
    cue = MpcCue(0.001)
    b = cue.run(rows)
    c = cue.run(rows)  # run() starts again from a fresh state
    assert np.array_equal(_bits(a), _bits(b)) and np.array_equal(_bits(b), _bits(c))


def test_a_failed_solve_falls_back_to_the_classical_row(drive):
    _, rows = drive
    rows = rows[:500]
    cue = MpcCue(0.001)
    cue.groups[0] = replace(cue.groups[0], K=np.full_like(cue.groups[0].K, np.nan))
    table = cue.run(rows)
    classical = Cue(0.001).run(rows)
    solves = (rows.shape[0] + cue.every - 1) // cue.every
    assert cue.fallbacks == solves  # each row of a failed solve, and only those
    for k in range(0, rows.shape[0], cue.every):
        assert np.array_equal(_bits(table[k]), _bits(classical[k]))
    assert np.all(np.isfinite(table))


def test_a_rig_without_tilt_gets_no_tilt_and_a_finite_cue(drive):
    from singletrack.motion.platform import load_platform

    _, rows = drive
    rig = load_platform()
    rig = replace(rig, washout=replace(rig.washout, tilt_angle_limit_deg=0.0, tilt_rate_limit_dps=0.0))
    cue = MpcCue(0.001, rig)
    table = cue.run(rows[:3000])
    assert np.all(np.isfinite(table)) and cue.fallbacks == 0
    assert np.all(table[:, C["roll_deg"]] == 0.0) and np.all(table[:, C["pitch_deg"]] == 0.0)
    assert np.abs(table[:, C["surge_m"]]).max() > 1e-3  # it still cues by translation


def test_mpc_first_row_is_neutral_with_the_classical_columns(drive):
    """A start in the middle of a drive (the car at 15 m/s, braking and steering): the
    first row at neutral with the classical cue's columns, tilt columns equal to the pose's
    tilt and the stroke column equal to the legs' share."""
    _, rows = drive
    rows = np.ascontiguousarray(rows[5700:7700])
    cue = MpcCue(0.001)
    table = cue.run(rows)
    assert table.shape == (rows.shape[0], len(CUE_COLUMNS))
    neutral = cue.platform.neutral_legs()
    legs = table[:, C["leg1_m"] : C["leg6_m"] + 1]
    assert np.abs(legs[0] - neutral).max() < 1e-12
    assert np.all(table[0, C["surge_m"] : C["yaw_deg"] + 1] == 0.0)
    assert np.array_equal(table[:, C["tilt_pitch_deg"]], table[:, C["pitch_deg"]]) or cue.limited_rows > 0
    pf = cue.platform
    d = legs - neutral
    share = np.max(np.where(d >= 0.0, d / (pf.leg_max_m - neutral), -d / (neutral - pf.leg_min_m)), axis=1)
    assert np.allclose(table[:, C["stroke_used"]], share, rtol=0, atol=1e-12)
    assert np.abs(table[:, C["tilt_pitch_deg"]]).max() > 0.1  # and it does tilt


def test_mpc_reset_and_fade_out_are_smooth(drive):
    """As the classical cue: a reset (the next segment of a log) and a fade-out keep the legs
    continuous in position and velocity; HOLD_S after the fade-out the platform is at neutral."""
    from singletrack.motion.cue import HOLD_S

    _, rows = drive
    cue = MpcCue(0.001)
    first = cue.run(np.ascontiguousarray(rows[:3500]))
    second = cue.run(np.ascontiguousarray(rows[3500:6000]), after_reset=True)
    out = []
    for k in range(6000, 8000):
        if k == 6100:
            cue.fade_out()
        out.append(cue.step(np.ascontiguousarray(rows[k])).copy())
    table = np.vstack([first, second, np.array(out)])
    legs = table[:, C["leg1_m"] : C["leg6_m"] + 1]
    assert np.abs(legs[3499] - cue.platform.neutral_legs()).max() > 1e-3  # the reset happens away from neutral
    speed = np.abs(np.diff(legs, axis=0)) / 0.001
    assert speed[3498].max() > 0.05 and speed[6099].max() > 0.05  # legs moving at both: a stop would show
    assert np.abs(np.diff(legs, axis=0)).max() < 1e-3
    # the velocity carries on: a leg's velocity changes by at most 2 cm/s a row (its held
    # accelerations, a new controller's included), against the 5 cm/s or more it moves at
    assert np.abs(np.diff(legs, 2, axis=0)).max() / 0.001 < 0.02
    back = int(6100 + HOLD_S / 0.001) + 1
    assert np.abs(legs[back:] - cue.platform.neutral_legs()).max() < 1e-9
    assert cue.fallbacks == 0


def test_bad_mpc_settings_are_one_line_each():
    with pytest.raises(ParameterError) as err:
        MpcCue(0.001, mpc=MpcSettings(rate_hz=5.0, w_position=-1.0))
    lines = str(err.value).splitlines()
    assert any("mpc rate_hz = 5.0: out of range, allowed [10, 1000]" in x for x in lines)
    assert any("mpc w_position = -1.0: out of range" in x for x in lines)


def test_cue_command_with_cueing_mpc(tmp_path, capsys):
    csv = tmp_path / "reverse.csv"
    assert main(["run", "reverse", "--out", str(tmp_path), "--quiet"]) == 0
    assert main(["cue", str(csv), "--cueing", "mpc", "--out", str(tmp_path / "cue"), "--no-plot"]) == 0
    summary = json.loads((tmp_path / "cue" / "reverse_cue.json").read_text())
    assert summary["cueing"] == "mpc" and summary["mpc"]["fallbacks"] == 0
    assert summary["mpc"]["rate_hz"] == 100.0 and summary["legs_inside_stroke"]
    table = np.loadtxt(tmp_path / "cue" / "reverse_cue.csv", delimiter=",", skiprows=1)
    direct = MpcCue(0.001).run(np.ascontiguousarray(singletrack.simulate("reverse").data))
    assert np.allclose(table, direct, rtol=0, atol=0)
    assert "RMS perceived error" in capsys.readouterr().out
    # "limits" says what acts on the optimal cueing (its boxes, guard and bounds), not the
    # classical input saturation and shares; and it has no translational frame
    lim = summary["limits"]
    assert lim["cueing"] == "mpc" and "input_saturation" not in lim and "translation_share" not in lim
    assert lim["acc_max_mps2"] == 5.0 and lim["jerk_max_mps3"] == 100.0 and lim["brake_mps2"] == 3.0
    assert set(lim["boxes"]) == {"x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"}
    assert lim["tilt_rate_limit_dps"] == 3.0 and summary["translational_frame"] is None
    # --translational-frame is the classical cue's: refused in one line for mpc
    capsys.readouterr()
    assert main(["cue", str(csv), "--cueing", "mpc", "--translational-frame", "inertial", "--out", str(tmp_path)]) == 2
    message = capsys.readouterr().err.strip()
    assert len(message.splitlines()) == 1 and "--translational-frame inertial: applies to the classical" in message


LIVE = {
    "name": "mpc_live",
    "duration_s": 2.0,
    "initial": {"vx_mps": 20.0, "gear": 4},
    "inputs": {
        "manual_gear_stick": 4,
        "throttle_pedal": [[0, 0.3], [0.6, 0.3], [0.7, 0.0]],
        "brake_pedal": [[0, 0], [0.8, 0], [0.9, 0.6]],
        "steer_deg": [[0, 0], [0.3, 2.0], [0.9, -2.0], [1.4, 0.0]],
    },
}


def test_serve_motion_cueing_mpc_live_cue_equals_the_offline_cue_of_its_log(tmp_path):
    import re
    import struct
    import subprocess
    import sys

    from realtime_helpers import Receiver
    from singletrack.motion.commands import cue_drive
    from singletrack.realtime.cockpit import run_cockpit
    from singletrack.realtime.log import read_log
    from singletrack.scenario import scenario_from_dict

    fmt = struct.Struct("<4sHHIIII25d")  # docs/protocol.md, "Motion cue datagram": time, pose, legs first
    log = tmp_path / "live.csv"
    rx = Receiver()
    cmd = [
        sys.executable, "-m", "singletrack.cli", "serve", "--listen", "127.0.0.1:0", "--clock", "external",
        "--motion", "--cueing", "mpc", "--cue-send", f"{rx.address[0]}:{rx.address[1]}", "--log", str(log), "--quiet",
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        m = re.search(r"listening on ([\d.]+):(\d+)", line)
        assert m, f"no listening line: {line!r}"
        run_cockpit(scenario_from_dict(LIVE, "<test>"), (m.group(1), int(m.group(2))), timeout_s=2.0)
    finally:
        proc.terminate()
        proc.wait(20)
        rx.stop()
    # the stepped datagrams; the fade to neutral after SIGTERM (FLAG_FADE_OUT, bit 7) is not logged
    live = np.array(
        [p[7:20] for p in map(fmt.unpack, (d for d in rx.datagrams if len(d) == fmt.size)) if not p[4] & 128]
    )
    assert live.shape == (int(round(LIVE["duration_s"] / 0.001)) + 1, 13)
    assert read_log(log).meta["motion_cueing"] == "mpc"
    offline_paths = cue_drive(log, out=tmp_path / "cue", plot=False)  # the log's cueing
    assert json.loads(offline_paths[1].read_text())["cueing"] == "mpc"
    offline = np.loadtxt(offline_paths[0], delimiter=",", skiprows=1)
    assert np.array_equal(_bits(live), _bits(offline[:, :13]))
    classical = np.loadtxt(
        cue_drive(log, out=tmp_path / "c", plot=False, cueing="classical")[0], delimiter=",", skiprows=1
    )
    assert not np.array_equal(live[:, C["sway_m"]], classical[:, C["sway_m"]])
