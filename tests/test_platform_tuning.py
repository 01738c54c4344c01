"""The platform file carries the cue's tuning ([washout], [tilt], [limits]): the built-in
keeps today's cue bit for bit, a rig file's tables change the cue as the documented
filter says, bad tables are one-line errors, and ``cue``, ``serve --motion`` and
``drive --motion`` take ``--platform FILE``."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import singletrack
from realtime_helpers import Receiver
from singletrack.cli import build_parser, main
from singletrack.errors import ParameterError
from singletrack.motion.commands import cue_drive, motion_platform
from singletrack.motion.cue import CUE_COLUMNS, Cue, CueSettings, head_position
from singletrack.motion.platform import load_platform
from singletrack.motion.washout import CUEING_TABLES, WashoutParams
from singletrack.params import load_vehicle
from singletrack.signals import OUTPUT_NAMES

ROOT = Path(__file__).resolve().parents[1]
BUILTIN = ROOT / "src" / "singletrack" / "data" / "platforms" / "generic_hexapod.toml"
C = {n: i for i, n in enumerate(CUE_COLUMNS)}
DT = 0.01


def geometry_only() -> str:
    """The built-in platform file without its cueing tables."""
    text = BUILTIN.read_text()
    return text[: text.index("# The cue's tuning")]


def rig(tmp_path, tables: str, name: str = "test rig") -> Path:
    path = tmp_path / "rig.toml"
    path.write_text(geometry_only().replace('name = "generic', f'name = "{name}, generic') + tables)
    return path


FAST_SURGE = "[washout]\nsurge_hp_omega_radps = 3.0\n"


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def surge_step_rows(accel_mps2: float, t_step_s: float = 0.5, duration_s: float = 20.0) -> np.ndarray:
    """Output rows of a car on a flat road whose longitudinal acceleration steps at t_step_s."""
    n = int(round(duration_s / DT)) + 1
    rows = np.zeros((n, len(OUTPUT_NAMES)))
    rows[:, OUTPUT_NAMES.index("time_s")] = np.arange(n) * DT
    rows[int(round(t_step_s / DT)) :, OUTPUT_NAMES.index("ax_mps2")] = accel_mps2
    return rows


def surge_by_hand(k: float, w: float, wb: float, a: float, t: np.ndarray) -> np.ndarray:
    """Step response of k s / ((s + w)^2 (s + wb)) (zeta = 1) to a step of a, by partial
    fractions: k a [e^(-wb t) - e^(-w t)] / (w - wb)^2 - k a t e^(-w t) / (w - wb)."""
    alpha = 1.0 / (w - wb) ** 2
    return k * a * (alpha * (np.exp(-wb * t) - np.exp(-w * t)) - t * np.exp(-w * t) / (w - wb))


def test_builtin_platform_carries_todays_defaults_and_the_cue_is_unchanged():
    builtin = load_platform()
    assert builtin.washout == WashoutParams()
    text = BUILTIN.read_text()
    for section, key, *_ in CUEING_TABLES:
        assert re.search(rf"^{key} = ", text[text.index(f"[{section}]") :], re.M), (section, key)
    res = singletrack.simulate("test1")
    rows = np.ascontiguousarray(res.data[:30000])
    dt = float(res.meta["dt_s"])
    # before: the old API default, the settings given in code, independent of the file's tables
    before = Cue(dt, settings=CueSettings(washout=WashoutParams())).run(rows)
    after = Cue(dt).run(rows)
    assert np.array_equal(_bits(before), _bits(after))
    assert np.abs(after[:, C["surge_m"]]).max() > 0.05 and np.abs(after[:, C["pitch_deg"]]).max() > 5.0  # it moved


def test_a_platform_file_without_the_tables_gets_the_defaults(tmp_path):
    path = tmp_path / "bare.toml"
    path.write_text(geometry_only())
    assert load_platform(path).washout == WashoutParams()
    partial = load_platform(rig(tmp_path, FAST_SURGE + "[limits]\ntilt_angle_deg = 5\n"))
    assert partial.washout == replace(
        WashoutParams(), surge=replace(WashoutParams().surge, w_rad_s=3.0), tilt_angle_limit_deg=5.0
    )


def test_a_faster_surge_washout_gives_the_documented_shorter_stroke(tmp_path):
    a = 0.5
    rows = surge_step_rows(a)
    bare = CueSettings(limits=False)  # the filters alone: the input scaling shrinks a 0.5 m/s^2 step by 1 %
    fast = Cue(DT, rig(tmp_path, FAST_SURGE), settings=bare).run(rows)
    slow = Cue(DT, settings=bare).run(rows)
    t = rows[:, 0] - 0.5
    on = t >= 0.0
    for table, w in ((slow, 1.5), (fast, 3.0)):
        assert (table[:, C["limiter_scale"]] == 1.0).all()  # the limiter leaves it alone
        surge = table[:, C["surge_m"]]
        assert np.abs(surge[~on]).max() == 0.0
        np.testing.assert_allclose(surge[on], surge_by_hand(0.3, w, 0.5, a, t[on]), rtol=1e-9, atol=1e-12)
        assert abs(surge[-1]) < 1e-3 * np.abs(surge).max()  # washed back to neutral
    # by hand (zero of the derivative, e^(-t)(1 + 3t) = 1 for w = 1.5): the peak of 1.5/0.5 rad/s
    # is 0.03285 m at t = 1.904 s after the step; of 3/0.5 rad/s 0.01055 m at t = 1.167 s
    assert np.abs(slow[:, C["surge_m"]]).max() == pytest.approx(0.03285, abs=2e-5)
    assert np.abs(fast[:, C["surge_m"]]).max() == pytest.approx(0.01055, abs=2e-5)
    legs = slice(C["leg1_m"], C["leg6_m"] + 1)
    neutral = load_platform().neutral_legs()
    assert np.abs(fast[:, legs] - neutral).max() < np.abs(slow[:, legs] - neutral).max()
    # the tilt (same [tilt] and [limits]) is unchanged
    assert np.array_equal(_bits(fast[:, C["pitch_deg"]]), _bits(slow[:, C["pitch_deg"]]))


@pytest.mark.parametrize(
    "tables, message",
    [
        (
            "[washout]\nsurge_hp_omega_radps = -1\n",
            r"rig.toml: washout.surge_hp_omega_radps = -1: out of range, allowed \[0.001, 50\]",
        ),
        ("[tilt]\ngain_y = 11.0\n", r"rig.toml: tilt.gain_y = 11.0: out of range, allowed \[0, 10\]"),
        ("[limits]\ntilt_rate_dps = nan\n", r"rig.toml: limits.tilt_rate_dps = nan: out of range, allowed \[0, 90\]"),
        ("[limits]\ntilt_angle_deg = true\n", r"limits.tilt_angle_deg = True: out of range, allowed \[0, 45\]"),
        ('[washout]\nyaw_hp_zeta = "1"\n', r"washout.yaw_hp_zeta = '1': out of range, allowed \[0.05, 5\]"),
        (
            "[washout]\nsurge_omega_radps = 2.0\n",
            r"rig.toml: unknown key washout.surge_omega_radps \(allowed in \[washout\]: surge_gain, ",
        ),
        ("[tilt]\nrate_dps = 2.0\n", r"unknown key tilt.rate_dps \(allowed in \[tilt\]: gain_x, gain_y, "),
        ("[cueing]\nmethod = 'mpc'\n", r"rig.toml: unknown section \[cueing\]"),
    ],
)
def test_bad_cueing_tables_are_one_line_naming_file_key_value_range(tmp_path, tables, message):
    with pytest.raises(ParameterError) as err:
        load_platform(rig(tmp_path, tables))
    text = str(err.value)
    assert "\n" not in text and len(err.value.problems) == 1
    assert re.search(message, text), text


def test_a_bad_table_through_the_cli_is_one_line_and_exit_2(tmp_path, capsys):
    csv = write_run_csv(tmp_path, surge_step_rows(0.5, duration_s=2.0))
    bad = rig(tmp_path, "[limits]\ntilt_acc_dps2 = 0\n")
    assert main(["cue", str(csv), "--platform", str(bad), "--out", str(tmp_path / "cue"), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "limits.tilt_acc_dps2 = 0: out of range, allowed [0.001, 1000]" in err
    assert not (tmp_path / "cue" / "drive_cue.csv").exists()


def write_run_csv(tmp_path, rows: np.ndarray) -> Path:
    path = tmp_path / "drive.csv"
    lines = [",".join(OUTPUT_NAMES)] + [",".join(repr(float(x)) for x in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_cue_platform_uses_the_rig_and_its_metadata_names_it(tmp_path, capsys):
    rows = surge_step_rows(0.5, duration_s=10.0)
    csv = write_run_csv(tmp_path, rows)
    path = rig(tmp_path, FAST_SURGE + "[tilt]\ngain_x = 0.4\n", name="fast surge rig")
    out = tmp_path / "cue"
    assert main(["cue", str(csv), "--platform", str(path), "--out", str(out), "--no-plot"]) == 0
    summary = json.loads((out / "drive_cue.json").read_text())
    assert summary["platform"].startswith("fast surge rig")
    assert summary["platform_file"] == str(path)
    assert summary["cueing"] == "classical"
    assert summary["platform_tables"]["washout"]["surge_hp_omega_radps"] == 3.0
    assert summary["platform_tables"]["washout"]["sway_hp_omega_radps"] == 1.0  # a default
    assert summary["platform_tables"]["tilt"]["gain_x"] == 0.4
    assert summary["platform_tables"]["limiter"]["knee"] == 0.8
    assert summary["washout"]["surge"]["w_rad_s"] == 3.0 and summary["washout"]["tilt_gain_x"] == 0.4
    table = np.loadtxt(out / "drive_cue.csv", delimiter=",", skiprows=1)
    car = load_vehicle(None)
    direct = Cue(DT, path, head_position(car), float(car.get("environment.gravity_mps2"))).run(rows)
    assert np.array_equal(_bits(table), _bits(direct))
    builtin = Cue(DT, None, head_position(car), float(car.get("environment.gravity_mps2"))).run(rows)
    assert np.abs(table[:, C["surge_m"]]).max() < 0.6 * np.abs(builtin[:, C["surge_m"]]).max()
    assert main(["cue", str(csv), "--cueing", "mpc", "--out", str(out / "mpc"), "--no-plot"]) == 0
    assert json.loads((out / "mpc" / "drive_cue.json").read_text())["cueing"] == "mpc"


DRIVE = {
    "name": "rig_live",
    "duration_s": 2.0,
    "initial": {"vx_mps": 20.0, "gear": 4},
    "inputs": {
        "manual_gear_stick": 4,
        "throttle_pedal": [[0, 0.3], [0.6, 0.3], [0.7, 0.0]],
        "brake_pedal": [[0, 0], [0.8, 0], [0.9, 0.6]],
        "steer_deg": [[0, 0], [0.3, 2.0], [0.9, -2.0], [1.4, 0.0]],
    },
}


def test_serve_motion_platform_live_cue_equals_offline_cue_platform(tmp_path):
    import struct

    from singletrack.realtime.cockpit import run_cockpit
    from singletrack.realtime.log import read_log
    from singletrack.scenario import scenario_from_dict

    fmt = struct.Struct("<4sHHIIII25d")  # docs/protocol.md, "Motion cue datagram"
    path = rig(tmp_path, FAST_SURGE + "[limits]\ntilt_rate_dps = 2.0\n", "live rig")
    log = tmp_path / "live.csv"
    rx = Receiver()
    cmd = [
        sys.executable, "-m", "singletrack.cli", "serve", "--listen", "127.0.0.1:0", "--clock", "external",
        "--motion", "--platform", str(path), "--cueing", "classical",
        "--cue-send", f"{rx.address[0]}:{rx.address[1]}", "--log", str(log), "--quiet",
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        line = proc.stdout.readline()
        m = re.search(r"listening on ([\d.]+):(\d+)", line)
        assert m, f"no listening line: {line!r}"
        run_cockpit(scenario_from_dict(DRIVE, "<test>"), (m.group(1), int(m.group(2))), timeout_s=2.0)
    finally:
        proc.terminate()
        proc.wait(20)
        rx.stop()
    packets = [fmt.unpack(d) for d in rx.datagrams if len(d) == fmt.size]
    packets = [p for p in packets if not p[4] & (1 << 7)]  # the fade after SIGTERM (FLAG_FADE_OUT) is not logged
    live = np.array([p[7:] for p in packets])
    assert live.shape == (int(round(DRIVE["duration_s"] / 0.001)) + 1, 25)
    meta = read_log(log).meta
    assert meta["motion_platform"].startswith("live rig") and meta["motion_platform_file"] == str(path)
    offline = np.loadtxt(cue_drive(log, platform=path, out=tmp_path / "rig", plot=False)[0], delimiter=",", skiprows=1)
    from singletrack.realtime.motion_hook import CUE_FIELDS  # the datagram's 25 columns, docs/protocol.md

    assert np.array_equal(_bits(live), _bits(offline[:, [C[n] for n in CUE_FIELDS]]))
    builtin = np.loadtxt(cue_drive(log, out=tmp_path / "builtin", plot=False)[0], delimiter=",", skiprows=1)
    assert not np.array_equal(live[:, C["surge_m"]], builtin[:, C["surge_m"]])  # the rig's washout, not the built-in's


def test_drive_motion_platform_passes_through_to_the_serve_child(tmp_path, capsys):
    from singletrack.drive.commands import server_passthrough

    parser = build_parser()
    args = parser.parse_args(["drive", "--motion", "--platform", "rig.toml", "--cueing", "classical"])
    extra = server_passthrough(args)
    assert extra == ["--motion", "--platform", "rig.toml", "--cueing", "classical"]
    served = parser.parse_args(["serve", *extra])
    assert motion_platform(served.motion, served.platform) == "rig.toml" and served.cueing == "classical"
    assert server_passthrough(parser.parse_args(["drive"])) == []
    # refused before anything starts: one line, exit 2
    for argv, message in (
        (["drive", "--platform", "rig.toml", "--no-browser"], "--platform rig.toml: needs --motion"),
        (["drive", "--motion", "a.toml", "--platform", "b.toml"], "--motion a.toml and --platform b.toml"),
        (["serve", "--platform", "rig.toml"], "--platform rig.toml: needs --motion"),
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and message in err, (argv, err)


def test_motion_doc_lists_every_key_with_unit_range_and_default():
    text = (ROOT / "docs" / "motion.md").read_text()
    section = text[text.index("## The cueing tables") :]
    defaults = load_platform().washout
    from singletrack.motion.washout import washout_tables

    values = washout_tables(defaults)
    for table, key, lo, hi, unit, _target in CUEING_TABLES:
        cells = [rf"`\[{table}\]`", f"`{key}`", re.escape(unit), rf"\[{lo:g}, {hi:g}\]", f"{values[table][key]:g}"]
        row = r"\|\s*" + r"\s*\|\s*".join(cells) + r"\s*\|"
        assert re.search(row, section), (table, key)
