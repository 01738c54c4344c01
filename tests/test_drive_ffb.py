"""Force feedback up to SDL's haptic API, with a stand-in for PySDL2; the wheel-less cases."""

import ctypes
import sys

import pytest

from singletrack.drive import ffb


class Direction(ctypes.Structure):
    _fields_ = [("type", ctypes.c_uint8), ("dir", ctypes.c_int32 * 3)]


class Constant(ctypes.Structure):
    _fields_ = [
        ("type", ctypes.c_uint16),
        ("direction", Direction),
        ("length", ctypes.c_uint32),
        ("delay", ctypes.c_uint16),
        ("button", ctypes.c_uint16),
        ("interval", ctypes.c_uint16),
        ("level", ctypes.c_int16),
    ]


class Effect(ctypes.Union):
    _fields_ = [("type", ctypes.c_uint16), ("constant", Constant)]


class FakeSdl:
    """SDL's haptic functions as PySDL2 names them, recording each call."""

    SDL_INIT_JOYSTICK, SDL_INIT_HAPTIC = 0x200, 0x1000
    SDL_HAPTIC_CONSTANT, SDL_HAPTIC_CARTESIAN, SDL_HAPTIC_INFINITY = 1, 1, 4294967295
    SDL_HapticEffect = Effect

    def __init__(self, joysticks=1, haptic=True, constant=True):
        self.n, self.haptic, self.constant, self.calls = joysticks, haptic, constant, []

    def _rec(self, *a):
        self.calls.append(a)

    def SDL_Init(self, flags):  # noqa: N802 (SDL's names)
        self._rec("init", flags)
        return 0

    def SDL_NumJoysticks(self):  # noqa: N802
        return self.n

    def SDL_JoystickOpen(self, i):  # noqa: N802
        return "js"

    def SDL_JoystickName(self, js):  # noqa: N802
        return b"Logitech G29 Driving Force Racing Wheel"

    def SDL_JoystickIsHaptic(self, js):  # noqa: N802
        return 1 if self.haptic else 0

    def SDL_HapticOpenFromJoystick(self, js):  # noqa: N802
        return "haptic"

    def SDL_HapticQuery(self, h):  # noqa: N802
        return self.SDL_HAPTIC_CONSTANT if self.constant else 0

    def SDL_HapticNewEffect(self, h, ref):  # noqa: N802
        c = ref._obj.constant
        self._rec("new", ref._obj.type, c.direction.type, list(c.direction.dir), c.length, c.level)
        return 7

    def SDL_HapticRunEffect(self, h, eid, iterations):  # noqa: N802
        self._rec("run", eid, iterations)

    def SDL_HapticUpdateEffect(self, h, eid, ref):  # noqa: N802
        self._rec("update", eid, ref._obj.constant.level)

    def SDL_HapticStopEffect(self, h, eid):  # noqa: N802
        self._rec("stop", eid)

    def SDL_HapticDestroyEffect(self, h, eid):  # noqa: N802
        self._rec("destroy", eid)

    def SDL_HapticClose(self, h):  # noqa: N802
        self._rec("close haptic")

    def SDL_JoystickClose(self, js):  # noqa: N802
        self._rec("close joystick")


def test_torque_gain_damping_and_limit_by_hand():
    s = ffb.FfbSettings(gain=0.5, damping_nms_per_rad=0.1, torque_limit_nm=1.0, device_max_torque_nm=2.0)
    assert ffb.wheel_torque_nm(2.0, 2.0, s) == pytest.approx(0.5 * 2.0 - 0.1 * 2.0)
    assert ffb.wheel_torque_nm(3.0, 2.0, s) == 1.0  # 1.3 limited to 1
    assert ffb.wheel_torque_nm(-9.0, 0.0, s) == -1.0
    assert ffb.effect_level(1.0, s) == round(0.5 * 32767)
    assert ffb.effect_level(-5.0, s) == -32767
    inv = ffb.FfbSettings(device_max_torque_nm=2.0, invert=True)
    assert ffb.effect_level(1.0, inv) == -round(0.5 * 32767)


def test_constant_force_effect_through_sdl():
    sdl = FakeSdl()
    backend = ffb.SdlHapticBackend(sdl)
    assert ("new", 1, 1, [1, 0, 0], 4294967295, 0) in sdl.calls  # constant, cartesian +x, infinite
    assert ("run", 7, 1) in sdl.calls
    s = ffb.FfbSettings(gain=1.0, damping_nms_per_rad=0.0, torque_limit_nm=10.0, device_max_torque_nm=2.2)
    f = ffb.ForceFeedback(backend, s)
    assert f.update(1.1, 0.0, 0.0) == round(0.5 * 32767)
    assert sdl.calls[-1] == ("update", 7, round(0.5 * 32767))
    n = len(sdl.calls)
    f.update(1.1, 0.0, 0.01)  # same level: no USB traffic
    assert len(sdl.calls) == n
    f.close()
    assert sdl.calls[-5:] == [("update", 7, 0), ("stop", 7), ("destroy", 7), ("close haptic",), ("close joystick",)]


def test_damping_uses_the_wheel_rate():
    backend = ffb.NullBackend()
    s = ffb.FfbSettings(gain=0.0, damping_nms_per_rad=0.2, torque_limit_nm=5.0, device_max_torque_nm=1.0)
    f = ffb.ForceFeedback(backend, s)
    f.update(0.0, 0.0, 0.0)
    level = f.update(0.0, 0.1, 0.05)  # 2 rad/s -> -0.4 N m -> -0.4 of the device's maximum
    assert level == round(-0.4 * 32767)
    assert backend.last_level == level


@pytest.mark.parametrize(
    "fake, why",
    [
        (FakeSdl(joysticks=0), "0 joystick"),
        (FakeSdl(haptic=False), "no force feedback"),
        (FakeSdl(constant=False), "no constant-force"),
    ],
)
def test_wheel_less_cases_fall_back_cleanly(fake, why):
    backend = ffb.open_backend(fake)
    assert isinstance(backend, ffb.NullBackend) and why in backend.reason
    f = ffb.ForceFeedback(backend)
    f.update(3.0, 0.0, 0.0)
    f.close()


def test_without_pysdl2(monkeypatch):
    monkeypatch.setitem(sys.modules, "sdl2", None)
    backend = ffb.open_backend()
    assert isinstance(backend, ffb.NullBackend) and "PySDL2" in backend.reason
