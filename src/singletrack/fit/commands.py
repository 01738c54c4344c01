"""``singletrack fit LOG... --vehicle V --out DIR [--hold-out FRACTION] [--force]``
(docs/fit.md): fit the vehicle to the logs, write DIR/fit.json, DIR/fitted_vehicle.toml and
DIR/fit_report.{md,html}."""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import SingletrackError

if TYPE_CHECKING:
    from ..params import Vehicle
    from .estimators import FitResult


#: The files a fit writes into its --out folder (the names are fixed: docs/fit.md).
FIT_JSON = "fit.json"
FITTED_VEHICLE = "fitted_vehicle.toml"
FIT_REPORT = "fit_report"


class FitError(SingletrackError):
    """A fit option or input that cannot be used."""


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= value < 0.9:
        raise argparse.ArgumentTypeError(f"{text!r}: must lie in [0, 0.9)")
    return value


@dataclass
class FitRun:
    """Everything one fit produced (what the CLI writes; tests read it directly)."""

    result: FitResult
    fitted: Vehicle  # the fitted car, or the file's when nothing was written
    values: dict
    replays: list
    split_times: list


def run_fit(paths: list[Path], vehicle, hold_out: float, out: Path | None = None) -> FitRun:
    """Fit ``vehicle`` to the logs, each log's last ``hold_out`` of its time kept out of the
    fit, and replay every log with the file's and the fitted values (same sensor offsets)."""
    from ..logs import read_log
    from ..params import load_vehicle
    from .estimators import fit_log, fit_sensors
    from .replay import replay
    from .report import fitted_values
    from .segments import to_grid

    vehicle = load_vehicle(vehicle)
    grids, parts, splits = [], [], []
    for p in paths:
        g = to_grid(read_log(p), Path(p).name)
        split = None
        if hold_out > 0:
            split = float(g.t[0] + (1.0 - hold_out) * (g.t[-1] - g.t[0]))
            parts.append(g.part(g.t < split))
        else:
            parts.append(g)
        grids.append(g)
        splits.append(split)
    result = fit_log(parts, vehicle)
    values = fitted_values(result, vehicle)
    target = (out if out is not None else Path(tempfile.mkdtemp())) / FITTED_VEHICLE
    logs = ", ".join(Path(p).name for p in paths)
    fitted = _write(target, vehicle, values, logs, result)
    corr = corrections(result)
    corr_file = corrections(fit_sensors(parts, vehicle)) if values else corr
    if values and _judge(parts, vehicle, fitted, corr_file, corr, values, result):
        fitted = _write(target, vehicle, values, logs, result)
    if not values:  # the fitted car is the file's: one set of sensor terms for both
        corr_file = corr
        if target.exists():
            target.unlink()
    replays = []
    for g, split in zip(grids, splits, strict=True):
        if not (g.has("vx_mps") and g.has("steering_wheel_angle_deg")):
            continue
        before = replay(g, vehicle, vehicle.get("steering.steering_ratio"), corr_file)
        after = replay(g, fitted, fitted.get("steering.steering_ratio"), corr)
        replays.append((g.source, before, after, split))
    return FitRun(result, fitted, values, replays, splits)


#: the keys the lateral fit writes, judged on the yaw rate; the converter's, on the engine
#: speed; every other fitted key is the longitudinal fits', judged on the speed
_LATERAL_KEYS = ("steering.", "tyre_model.", "tyre_front.", "tyre_rear.", "body.yaw_inertia_kgm2")
_CONVERTER_KEYS = ("torque_converter.",)


