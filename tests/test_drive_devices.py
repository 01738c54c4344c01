"""Device snapshots -> cockpit inputs: keyboard, gamepad and wheel profiles, calibration, SDL."""

import math

import pytest

from singletrack.drive import devices as dev
from singletrack.signals import U

LIMITS = dev.VehicleLimits(max_road_wheel_angle_deg=33.0, steering_ratio=15.5, wheelbase_m=2.76)


def snap(keys=(), pads=(), seq=0, os_name="linux"):
    return dev.Snapshot(seq, True, frozenset(keys), list(pads), os_name)


def pad(id_, axes, buttons=(), mapping=""):
    return dev.Pad(id_, mapping, list(axes), list(buttons))


def mapper(store=None):
    return dev.ControlMapper(LIMITS, store)


def test_defaults_key_on_automatic_in_drive():
    u = mapper().map(snap(), 0.0)
    assert (u[U.CONTACT_KEY], u[U.GEAR_TYPE_SWITCH], u[U.AUTOMATIC_GEAR]) == (1.0, 1.0, 6.0)
    assert u[U.THROTTLE_PEDAL] == u[U.BRAKE_PEDAL] == u[U.STEERING_WHEEL] == 0.0


def test_arrows_drive_at_once():
    m = mapper()
    u = m.map(snap(["ArrowUp"]), 0.0)
    assert u[U.THROTTLE_PEDAL] == 1.0 and u[U.BRAKE_PEDAL] == 0.0
    u = m.map(snap(["ArrowDown", "Space"]), 0.01)
    assert u[U.THROTTLE_PEDAL] == 0.0 and u[U.BRAKE_PEDAL] == 1.0 and u[U.HANDBRAKE] == 1.0


def test_keyboard_steering_is_rate_limited_and_self_centres():
    m = mapper()
    m.map(snap(), 0.0)
    t = 0.0
    for _ in range(25):  # 0.25 s of Left at rest: 1.6 /s * 0.25 s
        t += 0.01
        u = m.map(snap(["ArrowLeft"]), t)
    assert u[U.STEERING_WHEEL] == pytest.approx(0.4, abs=1e-9)
    for _ in range(10):  # released: back at 3 /s for 0.1 s
        t += 0.01
        u = m.map(snap(), t)
    assert u[U.STEERING_WHEEL] == pytest.approx(0.1, abs=1e-9)
    for _ in range(10):
        t += 0.01
        u = m.map(snap(), t)
    assert u[U.STEERING_WHEEL] == 0.0  # centred, not past it


def test_keyboard_steering_limit_shrinks_with_speed():
    m = mapper()
    m.speed_mps = 15.0
    t = 0.0
    for _ in range(200):
        t += 0.01
        u = m.map(snap(["ArrowRight"]), t)
    # 1.4 * L * 9 m/s^2 / v^2 of road-wheel angle, as a fraction of the 33 deg lock
    expected = 1.4 * 2.76 * 9.0 / 15.0**2 / math.radians(33.0)
    assert u[U.STEERING_WHEEL] == pytest.approx(-expected, rel=1e-12)


