"""Model variants of the handling car (models.vehicles.handling_car.variant): each switches one effect
off without changing an equation. Checked against what switching the effect off must mean physically,
not against the variant's own output: relaxation has no steady-state effect and its lag vanishes in
the limit; a rigid steering puts the road wheels at delta_H / i_s; no roll steer keeps the static toe;
no roll camber keeps the static camber. And the compiled twin follows every variant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from models.linear import dc_gain, low_frequency_delay, subsystem
from models.vehicles import handling_car as hc
from models.vehicles import handling_kernel as kernel
from models.vehicles.handling_car import SIDE, CarParameters, linearise_car, trim_car, variant

P = CarParameters()
SPEED = 30.0
STEER = math.radians(20.0)  # steering-wheel angle of the cornering checks (~ 2.8 m/s^2)
# Trims start from the straight state (as the lab's do): a variant's stiff steering leaves a cold
# start's Newton iteration at the edge of its tolerance.


def _yaw(p: CarParameters):
    sys = subsystem(linearise_car(trim_car(p, SPEED)).sys, ["steering_wheel_angle"], ["yaw_rate"])
    return float(dc_gain(sys)[0, 0]), float(low_frequency_delay(sys)[0, 0])


def test_low_frequency_delay_is_the_phase_slope_at_zero():
    """tau = -H'(0)/H(0) against the phase of the frequency response at a small frequency (phase ~ -tau w)."""
    import control

    sys = subsystem(linearise_car(trim_car(P, SPEED)).sys, ["steering_wheel_angle"], ["yaw_rate"])
    w = 1e-3
    h = complex(control.evalfr(sys, 1j * w)) if hasattr(control, "evalfr") else sys(1j * w)
    assert -np.angle(h) / w == pytest.approx(float(low_frequency_delay(sys)[0, 0]), rel=1e-4)


def test_tyre_relaxation_off_changes_no_steady_state_and_is_the_limit():
    gain, delay = _yaw(P)
    gain_off, delay_off = _yaw(variant(P, ("tyre_relaxation",)))
    assert gain_off == pytest.approx(gain, rel=1e-8)  # relaxation lags the force, never changes it
    assert 3e-3 < delay - delay_off < 0.03  # ms-scale lag: sigma / v is 13-17 ms per axle at 30 m/s
    # the variant is the kinematic-tyre limit: a 10x shorter relaxation length changes the delay by < 0.05 ms
    from dataclasses import replace

    _, delay_limit = _yaw(replace(variant(P, ("tyre_relaxation",)), relaxation_scale=1e-4))
    assert delay_limit == pytest.approx(delay_off, abs=5e-5)


def test_rigid_steering_puts_the_road_wheels_at_the_steering_ratio():
    """Steady state per steering-wheel angle of the mean road-wheel angle, -A^-1 B of the linearised car:
    below 1/i_s with the compliance (the aligning torque turns the wheels back), 1/i_s without."""

    def steer_gain(p):
        sys = linearise_car(trim_car(p, SPEED)).sys
        x_ss = -np.linalg.solve(sys.A, sys.B[:, [sys.input_labels.index("steering_wheel_angle")]])
        return float(x_ss[list(sys.state_labels).index("steer"), 0])

    assert steer_gain(P) < 0.8 / P.steering_ratio
    assert steer_gain(variant(P, ("steering_compliance",))) == pytest.approx(1 / P.steering_ratio, rel=2e-3)


def test_no_roll_steer_keeps_the_static_toe():
    p = variant(P, ("roll_steer",))
    op = trim_car(p, SPEED, STEER, guess=trim_car(p, SPEED))
    car = op.car
    assert abs(op.x[hc.IX["roll"]]) > math.radians(0.5)  # the body does roll
    delta = car.wheel_angles(np.array([op.x[hc.IX["steer"]]]), op.info["compression"].reshape(4, 1))
    np.testing.assert_allclose(delta[2:, 0], (-SIDE * car.toe0)[2:, 0], atol=1e-12)


def test_no_roll_camber_keeps_the_static_camber():
    p = variant(P, ("roll_camber",))
    op = trim_car(p, SPEED, STEER, guess=trim_car(p, SPEED))
    assert op.trim.success
    np.testing.assert_allclose(op.info["gamma"], (-SIDE * op.car.camber0).ravel(), atol=1e-12)
    op_full = trim_car(P, SPEED, STEER)
    assert np.max(np.abs(op_full.info["gamma"] - (-SIDE * op_full.car.camber0).ravel())) > math.radians(0.3)


def test_unknown_effect_is_refused():
    with pytest.raises(ValueError, match="unknown model effects"):
        variant(P, ("aero",))


@pytest.mark.parametrize("off", [("tyre_relaxation",), ("roll_camber",), hc.VARIANT_EFFECTS])
def test_compiled_twin_follows_the_variants(off):
    op = trim_car(variant(P, off), 25.0)  # a perturbed straight state: the twin must agree anywhere
    D = kernel.pack(op.car)
    rng = np.random.default_rng(5)
    for _ in range(10):
        x = op.x * (1 + 0.1 * rng.standard_normal(hc.N_STATES)) + 1e-3 * rng.standard_normal(hc.N_STATES)
        u = np.array([0.3 * rng.standard_normal()])
        np.testing.assert_allclose(kernel.rhs(x, u[0], D), op.car.rhs(x, u), rtol=1e-10, atol=1e-9)
