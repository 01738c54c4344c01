"""Friction clutch (docs/reference/equations.md#clutch, eq. 1-1): capacity, slip torque, lock and unlock rules."""

import pytest

from singletrack.physics import clutch


def test_capacity_is_pedal_scaled_maximum():
    assert clutch.capacity(0.0, 320.0) == pytest.approx(320.0)
    assert clutch.capacity(0.25, 320.0) == pytest.approx(240.0)
    assert clutch.capacity(1.0, 320.0) == 0.0


def test_slipping_torque_goes_to_the_slower_side():
    assert clutch.slipping_torque(100.0, 200.0, 150.0) == 100.0
    assert clutch.slipping_torque(100.0, 150.0, 200.0) == -100.0
    assert clutch.slipping_torque(100.0, 150.0, 150.0) == 0.0


def test_thesis_clutch_is_eq_1_1():
    assert clutch.thesis_torque(0.3, 200.0) == pytest.approx(140.0)


def test_static_friction_margin_is_ten_percent():
    assert clutch.stays_locked(109.0, 100.0)
    assert clutch.stays_locked(-109.0, 100.0)
    assert not clutch.stays_locked(111.0, 100.0)
    assert not clutch.stays_locked(0.0, 0.0)  # an open clutch cannot be locked


def test_lock_when_slip_changes_sign_within_the_step():
    assert clutch.locks(5.0, -1.0)
    assert clutch.locks(5.0, 0.0)
    assert not clutch.locks(5.0, 1.0)
    assert not clutch.locks(-5.0, -1.0)


def test_automatic_clutch_opens_near_idle_and_is_full_when_locked():
    idle, launch = 78.5, 188.5
    assert clutch.automatic_capacity(idle, False, idle, launch, 180.0, 320.0) == 0.0
    assert clutch.automatic_capacity(launch, False, idle, launch, 180.0, 320.0) == pytest.approx(180.0)
    assert clutch.automatic_capacity(idle * 1.2, True, idle, launch, 180.0, 320.0) == 320.0
