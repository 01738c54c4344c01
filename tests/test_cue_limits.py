"""The classical cue's limits (issue #23): legs inside the stroke with continuous
velocity, no false cue from the limiter, fade-in, smooth reset and fade-out, and the
bare filters (limits off) against an independent scipy.signal implementation of the
documented transfer functions."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from singletrack.motion.cue import CUE_COLUMNS, HOLD_S, Cue, CueSettings
from singletrack.motion.perception import PerceptionParams, cue_shares, perception_figures
from singletrack.motion.platform import load_platform
from singletrack.motion.washout import WashoutParams
from singletrack.signals import OUTPUT_NAMES

DT = 0.001
C = {n: i for i, n in enumerate(CUE_COLUMNS)}
G = 9.81
BUILTIN = Path(__file__).resolve().parents[1] / "src/singletrack/data/platforms/generic_hexapod.toml"


def rows_with(n: int, **cols) -> np.ndarray:
    rows = np.zeros((n, len(OUTPUT_NAMES)))
    rows[:, OUTPUT_NAMES.index("time_s")] = np.arange(n) * DT
    for name, values in cols.items():
        rows[:, OUTPUT_NAMES.index(name)] = values
    return rows


@pytest.fixture(scope="module")
def narrow_rig(tmp_path_factory) -> Path:
    """The built-in hexapod with a 0.24 m stroke (0.88 ... 1.12 m)."""
    text = BUILTIN.read_text()
    assert "min_length_m = 0.8\n" in text and "max_length_m = 1.2\n" in text
    text = text.replace("min_length_m = 0.8\n", "min_length_m = 0.88\n").replace(
        "max_length_m = 1.2\n", "max_length_m = 1.12\n"
    )
    path = tmp_path_factory.mktemp("rig") / "narrow.toml"
    path.write_text(text)
    return path


def legs_of(table):
    return table[:, C["leg1_m"] : C["leg6_m"] + 1]


def ramp(t: np.ndarray, on: float, off: float = math.inf, rise: float = 0.3) -> np.ndarray:
    """0 -> 1 from ``on`` and back to 0 from ``off``, each over ``rise`` seconds (a car's
    forces and rates build up over tenths of a second, they do not step)."""
    return np.clip((t - on) / rise, 0.0, 1.0) * np.clip(1.0 - (t - off) / rise, 0.0, 1.0)


def hard_drive(n: int = 16000) -> np.ndarray:
    """A full stop (-9 m/s^2 for 3 s), a large sine steer (+-7 m/s^2 at 0.5 Hz, yaw rate
    +-25 deg/s) and a braked turn, back to back: far more than any rig's stroke."""
    t = np.arange(n) * DT
    ax = -9.0 * ramp(t, 1.0, 4.0) - 6.0 * ramp(t, 11.0, 14.0)
    sine = np.where((t > 5.0) & (t < 10.0), np.sin(math.pi * (t - 5.0)), 0.0)
    ay = 7.0 * sine + 5.0 * ramp(t, 11.0)
    yaw = 25.0 * sine + 15.0 * ramp(t, 11.0)
    return rows_with(n, ax_mps2=ax, ay_mps2=ay, yaw_rate_dps=yaw)


@pytest.mark.parametrize("rig", ["builtin", "narrow"])
def test_legs_stay_inside_with_continuous_velocity(rig, narrow_rig):
    """Every leg inside its stroke; the legs' acceleration (second difference) stays that of
    a smooth motion: a velocity step when the binding leg changes, or a branch switch, is a
    step of several mm/s in one ms, i.e. thousands of m/s^2 (the limiter before this gave
    up to 1e5 m/s^2 on the narrow rig and 270 on the built-in one)."""
    cue = Cue(DT, None if rig == "builtin" else narrow_rig)
    table = cue.run(hard_drive())
    legs = legs_of(table)
    pf = cue.platform
    assert (legs > pf.leg_min_m).all() and (legs < pf.leg_max_m).all()
    assert (table[:, C["limiter_scale"]] < 1.0).any()  # the drive really needs the limiter
    acc = np.abs(np.diff(legs, 2, axis=0)) / DT**2
    assert acc.max() < 5.0
    assert np.abs(np.diff(legs, axis=0)).max() < 2e-3  # the largest step, mm


