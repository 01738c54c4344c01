"""Motion-cueing checks: the discrete filters against their continuous transfer
functions (scipy.signal, independent of the code under test), tilt coordination
under a sustained force, and the cue of every built-in drive plus an ISO 3888-1
lane change, a full-throttle launch and a full-brake stop from 100 km/h
(legs inside the stroke, tilt rate within its limit, perceived error below "no
motion" on the axes the car excites); the cue with its limits off against a
scipy.signal simulation of the documented transfer functions; and with its limits on,
legs in stroke with continuous velocity on those drives, on the built-in rig and on a
0.24 m-stroke one."""

from __future__ import annotations

import math

import numpy as np

from ..motion.cue import CUE_COLUMNS, Cue, head_position
from ..motion.perception import EXCITED_AXES, PerceptionParams, perception_figures
from ..motion.washout import WashoutParams
from ..scenario import builtin_scenario_names
from ..signals import OUTPUT_NAMES
from . import theory
from .core import CheckResult, Context, Metric
from .dlc import DoubleLaneChange

KMH = 1.0 / 3.6
COL = {n: i for i, n in enumerate(CUE_COLUMNS)}


def _continuous_filters() -> list[tuple[str, tuple[float, ...], tuple[float, ...]]]:
    """(name, numerator, denominator) of every filter's main output, written out here
    from the default parameters (powers of s, highest first), not taken from the code."""
    w, p = WashoutParams(), PerceptionParams()
    out: list[tuple[str, tuple[float, ...], tuple[float, ...]]] = []
    for name, ax in (("surge", w.surge), ("sway", w.sway), ("heave", w.heave)):
        quad = [1.0, 2.0 * ax.zeta * ax.w_rad_s, ax.w_rad_s**2]
        out.append((f"{name} position", (ax.gain, 0.0), tuple(np.polymul(quad, [1.0, ax.wb_rad_s]))))
    for name, wl in (("x", w.tilt_x_w_rad_s), ("y", w.tilt_y_w_rad_s)):
        out.append((f"tilt low-pass {name}", (wl * wl,), (1.0, 2.0 * w.tilt_zeta * wl, wl * wl)))
    for name, r in (("roll", w.roll), ("pitch", w.pitch), ("yaw", w.yaw)):
        out.append((f"{name} angle", (r.gain, 0.0), (1.0, 2.0 * r.zeta * r.w_rad_s, r.w_rad_s**2)))
    ta, tl, ts, k = p.otolith_tau_a_s, p.otolith_tau_l_s, p.otolith_tau_s_s, p.otolith_gain
    out.append(("otolith", (k * ta, k), tuple(np.polymul([tl, 1.0], [ts, 1.0]))))
    ta, tl, ts = p.canal_tau_a_s, p.canal_tau_l_s, p.canal_tau_s_s
    out.append(("canal", (ta * tl, 0.0, 0.0), tuple(np.polymul(np.polymul([ta, 1.0], [tl, 1.0]), [ts, 1.0]))))
    return out


#: filter index in Cue (washout.py / cue.py order) of each row of _continuous_filters()
_FILTER_INDEX = (0, 1, 2, 3, 4, 5, 6, 7, 8, 11)


def filter_errors(dt: float = 0.001) -> list[tuple[str, float, float, float]]:
    """Per filter: (name, largest step-response error relative to its peak, largest
    relative frequency-response error at 0.01 ... 10 rad/s, and the bound a
    zero-order hold allows there: its half-step delay w dt / 2 plus second-order
    terms ((w dt)^2 + (p dt)^2) / 8, p the fastest pole)."""
    import warnings

    from scipy import signal

    cue = Cue(dt)
    rows = []
    t = np.arange(0.0, 40.0, dt)
    w = np.logspace(-2, 1, 60)
    for (name, num, den), i in zip(_continuous_filters(), _FILTER_INDEX, strict=True):
        d = cue.discrete[i]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", signal.BadCoefficients)
            _, y_ref = signal.step(signal.lti(num, den), T=t)
            _, h_ref = signal.freqs(num, den, worN=w)
        x = np.zeros(3)
        y = np.empty(t.size)
        for k in range(t.size):  # the discrete filter as the cue step runs it
            y[k] = d.Cd[0] @ x + d.Dd[0] * 1.0
            x = d.Ad @ x + d.Bd * 1.0
        step_err = float(np.max(np.abs(y - y_ref)) / max(np.max(np.abs(y_ref)), 1e-12))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", signal.BadCoefficients)
            sysd = signal.dlti(d.Ad, d.Bd.reshape(-1, 1), d.Cd[:1], d.Dd[:1].reshape(1, 1), dt=dt)
            _, h = signal.dfreqresp(sysd, w=w * dt)
        freq_err = float(np.max(np.abs(h.ravel() - h_ref) / np.abs(h_ref)))
        p_max = float(np.max(np.abs(np.roots(den))))
        rows.append((name, step_err, freq_err, dt * w[-1] / 2.0 + ((w[-1] * dt) ** 2 + (p_max * dt) ** 2) / 8.0))
    return rows


