"""The bicycle model against the closed forms of shared/reference/vehicle-models.md section 3,
and the preview-driver loop against section 4.3 (computed there independently with CommonRoad car 2)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from models.linear import bode, dc_gain
from models.preview_driver import PreviewDriver, closed_loop, loop_poles
from models.vehicles.bicycle import Bicycle

# CommonRoad car 2 with C12 x 0.8 (reference section 3, "numerical check")
CAR2_US = Bicycle(mass=1093.3, yaw_inertia=1791.6, front_distance=1.1562, rear_distance=1.42272,
                  front_stiffness=103.8e3, rear_stiffness=105.4e3, steering_ratio=19.0)
CAR2 = Bicycle(mass=1093.3, yaw_inertia=1791.6, front_distance=1.1562, rear_distance=1.42272,
               front_stiffness=129.7e3, rear_stiffness=105.4e3, steering_ratio=19.0)


def test_state_space_is_the_closed_form():
    b, v = CAR2_US, 30.0
    m, J, f, bb, C12, C34, i_s = 1093.3, 1791.6, 1.1562, 1.42272, 103.8e3, 105.4e3, 19.0
    A, B, C, D = b.matrices(v)
    np.testing.assert_allclose(A, [[-(C12 + C34) / (m * v), -v - (f * C12 - bb * C34) / (m * v)],
                                   [-(f * C12 - bb * C34) / (J * v), -(f**2 * C12 + bb**2 * C34) / (J * v)]], rtol=1e-14)
    np.testing.assert_allclose(B, np.array([[C12 / m], [f * C12 / J]]) / i_s, rtol=1e-14)


def test_the_21_element_is_the_derivative_of_the_yaw_moment_not_the_papers():
    b, v = CAR2_US, 30.0
    A, _, _, _ = b.matrices(v)
    # d/dv_y of (f F_yf - b F_yr)/J with F_yf = C12 (delta - (v_y + f r)/v), F_yr = -C34 (v_y - b r)/v
    h = 1e-6
    def yaw_acc(vy):
        Fyf = b.front_stiffness * (-(vy) / v)
        Fyr = -b.rear_stiffness * (vy / v)
        return (b.front_distance * Fyf - b.rear_distance * Fyr) / b.yaw_inertia
    assert A[1, 0] == pytest.approx((yaw_acc(h) - yaw_acc(-h)) / (2 * h), rel=1e-8)
    paper = -(b.front_distance * b.front_stiffness + b.rear_distance * b.rear_stiffness) / (b.yaw_inertia * v)
    assert abs(A[1, 0] - paper) > 10 * abs(A[1, 0])


def test_numbers_of_the_reference_check():
    b, v = CAR2_US, 30.0
    gain = dc_gain(b.state_space(v))
    assert gain[0, 0] == pytest.approx(0.4355, abs=5e-4)  # ss r/delta_H [1/s]
    assert gain[1, 0] == pytest.approx(13.07, abs=0.01)  # ss a_y/delta_H [m/s^2/rad]
    assert b.characteristic_speed() == pytest.approx(47.1, abs=0.1)
    b1, b0, a1, a0 = b.yaw_transfer_coefficients(v)
    assert np.sqrt(a0) == pytest.approx(7.62, abs=0.01)
    assert a1 / (2 * np.sqrt(a0)) == pytest.approx(0.849, abs=0.001)


@pytest.mark.parametrize("v", [5.0, 15.0, 30.0, 45.0])
def test_steady_state_gain_is_v_over_L_1_plus_K_v2_over_i_s(v):
    for bike in (CAR2_US, CAR2):
        sys = bike.state_space(v)
        K = bike.mass * (bike.rear_distance * bike.rear_stiffness - bike.front_distance * bike.front_stiffness) / (
            bike.front_stiffness * bike.rear_stiffness * bike.wheelbase**2)
        expected = v / (bike.wheelbase * (1 + K * v**2)) / bike.steering_ratio
        assert dc_gain(sys)[0, 0] == pytest.approx(expected, rel=1e-12)
        assert bike.yaw_rate_gain(v) == pytest.approx(expected, rel=1e-12)
        # and the state space is the transfer function of the reference
        b1, b0, a1, a0 = bike.yaw_transfer_coefficients(v)
        tf = control.tf([b1, b0], [1.0, a1, a0])
        w = np.logspace(-1, 2, 50)
        np.testing.assert_allclose(bode(sys, w, 0, "yaw_rate").magnitude_db, bode(control.ss(tf), w).magnitude_db,
                                   atol=1e-9)


def test_bad_values_are_refused():
    with pytest.raises(ValueError):
        Bicycle(0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError):
        CAR2.matrices(0.0)


def _vehicle(bike: Bicycle, v: float) -> control.StateSpace:
    s = bike.state_space(v)
    return control.ss(s.A, s.B, np.vstack([[1.0, 0.0], s.C]), np.vstack([[0.0], s.D]), states=list(s.state_labels),
                      inputs=["steering_wheel_angle"], outputs=["lateral_velocity", "yaw_rate", "lateral_acceleration"])


def test_preview_loop_reproduces_the_reference_section_4_3():
    """Scheduled gain (ii) for the neutral car 2 at 30 m/s, i_s 19: peaks 1.05 / 1.26 / 1.61 near
    1.1 / 2.9 / 5.4 rad/s without lag; with a 0.1 s lag the loop is unstable at 0.2 s (zeta -0.11)."""
    veh = _vehicle(CAR2, 30.0)
    w = np.logspace(-1, 1.5, 3000)
    peaks = []
    for tp, peak, where in ((0.8, 1.05, 1.1), (0.4, 1.26, 2.9), (0.2, 1.61, 5.4)):
        loop = closed_loop(veh, 30.0, PreviewDriver(tp, 19.0, CAR2.wheelbase, lag=0.0))
        b = bode(loop, w)
        k = np.argmax(b.magnitude_db)
        assert 10 ** (b.magnitude_db[k] / 20) == pytest.approx(peak, abs=0.01)
        assert w[k] == pytest.approx(where, rel=0.06)
        peaks.append(b.magnitude_db[k])
        # the loop follows a constant path offset exactly: y/y_ref(0) = 1
        assert dc_gain(loop)[0, 0] == pytest.approx(1.0, rel=1e-9)
    assert peaks[0] < peaks[1] < peaks[2]
    lp = loop_poles(closed_loop(veh, 30.0, PreviewDriver(0.2, 19.0, CAR2.wheelbase, lag=0.1)))
    assert not lp.stable
    assert lp.least_damping == pytest.approx(-0.11, abs=0.01)


def test_loop_gain_is_the_circle_through_the_preview_point():
    d = PreviewDriver(0.5, 16.0, 2.5)
    # road-wheel angle for a circle through a point e to the side at distance s = v Tp: delta = L * 2 e / s^2
    assert d.gain(20.0) == pytest.approx(16.0 * 2.5 * 2 / (20.0 * 0.5) ** 2)
