"""Force feedback: the model's ``steering_torque_nm`` on a wheel's constant-force effect.

The model gives the steering-wheel torque (the front aligning torque through the steering
ratio, + = counter-clockwise, see docs/model.md). What the driver's hands feel is

    tau = gain * steering_torque_nm - damping * d(theta_wheel)/dt,   |tau| <= torque_limit_nm

(the damping term stands in for the steering column's friction and keeps a strong wheel
from oscillating), sent as the level of an SDL constant-force effect,
level = tau / device_max_torque_nm in [-1, 1] (SDL: -32767 ... 32767).

SDL's haptic API is reached through PySDL2 (the ``sdl`` extra). Without it, without a
wheel, or with a wheel that has no constant-force effect, :func:`open_backend` returns the
:class:`NullBackend` and says why once: driving works the same, without feedback.
"""

from __future__ import annotations

import ctypes
import logging
import math
from dataclasses import dataclass
from typing import Any, Protocol

from ..errors import SingletrackError

logger = logging.getLogger("singletrack.drive")

SDL_LEVEL_MAX = 32767


class FfbUnavailable(SingletrackError, RuntimeError):
    """No force feedback here (no library, no wheel, no constant-force effect)."""


@dataclass(frozen=True)
class FfbSettings:
    gain: float = 1.0  # of the model's steering torque
    damping_nms_per_rad: float = 0.05  # on the wheel's angular rate [N m s/rad]
    torque_limit_nm: float = 2.0  # at the wheel rim, after gain and damping
    device_max_torque_nm: float = 2.2  # what the device gives at level 1 (G29 class about 2.2 N m)
    invert: bool = False  # for a device whose positive constant force turns clockwise

    def check(self) -> None:
        for name in ("gain", "damping_nms_per_rad", "torque_limit_nm", "device_max_torque_nm"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise FfbUnavailable(f"ffb {name} = {v!r}: must be a finite number >= 0")
        if self.device_max_torque_nm <= 0:
            raise FfbUnavailable("ffb device_max_torque_nm must be > 0")


def wheel_torque_nm(steering_torque_nm: float, wheel_rate_radps: float, s: FfbSettings) -> float:
    """Torque to put on the rim [N m], + = counter-clockwise: gain, damping, limit."""
    tau = s.gain * steering_torque_nm - s.damping_nms_per_rad * wheel_rate_radps
    return max(-s.torque_limit_nm, min(s.torque_limit_nm, tau))


def effect_level(tau_nm: float, s: FfbSettings) -> int:
    """SDL constant-force level (-32767 ... 32767) for a rim torque."""
    level = tau_nm / s.device_max_torque_nm * (-1.0 if s.invert else 1.0)
    return int(round(max(-1.0, min(1.0, level)) * SDL_LEVEL_MAX))


class HapticBackend(Protocol):
    name: str

    def set_level(self, level: int) -> None: ...

    def close(self) -> None: ...


class NullBackend:
    """No wheel: levels go nowhere."""

    name = "none"

    def __init__(self, reason: str = ""):
        self.reason = reason
        self.last_level = 0

    def set_level(self, level: int) -> None:
        self.last_level = level

    def close(self) -> None:
        pass


class SdlHapticBackend:
    """One constant-force effect on an SDL joystick, updated in place.

    ``sdl`` is the ``sdl2`` module of PySDL2 (or a stand-in with the same functions, for
    tests). Direction: cartesian +x, which SDL defines as a force coming from the right,
    i.e. pushing the rim anticlockwise for a positive level.
    """

    def __init__(self, sdl: Any = None, joystick_index: int = 0):
        if sdl is None:
            try:
                import sdl2 as sdl  # type: ignore[import-not-found, no-redef]
            except ImportError:
                raise FfbUnavailable("force feedback needs PySDL2: pip install 'singletrack[sdl]'") from None
        self.sdl = sdl
        self._js = self._haptic = None
        self._effect_id = -1
        if sdl.SDL_Init(sdl.SDL_INIT_JOYSTICK | sdl.SDL_INIT_HAPTIC) != 0:
            raise FfbUnavailable(f"SDL could not start its joystick and haptic parts: {_sdl_error(sdl)}")
        n = sdl.SDL_NumJoysticks()
        if not 0 <= joystick_index < n:
            raise FfbUnavailable(f"no wheel for force feedback: SDL sees {max(n, 0)} joystick(s)")
        self._js = sdl.SDL_JoystickOpen(joystick_index)
        self.name = _text(sdl.SDL_JoystickName(self._js))
        if sdl.SDL_JoystickIsHaptic(self._js) != 1:
            self.close()
            raise FfbUnavailable(f"{self.name}: no force feedback (SDL_JoystickIsHaptic)")
        self._haptic = sdl.SDL_HapticOpenFromJoystick(self._js)
        if not self._haptic or not sdl.SDL_HapticQuery(self._haptic) & sdl.SDL_HAPTIC_CONSTANT:
            self.close()
            raise FfbUnavailable(f"{self.name}: no constant-force effect")
        eff = sdl.SDL_HapticEffect()
        eff.type = sdl.SDL_HAPTIC_CONSTANT
        eff.constant.type = sdl.SDL_HAPTIC_CONSTANT
        eff.constant.direction.type = sdl.SDL_HAPTIC_CARTESIAN
        eff.constant.direction.dir[0] = 1
        eff.constant.length = sdl.SDL_HAPTIC_INFINITY
        eff.constant.level = 0
        self._effect = eff
        self._effect_id = sdl.SDL_HapticNewEffect(self._haptic, ctypes.byref(eff))
        if self._effect_id < 0:
            self.close()
            raise FfbUnavailable(f"{self.name}: SDL_HapticNewEffect failed: {_sdl_error(sdl)}")
        sdl.SDL_HapticRunEffect(self._haptic, self._effect_id, 1)
        self.last_level = 0

    def set_level(self, level: int) -> None:
        if level == self.last_level or self._effect_id < 0:
            return
        self._effect.constant.level = level
        self.sdl.SDL_HapticUpdateEffect(self._haptic, self._effect_id, ctypes.byref(self._effect))
        self.last_level = level

    def close(self) -> None:
        sdl = self.sdl
        if self._haptic:
            if self._effect_id >= 0:
                sdl.SDL_HapticStopEffect(self._haptic, self._effect_id)
                sdl.SDL_HapticDestroyEffect(self._haptic, self._effect_id)
                self._effect_id = -1
            sdl.SDL_HapticClose(self._haptic)
            self._haptic = None
        if self._js:
            sdl.SDL_JoystickClose(self._js)
            self._js = None


def _text(b: Any) -> str:
    return b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b or "")


