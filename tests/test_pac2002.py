"""PAC2002 tyres (physics/pac2002.py) at points known by hand, and their symmetries.

Hand values are written here from the equations of Pacejka (2006), sec. 4.3.2, and the
numbers of the reference tyre file (sedan_pac02.tir); docs/tyres.md.
"""

import math

import numpy as np
import pytest

from singletrack.params import load_vehicle
from singletrack.physics import pac2002 as pk
from singletrack.validation import pac2002_reference as ref

FZ_STATIC = 1400.0 * 9.81 / 2  # E90 axle load [N], 50/50
# numbers of sedan_pac02.tir
FNOMIN, LFZO, R0 = 4850.0, 0.81, 0.344
PKY1, PKY2, PDY1, PDY2 = -21.92, 2.0012, 1.0489, -0.18033
PKX1, PKX2, PKX3, PDX1, PDX2 = 22.303, 0.48896, 0.21253, 1.1739, -0.16395
PTX1, PTX2, PTX3, PTY1, PTY2 = 2.3657, 1.4112, 0.56626, 2.1439, 1.9829


@pytest.fixture(scope="module")
def tyres():
    tm = load_vehicle().tyre_model
    return tm, *tm.arrays()


def _dfz(fz_tyre):
    fz0 = FNOMIN * LFZO
    return (fz_tyre - fz0) / fz0


def test_enum_and_names_are_one_list():
    assert len(pk.NAMES) == pk.TC.N
    assert all(pk.TC[n] == i for i, n in enumerate(pk.NAMES))


def test_zero_load_and_zero_friction_give_no_force(tyres):
    _, f, _ = tyres
    assert pk.axle_forces(0.1, 0.1, 0.0, 1.0, f, 0) == (0.0, 0.0, 0.0)
    assert pk.axle_forces(0.1, 0.1, -5.0, 1.0, f, 0) == (0.0, 0.0, 0.0)
    assert pk.axle_forces(0.1, 0.1, FZ_STATIC, 0.0, f, 0) == (0.0, 0.0, 0.0)
    assert pk.axle_fx0(0.1, 0.0, 1.0, f, 0) == 0.0 and pk.axle_fy0(0.1, 0.0, 1.0, f, 0) == 0.0


@pytest.mark.parametrize("kappa", [-0.5, -0.05, 0.0, 0.01, 0.3])
def test_straight_car_pulls_neither_way(tyres, kappa):
    """The mirrored pair: F_y and M_z are exactly 0 at alpha = 0, whatever kappa and the shifts."""
    _, f, r = tyres
    for c in (f, r):
        _, fy, mz = pk.axle_forces(kappa, 0.0, FZ_STATIC, 1.0, c, 0)
        assert fy == 0.0 and mz == 0.0
    assert pk.axle_fy0(0.0, FZ_STATIC, 1.0, f, 0) == 0.0


@pytest.mark.parametrize("mu", [0.1, 1.0])
def test_straight_pair_is_the_full_combined_evaluation(tyres, mu):
    """At alpha = 0 the compiled pair evaluates F_x0 only; the independent evaluation of the
    whole combined-slip formulas (G_xa, G_yk, S_Vyk, M_z, both tyres) gives the same forces."""
    tm, f, r = tyres
    kappa = np.array([-1.0, -0.3, -0.05, -1e-4, 0.0, 2e-4, 0.02, 0.12, 0.6, 2.0])
    for coeffs, c in ((tm.front, f), (tm.rear, r)):
        for fz in (800.0, FZ_STATIC, 2.5 * FZ_STATIC):
            want = ref.axle(coeffs, kappa, np.zeros_like(kappa), np.full_like(kappa, fz), mu)
            for i, k in enumerate(kappa):
                fx, fy, mz = pk.axle_forces(float(k), 0.0, fz, mu, c, 0)
                assert fx == pytest.approx(float(want[0][i]), rel=1e-12, abs=1e-9)
                assert fy == pytest.approx(float(want[1][i]), abs=1e-9) and fy == 0.0
                assert mz == pytest.approx(float(want[2][i]), abs=1e-9) and mz == 0.0