def _judge(parts, vehicle, fitted, corr_file, corr, values, result) -> bool:
    """The written values judged by the compiled replay on the part of the logs the fit saw:
    the lateral ones on the yaw rate, the others on the speed, the converter's on the engine
    speed with the speed no worse. A group with which the fitted car replays its signal no
    better than the file's (or the speed worse) is taken out of ``values`` with a
    refusal each (the estimators' own models are simpler than the compiled one: a converter,
    a grade they do not know can set a value the full model does worse with). True when one was."""
    import numpy as np

    from .estimators import Refusal
    from .replay import replay

    def rms(car, c, col) -> float:
        errs = []
        for g in parts:
            if g.has("vx_mps") and g.has("steering_wheel_angle_deg") and g.has(col):
                rp = replay(g, car, car.get("steering.steering_ratio"), c)
                e = rp.model[col] - rp.logged[col]
                errs.append(e[np.isfinite(e)])
        e = np.concatenate(errs) if errs else np.zeros(0)
        return float(np.sqrt(np.mean(e**2))) if e.size else float("nan")

    dropped = False
    groups = (
        (_LATERAL_KEYS, "yaw_rate_dps", "yaw rate", "deg/s", False),
        (_CONVERTER_KEYS, "engine_speed_rpm", "engine speed", "rpm", True),
        (None, "vx_mps", "speed", "m/s", False),
    )
    for prefixes, col, label, unit, speed_too in groups:
        if prefixes is None:
            keys = [k for k in values if not k.startswith(_LATERAL_KEYS + _CONVERTER_KEYS)]
        else:
            keys = [k for k in values if k.startswith(prefixes)]
        if not keys:
            continue
        before, after = rms(vehicle, corr_file, col), rms(fitted, corr, col)
        worse = "no better than"
        if speed_too and after < before:
            before, after = rms(vehicle, corr_file, "vx_mps"), rms(fitted, corr, "vx_mps")
            label, unit, worse = "speed", "m/s", "worse than"
            if not after > before:
                continue
        if not after < before:  # NaN (nothing to replay) keeps the values
            if before != before:
                continue
            ests = {id(values[k][1]): values[k][1] for k in keys}
            if "gearbox.forward_ratios" in keys:  # every gear's estimate, not only the one the list is filed under
                ests.update({id(e): e for e in result.estimates if (e.key or "").startswith("gearbox.forward_ratios[")})
            for k in keys:
                del values[k]
            for est in ests.values():
                result.refusals.append(
                    Refusal(
                        est.name,
                        f"fitted {est.text()}, not written: with it the compiled model replays the fitted part's "
                        f"{label} {worse} the file's ({after:.3g} against {before:.3g} {unit} RMS)",
                    )
                )
            dropped = True
    return dropped


def _write(target, vehicle, values, logs, result):
    """The fitted vehicle file (the starting one where nothing is fitted), leaving out, with a
    refusal, each value the vehicle file's own checks refuse."""
    from ..errors import ParameterError
    from .estimators import Refusal
    from .report import write_vehicle

    while values:
        try:
            return write_vehicle(target, vehicle, values, logs)
        except ParameterError as exc:  # a fitted value the vehicle file's own checks refuse
            msg = str(exc)
            bad = next((k for k in values if k in msg), None)
            for axle in ("front", "rear"):
                if bad is None and f"{axle} tyre" in msg:
                    bad = next((k for k, (_, e) in values.items() if e.name.startswith(axle)), None)
            if bad is None:
                bad = next(iter(values))
            est = values[bad][1]
            for k in [k for k, (_, e) in values.items() if e is est]:
                del values[k]
            result.refusals.append(Refusal(est.name, f"fitted {est.text()}, not written: {exc.problems[0]}"))
    return vehicle


def corrections(result: FitResult):
    """The sensor terms a fit found, as the replay applies them (0 where not fitted)."""
    from .replay import Corrections

    return Corrections(
        result.value("steering offset", 0.0),
        result.value("yaw-rate sensor bias", 0.0),
        result.value("a_y sensor bias", 0.0),
        result.value("steering signal delay", 0.0),
    )