def test_no_false_longitudinal_cue_in_a_full_stop():
    """While the car brakes at -9 m/s^2 the platform's specific force never points forward
    (the limiter used to stop the head at the end of its stroke, +6 m/s^2 for 0.19 s)."""
    table = Cue(DT).run(hard_drive(5000))
    braking = table[:, C["car_fx_mps2"]] < -1.0
    assert braking.sum() > 2500
    assert table[braking, C["platform_fx_mps2"]].max() < 0.0
    perceived = table[braking, C["perceived_platform_fx_mps2"]]
    assert perceived.max() <= 0.0 and perceived.min() < -0.5  # felt, and the right way


def test_first_row_is_neutral_and_the_tilt_fades_in():
    """A start in a hard manoeuvre (a_x -9, a_y +3 m/s^2): the first row at neutral, the tilt
    approaching at its own rate and acceleration limits from rest."""
    n = 3000
    cue = Cue(DT)
    table = cue.run(rows_with(n, ax_mps2=np.full(n, -9.0), ay_mps2=np.full(n, 3.0)))
    legs = legs_of(table)
    assert np.abs(legs[0] - cue.platform.neutral_legs()).max() < 1e-9
    w = cue.washout
    rate = np.abs(np.diff(table[:, C["tilt_pitch_deg"]])) / DT
    assert rate.max() <= w.tilt_rate_limit_dps * (1 + 1e-9)
    assert np.abs(np.diff(rate)).max() / DT <= 1.25 * w.tilt_acc_limit_dps2  # as test_motion_washout: the angle clamp
    assert table[-1, C["tilt_pitch_deg"]] > 5.0  # and it does tilt


def test_reset_and_fade_out_are_smooth():
    """A reset in the middle of a hard drive and a fade-out: no leg jumps, the velocity
    continuous through both, the platform back at neutral HOLD_S after the fade-out and
    staying there."""
    cue = Cue(DT)
    rows = hard_drive(8000)
    out = []
    for k in range(rows.shape[0]):
        if k == 3000:
            cue.reset()
        if k == 6000:
            cue.fade_out()
        out.append(cue.step(np.ascontiguousarray(rows[k])).copy())
    table = np.array(out)
    legs = legs_of(table)
    assert np.abs(np.diff(legs, axis=0)).max() < 1e-3  # no jump, a reset or a fade-out included
    assert np.abs(np.diff(legs, 2, axis=0)).max() / DT**2 < 5.0  # the velocity carries on through both
    back = int(6000 + HOLD_S / DT) + 1
    assert np.abs(legs[back:] - cue.platform.neutral_legs()).max() < 1e-9


