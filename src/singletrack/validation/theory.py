"""Independent references for the validation battery.

Nothing here imports the model's physics: every formula is written again from
docs/reference/equations.md (equation numbers given) and textbook vehicle dynamics, from the
vehicle file's values in file units (converted here), and integrated with
scipy. If the model and these agree, two separate derivations agree.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..params import Vehicle

RPM = math.pi / 30.0
DEG = math.pi / 180.0


def _scipy():
    try:
        import scipy.integrate
        import scipy.linalg
        import scipy.optimize
        import scipy.signal  # noqa: F401
    except ImportError as exc:  # pragma: no cover - scipy is in the test and validate extras
        from ..errors import SingletrackError

        raise SingletrackError(
            'singletrack validate needs scipy for its references: pip install "singletrack[validate]"'
        ) from exc
    return scipy


@dataclass
class Car:
    """The vehicle file's numbers in SI, for the reference calculations."""

    m: float
    g: float
    rho: float
    mu: float
    jz: float
    L: float
    a: float
    b: float
    h: float
    track: float
    area: float
    cx: float
    cz: float
    f0: float
    k_roll: float
    delta_max: float
    steering_ratio: float
    idle: float
    w_max: float
    j_e: float
    fl_speed: np.ndarray
    fl_torque: np.ndarray
    zero_torque: float
    dr_speed: np.ndarray
    dr_torque: np.ndarray
    ratios: tuple[float, ...]
    reverse_ratio: float
    eta: float
    i_fd: float
    r: float
    j_w: float
    bf: float
    cf: float
    ef: float
    br: float
    cr: float
    er: float
    brake_f: float
    brake_r: float
    handbrake: float
    up_full: float
    shift_time: float
    launch: float
    clutch_max: float
    kin_below: float
    dyn_above: float
    #: the report's model (docs/reference/variants.md): no rotating inertia, no traction limit, tyre D and
    #: brake loads from the static loads without lift, no friction ellipse, rigid clutch.
    thesis: bool = False
    driven_rear: bool = True
    #: an upshift's torque and inertia phases [s] (the wheel model's clutch-to-clutch shifts)
    torque_phase: float = 0.1
    inertia_phase: float = 0.3
    #: PAC2002 coefficients (front, rear) when the car has wheel spin states (docs/model.md):
    #: the linear theory then takes the tyre's own stiffnesses, evaluated independently
    #: (pac2002_reference), at the axle loads; None: the vehicle file's Magic Formula (eq. 1-30).
    pac: tuple[dict[str, float], dict[str, float]] | None = None
    #: each axle's brake torque at full pedal [N m] of the wheel model (``pac`` set and the
    #: file gives [brakes] front/rear_torque_max_nm); 0: the coefficient rule (eq. 1-23)
    brake_torque_f: float = 0.0
    brake_torque_r: float = 0.0
    #: the driven tyre's F_x(kappa, F_z) on a grid, built on first use (:meth:`driven_slip`)
    _slip_grid: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(default=None, repr=False, compare=False)
    #: per gear, the locked engine speed over road speed, built on first use (:meth:`locked_engine_speed`)
    _locked_tables: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_vehicle(cls, v: Vehicle, variant: str = "default") -> Car:
        g = v.get
        L = g("body.wheelbase_m")
        a = g("body.cg_to_front_axle_m")
        pac = _pac_tyres(v, variant)
        return cls(
            m=g("body.mass_kg"),
            g=g("environment.gravity_mps2"),
            rho=g("environment.air_density_kgpm3"),
            mu=g("environment.road_friction"),
            jz=g("body.yaw_inertia_kgm2"),
            L=L,
            a=a,
            b=L - a,
            h=g("body.cg_height_m"),
            track=max(g("body.track_front_m"), g("body.track_rear_m")),
            area=g("aero.frontal_area_m2"),
            cx=g("aero.drag_coefficient"),
            cz=g("aero.lift_coefficient"),
            f0=g("rolling_resistance.f0"),
            k_roll=g("rolling_resistance.k_s2pm2"),
            delta_max=g("steering.max_road_wheel_angle_deg") * DEG,
            steering_ratio=g("steering.steering_ratio"),
            idle=g("engine.idle_speed_rpm") * RPM,
            w_max=g("engine.max_speed_rpm") * RPM,
            j_e=g("engine.inertia_kgm2"),
            fl_speed=np.asarray(g("engine.full_load_speed_rpm"), float) * RPM,
            fl_torque=np.asarray(g("engine.full_load_torque_nm"), float),
            zero_torque=g("engine.zero_speed_torque_nm"),
            dr_speed=np.asarray(g("engine.drag_speed_rpm"), float) * RPM,
            dr_torque=np.asarray(g("engine.drag_torque_nm"), float),
            ratios=tuple(float(x) for x in v.forward_ratios),
            reverse_ratio=float(v.reverse_ratio),
            eta=g("gearbox.efficiency"),
            i_fd=g("final_drive.ratio"),
            r=g("wheels.dynamic_radius_m"),
            j_w=4.0 * g("wheels.inertia_each_kgm2"),
            bf=g("tyre_front.b_per_rad"),
            cf=g("tyre_front.c_shape"),
            ef=g("tyre_front.e_curvature"),
            br=g("tyre_rear.b_per_rad"),
            cr=g("tyre_rear.c_shape"),
            er=g("tyre_rear.e_curvature"),
            brake_f=g("brakes.front_coefficient"),
            brake_r=g("brakes.rear_coefficient"),
            handbrake=g("brakes.handbrake_coefficient"),
            up_full=g("automatic.upshift_speed_full_rpm") * RPM,
            shift_time=g("automatic.shift_time_s"),
            launch=g("automatic.launch_speed_rpm") * RPM,
            clutch_max=g("clutch.max_torque_nm"),
            kin_below=g("low_speed.kinematic_below_mps"),
            dyn_above=g("low_speed.dynamic_above_mps"),
            thesis=(variant == "thesis"),
            driven_rear=(g("final_drive.driven_axle") == "rear"),
            pac=pac,
            brake_torque_f=float(v.values.get("brakes.front_torque_max_nm", 0.0)) if pac is not None else 0.0,
            brake_torque_r=float(v.values.get("brakes.rear_torque_max_nm", 0.0)) if pac is not None else 0.0,
            torque_phase=_optional(v, "automatic.torque_phase_s"),
            inertia_phase=_optional(v, "automatic.inertia_phase_s"),
        )

    # ---- loads and resistance (docs/reference/equations.md#resistance, #brakes) --------------------------------------
    def lift(self, v: float) -> float:
        """F_z,aer = 1/2 rho S C_z V^2 (eq. 1-13)."""
        return 0.5 * self.rho * self.area * self.cz * v * v

    def resistance(self, v: float, grade: float = 0.0) -> float:
        """Driving resistance R of eq. 1-17 for forward motion at speed v [N]."""
        q = 0.5 * self.rho * self.area * v * v
        return (
            (self.f0 + self.k_roll * v * v) * (self.m * self.g * math.cos(grade) - q * self.cz)
            + q * self.cx
            + self.m * self.g * math.sin(grade)
        )

    def static_loads(self, v: float = 0.0) -> tuple[float, float]:
        """Axle loads at constant speed on a level road, lift at the CoG (eq. 1-24, 1-25)."""
        lift = 0.0 if self.thesis else self.lift(v)
        return ((self.m * self.g - lift) * self.b / self.L, (self.m * self.g - lift) * self.a / self.L)

    def m_app(self, gear: int | None) -> float:
        """Apparent mass of docs/reference/equations.md#final-drive: wheels always, the engine with the clutch locked in
        ``gear``."""
        if self.thesis:
            return self.m
        m = self.m + self.j_w / self.r**2
        if gear:
            m += self.j_e * (self.ratios[gear - 1] * self.i_fd) ** 2 / self.r**2
        return m

    # ---- tyres and the linear single track (docs/reference/equations.md#lateral-model) -------------------------------
    def cornering_stiffness(self, v: float = 0.0, fx_drive: float = 0.0) -> tuple[float, float]:
        """C_alpha = B C D per axle with D = mu F_z at the loads at speed v; the driven
        axle's D reduced by the friction ellipse for a drive force fx_drive (docs/reference/equations.md#tyre-force)."""
        fz1, fz2 = self.static_loads(v)
        if self.pac is not None:
            # the driven axle carries the drive force, the other its own rolling resistance
            roll1, roll2 = self.rolling_force(v)
            k1 = self.drive_slip(-roll1, fz1, True) if self.driven_rear else self.drive_slip(fx_drive, fz1, True)
            k2 = self.drive_slip(fx_drive, fz2, False) if self.driven_rear else self.drive_slip(-roll2, fz2, False)
            return _pac_cornering(self.pac[0], fz1, self.mu, k1), _pac_cornering(self.pac[1], fz2, self.mu, k2)
        d1 = self.mu * fz1
        d2 = self.mu * fz2
        if not self.thesis:
            if self.driven_rear:
                d2 = math.sqrt(max(d2**2 - fx_drive**2, 0.0))
            else:
                d1 = math.sqrt(max(d1**2 - fx_drive**2, 0.0))
        return self.bf * self.cf * d1, self.br * self.cr * d2

    def understeer_gradient(self, v: float = 0.0, fx_drive: float = 0.0) -> float:
        """K = m/L (b/C_a1 - a/C_a2) [rad/(m/s^2)]: delta = L/R + K a_y."""
        c1, c2 = self.cornering_stiffness(v, fx_drive)
        return self.m / self.L * (self.b / c1 - self.a / c2)

    def steady_gains(self, v: float, fx_drive: float = 0.0) -> tuple[float, float]:
        """Steady-state yaw-rate gain r/delta = u/(L + K u^2) [1/s] and a_y/delta [m/s^2/rad]."""
        k = self.understeer_gradient(v, fx_drive)
        c1, _ = self.cornering_stiffness(v, fx_drive)
        g = v / (self.L + k * v * v) * self.steer_stiffness(v, fx_drive) / c1
        return g, g * v

    def mf_linear_deficit(self, front: bool, alpha: float) -> float:
        """1 - F_MF(alpha) / (B C D alpha): how far the Magic Formula (eq. 1-30)
        lies below its linearisation at slip angle alpha (D = 1)."""
        if self.pac is not None:
            fz1, fz2 = self.static_loads()
            coeffs, fz = (self.pac[0], fz1) if front else (self.pac[1], fz2)
            fy = _pac_axle(coeffs, 0.0, alpha, fz, self.mu)[1]
            return 1.0 - fy / (_pac_cornering(coeffs, fz, self.mu, 0.0) * alpha)
        b, c, e = (self.bf, self.cf, self.ef) if front else (self.br, self.cr, self.er)
        x = b * alpha
        f = math.sin(c * math.atan(x - e * (x - math.atan(x))))
        return 1.0 - f / (b * c * alpha)

    def drive_slip(self, fx: float, fz: float, front: bool) -> float:
        """Longitudinal slip kappa at which an axle's PAC2002 tyre gives F_x = fx at load fz
        (Newton on the independent evaluation from kappa = 0: below the peak F_x(kappa) is
        concave, so the iterates rise monotonically to the root); 0 without PAC2002 tyres."""
        if self.pac is None or fx == 0.0:
            return 0.0
        coeffs = self.pac[0] if front else self.pac[1]
        h = 1e-7
        kappa = 0.0
        for _ in range(30):
            f0 = _pac_axle(coeffs, kappa, 0.0, fz, self.mu)[0]
            slope = (_pac_axle(coeffs, kappa + h, 0.0, fz, self.mu)[0] - f0) / h
            if slope <= 0.0:  # at or past the peak: the force cannot be reached
                return kappa
            step = (fx - f0) / slope
            kappa += step
            if abs(step) < 1e-10:
                break
        return kappa

    def slip_stiffness(self, fz: float, front: bool = False) -> float:
        """dF_x/dkappa of an axle's PAC2002 tyre at zero slip and load fz [N]."""
        assert self.pac is not None
        coeffs = self.pac[0] if front else self.pac[1]
        h = 1e-6
        return (_pac_axle(coeffs, h, 0.0, fz, self.mu)[0] - _pac_axle(coeffs, -h, 0.0, fz, self.mu)[0]) / (2 * h)

    def steer_stiffness(self, v: float, fx_drive: float = 0.0) -> float:
        """d(front lateral force, body frame)/d(delta) = C_a1 + F_x1: a drive force on the
        steered axle turns with the wheels (F_x1 sin delta, eq. 1-32), rear drive adds nothing."""
        c1, _ = self.cornering_stiffness(v, fx_drive)
        if self.pac is not None:
            # with wheel spin states the front wheels' rolling resistance is a tyre force too
            fx1 = (0.0 if self.driven_rear else fx_drive) - self.rolling_force(v)[0]
            return c1 + fx1
        return c1 + (0.0 if self.driven_rear or self.thesis else fx_drive)

    def rolling_force(self, v: float) -> tuple[float, float]:
        """Rolling resistance of each axle, (f0 + K V^2) F_z (eq. 1-15) at the loads at speed v [N]."""
        fz1, fz2 = self.static_loads(v)
        f = self.f0 + self.k_roll * v * v
        return f * fz1, f * fz2

    def bicycle_matrices(self, v: float, fx_drive: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Linear single track, states (v_y, r), input delta (textbook form of eq. 1-28 ... 1-33)."""
        c1, c2 = self.cornering_stiffness(v, fx_drive)
        cd = self.steer_stiffness(v, fx_drive)
        m, jz, a, b = self.m, self.jz, self.a, self.b
        A = np.array(
            [
                [-(c1 + c2) / (m * v), -v - (a * c1 - b * c2) / (m * v)],
                [-(a * c1 - b * c2) / (jz * v), -(a * a * c1 + b * b * c2) / (jz * v)],
            ]
        )
        B = np.array([cd / m, a * cd / jz])
        return A, B

    def relaxation_times(self, v: float) -> tuple[float, float]:
        """sigma_alpha / v of each axle [s]: the lag of the wheel model's side forces on the tyres'
        relaxation length at the static loads (PTY1, PTY2 of the tyre file, pac2002_reference);
        (0, 0) for a car without PAC2002 wheels, whose side forces follow the slip at once."""
        if self.pac is None or v <= 0.0:
            return 0.0, 0.0
        from . import pac2002_reference as ref

        fz1, fz2 = self.static_loads(v)
        s1 = float(ref.lateral_relaxation_length(self.pac[0], 0.5 * fz1))
        s2 = float(ref.lateral_relaxation_length(self.pac[1], 0.5 * fz2))
        return s1 / v, s2 / v

    def lagged_matrices(self, v: float, fx_drive: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """The linear single track with each axle's side force a first-order lag on its
        relaxation time tau_i (Pacejka 2006, sec. 7.2): states (v_y, r, F_y1, F_y2), tau_i F_i' =
        C_i alpha_i - F_i; the front drive force's share F_x1 sin(delta) turns with the wheels at once."""
        c1, c2 = self.cornering_stiffness(v, fx_drive)
        cd = self.steer_stiffness(v, fx_drive)
        m, jz, a, b = self.m, self.jz, self.a, self.b
        t1, t2 = self.relaxation_times(v)
        A = np.array(
            [
                [0.0, -v, 1.0 / m, 1.0 / m],
                [0.0, 0.0, a / jz, -b / jz],
                [-c1 / (v * t1), -a * c1 / (v * t1), -1.0 / t1, 0.0],
                [-c2 / (v * t2), b * c2 / (v * t2), 0.0, -1.0 / t2],
            ]
        )
        B = np.array([(cd - c1) / m, a * (cd - c1) / jz, c1 / t1, 0.0])
        return A, B

    def yaw_response(self, v: float, t: np.ndarray, delta: np.ndarray, fx_drive: float = 0.0) -> np.ndarray:
        """Yaw rate of the linear single track for the steer history delta(t)
        (piecewise linear between samples), exact for a linear system (scipy lsim); with the
        side forces' relaxation (:meth:`lagged_matrices`) where the car has PAC2002 wheels."""
        sp = _scipy()
        if self.relaxation_times(v)[0] > 0.0:
            A, B = self.lagged_matrices(v, fx_drive)
        else:
            A, B = self.bicycle_matrices(v, fx_drive)
        n = B.size
        out = np.zeros((1, n))
        out[0, 1] = 1.0
        sys = sp.signal.StateSpace(A, B.reshape(n, 1), out, np.zeros((1, 1)))
        _, y, _ = sp.signal.lsim(sys, delta, t, interp=True)
        return np.asarray(y)

    def second_order(self, v: float, fx_drive: float = 0.0) -> dict[str, float]:
        """Natural frequency, damping and yaw-rate zero of r/delta = G (1 + T_z s) / (1 + 2 zeta s/w_n + s^2/w_n^2)."""
        A, B = self.bicycle_matrices(v, fx_drive)
        wn = math.sqrt(np.linalg.det(A))
        zeta = -np.trace(A) / (2.0 * wn)
        # numerator of r/delta: s B2 + (A21 B1 - A11 B2)
        n1, n0 = B[1], A[1, 0] * B[0] - A[0, 0] * B[1]
        return {"wn": wn, "zeta": zeta, "gain": n0 / wn**2, "tz": n1 / n0}

    # ---- engine and driveline (docs/reference/equations.md#engine, #clutch, #gearbox, #final-drive) ------------------
    def full_load(self, w: float) -> float:
        """T_max(omega): the table, linear to zero_speed_torque at 0, flat past the
        last point, faded to 0 over the last 100 rpm before max speed (docs/reference/equations.md#engine)."""
        xs, ys = self.fl_speed, self.fl_torque
        if w <= 0.0:
            t = self.zero_torque
        elif w < xs[0]:
            t = self.zero_torque + (ys[0] - self.zero_torque) * w / xs[0]
        else:
            t = float(np.interp(w, xs, ys))
        fade = min(max((self.w_max - w) / (100.0 * RPM), 0.0), 1.0)
        return t * fade

    def drag(self, w: float) -> float:
        """Closed-throttle drag torque, linear to 0 at 0 rpm below the table (docs/reference/equations.md#engine)."""
        xs, ys = self.dr_speed, self.dr_torque
        if w <= 0.0:
            return 0.0
        if w < xs[0]:
            return ys[0] * w / xs[0]
        return float(np.interp(w, xs, ys))

    def engine_speed(self, v: float, gear: int) -> float:
        """Engine speed of a rolling car in ``gear``, the driven wheels at the road's speed."""
        return v * self.ratios[gear - 1] * self.i_fd / self.r

    def drive_force(self, v: float, gear: int, tabulated: bool = False) -> float:
        """Full-throttle traction force with the clutch locked: eta T_max i_g i_fd / r (eq. 1-6 ... 1-11)
        at the engine speed the driven tyre's slip gives (solved, or from the table of
        :meth:`locked_engine_speed` inside integrations)."""
        ig = self.ratios[gear - 1] * self.i_fd
        w = self.locked_engine_speed(v, gear) if tabulated else self.solve_locked_engine_speed(v, gear)
        return self.eta * self.full_load(w) * ig / self.r

    # ---- the driven tyre's slip, for cars with wheel spin states (docs/tyres.md) -----------------------------
    def axle_loads(self, v: float, ax: float) -> tuple[float, float]:
        """Axle loads with lift and the load transfer of acceleration ax (eq. 1-24, 1-25)."""
        w = self.m * self.g - self.lift(v)
        shift = self.m * ax * self.h / self.L
        return (w * self.b - self.m * ax * self.h) / self.L, w * self.a / self.L + shift

    def driven_tyre_force(self, v: float, ax: float) -> float:
        """Longitudinal force the driven tyres carry at speed v and acceleration ax: the body's
        m a plus drag plus what the undriven wheels take (their rolling resistance, a moment
        on the wheel, and their inertia J a / r^2)."""
        fz1, fz2 = self.axle_loads(v, ax)
        f = self.f0 + self.k_roll * v * v
        roll_undriven = f * (fz1 if self.driven_rear else fz2)
        drag = 0.5 * self.rho * self.area * self.cx * v * v
        return (self.m + 0.5 * self.j_w / self.r**2) * ax + drag + roll_undriven

    def driven_slip(self, v: float, ax: float) -> float:
        """Slip kappa of the driven tyres at speed v and acceleration ax (0 without PAC2002 tyres),
        read off the driven tyre's F_x(kappa, F_z) tabulated once from the independent
        evaluation (401 slips up to the peak, 41 loads over 0.4 ... 1.6 of the static load:
        the interpolation errs by < 1e-6 in kappa, far inside every tolerance that uses it),
        so the integrations below can call it at every right-hand-side evaluation."""
        if self.pac is None:
            return 0.0
        fz = self.axle_loads(v, ax)[1 if self.driven_rear else 0]
        fx = self.driven_tyre_force(v, ax)
        if self._slip_grid is None:
            self._slip_grid = self._tabulate_driven_tyre()
        kappas, loads, forces = self._slip_grid
        j = int(np.clip(np.searchsorted(loads, fz) - 1, 0, loads.size - 2))
        w = (fz - loads[j]) / (loads[j + 1] - loads[j])
        row = (1.0 - w) * forces[j] + w * forces[j + 1]
        if not 0.0 <= fx < row[-1] or not loads[0] <= fz <= loads[-1]:
            return self.drive_slip(fx, fz, not self.driven_rear)  # off the table: solve directly
        return float(np.interp(fx, row, kappas))

    def _tabulate_driven_tyre(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(kappa grid, loads, F_x rows) of the driven tyre, each row made non-decreasing (held
        at its peak beyond it), from one call of the independent evaluation."""
        assert self.pac is not None
        from . import pac2002_reference as ref

        coeffs = self.pac[1] if self.driven_rear else self.pac[0]
        fz_static = self.static_loads()[1 if self.driven_rear else 0]
        loads = np.linspace(0.4, 1.6, 41) * fz_static
        kappas = np.linspace(0.0, 0.5, 2001)
        k2, f2 = np.meshgrid(kappas, loads)
        forces = ref.axle(coeffs, k2, np.zeros_like(k2), f2, self.mu)[0]
        return kappas, loads, np.maximum.accumulate(forces, axis=1)

    def locked_engine_speed(self, v: float, gear: int) -> float:
        """Engine speed at full throttle with the clutch locked, with the driven tyre's slip
        (:meth:`solve_locked_engine_speed`), tabulated once per gear over 241 road speeds up
        to the rev limit and interpolated (the solution is smooth in v: the interpolation errs
        by < 1e-7 relative, so the integrations can call it at every evaluation)."""
        if self.pac is None or v <= 0.0:
            return self.engine_speed(v, gear)
        table = self._locked_tables.get(gear)
        if table is None:
            v_top = 1.05 * self.w_max * self.r / (self.ratios[gear - 1] * self.i_fd)
            grid = np.linspace(0.0, v_top, 241)
            table = (grid, np.array([self.solve_locked_engine_speed(x, gear) for x in grid]))
            self._locked_tables[gear] = table
        if v > table[0][-1]:
            return self.solve_locked_engine_speed(v, gear)
        return float(np.interp(v, *table))

    def solve_locked_engine_speed(self, v: float, gear: int, share: float = 1.0) -> float:
        """The w with w = v (1 + kappa) i / r, kappa the driven tyre's slip at the force the
        engine gives at w (Brent's method between the rolling speed and 30 % above it: near
        the rev limiter's fade the torque changes too fast for a fixed-point iteration);
        ``share`` of T_max reaches the wheels through the gear (an upshift's torque phase)."""
        w0 = self.engine_speed(v, gear)
        if self.pac is None or v <= 0.0:
            return w0
        ig = self.ratios[gear - 1] * self.i_fd
        m = self.m_app(gear)

        def mismatch(w: float) -> float:
            ax = (share * self.eta * self.full_load(w) * ig / self.r - self.resistance(v)) / m
            return w - v * (1.0 + self.driven_slip(v, ax)) * ig / self.r

        lo, hi = w0 * 0.9, w0 * 1.3
        if mismatch(lo) * mismatch(hi) > 0.0:
            return w0
        return float(_scipy().optimize.brentq(mismatch, lo, hi, xtol=1e-9))

    def braking_mu(self, front: bool) -> tuple[float, float]:
        """(peak, sliding) F_x / F_z of an axle's PAC2002 tyre braking at its static load
        (pure slip, the largest |F_x| over kappa in [-1, 0] and the force at kappa = -1)."""
        assert self.pac is not None
        from . import pac2002_reference as ref

        fz = self.static_loads()[0 if front else 1]
        kappa = np.linspace(-1.0, 0.0, 4001)
        fx = ref.axle(self.pac[0] if front else self.pac[1], kappa, np.zeros_like(kappa), fz, self.mu)[0]
        return float(np.max(-fx)) / fz, float(-fx[0]) / fz

    def brakes_beyond_peak(self) -> tuple[bool, bool]:
        """Whether a full pedal asks more of each axle (front, rear) than its PAC2002 tyre's
        peak: a coefficient against the peak mu (the load cancels); a torque T_max against
        r mu_peak F_z at the loads of the tyres' limit deceleration mu_peak g (eq. 1-24, 1-25)."""
        (pk1, _), (pk2, _) = self.braking_mu(True), self.braking_mu(False)
        if self.brake_torque_f <= 0.0:
            return self.brake_f >= pk1, self.brake_r >= pk2
        fz1, fz2 = self.static_loads()
        d = (pk1 * fz1 + pk2 * fz2) / self.m
        shift = self.m * d * self.h / self.L
        return (
            self.brake_torque_f >= self.r * pk1 * (fz1 + shift),
            self.brake_torque_r >= self.r * pk2 * (fz2 - shift),
        )

    def peak_drive_slip(self) -> float:
        """Slip kappa of the driven tyre's peak F_x at its static load."""
        if self._slip_grid is None:
            self._slip_grid = self._tabulate_driven_tyre()
        kappas, loads, forces = self._slip_grid
        j = int(np.argmin(np.abs(loads - self.static_loads()[1 if self.driven_rear else 0])))
        return float(kappas[int(np.argmax(forces[j]))])

    def peak_drive_force(self, fz: float) -> float:
        """Largest F_x of the driven axle's PAC2002 tyre at load fz (pure slip; the tabulated
        peaks interpolated in load, or a direct grid off the table)."""
        assert self.pac is not None
        if self._slip_grid is None:
            self._slip_grid = self._tabulate_driven_tyre()
        _, loads, forces = self._slip_grid
        if loads[0] <= fz <= loads[-1]:
            return float(np.interp(fz, loads, forces[:, -1]))
        from . import pac2002_reference as ref

        kappa = np.linspace(0.0, 0.5, 2001)
        coeffs = self.pac[1] if self.driven_rear else self.pac[0]
        return float(np.max(ref.axle(coeffs, kappa, np.zeros_like(kappa), fz, self.mu)[0]))

        kappa = np.linspace(0.0, 0.5, 2001)
        coeffs = self.pac[1] if self.driven_rear else self.pac[0]
        return float(np.max(ref.axle(coeffs, kappa, np.zeros_like(kappa), fz, self.mu)[0]))

    def m_spin(self) -> float:
        """Apparent mass while the driven (rear) wheels spin: they turn with the
        driveline, not with the road, so only the front wheels' inertia adds to the body."""
        return self.m if self.thesis else self.m + 0.5 * self.j_w / self.r**2

    def j_driveline(self, gear: int) -> float:
        """Inertia on the engine side while the driven wheels spin: the engine plus the
        rear wheels reflected through the gear (losses included: the engine drives them)."""
        return self.j_e + 0.5 * self.j_w / (self.eta * (self.ratios[gear - 1] * self.i_fd) ** 2)

    def traction_limited_accel(self, v: float) -> float:
        """Launch acceleration at the driven axle's friction limit (wheelspin), rear:
        m_spin a = mu (m g a/L - lift a/L + m a h/L) - R (eq. 1-24, 1-25, docs/reference/equations.md#final-drive);
        front: mu (m g b/L - lift b/L - m a h/L)."""
        arm = self.a if self.driven_rear else self.b
        sign = 1.0 if self.driven_rear else -1.0
        fz = (self.m * self.g - self.lift(v)) * arm / self.L
        if self.pac is not None:
            # the tyre's peak force at the transferred load: a fixed point (the peak grows about
            # linearly with load, by less than mu h / L per unit a: it converges)
            ax = 0.0
            for _ in range(60):
                ax_new = (self.driven_limit(v, ax) - self.resistance(v)) / self.m_spin()
                if abs(ax_new - ax) < 1e-12:
                    break
                ax = ax_new
            return ax
        return (self.mu * fz - self.resistance(v)) / (self.m_spin() - sign * self.mu * self.m * self.h / self.L)

    def relaxation_length(self, front: bool) -> float:
        """Longitudinal relaxation length sigma_kappa of an axle's PAC2002 tyre at its static load
        (MF-Tyre 5.2: F_z (PTX1 + PTX2 df_z) exp(-PTX3 df_z) R0 / F_z0, per tyre at half the load)."""
        assert self.pac is not None
        c = self.pac[0] if front else self.pac[1]
        fz = 0.5 * self.static_loads()[0 if front else 1]
        fz0 = c["FNOMIN"] * c["LFZO"]
        dfz = (fz - fz0) / fz0
        sigma = fz * (c["PTX1"] + c["PTX2"] * dfz) * math.exp(-c["PTX3"] * dfz) * c["UNLOADED_RADIUS"] / c["FNOMIN"]
        return sigma * c["LSGKP"]

    def driven_limit(self, v: float, ax: float) -> float:
        """mu F_z of the driven axle at acceleration ax (eq. 1-24, 1-25 with lift); with PAC2002
        tyres their peak F_x at that load."""
        arm = self.a if self.driven_rear else self.b
        sign = 1.0 if self.driven_rear else -1.0
        fz = (self.m * self.g - self.lift(v)) * arm / self.L + sign * self.m * ax * self.h / self.L
        return self.peak_drive_force(fz) if self.pac is not None else self.mu * fz


def _pac_tyres(v: Vehicle, variant: str) -> tuple[dict[str, float], dict[str, float]] | None:
    """The PAC2002 coefficients of a default-variant car (the wheel model, every file), with
    the longitudinal shifts the model drops (docs/model.md "Tyre shifts dropped")."""
    if variant != "default" or v.tyre_model is None:
        return None
    no_shift = {"PHX1": 0.0, "PHX2": 0.0, "PVX1": 0.0, "PVX2": 0.0}
    return {**v.tyre_model.front, **no_shift}, {**v.tyre_model.rear, **no_shift}


def _pac_axle(coeffs: dict[str, float], kappa: float, alpha: float, fz: float, mu: float) -> tuple[float, float]:
    from . import pac2002_reference as ref

    out = ref.axle(coeffs, np.array([kappa]), np.array([alpha]), fz, mu)
    return float(out[0][0]), float(out[1][0])


def _pac_cornering(coeffs: dict[str, float], fz: float, mu: float, kappa: float) -> float:
    """dF_y/dalpha of an axle's PAC2002 tyre at alpha = 0, slip kappa and load fz [N/rad]."""
    h = 1e-6
    return (_pac_axle(coeffs, kappa, h, fz, mu)[1] - _pac_axle(coeffs, kappa, -h, fz, mu)[1]) / (2 * h)


# ---- integrations -------------------------------------------------------------------------
def _terminal_event(direction: float = 0.0) -> Callable[[Callable[..., Any]], Any]:
    """Decorator: make a function a solve_ivp event that stops the integration where it crosses
    zero (in ``direction``: +1 rising, -1 falling, 0 either)."""

    def mark(fn: Any) -> Any:
        fn.terminal = True
        fn.direction = direction
        return fn

    return mark


def coast_down(car: Car, v0: float, t_end: float, t_eval: np.ndarray) -> np.ndarray:
    """V(t) in neutral: m_app dV/dt = -R(V) (eq. 1-17, docs/reference/equations.md#final-drive), integrated with
    scipy."""
    sp = _scipy()
    m = car.m_app(None)

    @_terminal_event()
    def stopped(t, y):
        return y[0] - 1e-3

    sol = sp.integrate.solve_ivp(
        lambda t, y: [-car.resistance(max(y[0], 0.0)) / m],
        (0.0, t_end),
        [v0],
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
        dense_output=True,
        events=stopped,
    )
    out = sol.sol(np.clip(t_eval, 0.0, sol.t[-1]))[0]
    out[t_eval > sol.t[-1]] = 0.0
    return out


def gear_acceleration(car: Car, gear: int, v0: float, v1: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Time from v0 to v1 at full throttle in ``gear`` (clutch locked), scipy-integrated. With
    PAC2002 tyres the driven wheels and the engine turn (1 + kappa) faster than the road, so
    their inertia weighs (1 + kappa) times in the apparent mass."""
    sp = _scipy()
    ig = car.ratios[gear - 1] * car.i_fd
    j_driven = 0.5 * car.j_w + car.j_e * ig * ig

    def rhs(_t, y):
        w = car.locked_engine_speed(y[0], gear)
        kappa = w / car.engine_speed(y[0], gear) - 1.0 if y[0] > 0.0 else 0.0
        m = car.m_app(gear) + kappa * j_driven / car.r**2
        return [(car.eta * car.full_load(w) * ig / car.r - car.resistance(y[0])) / m]

    @_terminal_event()
    def reached(t, y):
        return y[0] - v1

    sol = sp.integrate.solve_ivp(
        rhs,
        (0.0, 200.0),
        [v0],
        method="DOP853",
        rtol=1e-10,
        atol=1e-10,
        events=reached,
        max_step=0.05,
    )
    if not sol.t_events[0].size:
        return math.inf, sol.t, sol.y[0]
    return float(sol.t_events[0][0]), sol.t, sol.y[0]


def top_speed(car: Car, gear: int) -> float:
    """Speed where full-throttle traction equals resistance in ``gear`` (power balance,
    eta P_engine = R V), including the rev limiter's fade (docs/reference/equations.md#engine)."""
    sp = _scipy()
    v_rev = car.w_max * car.r / (car.ratios[gear - 1] * car.i_fd)

    def surplus(v):
        return car.drive_force(v, gear) - car.resistance(v)

    return float(sp.optimize.brentq(surplus, 1.0, v_rev, xtol=1e-10))


def stopping_distance(car: Car, v0: float) -> tuple[float, float]:
    """Stopping distance at full pedal, clutch open: s = int m_app V dV / (F_b(V) + R(V)),
    F_b = mu_b1 F_z1 + mu_b2 F_z2 (eq. 1-23) with the axle loads of eq. 1-24, 1-25, each axle
    saturated at mu F_z. An axle whose brake demand reaches mu F_z locks (mu_b >= mu, whatever
    the load): it slides at mu F_z, its wheels stop turning (no inertia in m_app) and it has no
    rolling resistance. With brake torques (the wheel model's [brakes] front/rear_torque_max_nm)
    an axle's brake force is T_max / r whatever its load, and neither axle may lock (the
    callers check that first). Returns (s, v0^2 / (2 a0)), a0 the deceleration without
    resistance."""
    sp = _scipy()
    torques = car.brake_torque_f > 0.0
    lock1 = car.brake_f >= car.mu and not torques
    lock2 = car.brake_r >= car.mu and not torques
    m = (
        car.m
        if car.thesis
        else car.m + (0.0 if lock1 else 0.5) * car.j_w / car.r**2 + (0.0 if lock2 else 0.5) * car.j_w / car.r**2
    )

    def forces(v, ax):
        lift = 0.0 if car.thesis else car.lift(v)
        fz1 = ((car.m * car.g - lift) * car.b - car.m * ax * car.h) / car.L
        fz2 = ((car.m * car.g - lift) * car.a + car.m * ax * car.h) / car.L
        f_roll = car.f0 + car.k_roll * v * v
        rolling = f_roll * (car.m * car.g - car.lift(v))
        if not car.thesis:
            rolling = f_roll * ((0.0 if lock1 else fz1) + (0.0 if lock2 else fz2))
        aero = 0.5 * car.rho * car.area * car.cx * v * v
        if torques:
            return (car.brake_torque_f + car.brake_torque_r) / car.r + rolling + aero
        return min(car.brake_f * fz1, car.mu * fz1) + min(car.brake_r * fz2, car.mu * fz2) + rolling + aero

    def decel(v):
        # a_x appears in the loads: solve the fixed point (it converges: dF/da_x is small)
        ax = -car.brake_f * car.g
        for _ in range(60):
            ax = -forces(v, ax) / m
        return -ax

    s, _ = sp.integrate.quad(lambda v: v / decel(v), 0.0, v0, epsabs=1e-10, epsrel=1e-12, limit=200)
    if torques:
        fb = (car.brake_torque_f + car.brake_torque_r) / (car.r * car.m * car.g)
    else:
        fb = min(car.brake_f, car.mu) * car.b / car.L + min(car.brake_r, car.mu) * car.a / car.L
    a0 = fb * car.m * car.g / m  # at rest loads; with mu_b1 = mu_b2 load transfer does not matter
    return s, v0 * v0 / (2.0 * a0)


def pac_stopping_distance(car: Car, v0: float, locked: bool) -> float:
    """Stopping distance [m] from v0 of a PAC2002 car braking in a straight line at its
    tyres' limit, with load transfer: m D = F_1(F_z1) + F_2(F_z2) + aero drag, the loads
    F_z1,2 = ((m g - lift) {b, a} +- m D h) / L (eq. 1-24, 1-25), F the independent PAC2002
    axle's force at kappa = -1 (``locked``: wheels that slide) or its largest |F_x| over
    kappa in [-1, 0] (the most an anti-lock system can use), pure slip. The wheels' rolling
    resistance is inside the tyre force (a braked wheel's torque balance), so it adds
    nothing; s = int V dV / D(V), D solved as a fixed point at each V."""
    from . import pac2002_reference as ref

    assert car.pac is not None
    kappa = np.array([-1.0]) if locked else np.linspace(-1.0, 0.0, 2001)
    loads = np.linspace(0.1, 2.0, 96) * car.m * car.g / 2.0
    tables = []
    for coeffs in car.pac:
        fx = [float(np.max(-ref.axle(coeffs, kappa, np.zeros_like(kappa), fz, car.mu)[0])) for fz in loads]
        tables.append(np.asarray(fx))

    def decel(v: float) -> float:
        weight = car.m * car.g - car.lift(v)
        drag = 0.5 * car.rho * car.area * car.cx * v * v
        d = car.mu * car.g
        for _ in range(100):
            fz1 = (weight * car.b + car.m * d * car.h) / car.L
            fz2 = (weight * car.a - car.m * d * car.h) / car.L
            d_new = (np.interp(fz1, loads, tables[0]) + np.interp(fz2, loads, tables[1]) + drag) / car.m
            if abs(d_new - d) < 1e-12:
                break
            d = 0.5 * (d + d_new)
        return float(d)

    s, _ = _scipy().integrate.quad(lambda v: v / decel(v), 0.0, v0, epsabs=1e-9, epsrel=1e-10, limit=200)
    return float(s)


def _optional(v: Vehicle, path: str) -> float:
    """A key the vehicle file may leave out: its value, else the schema's default."""
    from ..params import SCHEMA_BY_PATH

    value = v.values.get(path, SCHEMA_BY_PATH[path].default)
    if value is None:
        raise KeyError(f"{path} is absent and has no default")
    return float(value)


def automatic_launch(car: Car, v_target: float, t_end: float = 30.0) -> tuple[np.ndarray, np.ndarray, list]:
    """Full-throttle standing start with the automatic gearbox, integrated with scipy.

    The rules are docs/reference/equations.md#engine, #final-drive, #gearbox's automatic mode, restated: the
    automatic clutch passes T_cap = T_max(w_launch) (w_e - 1.1 w_idle) /
    (w_launch - 1.1 w_idle) (at most T_cl,max) while it slips and holds when
    the engine and gearbox speeds meet; the driven axle passes at most mu F_z2
    (with load transfer), the surplus spins the engine up; an upshift at
    ``upshift_speed_full_rpm`` opens the clutch for ``shift_time_s`` with the
    engine dragging. With wheel spin states (docs/model.md "Automatic gearbox") an upshift
    is clutch to clutch instead: a torque phase of ``torque_phase_s``, the engine locked to
    the old gear while the on-coming clutch takes the share s = t / torque_phase_s of its
    torque, so the wheels get eta T_max i_old (1 - s (1 - i_new / i_old)) i_fd / r; then an
    inertia phase of ``inertia_phase_s``, the on-coming clutch slipping at max(T_max,
    J_e slip_0 / inertia_phase_s - T_drag) through the new gear while the slip closes
    linearly (the engine's inertia off the car's mass); then locked. Returns (t, V, events).
    """
    sp = _scipy()
    w_open = 1.1 * car.idle
    t_launch = car.full_load(car.launch)
    m_free = car.m_app(None)

    f_limit = car.driven_limit

    def cap(w_e):
        if w_e <= w_open:
            return 0.0
        return min(t_launch * (w_e - w_open) / (car.launch - w_open), car.clutch_max)

    ts, vs, events = [np.zeros(1)], [np.zeros(1)], []
    t, v, w_e, gear, mode = 0.0, 0.0, car.idle, 1, ("locked" if car.thesis else "slip")
    opts = dict(method="DOP853", rtol=1e-9, atol=1e-9, max_step=0.02)
    while t < t_end and v < v_target + 1.0 and gear <= len(car.ratios):
        ig = car.ratios[gear - 1] * car.i_fd
        if mode == "slip":

            def rhs_slip(_t, y, ig=ig, gear=gear):
                vv, we = y
                t_cl = cap(we)
                f = car.eta * t_cl * ig / car.r
                # traction limit with the load transfer of this acceleration
                a_free = (f - car.resistance(vv)) / m_free
                j = car.j_e
                if f > f_limit(vv, a_free):  # the driven wheels spin with the engine
                    a_free = car.traction_limited_accel(vv)
                    f = f_limit(vv, a_free)
                    t_cl = f * car.r / (car.eta * ig)
                    j = car.j_driveline(gear)
                return [a_free, (car.full_load(we) - t_cl) / j]

            @_terminal_event(-1)
            def synced(_t, y, ig=ig, rhs_slip=rhs_slip):
                # the gearbox input turns with the driven wheels, which slip ahead of the road
                kappa = car.driven_slip(y[0], rhs_slip(_t, y)[0])
                return y[1] - y[0] * (1.0 + kappa) * ig / car.r

            sol = sp.integrate.solve_ivp(rhs_slip, (t, t_end), [v, w_e], events=synced, **opts)
            mode = "locked"
        elif mode == "locked":
            m_l = car.m_app(gear)

            def rhs_locked(_t, y, gear=gear, m_l=m_l):
                return [(car.drive_force(y[0], gear, tabulated=True) - car.resistance(y[0])) / m_l]

            @_terminal_event(1)
            def upshift(_t, y, gear=gear):
                # the shift map reads the gearbox input speed from the road speed (docs/reference/equations.md#gearbox)
                return car.engine_speed(y[0], gear) - car.up_full

            @_terminal_event(1)
            def overload(_t, y, rhs_locked=rhs_locked):
                # force the tyres must pass to keep the engine locked vs. the axle's grip
                a_l = rhs_locked(_t, y)[0]
                return m_free * a_l + car.resistance(y[0]) - f_limit(y[0], a_l)

            evs = [upshift] if car.thesis else [upshift, overload]
            sol = sp.integrate.solve_ivp(rhs_locked, (t, t_end), [v], events=evs, **opts)
            mode = "slip" if len(evs) > 1 and sol.t_events[1].size else "shift"
            if mode == "shift" and car.pac is not None and not car.thesis:
                mode = "torque"
        elif mode == "torque":  # the engine locked to the old gear, the on-coming clutch taking over
            m_l = car.m_app(gear)
            share = 1.0 - car.ratios[gear] / car.ratios[gear - 1]
            t0 = t

            def rhs_torque(_t, y, gear=gear, m_l=m_l, share=share, t0=t0):
                # the tyre's slip, and so the engine speed, follows the falling force
                f = 1.0 - min(max((_t - t0) / car.torque_phase, 0.0), 1.0) * share
                w = car.solve_locked_engine_speed(y[0], gear, f)
                ig = car.ratios[gear - 1] * car.i_fd
                return [(f * car.eta * car.full_load(w) * ig / car.r - car.resistance(y[0])) / m_l]

            sol = sp.integrate.solve_ivp(rhs_torque, (t, t + car.torque_phase), [v], **opts)
            gear += 1
            mode = "inertia"
        elif mode == "inertia":  # the on-coming clutch slips, the engine's speed falls to the new gear's
            ig_new = car.ratios[gear - 1] * car.i_fd
            slip0 = car.locked_engine_speed(v, gear - 1) - car.locked_engine_speed(v, gear)
            need = car.j_e * slip0 / car.inertia_phase
            t0 = t

            def engine_at(tt, vv, gear=gear, slip0=slip0, t0=t0):
                return car.locked_engine_speed(vv, gear) + slip0 * (1.0 - (tt - t0) / car.inertia_phase)

            def rhs_inertia(_t, y, ig=ig_new, need=need, engine_at=engine_at):
                we = engine_at(_t, y[0])
                cap_on = max(car.full_load(we), need - car.drag(we))
                return [(car.eta * cap_on * ig / car.r - car.resistance(y[0])) / m_free]

            sol = sp.integrate.solve_ivp(rhs_inertia, (t, t + car.inertia_phase), [v], **opts)
            mode = "locked"
        else:  # shift: clutch open, throttle cut, engine dragging

            def rhs_shift(_t, y):
                return [-car.resistance(y[0]) / m_free, -car.drag(y[1]) / car.j_e]

            sol = sp.integrate.solve_ivp(rhs_shift, (t, t + car.shift_time), [v, w_e], **opts)
            gear += 1
            mode = "locked" if car.thesis else "slip"
        ts.append(sol.t[1:])
        vs.append(sol.y[0][1:])
        t = float(sol.t[-1])
        v = float(sol.y[0][-1])
        w_e = float(sol.y[1][-1]) if sol.y.shape[0] > 1 else car.locked_engine_speed(v, gear)
        events.append((t, mode, gear))
        if t >= t_end - 1e-9:
            break
    return np.concatenate(ts), np.concatenate(vs), events


def time_to(t: np.ndarray, v: np.ndarray, v_target: float) -> float:
    """First time v reaches v_target, linearly interpolated."""
    idx = np.nonzero(v >= v_target)[0]
    if idx.size == 0:
        return math.inf
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (v_target - v[k - 1]) * (t[k] - t[k - 1]) / (v[k] - v[k - 1]))


# ---- limit balance (docs/model.md "Limit balance") ------------------------------------------
ROLL_SHARE = "body.roll_stiffness_front_share"


def _split_axle_fy(coeffs: dict[str, float], fz_axle: float, dfz: float, mu: float, kappa: float, alpha) -> np.ndarray:
    """F_y [N] of an axle over slip angles ``alpha`` [rad] with its tyres at F_z / 2 -+ dfz, each
    the mean of the reference's mirrored pair at its load (the data's shifts cancel as in the
    pair; a lifted tyre carries nothing)."""
    from . import pac2002_reference as ref

    d = min(abs(dfz), 0.5 * fz_axle)
    k = np.full_like(alpha, kappa)
    fy = np.zeros_like(alpha)
    for fz in (fz_axle - 2.0 * d, fz_axle + 2.0 * d):
        if fz > 0.0:
            fy = fy + 0.5 * np.asarray(ref.axle(coeffs, k, alpha, fz, mu)[1])
    return fy


def _pair_peak_fy(coeffs: dict[str, float], fz_axle: float, dfz: float, mu: float) -> float:
    """Largest side force of an axle [N] in pure cornering with its tyres at F_z / 2 -+ dfz."""
    alpha = np.radians(np.linspace(0.0, 25.0, 2501))
    return float(_split_axle_fy(coeffs, fz_axle, dfz, mu, 0.0, alpha).max())


def lateral_limit(
    v: Vehicle,
    speed: float,
    ax: float = 0.0,
    steer: float = 0.0,
    share_front: float | None = None,
    yaw_acc: float = 0.0,
) -> tuple[float, float]:
    """Steady-state lateral-acceleration limit [m/s^2] of each axle of a single track with
    load-sensitive axles, (front, rear); the car's limit is the smaller, and the front's being
    it is understeer at the limit.

    Level road at ``speed`` [m/s], a_x = ``ax``, road-wheel angle ``steer`` [rad]: axle loads
    with lift and longitudinal transfer; in steady cornering the axles carry m a_y b/L (the
    front's side force at cos(steer) of it) and m a_y a/L; each axle's lateral load
    transfer is phi_i m a_y h / t_i (Gillespie ch. 6). Axle i's limit solves
    F_y,max,i(a_y) = m a_y w_i, by fixed-point iteration (F_y,max falls with a_y). A car
    still turning in, at a yaw acceleration ``yaw_acc`` [rad/s^2], loads the front by
    J_z r' / L more and the rear by as much less (eq. 1-32, 1-33)."""
    tyres = _pac_tyres(v, "default")
    if tyres is None:
        raise ValueError(f"vehicle {v.name}: the limit balance needs PAC2002 tyres and wheel spin states")
    g = v.values
    m, grav = g["body.mass_kg"], g["environment.gravity_mps2"]
    L, a, h = g["body.wheelbase_m"], g["body.cg_to_front_axle_m"], g["body.cg_height_m"]
    b = L - a
    mu = g["environment.road_friction"]
    phi = _optional(v, ROLL_SHARE) if share_front is None else share_front
    car = Car.from_vehicle(v)
    lift = car.lift(speed)
    fz = ((m * grav - lift) * b / L - m * ax * h / L, (m * grav - lift) * a / L + m * ax * h / L)
    shares = (phi, 1.0 - phi)
    weights = (b / L / math.cos(steer), a / L)
    moment = g["body.yaw_inertia_kgm2"] * yaw_acc / L
    offsets = (moment / math.cos(steer), -moment)
    tracks = (g["body.track_front_m"], g["body.track_rear_m"])
    out = []
    for i in (0, 1):
        ay = mu * grav
        for _ in range(40):
            dfz = shares[i] * m * ay * h / tracks[i]
            ay_new = (_pair_peak_fy(tyres[i], fz[i], dfz, mu) - offsets[i]) / (m * weights[i])
            if abs(ay_new - ay) < 1e-6:
                break
            ay = ay_new
        out.append(ay)
    return out[0], out[1]


def transfer_understeer_excess(car: Car, v: Vehicle, speed: float, ay: float, secant: bool = False) -> float:
    """How much the lateral load transfer raises the local slope of delta - L r / u over a_y
    at ``ay``, relative to the linear K [-]. Quasi-static single track on the reference tyres:
    each axle's slip angle for its share of m a (m a b/L, m a a/L) at its tyres' loads
    F_z / 2 -+ phi_i m a h / t_i, delta - L r / u = alpha_1 - alpha_2; the slope at ``ay`` with
    the transfer less the same without it (the Magic Formula's own curvature is the check's
    other term), over K; ``secant``: the same for (delta - L r / u) / a_y at ``ay`` (what a
    steady gain at that a_y sees). Slips as :meth:`Car.cornering_stiffness` has them."""
    pac = car.pac
    if pac is None:
        return 0.0
    g = v.values
    phi = _optional(v, ROLL_SHARE)
    fz = car.static_loads(speed)
    roll1, roll2 = car.rolling_force(speed)
    fx_drive = car.resistance(speed)
    k1 = car.drive_slip(-roll1, fz[0], True) if car.driven_rear else car.drive_slip(fx_drive, fz[0], True)
    k2 = car.drive_slip(fx_drive, fz[1], False) if car.driven_rear else car.drive_slip(-roll2, fz[1], False)
    kappas = (k1, k2)
    shares = (phi, 1.0 - phi)
    tracks = (g["body.track_front_m"], g["body.track_rear_m"])
    weights = (car.b / car.L, car.a / car.L)
    alpha = np.radians(np.linspace(-0.5, 3.0, 7001))

    def gap(a: float, transfer: bool) -> float:
        out = []
        for i in (0, 1):
            d = shares[i] * car.m * a * car.h / tracks[i] if transfer else 0.0
            fy = _split_axle_fy(pac[i], fz[i], d, car.mu, kappas[i], alpha)
            out.append(float(np.interp(car.m * a * weights[i], fy, alpha)))
        return out[0] - out[1]

    if secant:
        return (gap(ay, True) - gap(ay, False)) / ay / car.understeer_gradient(speed, fx_drive)
    h = 0.05
    slope = (gap(ay + h, True) - gap(ay - h, True)) / (2 * h)
    slope0 = (gap(ay + h, False) - gap(ay - h, False)) / (2 * h)
    return (slope - slope0) / car.understeer_gradient(speed, fx_drive)