def check_motion_filters(ctx: Context) -> CheckResult:
    rows = filter_errors(ctx.dt)
    metrics = []
    for name, step_err, freq_err, bound in rows:
        metrics.append(Metric(f"{name}: step response, largest error / peak", 0.0, step_err, 1e-9, "", "max"))
        metrics.append(
            Metric(f"{name}: frequency response 0.01–10 rad/s, relative error", 0.0, freq_err, bound, "", "max")
        )
    return CheckResult(
        "motion_filters",
        "Motion cueing: discrete filters vs their continuous transfer functions",
        "scipy.signal step() and freqs() of each continuous transfer function, written out from the parameters",
        [
            "zero-order hold samples the continuous step response exactly: only rounding remains (1e-9 of the peak);",
            "its frequency response differs from the continuous one by the hold's half-step delay, "
            "|1 - e^(-j w dt / 2)| <= w dt / 2 at the highest frequency compared, plus second-order terms "
            "((w dt)^2 + (p dt)^2) / 8 with p the fastest pole (the canals' 200 rad/s).",
        ],
        metrics,
        _filters_plot(ctx.dt),
    )


def _filters_plot(dt: float):
    def plot(plt):
        import warnings

        from scipy import signal

        cue = Cue(dt)
        w = np.logspace(-2, 1.5, 200)
        fig, ax = plt.subplots(figsize=(8, 5))
        for (name, num, den), i in zip(_continuous_filters(), _FILTER_INDEX, strict=True):
            d = cue.discrete[i]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", signal.BadCoefficients)
                _, h_ref = signal.freqs(num, den, worN=w)
                sysd = signal.dlti(d.Ad, d.Bd.reshape(-1, 1), d.Cd[:1], d.Dd[:1].reshape(1, 1), dt=dt)
                _, h = signal.dfreqresp(sysd, w=w * dt)
            (line,) = ax.loglog(w, np.abs(h.ravel()), "-", lw=1.2, label=f"{name} (ZOH, 1 ms)")
            ax.loglog(w, np.abs(h_ref), "--", color=line.get_color(), lw=0.9)
        ax.set(
            xlabel="angular frequency [rad/s]",
            ylabel="|H| (solid: discrete, dashed: continuous)",
            title="Washout and perception filters: discrete vs continuous",
        )
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        return fig

    return plot


def sustained_force_cue(f_x: float = -3.0, duration: float = 40.0, dt: float = 0.001) -> np.ndarray:
    """Cue rows for a car that holds a constant longitudinal specific force f_x from t = 1 s."""
    cue = Cue(dt)
    n = int(round(duration / dt)) + 1
    rows = np.zeros((n, len(OUTPUT_NAMES)))
    rows[:, OUTPUT_NAMES.index("time_s")] = np.arange(n) * dt
    rows[:, OUTPUT_NAMES.index("ax_mps2")] = np.where(np.arange(n) * dt >= 1.0, f_x, 0.0)
    return cue.run(rows)


