"""Raw device snapshots -> the 16 cockpit inputs.

The page (and the optional SDL route) sends what the devices report, unprocessed: the
keys held, and for each game controller its id, axes and buttons. Everything a driver
would call "the mapping" happens here, once, so a wheel in the browser and the same wheel
through SDL drive the car the same way:

- a **profile** per device says which axis is the wheel, which the pedals (with their rest
  and full values, so inverted pedal axes are just rest = +1, full = -1) and which buttons
  shift, pull the handbrake, toggle the key and so on; built in: the W3C "standard"
  gamepad, Logitech G29/G920-class wheels as Linux and Windows report them, and a generic
  wheel fallback;
- a **calibration** (press each pedal, turn the wheel lock to lock) replaces the profile's
  axes for one device id and is stored in the user's config file (``devices.json``);
- **settings** per device: dead zones, the wheel's lock-to-lock angle and a steering ratio;
- the **keyboard** is a device too: the arrow keys steer through a rate limit with
  self-centring, so a key press turns the wheel smoothly instead of to full lock at once.

Conventions of the model (ISO 8855): ``steering_wheel`` +1 is full left lock.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import threading
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SingletrackError
from ..signals import INPUTS, N_INPUTS, U

KEYBOARD_ID = "keyboard"
#: Actions a button or key can trigger. Edge actions act once per press, held ones while held.
EDGE_ACTIONS = ("shift_up", "shift_down", "reverse", "drive", "neutral", "manual_toggle", "key_toggle")
HELD_ACTIONS = ("handbrake", "clutch", "reset", "throttle", "brake", "steer_left", "steer_right")
ACTIONS = EDGE_ACTIONS + HELD_ACTIONS
MAX_AXES = 32
MAX_BUTTONS = 64
MAX_PADS = 8
MAX_KEYS = 64
MAX_ID_CHARS = 200
#: Device entries the devices file holds at most (a new one beyond: forget one first).
MAX_DEVICES = 32
#: Size of the devices file at most [bytes]; 32 full entries take about a tenth of it.
MAX_DEVICE_FILE_BYTES = 256 * 1024

#: Keys by their ``KeyboardEvent.code`` (the physical key, US layout names).
KEYBOARD_KEYS: dict[str, str] = {
    "ArrowUp": "throttle",
    "ArrowDown": "brake",
    "ArrowLeft": "steer_left",
    "ArrowRight": "steer_right",
    "Space": "handbrake",
    "KeyR": "reverse",
    "KeyD": "drive",
    "KeyN": "neutral",
    "KeyM": "manual_toggle",
    "KeyA": "shift_up",
    "KeyZ": "shift_down",
    "KeyC": "clutch",
    "KeyK": "key_toggle",
    "Backspace": "reset",
}


class DeviceError(SingletrackError, ValueError):
    """A snapshot, profile or calibration that cannot be used."""


@dataclass(frozen=True)
class Analog:
    """One analog control read from an axis or an analog button.

    value = (raw - rest) / (full - rest), clipped to [0, 1]: a pedal whose axis reads +1
    released and -1 pressed (most wheels) has rest = 1, full = -1.
    """

    source: str  # "axis" or "button"
    index: int
    rest: float = 0.0
    full: float = 1.0

    def read(self, axes: list[float], buttons: list[float]) -> float | None:
        raw = _pick(axes if self.source == "axis" else buttons, self.index)
        if raw is None or self.full == self.rest:
            return None
        return min(1.0, max(0.0, (raw - self.rest) / (self.full - self.rest)))


@dataclass(frozen=True)
class Steering:
    """The wheel (or stick) axis: raw values at full left, centre and full right."""

    index: int
    left: float = -1.0
    centre: float = 0.0
    right: float = 1.0

    def read(self, axes: list[float]) -> float | None:
        """Normalised device angle, +1 at full left, -1 at full right."""
        raw = _pick(axes, self.index)
        if raw is None:
            return None
        d = raw - self.centre
        span = (self.left - self.centre) if d * (self.left - self.centre) > 0 else (self.centre - self.right)
        if span == 0:
            return 0.0
        return min(1.0, max(-1.0, d / span))


@dataclass(frozen=True)
class Profile:
    """How one kind of device maps to the cockpit."""

    name: str
    description: str
    steering: Steering | None
    throttle: Analog | None
    brake: Analog | None
    clutch: Analog | None = None
    buttons: dict[int, str] = field(default_factory=dict)  # button index -> action
    lock_deg: float | None = None  # the device's lock-to-lock rotation (wheels)
    steer_dead_zone: float = 0.0
    pedal_dead_zone: float = 0.02
    is_wheel: bool = False


@dataclass(frozen=True)
class Settings:
    """Per-device preferences (stored with the calibration)."""

    steer_dead_zone: float | None = None  # None: the profile's
    pedal_dead_zone: float | None = None
    lock_deg: float | None = None  # None: the profile's
    steering_ratio: float | None = None  # None: device full lock = road-wheel full lock
    steer_gain: float = 1.0

    def check(self) -> None:
        for name in ("steer_dead_zone", "pedal_dead_zone"):
            v = getattr(self, name)
            if v is not None and not (_finite(v) and 0.0 <= v < 0.5):
                raise DeviceError(f"{name} = {v!r}: allowed [0, 0.5)")
        if self.lock_deg is not None and not (_finite(self.lock_deg) and 90.0 <= self.lock_deg <= 3600.0):
            raise DeviceError(f"lock_deg = {self.lock_deg!r}: allowed [90, 3600] degrees")
        if self.steering_ratio is not None and not (_finite(self.steering_ratio) and 1.0 <= self.steering_ratio <= 50):
            raise DeviceError(f"steering_ratio = {self.steering_ratio!r}: allowed [1, 50]")
        if not (_finite(self.steer_gain) and 0.1 <= self.steer_gain <= 5.0):
            raise DeviceError(f"steer_gain = {self.steer_gain!r}: allowed [0.1, 5]")


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _pick(values: list[float], i: int) -> float | None:
    return float(values[i]) if 0 <= i < len(values) else None


_PEDAL_INVERTED = {"rest": 1.0, "full": -1.0}
_WHEEL_BUTTONS = {4: "shift_up", 5: "shift_down", 0: "handbrake", 1: "neutral", 2: "reverse", 3: "drive"}
_WHEEL_BUTTONS.update({8: "manual_toggle", 9: "key_toggle", 23: "reset"})


def _wheel(name: str, description: str, pedals: tuple[int, int, int | None], buttons: dict[int, str]) -> Profile:
    """A wheel profile: the wheel on axis 0 with a 900° lock, and the throttle, brake and clutch
    (None: none) on the axes ``pedals``, each reading +1 released and -1 pressed."""
    throttle, brake, clutch = (None if i is None else Analog("axis", i, **_PEDAL_INVERTED) for i in pedals)
    return Profile(name, description, Steering(0), throttle, brake, clutch, buttons, lock_deg=900.0, is_wheel=True)


#: Built-in profiles. Wheels: the layouts Logitech G29/G920-class wheels report to a browser
#: (Linux evdev order X, Y, Z, Rz: wheel, clutch, throttle, brake; Windows HID order X, Y, Rz,
#: slider: wheel, throttle, brake, clutch), with the pedals reading +1 released, -1 pressed.
#: A wheel whose driver orders its axes otherwise is fixed by the calibration step.
PROFILES: dict[str, Profile] = {
    "standard": Profile(
        "standard",
        "W3C standard gamepad: left stick steers, right trigger throttle, left trigger brake",
        Steering(0, left=-1.0, centre=0.0, right=1.0),
        Analog("button", 7),
        Analog("button", 6),
        None,
        {
            0: "handbrake",
            1: "manual_toggle",
            2: "neutral",
            3: "reverse",
            5: "shift_up",
            4: "shift_down",
            12: "shift_up",
            13: "shift_down",
            8: "reset",
            9: "key_toggle",
            10: "clutch",
            15: "drive",
        },
        steer_dead_zone=0.08,
        pedal_dead_zone=0.03,
    ),
    "logitech_wheel_linux": _wheel(
        "logitech_wheel_linux",
        "Logitech G29/G920-class wheel on Linux (axes: 0 wheel, 1 clutch, 2 throttle, 3 brake; paddles 4/5)",
        (2, 3, 1),
        dict(_WHEEL_BUTTONS),
    ),
    "logitech_wheel_windows": _wheel(
        "logitech_wheel_windows",
        "Logitech G29/G920-class wheel on Windows (axes: 0 wheel, 1 throttle, 5 brake, 6 clutch; paddles 4/5)",
        (1, 5, 6),
        dict(_WHEEL_BUTTONS),
    ),
    "generic_wheel": _wheel(
        "generic_wheel",
        "any other wheel: axis 0 wheel, axis 1 throttle, axis 2 brake (inverted); calibrate it",
        (1, 2, None),
        {4: "shift_up", 5: "shift_down"},
    ),
    "generic_gamepad": Profile(
        "generic_gamepad",
        "a controller without the standard mapping: axis 0 steers, buttons 7/6 throttle/brake",
        Steering(0),
        Analog("button", 7),
        Analog("button", 6),
        None,
        {0: "handbrake", 5: "shift_up", 4: "shift_down", 9: "key_toggle", 8: "reset"},
        steer_dead_zone=0.08,
    ),
}

_LOGITECH_WHEEL = re.compile(r"(046d.{0,20}(c24f|c260|c262|c266|c267|c29b|c299|c298))|\b(g2[579]|g9[12]0|g923)\b", re.I)
_ANY_WHEEL = re.compile(r"wheel|racing|steering|fanatec|thrustmaster|moza|simucube", re.I)


def profile_for(device_id: str, mapping: str = "", os_name: str = "") -> Profile:
    """The built-in profile for a device id as the browser (or SDL) names it."""
    if _LOGITECH_WHEEL.search(device_id):
        return PROFILES["logitech_wheel_windows" if os_name.lower().startswith("win") else "logitech_wheel_linux"]
    if _ANY_WHEEL.search(device_id):
        return PROFILES["generic_wheel"]
    if mapping == "standard":
        return PROFILES["standard"]
    return PROFILES["generic_gamepad"]


# ---------------------------------------------------------------------------- calibration


CONTROLS = ("steering", "throttle", "brake", "clutch")


@dataclass(frozen=True)
class Calibration:
    """Axes found by the calibration step for one device id (None: keep the profile's)."""

    steering: Steering | None = None
    throttle: Analog | None = None
    brake: Analog | None = None
    clutch: Analog | None = None

    def to_dict(self) -> dict[str, Any]:
        return {k: (asdict(getattr(self, k)) if getattr(self, k) is not None else None) for k in CONTROLS}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Calibration:
        def analog(v):
            return Analog(str(v["source"]), int(v["index"]), float(v["rest"]), float(v["full"])) if v else None

        s = d.get("steering")
        steering = Steering(int(s["index"]), float(s["left"]), float(s["centre"]), float(s["right"])) if s else None
        return Calibration(steering, analog(d.get("throttle")), analog(d.get("brake")), analog(d.get("clutch")))


#: A pedal or the wheel must move an axis by at least this much to be found.
MIN_TRAVEL = 0.3


def calibrate(samples: dict[str, list[float]]) -> Calibration:
    """Find the axes from raw axis vectors taken at each calibration step.

    ``samples`` has ``rest`` (everything released, wheel centred), ``left`` and ``right``
    (wheel at full lock), and any of ``throttle``, ``brake``, ``clutch`` (that pedal fully
    pressed, the others released). The axis that moved most from rest is the control's.
    """
    if "rest" not in samples:
        raise DeviceError("calibration: the 'rest' sample (all released, wheel centred) is missing")
    rest = _axes(samples["rest"], "rest")
    found: dict[str, Any] = {}
    used: set[int] = set()
    if "left" in samples or "right" in samples:
        if not ("left" in samples and "right" in samples):
            raise DeviceError("calibration: the wheel needs both the 'left' and the 'right' sample")
        left, right = _axes(samples["left"], "left", len(rest)), _axes(samples["right"], "right", len(rest))
        i = int(np.argmax(np.abs(left - right)))
        if abs(left[i] - right[i]) < MIN_TRAVEL:
            raise DeviceError(
                f"calibration: no axis moved by {MIN_TRAVEL} between full left and full right (did the wheel turn?)"
            )
        found["steering"] = Steering(i, float(left[i]), float(rest[i]), float(right[i]))
        used.add(i)
    for pedal in ("throttle", "brake", "clutch"):
        if pedal not in samples:
            continue
        pressed = _axes(samples[pedal], pedal, len(rest))
        travel = np.abs(pressed - rest)
        travel[list(used)] = 0.0
        i = int(np.argmax(travel))
        if travel[i] < MIN_TRAVEL:
            raise DeviceError(f"calibration: no axis moved by {MIN_TRAVEL} with the {pedal} pressed")
        found[pedal] = Analog("axis", i, float(rest[i]), float(pressed[i]))
        used.add(i)
    return Calibration(**found)


def _axes(v: Any, name: str, n: int | None = None) -> np.ndarray:
    if not isinstance(v, list) or not 0 < len(v) <= MAX_AXES or not all(_finite(a) for a in v):
        raise DeviceError(f"calibration: sample '{name}' must be a list of 1-{MAX_AXES} finite axis values")
    if n is not None and len(v) != n:
        raise DeviceError(f"calibration: sample '{name}' has {len(v)} axes, the 'rest' sample {n}")
    return np.asarray(v, dtype=float)


# ---------------------------------------------------------------------------- the user file


def config_dir() -> Path:
    """Where user settings live: $SINGLETRACK_CONFIG_DIR, else the platform's config folder."""
    env = os.environ.get("SINGLETRACK_CONFIG_DIR")
    if env:
        return Path(env)
    if sys.platform.startswith("win"):
        return Path(os.environ.get("APPDATA", Path.home())) / "singletrack"
    return Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config") / "singletrack"


class DeviceStore:
    """Calibrations and settings per device id, in ``devices.json`` (written atomically).

    Bounded: at most :data:`MAX_DEVICES` entries and :data:`MAX_DEVICE_FILE_BYTES`; a change
    beyond either is refused with a :class:`DeviceError` and leaves file and memory as they were.
    """

    def __init__(self, path: str | Path | None = None):
        self.path = Path(path) if path is not None else config_dir() / "devices.json"
        self.calibrations: dict[str, Calibration] = {}
        self.settings: dict[str, Settings] = {}
        self._lock = threading.Lock()  # the web server's threads change it concurrently
        self._load()

    def _load(self) -> None:
        if not self.path.is_file():
            return
        size = self.path.stat().st_size
        if size > MAX_DEVICE_FILE_BYTES:
            raise DeviceError(
                f"{self.path}: {size} bytes, at most {MAX_DEVICE_FILE_BYTES} allowed; fix or delete the file"
            )
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            entries = data.get("devices", {})
            if len(entries) > MAX_DEVICES:
                raise DeviceError(
                    f"{self.path}: {len(entries)} devices, at most {MAX_DEVICES} allowed; fix or delete the file"
                )
            for dev, entry in entries.items():
                if entry.get("calibration"):
                    self.calibrations[dev] = Calibration.from_dict(entry["calibration"])
                if entry.get("settings"):
                    s = Settings(**entry["settings"])
                    s.check()
                    self.settings[dev] = s
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise DeviceError(f"{self.path}: cannot be read ({exc}); fix or delete the file") from None

    def device_ids(self) -> set[str]:
        return set(self.calibrations) | set(self.settings)

    def save(self) -> None:
        with self._lock:
            self._write(self.calibrations, self.settings)

    def _write(self, calibrations: dict[str, Calibration], settings: dict[str, Settings]) -> None:
        devices: dict[str, dict[str, Any]] = {}
        for dev, cal in calibrations.items():
            devices.setdefault(dev, {})["calibration"] = cal.to_dict()
        for dev, s in settings.items():
            devices.setdefault(dev, {})["settings"] = asdict(s)
        if len(devices) > MAX_DEVICES:
            raise DeviceError(f"{self.path.name}: {len(devices)} devices, at most {MAX_DEVICES}: forget a device first")
        text = json.dumps({"version": 1, "devices": devices}, indent=2, sort_keys=True)
        size = len(text.encode("utf-8"))
        if size > MAX_DEVICE_FILE_BYTES:
            raise DeviceError(
                f"{self.path.name}: would be {size} bytes, at most {MAX_DEVICE_FILE_BYTES}: forget a device first"
            )
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(self.path)

    def _change(self, device_id: str, cal: Calibration | None, settings: Settings | None, forget: bool = False) -> None:
        """Write the file with one entry changed, then take the change (nothing taken if refused)."""
        check_device_id(device_id)
        with self._lock:
            cals, sets = dict(self.calibrations), dict(self.settings)
            if forget:
                cals.pop(device_id, None)
                sets.pop(device_id, None)
            if cal is not None:
                cals[device_id] = cal
            if settings is not None:
                sets[device_id] = settings
            known = self.device_ids()
            if not forget and device_id not in known and len(known) >= MAX_DEVICES:
                raise DeviceError(
                    f"{self.path.name} holds {len(known)} devices, at most {MAX_DEVICES}: forget a device before"
                    f" adding {device_id[:40]!r}"
                )
            self._write(cals, sets)
            self.calibrations, self.settings = cals, sets

    def set_calibration(self, device_id: str, cal: Calibration) -> None:
        self._change(device_id, cal, None)

    def set_settings(self, device_id: str, settings: Settings) -> None:
        settings.check()
        self._change(device_id, None, settings)

    def forget(self, device_id: str) -> None:
        self._change(device_id, None, None, forget=True)


def check_device_id(device_id: Any) -> str:
    """A device id as the page and SDL report it: a non-empty string of at most MAX_ID_CHARS."""
    if not isinstance(device_id, str) or not 0 < len(device_id) <= MAX_ID_CHARS or not device_id.isprintable():
        shown = device_id[:40] + "..." if isinstance(device_id, str) and len(device_id) > 40 else device_id
        raise DeviceError(
            f"device id {shown!r}: must be a non-empty printable string of at most {MAX_ID_CHARS} characters"
        )
    return device_id


def effective_profile(device_id: str, mapping: str, os_name: str, store: DeviceStore | None) -> Profile:
    """The built-in profile with this device's calibration applied."""
    prof = profile_for(device_id, mapping, os_name)
    cal = store.calibrations.get(device_id) if store is not None else None
    if cal is None:
        return prof
    changes = {k: getattr(cal, k) for k in CONTROLS if getattr(cal, k) is not None}
    return replace(prof, **changes)


# ---------------------------------------------------------------------------- snapshots


@dataclass
class Pad:
    id: str
    mapping: str
    axes: list[float]
    buttons: list[float]


@dataclass
class Snapshot:
    """One parsed raw snapshot: keys held and controllers."""

    seq: int
    active: bool
    keys: frozenset[str]
    pads: list[Pad]
    os_name: str = ""


def parse_snapshot(d: Any) -> Snapshot:
    """A snapshot from the page's JSON; any problem is a one-line :class:`DeviceError`."""
    if not isinstance(d, dict):
        raise DeviceError("snapshot must be a JSON object")
    seq = d.get("seq", 0)
    if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0:
        raise DeviceError(f"snapshot seq = {seq!r}: must be a whole number >= 0")
    keys = d.get("keys", [])
    if not isinstance(keys, list) or len(keys) > MAX_KEYS or not all(isinstance(k, str) and len(k) < 40 for k in keys):
        raise DeviceError(f"snapshot keys must be a list of at most {MAX_KEYS} key codes")
    pads = []
    raw_pads = d.get("pads", [])
    if not isinstance(raw_pads, list) or len(raw_pads) > MAX_PADS:
        raise DeviceError(f"snapshot pads must be a list of at most {MAX_PADS} controllers")
    for i, p in enumerate(raw_pads):
        if not isinstance(p, dict):
            raise DeviceError(f"snapshot pads[{i}] must be an object")
        pid, mapping = p.get("id", ""), p.get("mapping", "")
        if not isinstance(pid, str) or len(pid) > MAX_ID_CHARS or not isinstance(mapping, str) or len(mapping) > 40:
            raise DeviceError(f"snapshot pads[{i}].id must be a string of at most {MAX_ID_CHARS} characters")
        axes = p.get("axes", [])
        buttons = p.get("buttons", [])
        if not isinstance(axes, list) or len(axes) > MAX_AXES or not all(_finite(a) and abs(a) <= 1.5 for a in axes):
            raise DeviceError(f"snapshot pads[{i}].axes must be at most {MAX_AXES} numbers in [-1.5, 1.5]")
        if not isinstance(buttons, list) or len(buttons) > MAX_BUTTONS:
            raise DeviceError(f"snapshot pads[{i}].buttons must be at most {MAX_BUTTONS} values")
        values = []
        for b in buttons:
            if isinstance(b, bool):
                b = float(b)
            if not _finite(b) or not 0.0 <= b <= 1.0:
                raise DeviceError(f"snapshot pads[{i}].buttons: {b!r} is not a value in [0, 1]")
            values.append(float(b))
        pads.append(Pad(pid, mapping, [float(a) for a in axes], values))
    active = d.get("active", True)
    os_name = d.get("os", "")
    if not isinstance(active, bool) or not isinstance(os_name, str):
        raise DeviceError("snapshot active must be true/false and os a string")
    return Snapshot(seq, active, frozenset(keys), pads, os_name[:20])


# ---------------------------------------------------------------------------- the mapper


@dataclass(frozen=True)
class VehicleLimits:
    """What the mapping needs to know of the car."""

    max_road_wheel_angle_deg: float = 33.0
    steering_ratio: float = 15.5
    wheelbase_m: float = 2.76

    @staticmethod
    def from_vehicle(vehicle) -> VehicleLimits:
        return VehicleLimits(
            float(vehicle.get("steering.max_road_wheel_angle_deg")),
            float(vehicle.get("steering.steering_ratio")),
            float(vehicle.get("body.wheelbase_m")),
        )


@dataclass(frozen=True)
class KeyboardSteering:
    """Rate limit and self-centring of keyboard steering (normalised wheel per second).

    At speed the reachable angle shrinks to about what gives ``lateral_limit_mps2`` on the
    kinematic path (delta = L a_y / v^2, times ``margin`` for the understeer), so a held
    arrow key turns the car briskly instead of spinning it.
    """

    rate_per_s: float = 1.6
    centring_per_s: float = 3.0
    lateral_limit_mps2: float = 9.0
    margin: float = 1.4
    clutch_release_per_s: float = 2.0  # C pressed is the pedal down at once; let go, it comes up in 0.5 s


def _dead_zone(v: float, dz: float) -> float:
    if abs(v) <= dz:
        return 0.0
    return math.copysign((abs(v) - dz) / (1.0 - dz), v)


class ControlMapper:
    """Stateful mapping of snapshots to cockpit inputs (edges, toggles, keyboard steering).

    Defaults: key on, automatic gearbox in D (``automatic_gear`` 6).
    """

    def __init__(
        self,
        limits: VehicleLimits | None = None,
        store: DeviceStore | None = None,
        keyboard: KeyboardSteering | None = None,
    ):
        self.limits = limits or VehicleLimits()
        self.store = store
        self.kb = keyboard or KeyboardSteering()
        self.u = np.zeros(N_INPUTS)
        self.u[U.CONTACT_KEY] = 1.0
        self.u[U.GEAR_TYPE_SWITCH] = 1.0
        self.u[U.AUTOMATIC_GEAR] = 6.0
        self.kb_steer = 0.0
        self.kb_clutch = 0.0
        self._prev_actions: set[str] = set()
        self._last_t: float | None = None
        self.speed_mps = 0.0
        self.engaged_gear = 0
        self.devices: list[dict[str, Any]] = []  # what was recognised, for the page

    # edges -----------------------------------------------------------------
    def _edge(self, action: str) -> None:
        u = self.u
        manual = u[U.GEAR_TYPE_SWITCH] == 0.0
        if action == "key_toggle":
            u[U.CONTACT_KEY] = 1.0 - u[U.CONTACT_KEY]
        elif action == "manual_toggle":
            if manual:
                u[U.GEAR_TYPE_SWITCH] = 1.0
                u[U.AUTOMATIC_GEAR] = 6.0
            else:
                u[U.GEAR_TYPE_SWITCH] = 0.0
                u[U.MANUAL_GEAR_STICK] = float(min(6, max(-1, self.engaged_gear)))
        elif action == "drive":
            u[U.GEAR_TYPE_SWITCH] = 1.0
            u[U.AUTOMATIC_GEAR] = 6.0
        elif action == "reverse":
            u[U.MANUAL_GEAR_STICK if manual else U.AUTOMATIC_GEAR] = -1.0
        elif action == "neutral":
            u[U.MANUAL_GEAR_STICK if manual else U.AUTOMATIC_GEAR] = 0.0
        elif action in ("shift_up", "shift_down"):
            step = 1.0 if action == "shift_up" else -1.0
            if manual:
                u[U.MANUAL_GEAR_STICK] = min(6.0, max(-1.0, float(u[U.MANUAL_GEAR_STICK]) + step))
            else:  # automatic: the selector R - N - 1 ... 6 (6 = D)
                u[U.AUTOMATIC_GEAR] = min(6.0, max(-1.0, float(u[U.AUTOMATIC_GEAR]) + step))

    def _keyboard_limit(self) -> float:
        v = abs(self.speed_mps)
        if v < 1.0:
            return 1.0
        delta = self.kb.margin * self.limits.wheelbase_m * self.kb.lateral_limit_mps2 / (v * v)
        return min(1.0, max(0.15, delta / math.radians(self.limits.max_road_wheel_angle_deg)))

    def _keyboard_steer(self, left: bool, right: bool, dt: float) -> float:
        target = (1.0 if left else 0.0) - (1.0 if right else 0.0)
        target *= self._keyboard_limit()
        s = self.kb_steer
        rate = self.kb.rate_per_s if target != 0.0 and (s == 0.0 or target * s > 0) else self.kb.centring_per_s
        if target != 0.0 and target * s < 0:  # turning the other way: centre fast, then steer
            rate = self.kb.centring_per_s
        step = rate * dt
        s = min(s + step, target) if target > s else max(s - step, target)
        self.kb_steer = s
        return s

    def _pad_inputs(self, pad: Pad, os_name: str) -> tuple[dict[str, float], set[str], dict[str, Any]]:
        prof = effective_profile(pad.id, pad.mapping, os_name, self.store)
        st = self.store.settings.get(pad.id) if self.store is not None else None
        st = st or Settings()
        sdz = prof.steer_dead_zone if st.steer_dead_zone is None else st.steer_dead_zone
        pdz = prof.pedal_dead_zone if st.pedal_dead_zone is None else st.pedal_dead_zone
        out: dict[str, float] = {}
        if prof.steering is not None:
            v = prof.steering.read(pad.axes)
            if v is not None:
                out["steer"] = self._device_to_wheel(_dead_zone(v, sdz), prof, st)
        for name in ("throttle", "brake", "clutch"):
            a = getattr(prof, name)
            if a is not None:
                v = a.read(pad.axes, pad.buttons)
                if v is not None:
                    out[name] = max(0.0, (v - pdz) / (1.0 - pdz)) if v > pdz else 0.0
        actions = {act for i, act in prof.buttons.items() if i < len(pad.buttons) and pad.buttons[i] >= 0.5}
        info = {"id": pad.id, "profile": prof.name, "wheel": prof.is_wheel, "calibrated": self._calibrated(pad.id)}
        return out, actions, info

    def _calibrated(self, device_id: str) -> bool:
        return self.store is not None and device_id in self.store.calibrations

    def _device_to_wheel(self, v: float, prof: Profile, st: Settings) -> float:
        """Normalised device angle -> ``steering_wheel``: a steering ratio maps the device's
        real angle to a road-wheel angle (delta = theta / ratio); without one, device full
        lock is road-wheel full lock."""
        lock = st.lock_deg if st.lock_deg is not None else prof.lock_deg
        if st.steering_ratio is not None and lock is not None:
            delta_deg = v * 0.5 * lock / st.steering_ratio
            v = delta_deg / self.limits.max_road_wheel_angle_deg
        return min(1.0, max(-1.0, v * st.steer_gain))

    def map(self, snap: Snapshot, now_s: float) -> np.ndarray:
        """The cockpit inputs for this snapshot at wall time ``now_s`` (a view, do not keep)."""
        dt = 0.0 if self._last_t is None else min(0.1, max(0.0, now_s - self._last_t))
        self._last_t = now_s
        actions = {KEYBOARD_KEYS[k] for k in snap.keys if k in KEYBOARD_KEYS}
        pad_vals: dict[str, float] = {}
        devices = []
        for pad in snap.pads:
            vals, acts, info = self._pad_inputs(pad, snap.os_name)
            devices.append(info)
            actions |= acts
            for k, v in vals.items():
                if k == "steer":
                    if "steer" not in pad_vals or abs(v) > abs(pad_vals["steer"]):
                        pad_vals["steer"] = v
                else:
                    pad_vals[k] = max(pad_vals.get(k, 0.0), v)
        self.devices = devices
        for a in sorted(actions - self._prev_actions):
            if a in EDGE_ACTIONS:
                self._edge(a)
        self._prev_actions = actions
        u = self.u
        kb = self._keyboard_steer("steer_left" in actions, "steer_right" in actions, dt)
        u[U.STEERING_WHEEL] = kb if kb != 0.0 or "steer" not in pad_vals else pad_vals["steer"]
        u[U.THROTTLE_PEDAL] = max(1.0 if "throttle" in actions else 0.0, pad_vals.get("throttle", 0.0))
        u[U.BRAKE_PEDAL] = max(1.0 if "brake" in actions else 0.0, pad_vals.get("brake", 0.0))
        if "clutch" in actions:
            self.kb_clutch = 1.0
        else:
            self.kb_clutch = max(0.0, self.kb_clutch - self.kb.clutch_release_per_s * dt)
        u[U.CLUTCH_PEDAL] = max(self.kb_clutch, pad_vals.get("clutch", 0.0))
        u[U.HANDBRAKE] = 1.0 if "handbrake" in actions else 0.0
        u[U.RESET_BUTTON] = 1.0 if "reset" in actions else 0.0
        if u[U.RESET_BUTTON]:
            self.kb_steer = 0.0
        return u

    def released(self) -> np.ndarray:
        """Inputs with the pedals and the wheel released (what an inactive page asks for)."""
        u = self.u
        u[U.THROTTLE_PEDAL] = 0.0
        u[U.BRAKE_PEDAL] = 0.0
        u[U.HANDBRAKE] = 0.0
        u[U.RESET_BUTTON] = 0.0
        self.kb_steer = 0.0
        self.kb_clutch = 0.0
        self._prev_actions = set()
        return u

    def state(self) -> dict[str, Any]:
        """The mapper's discrete state and inputs by name (shown by the page)."""
        return {s.name: float(self.u[i]) for i, s in enumerate(INPUTS[:10])}


def sdl_snapshot(joysticks, keys: frozenset[str] = frozenset(), seq: int = 0, os_name: str = "") -> Snapshot:
    """A snapshot from SDL joysticks (pygame-ce ``Joystick`` objects or anything with the same
    methods: ``get_name``, ``get_guid``, ``get_numaxes``, ``get_axis``, ``get_numbuttons``,
    ``get_button``), mapped by the same :class:`ControlMapper` as the browser's.

    SDL reports axes in [-1, 1] like the Gamepad API and wheels' pedals inverted the same
    way, so the profiles serve both; the id is "name (guid)".
    """
    pads = []
    for js in list(joysticks)[:MAX_PADS]:
        guid = js.get_guid() if hasattr(js, "get_guid") else ""
        axes = [max(-1.5, min(1.5, float(js.get_axis(i)))) for i in range(min(MAX_AXES, js.get_numaxes()))]
        buttons = [1.0 if js.get_button(i) else 0.0 for i in range(min(MAX_BUTTONS, js.get_numbuttons()))]
        pads.append(Pad(f"{js.get_name()} ({guid})"[:MAX_ID_CHARS], "", axes, buttons))
    return Snapshot(seq, True, keys, pads, os_name or sys.platform)


class Sdl2Joystick:
    """One PySDL2 joystick with the pygame-ce ``Joystick`` methods :func:`sdl_snapshot` reads."""

    def __init__(self, sdl: Any, index: int):
        self.sdl = sdl
        self.js = sdl.SDL_JoystickOpen(index)
        if not self.js:
            raise DeviceError(f"SDL joystick {index}: cannot be opened")

    def get_name(self) -> str:
        name = self.sdl.SDL_JoystickName(self.js)
        return name.decode("utf-8", "replace") if isinstance(name, bytes) else str(name or "")

    def get_guid(self) -> str:
        guid = self.sdl.SDL_JoystickGetGUID(self.js)
        return bytes(guid.data).hex()

    def get_numaxes(self) -> int:
        return int(self.sdl.SDL_JoystickNumAxes(self.js))

    def get_axis(self, i: int) -> float:
        return max(-1.0, self.sdl.SDL_JoystickGetAxis(self.js, i) / 32767.0)

    def get_numbuttons(self) -> int:
        return int(self.sdl.SDL_JoystickNumButtons(self.js))

    def get_button(self, i: int) -> int:
        return int(self.sdl.SDL_JoystickGetButton(self.js, i))

    def close(self) -> None:
        if self.js:
            self.sdl.SDL_JoystickClose(self.js)
            self.js = None


class SdlPads:
    """Every joystick SDL sees, polled for :class:`ControlMapper` (the desktop route).

    ``sdl`` is PySDL2's ``sdl2`` module (or a stand-in for tests); joysticks plugged in
    later are picked up on the next :meth:`rescan`.
    """

    def __init__(self, sdl: Any = None):
        if sdl is None:
            try:
                import sdl2 as sdl  # type: ignore[import-not-found, no-redef]
            except ImportError:
                raise DeviceError("the SDL route needs PySDL2: pip install 'singletrack[sdl]'") from None
        self.sdl = sdl
        if sdl.SDL_Init(sdl.SDL_INIT_JOYSTICK) != 0:
            raise DeviceError("SDL could not start its joystick part")
        self.joysticks: list[Sdl2Joystick] = []
        self.rescan()

    def rescan(self) -> None:
        for js in self.joysticks:
            js.close()
        self.joysticks = [Sdl2Joystick(self.sdl, i) for i in range(max(0, self.sdl.SDL_NumJoysticks()))]

    def poll(self) -> list[Pad]:
        self.sdl.SDL_JoystickUpdate()
        return sdl_snapshot(self.joysticks).pads

    def close(self) -> None:
        for js in self.joysticks:
            js.close()
        self.joysticks = []
