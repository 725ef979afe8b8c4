"""Combined-slip tyre: pure-slip peak, friction circle, locked wheel force against sliding."""

import math

import numpy as np
import pytest

from models.tyres import CombinedSlipTyre

TYRE = CombinedSlipTyre(mu_peak=0.8, mu_slide=0.64, slip_peak=0.12, cornering_coefficient=6.0)
N, U = 50e3, 15.0


def fx_at(slip):
    return TYRE.forces(N, U, 0.0, U * (1 - slip))[0]


def test_pure_longitudinal_peak_at_slip_peak_with_mu_peak():
    slips = np.linspace(0.0, 1.0, 10001)
    f = np.array([-fx_at(s) for s in slips])
    assert slips[np.argmax(f)] == pytest.approx(0.12, abs=2e-4)
    assert f.max() == pytest.approx(0.8 * N, rel=1e-6)
    assert f[-1] < f.max()  # falls towards sliding


def test_pure_lateral_peak_and_cornering_stiffness():
    alphas = np.radians(np.linspace(0.0, 60.0, 6001))
    f = np.array([-TYRE.forces(N, U * math.cos(a), U * math.sin(a), U * math.cos(a))[1] for a in alphas])
    assert math.sin(alphas[np.argmax(f)]) == pytest.approx(TYRE.slip_peak_lateral, abs=2e-3)
    assert f.max() == pytest.approx(0.8 * N, rel=1e-5)
    a = 1e-4  # small-slip slope = cornering coefficient * N
    fy = -TYRE.forces(N, U * math.cos(a), U * math.sin(a), U * math.cos(a))[1]
    assert fy / math.sin(a) == pytest.approx(6.0 * N, rel=1e-3)


def test_sliding_limit_is_mu_slide():
    assert TYRE.force_ratio(1e6) == pytest.approx(0.64, rel=1e-4)


@pytest.mark.parametrize("angle_deg", [0.0, 3.0, 10.0, 30.0, 80.0, -20.0])
def test_locked_wheel_force_opposes_sliding_velocity(angle_deg):
    a = math.radians(angle_deg)
    u, w = U * math.cos(a), U * math.sin(a)
    fx, fy = TYRE.forces(N, u, w, 0.0)
    # parallel and opposite: cross product zero, dot product negative
    assert abs(fx * w - fy * u) <= 1e-9 * N * U
    assert fx * u + fy * w < 0
    assert math.hypot(fx, fy) == pytest.approx(TYRE.locked_force_ratio(a) * N, rel=1e-9)


def test_friction_circle_never_exceeded():
    rng = np.random.default_rng(3)
    for _ in range(2000):
        u = rng.uniform(0.5, 30)
        w = rng.uniform(-10, 10)
        om_r = rng.uniform(0, u)
        fx, fy = TYRE.forces(N, u, w, om_r)
        assert math.hypot(fx, fy) <= 0.8 * N * (1 + 1e-12)


def test_combined_slip_reduces_lateral_force():
    a = math.radians(4.0)
    u, w = U * math.cos(a), U * math.sin(a)
    fy_free = TYRE.forces(N, u, w, u)[1]
    fy_braked = TYRE.forces(N, u, w, u * 0.85)[1]
    assert abs(fy_braked) < abs(fy_free)


@pytest.mark.parametrize("kw", [dict(mu_slide=0.9), dict(mu_peak=-1.0), dict(slip_peak=0.0),
                                dict(cornering_coefficient=0.5)])
def test_bad_parameters_raise(kw):
    with pytest.raises(ValueError):
        CombinedSlipTyre(**{**dict(mu_peak=0.8, mu_slide=0.64, slip_peak=0.12, cornering_coefficient=6.0), **kw})
