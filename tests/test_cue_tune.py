"""``singletrack cue --fit-platform``: the tuned file loads, the reference drives stay
within the share asked for, a longer stroke gets larger gains, bad options are one line."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import singletrack
from singletrack.cli import main
from singletrack.motion.cue import CUE_COLUMNS, Cue, CueSettings, head_position
from singletrack.motion.platform import load_platform
from singletrack.motion.tune import SCALED_CHANNELS, fit_platform
from singletrack.params import load_vehicle

ROOT = Path(__file__).resolve().parents[1]
BUILTIN = ROOT / "src" / "singletrack" / "data" / "platforms" / "generic_hexapod.toml"
L0 = CUE_COLUMNS.index("leg1_m")

#: A short drive that moves surge, sway and yaw: pull away, a lane change, a stop.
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
def drive(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("drive") / "short_mix.toml"
    path.write_text(DRIVE)
    return path


def share_used(platform, legs: np.ndarray) -> float:
    """Largest share of the way from neutral to a stroke end, written out here."""
    neutral = platform.neutral_legs()
    out = 0.0
    for i in range(6):
        ext = (legs[:, i].max() - neutral[i]) / (platform.leg_max_m - neutral[i])
        ret = (neutral[i] - legs[:, i].min()) / (neutral[i] - platform.leg_min_m)
        out = max(out, ext, ret)
    return out


def cue_share(platform, drive: Path) -> float:
    rows = np.ascontiguousarray(singletrack.simulate(str(drive)).data)
    car = load_vehicle(None)
    free = replace(platform, knee=0.99)  # the limiter out of the way: the commanded legs
    cue = Cue(0.001, free, head_position(car), 9.81, CueSettings(washout=platform.washout))
    return share_used(platform, cue.run(rows)[:, L0 : L0 + 6])


def long_stroke_rig(tmp_path) -> Path:
    text = BUILTIN.read_text().replace("min_length_m = 0.8", "min_length_m = 0.2")
    text = text.replace("max_length_m = 1.2", "max_length_m = 1.8")
    path = tmp_path / "long.toml"
    path.write_text(text)
    return path


def test_fit_platform_writes_a_loadable_file_within_the_share(tmp_path, drive, capsys):
    out = tmp_path / "tuned.toml"
    assert main(["cue", "--fit-platform", str(out), str(drive), "--stroke-share", "0.6"]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out}" in printed and "short_mix" in printed
    text = out.read_text()
    assert "# Reference drives: short_mix" in text and "asked: at most 0.6" in text
    tuned = load_platform(str(out))
    builtin = load_platform()
    # geometry unchanged, gains all scaled by one factor
    assert np.array_equal(tuned.base_joints_m, builtin.base_joints_m)
    assert tuned.leg_max_m == builtin.leg_max_m and tuned.knee == builtin.knee
    ratios = [getattr(tuned.washout, ch).gain / getattr(builtin.washout, ch).gain for ch in SCALED_CHANNELS]
    assert max(ratios) - min(ratios) < 1e-12 * max(ratios)
    assert tuned.washout.tilt_gain_x == builtin.washout.tilt_gain_x
    share = cue_share(tuned, drive)
    assert 0.55 < share <= 0.6
    # the built-in's own gains use more than 0.6 on this drive: the fit had to lower them
    assert cue_share(builtin, drive) > 0.6 and ratios[0] < 1.0


def test_a_longer_stroke_gets_larger_gains(tmp_path, drive):
    _, small = fit_platform(tmp_path / "a.toml", [str(drive)], None, None, 0.9)
    _, large = fit_platform(tmp_path / "b.toml", [str(drive)], str(long_stroke_rig(tmp_path)), None, 0.9)
    assert large.factor > 2.0 * small.factor
    tuned = load_platform(str(tmp_path / "b.toml"))
    assert tuned.washout.surge.gain > load_platform(str(tmp_path / "a.toml")).washout.surge.gain
    assert cue_share(tuned, drive) <= 0.9


def test_a_run_csv_of_the_drive_fits_as_its_scenario_file(tmp_path, drive):
    assert main(["run", str(drive), "--out", str(tmp_path), "--quiet"]) == 0
    _, from_csv = fit_platform(tmp_path / "a.toml", [str(tmp_path / "short_mix.csv")], None, None, 0.7)
    _, from_toml = fit_platform(tmp_path / "b.toml", [str(drive)], None, None, 0.7)
    assert from_csv.drives == ("short_mix.csv",) and from_toml.drives == ("short_mix",)
    assert from_csv.factor == pytest.approx(from_toml.factor, rel=2e-3)  # the CSV's rounding, then the bisection


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--fit-platform", "x.toml", "--stroke-share", "1.5"], "--stroke-share 1.5: must be a number within"),
        (["--fit-platform", "x.toml", "--stroke-share", "0.06"], "the tilt alone uses"),
        (["--stroke-share", "0.5", "a.csv"], "--stroke-share: needs --fit-platform"),
        ([], "cue: 0 files given"),
        (["a.csv", "b.csv"], "cue: 2 files given"),
    ],
)
def test_bad_fit_options_are_one_line(tmp_path, drive, capsys, argv, message):
    argv = [str(tmp_path / a) if a.endswith(".toml") else a for a in argv]
    if "--fit-platform" in argv:
        argv.append(str(drive))
    assert main(["cue", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err, err
    assert not (tmp_path / "x.toml").exists()
