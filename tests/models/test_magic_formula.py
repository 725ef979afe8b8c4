"""The Magic Formula tyre against numbers hand-computed from the published coefficients
(Pacejka 2006 Table A3.1, restated in shared/reference/vehicle-models.md section 2)."""

import math

import numpy as np
import pytest

from models.magic_formula import MagicFormulaTyre

TYRE = MagicFormulaTyre.pacejka_205_60r15()
KAPPA = np.linspace(-1.0, 1.0, 40001)
ALPHA = np.linspace(-0.5, 0.5, 40001)


def test_longitudinal_peak_is_published_mu_x_times_load():
    # Fx0 peak = Dx + SVx = (PDX1 + PDX2 dfz) Fz, PVX = 0
    for Fz in (2000.0, 4000.0, 6000.0):
        dfz = (Fz - 4000.0) / 4000.0
        expected = (1.210 - 0.037 * dfz) * Fz
        fx = TYRE.fx_pure(KAPPA, Fz)
        assert fx.max() == pytest.approx(expected, rel=1e-5)
        assert fx.min() == pytest.approx(-expected, rel=1e-5)


def test_lateral_peak_is_published_mu_y_plus_shift():
    # Fy0 extremes = -|Dy| + SVy and +|Dy| + SVy, Dy = (PDY1 + PDY2 dfz) Fz, SVy = (PVY1 + PVY2 dfz) Fz
    for Fz in (2000.0, 4000.0, 6000.0):
        dfz = (Fz - 4000.0) / 4000.0
        Dy = abs(-0.990 + 0.145 * dfz) * Fz
        SVy = (0.045 - 0.024 * dfz) * Fz
        fy = TYRE.fy_pure(ALPHA, Fz)
        assert fy.min() == pytest.approx(-Dy + SVy, rel=1e-5)
        assert fy.max() == pytest.approx(Dy + SVy, rel=1e-5)
    # ISO sign: positive slip angle gives a negative force
    assert TYRE.fy_pure(0.05, 4000.0) < 0


def test_stiffnesses_match_the_published_K_coefficients():
    Fz = 4000.0
    kx = 21.51 * Fz  # Kx = Fz (PKX1 + PKX2 dfz) exp(PKX3 dfz), dfz = 0
    ky = -14.95 * Fz * math.sin(2 * math.atan(1 / 2.130))  # PKY1 Fz0 sin(PKY4 atan(Fz/(PKY2 Fz0)))
    assert TYRE.slip_stiffness(Fz) == pytest.approx(kx, rel=2e-3)
    assert TYRE.cornering_stiffness(Fz) == pytest.approx(ky, rel=5e-3)
    # and the formula's own finite-difference slope agrees with the analytic one
    h = 1e-6
    assert (TYRE.fx_pure(h, Fz) - TYRE.fx_pure(-h, Fz)) / (2 * h) == pytest.approx(TYRE.slip_stiffness(Fz), rel=1e-6)
    assert (TYRE.fy_pure(h, Fz) - TYRE.fy_pure(-h, Fz)) / (2 * h) == pytest.approx(
        TYRE.cornering_stiffness(Fz), rel=1e-6)


def test_combined_slip_reduces_each_force_and_keeps_signs():
    Fz = 4000.0
    fx_pure = TYRE.fx_pure(0.1, Fz)
    fx, fy = TYRE.forces(0.1, 0.1, Fz)
    fy_pure = TYRE.fy_pure(0.1, Fz)
    assert 0 < fx < fx_pure
    assert fy_pure < fy < 0
    # with alpha = 0 and kappa = 0 the combined forces reduce to the pure ones (weights are 1)
    assert TYRE.forces(0.07, 0.0, Fz)[0] == pytest.approx(TYRE.fx_pure(0.07, Fz), rel=1e-12)
    fy0 = TYRE.forces(0.0, 0.03, Fz)[1]
    svyk0 = 0.0  # sin(RVY5 atan(RVY6 * 0)) = 0
    assert fy0 == pytest.approx(TYRE.fy_pure(0.03, Fz) + svyk0, rel=1e-12)


def test_friction_scale_scales_the_peaks_and_zero_load_gives_zero():
    fx = TYRE.fx_pure(KAPPA, 4000.0, mu_scale=0.3)
    assert fx.max() == pytest.approx(0.3 * 1.21 * 4000.0, rel=1e-4)
    scaled = MagicFormulaTyre.pacejka_205_60r15(mu_scale=0.5)
    assert scaled.forces(0.2, 0.0, 4000.0, mu_scale=0.6)[0] == pytest.approx(
        TYRE.forces(0.2, 0.0, 4000.0, mu_scale=0.3)[0], rel=1e-12)
    assert TYRE.forces(0.1, 0.1, 0.0) == (0.0, 0.0)


def test_camber_raises_lateral_friction_as_the_book_formula_says():
    g = 0.05
    mu0 = abs(TYRE.fy_pure(ALPHA, 4000.0).min() - 0.045 * 4000.0)
    fy_g = TYRE.fy_pure(ALPHA, 4000.0, gamma=g)
    # the extreme is |Dy(gamma)| - SVy(gamma) shifted: check the amplitude (max - min)/2
    amplitude = (fy_g.max() - fy_g.min()) / 2
    assert amplitude == pytest.approx(mu0 / (1 - 11.23 * g * g), rel=1e-4)
    # camber thrust: at alpha = 0, Fy = Dy sin(...(SHy)) + SVy != 0 and flips with gamma
    assert TYRE.fy_pure(0.0, 4000.0, gamma=g) == pytest.approx(
        -TYRE.fy_pure(0.0, 4000.0, gamma=-g) + 2 * TYRE.fy_pure(0.0, 4000.0), rel=0.05)


def test_vectorised_and_scalar_agree_and_relaxation_lengths():
    k = np.array([0.0, 0.05, -0.3])
    a = np.array([0.02, -0.1, 0.0])
    fz = np.array([3000.0, 4000.0, 5000.0])
    fx, fy = TYRE.forces(k, a, fz)
    for i in range(3):
        sx, sy = TYRE.forces(float(k[i]), float(a[i]), float(fz[i]))
        assert float(sx) == pytest.approx(fx[i], rel=1e-12) and float(sy) == pytest.approx(fy[i], rel=1e-12)
    sk, sa = TYRE.relaxation_lengths(4000.0)
    assert sk == pytest.approx(86040 / 400e3, rel=1e-9)
    assert sa == pytest.approx(14.95 * 4000 * math.sin(2 * math.atan(1 / 2.13)) / 100e3, rel=1e-9)


def test_scalar_twin_gives_the_vectorised_forces():
    from models.magic_formula import forces_scalar
    rng = np.random.default_rng(3)
    for _ in range(300):
        k, a = rng.uniform(-1, 1), rng.uniform(-0.6, 0.6)
        fz, g, mu = rng.uniform(0, 8000), rng.uniform(-0.1, 0.1), rng.uniform(0.1, 1.2)
        fx, fy = TYRE.forces(k, a, fz, g, mu)
        sx, sy = forces_scalar(TYRE, k, a, fz, g, mu)
        assert sx == pytest.approx(float(fx), rel=1e-10, abs=1e-9)
        assert sy == pytest.approx(float(fy), rel=1e-10, abs=1e-9)
