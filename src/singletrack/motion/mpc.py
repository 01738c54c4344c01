"""Optimal cueing (``--cueing mpc``): a linear-quadratic optimal washout that sees the
vestibular models, beside the classical washout of ``washout.py``.

Per channel group (longitudinal: surge and pitch tilt; lateral: sway and roll tilt;
heave; yaw) the plant is the platform's motion at the driver's head (position,
velocity, tilt angle; inputs acceleration and tilt rate) together with the
*difference* of the perception models of platform and car (``perception.py``:
the otolith on the specific force, the canals on the yaw rate) and the car's
signal, predicted to fade with ``reference_tau_s`` (the car's force is taken to
persist for about that long). The cost per step is the squared perceived error (in
thresholds) plus the platform's excursion (in shares of its box), velocity, tilt
and inputs. The infinite-horizon optimum of that cost is a constant state feedback
``u = -K X``; ``K`` comes from the discrete Riccati equation, solved once per cue
by the structured doubling algorithm in numpy (no extra package, deterministic).
It is the unconstrained limit of a model-predictive controller over an infinite
horizon with the same model and cost; the constraints are enforced after the
solve: each degree of freedom has a box (the excursion that alone uses a share of
the stroke, ``dof_boxes``) and an acceleration that would leave a state unable to
stop inside it is replaced by the nearest one that can (``safe_acceleration``),
after the commanded acceleration is held to ``acc_max_mps2`` and its change per
update to ``jerk_max_mps3`` (the unconstrained optimum answers a force onset with a
pulse of tens of m/s² in one update, which the legs would feel as a jolt);
the tilt rate, its change and the tilt angle keep the platform file's
``[limits]``; the pose goes through the classical stroke limiter (tilt kept, the
rest scaled) and the exact inverse kinematics.

The controller runs at ``rate_hz`` (100 Hz by default, the rate a platform is
commanded at); between its updates the inputs are held and the platform's states
integrated at the cue's step. Its perception states are read from the cue's own
perception filters (the same ones that give the perceived-error columns), so the
controller acts on the perceived error the figures report.

A row whose solve gives a non-finite input, or whose legs would leave the stroke,
is replaced by the classical washout's row for the same input (the classical cue
runs alongside); ``fallbacks`` counts them.

The cue starts at neutral and at rest (the first row's pose is zero); a reset or a
fade-out takes the last pose back to neutral over the classical cue's hold
(``Cue.restart_state``, ``Cue.fade_state`` on this cue's own state), and the table
has the classical cue's columns (tilt angles, stroke used, head and centroid velocity).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import ParameterError
from .cue import (
    _P,
    _T,
    C_DT,
    C_G,
    C_THR,
    C_TILT_ACC,
    C_TILT_RATE,
    DEG,
    E90_HEAD_POSITION_M,
    F_OTO_CAR,
    F_OTO_PLAT,
    F_SCC_CAR,
    F_SCC_PLAT,
    N_CUE,
    O_CAR_F,
    O_PERC_CAR_W,
    O_SCALE,
    O_STROKE,
    O_TILT,
    RAD_TO_DEG,
    S_CAR_PITCH,
    S_CAR_ROLL,
    S_HOLD_KNEE,
    S_N,
    S_STARTED,
    S_STOPPED,
    Cue,
    CueSettings,
    head_specific_force,
    hold_pose,
    perceive,
    platform_motion,
    run_rows,
)
from .perception import canal, otolith
from .platform import leg_lengths, limit_pose, limit_pose_from, stroke_used
from .washout import expm


@dataclass(frozen=True)
class MpcSettings:
    """Weights and rates of the optimal cueing (docs/motion.md#optimal-cueing).

    Weights are relative: the perceived error is counted in thresholds, the
    excursion in shares of the box (``box_share`` of the stroke per degree of
    freedom, from the platform's legs), velocity in box per second, inputs in
    shares of their scale."""

    rate_hz: float = 100.0
    reference_tau_s: float = 1.0
    box_share: float = 0.2
    tilt_box_share: float = 0.6
    yaw_box_share: float = 0.45
    brake_mps2: float = 3.0
    acc_max_mps2: float = 5.0
    jerk_max_mps3: float = 100.0
    yaw_brake_dps2: float = 30.0
    w_perceived: float = 1.0
    w_position: float = 0.3
    w_velocity: float = 0.05
    w_tilt: float = 0.02
    w_tilt_rate: float = 0.5
    sway_w_position: float = 3.0
    sway_w_tilt_rate: float = 3.0
    w_acceleration: float = 1e-3
    w_yaw_angle: float = 0.3
    w_yaw_rate: float = 0.01
    w_yaw_acc: float = 1e-3
    yaw_reference_tau_s: float = 0.3

    def check(self) -> None:
        problems = []
        for name, lo, hi in (
            ("rate_hz", 10.0, 1000.0),
            ("reference_tau_s", 0.01, 100.0),
            ("yaw_reference_tau_s", 0.01, 100.0),
            ("box_share", 0.01, 0.99),
            ("tilt_box_share", 0.01, 0.99),
            ("yaw_box_share", 0.01, 0.99),
            ("brake_mps2", 0.01, 100.0),
            ("acc_max_mps2", 0.01, 100.0),
            ("jerk_max_mps3", 0.1, 1e5),
            ("yaw_brake_dps2", 0.01, 1000.0),
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                problems.append(f"mpc {name} = {v!r}: out of range, allowed [{lo:g}, {hi:g}]")
        for name in self.__dataclass_fields__:
            if name.startswith("w_"):
                v = getattr(self, name)
                if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v <= 1e6):
                    problems.append(f"mpc {name} = {v!r}: out of range, allowed [0, 1e+06]")
        if problems:
            raise ParameterError(problems)


def dare(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, N: np.ndarray | None = None) -> np.ndarray:
    """P of the discrete algebraic Riccati equation for the cost x'Qx + u'Ru + 2x'Nu
    (structured doubling: quadratic convergence, numpy only)."""
    Ri = np.linalg.inv(R)
    if N is not None:
        A = A - B @ Ri @ N.T
        Q = Q - N @ Ri @ N.T
    n = A.shape[0]
    Ak, G, H = A.copy(), B @ Ri @ B.T, Q.copy()
    eye = np.eye(n)
    for _ in range(100):
        W = eye + G @ H
        WA = np.linalg.solve(W, Ak)
        WG = np.linalg.solve(W, G)
        H1 = H + Ak.T @ H @ WA
        G = G + Ak @ WG @ Ak.T
        Ak = Ak @ WA
        done = np.max(np.abs(H1 - H)) <= 1e-13 * max(1.0, float(np.max(np.abs(H1))))
        H = 0.5 * (H1 + H1.T)
        if done:
            return H
    raise ParameterError(["mpc: the Riccati equation did not converge (weights give an unstabilisable plant)"])


def lqr(A, B, Q, R, N=None) -> np.ndarray:
    """Gain K of ``u = -K x`` minimising sum x'Qx + u'Ru + 2x'Nu over an infinite horizon."""
    P = dare(A, B, Q, R, N)
    M = B.T @ P @ A + (N.T if N is not None else 0.0)
    return np.linalg.solve(R + B.T @ P @ B, M)


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of x' = A x + B u."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * dt
    M[:n, n:] = B * dt
    E = expm(M)
    return E[:n, :n], E[:n, n:]


@dataclass
class Group:
    """One channel group: discrete plant, gain and where its states come from."""

    name: str
    Ad: np.ndarray
    Bd: np.ndarray
    K: np.ndarray
    meta: dict = field(default_factory=dict)


def _cost(rows: list[tuple[np.ndarray, np.ndarray, float]], dt: float):
    """Q, R, N of the cost rows (z = c'x + d'u, weight w): sum w z^2 dt."""
    n, m = rows[0][0].size, rows[0][1].size
    Q, R, N = np.zeros((n, n)), np.zeros((m, m)), np.zeros((n, m))
    for c, d, w in rows:
        Q += w * dt * np.outer(c, c)
        R += w * dt * np.outer(d, d)
        N += w * dt * np.outer(c, d)
    return Q, R, N


def translational_group(
    name: str,
    tilt_sign: float,
    g: float,
    oto,
    thr: float,
    box: float,
    tilt_max: float,
    rate_max: float,
    st: MpcSettings,
    dt: float,
    w_position: float,
    w_tilt_rate: float,
) -> Group:
    """States [p, v, tilt, d0, d1, f_car, w_car], inputs [a, tilt rate]; platform force
    a + tilt_sign g tilt (pitch: -, roll: +); d the otolith states of platform minus car.
    ``tilt_sign = 0`` is heave: no tilt (its states stay zero)."""
    n, m = 7, 2
    A = np.zeros((n, n))
    B = np.zeros((n, m))
    A[0, 1] = 1.0
    B[1, 0] = 1.0
    B[2, 1] = 1.0
    A[3:5, 3:5] = oto.A
    bo = oto.B.reshape(-1)
    # d' = A_o d + b_o (a + s g tilt - f_car)
    B[3:5, 0] = bo
    A[3:5, 2] = bo * tilt_sign * g
    A[3:5, 5] = -bo
    A[5, 5] = -1.0 / st.reference_tau_s
    A[6, 6] = -1.0 / st.reference_tau_s
    e = np.zeros(n)
    e[3:5] = oto.C[0]
    z = np.zeros(m)
    unit = np.eye(n)
    rows = [
        (e / thr, z, st.w_perceived),
        (unit[0] / box, z, w_position),
        (unit[1] / box, z, st.w_velocity),
        (np.zeros(n), np.array([1.0, 0.0]) / g, st.w_acceleration),
    ]
    if tilt_sign != 0.0:
        rows += [
            (unit[2] / tilt_max, z, st.w_tilt),
            (-unit[6] / rate_max, np.array([0.0, 1.0]) / rate_max, w_tilt_rate),
        ]
    else:
        rows += [(unit[2], np.array([0.0, 1.0]), 1.0)]
    Ad, Bd = zoh(A, B, dt)
    Q, R, N = _cost(rows, dt)
    return Group(name, Ad, Bd, lqr(Ad, Bd, Q, R, N))


def yaw_group(scc, thr: float, box: float, st: MpcSettings, dt: float) -> Group:
    """States [psi, r, d0, d1, d2, r_car], input yaw acceleration; d the canal states of
    platform minus car."""
    n = 6
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    A[0, 1] = 1.0
    B[1, 0] = 1.0
    A[2:5, 2:5] = scc.A
    bc = scc.B.reshape(-1)
    A[2:5, 1] = bc
    A[2:5, 5] = -bc
    A[5, 5] = -1.0 / st.yaw_reference_tau_s
    e = np.zeros(n)
    e[2:5] = scc.C[0]
    z = np.zeros(1)
    unit = np.eye(n)
    rows = [
        (e / thr, z, st.w_perceived),
        (unit[0] / box, z, st.w_yaw_angle),
        (unit[1] / box, z, st.w_yaw_rate),
        (np.zeros(n), np.ones(1) / box, st.w_yaw_acc),
    ]
    Ad, Bd = zoh(A, B, dt)
    Q, R, N = _cost(rows, dt)
    return Group("yaw", Ad, Bd, lqr(Ad, Bd, Q, R, N))


def safe_acceleration(p: float, v: float, a: float, box: float, brake: float, T: float) -> float:
    """``a``, or the acceleration nearest to it, that leaves the state after a hold of T
    able to stop inside [-box, box] braking at ``brake`` in holds of T: its stopping point
    p1 + v1 |v1| / (2 brake) + v1 T / 2 (the braking curve in held steps) rises with a,
    so a bisection finds the boundary."""

    def stop(x: float) -> float:
        v1 = v + x * T
        return p + v * T + 0.5 * x * T * T + v1 * abs(v1) / (2.0 * brake) + 0.5 * v1 * T

    s = stop(a)
    if -box <= s <= box:
        return a
    edge = box if s > box else -box
    lo, hi = (a - 4.0 * brake - 2.0 * abs(a), a) if s > box else (a, a + 4.0 * brake + 2.0 * abs(a))
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if (stop(mid) > edge) == (s > box):
            if s > box:
                hi = mid
            else:
                lo = mid
        elif s > box:
            lo = mid
        else:
            hi = mid
    return lo if s > box else hi


def dof_boxes(platform, share: float) -> np.ndarray:
    """Per degree of freedom (x, y, z, roll, pitch, yaw) the excursion alone that uses
    ``share`` of the stroke (bisection on the exact inverse kinematics)."""
    geo = platform.geometry()
    R, legs, zero = np.empty((3, 3)), np.empty(6), np.zeros(6)
    out = np.empty(6)
    for j in range(6):
        lo, hi = 0.0, 2.0 if j < 3 else 1.5
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            var = np.zeros(6)
            var[j] = mid
            leg_lengths(geo, zero, var, 1.0, R, legs)
            up = stroke_used(geo, legs)
            var[j] = -mid
            leg_lengths(geo, zero, var, 1.0, R, legs)
            if max(up, stroke_used(geo, legs)) <= share:
                lo = mid
            else:
                hi = mid
        out[j] = lo
    return out


BOX_NAMES = ("x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad")


class MpcCue:
    """The optimal cue of one drive; the same interface as ``Cue`` (``step``, ``run``,
    ``reset``) and the same table columns, so the summary and figures apply."""

    cueing = "mpc"

    def __init__(
        self,
        dt: float,
        platform=None,
        head_position_m=E90_HEAD_POSITION_M,
        gravity_mps2: float = 9.81,
        settings: CueSettings | None = None,
        mpc: MpcSettings | None = None,
        timing: bool = False,
    ):
        self.classical = Cue(dt, platform, head_position_m, gravity_mps2, settings)
        cl = self.classical
        self.platform, self.washout, self.settings, self.dt = cl.platform, cl.washout, cl.settings, cl.dt
        self.limits = cl.limits
        self.mpc = mpc or MpcSettings()
        self.mpc.check()
        self.every = max(1, int(round(1.0 / (self.mpc.rate_hz * self.dt))))
        self.dt_mpc = self.every * self.dt
        per = self.settings.perception
        g = gravity_mps2
        thr = per.thresholds_si()
        w = self.washout
        self.boxes = dof_boxes(self.platform, self.mpc.box_share)
        tilt_boxes = dof_boxes(self.platform, self.mpc.tilt_box_share)[3:5]
        self.boxes[3:5] = np.minimum(tilt_boxes, w.tilt_angle_limit_deg * DEG)
        self.boxes[5] = dof_boxes(self.platform, self.mpc.yaw_box_share)[5]
        tilt_max = max(w.tilt_angle_limit_deg * DEG, 1e-3)  # the cost's scale; a rig without tilt keeps it at 0
        rate_max = max(w.tilt_rate_limit_dps * DEG, 1e-6)
        oto = otolith(per.otolith_gain, per.otolith_tau_a_s, per.otolith_tau_l_s, per.otolith_tau_s_s)
        scc = canal(per.canal_tau_a_s, per.canal_tau_l_s, per.canal_tau_s_s)
        st, dtm = self.mpc, self.dt_mpc
        self.groups = [
            translational_group(
                "surge", -1.0, g, oto, thr[0], self.boxes[0], tilt_max, rate_max, st, dtm, st.w_position, st.w_tilt_rate
            ),
            translational_group(
                "sway",
                1.0,
                g,
                oto,
                thr[1],
                self.boxes[1],
                tilt_max,
                rate_max,
                st,
                dtm,
                st.sway_w_position,
                st.sway_w_tilt_rate,
            ),
            translational_group(
                "heave", 0.0, g, oto, thr[2], self.boxes[2], tilt_max, rate_max, st, dtm, st.w_position, st.w_tilt_rate
            ),
            yaw_group(scc, thr[5], self.boxes[5], st, dtm),
        ]
        self.timing = timing
        self.solve_times: list[float] = []
        self.fallbacks = 0
        self.limited_rows = 0
        self.s = np.zeros(S_N)
        self.out = np.zeros(N_CUE)
        self._tilt_limit = w.tilt_angle_limit_deg * DEG
        self._f, self._rest, self._fixed, self._pose = np.empty(3), np.zeros(6), np.zeros(6), np.zeros(6)
        self._R, self._legs = np.empty((3, 3)), np.empty(6)
        self._reset_platform()

    def _reset_platform(self) -> None:
        """The platform at neutral and at rest (Python floats: a step is a few dozen scalar operations)."""
        self.pos = [0.0, 0.0, 0.0]
        self.vel = [0.0, 0.0, 0.0]
        self.acc = [0.0, 0.0, 0.0]
        self.tilt = [0.0, 0.0]  # roll, pitch
        self.tilt_rate = [0.0, 0.0]
        self.yaw = [0.0, 0.0]  # angle, rate
        self.yaw_acc = 0.0
        self.k = 0

    def reset(self, smooth: bool = True) -> None:
        """Start again from the next row, as ``Cue.reset``: with ``smooth`` the last pose goes
        back to neutral over the hold (its own state, faded by the classical cue's rules) while
        the controller starts again from neutral at rest."""
        self.classical.reset(smooth)
        self.classical.restart_state(self.s, smooth)
        self._reset_platform()

    def fade_out(self) -> None:
        """As ``Cue.fade_out``: back to neutral over the hold, the car no longer followed."""
        self.classical.fade_out()
        self.classical.fade_state(self.s)

    def _perception_error(self, i_car: int, i_plat: int, n: int, u_car: float, G: np.ndarray) -> np.ndarray:
        """States of filter i_plat minus i_car (before this row's update); at the first
        row the car's filter is in the steady state of its first input, the platform's at 0."""
        if self.s[S_STARTED] == 0.0:
            return -G[i_car, :n] * u_car
        s = self.s
        return s[3 * i_plat : 3 * i_plat + n] - s[3 * i_car : 3 * i_car + n]

    def _solve(self, f: np.ndarray, row: np.ndarray) -> bool:
        """New held inputs from the state feedback; False if they are not finite."""
        t0 = time.perf_counter() if self.timing else 0.0
        G = self.classical.G
        c = self.classical.c
        rates = row[_P : _P + 3] * DEG
        u_surge = self._group_input(0, 0, 1, f[0], rates[1], G)
        u_sway = self._group_input(1, 1, 0, f[1], rates[0], G)
        u_heave = self._group_input(2, 2, None, f[2] - c[C_G], 0.0, G)
        dscc = self._perception_error(F_SCC_CAR + 2, F_SCC_PLAT + 2, 3, rates[2], G)
        X = np.array([self.yaw[0], self.yaw[1], *dscc, rates[2]])
        u_yaw = -(self.groups[3].K @ X)
        new_acc = [float(u_surge[0]), float(u_sway[0]), float(u_heave[0])]
        new_rate = [float(u_sway[1]), float(u_surge[1])]
        ok = math.isfinite(sum(new_acc) + sum(new_rate) + float(u_yaw[0]))
        if ok:
            T, st, b = self.dt_mpc, self.mpc, self.boxes
            amax_t, dmax = st.acc_max_mps2, st.jerk_max_mps3 * T
            for i in range(3):
                a = min(max(new_acc[i], self.acc[i] - dmax), self.acc[i] + dmax)
                a = min(max(a, -amax_t), amax_t)
                new_acc[i] = safe_acceleration(self.pos[i], self.vel[i], a, b[i], st.brake_mps2, T)
            self.acc = new_acc
            amax = c[C_TILT_ACC]
            rmax = c[C_TILT_RATE]
            for i in range(2):
                want = min(max(new_rate[i], self.tilt_rate[i] - amax * T), self.tilt_rate[i] + amax * T)
                want = min(max(want, -rmax), rmax)
                wish = (want - self.tilt_rate[i]) / T
                a = safe_acceleration(self.tilt[i], self.tilt_rate[i], wish, b[3 + i], amax, T)
                self.tilt_rate[i] = min(max(self.tilt_rate[i] + a * T, -rmax), rmax)
            ya = st.yaw_brake_dps2 * DEG
            self.yaw_acc = safe_acceleration(self.yaw[0], self.yaw[1], float(u_yaw[0]), b[5], ya, T)
        if self.timing:
            self.solve_times.append(time.perf_counter() - t0)
        return ok

    def _group_input(self, gi: int, axis: int, tilt_ix: int | None, f_car: float, w_car: float, G) -> np.ndarray:
        d = self._perception_error(F_OTO_CAR + axis, F_OTO_PLAT + axis, 2, f_car, G)
        tilt = self.tilt[tilt_ix] if tilt_ix is not None else 0.0
        X = np.array([self.pos[axis], self.vel[axis], tilt, d[0], d[1], f_car, w_car])
        return -(self.groups[gi].K @ X)

    def _advance(self) -> None:
        """The platform's states one cue step on, inputs held; the tilt stays inside its limit."""
        dt = self.dt
        for i in range(3):
            self.pos[i] += self.vel[i] * dt + 0.5 * self.acc[i] * dt * dt
            self.vel[i] += self.acc[i] * dt
        lim = self._tilt_limit
        for i in range(2):
            new = min(max(self.tilt[i] + self.tilt_rate[i] * dt, -lim), lim)
            if new != self.tilt[i] + self.tilt_rate[i] * dt:
                self.tilt_rate[i] = (new - self.tilt[i]) / dt
            self.tilt[i] = new
        self.yaw[0] += self.yaw[1] * dt + 0.5 * self.yaw_acc * dt * dt
        self.yaw[1] += self.yaw_acc * dt

    # The two methods below are the only users of cue.py's compiled step parts: they
    # mirror steps 1 and 3-4 of ``cue_step`` (the car's force at the head; the pose through
    # the hold and the stroke limiter to legs, platform motion and perception), so both
    # cueings give the same columns.

    def _car_force(self, row: np.ndarray) -> np.ndarray:
        """Step 1 of ``cue_step``: the specific force at the driver's head, car frame."""
        head_specific_force(self.classical.c, self.s, row, self.s[S_STARTED] != 0.0, self._f)
        return self._f

    def _cue_row(self, row: np.ndarray, f: np.ndarray) -> float:
        """Steps 3-4 of ``cue_step`` for this cue's pose (tilt kept, the rest plus the pose a
        reset or fade-out holds through the stroke limiter; after ``fade_out`` only the held
        pose): legs, platform motion, perception into ``out``; the limiter's factor."""
        cl, s, out = self.classical, self.s, self.out
        c = cl.c
        started = s[S_STARTED] != 0.0
        rest, fixed, R, legs, pose = self._rest, self._fixed, self._R, self._legs, self._pose
        stopped = s[S_STOPPED] != 0.0
        rest[:] = 0.0
        fixed[:] = 0.0
        if not stopped:
            rest[0], rest[1], rest[2] = self.pos
            rest[5] = self.yaw[0]
            fixed[3], fixed[4] = self.tilt
        hold_pose(c, s, rest)
        if stopped:
            scale = limit_pose_from(cl.geo, s[S_HOLD_KNEE], fixed, rest, R, legs)
        else:
            scale = limit_pose(cl.geo, fixed, rest, R, legs)
        pose[:] = rest
        if scale != 1.0:
            pose *= scale
        pose += fixed
        out[0] = row[_T]
        out[1:4] = pose[:3]
        out[4:7] = pose[3:]
        out[4:7] *= RAD_TO_DEG
        out[7:13] = legs
        out[O_CAR_F : O_CAR_F + 3] = f
        out[O_PERC_CAR_W : O_PERC_CAR_W + 3] = row[_P : _P + 3]
        out[O_PERC_CAR_W : O_PERC_CAR_W + 3] *= DEG
        out[O_TILT] = fixed[3] * RAD_TO_DEG
        out[O_TILT + 1] = fixed[4] * RAD_TO_DEG
        out[O_STROKE] = stroke_used(cl.geo, legs)
        platform_motion(c, cl.geo, s, pose, R, started, out)
        perceive(c, cl.Ad, cl.Bd, cl.Cd, cl.Dd, cl.G, s, started, out)
        out[O_SCALE] = scale
        s[S_CAR_ROLL] += row[_P] * DEG * c[C_DT]
        s[S_CAR_PITCH] += row[_P + 1] * DEG * c[C_DT]
        s[S_STARTED] = 1.0
        return scale

    def step(self, row: np.ndarray) -> np.ndarray:
        """The cue row for one output row (edge units); the returned array is reused."""
        classic = self.classical.step(row)
        f = self._car_force(row)
        ok = True
        if self.k % self.every == 0:
            ok = self._solve(f, row)
        self.k += 1
        if self._cue_row(row, f) != 1.0:
            self.limited_rows += 1
        self._advance()
        out = self.out
        inside = out[O_STROKE] < 1.0
        if not (ok and inside and math.isfinite(float(out.sum()))):
            self.fallbacks += 1
            out[:] = classic
        return out

    def summary(self) -> dict:
        """The optimal cueing's settings and counts for ``<name>_cue.json``."""
        return {
            "mpc": {
                **asdict(self.mpc),
                "update_every_rows": self.every,
                "boxes": dict(zip(BOX_NAMES, map(float, self.boxes), strict=True)),
                "fallbacks": self.fallbacks,
            }
        }

    def run(self, rows: np.ndarray, after_reset: bool = False) -> np.ndarray:
        """Cue rows for consecutive output rows (rows checked first), from a fresh state, or
        with ``after_reset`` from ``reset()`` of the cue so far (as ``Cue.run``)."""
        return run_rows(self, rows, after_reset)

    def fill_rows(self, rows: np.ndarray, table: np.ndarray) -> None:
        """``table[k]`` = the cue row of ``rows[k]``, one ``step`` each (the QP is solved in Python)."""
        for k in range(rows.shape[0]):
            table[k] = self.step(rows[k])


__all__ = ["MpcCue", "MpcSettings", "dare", "lqr", "C_THR"]