@pytest.mark.parametrize("alpha_deg", [0.5, 3.0, 10.0, 40.0])
@pytest.mark.parametrize("kappa", [-0.2, 0.0, 0.05])
def test_mirror_symmetry(tyres, alpha_deg, kappa):
    _, f, _ = tyres
    a = math.radians(alpha_deg)
    fx_p, fy_p, mz_p = pk.axle_forces(kappa, a, FZ_STATIC, 1.0, f, 0)
    fx_m, fy_m, mz_m = pk.axle_forces(kappa, -a, FZ_STATIC, 1.0, f, 0)
    assert fx_m == pytest.approx(fx_p, rel=1e-14, abs=1e-9)
    assert fy_m == pytest.approx(-fy_p, rel=1e-14, abs=1e-9)
    assert mz_m == pytest.approx(-mz_p, rel=1e-14, abs=1e-9)


def test_model_signs(tyres):
    """alpha > 0 gives F_y > 0 (left) and a restoring M_z < 0; kappa > 0 drives."""
    _, f, _ = tyres
    fx, fy, mz = pk.axle_forces(0.0, math.radians(2.0), FZ_STATIC, 1.0, f, 0)
    assert fy > 0.0 and mz < 0.0
    assert pk.axle_forces(0.05, 0.0, FZ_STATIC, 1.0, f, 0)[0] > 0.0
    assert pk.axle_forces(-0.05, 0.0, FZ_STATIC, 1.0, f, 0)[0] < 0.0


def test_cornering_stiffness_is_bcd_by_hand(tyres):
    """dF_y/dalpha at 0 = 2 |K_y| with K_y = PKY1 F_z0' sin(2 atan(F_z / (PKY2 F_z0'))) LKY,
    within (B S_H)^2 ~ 1e-3 (the mirrored tyres sit at +-S_Hy)."""
    tm, f, r = tyres
    fz = FZ_STATIC / 2
    fz0 = FNOMIN * LFZO
    for c, lky in ((f, tm.front["LKY"]), (r, tm.rear["LKY"])):
        ky = PKY1 * fz0 * math.sin(2 * math.atan(fz / (PKY2 * fz0))) * lky
        _, c_alpha = pk.axle_slip_stiffness(FZ_STATIC, c, 0)
        assert c_alpha == pytest.approx(2 * abs(ky), rel=3e-3)
        h = 1e-6
        slope = (pk.axle_fy0(h, FZ_STATIC, 1.0, c, 0) - pk.axle_fy0(-h, FZ_STATIC, 1.0, c, 0)) / (2 * h)
        assert slope == pytest.approx(c_alpha, rel=1e-6)


def test_slip_stiffness_is_kx_by_hand(tyres):
    """dF_x/dkappa at 0 = 2 K_x, K_x = F_z (PKX1 + PKX2 df_z) exp(PKX3 df_z)."""
    _, f, _ = tyres
    fz = FZ_STATIC / 2
    d = _dfz(fz)
    kx = fz * (PKX1 + PKX2 * d) * math.exp(PKX3 * d)
    c_kappa, _ = pk.axle_slip_stiffness(FZ_STATIC, f, 0)
    assert c_kappa == pytest.approx(2 * kx, rel=1e-3)
    h = 1e-7
    slope = (pk.axle_fx0(h, FZ_STATIC, 1.0, f, 0) - pk.axle_fx0(-h, FZ_STATIC, 1.0, f, 0)) / (2 * h)
    assert slope == pytest.approx(c_kappa, rel=1e-5)


@pytest.mark.parametrize("mu", [1.0, 0.3, 0.1])
def test_friction_scales_the_peak_not_the_stiffness(tyres, mu):
    """One tyre at its own zero (alpha_y = 0) has slope B C D = K_y exactly, at any mu;
    the peak is D = mu_y F_z, so it scales with mu."""
    tm, f, _ = tyres
    fz = FZ_STATIC / 2
    fz0 = FNOMIN * LFZO
    d = _dfz(fz)
    ky = PKY1 * fz0 * math.sin(2 * math.atan(fz / (PKY2 * fz0))) * tm.front["LKY"]
    shy = tm.front["PHY1"] + tm.front["PHY2"] * d
    h = 1e-7
    fy_plus = pk.tyre_forces_iso(0.0, -shy + h, fz, mu, f, 0)[1]
    fy_minus = pk.tyre_forces_iso(0.0, -shy - h, fz, mu, f, 0)[1]
    assert (fy_plus - fy_minus) / (2 * h) == pytest.approx(ky, rel=1e-6)
    peak = max(pk.axle_fy0(a, FZ_STATIC, mu, f, 0) for a in np.radians(np.linspace(0.1, 40, 800)))
    assert peak == pytest.approx(2 * (PDY1 + PDY2 * d) * mu * fz, rel=5e-3)