def test_limits_off_equal_the_documented_transfer_functions():
    """Limits off, the pose is the documented filters and nothing else: each channel
    simulated here with scipy.signal.lsim (zero-order hold) from its transfer function,
    written out from the parameters, and the tilt asin(low-passed k_t f / g). Head at the
    CoG, so the specific force is the acceleration plus the gravity of the car's attitude,
    the integral of its roll and pitch rates."""
    from scipy import signal

    n = 6000
    t = np.arange(n) * DT
    rng = np.random.default_rng(5)

    def smooth(scale):
        x = np.cumsum(rng.normal(size=n)) * math.sqrt(DT)
        return scale * (x - x[0]) * np.minimum(t, 1.0)  # starts at zero: the filters start at rest

    cols = {
        "ax_mps2": smooth(2.0),
        "ay_mps2": smooth(2.0),
        "az_mps2": smooth(1.0),
        "roll_rate_dps": smooth(3.0),
        "pitch_rate_dps": smooth(3.0),
        "yaw_rate_dps": smooth(10.0),
    }
    cue = Cue(DT, head_position_m=(0.0, 0.0, 0.0), gravity_mps2=G, settings=CueSettings(limits=False))
    table = cue.run(rows_with(n, **cols))
    w = WashoutParams()
    p, q, r = (np.radians(cols[k]) for k in ("roll_rate_dps", "pitch_rate_dps", "yaw_rate_dps"))
    phi = np.concatenate([[0.0], np.cumsum(p)[:-1] * DT])
    theta = np.concatenate([[0.0], np.cumsum(q)[:-1] * DT])
    f = np.column_stack(
        [
            cols["ax_mps2"] - G * np.sin(theta),
            cols["ay_mps2"] + G * np.sin(phi) * np.cos(theta),
            cols["az_mps2"] + G * np.cos(phi) * np.cos(theta) - G,
        ]
    )

    def lsim(num, den, u):
        return signal.lsim((num, den), u, t, interp=False)[1]

    for j, (name, ax) in enumerate((("surge_m", w.surge), ("sway_m", w.sway), ("heave_m", w.heave))):
        den = np.polymul([1.0, 2.0 * ax.zeta * ax.w_rad_s, ax.w_rad_s**2], [1.0, ax.wb_rad_s])
        ref = lsim([ax.gain, 0.0], den, f[:, j])
        assert np.abs(table[:, C[name]] - ref).max() < 1e-9 * max(1.0, np.abs(ref).max()), name

    def lowpass(wl, u):
        return lsim([wl * wl], [1.0, 2.0 * w.tilt_zeta * wl, wl * wl], u)

    tilt_pitch = -np.arcsin(lowpass(w.tilt_x_w_rad_s, w.tilt_gain_x * f[:, 0]) / G)
    tilt_roll = np.arcsin(lowpass(w.tilt_y_w_rad_s, w.tilt_gain_y * f[:, 1]) / G)
    for name, rot, rate, tilt in (
        ("roll_deg", w.roll, p, tilt_roll),
        ("pitch_deg", w.pitch, q, tilt_pitch),
        ("yaw_deg", w.yaw, r, 0.0),
    ):
        angle = lsim([rot.gain, 0.0], [1.0, 2.0 * rot.zeta * rot.w_rad_s, rot.w_rad_s**2], rate)
        ref = np.degrees(angle + tilt)
        assert np.abs(table[:, C[name]] - ref).max() < 1e-9 * max(1.0, np.abs(ref).max()), name


def test_road_accelerations_are_the_difference_of_the_rates():
    """The lever-arm term uses the backward difference of the car's roll and pitch rates,
    not the model's low-passed roll_acc/pitch_acc columns (here deliberately wrong)."""
    n = 400
    t = np.arange(n) * DT
    q = 20.0 * np.sin(2 * math.pi * 5.0 * t)  # a road bump's pitch rate, deg/s
    rows = rows_with(n, pitch_rate_dps=q, pitch_acc_dps2=np.full(n, 1e3))
    head = (-0.25, 0.37, 0.62)
    table = Cue(DT, head_position_m=head, gravity_mps2=G).run(rows)
    qr = np.radians(q)
    qd = np.diff(qr) / DT
    theta = np.concatenate([[0.0], np.cumsum(qr)[:-1] * DT])
    # f_x = q' h_z + q (q h_x) ... with p = r = 0: w x (w x h) = (-q^2 h_x, 0, -q^2 h_z)
    fx = qd * head[2] - qr[1:] ** 2 * head[0] - G * np.sin(theta[1:])
    assert table[1:, C["car_fx_mps2"]] == pytest.approx(fx, abs=1e-9)


def test_frames_centroid_is_head_plus_lever_arm():
    """The upper-joint centroid moves by d + h - R h (base frame), h the head in the platform
    frame: braking pitches the nose down about the head, which swings the centroid back by h_z sin(pitch)."""
    n = 12000
    cue = Cue(DT)
    table = cue.run(rows_with(n, ax_mps2=np.full(n, -9.0)))
    h = cue.platform.head_position_m
    theta = np.radians(table[-1, C["pitch_deg"]])
    assert abs(table[-1, C["surge_m"]]) < 1e-3 and abs(table[-1, C["roll_deg"]]) < 1e-6
    assert table[-1, C["centroid_x_m"]] == pytest.approx(table[-1, C["surge_m"]] - h[2] * math.sin(theta), abs=1e-6)
    v = np.diff(table[:, C["surge_m"]]) / DT
    assert table[1:, C["head_vx_mps"]] == pytest.approx(v, abs=1e-9)
    vc = np.diff(table[:, C["centroid_x_m"]]) / DT
    assert table[1:, C["centroid_vx_mps"]] == pytest.approx(vc, abs=1e-9)


