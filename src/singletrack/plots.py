"""Figures like the report's chapter 3, from a result table (edge units)."""

from __future__ import annotations

from pathlib import Path

from .files import replaced_when_complete
from .names import check_name, output_path
from .results import Result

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


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_result(result: Result, out_dir: str | Path) -> list[Path]:
    """Write the figure set for ``result`` into ``out_dir``; returns the paths."""
    check_name("output", "name", result.name)
    plt = _mpl()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = result["time_s"]
    paths = []
    for suffix, title, cols, ylabel in TIME_FIGURES:
        fig, ax = plt.subplots(figsize=(8, 4.2))
        for col, label in cols:
            ax.plot(t, result[col], label=label, lw=1.2)
        ax.set_title(f"{result.name}: {title}")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
        paths.append(_save(fig, output_path(out, result.name, f"_{suffix}.png"), plt))
    paths.append(_save(_engine_figure(result, plt), output_path(out, result.name, "_engine.png"), plt))
    paths.append(_save(_path_figure(result, plt), output_path(out, result.name, "_path.png"), plt))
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


def _path_figure(result: Result, plt):
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot(result["x_m"], result["y_m"], label="CoG path")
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
    a = axes[0, 0]
    a.plot(t, result["vx_mps"], label="$V_x$ [m/s]")
    a.plot(t, result["brake_force_n"] / 1000.0, label="brake force [kN]")
    a.set_xlabel("time [s]")
    a.set_ylabel("[m/s], [kN]")
    a.set_title("longitudinal")
    a.legend()
    a = axes[0, 1]
    a.plot(t, result["ay_mps2"], label="$a_y$ [m/s²]")
    a.plot(t, result["yaw_rate_dps"], label="yaw rate [deg/s]")
    a.set_xlabel("time [s]")
    a.set_ylabel("[m/s²], [deg/s]")
    a.set_title("lateral")
    a.legend()
    a = axes[1, 0]
    a.plot(t, result["engine_speed_rpm"], label="engine speed [rpm]")
    a.plot(t, result["gear"] * 1000.0, label="gear × 1000")
    a.set_xlabel("time [s]")
    a.set_ylabel("[rpm]")
    a.set_title("engine and gear")
    a.legend()
    a = axes[1, 1]
    a.plot(result["x_m"], result["y_m"])
    a.set_aspect("equal", adjustable="datalim")
    a.set_xlabel("X [m]")
    a.set_ylabel("Y [m]")
    a.set_title("path")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"singletrack {result.name} ({result.meta.get('variant', 'default')} variant)")
    return fig
