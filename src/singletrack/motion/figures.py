"""Figures of a cued drive: car vs platform specific force, perceived signals,
leg lengths against their limits, and the workspace: each leg's share of its stroke
over time and the pose against the rig's envelope (PNG, matplotlib as ``plots.py``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .cue import CUE_COLUMNS


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path, plt) -> Path:
    from ..files import replaced_when_complete

    fig.tight_layout()
    with replaced_when_complete(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def envelope(platform, axes: tuple[int, int], share: float = 1.0, n: int = 72) -> np.ndarray:
    """(n, 2) boundary of the poses in the plane of two pose axes (0-2 displacement [m],
    3-5 angle [rad]; the others zero) whose legs use ``share`` of the stroke: bisection
    along n rays from neutral."""
    out = np.empty((n, 2))
    for k, phi in enumerate(np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)):
        d = np.zeros(6)
        d[axes[0]], d[axes[1]] = np.cos(phi), np.sin(phi)
        lo, hi = 0.0, 2.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if platform.share_of_pose(mid * d) <= share:
                lo = mid
            else:
                hi = mid
        out[k] = lo * np.cos(phi), lo * np.sin(phi)
    return out


def plot_workspace(table: np.ndarray, platform, out: Path, name: str) -> Path:
    """Each leg's share of the way from neutral to its end over time (signed: + longer), and
    the head's surge/sway and the roll/pitch of the drive against the rig's envelope (all
    other pose axes at neutral) at the limiter's knee and at the stroke's end."""
    plt = _mpl()
    ix = {n: i for i, n in enumerate(CUE_COLUMNS)}
    step = max(1, table.shape[0] // 20000)
    t = table[::step, ix["time_s"]]
    legs = table[::step, ix["leg1_m"] : ix["leg6_m"] + 1]
    n0 = platform.neutral_legs()
    share = np.where(legs >= n0, (legs - n0) / (platform.leg_max_m - n0), (legs - n0) / (n0 - platform.leg_min_m))
    fig = plt.figure(figsize=(10, 7.5))
    ax = fig.add_subplot(2, 1, 1)
    for i in range(6):
        ax.plot(t, share[:, i], lw=0.9, label=f"leg {i + 1}")
    for y, style in ((1.0, "-"), (-1.0, "-"), (platform.knee, ":"), (-platform.knee, ":")):
        ax.axhline(y, color="k", ls=style, lw=0.8)
    ax.set_ylim(-1.1, 1.1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("share of the stroke (+ longer)")
    ax.set_title(f"{name}: legs against the stroke ({platform.name}; dotted: the limiter's knee)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", ncol=6, fontsize=8)
    for k, (axes, cols, unit, scale) in enumerate(
        (((0, 1), ("surge_m", "sway_m"), "m", 1.0), ((3, 4), ("roll_deg", "pitch_deg"), "deg", np.degrees(1.0)))
    ):
        ax = fig.add_subplot(2, 2, 3 + k)
        ax.plot(table[::step, ix[cols[0]]], table[::step, ix[cols[1]]], lw=0.6, color="C0", label="drive")
        for sh, style in ((platform.knee, ":"), (1.0, "-")):
            e = envelope(platform, axes, sh) * scale
            ax.plot(np.append(e[:, 0], e[0, 0]), np.append(e[:, 1], e[0, 1]), "k" + style, lw=0.9)
        ax.set_xlabel(f"{cols[0]} [{unit}]")
        ax.set_ylabel(f"{cols[1]} [{unit}]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.set_title("pose envelope (the other axes neutral)", fontsize=9)
    return _save(fig, out / f"{name}_cue_workspace.png", plt)


def plot_cue(table: np.ndarray, summary: dict, out: Path, name: str, platform=None) -> list[Path]:
    plt = _mpl()
    ix = {n: i for i, n in enumerate(CUE_COLUMNS)}
    t = table[:, ix["time_s"]]
    step = max(1, table.shape[0] // 20000)  # enough points for a 110-dpi figure
    t = t[::step]

    def col(n):
        return table[::step, ix[n]]

    def car_and_platform(panels, labels: tuple[str, str], title: str, path: Path) -> Path:
        """Three stacked panels over time, each the car's curve and the platform's."""
        fig, axs = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
        for ax, (ylabel, car, plat) in zip(axs, panels, strict=True):
            ax.plot(t, col(car), label=labels[0], lw=1.1)
            ax.plot(t, col(plat), label=labels[1], lw=1.1)
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
        axs[0].set_title(title)
        axs[0].legend(loc="best")
        axs[-1].set_xlabel("time [s]")
        return _save(fig, path, plt)

    paths = [
        car_and_platform(
            [(f"$f_{a}$ [m/s²]", f"car_f{a}_mps2", f"platform_f{a}_mps2") for a in "xyz"],
            ("car, at the driver's head", "platform, at the driver's head"),
            f"{name}: specific force, car vs platform",
            out / f"{name}_cue_specific_force.png",
        ),
        car_and_platform(
            [
                ("perceived surge [m/s²]", "perceived_car_fx_mps2", "perceived_platform_fx_mps2"),
                ("perceived sway [m/s²]", "perceived_car_fy_mps2", "perceived_platform_fy_mps2"),
                ("perceived yaw rate [deg/s]", "perceived_car_yaw_rate_dps", "perceived_platform_yaw_rate_dps"),
            ],
            ("car", "platform"),
            f"{name}: perceived (otolith, canals, thresholds)",
            out / f"{name}_cue_perceived.png",
        ),
    ]

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i in range(1, 7):
        ax.plot(t, col(f"leg{i}_m"), label=f"leg {i}", lw=1.0)
    for lim in (summary["leg_min_m"], summary["leg_max_m"]):
        ax.axhline(lim, color="k", ls="--", lw=0.9)
    ax.set_title(f"{name}: leg lengths and the stroke ({summary['platform']})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("leg length [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", ncol=3)
    paths.append(_save(fig, out / f"{name}_cue_legs.png", plt))
    if platform is not None:
        paths.append(plot_workspace(table, platform, out, name))
    return paths