def test_gear_keys_and_edges():
    m = mapper()
    u = m.map(snap(["KeyR"]), 0.0)
    assert u[U.AUTOMATIC_GEAR] == -1.0
    u = m.map(snap(["KeyR"]), 0.01)  # still held: no second action
    u = m.map(snap(["KeyN"]), 0.02)
    assert u[U.AUTOMATIC_GEAR] == 0.0
    u = m.map(snap(["KeyD"]), 0.03)
    assert u[U.AUTOMATIC_GEAR] == 6.0
    m.engaged_gear = 3
    u = m.map(snap(["KeyM"]), 0.04)
    assert u[U.GEAR_TYPE_SWITCH] == 0.0 and u[U.MANUAL_GEAR_STICK] == 3.0
    for i, k in enumerate(["KeyA", "", "KeyA", "", "KeyA", "", "KeyA"]):  # four presses: 4, 5, 6, 6
        u = m.map(snap([k] if k else []), 0.05 + 0.01 * i)
    assert u[U.MANUAL_GEAR_STICK] == 6.0
    u = m.map(snap(["KeyZ"]), 0.2)
    assert u[U.MANUAL_GEAR_STICK] == 5.0
    u = m.map(snap(["KeyC"]), 0.21)
    assert u[U.CLUTCH_PEDAL] == 1.0
    u = m.map(snap([]), 0.31)  # let go: the pedal comes up at 2 /s
    assert u[U.CLUTCH_PEDAL] == pytest.approx(0.8)
    u = m.map(snap(["KeyC"]), 0.32)
    u = m.map(snap(["KeyK"]), 0.33)
    assert u[U.CONTACT_KEY] == 0.0
    u = m.map(snap(["Backspace"]), 0.34)
    assert u[U.RESET_BUTTON] == 1.0
    u = m.map(snap([]), 0.35)
    assert u[U.RESET_BUTTON] == 0.0 and u[U.CONTACT_KEY] == 0.0
    assert u[U.CLUTCH_PEDAL] == pytest.approx(1.0 - 2.0 * 0.03)


def test_standard_gamepad():
    m = mapper()
    axes = [-0.5, 0.0, 0.0, 0.0]
    buttons = [0.0] * 17
    buttons[7] = 0.5  # right trigger
    buttons[6] = 0.02  # left trigger inside its dead zone
    u = m.map(snap(pads=[pad("Xbox 360 Controller (XInput STANDARD GAMEPAD)", axes, buttons, "standard")]), 0.0)
    assert u[U.STEERING_WHEEL] == pytest.approx((0.5 - 0.08) / (1 - 0.08))  # stick left = steer left (+)
    assert u[U.THROTTLE_PEDAL] == pytest.approx((0.5 - 0.03) / (1 - 0.03))
    assert u[U.BRAKE_PEDAL] == 0.0
    assert m.devices[0]["profile"] == "standard"


def test_logitech_wheel_linux_and_windows_layouts():
    lin = "Logitech G29 Driving Force Racing Wheel (Vendor: 046d Product: c24f)"
    m = mapper()
    # axes: wheel a quarter right, clutch released (+1), throttle floored (-1), brake half (0)
    u = m.map(snap(pads=[pad(lin, [-0.25 * -1, 1.0, -1.0, 0.0])]), 0.0)
    assert m.devices[0]["profile"] == "logitech_wheel_linux"
    assert u[U.STEERING_WHEEL] == pytest.approx(-0.25)
    assert u[U.THROTTLE_PEDAL] == 1.0
    assert u[U.BRAKE_PEDAL] == pytest.approx((0.5 - 0.02) / 0.98)
    assert u[U.CLUTCH_PEDAL] == 0.0
    win = "G920 Driving Force Racing Wheel for Xbox One (Vendor: 046d Product: c262)"
    m = mapper()
    axes = [0.0, -1.0, 1.0, 1.0, 1.0, 1.0, -1.0]  # throttle (1) and clutch (6) floored, brake (5) released
    u = m.map(snap(pads=[pad(win, axes)], os_name="windows"), 0.0)
    assert m.devices[0]["profile"] == "logitech_wheel_windows"
    assert (u[U.THROTTLE_PEDAL], u[U.BRAKE_PEDAL], u[U.CLUTCH_PEDAL]) == (1.0, 0.0, 1.0)


def test_paddles_shift_the_automatic_selector():
    wheel = "Logitech G29 Driving Force Racing Wheel (Vendor: 046d Product: c24f)"
    m = mapper()
    rest = [0.0, 1.0, 1.0, 1.0]
    down = [0.0] * 6
    down[5] = 1.0  # left paddle
    u = m.map(snap(pads=[pad(wheel, rest, down)]), 0.0)
    assert u[U.AUTOMATIC_GEAR] == 5.0
    u = m.map(snap(pads=[pad(wheel, rest, [0.0] * 6)]), 0.01)
    u = m.map(snap(pads=[pad(wheel, rest, down)]), 0.02)
    assert u[U.AUTOMATIC_GEAR] == 4.0