def fit_parameters(run: FitRun) -> list[dict]:
    """The ``parameters`` of fit.json: one entry per estimate (``key`` its vehicle-file key, or
    its name for a sensor's offset, which is never written) and one per refusal that has no
    estimate; ``identified`` is true only for a value written into the fitted file (or a sensor
    offset used in the replay), ``reason`` says why not otherwise."""
    written = {id(e) for _, e in run.values.values()}
    if "gearbox.forward_ratios" in run.values:  # the list is filed under one gear's estimate; it holds them all
        written |= {id(e) for e in run.result.estimates if (e.key or "").startswith("gearbox.forward_ratios[")}
    why = {r.what: r.why for r in run.result.refusals}
    rows: list[dict] = []
    for e in run.result.estimates:
        ok = e.identified and (e.sensor or id(e) in written)
        rows.append(
            {
                "key": e.key or e.name,
                "name": e.name,
                "value": float(e.value),
                "unit": e.unit,
                "ci95": [float(e.value - e.half), float(e.value + e.half)],
                "identified": bool(ok),
                "reason": "" if ok else why.get(e.name, "not written into the fitted vehicle file"),
                "segments": [[float(t0), float(t1)] for _, t0, t1 in e.segments],
                "logs": sorted({src for src, _, _ in e.segments}),
                "fit": e.fit,
            }
        )
    named = {e.name for e in run.result.estimates}
    for r in run.result.refusals:
        if r.what not in named:
            rows.append({"key": r.what, "name": r.what, "value": None, "unit": "", "ci95": None,
                         "identified": False, "reason": r.why, "segments": [], "logs": [], "fit": ""})  # fmt: skip
    return rows


def write_fit_json(path: Path, run: FitRun) -> Path:
    """fit.json: the parameters (:func:`fit_parameters`), the logs' hold-out split times and
    the replay RMS errors before and after the fit."""
    import json

    from .report import rms_table

    doc = {
        "parameters": fit_parameters(run),
        "hold_out_from_s": run.split_times,
        "replay_rms": [rms_table(source, before, after, split) for source, before, after, split in run.replays],
    }
    path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    return path


def cmd_fit(args) -> int:
    import importlib.util

    from .report import write_report

    if importlib.util.find_spec("scipy") is None:
        raise FitError("singletrack fit needs scipy (its least_squares): pip install 'singletrack[fit]'")
    out = Path(args.out)
    paths = [Path(p) for p in args.logs]
    for p in paths:
        if not p.is_file():
            raise FitError(f"{p}: no such log file")
    if out.exists() and not out.is_dir():
        raise FitError(f"--out {args.out}: is a file, not a folder")
    if (out / FITTED_VEHICLE).exists() and not args.force:
        raise FitError(f"--out {args.out}: holds a {FITTED_VEHICLE} already; add --force to replace it")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    run = run_fit(paths, args.vehicle or "bmw_e90_320i", args.hold_out, out)
    result = run.result
    header = {
        "logs": ", ".join(str(p) for p in paths),
        "vehicle": f"{run.fitted.name} (fitted from {args.vehicle or 'bmw_e90_320i'})",
        "held out": f"the last {100 * args.hold_out:g} % of each log" if args.hold_out else "nothing",
        "run time": f"{time.perf_counter() - t0:.1f} s",
    }
    md, ht = write_report(out, result, run.values, run.replays, header)
    js = write_fit_json(out / FIT_JSON, run)
    for row, e in zip(fit_parameters(run), result.estimates, strict=False):
        if row["identified"]:
            print(f"fitted {e.name} = {e.text()} (95 %)")
    for r in result.refusals:
        print(r.text())
    written = f" and {out / FITTED_VEHICLE}" if run.values else " (no vehicle value identified)"
    print(f"wrote {js}, {md} and {ht}{written}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("fit", help="fit a vehicle file to logs: DIR/fit.json, fitted_vehicle.toml, fit_report")
    p.add_argument("logs", nargs="+", metavar="LOG", help="log files (docs/reference/logs.md)")
    p.add_argument("--vehicle", help="built-in vehicle name or path to a vehicle TOML file to start from")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for fit.json, fitted_vehicle.toml, fit_report")
    p.add_argument(
        "--hold-out",
        type=_fraction,
        default=0.3,
        metavar="FRACTION",
        help="keep the last FRACTION of each log out of the fit, to judge the fitted car on (default: 0.3)",
    )
    p.add_argument("--force", action="store_true", help="replace DIR/fitted_vehicle.toml if it exists")
    p.set_defaults(func=cmd_fit)
