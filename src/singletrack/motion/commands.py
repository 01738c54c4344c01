"""``singletrack cue RUN.csv [--platform P.toml] [--vehicle V] --out DIR``.

Reads a run CSV (``singletrack run``) or a server log (``singletrack serve
--log``: CSV, or a Parquet folder when pyarrow is installed) by column names,
so this wing needs nothing from the realtime package. A log is cued segment by
segment (each init datagram restarts the drive, and the live cue with it).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..errors import SingletrackError
from .drives import CueInputError, read_drive, row_step


class CueOptionError(SingletrackError, ValueError):
    """A cueing option of ``cue``, ``serve`` or ``drive`` that cannot be used."""


#: ``--cueing`` choices: the classical washout and the optimal cueing (``mpc.py``).
CUEING_METHODS = ("classical", "mpc")


def check_cueing(cueing: str | None) -> None:
    """A one-line CueOptionError for a ``--cueing`` other than classical or mpc (``None`` is classical)."""
    if cueing is None or cueing in CUEING_METHODS:
        return
    raise CueOptionError(f"--cueing {cueing!r}: allowed values are {', '.join(CUEING_METHODS)}")


def motion_platform(motion: str | None, platform: str | None) -> str | None:
    """The cue's platform for ``serve``/``drive`` from ``--motion [FILE]`` and ``--platform
    FILE``: ``None`` for no cue, '' for the built-in, else the file. ``--platform`` without
    ``--motion``, or two different files, is a one-line CueOptionError (never silently ignored)."""
    if platform is None:
        return motion
    if motion is None:
        raise CueOptionError(f"--platform {platform}: needs --motion (the platform is the motion cue's)")
    if motion and motion != platform:
        raise CueOptionError(f"--motion {motion} and --platform {platform}: two different platforms, give one")
    return platform


def cue_drive(
    path,
    platform=None,
    vehicle=None,
    out="results",
    plot=True,
    fmt="csv",
    every=1,
    precision="full",
    cueing=None,
    translational_frame=None,
) -> list[Path]:
    """Cue a drive file and write ``<name>_cue.csv`` (or ``.parquet``), ``<name>_cue.json``
    (and figures), each to a temporary name renamed when complete. The input is checked
    first (``check_rows``, ``row_step``); ``every`` keeps every N-th cue row in the table
    (the cue itself, the summary and the figures use every row). ``cueing`` None is the
    log's ``motion_cueing`` (a server log of ``serve --motion --cueing``), else classical.
    ``translational_frame`` (car or inertial) overrides the platform file's ``[washout]
    translational_frame``; the optimal cueing has no such frame, so it is refused there."""
    from ..files import replaced_when_complete
    from ..params import load_vehicle
    from ..results import check_output_choice, require_pyarrow, write_table
    from .cue import CUE_COLUMNS, CUE_DECIMALS_BY_NAME, Cue, CueSettings, check_rows, head_position
    from .mpc import MpcCue
    from .perception import perception_figures

    check_output_choice(fmt, precision, every)
    if fmt == "parquet":
        require_pyarrow(Path(out))
    meta, segments = read_drive(path)
    if not segments:
        raise CueInputError(f"{path}: no rows to cue")
    first = 1
    for rows in segments:
        check_rows(rows, str(path), first)
        first += rows.shape[0]
    dt = row_step(meta, segments, path)
    if cueing is None:
        cueing = meta.get("motion_cueing", "classical")
        if cueing not in CUEING_METHODS:
            raise CueInputError(
                f"{path}: meta motion_cueing = {cueing!r}: allowed values are {', '.join(CUEING_METHODS)}"
            )
    if translational_frame is not None and cueing == "mpc":
        raise CueOptionError(
            f"--translational-frame {translational_frame}: applies to the classical cueing only (the optimal "
            "cueing's plant already counts the tilt's share of the force); drop it or use --cueing classical"
        )
    car = load_vehicle(vehicle if vehicle is not None else meta.get("vehicle"))
    cue: Cue | MpcCue
    if cueing == "mpc":
        cue = MpcCue(dt, platform, head_position(car), float(car.get("environment.gravity_mps2")))
    else:
        settings = CueSettings(translational_frame=translational_frame)
        cue = Cue(dt, platform, head_position(car), float(car.get("environment.gravity_mps2")), settings)
    table = np.vstack([cue.run(rows, after_reset=k > 0) for k, rows in enumerate(segments)])
    name = Path(path).name.removesuffix(".parquet").removesuffix(".csv")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = cue_summary(cue, table, perception_figures)
    kept = table[::every]
    summary.update(
        {
            "source": str(path),
            "vehicle": car.name,
            "dt_s": dt,
            "rows": int(table.shape[0]),
            "every": every,
            "rows_written": int(kept.shape[0]),
            "format": fmt,
            "precision": precision,
        }
    )
    table_path = write_table(
        out / f"{name}_cue.{fmt}",
        kept,
        CUE_COLUMNS,
        fmt=fmt,
        precision=precision,
        meta={k: summary[k] for k in ("source", "vehicle", "dt_s", "rows", "every", "precision")},
        decimals=CUE_DECIMALS_BY_NAME,
    )
    js = out / f"{name}_cue.json"
    with replaced_when_complete(js) as tmp:
        tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    paths = [table_path, js]
    if plot:
        from .figures import plot_cue

        paths += plot_cue(table, summary, out, name, cue.platform)
    return paths


def cue_summary(cue, table: np.ndarray, figures) -> dict:
    """Leg limits, leg use, washout and perception figures of one cued drive."""
    from .cue import CUE_COLUMNS

    ix = {n: i for i, n in enumerate(CUE_COLUMNS)}
    legs = table[:, ix["leg1_m"] : ix["leg6_m"] + 1]
    from .washout import washout_tables

    pf = cue.platform
    w = cue.washout
    mpc = getattr(cue, "cueing", "classical") == "mpc"
    extra = cue.summary() if hasattr(cue, "summary") else {}
    return {
        "platform": pf.name,
        "platform_file": pf.path,
        "platform_tables": {**washout_tables(w), "limiter": {"knee": pf.knee}},
        # the optimal cueing has no translational frame (docs/motion.md#optimal-cueing)
        "translational_frame": None if mpc else cue.settings.translational_frame,
        "cueing": "mpc" if mpc else "classical",
        **extra,
        "leg_min_m": pf.leg_min_m,
        "leg_max_m": pf.leg_max_m,
        "leg_neutral_m": [float(x) for x in pf.neutral_legs()],
        "legs_min_m": [float(x) for x in legs.min(axis=0)],
        "legs_max_m": [float(x) for x in legs.max(axis=0)],
        "legs_inside_stroke": bool((legs > pf.leg_min_m).all() and (legs < pf.leg_max_m).all()),
        "limiter_active_share": float(np.mean(table[:, ix["limiter_scale"]] < 1.0)),
        "stroke_used_max": float(table[:, ix["stroke_used"]].max()),
        **leg_motion(table, cue.dt),
        "limits": cue_limits_summary(cue),
        "surge_final_m": float(table[-1, ix["surge_m"]]),
        "surge_max_abs_m": float(np.abs(table[:, ix["surge_m"]]).max()),
        "perception": figures(table, CUE_COLUMNS, w.tilt_rate_limit_dps, cue.settings.perception),
        "washout": asdict(w),
        "perception_model": asdict(cue.settings.perception),
    }


def leg_motion(table: np.ndarray, dt: float) -> dict:
    """The legs' largest step, speed and acceleration (differences of the rows): a limiter
    that switched branches or bound a new leg abruptly shows here as a jump or a spike."""
    from .cue import CUE_COLUMNS

    a = CUE_COLUMNS.index("leg1_m")
    legs = table[:, a : a + 6]
    step = np.abs(np.diff(legs, axis=0))
    acc = np.abs(np.diff(legs, 2, axis=0)) / (dt * dt)
    return {
        "leg_step_max_m": float(step.max()) if step.size else 0.0,
        "leg_speed_max_mps": float(step.max() / dt) if step.size else 0.0,
        "leg_acceleration_max_mps2": float(acc.max()) if acc.size else 0.0,
    }


def cue_limits_summary(cue) -> dict:
    """The limits as they act on this platform (docs/motion.md#limits), or off; for the
    optimal cueing its own (its boxes, the box guard's braking, the bounds on its commanded
    acceleration, the tilt's limits, the stroke limiter), not the classical input saturation
    and shares, which do not act on it."""
    from . import cue as cm

    if getattr(cue, "cueing", "classical") == "mpc":
        st, w = cue.mpc, cue.washout
        return {
            "on": True,
            "cueing": "mpc",
            "boxes": cue.summary()["mpc"]["boxes"],
            "brake_mps2": st.brake_mps2,
            "yaw_brake_dps2": st.yaw_brake_dps2,
            "acc_max_mps2": st.acc_max_mps2,
            "jerk_max_mps3": st.jerk_max_mps3,
            "tilt_angle_limit_deg": w.tilt_angle_limit_deg,
            "tilt_rate_limit_dps": w.tilt_rate_limit_dps,
            "tilt_acc_limit_dps2": w.tilt_acc_limit_dps2,
            "stroke_limiter_knee": cue.platform.knee,
            "hold_s": cm.HOLD_S,
        }
    lim = cue.limits
    if lim is None:
        return {"on": False}
    names = ("surge_mps2", "sway_mps2", "heave_mps2", "roll_rate_dps", "pitch_rate_dps", "yaw_rate_dps")
    return {
        "on": True,
        "tilt_angle_limit_deg": lim.tilt_angle_limit_deg,
        "rig_tilt_limit_deg": lim.rig_tilt_limit_deg,
        "input_saturation": dict(zip(names, lim.saturation, strict=True)),
        "tilt_share": cm.TILT_SHARE,
        "translation_share": list(cm.TRANSLATION_SHARE),
        "rotation_share": cm.ROTATION_SHARE,
        "hold_s": cm.HOLD_S,
    }


def cmd_cue(args) -> int:
    check_cueing(args.cueing)
    if args.translational_frame is not None and args.fit_platform is not None:
        raise CueOptionError(
            f"--translational-frame {args.translational_frame}: not with --fit-platform (the fit keeps the "
            "platform file's [washout] translational_frame; set it there)"
        )
    if args.fit_platform is not None:
        return _cmd_fit(args)
    if args.stroke_share is not None:
        raise CueOptionError("--stroke-share: needs --fit-platform OUT.toml")
    if len(args.file) != 1:
        raise CueOptionError(
            f"cue: {len(args.file)} files given: give one run CSV or log (or --fit-platform OUT.toml and any drives)"
        )
    paths = cue_drive(
        args.file[0],
        platform=args.platform,
        vehicle=args.vehicle,
        out=args.out,
        plot=not args.no_plot,
        fmt=args.fmt,
        every=args.every,
        precision=args.precision,
        cueing=args.cueing,
        translational_frame=args.translational_frame,
    )
    for p in paths:
        print(f"wrote {p}")
    summary = json.loads(paths[1].read_text(encoding="utf-8"))
    print(format_perception(summary))
    return 0


def _cmd_fit(args) -> int:
    from .tune import fit_platform

    share = 0.9 if args.stroke_share is None else args.stroke_share
    path, fit = fit_platform(args.fit_platform, args.file, args.platform, args.vehicle, share)
    print(f"wrote {path}")
    capped = " (capped at the largest gain a file allows)" if fit.capped else ""
    print(
        f"gains x{fit.factor:.4g}{capped}: largest stroke share {fit.share:.4f} (asked <= {fit.target:g}) "
        f"on {len(fit.drives)} drives: {', '.join(fit.drives)}"
    )
    return 0


def format_perception(summary: dict) -> str:
    lines = ["axis    RMS perceived error   no motion   false cue  missing cue"]
    for axis, e in summary["perception"]["axes"].items():
        lines.append(
            f"{axis:6s}  {e['rms_error']:10.4f}   {e['rms_error_no_motion']:10.4f}  {e['unit']:6s}"
            f"{100 * e['false_cue_share']:6.1f} %  {100 * e['missing_cue_share']:6.1f} %"
        )
    p = summary["perception"]
    lines.append(
        f"tilt rate max {p['tilt_rate_max_dps']:.4f} deg/s (limit {p['tilt_rate_limit_dps']:g}), "
        f"legs inside stroke: {summary['legs_inside_stroke']}"
    )
    return "\n".join(lines)


def add_cueing_option(p) -> None:
    """``--cueing``, shared by ``cue``, ``serve`` and ``drive``."""
    p.add_argument(
        "--cueing",
        choices=CUEING_METHODS,
        help="motion cueing algorithm (default classical: the washout; mpc: the optimal cueing, docs/motion.md)",
    )


def add_live_motion_options(p, motion_help: str, platform_help: str) -> None:
    """``--motion [PLATFORM.toml]``, ``--platform`` and ``--cueing``: the live cue's options, one
    definition for ``serve`` and ``drive`` (which passes them on to its server)."""
    p.add_argument("--motion", nargs="?", const="", metavar="PLATFORM.toml", help=motion_help)
    p.add_argument("--platform", metavar="FILE", help=platform_help)
    add_cueing_option(p)


def register(subparsers) -> None:
    from ..results import add_output_options

    p = subparsers.add_parser(
        "cue", help="motion cue of a run CSV or server log: DIR/<name>_cue.csv, .json and figures (docs/motion.md)"
    )
    p.add_argument(
        "file",
        nargs="*",
        help="run CSV (singletrack run) or server log (serve --log: CSV or .parquet folder); with --fit-platform "
        "the reference drives: any of those, built-in scenario names or scenario TOML files (default: every "
        "built-in scenario)",
    )
    p.add_argument(
        "--fit-platform",
        metavar="OUT",
        help="scale the washout gains of --platform so the reference drives use at most --stroke-share of the "
        "stroke, and write the tuned platform file OUT (docs/motion.md#fitting-the-gains)",
    )
    p.add_argument(
        "--stroke-share",
        type=float,
        metavar="S",
        help="with --fit-platform: the largest share of each leg's stroke (from neutral) to use (default 0.9)",
    )
    p.add_argument(
        "--platform",
        metavar="FILE",
        help="platform TOML file: geometry and the cue's tuning (default: the built-in generic hexapod)",
    )
    add_cueing_option(p)
    p.add_argument(
        "--translational-frame",
        choices=("car", "inertial"),  # platform.TRANSLATIONAL_FRAMES (tests/test_cue_limits.py checks)
        help="classical cueing: filter the car's force in the car's frame (car) or in the tilted platform's "
        "(inertial); overrides the platform file's [washout] translational_frame (docs/motion.md#limits)",
    )
    p.add_argument("--vehicle", help="vehicle for the driver's head position (default: the log's, else bmw_e90_320i)")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--no-plot", action="store_true", help="no PNG figures")
    add_output_options(p, "the cue table DIR/<name>_cue.csv or .parquet")
    p.set_defaults(func=cmd_cue)
