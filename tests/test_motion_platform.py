"""Hexapod platform: files and their errors, inverse kinematics against hand
calculations, and the stroke limiter (never outside, no jump)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from singletrack.errors import ParameterError
from singletrack.motion.platform import leg_lengths, limit_pose, load_platform, stroke_used

GOOD = """
schema_version = 1
name = "test rig"
[base]
joints_m = [[1, 0, 0], [0.5, 0.866, 0], [-0.5, 0.866, 0], [-1, 0, 0], [-0.5, -0.866, 0], [0.5, -0.866, 0]]
[platform]
joints_m = [[1, 0, 0], [0.5, 0.866, 0], [-0.5, 0.866, 0], [-1, 0, 0], [-0.5, -0.866, 0], [0.5, -0.866, 0]]
neutral_height_m = 1.0
head_position_m = [0.0, 0.0, 0.0]
[actuators]
min_length_m = 0.7
max_length_m = 1.3
"""


def write(tmp_path, text):
    p = tmp_path / "p.toml"
    p.write_text(text)
    return p


def problems(tmp_path, text) -> str:
    with pytest.raises(ParameterError) as exc:
        load_platform(write(tmp_path, text))
    return str(exc.value)


def test_builtin_platform_neutral_legs_are_mid_stroke():
    pf = load_platform()
    # every leg joins joints 1.0 m and 0.7 m from the centre, 30 deg apart in azimuth (hand calculation)
    horizontal = math.hypot(1.0 * math.cos(math.radians(15)) - 0.7 * math.cos(math.radians(45)),
                            1.0 * math.sin(math.radians(15)) - 0.7 * math.sin(math.radians(45)))  # fmt: skip
    assert pf.neutral_legs() == pytest.approx(np.full(6, math.hypot(horizontal, 0.85)), abs=1e-6)
    assert pf.neutral_legs() == pytest.approx(np.full(6, 1.0), abs=1e-4)
    assert (pf.leg_min_m, pf.leg_max_m) == (0.8, 1.2)


def test_heave_and_yaw_legs_by_hand(tmp_path):
    """Vertical legs (base joints under the platform joints): heave dz gives H + dz; yaw by psi
    about the head at the platform centre moves each top joint by 2 r sin(psi/2) sideways."""
    pf = load_platform(write(tmp_path, GOOD))
    g = pf.geometry()
    R, legs = np.empty((3, 3)), np.empty(6)
    zero = np.zeros(6)
    leg_lengths(g, zero, np.array([0, 0, 0.1, 0, 0, 0.0]), 1.0, R, legs)
    assert legs == pytest.approx(np.full(6, 1.1), abs=1e-12)
    psi = math.radians(20)
    leg_lengths(g, zero, np.array([0, 0, 0, 0, 0, psi]), 1.0, R, legs)
    assert legs == pytest.approx(np.full(6, math.hypot(1.0, 2 * math.sin(psi / 2))), abs=1e-4)  # 0.866 -> r = 1.0
    # half the pose with scale 0.5
    leg_lengths(g, zero, np.array([0, 0, 0.2, 0, 0, 0.0]), 0.5, R, legs)
    assert legs == pytest.approx(np.full(6, 1.1), abs=1e-12)


def test_roll_about_the_head_by_hand(tmp_path):
    """Head 0.5 m above the platform centre; roll phi about the head: the joint at
    (0, y) goes to (y cos - (-0.5) sin ...), computed here with a rotation matrix of its own."""
    text = GOOD.replace("head_position_m = [0.0, 0.0, 0.0]", "head_position_m = [0.0, 0.0, 0.5]")
    pf = load_platform(write(tmp_path, text))
    phi = math.radians(8)
    Rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]])
    head = np.array([0, 0, 1.0 + 0.5])
    expect = [
        np.linalg.norm(head + Rx @ (p - np.array([0, 0, 0.5])) - b)
        for p, b in zip(pf.platform_joints_m, pf.base_joints_m, strict=True)
    ]
    R, legs = np.empty((3, 3)), np.empty(6)
    leg_lengths(pf.geometry(), np.zeros(6), np.array([0, 0, 0, phi, 0, 0]), 1.0, R, legs)
    assert legs == pytest.approx(expect, abs=1e-12)


def test_limiter_keeps_legs_inside_and_is_continuous():
    pf = load_platform()
    g = pf.geometry()
    R, legs = np.empty((3, 3)), np.empty(6)
    tilt = np.zeros(6)
    last = None
    biggest_jump = 0.0
    for s in np.linspace(0.0, 3.0, 3001):  # from inside the stroke to three times too far
        rest = np.array([0.3, -0.2, 0.1, 0.1, 0.05, 0.3]) * s
        limit_pose(g, tilt.copy(), rest, R, legs)
        assert (legs > pf.leg_min_m).all() and (legs < pf.leg_max_m).all()
        if last is not None:
            biggest_jump = max(biggest_jump, float(np.abs(legs - last).max()))
        last = legs.copy()
    assert biggest_jump < 2e-3  # 1/1000 of the sweep moves a leg by millimetres, never jumps
    assert stroke_used(g, legs) > 0.9  # the sweep really reached the soft limit


def test_limiter_leaves_small_poses_alone_and_keeps_the_tilt():
    pf = load_platform()
    g = pf.geometry()
    R, legs = np.empty((3, 3)), np.empty(6)
    assert limit_pose(g, np.zeros(6), np.array([0.02, 0, 0, 0, 0, 0.0]), R, legs) == 1.0
    tilt = np.array([0, 0, 0, 0, math.radians(5), 0.0])
    scale = limit_pose(g, tilt, np.array([0.5, 0, 0, 0, 0, 0.0]), R, legs)
    assert 0.0 < scale < 1.0
    assert tilt[4] == math.radians(5)  # the tilt kept its angle (and so its rate limit)


@pytest.mark.parametrize(
    "old, new, message",
    [
        (
            "neutral_height_m = 1.0",
            "neutral_height_m = -1.0",
            r"platform.neutral_height_m = -1.0: out of range, allowed \[0.05, 20\]",
        ),
        (
            "min_length_m = 0.7",
            "min_length_m = 1.5",
            r"actuators.min_length_m = 1.5: must be less than actuators.max_length_m = 1.3",
        ),
        (
            "min_length_m = 0.7",
            "min_length_m = 1.05",
            r"leg 1 is 1 m long in the neutral pose .* must lie inside actuators \[1.05, 1.3\] m",
        ),
        (
            "head_position_m = [0.0, 0.0, 0.0]",
            "head_position_m = [0.0, 0.0]",
            r"platform.head_position_m = \[0.0, 0.0\]: must be \[x, y, z\]",
        ),
        (
            "[actuators]",
            "[actuators]\nspeed_mps = 1",
            r"unknown key actuators.speed_mps \(allowed in \[actuators\]: min_length_m, max_length_m\)",
        ),
        ("schema_version = 1", "schema_version = 2", r"schema_version = 2: must be the integer 1"),
        ("max_length_m = 1.3", "", r"missing key actuators.max_length_m"),
        (
            "[base]\njoints_m = [[1, 0, 0], ",
            "[base]\njoints_m = [[1, 0], ",
            r"base.joints_m\[0\] = \[1, 0\]: must be \[x, y, z\]",
        ),
    ],
)
def test_bad_platform_files_one_line_naming_key_value_range(tmp_path, old, new, message):
    assert old in GOOD
    text = problems(tmp_path, GOOD.replace(old, new))
    assert "\n" not in text
    assert str(tmp_path) in text
    import re

    assert re.search(message, text), text


def test_platform_not_found_and_not_toml(tmp_path):
    with pytest.raises(ParameterError, match="not a built-in platform .*generic_hexapod.* and no such file"):
        load_platform(tmp_path / "nope.toml")
    assert "not valid TOML" in problems(tmp_path, "name = ")