def test_ice_keeps_most_of_the_cornering_stiffness(tyres):
    _, f, _ = tyres
    h = 1e-6

    def slope(mu):
        return (pk.axle_fy0(h, FZ_STATIC, mu, f, 0) - pk.axle_fy0(-h, FZ_STATIC, mu, f, 0)) / (2 * h)

    assert slope(0.1) > 0.8 * slope(1.0)


def test_longitudinal_peak_is_d_by_hand(tyres):
    _, f, _ = tyres
    fz = FZ_STATIC / 2
    d = _dfz(fz)
    peak = max(pk.axle_fx0(k, FZ_STATIC, 1.0, f, 0) for k in np.linspace(0.01, 0.5, 2000))
    assert peak == pytest.approx(2 * (PDX1 + PDX2 * d) * fz, rel=1e-3)
    assert pk.axle_peak_mu(FZ_STATIC, 1.0, f, 0) == pytest.approx((PDX1 + PDX2 * d), rel=1e-3)
    assert pk.axle_peak_mu(FZ_STATIC, 0.4, f, 0) == pytest.approx(0.4 * pk.axle_peak_mu(FZ_STATIC, 1.0, f, 0))


def test_past_the_peak_the_force_falls(tyres):
    _, f, _ = tyres
    fx = [pk.axle_fx0(k, FZ_STATIC, 1.0, f, 0) for k in (0.15, 0.5, 1.0)]
    assert fx[0] > fx[1] > fx[2] > 0.0
    fy = [pk.axle_fy0(math.radians(a), FZ_STATIC, 1.0, f, 0) for a in (12.0, 40.0, 80.0)]
    assert fy[0] > fy[1] > fy[2] > 0.0


@pytest.mark.parametrize("kappa", [-0.3, -0.05, 0.02, 0.2])
def test_weights_are_one_at_zero_other_slip(tyres, kappa):
    _, f, _ = tyres
    assert pk.axle_forces(kappa, 0.0, FZ_STATIC, 1.0, f, 0)[0] == pk.axle_fx0(kappa, FZ_STATIC, 1.0, f, 0)
    a = math.radians(20 * kappa)
    assert pk.axle_forces(0.0, a, FZ_STATIC, 1.0, f, 0)[1] == pk.axle_fy0(a, FZ_STATIC, 1.0, f, 0)


def test_longitudinal_weight_is_clipped_at_zero(tyres):
    """G_xa by hand at alpha = 60 deg, kappa = 0.1 is negative: the axle gives no F_x
    (a brake would otherwise push)."""
    tm, f, _ = tyres
    p = tm.front
    kappa, a_star = 0.1, math.tan(math.radians(60.0))
    d = _dfz(FZ_STATIC / 2)
    bxa = p["RBX1"] / math.sqrt(1 + (p["RBX2"] * kappa) ** 2)
    exa = p["REX1"] + p["REX2"] * d
    for s in (1.0, -1.0):
        x = bxa * (s * a_star + p["RHX1"])
        assert math.cos(p["RCX1"] * math.atan(x - exa * (x - math.atan(x)))) < 0.0
    assert pk.axle_forces(kappa, math.radians(60.0), FZ_STATIC, 1.0, f, 0)[0] == 0.0
    assert pk.axle_forces(-kappa, math.radians(60.0), FZ_STATIC, 1.0, f, 0)[0] == 0.0


def test_combined_slip_reduces_both_forces(tyres):
    _, f, _ = tyres
    a = math.radians(4.0)
    fx, fy, _ = pk.axle_forces(0.05, a, FZ_STATIC, 1.0, f, 0)
    assert 0.0 < fx < pk.axle_fx0(0.05, FZ_STATIC, 1.0, f, 0)
    assert 0.0 < fy < pk.axle_fy0(a, FZ_STATIC, 1.0, f, 0)


@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0])
def test_resultant_never_exceeds_mu_peak(tyres, mu):
    _, f, r = tyres
    for c in (f, r):
        for fz in (800.0, FZ_STATIC, 15000.0):
            bound = pk.axle_peak_mu(fz, mu, c, 0) * fz
            for k in np.linspace(-1, 1, 81):
                for a in np.radians(np.linspace(-85, 85, 69)):
                    fx, fy, _ = pk.axle_forces(k, a, fz, mu, c, 0)
                    assert math.hypot(fx, fy) <= bound


