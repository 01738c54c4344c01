"""Fit a platform's washout gains to its stroke (``singletrack cue --fit-platform OUT.toml``).

The reference drives (the built-in scenarios, or given scenario files, run CSVs and
server logs) are cued with the platform's washout whose channel gains (surge,
sway, heave, roll, pitch, yaw) are all multiplied by one factor; the factor is the
largest whose cue of every drive keeps every leg within ``stroke_share`` of the way
from its neutral length to its end. One common factor keeps the washout's balance
between the channels, so an axis the drives hardly move (heave, roll and pitch on a
flat road) is never driven to the top of its range. The tilt is left alone: its
angle, rate and acceleration limits are perception limits, not stroke. The fit
cues with the soft limiter's knee at its top (0.99), so the share measured is the
commanded one, not one the limiter has already squeezed.

The result is a platform file like the input, with the scaled gains in its
``[washout]`` table and a comment naming the drives, the factor and the share
reached; ``--platform`` loads it like any other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import SingletrackError
from .platform import Platform, load_platform
from .washout import CUEING_TABLES, WashoutParams, washout_tables

#: The channels whose gain the fit scales.
SCALED_CHANNELS = ("surge", "sway", "heave", "roll", "pitch", "yaw")
#: The largest gain a platform file allows (washout.CUEING_TABLES).
GAIN_MAX = 10.0
#: The limiter's knee while fitting: the top of its allowed range, so it stays out of the measurement.
FIT_KNEE = 0.99
#: The fit's resolution in the factor (relative).
FACTOR_TOL = 1e-3


class FitError(SingletrackError, ValueError):
    """A fit that cannot be done (a bad share, no drive, tilt alone over the share)."""


@dataclass(frozen=True)
class Drive:
    """A reference drive: its name, row step and output rows (edge units)."""

    name: str
    dt: float
    rows: np.ndarray


def reference_drives(sources: list[str] | None = None, vehicle=None) -> list[Drive]:
    """The drives to fit on: every built-in scenario when ``sources`` is empty; else each
    source a built-in scenario name, a scenario TOML file (run here) or a run CSV /
    server log (``cue``'s inputs, each segment one drive)."""
    from ..scenario import builtin_scenario_names
    from ..signals import OUTPUT_NAMES
    from ..simulation import simulate
    from .commands import read_drive, row_step
    from .cue import check_rows

    names = builtin_scenario_names()
    drives = []
    t = OUTPUT_NAMES.index("time_s")
    for src in sources or names:
        if src in names or str(src).endswith(".toml"):
            res = simulate(src, vehicle=vehicle)
            rows = np.ascontiguousarray(res.data)
            dt = round(float(np.median(np.diff(rows[:, t]))), 9)
            drives.append(Drive(Path(src).stem, dt, rows))
            continue
        meta, segments = read_drive(src)
        if not segments:
            raise FitError(f"{src}: no rows to cue")
        dt = row_step(meta, segments, src)
        for i, rows in enumerate(segments):
            check_rows(rows, str(src))
            label = Path(src).name if len(segments) == 1 else f"{Path(src).name}#{i + 1}"
            drives.append(Drive(label, dt, np.ascontiguousarray(rows)))
    if not drives:
        raise FitError("--fit-platform: no reference drive")
    return drives


def stroke_share(platform: Platform, legs: np.ndarray) -> float:
    """Largest share of the way from a leg's neutral length to its end, over rows and legs."""
    n = platform.neutral_legs()
    d = legs - n
    up = d / (platform.leg_max_m - n)
    down = -d / (n - platform.leg_min_m)
    return float(np.max(np.where(d >= 0.0, up, down)))


def scaled(w: WashoutParams, factor: float) -> WashoutParams:
    """The washout with every scaled channel's gain times ``factor``."""
    return replace(w, **{ch: replace(getattr(w, ch), gain=getattr(w, ch).gain * factor) for ch in SCALED_CHANNELS})


def drives_share(platform: Platform, w: WashoutParams, drives: list[Drive], head, gravity: float) -> float:
    """The largest stroke share of the cue of every drive with washout ``w`` (knee at FIT_KNEE)."""
    from .cue import CUE_COLUMNS, Cue, CueSettings

    fit = replace(platform, knee=FIT_KNEE)
    i0 = CUE_COLUMNS.index("leg1_m")
    share = 0.0
    for d in drives:
        cue = Cue(d.dt, fit, head, gravity, CueSettings(washout=w))
        table = cue.run(d.rows)
        share = max(share, stroke_share(platform, table[:, i0 : i0 + 6]))
    return share


@dataclass(frozen=True)
class Fit:
    factor: float
    share: float
    target: float
    washout: WashoutParams
    drives: tuple[str, ...]
    capped: bool  # the factor stopped at the largest gain a file allows


def fit_gains(platform: Platform, drives: list[Drive], target: float = 0.9, head=None, gravity: float = 9.81) -> Fit:
    """The largest common gain factor whose cue of every drive uses at most ``target`` of the stroke."""
    from .cue import E90_HEAD_POSITION_M

    if not (isinstance(target, (int, float)) and math.isfinite(target) and 0.05 <= target <= 0.98):
        raise FitError(f"--stroke-share {target!r}: must be a number within [0.05, 0.98]")
    head = E90_HEAD_POSITION_M if head is None else head
    w0 = platform.washout
    gains = [getattr(w0, ch).gain for ch in SCALED_CHANNELS]
    top = min(GAIN_MAX / g for g in gains if g > 0.0) if any(g > 0.0 for g in gains) else 1.0

    def share(f: float) -> float:
        return drives_share(platform, scaled(w0, f), drives, head, gravity)

    names = tuple(d.name for d in drives)
    base = share(0.0)
    if base > target:
        raise FitError(
            f"--stroke-share {target:g}: the tilt alone uses {base:.3f} of the stroke on the drives; "
            "lower [limits] tilt_angle_deg or the [tilt] gains"
        )
    lo, lo_share = 0.0, base
    hi = min(1.0, top)
    s = share(hi)
    while s <= target and hi < top:  # bracket: grow until over the share or at the gain cap
        lo, lo_share = hi, s
        hi = min(2.0 * hi, top)
        s = share(hi)
    if s <= target:
        return Fit(hi, s, target, scaled(w0, hi), names, True)
    while hi - lo > FACTOR_TOL * hi:
        mid = 0.5 * (lo + hi)
        s = share(mid)
        if s <= target:
            lo, lo_share = mid, s
        else:
            hi = mid
    return Fit(lo, lo_share, target, scaled(w0, lo), names, False)


def _num(x: float) -> str:
    return repr(float(x))


def platform_toml(platform: Platform, fit: Fit) -> str:
    """The tuned platform file: the input's geometry, limiter and tilt, the scaled gains."""
    lines = [
        "# Platform file written by `singletrack cue --fit-platform` (docs/motion.md#fitting-the-gains).",
        f"# Fitted from: {platform.path}",
        f"# Reference drives: {', '.join(fit.drives)}",
        f"# Channel gains ({', '.join(SCALED_CHANNELS)}) times {fit.factor:.6g}"
        + (" (stopped at the largest gain a file allows)" if fit.capped else ""),
        f"# Largest share of the stroke used on the drives: {fit.share:.4f} (asked: at most {fit.target:g})",
        "",
        "schema_version = 1",
        f"name = {_quote(platform.name + ' (fitted)')}",
        f"source = {_quote(platform.source)}",
        "",
        "[base]",
        "joints_m = [",
        *(f"    [{', '.join(_num(v) for v in p)}]," for p in platform.base_joints_m),
        "]",
        "",
        "[platform]",
        "joints_m = [",
        *(f"    [{', '.join(_num(v) for v in p)}]," for p in platform.platform_joints_m),
        "]",
        f"neutral_height_m = {_num(platform.neutral_height_m)}",
        f"head_position_m = [{', '.join(_num(v) for v in platform.head_position_m)}]",
        "",
        "[actuators]",
        f"min_length_m = {_num(platform.leg_min_m)}",
        f"max_length_m = {_num(platform.leg_max_m)}",
        "",
        "[limiter]",
        f"knee = {_num(platform.knee)}",
    ]
    tables = washout_tables(fit.washout)
    for section in dict.fromkeys(s for s, *_ in CUEING_TABLES):
        lines += ["", f"[{section}]"]
        lines += [f"{key} = {_num(v)}" for key, v in tables[section].items()]
    return "\n".join(lines) + "\n"


def _quote(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def fit_platform(
    out: str | Path,
    sources: list[str] | None = None,
    platform=None,
    vehicle=None,
    target: float = 0.9,
) -> tuple[Path, Fit]:
    """Fit the gains of ``platform`` on the reference drives and write the tuned file ``out``
    (to a temporary name renamed when complete); returns its path and the fit."""
    from ..files import replaced_when_complete
    from ..params import load_vehicle
    from .cue import head_position

    plat = load_platform(platform)
    car = load_vehicle(vehicle)
    drives = reference_drives(sources, vehicle)
    fit = fit_gains(plat, drives, target, head_position(car), float(car.get("environment.gravity_mps2")))
    out = Path(out)
    if out.parent and not out.parent.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
    with replaced_when_complete(out) as tmp:
        tmp.write_text(platform_toml(plat, fit), encoding="utf-8")
    load_platform(str(out))  # the file it wrote loads (a bug here must not leave a bad file unnoticed)
    return out, fit