def check_motion_tilt(ctx: Context) -> CheckResult:
    w = WashoutParams()
    f_x, g = -3.0, 9.81
    tab = sustained_force_cue(f_x, dt=ctx.dt)
    pitch = tab[:, COL["pitch_deg"]]
    rate = np.abs(np.diff(pitch)) / ctx.dt
    limits = Cue(ctx.dt).limits
    assert limits is not None
    lim = limits.tilt_angle_limit_deg  # the washout's 10 deg, or what the rig's stroke allows (motion_limits)
    expect = math.degrees(-math.asin(max(-math.sin(math.radians(lim)), w.tilt_gain_x * f_x / g)))
    metrics = [
        Metric("pitch after 40 s, deg (-asin(k f_x / g))", expect, float(pitch[-1]), 1e-3 * abs(expect), "deg"),
        Metric("largest pitch rate, deg/s", w.tilt_rate_limit_dps, float(rate.max()), 1e-6, "deg/s", "max"),
        Metric("largest |pitch|, deg (angle limit)", lim, float(np.abs(pitch).max()), 1e-9, "deg", "max"),
        Metric("surge after 40 s, m (washed back)", 0.0, float(tab[-1, COL["surge_m"]]), 2e-3, "m"),
    ]

    def plot(plt):
        t = tab[:, COL["time_s"]]
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        a1.plot(t, pitch, label="platform pitch")
        a1.axhline(expect, ls="--", color="k", lw=0.9, label="-asin(k f_x / g)")
        a1.plot(t, np.minimum(w.tilt_rate_limit_dps * np.maximum(t - 1.0, 0.0), expect), ":", label="rate limit")
        a1.set_ylabel("pitch [deg]")
        a1.legend(loc="best")
        a2.plot(t, tab[:, COL["surge_m"]], label="surge (head displacement)")
        a2.axhline(0.0, ls="--", color="k", lw=0.9)
        a2.set_ylabel("surge [m]")
        a2.set_xlabel("time [s]")
        a2.legend(loc="best")
        a1.set_title(f"Sustained f_x = {f_x:g} m/s² from t = 1 s")
        for ax in (a1, a2):
            ax.grid(True, alpha=0.3)
        return fig

    return CheckResult(
        "motion_tilt",
        "Motion cueing: tilt coordination under a sustained braking force",
        "asin of the scaled low-passed specific force; the rate and angle limits",
        [
            "a constant -3 m/s^2 from t = 1 s, cued for 40 s: the 3rd-order surge channel returns to neutral, "
            "the tilt settles at the coordinated angle, never faster than the rate limit"
        ],
        metrics,
        plot,
    )


_DRIVES: dict[tuple, dict] = {}