def test_relaxation_lengths_by_hand(tyres):
    _, f, _ = tyres
    fz = FZ_STATIC / 2
    d = _dfz(fz)
    sk = fz * (PTX1 + PTX2 * d) * math.exp(-PTX3 * d) * R0 / FNOMIN
    sa = PTY1 * math.sin(2 * math.atan(fz / (PTY2 * FNOMIN * LFZO))) * R0 * LFZO
    assert pk.relaxation_lengths(FZ_STATIC, f, 0) == pytest.approx((sk, sa), rel=1e-12)
    assert pk.relaxation_lengths(0.0, f, 0) == (0.0, 0.0)


def test_offset_reads_a_slice_of_a_larger_table(tyres):
    _, f, r = tyres
    big = np.concatenate([np.full(7, np.nan), f, r])
    for off, c in ((7, f), (7 + pk.TC.N, r)):
        assert pk.axle_forces(0.03, 0.05, FZ_STATIC, 0.8, big, off) == pk.axle_forces(0.03, 0.05, FZ_STATIC, 0.8, c, 0)


def test_compiled_equals_plain_python(tyres):
    _, f, _ = tyres
    plain = getattr(pk.axle_forces, "py_func", pk.axle_forces)
    for k in (-0.4, 0.0, 0.02, 0.3):
        for a in np.radians([-30.0, -1.0, 0.0, 4.0, 70.0]):
            for mu in (0.2, 1.0):
                got = pk.axle_forces(k, a, FZ_STATIC, mu, f, 0)
                want = plain(k, a, FZ_STATIC, mu, f, 0)
                assert got == pytest.approx(want, rel=1e-12, abs=1e-9)


def test_single_tyre_matches_the_reference_including_s_vyk(tyres):
    """One tyre (no mirror, S_Vyk present) against the independent numpy evaluation."""
    tm, f, _ = tyres
    for k in (-0.2, 0.05):
        for a_iso in (-0.1, 0.03):
            want = ref.tyre_iso(tm.front, k, a_iso, FZ_STATIC / 2, 1.0)
            got = pk.tyre_forces_iso(k, math.tan(a_iso), FZ_STATIC / 2, 1.0, f, 0)
            assert got == pytest.approx((float(want[0]), float(want[1]), float(want[2])), rel=1e-12, abs=1e-9)


def test_e90_understeer_gradient_stays_as_documented(tyres):
    """K = m/L (b/C_1 - a/C_2) from the PAC2002 axle stiffnesses: 0.916 deg/g as before."""
    _, f, r = tyres
    c1 = pk.axle_slip_stiffness(FZ_STATIC, f, 0)[1]
    c2 = pk.axle_slip_stiffness(FZ_STATIC, r, 0)[1]
    k = 1400.0 / 2.76 * (1.38 / c1 - 1.38 / c2)
    assert math.degrees(k * 9.81) == pytest.approx(0.916, abs=0.002)


def test_forces_without_mz_are_the_same_forces(tyres):
    _, f, _ = tyres
    for k, a in ((0.05, 0.04), (-0.3, -0.2), (0.0, 0.1)):
        fx, fy, _ = pk.axle_forces(k, a, FZ_STATIC, 0.7, f, 0)
        assert pk.axle_forces_xy(k, a, FZ_STATIC, 0.7, f, 0) == (fx, fy)


def test_loads_beyond_the_data_range_are_held_at_fzmax(tyres):
    """The file's FZMAX = 10125 N per tyre: above it the formulas see FZMAX (the load terms
    would otherwise extrapolate towards negative friction near 30 kN)."""
    tm, f, _ = tyres
    assert tm.front["FZMAX"] == 10125.0
    at_limit = pk.axle_forces(0.05, 0.05, 2 * 10125.0, 1.0, f, 0)
    assert pk.axle_forces(0.05, 0.05, 2 * 30000.0, 1.0, f, 0) == at_limit
    assert pk.axle_peak_mu(2 * 30000.0, 1.0, f, 0) == pytest.approx(
        pk.axle_peak_mu(2 * 10125.0, 1.0, f, 0) * 10125 / 30000
    )
    unlimited = f.copy()
    unlimited[pk.TC.FZMAX] = math.inf
    assert pk.axle_forces(0.05, 0.05, 2 * 9000.0, 1.0, unlimited, 0) == pk.axle_forces(
        0.05, 0.05, 2 * 9000.0, 1.0, f, 0
    )
    assert pk.axle_peak_mu(2 * 60000.0, 1.0, unlimited, 0) < 0.0  # what the limit prevents: mu < 0
