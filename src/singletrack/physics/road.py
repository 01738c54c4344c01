"""Road heights to grade, bank and the CoG's vertical motion. docs/reference/inputs-outputs.md#inputs."""

import math

from .._jit import jit
from ..records import FilteredSignal


@jit
def grade_angle(z_fr, z_fl, z_rr, z_rl, wheelbase):
    """alpha_g = atan2(z_front - z_rear, L) [rad], positive uphill."""
    return math.atan2(0.5 * (z_fr + z_fl) - 0.5 * (z_rr + z_rl), wheelbase)


@jit
def bank_angle(z_fr, z_fl, z_rr, z_rl, track_front, track_rear):
    """phi = atan(mean((z_fl - z_fr)/T_f, (z_rl - z_rr)/T_r)) [rad], left side up positive."""
    return math.atan(0.5 * ((z_fl - z_fr) / track_front + (z_rl - z_rr) / track_rear))


@jit
def cg_height(z_fr, z_fl, z_rr, z_rl, a, b):
    """z_cg = (b z_front + a z_rear) / L [m]."""
    return (b * 0.5 * (z_fr + z_fl) + a * 0.5 * (z_rr + z_rl)) / (a + b)


@jit
def filter_time_constant(dt):
    """One-pole filter time constant [s] for the road derivatives: >= 10 dt."""
    return max(10.0 * dt, 0.1)


@jit
def filtered_derivatives(signal, filtered, d_filtered, tau, dt):
    """First and second derivative of a sampled signal through one-pole filters.

    Returns the rate d1, the acceleration d2 and the two filter states after the step; a
    piecewise-linear signal gives no spike, only a smooth step of the derivative.
    """
    d1 = (signal - filtered) / tau
    d2 = (d1 - d_filtered) / tau
    return FilteredSignal(rate=d1, acceleration=d2, value=filtered + dt * d1, derivative=d_filtered + dt * d2)


@jit
def axle_friction(mu_input, mu_vehicle):
    """Road friction an axle's tyres see [-]: the cockpit's ``road_friction_front`` /
    ``road_friction_rear`` where it is given (> 0), else the vehicle file's
    ``environment.road_friction`` (0 is "not given"; docs/model.md "Road friction per axle").
    It scales the tyres' peak (lambda_mu), never their stiffness."""
    return mu_input if mu_input > 0.0 else mu_vehicle