def test_steering_ratio_setting(tmp_path):
    wheel = "Logitech G29 Driving Force Racing Wheel (Vendor: 046d Product: c24f)"
    store = dev.DeviceStore(tmp_path / "devices.json")
    store.set_settings(wheel, dev.Settings(steering_ratio=15.0))
    m = mapper(store)
    u = m.map(snap(pads=[pad(wheel, [0.1, 1.0, 1.0, 1.0])]), 0.0)  # 45 deg of the 450 deg half lock, right
    assert u[U.STEERING_WHEEL] == pytest.approx(-(45.0 / 15.0) / 33.0)


def test_calibration_finds_axes_and_is_stored(tmp_path):
    device = "Some Wheel (Vendor: 1234 Product: 5678)"
    rest = [0.02, 0.0, -1.0, 1.0]
    samples = {
        "rest": rest,
        "left": [-0.97, 0.0, -1.0, 1.0],
        "right": [0.99, 0.0, -1.0, 1.0],
        "throttle": [0.02, 0.0, -1.0, -0.9],  # axis 3 from +1 to -0.9
        "brake": [0.02, 0.0, 0.8, 1.0],  # axis 2 from -1 to +0.8 (not inverted)
    }
    cal = dev.calibrate(samples)
    assert cal.steering == dev.Steering(0, -0.97, 0.02, 0.99)
    assert cal.throttle == dev.Analog("axis", 3, 1.0, -0.9)
    assert cal.brake == dev.Analog("axis", 2, -1.0, 0.8)
    assert cal.clutch is None
    path = tmp_path / "cfg" / "devices.json"
    dev.DeviceStore(path).set_calibration(device, cal)
    store = dev.DeviceStore(path)  # read back from the file
    assert store.calibrations[device] == cal
    m = mapper(store)
    u = m.map(snap(pads=[pad(device, [-0.97, 0.0, -0.1, 0.05])]), 0.0)
    assert u[U.STEERING_WHEEL] == 1.0
    throttle = (0.05 - 1.0) / (-0.9 - 1.0)
    assert u[U.THROTTLE_PEDAL] == pytest.approx((throttle - 0.02) / 0.98)
    brake = (-0.1 + 1.0) / 1.8
    assert u[U.BRAKE_PEDAL] == pytest.approx((brake - 0.02) / 0.98)
    assert m.devices[0]["calibrated"] is True


def test_calibration_errors_name_the_step():
    with pytest.raises(dev.DeviceError, match="throttle"):
        dev.calibrate({"rest": [0.0, 1.0], "throttle": [0.0, 0.95]})
    with pytest.raises(dev.DeviceError, match="rest"):
        dev.calibrate({"throttle": [0.0, 1.0]})
    with pytest.raises(dev.DeviceError, match="'left' and the 'right'"):
        dev.calibrate({"rest": [0.0], "left": [1.0]})


def test_config_dir_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("SINGLETRACK_CONFIG_DIR", str(tmp_path))
    assert dev.DeviceStore().path == tmp_path / "devices.json"


def test_bad_store_file_is_one_line(tmp_path):
    p = tmp_path / "devices.json"
    p.write_text('{"devices": {"x": {"settings": {"lock_deg": 5}}}}')
    with pytest.raises(dev.DeviceError, match="lock_deg"):
        dev.DeviceStore(p)


