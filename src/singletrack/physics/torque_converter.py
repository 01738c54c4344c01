"""Torque converter: impeller (pump) and turbine torques from the two speeds, the K-factor model.

The capacity of a converter is stated by its K-factor K = omega_p / sqrt(T_p) (SAE J643; the
quadratic form of Kotwicki, SAE 820393, "Dynamic models for torque converter equipped
vehicles", 1982, with its cross terms dropped). With the speed ratio SR = omega_t / omega_p:

- converter range, SR <= SR_c: T_p = (omega_p / K_s)^2 and T_t = TR(SR) T_p, the torque ratio
  falling linearly from the stall torque ratio TR_s at SR = 0 to 1 at the coupling point SR_c;
- coupling range, SR_c < SR <= 1: T_t = T_p = (omega_p^2 - omega_t^2) / (K_s^2 (1 - SR_c^2)),
  Kotwicki's coupling-range form, equal to the converter range's torque at SR_c and 0 at SR = 1;
- overrun, SR > 1 (the wheels drive the engine): T_t = T_p = -(omega_t^2 - omega_p^2) / K_o^2.

docs/model.md "Torque converter". Speeds in rad/s, torques in N m, K in rad/s per sqrt(N m).
"""

from .._jit import jit


@jit
def coupling_coefficient(k_stall, sr_coupling):
    """c [N m s^2] of the coupling range T = c (omega_p^2 - omega_t^2)."""
    return 1.0 / (k_stall * k_stall * (1.0 - sr_coupling * sr_coupling))


@jit
def torque_ratio(sr, tr_stall, sr_coupling):
    """TR(SR) = T_t / T_p: TR_s at stall (SR <= 0), falling linearly to 1 at SR_c, 1 above."""
    if sr >= sr_coupling:
        return 1.0
    if sr <= 0.0:
        return tr_stall
    return tr_stall - (tr_stall - 1.0) * sr / sr_coupling


@jit
def torques(omega_p, omega_t, k_stall, tr_stall, sr_coupling, k_overrun):
    """(T_p, T_t, dT_p/domega_p) [N m, N m, N m s] at impeller speed ``omega_p`` >= 0 and
    turbine speed ``omega_t``: what the converter takes from the engine, gives the gearbox
    input, and how fast the first grows with the engine speed (the semi-implicit step)."""
    if omega_t > omega_p:
        c_o = 1.0 / (k_overrun * k_overrun)
        t = -c_o * (omega_t * omega_t - omega_p * omega_p)
        return t, t, 2.0 * c_o * omega_p
    if omega_t >= sr_coupling * omega_p:
        c = coupling_coefficient(k_stall, sr_coupling)
        t = c * (omega_p * omega_p - omega_t * omega_t)
        return t, t, 2.0 * c * omega_p
    t_p = omega_p * omega_p / (k_stall * k_stall)
    sr = omega_t / omega_p if omega_p > 0.0 else 0.0
    tr = torque_ratio(sr, tr_stall, sr_coupling)
    # TR depends on omega_p through SR: d(TR T_p)/domega_p is not needed, only dT_p/domega_p
    return t_p, tr * t_p, 2.0 * omega_p / (k_stall * k_stall)


@jit
def turbine_damping(omega_p, omega_t, k_stall, tr_stall, sr_coupling, k_overrun):
    """-dT_t/domega_t [N m s] >= 0: how fast the turbine torque falls as the turbine speeds up,
    which the wheels' step takes implicitly (a stiff coupling in a low gear at 10 ms)."""
    if omega_t > omega_p:
        return 2.0 * omega_t / (k_overrun * k_overrun)
    if omega_t >= sr_coupling * omega_p:
        return 2.0 * omega_t * coupling_coefficient(k_stall, sr_coupling)
    if omega_t <= 0.0:
        return 0.0
    return (tr_stall - 1.0) * omega_p / (sr_coupling * k_stall * k_stall)


@jit
def impeller_speed_step(omega_p, t_engine, t_p, dtp_domega, inertia, dt):
    """Engine (impeller) speed after the step [rad/s], semi-implicit in the converter's load:
    J (omega' - omega) / dt = T_e - (T_p + dT_p/domega_p (omega' - omega)), not below 0."""
    w = omega_p + dt * (t_engine - t_p) / (inertia + dt * dtp_domega)
    return w if w > 0.0 else 0.0


@jit
def max_efficiency(tr_stall, sr_coupling):
    """Highest TR(SR) SR over the converter range: above 1 the converter would make power."""
    sr_star = tr_stall * sr_coupling / (2.0 * (tr_stall - 1.0)) if tr_stall > 1.0 else sr_coupling
    if sr_star > sr_coupling:
        sr_star = sr_coupling
    return torque_ratio(sr_star, tr_stall, sr_coupling) * sr_star
