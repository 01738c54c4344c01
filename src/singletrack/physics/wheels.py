"""Wheel spin and transient longitudinal slip of one axle (docs/model.md, "Wheels").

One lumped wheel per axle: J omega' = T_drive + T_friction - F_x r, with the friction
torque T_friction (brakes and rolling resistance) opposing omega and holding the wheel
locked at omega = 0 while the net torque stays within its capacity, so it never does
positive work. Longitudinal slip is the relaxation-length state of Pacejka, *Tire and
Vehicle Dynamics* (2006), sec. 7.2 (eq. 7.8, 7.9):

    sigma dkappa'/dt + |v_cx| kappa' = omega r - v_cx          (kappa' > 0 driving)

with the low-speed damping of sec. 8.6 (and Bernard & Clover, SAE 950311): below v_low
the tyre force sees kappa_eff = kappa' + d (omega r - v_cx), d = k_low / C_kappa (1 +
cos(pi |v_cx| / v_low)) / 2, which damps the wheel-tyre spring at rest, and the carcass
damper d_c = k_cx / C_kappa in parallel with the carcass spring (``carcass_damping``):
sigma (1 + d_c |v_cx|) dkappa'/dt + |v_cx| kappa' = omega r - v_cx and kappa_eff =
(kappa' + (d + d_c)(omega r - v_cx)) / (1 + d_c |v_cx|), which damps the wheel on that
spring at any speed (models/axles.py passes sigma (1 + d_c |v|) and k / (1 + d_c |v|) here).

The wheel-slip loop is stiff (sqrt(C r^2 / (J sigma)) ~ 150 rad/s at rest, |v_cx|/sigma ~
200 1/s at 60 m/s), so it is advanced by backward Euler, linear in (omega, kappa') with the
tyre force F_x = k kappa_eff, k the secant stiffness F_x/kappa_eff of the previous step
(0 <= k <= C_kappa): unconditionally stable at any step.
"""

import math

from .._jit import jit
from ..records import WheelStep


@jit
def low_speed_damping(v_cx, v_low, d_max):
    """d [s/m] of the low-speed damping: d_max at rest, falling smoothly to 0 at v_low."""
    s = abs(v_cx)
    if s >= v_low:
        return 0.0
    return d_max * 0.5 * (1.0 + math.cos(math.pi * s / v_low))


@jit
def carcass_damping(inertia, r, sigma, c_kappa, zeta):
    """d_c = k_cx / C_kappa [s/m] of the carcass damper k_cx that gives the wheel's own mode on
    the tyre's carcass spring (C_kappa / sigma against J / r^2) the damping ratio ``zeta``."""
    return 2.0 * zeta * math.sqrt(inertia / (r * r * sigma * c_kappa))


@jit
def free_step(omega0, kappa0, v_cx, r, inertia, torque, k, d, sigma, dt):
    """Backward-Euler (omega, kappa') after ``dt`` under the fixed torque ``torque`` [N m]
    (drive plus friction) and the linear tyre force F_x = k (kappa' + d (omega r - v_cx))."""
    q = dt / sigma
    a = 1.0 + q * abs(v_cx)
    jd = inertia / dt
    lhs = jd + r * r * k * d + r * r * k * q / a
    rhs = jd * omega0 + torque + r * k * d * v_cx - r * k * (kappa0 - q * v_cx) / a
    omega1 = rhs / lhs
    return omega1, (kappa0 + q * (omega1 * r - v_cx)) / a


@jit
def locked_step(omega0, kappa0, v_cx, r, inertia, t_drive, k, d, sigma, dt):
    """kappa' of a wheel held at omega = 0 through the step and the friction torque [N m]
    that holding it needs."""
    q = dt / sigma
    kappa1 = (kappa0 - q * v_cx) / (1.0 + q * abs(v_cx))
    needed = -inertia * omega0 / dt - t_drive + r * k * (kappa1 - d * v_cx)
    return kappa1, needed