@pytest.mark.parametrize(
    "bad, field",
    [
        ({"seq": -1}, "seq"),
        ({"keys": "ArrowUp"}, "keys"),
        ({"pads": [{"id": "x", "axes": [float("nan")]}]}, "axes"),
        ({"pads": [{"id": "x", "buttons": [2]}]}, "buttons"),
        ({"pads": [{"id": 5}]}, "id"),
        ([], "object"),
    ],
)
def test_bad_snapshots_are_refused_with_the_field(bad, field):
    with pytest.raises(dev.DeviceError, match=field):
        dev.parse_snapshot(bad)


class FakeJoystick:
    """A virtual SDL device with pygame-ce's Joystick methods."""

    def __init__(self, name, axes, buttons):
        self.name, self.axes, self.buttons = name, axes, buttons

    def get_name(self):
        return self.name

    def get_guid(self):
        return "030000006d0400004fc2000011010000"

    def get_numaxes(self):
        return len(self.axes)

    def get_axis(self, i):
        return self.axes[i]

    def get_numbuttons(self):
        return len(self.buttons)

    def get_button(self, i):
        return self.buttons[i]


def test_sdl_joystick_maps_like_the_browser():
    axes = [0.3, 1.0, -0.2, 1.0]
    buttons = [0] * 25
    js = FakeJoystick("Logitech G29 Driving Force Racing Wheel", axes, buttons)
    sdl = dev.sdl_snapshot([js], os_name="linux")
    assert sdl.pads[0].id.startswith("Logitech G29 Driving Force Racing Wheel (0300")
    browser = snap(pads=[pad("Logitech G29 Driving Force Racing Wheel (Vendor: 046d Product: c24f)", axes, buttons)])
    a = mapper().map(sdl, 0.0).copy()
    b = mapper().map(browser, 0.0).copy()
    assert (a == b).all()
    assert a[U.THROTTLE_PEDAL] == pytest.approx((0.6 - 0.02) / 0.98)


class FakeSdl:
    """The few PySDL2 joystick functions SdlPads uses, over one virtual device."""

    SDL_INIT_JOYSTICK = 0x200

    class Guid:
        data = bytes(range(16))

    def __init__(self, axes, buttons):
        self.axes, self.buttons, self.updates, self.closed = axes, buttons, 0, []

    def SDL_Init(self, flags):  # noqa: N802 (SDL's names)
        return 0

    def SDL_NumJoysticks(self):  # noqa: N802
        return 1

    def SDL_JoystickOpen(self, i):  # noqa: N802
        return "js0"

    def SDL_JoystickName(self, js):  # noqa: N802
        return b"USB Gamepad"

    def SDL_JoystickGetGUID(self, js):  # noqa: N802
        return self.Guid()

    def SDL_JoystickNumAxes(self, js):  # noqa: N802
        return len(self.axes)

    def SDL_JoystickGetAxis(self, js, i):  # noqa: N802
        return self.axes[i]

    def SDL_JoystickNumButtons(self, js):  # noqa: N802
        return len(self.buttons)

    def SDL_JoystickGetButton(self, js, i):  # noqa: N802
        return self.buttons[i]

    def SDL_JoystickUpdate(self):  # noqa: N802
        self.updates += 1

    def SDL_JoystickClose(self, js):  # noqa: N802
        self.closed.append(js)


def test_sdl_pads_read_raw_int16_axes():
    buttons = [0] * 10
    buttons[7] = 1  # throttle of the generic gamepad profile
    fake = FakeSdl([-32768, 0], buttons)
    pads = dev.SdlPads(fake)
    got = pads.poll()
    assert fake.updates == 1
    assert got[0].id == "USB Gamepad (000102030405060708090a0b0c0d0e0f)"
    assert got[0].axes == [-1.0, 0.0] and got[0].buttons[7] == 1.0
    u = mapper().map(dev.Snapshot(0, True, frozenset(), got, "linux"), 0.0)
    assert u[U.STEERING_WHEEL] == 1.0  # stick full left, through the dead zone
    assert u[U.THROTTLE_PEDAL] == 1.0
    pads.close()
    assert fake.closed == ["js0"]
