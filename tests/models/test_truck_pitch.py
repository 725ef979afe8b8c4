"""Pitch-plane truck on axle scales: steady readings equal statics within the pitch effect."""

import numpy as np
import pytest

from models.vehicles.truck_pitch import PitchTruck

# defaults and corners of the lab's generation ranges (L 4.2..5.0, h 0.85..1.5)
CASES = [
    (18000, 2.75, 1.40, 4.5), (8500, 1.694, 0.95, 4.5),
    (18000, 2.65, 1.50, 4.2), (18000, 2.25, 1.50, 5.0), (16000, 2.65, 1.20, 4.2),
    (7000, 1.5, 1.05, 5.0), (9000, 1.85, 0.85, 4.2),
]


@pytest.mark.parametrize("m,l1,h,L", CASES)
@pytest.mark.parametrize("a", [0.0, 1.5, -1.5, 0.7])
def test_steady_readings_equal_statics_within_pitch_effect(m, l1, h, L, a):
    tr = PitchTruck(m, l1, h, L, 0.5)
    _, (W1, W2) = tr.steady_state(a)
    S1, S2 = tr.static_loads(a)
    assert S1 == pytest.approx(m * 9.81 * (L - l1) / L - m * a * h / L)
    est = tr.pitch_effect(a)
    assert abs(W1 - S1) <= 2.0 * est + 1e-6 * S1
    assert abs(W2 - S2) <= 2.0 * est + 1e-6 * S2
    assert abs(W1 + W2 - m * 9.81) < 1e-6 * m  # vertical balance exact
    # the documented bound: below 0.5 % of each axle load
    assert abs(W1 - S1) / S1 < 0.005 and abs(W2 - S2) / S2 < 0.005


def test_pitch_effect_is_real_and_grows_with_acceleration():
    tr = PitchTruck(18000, 2.75, 1.40, 4.5, 0.5)
    _, (W1a, _) = tr.steady_state(-0.75)
    _, (W1b, _) = tr.steady_state(-1.5)
    da = abs(W1a - tr.static_loads(-0.75)[0])
    db = abs(W1b - tr.static_loads(-1.5)[0])
    assert da > 0 and db == pytest.approx(2 * da, rel=0.05)


def test_dynamic_simulation_settles_to_the_steady_state():
    tr = PitchTruck(18000, 2.75, 1.40, 4.5, 0.5)
    t, y, W1, W2, acc = tr.simulate(1.5)
    _, (S1, S2) = tr.steady_state(1.5)
    assert W1[-1] == pytest.approx(S1, rel=1e-4) and W2[-1] == pytest.approx(S2, rel=1e-4)
    assert np.all(np.isfinite(W1))


@pytest.mark.parametrize("m,l1,h,L", [(18000, 2.75, 1.40, 4.5), (8500, 1.694, 0.95, 4.5)])
def test_mass_and_height_back_from_two_readings(m, l1, h, L):
    tr = PitchTruck(m, l1, h, L, 0.5)
    g = 9.81
    _, (W10, W20) = tr.steady_state(0.0)
    res = []
    for a in (1.5, -1.5):
        _, (W1, W2) = tr.steady_state(a)
        res.append(L * (W2 - W20) / ((W10 + W20) / g * a))
    mass = (W10 + W20) / g
    assert mass == pytest.approx(m, rel=1e-9)
    assert L * W20 / (W10 + W20) == pytest.approx(l1, rel=1e-9)
    h_est = float(np.mean(res))
    assert h_est == pytest.approx(h, rel=0.03)  # the pitch effect biases h by ~1-2 %


def test_bad_values_raise():
    with pytest.raises(ValueError, match="cg_x"):
        PitchTruck(18000, 5.0, 1.4, 4.5, 0.5)
    with pytest.raises(ValueError, match="cg_height"):
        PitchTruck(18000, 2.0, 0.4, 4.5, 0.5)