@jit
def wheel_step(omega0, kappa0, v_cx, r, inertia, t_drive, t_friction, k, d, sigma, dt):
    """The axle's spin omega [rad/s], transient slip kappa', whether it is held at 0 and the
    friction torque [N m] after ``dt``.

    ``t_friction`` >= 0 is the capacity of the brakes and rolling resistance. A turning
    wheel gets it against its spin; a wheel that would stop within the step, or stands,
    is held at 0 when the torque that needs is within the capacity, else it turns with
    the full friction against the way it moves."""
    if omega0 != 0.0:
        t_fr = -t_friction if omega0 > 0.0 else t_friction
        omega1, kappa1 = free_step(omega0, kappa0, v_cx, r, inertia, t_drive + t_fr, k, d, sigma, dt)
        if omega1 * omega0 > 0.0:
            return WheelStep(omega_radps=omega1, kappa=kappa1, locked=False, friction_nm=t_fr)
    kappa1, needed = locked_step(omega0, kappa0, v_cx, r, inertia, t_drive, k, d, sigma, dt)
    if abs(needed) <= t_friction:
        return WheelStep(omega_radps=0.0, kappa=kappa1, locked=True, friction_nm=needed)
    t_fr = t_friction if needed > 0.0 else -t_friction
    omega1, kappa1 = free_step(omega0, kappa0, v_cx, r, inertia, t_drive + t_fr, k, d, sigma, dt)
    return WheelStep(omega_radps=omega1, kappa=kappa1, locked=False, friction_nm=t_fr)


@jit
def secant_stiffness(fx, kappa_eff, c_kappa):
    """F_x / kappa_eff of the previous step, within [0, C_kappa] (C_kappa at zero slip)."""
    if abs(kappa_eff) < 1e-9:
        return c_kappa
    k = fx / kappa_eff
    if k < 0.0:
        return 0.0
    return k if k < c_kappa else c_kappa


@jit
def corrected_speed(omega0, omega1, locked, r, inertia, t_drive, t_fr, fx, dt):
    """Wheel speed after the step with the tyre's actual force ``fx`` (the linear solve
    only gave kappa'): a locked wheel stays at 0, and friction never drives it through 0."""
    if locked:
        return 0.0
    omega = omega0 + dt * (t_drive + t_fr - fx * r) / inertia
    if t_fr != 0.0 and omega * omega1 < 0.0:
        return 0.0
    return omega


@jit
def unwound_slip(kappa0, sigma_old, sigma_new, v_slip):
    """kappa' at the step's start: the stored one, or, while the patch slips against the
    carcass deflection (v_slip kappa' < 0: it unwinds), the one that keeps that deflection
    u = sigma kappa' across the change of the secant relaxation length. Unwinding is the
    carcass spring giving back what it stored, so it must follow u: through kappa' alone the
    force would climb the tyre curve's falling branch back to its peak and the spring would
    return more work than it took (``sigma_old`` <= 0: no record, kept as it is)."""
    if kappa0 * v_slip < 0.0 and sigma_old > 0.0:
        return kappa0 * sigma_old / sigma_new
    return kappa0


#: Least k / C_kappa the relaxation length is scaled by (a division guard: the slip cap
#: KAPPA_MAX of models/axles.py gives about 6e-5 on the default tyres).
SECANT_RATIO_MIN = 1e-7


@jit
def secant_relaxation_length(sigma, k, c_kappa):
    """sigma k / C_kappa [m]: the longitudinal relaxation length at the secant stiffness k.

    The carcass is a spring c_x = C_kappa / sigma whatever the slip, so its deflection
    u = F_x / c_x = sigma_eff kappa' with F_x = k kappa' gives sigma_eff = sigma k / C_kappa
    (Pacejka 2006, sec. 7.2.2): a sliding tyre, k << C_kappa, relaxes fast and works at the
    wheel's own slip, and the wheel-tyre spring C / sigma stays the same. The floor only
    keeps the division finite."""
    return sigma * max(k / c_kappa, SECANT_RATIO_MIN)


@jit
def relaxation_lag(f0, f_ss, v_eff, sigma, dt):
    """(force after ``dt``, force of the step) of the first-order lag of a tyre force on its
    relaxation length, sigma df/dt + v_eff f = v_eff f_ss, solved exactly for the step's
    steady-state force f_ss (docs/tyres.md "Transient forces"): a decay by
    exp(-v_eff dt / sigma), stable at any step.

    The step's force is the lag's exact mean over the step, its impulse; while the slip turns
    the force round (f0 and f_ss of opposite signs: the carcass unwinds) it is the end value,
    as backward Euler takes it, so the unwinding never gives back more than the carcass
    stored (the mean, extrapolating a slip that reverses within a long step, gave a spinning
    car energy at 50 ms steps). v_eff >= the patch-speed floor > 0, so the time constant
    sigma / v_eff is finite and nothing divides by zero at rest (a zero rate keeps f0)."""
    x = v_eff * dt / sigma
    if not x > 0.0:
        return f0, f0
    em = math.expm1(-x)
    gap = f0 - f_ss
    end = f_ss + gap * (1.0 + em)
    if f0 * f_ss < 0.0:
        return end, end
    return end, f_ss - gap * em / x
