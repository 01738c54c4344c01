"""Driving resistance: aerodynamics, rolling, grade. docs/reference/equations.md#resistance, eq. 1-12 ... 1-21. Forces
in N."""

import math

from .._jit import jit


@jit
def dynamic_pressure_area(air_density, frontal_area, speed):
    """1/2 rho S V^2 [N per unit coefficient]."""
    return 0.5 * air_density * frontal_area * speed * speed


@jit
def aero_drag(air_density, frontal_area, cx, speed):
    """F_x,aer = 1/2 rho S C_x V^2 (eq. 1-12), magnitude."""
    return dynamic_pressure_area(air_density, frontal_area, speed) * cx


@jit
def aero_lift(air_density, frontal_area, cz, speed):
    """F_z,aer = 1/2 rho S C_z V^2 (eq. 1-13), positive up (reduces the normal load)."""
    return dynamic_pressure_area(air_density, frontal_area, speed) * cz


@jit
def aero_pitch_moment(air_density, frontal_area, wheelbase, cmy, speed):
    """M_y,aer = 1/2 rho S L C_My V^2 (eq. 1-14) [N m]."""
    return dynamic_pressure_area(air_density, frontal_area, speed) * wheelbase * cmy


@jit
def rolling_coefficient(f0, k, speed):
    """f = f0 + K V^2 (eq. 1-15)."""
    return f0 + k * speed * speed


@jit
def grade_force(mass, gravity, grade):
    """F_x,grade = m g sin(alpha_g) (eq. 1-16), positive uphill (resists forward motion)."""
    return mass * gravity * math.sin(grade)


@jit
def total_normal_load(mass, gravity, grade, lift):
    """F_z,total = m g cos(alpha_g) - F_z,aer [N]."""
    return mass * gravity * math.cos(grade) - lift


@jit
def resistance_coefficients(mass, gravity, f0, k, air_density, frontal_area, cx, cz, grade):
    """A, B, C of R = A + B V^2 + C V^4 (eq. 1-18 ... 1-21)."""
    q = 0.5 * air_density * frontal_area
    a = mass * gravity * (f0 * math.cos(grade) + math.sin(grade))
    b = mass * gravity * k * math.cos(grade) + q * (cx - f0 * cz)
    c = -q * k * cz
    return a, b, c


@jit
def motion_resistance(f0, k, speed, fz_total, drag):
    """Rolling + aerodynamic resistance magnitude [N]; it opposes the motion
    (the signed form of eq. 1-17 is sign(u) * this + the grade force)."""
    return rolling_coefficient(f0, k, speed) * fz_total + drag
