"""The estimators of ``singletrack fit`` (docs/fit.md): each a short function of the gridded
log(s) and the vehicle file's numbers that returns estimates with 95 % intervals, the log
segments that informed them, and one-line refusals of what the log does not inform.

- gear ratios: engine speed over road speed where it holds still (a locked gear);
- engine torque scale: logged engine torque against the full-load curve at full pedal;
- road load and mass: linear least squares on the longitudinal force balance, the drive
  force from the logged engine torque through the locked gear (or none in neutral);
- lateral: the linear single track (states v_y, r) simulated over short windows from the
  logged steering and speed, fitted to the logged yaw rate and a_y with scipy's
  ``least_squares``; intervals from its Jacobian.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..params import Vehicle
from ..physics import torque_converter
from ..validation.theory import Car
from .bicycle import bicycle_rk4
from .intervals import Z95, covariance, effective_fraction, half_widths, linear_fit
from .segments import (
    MIN_SPEED,
    Grid,
    derivative,
    gears_from_log,
    locked_mask,
    neutral_mask,
    ratio_clusters,
    runs,
    smooth,
)

RPM = math.pi / 30.0
DEG = math.pi / 180.0

#: the drives to log when a fit has nothing to read (docs/fit.md#which-drives-to-log)
DRIVE_COAST = "log coast-downs in neutral from high speed on a level road, and stretches at steady speed"
DRIVE_LATERAL = "log a slow steering ramp and steering steps at constant speed, at two or more speeds"
DRIVE_FULL = "log full-throttle runs through the gears"
DRIVE_LIMIT = "log a steady-state circle or a ramp steer to the limit (a closed course)"


#: the narrowest interval reported, as a share of the value: a log's rounded sensor values,
#: its interpolation onto the fit's grid and the model's tables support no finer statement
RESOLUTION = 0.005


@dataclass
class Estimate:
    """One fitted number: ``value`` ± ``half`` (95 %), what it is, which fit and which
    stretches of the log gave it; ``key`` the vehicle file key it is written to (None: not
    a vehicle value, e.g. a sensor's offset)."""

    name: str
    value: float
    half: float
    unit: str
    fit: str
    segments: list[tuple[str, float, float]]
    key: str | None = None
    nominal: float | None = None
    #: the vehicle file value written (file units) when it is not ``value`` itself
    written: object = None
    #: a property of the log's sensors (an offset, a bias), reported and used in the replay but
    #: never written; it may well be near zero, so it is never refused for its interval
    sensor: bool = False

    @property
    def identified(self) -> bool:
        """Its 95 % interval (2 x half) is narrower than its value; a sensor's offset only
        needs a finite interval (it may well be 0)."""
        if self.sensor:
            return math.isfinite(self.half)
        return math.isfinite(self.half) and 2.0 * self.half < abs(self.value)

    def text(self) -> str:
        return f"{self.value:.5g} ± {self.half:.2g} {self.unit}".rstrip()


@dataclass
class Refusal:
    """Something the log does not inform, in one line."""

    what: str
    why: str

    def text(self) -> str:
        return f"{self.what}: not identified: {self.why}"


@dataclass
class FitResult:
    estimates: list[Estimate] = field(default_factory=list)
    refusals: list[Refusal] = field(default_factory=list)

    def get(self, name: str) -> Estimate | None:
        for e in self.estimates:
            if e.name == name and e.identified:
                return e
        return None

    def value(self, name: str, default: float) -> float:
        e = self.get(name)
        return e.value if e is not None else default

    def add(self, est: Estimate) -> None:
        """Keep ``est``, its interval at least RESOLUTION of its value; one whose interval is
        wider than its value becomes a refusal."""
        if not est.sensor:
            est.half = max(est.half, RESOLUTION * abs(est.value))
        self.estimates.append(est)
        if not est.identified:
            self.refusals.append(Refusal(est.name, wider(est.half, est.value, est.unit)))

    def overrides(self) -> dict[str, tuple[object, Estimate]]:
        """vehicle file key -> (file value, the estimate) of every identified vehicle value."""
        out: dict[str, tuple[object, Estimate]] = {}
        for e in self.estimates:
            if e.key and e.identified:
                out[e.key] = (e.written if e.written is not None else e.value, e)
        return out


def wider(half: float, value: float, unit: str = "") -> str:
    """The refusal of a value whose 95 % interval (2 x half) is wider than itself."""
    u = f" {unit}" if unit else ""
    return f"its 95 % interval ±{half:.3g}{u} ({2 * half:.3g}{u} wide) is wider than its value {value:.4g}{u}"


def _segments(grids: list[Grid], masks: list[np.ndarray], min_s: float = 0.5) -> list[tuple[str, float, float]]:
    return [(g.source, a, b) for g, m in zip(grids, masks, strict=True) for a, b in runs(m, g.t, min_s)]


# ---- gear ratios -------------------------------------------------------------------------------------------------


def _overrun(g: Grid, mask: np.ndarray) -> bool:
    """True for a ratio an automatic (the log has ``automatic_gear``) holds with the engine at
    closed throttle (median logged torque below COAST_TORQUE): its converter's lock-up may be
    open, the wheels then drive the engine through the converter's slip and the ratio reads low."""
    if not (g.has("automatic_gear") and g.has("engine_torque_nm")):
        return False
    tq = g.get("engine_torque_nm")[mask]
    tq = tq[np.isfinite(tq)]
    return bool(tq.size) and float(np.median(tq)) < COAST_TORQUE


def fit_gears(grids: list[Grid], car: Car, result: FitResult) -> list[tuple[int, float]]:
    """Each locked gear the logs hold: its overall ratio omega_e / v, turned into the gearbox
    ratio with the file's final drive and rolling radius, assigned to the nearest file gear.
    Returns (gear, rho) pairs of the identified ones."""
    if not all(g.has("engine_speed_rpm") and g.has("vx_mps") for g in grids):
        result.refusals.append(Refusal("gear ratios", "the log has no engine_speed_rpm or vx_mps"))
        return []
    found: set[int] = set()
    per_grid = []
    for g in grids:
        rho, steady = locked_mask(g, car.driven_rear)
        per_grid.append((rho, ratio_clusters(rho, steady, g.dt)))
    pooled: list[tuple[float, float, float, list[tuple[str, float, float]]]] = []
    for g, (rho, clusters) in zip(grids, per_grid, strict=True):
        for centre, mask in clusters:
            if _overrun(g, mask):
                result.refusals.append(
                    Refusal(
                        f"ratio {centre / RPM:.1f} rpm per m/s",
                        f"held {mask.sum() * g.dt:.1f} s at closed throttle in an automatic, where the torque "
                        "converter may run unlocked and the engine slower than the gearbox; not taken as a gear; "
                        + DRIVE_FULL,
                    )
                )
                continue
            vals = rho[mask]
            n_eff = max(mask.sum() * g.dt / 1.0, 1.0)  # about one independent look per second
            half = Z95 * float(np.std(vals)) / math.sqrt(n_eff)
            pooled.append((centre, half, float(mask.sum() * g.dt), _segments([g], [mask])))
    out = []
    nominal = np.array([i * car.i_fd / car.r for i in car.ratios])
    for centre, half, seconds, segs in sorted(pooled, key=lambda x: -x[2]):
        gear = int(np.argmin(np.abs(np.log(nominal / centre)))) + 1
        if gear in found:
            result.refusals.append(
                Refusal(
                    f"ratio {centre / RPM:.1f} rpm per m/s",
                    f"a second locked ratio nearest gear {gear}; kept the longer one",
                )
            )
            continue
        found.add(gear)
        i_g = centre * car.r / car.i_fd
        est = Estimate(
            f"gear {gear} ratio",
            i_g,
            half * car.r / car.i_fd,
            "",
            f"engine speed / wheel speed, {seconds:.1f} s locked "
            f"(final drive {car.i_fd:g} and radius {car.r:g} m held)",
            segs,
            key=f"gearbox.forward_ratios[{gear}]",
            nominal=car.ratios[gear - 1],
        )
        result.add(est)
        if est.identified:
            out.append((gear, centre))
    unseen = [str(k + 1) for k in range(len(car.ratios)) if k + 1 not in found]
    if unseen:
        result.refusals.append(
            Refusal(f"gear ratios {', '.join(unseen)}", "the log never holds these gears locked; " + DRIVE_FULL)
        )
    return out


# ---- engine torque scale -----------------------------------------------------------------------------------------


def fit_engine_scale(grids: list[Grid], car: Car, result: FitResult) -> None:
    """Scale s of the full-load curve: T_logged + (1 - pedal) T_drag = s pedal T_max(omega_e)
    at pedal >= 0.9, where the part-pedal map of a real car (not the model's linear one) does
    not come in."""
    if not all(g.has("engine_torque_nm") and g.has("throttle_pedal") for g in grids):
        result.refusals.append(Refusal("engine torque scale", "the log has no engine_torque_nm or throttle_pedal"))
        return
    rows_a, rows_b, masks = [], [], []
    for g in grids:
        th, tq, w = g.get("throttle_pedal"), g.get("engine_torque_nm"), g.get("engine_speed_rpm") * RPM
        _, steady = locked_mask(g, car.driven_rear)
        with np.errstate(invalid="ignore"):
            m = (th >= 0.9) & steady & np.isfinite(tq) & np.isfinite(w) & (w > car.idle)
        tmax = np.array([car.full_load(x) for x in w[m]])
        tdrag = np.array([car.drag(x) for x in w[m]])
        rows_a.append((th[m] * tmax)[:, None])
        rows_b.append(tq[m] + (1.0 - th[m]) * tdrag)
        masks.append(m)
    a, b = np.concatenate(rows_a), np.concatenate(rows_b)
    seconds = sum(float(m.sum()) * g.dt for g, m in zip(grids, masks, strict=True))
    if seconds < 1.0:
        top = max(float(np.nanmax(g.get("throttle_pedal"))) for g in grids)
        result.refusals.append(
            Refusal(
                "engine torque scale",
                f"the pedal is at 0.9 or more for {seconds:.1f} s (its maximum is {top:.2f}; a part pedal maps to "
                f"torque through the car's own throttle map); {DRIVE_FULL}",
            )
        )
        return
    x, half, _ = linear_fit(a, b)
    detail = f"logged engine torque against the full-load curve, {seconds:.1f} s in gear at pedal >= 0.9"
    result.add(
        _table_scale(
            "engine torque scale", x, half, detail, _segments(grids, masks), "engine.full_load_torque_nm", car.fl_torque
        )
    )


# ---- road load and mass ------------------------------------------------------------------------------------------


AUTOMATIC_COAST = "; an automatic's closed-throttle rows count only in N, not in gear"
#: engine torque [N m] below which a car in gear counts as coasting (the drive force it gives,
#: through any ratio, is a few per cent of the road load)
COAST_TORQUE = 10.0


def _drive_force(g: Grid, car: Car, gears: list[tuple[int, float]], scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Drive force at the wheels [N] and where it is known: 0 in neutral, through the
    locked gear otherwise: the engine torque with the gearbox's efficiency against the power
    flow, less what spins the engine up, J_e w_e' through the gearing without the efficiency
    (the engine's inertia adds J_e (i_g i_fd)^2 / r^2 to the apparent mass,
    docs/reference/equations.md#final-drive)."""
    n = len(g.t)
    force = np.full(n, np.nan)
    neutral = neutral_mask(g)
    force[neutral] = 0.0
    if not g.has("engine_speed_rpm"):
        return force, neutral
    rho, steady = locked_mask(g, car.driven_rear)
    w = g.get("engine_speed_rpm") * RPM
    wdot = derivative(w, g.dt, 0.5)
    if g.has("engine_torque_nm"):
        tq = g.get("engine_torque_nm")
    elif g.has("throttle_pedal"):
        th = g.get("throttle_pedal")
        tq = np.array(
            [
                t * scale * car.full_load(x) - (1.0 - t) * car.drag(x) if np.isfinite(x) and np.isfinite(t) else np.nan
                for t, x in zip(th, w, strict=True)
            ]
        )
    else:
        return force, neutral
    locked = np.zeros(n, dtype=bool)
    for _, centre in gears:
        with np.errstate(invalid="ignore"):
            locked |= steady & (np.abs(rho / centre - 1.0) < 0.01)
    tc = tq - car.j_e * wdot
    with np.errstate(invalid="ignore"):
        through = (np.where(tq >= 0.0, car.eta * tq, tq / car.eta) - car.j_e * wdot) * rho
    # closed throttle in gear: whatever the converter does, a torque this small moves the car
    # little; not while a shift spins the engine up or down, when J_e w_e' through a slipping
    # clutch is no small torque and the speed ratio is not the gearing's
    with np.errstate(invalid="ignore"):
        idle = (np.abs(tq) < COAST_TORQUE) & (np.abs(tc) < COAST_TORQUE) & np.isfinite(rho) & ~locked
    if g.has("automatic_gear"):
        # an automatic coasting in gear also turns its pump, clutches and the converter's open
        # coupling: a drag the log does not carry and the model's efficiency (a share of the
        # torque) has no term for; its coasting counts only in N
        idle[:] = False
    known = locked | idle
    force[known] = through[known]
    return force, neutral | known


#: the span [s] of speed that each row's v' is taken over
VDOT_S = 1.0


def _grade(g: Grid) -> np.ndarray:
    """The road's grade angle [rad] of each row (0 where the log has no grade)."""
    return np.arctan(g.get("road_grade_pct") / 100.0) if g.has("road_grade_pct") else np.zeros(len(g.t))


def _braking(g: Grid) -> np.ndarray:
    """Rows with a brake on, by the brake switch or the pedal, whichever the log carries."""
    braking = np.zeros(len(g.t), dtype=bool)
    for name in ("brake_pressed", "brake_pedal"):
        if g.has(name):
            braking |= np.nan_to_num(g.get(name)) > 0
    return braking


def _in_vdot_window(flags: np.ndarray, dt: float) -> np.ndarray:
    """Rows with a flagged row within their v' window: v' at a row takes the speed ``VDOT_S``
    about it, so a brake applied (or a pedal pressed) within that window is in it."""
    reach = int(round(VDOT_S / dt)) | 1
    return np.convolve(flags.astype(float), np.ones(reach + 2), mode="same") > 0


def _road_load_rows(grids: list[Grid], car: Car, gears, scale: float, coast_only: bool):
    cols, target, masks = [], [], []
    for g in grids:
        v = smooth(g.get("vx_mps"), g.dt, 0.5)
        vdot = derivative(g.get("vx_mps"), g.dt, VDOT_S)
        force, known = _drive_force(g, car, gears, scale)
        if coast_only and g.has("engine_torque_nm"):
            with np.errstate(invalid="ignore"):
                known &= neutral_mask(g) | (np.abs(g.get("engine_torque_nm")) < COAST_TORQUE)
        grade = _grade(g)
        braking = _in_vdot_window(_braking(g), g.dt)
        m = known & ~braking & (v > MIN_SPEED) & np.isfinite(vdot) & np.isfinite(force) & np.isfinite(grade)
        cols.append(np.column_stack([vdot[m] + car.g * np.sin(grade[m]), np.ones(m.sum()), v[m] ** 2]))
        target.append(force[m] - car.j_w / car.r**2 * vdot[m])
        masks.append(m)
    seconds = sum(float(m.sum()) * g.dt for g, m in zip(grids, masks, strict=True))
    return np.concatenate(cols), np.concatenate(target), masks, seconds


ROAD_LOAD_NAMES = ("mass", "rolling resistance A", "road load C")


def fit_road_load(grids: list[Grid], car: Car, gears: list[tuple[int, float]], result: FitResult) -> None:
    """m (v' + g sin(grade)) + A + C v^2 = F_drive - (J_w / r^2) v', linear in (m, A, C).
    A mass outside half to twice the file's, or one whose interval is wider than its value,
    is held at the file's and A, C are fitted again from the coasting rows alone (the ones a
    slipping converter or a wrong torque signal cannot spoil); A or C not identified is held
    likewise. A -> rolling_resistance.f0 = A / (m g); C -> aero.drag_coefficient with the
    file's speed term of the rolling resistance held."""
    if not all(g.has("vx_mps") for g in grids):
        result.refusals.append(Refusal("road load and mass", "the log has no vx_mps"))
        return
    scale = result.value("engine torque scale", 1.0)
    nominal = np.array([car.m, car.f0 * car.m * car.g, car.k_roll * car.m * car.g + 0.5 * car.rho * car.area * car.cx])
    free = [True, True, True]
    a, b, masks, seconds = _road_load_rows(grids, car, gears, scale, coast_only=False)
    auto = AUTOMATIC_COAST if any(g.has("automatic_gear") for g in grids) else ""
    while True:
        if seconds < 5.0:
            result.refusals.append(
                Refusal(
                    "road load and mass",
                    f"{seconds:.1f} s of the log have a known drive force (neutral, coasting, or a locked gear with "
                    f"the engine torque known{auto}); {DRIVE_COAST}",
                )
            )
            return
        idx = [k for k in range(3) if free[k]]
        held = [k for k in range(3) if not free[k]]
        rhs = b - (a[:, held] @ nominal[held] if held else 0.0)
        x, half, _ = linear_fit(a[:, idx], rhs)
        if free[0] and not (0.5 * car.m < x[0] < 2.0 * car.m and 2.0 * half[0] < abs(x[0])):
            free[0] = False
            result.refusals.append(
                Refusal(
                    "mass",
                    f"the force balance gives {x[0]:.4g} ± {half[0]:.3g} kg (the drive force and the speed "
                    f"disagree, e.g. a slipping converter); held at the file's {car.m:.4g} kg, road load fitted "
                    f"from coasting alone; weigh the car, or {DRIVE_FULL} with the converter locked",
                )
            )
            a, b, masks, seconds = _road_load_rows(grids, car, gears, scale, coast_only=True)
            continue
        worst = max(range(len(idx)), key=lambda j: half[j] / abs(x[j]) if x[j] != 0 else math.inf)
        if not 2.0 * half[worst] < abs(x[worst]):
            free[idx[worst]] = False
            result.refusals.append(
                Refusal(
                    ROAD_LOAD_NAMES[idx[worst]],
                    f"{wider(half[worst], x[worst])}; held at the file's {nominal[idx[worst]]:.4g}; {DRIVE_COAST}",
                )
            )
            if len(idx) == 1:
                return
            continue
        break
    segs = _segments(grids, masks)
    how = f"longitudinal force balance over {seconds:.1f} s ({'coasting' if not free[0] else 'coasting, locked gears'})"
    vals = dict(zip(idx, x, strict=True))
    halves = dict(zip(idx, half, strict=True))
    m_fit = vals.get(0, car.m)
    if 0 in vals:
        result.add(Estimate("mass", vals[0], halves[0], "kg", how, segs, "body.mass_kg", car.m))
    if 1 in vals:
        f0 = vals[1] / (m_fit * car.g)
        result.add(
            Estimate(
                "rolling resistance f0", f0, halves[1] / (m_fit * car.g), "", how, segs, "rolling_resistance.f0", car.f0
            )
        )
    if 2 in vals:
        q = 0.5 * car.rho * car.area
        cx = (vals[2] - car.k_roll * m_fit * car.g) / q
        result.add(
            Estimate(
                "drag coefficient",
                cx,
                halves[2] / q,
                "",
                how + f", frontal area {car.area:g} m² held",
                segs,
                "aero.drag_coefficient",
                car.cx,
            )
        )


# ---- closed-throttle drag of an automatic in gear -----------------------------------------------------------------

#: logged engine torque [N m] at or below which the throttle counts as closed: an engine
#: controller's torque estimate reads about 0 at fuel cut (the RAV4's lies within ±5 N m), not
#: the drag the engine and an automatic's driveline then make
CLOSED_TORQUE = 5.0


def closed_throttle(g: Grid) -> np.ndarray:
    """Where the logged engine torque says the throttle is closed (False where it is not logged)."""
    if not g.has("engine_torque_nm"):
        return np.zeros(len(g.t), dtype=bool)
    with np.errstate(invalid="ignore"):
        return g.get("engine_torque_nm") <= CLOSED_TORQUE


def fit_coast_drag(grids: list[Grid], car: Car, result: FitResult) -> None:
    """Scale s of the closed-throttle drag curve from an automatic coasting in gear (lever
    forward, the logged torque at most CLOSED_TORQUE, no brake): the force the wheels take from
    the driveline, m (v' + g sin(grade)) + A + C v^2 + (J_w / r^2) v', against
    -(s T_drag(w_e) / eta + J_e w_e') w_e / v (the power balance through whatever the converter
    slips, as the road-load fit's drive force); the mass and the road load as identified, the
    file's otherwise. What it finds is the engine's drag and the automatic's coast losses (pump,
    clutches, the converter's coupling) referred to the engine: the model's gearbox efficiency,
    a share of the torque, has no term for the latter."""
    autos = [g for g in grids if g.has("automatic_gear") and g.has("engine_speed_rpm") and g.has("vx_mps")]
    if not autos:
        return
    m = result.value("mass", car.m)
    f0 = result.value("rolling resistance f0", car.f0)
    cx = result.value("drag coefficient", car.cx)
    a_load = f0 * m * car.g
    c_load = car.k_roll * m * car.g + 0.5 * car.rho * car.area * cx
    cols, target, masks = [], [], []
    for g in autos:
        v = smooth(g.get("vx_mps"), g.dt, 0.5)
        vdot = derivative(g.get("vx_mps"), g.dt, VDOT_S)
        w = smooth(g.get("engine_speed_rpm") * RPM, g.dt, 0.5)
        wdot = derivative(g.get("engine_speed_rpm") * RPM, g.dt, 0.5)
        grade = smooth(_grade(g), g.dt, VDOT_S)
        braking = _in_vdot_window(_braking(g), g.dt)
        # closed over the whole v' window, so that no drive torque is in it
        closed = ~_in_vdot_window(~closed_throttle(g), g.dt)
        with np.errstate(invalid="ignore"):
            mask = (
                closed
                & ~braking
                & (g.get("automatic_gear") > 0)
                & (v > MIN_SPEED)
                & (w > car.idle)
                & np.isfinite(vdot + wdot + grade)
                & (np.abs(car.j_e * wdot) < COAST_TORQUE)
            )
        rho = w[mask] / v[mask]
        drag = np.array([car.drag(x) for x in w[mask]])
        cols.append((-drag / car.eta * rho)[:, None])
        need = m * (vdot[mask] + car.g * np.sin(grade[mask])) + a_load + c_load * v[mask] ** 2
        target.append(need + car.j_w / car.r**2 * vdot[mask] + car.j_e * wdot[mask] * rho)
        masks.append(mask)
    seconds = sum(float(k.sum()) * g.dt for g, k in zip(autos, masks, strict=True))
    if seconds < 5.0:
        result.refusals.append(
            Refusal(
                "closed-throttle drag",
                f"{seconds:.1f} s of coasting in gear at a closed throttle without the brake; {DRIVE_COAST}",
            )
        )
        return
    x, half, _ = linear_fit(np.concatenate(cols), np.concatenate(target))
    held = "mass and road load as fitted" if result.get("mass") else "the file's mass and road load held"
    detail = f"coasting in gear at a closed throttle, {seconds:.1f} s, force balance with the logged grade ({held})"
    result.add(
        _table_scale(
            "closed-throttle drag scale",
            x,
            half,
            detail,
            _segments(autos, masks),
            "engine.drag_torque_nm",
            car.dr_torque,
        )
    )


def _table_scale(name: str, x, half, detail: str, segments, key: str, table) -> Estimate:
    """A fitted scale of one of the file's torque tables (nominal 1): written as the table times it."""
    scale = float(x[0])
    return Estimate(
        name,
        scale,
        float(half[0]),
        "",
        detail,
        segments,
        key=key,
        nominal=1.0,
        written=[round(scale * t, 1) for t in table],
    )


# ---- torque converter ---------------------------------------------------------------------------------------------

#: the turbine at least this much faster than the engine: the converter in overrun, not locked
OVERRUN_SLIP = 1.02
#: the turbine speed read from road speed, ratio and radius is good to this share (the tyres'
#: slip, the rolling radius): added to the interval of 1 / K_o^2 in quadrature, carried
#: through x = w_t^2 - w_e^2, which a small speed error moves by 2 w_t^2 times it
TURBINE_FLOOR = 0.005


def fit_converter(grids: list[Grid], vehicle: Vehicle, car: Car, result: FitResult) -> None:
    """The converter's overrun K-factor K_o of a car whose file has [torque_converter]: where an
    automatic coasts at a closed throttle without the brake and the turbine (the replay's gear's
    ratio x final drive x road speed over the radius) turns faster than the logged engine, the
    engine's torque balance J_e w_e' = -s T_drag(w_e) + (w_t^2 - w_e^2) / K_o^2 (docs/model.md
    "Torque converter"; s the drag scale as fitted), linear in 1 / K_o^2. The stall K-factor and
    the lock-up rule need drives this fit does not read; each is refused in one line."""
    if "torque_converter.k_factor_stall_rpmpsqrtnm" not in vehicle.values:
        return
    autos = [g for g in grids if g.has("automatic_gear") and g.has("engine_speed_rpm") and g.has("vx_mps")]
    scale = result.value("closed-throttle drag scale", 1.0)
    cols, target, masks, turbines = [], [], [], []
    for g in autos:
        v = smooth(g.get("vx_mps"), g.dt, 0.5)
        w = smooth(g.get("engine_speed_rpm") * RPM, g.dt, 0.5)
        wdot = derivative(g.get("engine_speed_rpm") * RPM, g.dt, 0.5)
        gears = gears_from_log(car, g.get("vx_mps"), g.get("engine_speed_rpm") * RPM, g.get("automatic_gear"), g.dt)
        ratio = np.array([car.ratios[k - 1] if k >= 1 else np.nan for k in gears])
        w_t = v / car.r * ratio * car.i_fd
        braking = _braking(g)
        reach = int(round(1.0 / g.dt)) | 1
        closed = np.convolve((~closed_throttle(g)).astype(float), np.ones(reach), mode="same") == 0
        with np.errstate(invalid="ignore"):
            mask = (
                closed
                & ~braking
                & (gears >= 1)
                & (v > MIN_SPEED)
                & (w > 1.1 * car.idle)
                & (w_t > OVERRUN_SLIP * w)
                & np.isfinite(wdot + w_t)
            )
        drag = np.array([scale * car.drag(x) for x in w[mask]])
        # the overrun torque per 1/K_o^2: the converter's own equation at K_o = 1 (its sign flipped)
        pairs = zip(w[mask], w_t[mask], strict=True)
        per_k = [-torque_converter.torques(we, wt, 1.0, 1.0, 1.0, 1.0)[0] for we, wt in pairs]
        cols.append(np.asarray(per_k)[:, None])
        target.append(drag + car.j_e * wdot[mask])
        masks.append(mask)
        turbines.append(w_t)
    seconds = sum(float(k.sum()) * g.dt for g, k in zip(autos, masks, strict=True))
    result.refusals.append(
        Refusal(
            "converter stall K-factor",
            "the log's gear is read from engine over road speed, which a converter slipping under drive "
            "leaves ambiguous; log launches from rest at full throttle with the brake held (a stall test)",
        )
    )
    result.refusals.append(
        Refusal(
            "converter lock-up speeds",
            "the log shows where the lock-up is open or closed but not the speeds it switches at; "
            "log slow accelerations and coast-downs through the gears",
        )
    )
    if seconds < 3.0:
        result.refusals.append(
            Refusal(
                "converter overrun K-factor",
                f"{seconds:.1f} s of coasting at a closed throttle with the engine slower than the turbine; "
                + DRIVE_COAST,
            )
        )
        return
    a = np.concatenate(cols)
    x, half, _ = linear_fit(a, np.concatenate(target))
    theta = float(x[0])
    w_t2 = np.concatenate([(w_t**2)[m] for w_t, m in zip(turbines, masks, strict=True)])
    h_floor = abs(theta) * float(np.mean(2.0 * TURBINE_FLOOR * w_t2 / a[:, 0]))
    h_theta = math.hypot(float(half[0]), h_floor)
    if not theta > 0.0:
        result.refusals.append(Refusal("converter overrun K-factor", f"the balance gives 1/K^2 = {theta:.3g}, not > 0"))
        return
    k_o = 1.0 / math.sqrt(theta) / RPM
    # 95 % interval of 1/K^2 carried to K = (1/K^2)^(-1/2); the wider side where it is not symmetric
    lo = theta - h_theta
    half_k = (1.0 / math.sqrt(lo) / RPM - k_o) if lo > 0.0 else math.inf
    held = "drag scale as fitted" if result.get("closed-throttle drag scale") else "the file's drag curve held"
    result.add(
        Estimate(
            "converter overrun K-factor",
            k_o,
            half_k,
            "rpm/sqrt(N m)",
            f"engine torque balance coasting with the turbine faster than the engine, {seconds:.1f} s ({held})",
            _segments(autos, masks),
            key="torque_converter.k_factor_overrun_rpmpsqrtnm",
            nominal=vehicle.values.get("torque_converter.k_factor_overrun_rpmpsqrtnm"),
            written=round(k_o, 1),
        )
    )


# ---- lateral: the linear single track over short windows ---------------------------------------------------------

WINDOW_S = 4.0
SETTLE_S = 0.5
#: what the linear single track leaves out of a full car (the tyres' forces at zero slip, their
#: stiffness falling with slip angle, small-angle kinematics), as a share of each car value:
#: added to the statistical interval in quadrature. Fits of logs made by the model itself, at
#: a_y up to about 1 m/s^2, miss by 0.2 ... 0.6 % (tests/test_fit.py); 1 % covers them.
MODEL_FLOOR = 0.01
#: |dv/dt| [m/s^2] above which a window is left out: the linear single track holds each
#: axle's static load, which a longitudinal load transfer changes
MAX_LATERAL_AX = 1.0
AY_WEIGHT = 1.0
#: hand-wheel RMS about its mean [deg] below which a log counts as straight driving
MIN_STEER_RMS_DEG = 0.3


@dataclass
class LateralData:
    v: np.ndarray  # (windows, samples) m/s
    sw: np.ndarray  # hand-wheel angle, deg
    r: np.ndarray  # logged yaw rate, rad/s
    ay: np.ndarray  # logged a_y, m/s^2
    fx1: np.ndarray  # front axle's longitudinal force, N: it turns with the wheels and steers too
    dt: float
    segments: list[tuple[str, float, float]]
    #: per window: its times and the whole log's logged hand-wheel samples (times, deg), to read the
    #: hand wheel a delay later (:meth:`steering`)
    sources: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    #: the logged road bank [rad], right side down + (0 where the log has none)
    bank: np.ndarray | None = None

    def take(self, rows: list[int]) -> LateralData:
        """The windows ``rows`` only."""
        return LateralData(
            self.v[rows], self.sw[rows], self.r[rows], self.ay[rows], self.fx1[rows], self.dt,
            [self.segments[i] for i in rows], [self.sources[i] for i in rows] if self.sources else [],
            None if self.bank is None else self.bank[rows],
        )  # fmt: skip

    def steering(self, delay_s: float) -> np.ndarray:
        """The hand-wheel angle [deg] of every window as logged ``delay_s`` later: a steering
        signal that reaches the log late by ``delay_s`` is the car's steering then."""
        if delay_s == 0.0 or not self.sources:
            return self.sw
        return np.array([np.interp(t + delay_s, ts, ys) for t, ts, ys in self.sources])


def front_force(car: Car, m: float, v: np.ndarray, vdot: np.ndarray) -> np.ndarray:
    """F_x of the front axle from the longitudinal balance: m v' + drag + the rear's rolling
    resistance for a front-driven car, the front's own rolling resistance otherwise."""
    f = car.f0 + car.k_roll * v * v
    fz1, fz2 = m * car.g * car.b / car.L, m * car.g * car.a / car.L
    if car.driven_rear:
        return -f * fz1
    return m * vdot + 0.5 * car.rho * car.area * car.cx * v * v + f * fz2


def lateral_windows(grids: list[Grid], car: Car, m: float) -> LateralData | None:
    """The logs cut into WINDOW_S windows where speed, hand wheel, yaw rate and a_y are all
    logged, the car is above MIN_SPEED and neither accelerates nor brakes hard."""
    parts: dict[str, list[np.ndarray]] = {"v": [], "sw": [], "r": [], "ay": [], "fx1": [], "bank": []}
    segs = []
    sources = []
    dt = grids[0].dt
    for g in grids:
        need = ("vx_mps", "steering_wheel_angle_deg", "yaw_rate_dps", "ay_mps2")
        if not all(g.has(c) for c in need):
            continue
        v = smooth(g.get("vx_mps"), g.dt, 0.2)
        sw, r, ay = g.get("steering_wheel_angle_deg"), g.get("yaw_rate_dps") * DEG, g.get("ay_mps2")
        vdot = derivative(g.get("vx_mps"), g.dt, VDOT_S)
        fx1 = front_force(car, m, v, np.nan_to_num(vdot))
        bank = np.radians(g.get("road_bank_deg")) if g.has("road_bank_deg") else np.zeros(len(g.t))
        with np.errstate(invalid="ignore"):
            steady = np.abs(vdot) < MAX_LATERAL_AX
        ok = np.isfinite(v) & (v > MIN_SPEED) & np.isfinite(sw) & np.isfinite(r) & np.isfinite(ay) & steady
        ok &= np.isfinite(bank)
        n = int(round(WINDOW_S / g.dt))
        k = 0
        fin = np.isfinite(sw)
        ts, ys = g.t[fin], sw[fin]
        while k + n <= len(g.t):
            if ok[k : k + n].all():
                for key, arr in (("v", v), ("sw", sw), ("r", r), ("ay", ay), ("fx1", fx1), ("bank", bank)):
                    parts[key].append(arr[k : k + n])
                segs.append((g.source, float(g.t[k]), float(g.t[k + n - 1])))
                sources.append((g.t[k : k + n], ts, ys))
                k += n
            else:
                k += 1
    if not segs:
        return None
    arr = {k: np.array(v) for k, v in parts.items()}
    return LateralData(
        arr["v"], arr["sw"], arr["r"], arr["ay"], arr["fx1"], dt=dt, segments=segs, sources=sources, bank=arr["bank"]
    )


def relaxation_lengths(car: Car) -> tuple[float, float]:
    """Each axle's lateral relaxation length sigma_alpha [m] at its static load (the tyre file's
    PTY1, PTY2; theory.Car.relaxation_times); (0, 0) for a car whose side forces follow the slip at
    once (no PAC2002 wheels). The lag is a property of the tyre, not fitted."""
    v0 = 20.0
    t1, t2 = car.relaxation_times(v0)
    return t1 * v0, t2 * v0


def simulate_bicycle(
    d: LateralData, m, jz, a, b, cf, cr, ratio, offset_deg, sigma=(0.0, 0.0), delay_s=0.0, *, gravity
) -> tuple[np.ndarray, np.ndarray]:
    """Yaw rate and a_y of the linear single track over every window at once (RK4 on the
    log's grid, steering and speed linear between samples), each window from the steady
    state of its first sample; with ``sigma`` > 0 each axle's side force lags its steady value
    on sigma / u (Pacejka 2006, sec. 7.2), as the wheel model's does (docs/model.md); the hand
    wheel read ``delay_s`` late (:meth:`LateralData.steering`); a logged bank pulls the car
    sideways with ``gravity`` sin(bank) as the model's does, and a_y is the kinematic v_y' + u r."""
    delta = (d.steering(delay_s) - offset_deg) * DEG / ratio
    v = d.v
    fx1 = d.fx1
    gb = gravity * np.sin(d.bank) if d.bank is not None else np.zeros_like(v)
    s1, s2 = sigma
    u0, d0 = v[:, 0], delta[:, 0]
    a11, a12 = -(cf + cr) / (m * u0), -u0 - (a * cf - b * cr) / (m * u0)
    a21, a22 = -(a * cf - b * cr) / (jz * u0), -(a * a * cf + b * b * cr) / (jz * u0)
    cd = cf + fx1[:, 0]
    b1, b2 = cd / m * d0 - gb[:, 0], a * cd / jz * d0
    det = a11 * a22 - a12 * a21
    vy = (-b1 * a22 + a12 * b2) / det
    r = (-a11 * b2 + a21 * b1) / det
    f1 = cf * (d0 - (vy + a * r) / u0)
    f2 = cr * (-(vy - b * r) / u0)
    r_out, ay_out = np.empty(v.shape), np.empty(v.shape)
    f64 = [np.ascontiguousarray(x, dtype=np.float64) for x in (delta, v, fx1, gb, vy, r, f1, f2)]
    scalars = [float(x) for x in (m, jz, a, b, cf, cr, s1, s2, d.dt)]
    bicycle_rk4(*f64, *scalars, r_out, ay_out)
    return r_out, ay_out


LATERAL_NAMES = ("steering ratio", "steering offset", "yaw-rate sensor bias", "a_y sensor bias",
                 "front cornering stiffness", "rear cornering stiffness", "yaw inertia",
                 "steering signal delay")  # fmt: skip
#: the lateral fit's sensor terms (never written): offset, the two biases, the steering delay
SENSOR_TERMS = (1, 2, 3, 7)
CAR_TERMS = (0, 4, 5, 6)
#: the steering delay's search range [s]: a bus's or a logger's lag, not the car's response
MAX_DELAY_S = 0.3


def fit_lateral(grids: list[Grid], car: Car, m: float, result: FitResult, sensors_only: bool = False) -> None:
    """Steering ratio and offset, each axle's cornering stiffness and the yaw inertia from the
    yaw-rate and a_y response to steering (the sensor biases of both and the steering signal's
    delay fitted alongside); a parameter that the windows do not inform is held at the file's
    value and the rest fitted again. The understeer gradient follows from the two stiffnesses.
    ``sensors_only``: the car's values held at the file's, only the sensor terms fitted (the
    terms the file's own car is replayed with)."""
    from scipy.optimize import least_squares

    d = lateral_windows(grids, car, m)
    if d is None:
        result.refusals.append(
            Refusal(
                "lateral",
                f"no {WINDOW_S:g} s stretch above {MIN_SPEED:g} m/s logs steering_wheel_angle_deg, yaw_rate_dps and "
                f"ay_mps2 together; {DRIVE_LATERAL}",
            )
        )
        return
    spread = float(np.sqrt(np.mean((d.sw - np.mean(d.sw)) ** 2)))
    if spread < MIN_STEER_RMS_DEG:
        result.refusals.append(
            Refusal(
                "lateral (steering ratio, cornering stiffnesses, yaw inertia)",
                f"the hand wheel moves {spread:.2f} deg RMS (below {MIN_STEER_RMS_DEG:g}): straight driving says "
                f"nothing of cornering stiffness; {DRIVE_LATERAL}",
            )
        )
        return
    c1, c2 = car.cornering_stiffness()
    nominal = np.array([car.steering_ratio, 0.0, 0.0, 0.0, c1, c2, car.jz, 0.0])
    scale = np.array([car.steering_ratio, 1.0, 0.2, 0.2, c1, c2, car.jz, 0.05])
    settle = int(round(SETTLE_S / d.dt))
    free = [not sensors_only or k in SENSOR_TERMS for k in range(8)]
    sig = np.array([0.2 * DEG, 0.2])
    lengths = relaxation_lengths(car)

    def residual_blocks(theta, dd=d):
        ratio, off, br, bay, cf, cr, jz, delay = theta
        r, ay = simulate_bicycle(dd, m, jz, car.a, car.b, cf, cr, ratio, off, lengths, delay, gravity=car.g)
        return (r + br * DEG - dd.r)[:, settle:], (ay + bay - dd.ay)[:, settle:]

    def weighted(theta, dd, sig):
        er, ea = residual_blocks(theta, dd)
        return np.concatenate([er.ravel() / sig[0], AY_WEIGHT * ea.ravel() / sig[1]])

    def out_of_fold(idx: list[int], sig) -> float:
        """Weighted squared errors of each half of the windows (alternate ones) under the fit
        of the other half, ``idx`` free: what the values do on windows the fit did not see."""
        total = 0.0
        n = len(d.segments)
        for fold in (0, 1):
            test = list(range(fold, n, 2))
            train, held = d.take([i for i in range(n) if i % 2 != fold]), d.take(test)

            def f(z, train=train):
                theta = nominal.copy()
                theta[idx] = z * scale[idx]
                return weighted(theta, train, sig)

            sol = least_squares(f, nominal[idx] / scale[idx], bounds=(lo[idx], hi[idx]), method="trf", max_nfev=60)
            theta = nominal.copy()
            theta[idx] = sol.x * scale[idx]
            r = weighted(theta, held, sig)
            total += float(r @ r)
        return total

    cross_checked = sensors_only or len(d.segments) < 4

    # the car's values within a factor of 3 (5 for the inertia) of the file's: beyond, the
    # linear single track goes unstable and says nothing
    lim = MAX_DELAY_S / scale[7]
    lo = np.array([0.33, -np.inf, -np.inf, -np.inf, 0.33, 0.33, 0.2, -lim])
    hi = np.array([3.0, np.inf, np.inf, np.inf, 3.0, 3.0, 5.0, lim])
    x = nominal / scale
    while True:
        idx = [k for k in range(8) if free[k]]

        def fun(z, idx=idx, sig=sig):
            theta = nominal.copy()
            theta[idx] = z * scale[idx]
            return weighted(theta, d, sig)

        z0 = x[idx]
        for _ in range(2):  # the second pass weighs each signal by its own residual RMS
            sol = least_squares(fun, z0, bounds=(lo[idx], hi[idx]), method="trf", max_nfev=60)
            z0 = sol.x
            theta = nominal.copy()
            theta[idx] = sol.x * scale[idx]
            er, ea = residual_blocks(theta)
            sig[:] = [max(float(np.sqrt(np.mean(er**2))), 1e-6), max(float(np.sqrt(np.mean(ea**2))), 1e-6)]
        sol = least_squares(fun, z0, bounds=(lo[idx], hi[idx]), method="trf", max_nfev=20)
        theta = nominal.copy()
        theta[idx] = sol.x * scale[idx]
        er, ea = residual_blocks(theta)
        frac = min(effective_fraction(er.ravel()), effective_fraction(ea.ravel()))
        res = sol.fun
        cov_z = covariance(sol.jac, res, len(idx), correlated=None) * effective_fraction(res) / frac
        half = half_widths(cov_z) * scale[idx]
        vals = theta[idx]
        # sensor offsets and biases may be near zero: only the car's values must beat their interval
        car_params = [j for j, k in enumerate(idx) if k in CAR_TERMS]
        z = sol.x
        edge = [j for j in car_params if min(z[j] - lo[idx[j]], hi[idx[j]] - z[j]) < 1e-3 * abs(z[j])]
        worst = max(car_params, key=lambda j: half[j] / abs(vals[j])) if car_params else None
        if edge:
            worst = edge[0]
        if worst is not None and (edge or not 2.0 * half[worst] < abs(vals[worst])):
            free[idx[worst]] = False
            why = (
                f"the fit stopped at the edge of its search range ({vals[worst]:.4g})"
                if edge
                else wider(half[worst], vals[worst])
            )
            result.refusals.append(
                Refusal(
                    LATERAL_NAMES[idx[worst]],
                    f"{why}; held at the file's {nominal[idx[worst]]:.4g}; {DRIVE_LATERAL}",
                )
            )
            x = theta / scale
            continue
        if not cross_checked and any(k in CAR_TERMS for k in idx):
            # the interval alone cannot tell a value the windows inform from one that trades
            # against another along a valley of the fit: keep the car's values only where they
            # lower the errors on windows the fit did not see; else the steering ratio alone
            # (the steady yaw gain's own value), else none
            cross_checked = True
            sensors = [k for k in idx if k in SENSOR_TERMS]
            held_cost = out_of_fold(sensors, sig.copy())
            cars = [k for k in idx if k in CAR_TERMS]
            keep: list[int] = []
            costs = {}
            for cand in (cars, [0] if 0 in cars and len(cars) > 1 else []):
                if cand:
                    costs[tuple(cand)] = out_of_fold(sorted(sensors + cand), sig.copy())
                    if costs[tuple(cand)] < held_cost:
                        keep = cand
                        break
            if keep != cars:
                for k in cars:
                    if k in keep:
                        continue
                    free[k] = False
                    tried = ", ".join(f"{c:.4g}" for c in costs.values())
                    result.refusals.append(
                        Refusal(
                            LATERAL_NAMES[k],
                            f"freeing it does not lower the yaw-rate and a_y errors on windows the fit did not see "
                            f"(2-fold cross-validation over {len(d.segments)} windows: {tried} free, "
                            f"{held_cost:.4g} held); held at the file's {nominal[k]:.4g}; {DRIVE_LATERAL}",
                        )
                    )
                x = nominal / scale
                continue
        break
    for j, k in enumerate(idx):
        if k in CAR_TERMS:
            half[j] = math.hypot(half[j], MODEL_FLOOR * vals[j])
    how = (
        f"linear single track over {len(d.segments)} windows of {WINDOW_S:g} s (yaw rate RMS "
        f"{sig[0] / DEG:.3g} deg/s, a_y RMS {sig[1]:.3g} m/s²)"
    )
    keys = {
        0: "steering.steering_ratio",
        4: "tyre_model.front.lky",
        6: "body.yaw_inertia_kgm2",
        5: "tyre_model.rear.lky",
    }
    units = ("", "deg", "deg/s", "m/s²", "N/rad", "N/rad", "kg m²", "s")
    for j, k in enumerate(idx):
        written = None
        if k in (4, 5):
            written = float(vals[j] / nominal[k])  # a factor: the writer scales the file's own stiffness by it
        result.add(
            Estimate(
                LATERAL_NAMES[k], float(vals[j]), float(half[j]), units[k], how, d.segments,
                keys.get(k), float(nominal[k]), written, sensor=k in SENSOR_TERMS,
            )
        )  # fmt: skip
    if 4 in idx and 5 in idx:
        jf, jr = idx.index(4), idx.index(5)
        cf, cr = vals[jf], vals[jr]
        grad = np.array([-m / car.L * car.b / cf**2, m / car.L * car.a / cr**2])
        sub = cov_z[np.ix_([jf, jr], [jf, jr])] * np.outer(scale[[4, 5]], scale[[4, 5]])
        k_us = m / car.L * (car.b / cf - car.a / cr)
        half_k = Z95 * math.sqrt(max(float(grad @ sub @ grad), 0.0)) if np.isfinite(sub).all() else math.inf
        to_deg_g = car.g / DEG
        result.add(Estimate("understeer gradient", k_us * to_deg_g, half_k * to_deg_g, "deg/g", how, d.segments))


def refuse_friction(grids: list[Grid], car: Car, result: FitResult) -> None:
    """Peak friction needs the tyres at their limit; a log that stays well inside it is refused."""
    peak = 0.0
    for g in grids:
        if g.has("ay_mps2"):
            ay = smooth(g.get("ay_mps2"), g.dt, 0.5)
            ax = smooth(g.get("ax_mps2"), g.dt, 0.5) if g.has("ax_mps2") else np.zeros_like(ay)
            with np.errstate(invalid="ignore"):
                peak = max(peak, float(np.nanmax(np.hypot(ax, ay))))
    result.refusals.append(
        Refusal(
            "peak friction",
            f"the log's largest acceleration is {peak / car.g:.2f} g, well inside the tyres' limit "
            f"({car.mu:g} of the file); {DRIVE_LIMIT}"
            if peak < 0.8 * car.mu * car.g
            else f"the log reaches {peak / car.g:.2f} g, but the limit fit is not written yet; {DRIVE_LIMIT}",
        )
    )


def fit_sensors(grids: list[Grid], vehicle: Vehicle) -> FitResult:
    """The lateral fit's sensor terms for the file's car as it is (its values held): what the
    unfitted car is replayed with, so that neither car is judged with terms tuned to the other."""
    car = Car.from_vehicle(vehicle)
    result = FitResult()
    fit_lateral(grids, car, car.m, result, sensors_only=True)
    return result


def fit_log(grids: list[Grid], vehicle: Vehicle) -> FitResult:
    """Every estimator in turn, each using what the earlier ones identified."""
    car = Car.from_vehicle(vehicle)
    result = FitResult()
    gears = fit_gears(grids, car, result)
    fit_engine_scale(grids, car, result)
    fit_road_load(grids, car, gears, result)
    fit_coast_drag(grids, car, result)
    fit_converter(grids, vehicle, car, result)
    fit_lateral(grids, car, result.value("mass", car.m), result)
    refuse_friction(grids, car, result)
    return result
