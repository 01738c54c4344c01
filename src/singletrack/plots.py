"""Figures like the report's chapter 3, from a result table (edge units), or from a CSV with ``load_run``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import SingletrackError
from .files import replaced_when_complete
from .names import check_name, output_path
from .results import Result
from .signals import OUTPUT_NAMES


class RunFileError(SingletrackError):
    """A CSV that does not hold a singletrack run."""


def load_run(path: str | Path) -> Result:
    """A run from a CSV: one written by ``singletrack run``/``cockpit``/``Result.to_csv``, or a
    ``serve --log`` CSV (its ``#`` lines skipped, the output columns picked out of its wider rows)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise RunFileError(f"{path}: cannot read ({exc.strerror})") from None
    body = [line for line in lines if line and not line.startswith("#")]
    if not body:
        raise RunFileError(f"{path}: empty, no header line")
    header = body[0].split(",")
    missing = [n for n in OUTPUT_NAMES if n not in header]
    if missing:
        raise RunFileError(f"{path}: not a singletrack run: no column {missing[0]!r} ({len(missing)} columns missing)")
    cols = [header.index(n) for n in OUTPUT_NAMES]
    try:
        rows = np.array([[float(f) for f in line.split(",")] for line in body[1:]], dtype=np.float64)
    except ValueError as exc:
        raise RunFileError(f"{path}: a row that is not numbers ({exc})") from None
    if rows.size == 0:
        raise RunFileError(f"{path}: no rows")
    if rows.ndim != 2 or rows.shape[1] != len(header):
        raise RunFileError(f"{path}: rows have a different number of fields than the header")
    return Result(np.ascontiguousarray(rows[:, cols]), path.stem, {"source": str(path)})


#: (file suffix, title, [(column, label)], y label) — one figure per group, time on x.
TIME_FIGURES = (
    (
        "speeds",
        "Velocities of the CoG",
        [("vx_mps", "$V_x$"), ("vy_mps", "$V_y$"), ("vz_mps", "$V_z$")],
        "velocity [m/s]",
    ),
    ("accelerations", "Accelerations of the CoG", [("ax_mps2", "$a_x$"), ("ay_mps2", "$a_y$")], "acceleration [m/s²]"),
    (
        "yaw_rate",
        "Yaw rate and steering angle",
        [("yaw_rate_dps", "yaw rate [deg/s]"), ("steer_deg", "road-wheel angle δ [deg]")],
        "[deg/s], [deg]",
    ),
    ("brake_force", "Brake force (service + handbrake)", [("brake_force_n", "brake force")], "force [N]"),
    (
        "tyre_forces",
        "Axle tyre forces",
        [("fx_front_n", "$F_{x1}$"), ("fx_rear_n", "$F_{x2}$"), ("fy_front_n", "$F_{y1}$"), ("fy_rear_n", "$F_{y2}$")],
        "force [N]",
    ),
    (
        "slip_angles",
        "Slip angles",
        [("alpha_front_deg", "front α₁"), ("alpha_rear_deg", "rear α₂"), ("beta_deg", "body slip β")],
        "angle [deg]",
    ),
    (
        "aligning_torques",
        "Aligning torques",
        [
            ("yaw_moment_nm", "yaw moment $M_z$ (eq. 1-31)"),
            ("front_aligning_torque_nm", "front self-aligning $M_{z1}$"),
            ("steering_torque_nm", "steering-wheel torque"),
        ],
        "torque [N m]",
    ),
)


#: Below this CoG speed the slip figure leaves β out: at a stop u reaches 0 a moment before the
#: last mm/s of v dies away, and atan(v/|u|) then reads 90° for a car that is all but still.
BETA_MIN_SPEED_MPS = 0.1
SLIP_NOTE = f"β = atan(v/|u|) not drawn below {BETA_MIN_SPEED_MPS:g} m/s, where it is the direction of a creep of mm/s"


def _column(result: Result, col: str) -> np.ndarray:
    """A column as drawn: β masked at walking-pace-and-below speeds (see ``BETA_MIN_SPEED_MPS``)."""
    if col != "beta_deg":
        return result[col]
    speed = np.hypot(result["vx_mps"], result["vy_mps"])
    return np.where(speed < BETA_MIN_SPEED_MPS, np.nan, result[col])


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_result(result: Result, out_dir: str | Path, compare: Result | None = None) -> list[Path]:
    """Write the figure set for ``result`` into ``out_dir``; returns the paths.

    With ``compare``, the time figures also draw that run, dashed, in the same colours."""
    check_name("output", "name", result.name)
    plt = _mpl()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = result["time_s"]
    paths = []
    for suffix, title, cols, ylabel in TIME_FIGURES:
        fig, ax = plt.subplots(figsize=(8, 4.2))
        for i, (col, label) in enumerate(cols):
            ax.plot(
                t,
                _column(result, col),
                label=label if compare is None else f"{label}, {result.name}",
                lw=1.2,
                color=f"C{i}",
            )
            if compare is not None:
                ax.plot(
                    compare["time_s"],
                    _column(compare, col),
                    "--",
                    lw=1.0,
                    color=f"C{i}",
                    label=f"{label}, {compare.name}",
                )
        if suffix == "slip_angles":
            ax.text(0.01, 0.02, SLIP_NOTE, transform=ax.transAxes, fontsize=7, color="0.35")
        title = title if compare is None else f"{title} (dashed: {compare.name})"
        ax.set_title(f"{result.name}: {title}")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
        paths.append(_save(fig, output_path(out, result.name, f"_{suffix}.png"), plt))
    paths.append(_save(_engine_figure(result, plt), output_path(out, result.name, "_engine.png"), plt))
    paths.append(_save(_path_figure(result, plt, compare), output_path(out, result.name, "_path.png"), plt))
    paths.append(_save(overview_figure(result, plt), output_path(out, result.name, "_overview.png"), plt))
    return paths


def _save(fig, path: Path, plt) -> Path:
    fig.tight_layout()
    try:
        with replaced_when_complete(path) as tmp:
            fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path


def _engine_figure(result: Result, plt):
    t = result["time_s"]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(t, result["engine_speed_rpm"], label="engine speed", color="C0")
    a1.plot(t, result["wheel_speed_rpm"], label="driven-wheel speed", color="C2")
    a1.set_ylabel("speed [rpm]")
    a1.set_title(f"{result.name}: engine and gear")
    g = a1.twinx()
    g.step(t, result["gear"], where="post", color="C3", label="gear", lw=1.0)
    g.set_ylabel("gear [-1 = R, 0 = N]")
    g.set_ylim(-1.5, 6.5)
    h1, l1 = a1.get_legend_handles_labels()
    h2, l2 = g.get_legend_handles_labels()
    a1.legend(h1 + h2, l1 + l2, loc="upper right")
    a1.grid(True, alpha=0.3)
    a2.plot(t, result["engine_torque_nm"], label="engine torque", color="C1")
    a2.step(
        t,
        result["clutch_state"] * 50.0,
        where="post",
        label="clutch state × 50 (0 open, 1 slip, 2 locked)",
        color="C4",
        lw=0.8,
    )
    a2.set_ylabel("torque [N m]")
    a2.set_xlabel("time [s]")
    a2.grid(True, alpha=0.3)
    a2.legend(loc="upper right")
    return fig


def _path_figure(result: Result, plt, compare: Result | None = None):
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot(result["x_m"], result["y_m"], label="CoG path" if compare is None else f"CoG path, {result.name}")
    if compare is not None:
        ax.plot(compare["x_m"], compare["y_m"], "--", label=f"CoG path, {compare.name}")
    ax.plot(result["x_m"][:1], result["y_m"][:1], "go", label="start")
    ax.plot(result["x_m"][-1:], result["y_m"][-1:], "rs", label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_title(f"{result.name}: vehicle path")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    return fig


def overview_figure(result: Result, plt=None):
    """Four panels: speed, lateral acceleration and yaw rate, engine, path."""
    plt = plt or _mpl()
    t = result["time_s"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    r = result
    panels = (
        (
            "longitudinal",
            "[m/s], [kN]",
            ((r["vx_mps"], "$V_x$ [m/s]"), (r["brake_force_n"] / 1000.0, "brake force [kN]")),
        ),
        ("lateral", "[m/s²], [deg/s]", ((r["ay_mps2"], "$a_y$ [m/s²]"), (r["yaw_rate_dps"], "yaw rate [deg/s]"))),
        (
            "engine and gear",
            "[rpm]",
            ((r["engine_speed_rpm"], "engine speed [rpm]"), (r["gear"] * 1000.0, "gear × 1000")),
        ),
    )
    for a, (title, unit, lines) in zip(axes.flat, panels, strict=False):
        for values, label in lines:
            a.plot(t, values, label=label)
        a.set_xlabel("time [s]")
        a.set_ylabel(unit)
        a.set_title(title)
        a.legend()
    a = axes[1, 1]
    a.plot(result["x_m"], result["y_m"])
    a.set_aspect("equal", adjustable="datalim")
    a.set_xlabel("X [m]")
    a.set_ylabel("Y [m]")
    a.set_title("path")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    variant = result.meta.get("variant")
    fig.suptitle(f"singletrack {result.name}" + (f" ({variant} variant)" if variant else ""))
    return fig