def _ratio_bars(plt, names, ratio, baseline, ylabel, title):
    """One bar per excited axis and drive of ``ratio(drive, axis)`` against a dashed 1 (``baseline``)."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    x = np.arange(len(names))
    for k, axis in enumerate(EXCITED_AXES):
        ax.bar(x + (k - 1) * 0.27, [ratio(n, axis) for n in names], 0.27, label=axis)
    ax.axhline(1.0, color="k", ls="--", lw=0.9, label=baseline)
    ax.set_xticks(x, names, rotation=30, ha="right")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(loc="lower right")
    return fig


def motion_drives(ctx: Context) -> dict:
    """The drives the cue is checked on: every built-in scenario, an ISO 3888-1
    lane change at 80 km/h, a full-throttle launch and a full-brake stop from 100 km/h
    (simulated once per car, variant and step, shared by the motion checks)."""
    key = (getattr(ctx.vehicle, "path", None), ctx.vehicle.name, ctx.variant, ctx.dt)
    if key not in _DRIVES:
        _DRIVES.clear()
        _DRIVES[key] = _simulate_motion_drives(ctx)
    return _DRIVES[key]


def _simulate_motion_drives(ctx: Context) -> dict:
    drives = {name: ctx.run_builtin(name) for name in builtin_scenario_names()}
    dlc = DoubleLaneChange(theory.Car.from_vehicle(ctx.vehicle, ctx.variant).track + 0.30)  # as the lane-change check
    v = 80.0 * KMH
    drives["iso3888_80"] = ctx.run(
        "iso3888_80",
        round((dlc.length + 100.0) / v, 1),
        {"target_speed_mps": v, "gear_type_switch": 1, "automatic_gear": 6},
        {"vx_mps": v, "x_m": -60.0, "gear": 4},
        path=dlc.path(),
    )
    drives["full_throttle"] = ctx.run(
        "full_throttle", 15.0, {"gear_type_switch": 1, "automatic_gear": 6, "throttle_pedal": 1.0}
    )
    drives["full_brake_100"] = ctx.run(
        "full_brake_100", 20.0, {"brake_pedal": [[0, 0], [1, 0], [1.05, 1]]}, {"vx_mps": 100.0 * KMH, "gear": 0}
    )
    return drives


def cue_result(ctx: Context, result) -> dict:
    """Perception figures, leg use and the limiter's share of one drive's cue."""
    cue = Cue(ctx.dt, None, head_position(ctx.vehicle), float(ctx.vehicle.get("environment.gravity_mps2")))
    tab = cue.run(np.ascontiguousarray(result.data))
    legs = tab[:, COL["leg1_m"] : COL["leg6_m"] + 1]
    fig = perception_figures(tab, CUE_COLUMNS, cue.washout.tilt_rate_limit_dps, cue.settings.perception)
    fig["leg_min_m"], fig["leg_max_m"] = cue.platform.leg_min_m, cue.platform.leg_max_m
    fig["legs_min_m"], fig["legs_max_m"] = float(legs.min()), float(legs.max())
    fig["limiter_active_share"] = float(np.mean(tab[:, COL["limiter_scale"]] < 1.0))
    return fig


def motion_table(ctx: Context) -> list[str]:
    """The docs' table of the cue on the drives of ``motion_drives`` (docs/motion.md, written
    by tools/doc_figures.py): per excited axis the RMS perceived error of the cue and of no
    motion and the false- and missing-cue shares, the tilt channel's largest rate, the legs'
    range and the limiter's active share."""
    lines = [
        "| drive | surge cue / no motion [m/s²] | sway cue / no motion [m/s²] | yaw cue / no motion [deg/s] "
        "| false / missing cue, surge · sway · yaw [%] | max tilt rate [deg/s] | legs min … max [m] | limiter active |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, res in motion_drives(ctx).items():
        f = cue_result(ctx, res)
        cells = [name]
        for axis in EXCITED_AXES:
            e = f["axes"][axis]
            cell = f"{e['rms_error']:.3f} / {e['rms_error_no_motion']:.3f}"
            cells.append(cell if e["excited"] else cell + " (not excited)")
        cells.append(
            " · ".join(
                f"{100 * f['axes'][a]['false_cue_share']:.1f} / {100 * f['axes'][a]['missing_cue_share']:.1f}"
                for a in EXCITED_AXES
            )
        )
        cells += [
            f"{f['tilt_rate_max_dps']:.3f}",
            f"{f['legs_min_m']:.3f} … {f['legs_max_m']:.3f}",
            f"{100 * f['limiter_active_share']:.1f} %",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def check_motion_drives(ctx: Context) -> CheckResult:
    metrics = []
    table = {}
    for name, res in motion_drives(ctx).items():
        f = cue_result(ctx, res)
        table[name] = f
        metrics.append(Metric(f"{name}: shortest leg, m", f["leg_min_m"], f["legs_min_m"], 0.0, "m", "min"))
        metrics.append(Metric(f"{name}: longest leg, m", f["leg_max_m"], f["legs_max_m"], 0.0, "m", "max"))
        metrics.append(
            Metric(
                f"{name}: largest tilt rate, deg/s",
                f["tilt_rate_limit_dps"],
                f["tilt_rate_max_dps"],
                1e-6,
                "deg/s",
                "max",
            )
        )
        for axis in EXCITED_AXES:
            e = f["axes"][axis]
            if e["excited"]:
                metrics.append(
                    Metric(
                        f"{name}: RMS perceived {axis} error vs no motion",
                        e["rms_error_no_motion"],
                        e["rms_error"],
                        0.0,
                        e["unit"],
                        "max",
                    )
                )

    def plot(plt):
        def ratio(n, axis):
            e = table[n]["axes"][axis]
            return e["rms_error"] / e["rms_error_no_motion"] if e["excited"] else np.nan

        return _ratio_bars(
            plt,
            list(table),
            ratio,
            "no motion",
            "RMS perceived error / no motion",
            "Perceived error of the cue relative to no motion (excited axes)",
        )

    return CheckResult(
        "motion_drives",
        "Motion cueing: legs in stroke, tilt rate and perceived error on the drives",
        "the platform's leg limits; the tilt-rate limit; the perceived error of a platform that does not move",
        [
            "a cue must never command a leg outside its stroke; on a flat road the car neither rolls nor pitches, "
            "so tilt can only add rotation and its criterion is the rate limit; on surge, sway and yaw the perceived "
            "error must be below that of no motion (axes a drive does not excite, with zero baseline, are left out)"
        ],
        metrics,
        plot,
        notes=[
            f"{k}: "
            + ", ".join(
                f"{a} {v['axes'][a]['rms_error']:.4f}/{v['axes'][a]['rms_error_no_motion']:.4f}" for a in EXCITED_AXES
            )
            for k, v in table.items()
        ],
    )


def cueing_comparison(ctx: Context, drives: dict | None = None) -> dict:
    """Per drive: the perception figures, leg use, leg acceleration and (mpc) fallbacks of both cueings
    on the built-in platform (benchmarks/cueing.py prints the same table)."""
    from ..motion.mpc import MpcCue

    head, g = head_position(ctx.vehicle), float(ctx.vehicle.get("environment.gravity_mps2"))
    out = {}
    for name, res in (drives if drives is not None else motion_drives(ctx)).items():
        rows = np.ascontiguousarray(res.data)
        row = {}
        for label, cue in (("classical", Cue(ctx.dt, None, head, g)), ("mpc", MpcCue(ctx.dt, None, head, g))):
            tab = cue.run(rows)
            fig = perception_figures(tab, CUE_COLUMNS, cue.washout.tilt_rate_limit_dps, cue.settings.perception)
            legs = tab[:, COL["leg1_m"] : COL["leg6_m"] + 1]
            pf = cue.platform
            neutral = pf.neutral_legs()
            d = legs - neutral
            fig["stroke_share_max"] = float(
                np.max(np.where(d >= 0.0, d / (pf.leg_max_m - neutral), -d / (neutral - pf.leg_min_m)))
            )
            fig["leg_acc_max_mps2"] = float((np.abs(np.diff(legs, 2, axis=0)) / ctx.dt**2).max())
            fig["fallbacks"] = getattr(cue, "fallbacks", 0)
            row[label] = fig
        out[name] = row
    return out


#: The drives of the quick battery's mpc check: one per excited axis mix (surge, sway and yaw; sway and yaw; surge).
MPC_QUICK_DRIVES = ("test1", "iso3888_80", "full_brake_100")


def check_motion_mpc(ctx: Context) -> CheckResult:
    drives = motion_drives(ctx)
    if ctx.quick:
        drives = {k: v for k, v in drives.items() if k in MPC_QUICK_DRIVES}
    table = cueing_comparison(ctx, drives)
    metrics = []
    for name, row in table.items():
        c, m = row["classical"], row["mpc"]
        metrics.append(
            Metric(f"{name}: mpc, largest share of a leg's stroke", 1.0, m["stroke_share_max"], 0.0, "", "max")
        )
        metrics.append(
            Metric(f"{name}: mpc, largest tilt rate, deg/s", m["tilt_rate_limit_dps"], m["tilt_rate_max_dps"], 1e-6,
                   "deg/s", "max")
        )  # fmt: skip
        metrics.append(
            Metric(f"{name}: mpc, largest leg acceleration, m/s²", LEG_ACCELERATION_BOUND, m["leg_acc_max_mps2"],
                   0.0, "m/s²", "max")
        )  # fmt: skip
        metrics.append(
            Metric(f"{name}: mpc, rows given to the classical fallback", 0.0, m["fallbacks"], 0.0, "", "max")
        )
        for axis in EXCITED_AXES:
            if c["axes"][axis]["excited"]:
                metrics.append(
                    Metric(
                        f"{name}: RMS perceived {axis} error, mpc vs classical",
                        c["axes"][axis]["rms_error"],
                        m["axes"][axis]["rms_error"],
                        0.0,
                        c["axes"][axis]["unit"],
                        "max",
                    )
                )

    def plot(plt):
        def ratio(n, axis):
            c, m = table[n]["classical"]["axes"][axis], table[n]["mpc"]["axes"][axis]
            return m["rms_error"] / c["rms_error"] if c["excited"] else np.nan

        return _ratio_bars(
            plt,
            list(table),
            ratio,
            "classical washout",
            "RMS perceived error, mpc / classical",
            "Optimal cueing (mpc) against the classical washout (excited axes)",
        )

    return CheckResult(
        "motion_mpc",
        "Motion cueing: the optimal cueing (mpc) against the classical washout",
        "the classical washout's RMS perceived error on the same drive and platform; the stroke; the tilt-rate "
        "limit; the leg-acceleration bound of motion_limits",
        [
            "the optimal cueing minimises the perceived error the figures measure, under the same stroke and tilt "
            "limits, so on every axis a drive excites it must feel no worse than the classical washout; its legs "
            "stay inside the stroke, their acceleration under the 10 m/s² motion_limits holds the classical cue to "
            "(no velocity step at a force onset), its tilt within the rate limit, with no row left to the fallback"
        ],
        metrics,
        plot,
        notes=[
            f"{k}: "
            + ", ".join(
                f"{a} {v['mpc']['axes'][a]['rms_error']:.4f}/{v['classical']['axes'][a]['rms_error']:.4f}"
                for a in EXCITED_AXES
                if v["classical"]["axes"][a]["excited"]
            )
            + f"; stroke {v['mpc']['stroke_share_max']:.3f}/{v['classical']['stroke_share_max']:.3f}"
            + f"; leg acceleration {v['mpc']['leg_acc_max_mps2']:.2f}/{v['classical']['leg_acc_max_mps2']:.2f} m/s²"
            for k, v in table.items()
        ],
    )


def _smooth_rows(n: int, dt: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Output rows with smooth random accelerations and rates that start at zero (so every
    filter starts at rest), all other columns zero; and those columns by name."""
    t = np.arange(n) * dt
    rng = np.random.default_rng(23)
    cols = {}
    for name, scale in (("ax_mps2", 2.0), ("ay_mps2", 2.0), ("az_mps2", 1.0)) + tuple(
        (f"{a}_rate_dps", s) for a, s in (("roll", 3.0), ("pitch", 3.0), ("yaw", 10.0))
    ):
        x = np.cumsum(rng.normal(size=n)) * math.sqrt(dt)
        cols[name] = scale * (x - x[0]) * np.minimum(t, 1.0)
    rows = np.zeros((n, len(OUTPUT_NAMES)))
    rows[:, OUTPUT_NAMES.index("time_s")] = t
    for name, v in cols.items():
        rows[:, OUTPUT_NAMES.index(name)] = v
    return rows, cols


def bare_filter_errors(dt: float = 0.001, duration: float = 8.0, curves: dict | None = None) -> dict[str, float]:
    """Per pose column: the largest difference, over its peak, between the cue with its limits
    off and the documented channels simulated here with scipy.signal.lsim (zero-order hold)
    from their transfer functions: translational k s / ((s^2 + 2 zeta w s + w^2)(s + w_b)) of
    the specific force, rotational k s / (s^2 + 2 zeta w s + w^2) of the rate, the tilt
    asin(w_t^2 / (s^2 + 2 zeta_t w_t s + w_t^2) of k_t f, over g). Head at the CoG: the
    specific force is the acceleration plus the gravity of the integrated roll and pitch.
    ``curves``, if given, gets the time and each column's (cue, reference) for the figure."""
    from scipy import signal

    from ..motion.cue import CueSettings

    g = 9.81
    n = int(round(duration / dt))
    rows, cols = _smooth_rows(n, dt)
    t = rows[:, OUTPUT_NAMES.index("time_s")]
    cue = Cue(dt, head_position_m=(0.0, 0.0, 0.0), gravity_mps2=g, settings=CueSettings(limits=False))
    tab = cue.run(rows)
    w = WashoutParams()
    p, q, r = (np.radians(cols[f"{a}_rate_dps"]) for a in ("roll", "pitch", "yaw"))
    phi = np.concatenate([[0.0], np.cumsum(p)[:-1] * dt])
    theta = np.concatenate([[0.0], np.cumsum(q)[:-1] * dt])
    f = (
        cols["ax_mps2"] - g * np.sin(theta),
        cols["ay_mps2"] + g * np.sin(phi) * np.cos(theta),
        cols["az_mps2"] + g * np.cos(phi) * np.cos(theta) - g,
    )

    def lsim(num, den, u):
        return signal.lsim((num, den), u, t, interp=False)[1]

    out = {}
    for j, (name, ax) in enumerate((("surge_m", w.surge), ("sway_m", w.sway), ("heave_m", w.heave))):
        den = np.polymul([1.0, 2.0 * ax.zeta * ax.w_rad_s, ax.w_rad_s**2], [1.0, ax.wb_rad_s])
        ref = lsim([ax.gain, 0.0], den, f[j])
        out[name] = float(np.abs(tab[:, COL[name]] - ref).max() / np.abs(ref).max())
        if curves is not None:
            curves[name] = (tab[:, COL[name]], ref)

    def tilt(wl, k, u):
        return np.arcsin(lsim([wl * wl], [1.0, 2.0 * w.tilt_zeta * wl, wl * wl], k * u) / g)

    tilts = (tilt(w.tilt_y_w_rad_s, w.tilt_gain_y, f[1]), -tilt(w.tilt_x_w_rad_s, w.tilt_gain_x, f[0]), 0.0)
    channels = zip(("roll_deg", "pitch_deg", "yaw_deg"), (w.roll, w.pitch, w.yaw), (p, q, r), tilts, strict=True)
    for name, rot, rate, tl in channels:
        ref = np.degrees(lsim([rot.gain, 0.0], [1.0, 2.0 * rot.zeta * rot.w_rad_s, rot.w_rad_s**2], rate) + tl)
        out[name] = float(np.abs(tab[:, COL[name]] - ref).max() / np.abs(ref).max())
        if curves is not None:
            curves[name] = (tab[:, COL[name]], ref)
    if curves is not None:
        curves["time_s"] = t
    return out


def check_motion_bare_filters(ctx: Context) -> CheckResult:
    curves: dict = {}
    errors = bare_filter_errors(ctx.dt, curves=curves)
    metrics = [Metric(f"{name}: largest error / peak", 0.0, e, 1e-9, "", "max") for name, e in errors.items()]

    def plot(plt):
        t = curves["time_s"]
        fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for ax, names, unit in (
            (axs[0], ("surge_m", "sway_m", "heave_m"), "m"),
            (axs[1], ("roll_deg", "pitch_deg", "yaw_deg"), "deg"),
        ):
            for name in names:
                cue, ref = curves[name]
                (line,) = ax.plot(t, cue, lw=1.2, label=f"{name}, cue (limits off)")
                ax.plot(t, ref, "--", color=line.get_color(), lw=0.9)
            ax.set_ylabel(unit)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc="best")
        axs[0].set_title("Limits off: the cue (solid) vs scipy.signal.lsim of the documented channels (dashed)")
        axs[1].set_xlabel("time [s]")
        return fig

    return CheckResult(
        "motion_bare_filters",
        "Motion cueing, limits off: the pose against the documented transfer functions",
        "scipy.signal.lsim of each channel's transfer function (zero-order hold), written out from the parameters, "
        "and the tilt asin(low-passed k_t f / g)",
        [
            "with its limits off (no input scaling, no tilt-rate or angle limit, no stroke limiter) the classical cue "
            "is nothing but the documented linear filters and the tilt's asin; on 8 s of smooth random accelerations "
            "and rates both sample the same zero-order-hold responses, so only rounding remains (1e-9 of the peak)"
        ],
        metrics,
        plot,
    )


#: The legs' largest acceleration [m/s^2] a continuous-velocity cue stays under on the drives:
#: a velocity step of 1 cm/s in one 1 ms step is 10 m/s^2 (the limiter before issue #23 gave
#: up to 270 m/s^2 on the built-in rig and 1e5 on a narrow one).
LEG_ACCELERATION_BOUND = 10.0
#: The narrow-stroke rig of the check: the built-in hexapod with a 0.24 m stroke.
NARROW_STROKE = (0.88, 1.12)


def narrow_platform():
    """The built-in hexapod with actuators of 0.88 ... 1.12 m (0.24 m of stroke)."""
    from dataclasses import replace

    from ..motion.platform import load_platform

    pf = load_platform()
    return replace(pf, name="generic hexapod, 0.24 m stroke", leg_min_m=NARROW_STROKE[0], leg_max_m=NARROW_STROKE[1])


def limits_result(ctx: Context, result, platform) -> dict:
    """Leg use, leg acceleration and the braking cue of one drive on one rig."""
    cue = Cue(ctx.dt, platform, head_position(ctx.vehicle), float(ctx.vehicle.get("environment.gravity_mps2")))
    tab = cue.run(np.ascontiguousarray(result.data))
    legs = tab[:, COL["leg1_m"] : COL["leg6_m"] + 1]
    braking = tab[:, COL["car_fx_mps2"]] < -1.0
    return {
        "legs_min_m": float(legs.min()),
        "legs_max_m": float(legs.max()),
        "leg_acc_max_mps2": float((np.abs(np.diff(legs, 2, axis=0)) / ctx.dt**2).max()),
        "braking_fx_max_mps2": float(tab[braking, COL["platform_fx_mps2"]].max()) if braking.sum() > 100 else None,
        "limiter_active_share": float(np.mean(tab[:, COL["limiter_scale"]] < 1.0)),
        "platform": cue.platform,
    }


def check_motion_limits(ctx: Context) -> CheckResult:
    metrics = []
    notes = []
    acc: dict[str, dict[str, float]] = {}
    for rig, platform in (("built-in", None), ("0.24 m stroke", narrow_platform())):
        for name, res in motion_drives(ctx).items():
            f = limits_result(ctx, res, platform)
            acc.setdefault(rig, {})[name] = f["leg_acc_max_mps2"]
            pf = f["platform"]
            tag = f"{rig}, {name}"
            metrics.append(Metric(f"{tag}: shortest leg, m", pf.leg_min_m, f["legs_min_m"], 0.0, "m", "min"))
            metrics.append(Metric(f"{tag}: longest leg, m", pf.leg_max_m, f["legs_max_m"], 0.0, "m", "max"))
            metrics.append(
                Metric(
                    f"{tag}: largest leg acceleration, m/s²",
                    LEG_ACCELERATION_BOUND,
                    f["leg_acc_max_mps2"],
                    0.0,
                    "m/s²",
                    "max",
                )
            )
            if name == "full_brake_100" and f["braking_fx_max_mps2"] is not None:
                metrics.append(
                    Metric(
                        f"{tag}: largest platform f_x while the car brakes (< -1 m/s²)",
                        0.0,
                        f["braking_fx_max_mps2"],
                        0.0,
                        "m/s²",
                        "max",
                    )
                )
            notes.append(f"{tag}: limiter active {100 * f['limiter_active_share']:.1f} % of the time")

    def plot(plt):
        fig, ax = plt.subplots(figsize=(9, 4.5))
        for k, (rig, values) in enumerate(acc.items()):
            x = np.arange(len(values))
            ax.bar(x + (k - 0.5) * 0.4, list(values.values()), 0.4, label=rig)
            ax.set_xticks(x, list(values), rotation=30, ha="right")
        ax.axhline(LEG_ACCELERATION_BOUND, color="k", ls="--", lw=0.9, label="bound (a velocity step)")
        ax.set_ylabel("largest leg acceleration [m/s²]")
        ax.set_title("Legs' largest acceleration on the drives, limits on")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(loc="best")
        return fig

    return CheckResult(
        "motion_limits",
        "Motion cueing, limits on: legs in stroke with continuous velocity, no false braking cue",
        "the rig's actuator lengths; a velocity step of 1 cm/s per 1 ms step; the sign of the car's braking force",
        [
            "on every reference drive, on the built-in rig and on the same rig with a 0.24 m stroke, every leg stays "
            "inside its stroke and no leg's velocity steps (its second difference stays under 10 m/s², where a branch "
            "switch or a new binding leg gave hundreds to 1e5); while the car brakes harder than 1 m/s² in the full "
            "stop from 100 km/h, the platform's specific force never points forward"
        ],
        metrics,
        plot,
        notes=notes,
    )


MOTION_CHECKS = (
    check_motion_filters,
    check_motion_tilt,
    check_motion_drives,
    check_motion_bare_filters,
    check_motion_limits,
    check_motion_mpc,
)
