"""Driveline components against their defining equations (reference vehicle-models.md section 6)."""

import numpy as np
import pytest

from models.driveline import Coupling, Gearbox, OpenDifferential, coupling_element, efficiency_output


def test_open_differential_equal_wheel_speeds_splits_equally_and_loses_only_its_efficiency():
    diff = OpenDifferential(ratio=3.5, efficiency=0.95)
    T_in, w = 200.0, 40.0  # input torque, both wheels at 40 rad/s
    tl, tr, w_in, loss = diff.split(T_in, w, w)
    assert tl == tr == pytest.approx(0.5 * 0.95 * 3.5 * T_in)
    assert w_in == pytest.approx(3.5 * w)
    assert loss == pytest.approx((1 - 0.95) * T_in * w_in)  # (1 - eta) of the power through it
    # power balance: in = out + loss
    assert T_in * w_in == pytest.approx(tl * w + tr * w + loss)


def test_open_differential_unequal_speeds_still_equal_torques_and_overrun_loss_positive():
    diff = OpenDifferential(ratio=2.6, efficiency=0.9)
    tl, tr, w_in, loss = diff.split(100.0, 10.0, 30.0)
    assert tl == tr and w_in == pytest.approx(2.6 * 20.0)
    # overrun: the wheels drive the input (negative torque with positive speed): out = i T / eta
    tl, tr, w_in, loss = diff.split(-100.0, 20.0, 20.0)
    assert tl + tr == pytest.approx(-2.6 * 100.0 / 0.9)
    assert loss == pytest.approx(-100.0 * w_in - (tl + tr) * 20.0) and loss > 0


def test_efficiency_output_is_continuous_through_zero_torque():
    t = np.array([-1e-9, 0.0, 1e-9])
    assert np.allclose(efficiency_output(t, 10.0, 3.0, 0.9), 0.0, atol=1e-8)


def test_coupling_modes():
    dw = np.linspace(-20, 20, 81)
    off = Coupling("off", capacity=1000, preload=50, gain=40)
    assert np.all(off.steady_torque(dw) == 0) and np.all(off.law(dw) == 0)
    locked = Coupling("locked", capacity=1000)
    assert np.all(locked.law(dw) == 1000)
    od = Coupling("on-demand", capacity=1000, preload=50, gain=4, exponent=2.0, threshold=0.0)  # a pump
    assert od.steady_torque(10.0) == pytest.approx(50 + 4 * 10**2)
    assert od.steady_torque(-10.0) == pytest.approx(-(50 + 4 * 10**2))
    assert od.steady_torque(100.0) == pytest.approx(1000)  # capacity
    linear = Coupling("on-demand", capacity=1000, preload=0, gain=40, exponent=1.0, threshold=0.0)
    assert linear.steady_torque(5.0) == pytest.approx(200.0, rel=1e-6)
    # the default (electronically controlled): nothing within the slip band, k (|dw| - dw_0) beyond it
    ecu = Coupling("on-demand")
    assert ecu.preload == 0.0 and abs(ecu.steady_torque(0.3)) < 1e-3
    assert ecu.steady_torque(-2.5) == pytest.approx(-ecu.gain * (2.5 - ecu.threshold), rel=1e-6)
    with pytest.raises(ValueError):
        Coupling("sometimes")


def test_coupling_element_sticks_within_capacity_slips_beyond_and_never_returns_friction_power():
    k, d = 3000.0, 20.0
    # stuck: the trial torque k theta + d dw within the capacity is the torque; the plates do not slip
    T, rate, loss = coupling_element(0.05, 0.5, 500.0, k, d)
    assert T == pytest.approx(k * 0.05 + d * 0.5) and rate == pytest.approx(0.5)
    assert loss == pytest.approx(d * 0.5**2)  # the damper only
    # slipping: the capacity with the trial torque's sign; the plates slip at (T* - T)/d
    T, rate, loss = coupling_element(0.3, 2.0, 500.0, k, d)
    trial = k * 0.3 + d * 2.0
    assert T == 500.0 and rate == pytest.approx(2.0 - (trial - 500.0) / d)
    assert loss == pytest.approx(500.0 * (trial - 500.0) / d + d * rate**2)
    # the power balance T dw = d/dt(k theta^2/2) + loss, and the loss >= 0, on any state
    rng = np.random.default_rng(1)
    theta, dw, cap = rng.normal(0, 0.2, 500), rng.normal(0, 3, 500), rng.uniform(0, 800, 500)
    T, rate, loss = coupling_element(theta, dw, cap, k, d)
    assert np.all(loss >= 0) and np.all(np.abs(T) <= cap)
    assert np.allclose(T * dw, k * theta * rate + loss)
    # off (capacity 0) carries nothing
    assert coupling_element(0.1, 3.0, 0.0, k, d)[0] == 0.0


def test_gearbox_schedule_has_hysteresis():
    gb = Gearbox()
    v = np.concatenate([np.linspace(0, 20, 201), np.linspace(20, 0, 201)])
    g = gb.schedule(v)
    assert g[0] == 0 and g[200] == 4 and g[-1] == 0
    up = v[:201][np.argmax(g[:201] >= 1)]
    down = v[201:][np.argmax(g[201:] == 0)]
    assert up > gb.upshift_speeds[0] - 0.11 and down < gb.downshift_speeds[0] + 0.11 and down < up
    with pytest.raises(ValueError):
        Gearbox(upshift_speeds=(4, 8, 12, 16), downshift_speeds=(5, 6, 10, 14))
