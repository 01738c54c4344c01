"""A compiled peer for the speed table: CommonRoad's single-track drift model (STD).

Written here from the model's published equations (Althoff et al., *CommonRoad: Vehicle
Models*, the ``vehicle_dynamics_std`` model: single track with front and rear wheel
speeds, Magic Formula pure and combined slip per axle, blended with the kinematic single
track below 0.2 m/s), with the E90's mass, geometry and the same sedan tyre
coefficients, so that it has the physics class of singletrack's wheel model. It is a
timing reference only: the right-hand side is evaluated four times per step by classic
RK4 at 1 ms, compiled with numba (``rhs``) and as plain Python (``rhs.py_func``); and once
per step by explicit Euler, compiled.

    python benchmarks/commonroad_std.py       # ns per 1 ms step, compiled and plain
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

# parameter vector layout
M, IZ, LF, LR, HS, RW, IW, TSB, TSE = range(9)
PCX1, PDX1, PEX1, PKX1, PHX1, PVX1 = range(9, 15)
PCY1, PDY1, PEY1, PKY1 = range(15, 19)
RBX1, RBX2, RCX1, REX1, RHX1 = range(19, 24)
RBY1, RBY2, RBY3, RCY1, REY1, RHY1, RVY1, RVY4, RVY5, RVY6 = range(24, 34)
NP = 34
G = 9.81


def parameters() -> np.ndarray:
    """E90 body and the sedan tyre (the coefficients of the package's reference tyre)."""
    from singletrack.params import load_vehicle

    veh = load_vehicle("bmw_e90_320i")
    v = veh.values
    t = veh.tyre_model.front
    p = np.zeros(NP)
    p[M] = v["body.mass_kg"]
    p[IZ] = v["body.yaw_inertia_kgm2"]
    p[LF] = v["body.cg_to_front_axle_m"]
    p[LR] = v["body.wheelbase_m"] - p[LF]
    p[HS] = v["body.cg_height_m"]
    p[RW] = v["wheels.dynamic_radius_m"]
    p[IW] = 2.0 * v["wheels.inertia_each_kgm2"]
    p[TSB] = 0.76  # brake torque share on the front axle
    p[TSE] = 0.0  # rear-wheel drive
    for i, name in zip(range(PCX1, PVX1 + 1), ("PCX1", "PDX1", "PEX1", "PKX1", "PHX1", "PVX1"), strict=True):
        p[i] = t[name]
    for i, name in zip(range(PCY1, PKY1 + 1), ("PCY1", "PDY1", "PEY1", "PKY1"), strict=True):
        p[i] = t[name]  # PKY1 < 0 (ISO), as the peer reads it
    for i, name in zip(range(RBX1, RHX1 + 1), ("RBX1", "RBX2", "RCX1", "REX1", "RHX1"), strict=True):
        p[i] = t[name]
    names = ("RBY1", "RBY2", "RBY3", "RCY1", "REY1", "RHY1", "RVY1", "RVY4", "RVY5", "RVY6")
    for i, name in zip(range(RBY1, RVY6 + 1), names, strict=True):
        p[i] = t[name]
    return p


@numba.njit(cache=False)
def _mf(b, c, d, e, x):
    bx = b * x
    return d * math.sin(c * math.atan(bx - e * (bx - math.atan(bx))))


@numba.njit(cache=False)
def _mf_cos(b, c, e, x):
    bx = b * x
    return math.cos(c * math.atan(bx - e * (bx - math.atan(bx))))


@numba.njit(cache=False)
def _axle(p, s, alpha, fz):
    """Combined-slip (F_x, F_y) of one axle: pure slip then the cosine weights."""
    k = -s
    dx = p[PDX1] * fz
    fx0 = _mf(fz * p[PKX1] / (p[PCX1] * dx), p[PCX1], dx, p[PEX1], k + p[PHX1]) + fz * p[PVX1]
    dy = p[PDY1] * fz
    fy0 = _mf(fz * p[PKY1] / (p[PCY1] * dy), p[PCY1], dy, p[PEY1], alpha)
    bxa = p[RBX1] * math.cos(math.atan(p[RBX2] * k))
    fx = fx0 * _mf_cos(bxa, p[RCX1], p[REX1], alpha + p[RHX1]) / _mf_cos(bxa, p[RCX1], p[REX1], p[RHX1])
    byk = p[RBY1] * math.cos(math.atan(p[RBY2] * (alpha - p[RBY3])))
    dvy = p[PDY1] * fz * p[RVY1] * math.cos(math.atan(p[RVY4] * alpha))
    fy = fy0 * _mf_cos(byk, p[RCY1], p[REY1], k + p[RHY1]) / _mf_cos(byk, p[RCY1], p[REY1], p[RHY1])
    return fx, fy + dvy * math.sin(p[RVY5] * math.atan(p[RVY6] * k))


@numba.njit(cache=False)
def rhs(x, steer_rate, accel, p, f):
    """State x = (X, Y, delta, v, psi, r, beta, omega_f, omega_r); inputs steering rate and
    acceleration; f gets dx/dt."""
    lf = p[LF]
    lr = p[LR]
    lwb = lf + lr
    m = p[M]
    v_s, v_b = 0.2, 0.05
    v_min = 0.5 * v_s
    d, v, r, beta = x[2], x[3], x[5], x[6]
    if v > v_min:
        alpha_f = math.atan((v * math.sin(beta) + r * lf) / (v * math.cos(beta))) - d
        alpha_r = math.atan((v * math.sin(beta) - r * lr) / (v * math.cos(beta)))
    else:
        alpha_f = 0.0
        alpha_r = 0.0
    fzf = m * (-accel * p[HS] + G * lr) / lwb
    fzr = m * (accel * p[HS] + G * lf) / lwb
    uwf = max(0.0, v * math.cos(beta) * math.cos(d) + (v * math.sin(beta) + lf * r) * math.sin(d))
    uwr = max(0.0, v * math.cos(beta))
    sf = 1.0 - p[RW] * x[7] / max(uwf, v_min)
    sr = 1.0 - p[RW] * x[8] / max(uwr, v_min)
    fxf, fyf = _axle(p, sf, alpha_f, fzf)
    fxr, fyr = _axle(p, sr, alpha_r, fzr)
    tb = m * p[RW] * accel if accel < 0.0 else 0.0
    te = m * p[RW] * accel if accel > 0.0 else 0.0
    dv = (-fyf * math.sin(d - beta) + fyr * math.sin(beta) + fxr * math.cos(beta) + fxf * math.cos(d - beta)) / m
    ddpsi = (fyf * math.cos(d) * lf - fyr * lr + fxf * math.sin(d) * lf) / p[IZ]
    if v > v_min:
        lat = fyf * math.cos(d - beta) + fyr * math.cos(beta) - fxr * math.sin(beta) + fxf * math.sin(d - beta)
        dbeta = -r + lat / (m * v)
    else:
        dbeta = 0.0
    dwf = (-p[RW] * fxf + p[TSB] * tb + p[TSE] * te) / p[IW] if x[7] >= 0.0 else 0.0
    dwr = (-p[RW] * fxr + (1.0 - p[TSB]) * tb + (1.0 - p[TSE]) * te) / p[IW] if x[8] >= 0.0 else 0.0
    # kinematic single track for the blend at walking pace
    tan_d = math.tan(d)
    dbeta_ks = lr * steer_rate / (lwb * math.cos(d) ** 2 * (1.0 + (tan_d**2 * lr / lwb) ** 2))
    ddpsi_ks = (
        accel * math.cos(beta) * tan_d
        - v * math.sin(beta) * dbeta_ks * tan_d
        + v * math.cos(beta) * steer_rate / math.cos(d) ** 2
    ) / lwb
    w = 0.5 * (math.tanh((v - v_s) / v_b) + 1.0)
    psi_ks = v * math.cos(beta) * tan_d / lwb
    f[0] = v * math.cos(beta + x[4])
    f[1] = v * math.sin(beta + x[4])
    f[2] = steer_rate
    f[3] = w * dv + (1.0 - w) * accel
    f[4] = w * r + (1.0 - w) * psi_ks
    f[5] = w * ddpsi + (1.0 - w) * ddpsi_ks
    f[6] = w * dbeta + (1.0 - w) * dbeta_ks
    f[7] = w * dwf + (1.0 - w) * (uwf / p[RW] - x[7]) / 0.02
    f[8] = w * dwr + (1.0 - w) * (uwr / p[RW] - x[8]) / 0.02


def _inputs(t):
    """A test1-like drive: accelerate, roll out, steer, brake (acceleration, steering rate)."""
    if t < 10.0:
        accel = 0.0
    elif t < 20.0:
        accel = 2.0
    elif t < 60.0:
        accel = -0.2
    else:
        accel = -3.0 if t < 62.5 else 0.0
    steer_rate = 0.035 if 30.0 < t < 31.0 else 0.0
    return steer_rate, accel


def make_run(fn):
    """RK4 at dt over the drive, the right-hand side ``fn`` (compiled or plain)."""

    def run(x, p, dt, n, u_table):
        k1 = np.empty(9)
        k2 = np.empty(9)
        k3 = np.empty(9)
        k4 = np.empty(9)
        xt = np.empty(9)
        for i in range(n):
            sr = u_table[i, 0]
            ac = u_table[i, 1]
            fn(x, sr, ac, p, k1)
            for j in range(9):
                xt[j] = x[j] + 0.5 * dt * k1[j]
            fn(xt, sr, ac, p, k2)
            for j in range(9):
                xt[j] = x[j] + 0.5 * dt * k2[j]
            fn(xt, sr, ac, p, k3)
            for j in range(9):
                xt[j] = x[j] + dt * k3[j]
            fn(xt, sr, ac, p, k4)
            for j in range(9):
                x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            x[7] = max(x[7], 0.0)
            x[8] = max(x[8], 0.0)
        return x

    return run


def make_run_euler(fn):
    """Explicit Euler at dt over the drive: one right-hand side per step (the cheapest
    fixed-step scheme, the floor of what the peer can cost)."""

    def run(x, p, dt, n, u_table):
        k1 = np.empty(9)
        for i in range(n):
            fn(x, u_table[i, 0], u_table[i, 1], p, k1)
            for j in range(9):
                x[j] += dt * k1[j]
            x[7] = max(x[7], 0.0)
            x[8] = max(x[8], 0.0)
        return x

    return run


run_compiled = numba.njit(cache=False)(make_run(rhs))
run_euler_compiled = numba.njit(cache=False)(make_run_euler(rhs))
run_plain = make_run(rhs.py_func)


def bench(duration_s: float = 100.0, plain_s: float = 5.0, dt: float = 0.001) -> tuple[float, float]:
    """(ns per 1 ms step compiled, ns per step plain Python) of the STD peer under RK4."""
    p = parameters()
    n = int(round(duration_s / dt))
    u_table = np.array([_inputs(i * dt) for i in range(n)])
    x0 = np.zeros(9)
    run_compiled(x0.copy(), p, dt, 10, u_table)
    best = math.inf
    for _ in range(3):
        t = time.process_time()
        run_compiled(x0.copy(), p, dt, n, u_table)
        best = min(best, time.process_time() - t)
    n_plain = int(round(plain_s / dt))
    t = time.process_time()
    run_plain(x0.copy(), p, dt, n_plain, u_table)
    plain = time.process_time() - t
    return best / n * 1e9, plain / n_plain * 1e9


def bench_euler(duration_s: float = 100.0, dt: float = 0.001) -> float:
    """ns per 1 ms step of the compiled STD peer under explicit Euler (best of three, CPU time)."""
    p = parameters()
    n = int(round(duration_s / dt))
    u_table = np.array([_inputs(i * dt) for i in range(n)])
    x0 = np.zeros(9)
    run_euler_compiled(x0.copy(), p, dt, 10, u_table)
    best = math.inf
    for _ in range(3):
        t = time.process_time()
        run_euler_compiled(x0.copy(), p, dt, n, u_table)
        best = min(best, time.process_time() - t)
    return best / n * 1e9


if __name__ == "__main__":
    c, py = bench()
    e = bench_euler()
    print(
        f"CommonRoad STD (written here) at 1 ms: compiled RK4 {c:.0f} ns per step, compiled Euler {e:.0f} ns, "
        f"plain-Python RK4 {py / 1e3:.1f} us"
    )