def _sdl_error(sdl: Any) -> str:
    try:
        return _text(sdl.SDL_GetError())
    except AttributeError:
        return "unknown"


def open_backend(sdl: Any = None, joystick_index: int = 0) -> HapticBackend:
    """The SDL backend, or the null one with the reason logged once."""
    try:
        return SdlHapticBackend(sdl, joystick_index)
    except FfbUnavailable as exc:
        logger.info("force feedback off: %s", exc)
        return NullBackend(str(exc))


class ForceFeedback:
    """Turns output frames into effect levels; the wheel's rate is taken from its angle."""

    def __init__(self, backend: HapticBackend, settings: FfbSettings | None = None):
        self.backend = backend
        self.settings = settings or FfbSettings()
        self.settings.check()
        self._theta_prev: float | None = None
        self._t_prev: float | None = None
        self.level = 0

    def update(self, steering_torque_nm: float, wheel_angle_rad: float, now_s: float) -> int:
        rate = 0.0
        if self._t_prev is not None and now_s > self._t_prev and self._theta_prev is not None:
            rate = (wheel_angle_rad - self._theta_prev) / (now_s - self._t_prev)
        self._theta_prev, self._t_prev = wheel_angle_rad, now_s
        tau = wheel_torque_nm(steering_torque_nm, rate, self.settings) if math.isfinite(steering_torque_nm) else 0.0
        self.level = effect_level(tau, self.settings)
        self.backend.set_level(self.level)
        return self.level

    def release(self) -> None:
        """No torque (no car under control)."""
        self._theta_prev = self._t_prev = None
        self.level = 0
        self.backend.set_level(0)

    def close(self) -> None:
        self.release()
        self.backend.close()