def test_false_and_missing_cue_shares_by_hand():
    car = np.array([0.0, 1.0, 1.0, -1.0, 0.0, 2.0, 0.0, 0.0])
    plat = np.array([0.0, 1.0, -1.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    # false: row 2 (opposite sign), row 4 (no car cue); missing: row 3, row 5
    assert cue_shares(car, plat) == (2 / 8, 2 / 8)
    table = np.zeros((car.size, len(CUE_COLUMNS)))
    table[:, C["time_s"]] = np.arange(car.size) * DT
    table[:, C["perceived_car_fx_mps2"]] = car
    table[:, C["perceived_platform_fx_mps2"]] = plat
    f = perception_figures(table, CUE_COLUMNS, 3.0, PerceptionParams())
    assert (f["axes"]["surge"]["false_cue_share"], f["axes"]["surge"]["missing_cue_share"]) == (0.25, 0.25)


def test_tilt_limit_keeps_the_tilt_alone_inside_its_share(narrow_rig):
    """The rig's tilt limit: roll and pitch together at it use the tilt share of the stroke,
    checked on the corners by the platform's own inverse kinematics."""
    from singletrack.motion.cue import TILT_SHARE

    pf = load_platform(narrow_rig)
    a = math.radians(Cue(DT, narrow_rig).limits.tilt_angle_limit_deg)
    corners = [pf.share_of_pose([0, 0, 0, sr * a, sp * a, 0]) for sr in (-1, 1) for sp in (-1, 1)]
    assert max(corners) == pytest.approx(TILT_SHARE, abs=1e-6)
    assert a < math.radians(WashoutParams().tilt_angle_limit_deg)  # the narrow rig needs less than 10 deg


def test_inertial_frame_needs_less_surge_for_a_sustained_brake():
    """Reid & Nahon's inertial-frame translational channel: the force rotated by the tilted
    platform's attitude, so the tilt's g sin(theta) is not cued a second time by the head.
    Hand reference for the settled platform: the channel's input is cos(theta) f_x +
    sin(theta) g, smaller than f_x while the platform pitches nose down."""
    n = 10000
    rows = rows_with(n, ax_mps2=-6.0 * ramp(np.arange(n) * DT, 1.0))
    car = Cue(DT, settings=CueSettings(limits=False)).run(rows)
    inertial = Cue(DT, settings=CueSettings(limits=False, translational_frame="inertial")).run(rows)
    assert np.abs(inertial[:, C["surge_m"]]).max() < 0.8 * np.abs(car[:, C["surge_m"]]).max()
    theta = math.radians(inertial[-1, C["pitch_deg"]])
    assert -6.0 * math.cos(theta) + G * math.sin(theta) > -6.0 + 1.0  # the reason, by hand
    assert inertial[-1, C["pitch_deg"]] == pytest.approx(car[-1, C["pitch_deg"]], abs=1e-9)  # same tilt


def test_cue_translational_frame_flag_overrides_the_platform_file(tmp_path, capsys):
    """``cue --translational-frame`` beats the platform file's ``[washout] translational_frame``
    (both ways), reported in the summary; the inertial frame's table is Cue's with that setting."""
    import dataclasses
    import json

    import singletrack
    from singletrack.cli import main
    from singletrack.motion.platform import TRANSLATIONAL_FRAMES

    rig = tmp_path / "rig.toml"
    rig.write_text(BUILTIN.read_text().replace("[washout]\n", '[washout]\ntranslational_frame = "inertial"\n'))
    # test 2's first 40 s: the drive-off and the first ten seconds of its sine steer, where the
    # car's frame and the inertial one part
    assert main(["run", "test2", "--duration", "40", "--out", str(tmp_path), "--quiet"]) == 0
    csv = str(tmp_path / "test2.csv")
    for flag, want in ((None, "inertial"), ("car", "car"), ("inertial", "inertial")):
        out = tmp_path / f"cue_{flag}"
        extra = [] if flag is None else ["--translational-frame", flag]
        assert main(["cue", csv, "--platform", str(rig), "--out", str(out), "--no-plot", *extra]) == 0
        assert json.loads((out / "test2_cue.json").read_text())["translational_frame"] == want
    car = np.loadtxt(tmp_path / "cue_car" / "test2_cue.csv", delimiter=",", skiprows=1)
    inertial = np.loadtxt(tmp_path / "cue_inertial" / "test2_cue.csv", delimiter=",", skiprows=1)
    short = dataclasses.replace(singletrack.load_scenario("test2"), duration_s=40.0)
    rows = np.ascontiguousarray(singletrack.simulate(short).data)
    direct = Cue(DT, rig, settings=CueSettings(translational_frame="car")).run(rows)
    assert np.array_equal(car, direct) and not np.allclose(car[:, C["surge_m"]], inertial[:, C["surge_m"]])
    capsys.readouterr()
    with pytest.raises(SystemExit) as err:
        main(["cue", csv, "--translational-frame", "body", "--out", str(tmp_path)])
    assert err.value.code == 2 and "invalid choice: 'body'" in capsys.readouterr().err
    assert main(["cue", csv, "--fit-platform", str(tmp_path / "fit.toml"), "--translational-frame", "car"]) == 2
    assert "--translational-frame car: not with --fit-platform" in capsys.readouterr().err
    assert TRANSLATIONAL_FRAMES == ("car", "inertial")  # the flag's choices


def test_unknown_translational_frame_is_one_line():
    from singletrack.motion.cue import CueError

    with pytest.raises(CueError, match=r"^translational_frame = 'body': allowed values are car, inertial$"):
        Cue(DT, settings=CueSettings(translational_frame="body"))


def test_a_reset_after_a_broken_step_starts_afresh():
    """The server resets the cue after a non-finite cue row: with nothing finite to carry on
    from, the next rows are those of a fresh cue, bit for bit."""
    rows = hard_drive(3000)
    cue = Cue(DT)
    for k in range(1500):
        cue.step(np.ascontiguousarray(rows[k]))
    bad = np.ascontiguousarray(rows[1500]).copy()
    bad[OUTPUT_NAMES.index("ax_mps2")] = math.nan
    assert not np.isfinite(cue.step(bad)).all()
    cue.reset()
    after = np.array([cue.step(np.ascontiguousarray(rows[k])).copy() for k in range(1501, 3000)])
    fresh = Cue(DT).run(rows[1501:3000])
    assert np.array_equal(after, fresh)


def test_platform_file_sets_the_translational_frame(tmp_path):
    """``[washout] translational_frame`` travels with the rig (serve and drive read the same
    file); CueSettings overrides it; a value outside car, inertial is one line naming it."""
    from singletrack.errors import ParameterError

    text = BUILTIN.read_text()
    assert "[washout]\n" in text
    rig = tmp_path / "rig.toml"
    rig.write_text(text.replace("[washout]\n", '[washout]\ntranslational_frame = "inertial"\n'))
    assert Cue(DT, rig).settings.translational_frame == "inertial"
    assert Cue(DT, rig, settings=CueSettings(translational_frame="car")).settings.translational_frame == "car"
    assert Cue(DT).settings.translational_frame == "car"
    rig.write_text(text.replace("[washout]\n", '[washout]\ntranslational_frame = "body"\n'))
    with pytest.raises(ParameterError) as exc:
        load_platform(rig)
    message = str(exc.value)
    assert "\n" not in message and str(rig) in message
    assert "washout.translational_frame = 'body': allowed values are car, inertial" in message
