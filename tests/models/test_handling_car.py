"""The 31-state handling car against balances it must satisfy (static loads from the lever rule,
Newton's laws in steady cornering, its own linearisation), natural frequencies of its simple
sub-systems, and the kinematic steering ratio on ice."""

from __future__ import annotations

import math

import numpy as np
import pytest

from models.linear import dc_gain, subsystem
from models.vehicles.handling_car import (N_STATES, STATES, CarParameters, linearise_car, simulate, trim_car)

P = CarParameters()
G = 9.81


@pytest.fixture(scope="module")
def op30():
    return trim_car(P, 30.0)


@pytest.fixture(scope="module")
def lin30(op30):
    return linearise_car(op30)


def test_state_count_and_names():
    assert N_STATES >= 30 and len(set(STATES)) == N_STATES


@pytest.mark.parametrize("speed", [5.0, 20.0, 40.0])
def test_straight_trim_meets_the_residual_bar_and_the_lever_rule(speed):
    op = trim_car(P, speed)
    assert op.trim.residual <= 1e-8
    Fz = op.info["Fz"]
    assert Fz.sum() == pytest.approx(P.mass * G, rel=1e-9)
    # the axle loads of a car whose CG is f behind the front axle (drag acts at ground level)
    assert Fz[2] + Fz[3] == pytest.approx(P.mass * G * P.cg_to_front / P.wheelbase, rel=1e-6)
    assert Fz[0] == pytest.approx(Fz[1], rel=1e-9)
    # the drive torque balances drag and rolling resistance
    drag = 0.5 * P.air_density * P.drag_area * speed**2
    assert op.car.drive_torque == pytest.approx((drag + P.tyre.qsy1 * P.mass * G) * P.rolling_radius, rel=0.01)
    assert abs(op.x[1]) < 1e-9 and abs(op.x[2]) < 1e-12


def test_steady_cornering_obeys_newton(op30):
    op = trim_car(P, 30.0, math.radians(30.0), guess=op30)
    assert op.trim.residual <= 1e-8
    info = op.info
    vx, vy, r = op.x[:3]
    # lateral: sum of body-axis tyre forces = m v r (steady: dv_y/dt = 0)
    assert info["Fy_body"].sum() == pytest.approx(P.mass * vx * r, rel=1e-8)
    # vertical: the loads still carry the weight; the outer (right) wheels carry more in a left turn
    assert info["Fz"].sum() == pytest.approx(P.mass * G, rel=1e-8)
    assert info["Fz"][1] > info["Fz"][0] and info["Fz"][3] > info["Fz"][2]
    # roll moment about the ground: the load transfer carries the sprung mass's inertia force at its
    # CG height, its weight shifted sideways by the roll (h' phi) and the unsprung masses' inertia
    # force, which the model passes through the roll centres
    transfer = ((info["Fz"][1] - info["Fz"][0]) * P.track_front + (info["Fz"][3] - info["Fz"][2]) * P.track_rear) / 2
    ay, phi = vx * r, op.x[3]
    h_roll = P.roll_centre_front + (P.roll_centre_rear - P.roll_centre_front) * P.sprung_cg_to_front / P.wheelbase
    h_arm = P.sprung_cg_height - h_roll
    unsprung = 2 * (P.unsprung_mass_front * P.roll_centre_front + P.unsprung_mass_rear * P.roll_centre_rear)
    expected = P.sprung_mass * ay * P.sprung_cg_height + P.sprung_mass * G * h_arm * phi + unsprung * ay
    assert transfer == pytest.approx(expected, rel=0.01)
    assert 0 < op.x[3]  # rolls with its left side up in a left turn


def test_linear_yaw_gain_equals_nonlinear_steady_cornering_within_2_percent(op30, lin30):
    """Quality bar: D - C A^-1 B against a steady-cornering trim at a small steering angle."""
    gain = dc_gain(subsystem(lin30.sys, ["steering_wheel_angle"], ["yaw_rate", "lateral_acceleration"]))
    for sw_deg in (2.0, 5.0):
        sw = math.radians(sw_deg)
        op = trim_car(P, 30.0, sw, guess=op30)
        assert op.x[2] / sw == pytest.approx(gain[0, 0], rel=0.02)
        assert op.x[0] * op.x[2] / sw == pytest.approx(gain[1, 0], rel=0.02)
    # and much closer at a really small angle (the difference is the nonlinearity)
    op = trim_car(P, 30.0, 1e-4, guess=op30)
    assert op.x[2] / 1e-4 == pytest.approx(gain[0, 0], rel=1e-4)


def test_linearisation_does_not_depend_on_the_step(op30, lin30):
    from models.linear import linearise
    from models.vehicles.handling_car import INPUTS, OUTPUTS

    other = linearise(op30.car.rhs, op30.car.outputs, op30.x, op30.u, STATES, INPUTS, OUTPUTS,
                      x_typical=np.maximum(np.abs(op30.x), 1e-3), u_typical=np.array([0.01]), rel_step=1e-3)
    scale = np.max(np.abs(lin30.sys.A))
    assert np.max(np.abs(other.sys.A - lin30.sys.A)) <= 1e-7 * scale
    assert lin30.error < 1e-8


def test_eigenvalues_are_stable_and_show_the_wheel_hop_and_body_modes(lin30):
    e = lin30.eigen
    assert np.all(e.values.real < 0)
    wn = e.natural_frequency
    # wheel hop: the unsprung mass between the suspension spring and the tyre
    hop = math.sqrt((P.spring_front + P.tyre_vertical_stiffness) / P.unsprung_mass_front)
    assert np.min(np.abs(wn - hop)) / hop < 0.1
    # body heave on the two springs in series (ride rate) per corner
    ride_f = P.spring_front * P.tyre_vertical_stiffness / (P.spring_front + P.tyre_vertical_stiffness)
    ride_r = P.spring_rear * P.tyre_vertical_stiffness / (P.spring_rear + P.tyre_vertical_stiffness)
    heave = math.sqrt(2 * (ride_f + ride_r) / P.sprung_mass)
    assert np.min(np.abs(wn - heave)) / heave < 0.15


def test_step_steer_settles_on_the_steady_cornering_state(op30):
    sw = math.radians(10.0)
    tr = simulate(op30, lambda t: sw if t > 0.2 else 0.0, 6.0, n_out=301)
    steady = trim_car(P, float(tr.x[0, -1]), sw, guess=op30)
    assert tr.x[2, -1] == pytest.approx(steady.x[2], rel=0.01)
    # the path curves left with the yaw
    assert tr.path["y"][-1] > 0 and tr.path["heading"][-1] > 0


def _ice_ratio(op, road_mu):
    amp, freq = math.radians(30.0), 0.5
    tr = simulate(op, lambda t: amp * math.sin(2 * math.pi * freq * t), 4.0, n_out=401, road_mu=road_mu,
                  drive_torque=0.0)
    mean_front = 0.5 * (tr.info["delta"][0] + tr.info["delta"][1])
    keep = tr.t >= 2.0
    t = tr.t[keep]
    M = np.column_stack([np.sin(2 * math.pi * freq * t), np.cos(2 * math.pi * freq * t), np.ones(t.size)])
    c, *_ = np.linalg.lstsq(M, mean_front[keep], rcond=None)
    return amp / math.hypot(c[0], c[1]), tr


def test_on_ice_the_road_wheels_follow_the_steering_wheel_by_the_steering_ratio():
    op = trim_car(P, 10.0)
    ratio, tr = _ice_ratio(op, 0.01)
    # the little grip left still twists the steering compliance through the trail: the measured
    # ratio is a little above the kinematic one, and tends to it as the friction vanishes
    assert P.steering_ratio < ratio < 1.015 * P.steering_ratio
    assert np.max(np.abs(tr.info["Fy"])) <= 0.0105 * np.max(tr.info["Fz"])
    ratio_low, _ = _ice_ratio(op, 0.002)
    assert ratio_low == pytest.approx(P.steering_ratio, rel=0.003)


def test_compiled_kernel_is_the_vectorised_model():
    """The time responses integrate the compiled twin (handling_kernel); it must be the same
    equations as HandlingCar.evaluate at states away from any trim (left/right differing
    cornering scales, a cornering operating point, random perturbations of every state)."""
    from dataclasses import replace

    from models.linear import jacobian
    from models.vehicles import handling_kernel as kernel

    p = replace(P, cornering_scale_front=0.9, cornering_scale_rear=1.1)
    op = trim_car(p, 25.0, math.radians(20.0))
    D = kernel.pack(op.car)
    rng = np.random.default_rng(3)
    for _ in range(30):
        x = op.x * (1 + 0.1 * rng.standard_normal(N_STATES)) + 1e-3 * rng.standard_normal(N_STATES)
        u = np.array([0.3 * rng.standard_normal()])
        np.testing.assert_allclose(kernel.rhs(x, u[0], D), op.car.rhs(x, u), rtol=1e-10, atol=1e-9)
    typical = np.maximum(np.abs(op.x), 1e-3)
    J = kernel.jacobian(op.x, op.u[0], D, typical)
    J_ref = jacobian(lambda z: op.car.rhs(z, op.u), op.x, rel_step=1e-6, typical=typical, max_halvings=0,
                     vectorized=True).J
    assert np.max(np.abs(J - J_ref)) <= 1e-7 * np.max(np.abs(J_ref))


def test_lateral_relaxation_length_grows_with_load_within_the_passenger_car_range():
    """MF 5.2 sigma_alpha = PTY1 R0 sin(2 atan(Fz/(PTY2 Fz0))): 0.3-1 m for a passenger-car tyre at its
    loads (Pacejka), growing with load up to PTY2 Fz0."""
    from models.vehicles.handling_car import HandlingCar, lateral_relaxation_length

    t = P.tyre
    loads = np.array([1000.0, 2500.0, 4000.0, 6000.0])
    sig = lateral_relaxation_length(loads, t.R0, t.Fz0)
    assert np.all(np.diff(sig) > 0)
    static = HandlingCar(P).sigma_alpha.ravel()
    assert np.all((static > 0.3) & (static < 1.0))
    assert static[0] > static[2]  # the heavier front axle relaxes over a longer distance


def _extra_lag_ms(p: CarParameters, speed: float = 30.0) -> float:
    """The complex model's yaw-rate group delay at low frequency over that of the bicycle matched to
    it in steady state (same m, J_z, f, b, i_s; C12, C34 from its steady yaw-rate and side-slip gains)."""
    from models.linear import bode
    from models.vehicles.bicycle import Bicycle

    lin = linearise_car(trim_car(p, speed))
    g = dc_gain(subsystem(lin.sys, ["steering_wheel_angle"], ["yaw_rate", "lateral_velocity"]))
    r, beta = g[0, 0], g[1, 0] / speed
    f, b, L, m = p.cg_to_front, p.cg_to_rear, p.wheelbase, p.mass
    ay = speed * r
    C12 = m * ay * b / L / (1 / p.steering_ratio - beta - f * r / speed)
    C34 = m * ay * f / L / (-beta + b * r / speed)
    bike = Bicycle(m, p.yaw_inertia, f, b, C12, C34, p.steering_ratio).state_space(speed)
    w = np.array([0.02, 0.05])
    sys = subsystem(lin.sys, ["steering_wheel_angle"], ["yaw_rate"])
    dphi = np.radians(bode(sys, w).phase_deg - bode(bike, w).phase_deg)
    return float(-dphi[1] / w[1] * 1e3)


def test_what_makes_the_phase_lag_at_low_frequency(monkeypatch):
    """The decomposition the student text quotes (30 m/s): against a bicycle matched in steady state
    the car lags by ~12 ms; the tyres' relaxation and the steering's damping behind its compliance
    each add ~8 ms, roll (camber and roll steer, acting with the body's roll) takes lag back."""
    from dataclasses import replace

    from models.vehicles import handling_car as hc

    base = _extra_lag_ms(P)
    assert 8.0 < base < 16.0
    assert base - _extra_lag_ms(replace(P, steering_damping=0.0)) > 5.0
    assert _extra_lag_ms(replace(P, anti_roll_front=1e8, anti_roll_rear=1e8)) - base > 4.0  # roll: a lead
    assert _extra_lag_ms(replace(P, toe_gain_front=0.0, toe_gain_rear=0.0)) - base > 1.0  # roll steer: a lead
    monkeypatch.setattr(hc, "lateral_relaxation_length", lambda Fz, R0, Fz0: np.full(np.shape(Fz), 1e-3))
    assert base - _extra_lag_ms(P) > 5.0


# --------------------------------------------------------------------------------------------
# heave (state 7: the sprung CG's height from static, z up), which the handling lab records and the
# 3D view draws
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("speed", [5.0, 30.0])
def test_straight_running_is_the_static_heave(speed):
    op = trim_car(P, speed)
    assert abs(op.x[STATES.index("heave")]) < 1e-6
    assert np.max(np.abs(op.x[9:13])) < 1e-6  # the wheels sit at their static travel too


def test_a_vertical_force_on_the_body_sinks_it_on_the_springs_in_series(monkeypatch):
    """A force F down on the sprung body at its CG (a load put in the car): the body sinks and pitches
    on the suspension springs in series with the tyres, k_i = k_s k_t/(k_s + k_t). The expected z and
    theta solve the body's vertical and pitch balances (with the weight's pitch moment m_s g h_s theta),
    independently of the model's integration: sum dF_i = F, sum x_i dF_i = m_s g h_s theta, dF_i = -k_i (z - x_i theta)."""
    import models.vehicles.handling_car as hc

    F = 1000.0

    class Loaded(hc.HandlingCar):
        def evaluate(self, x, u, details=True):
            dx, info = super().evaluate(x, u, details)
            dx = dx.copy()
            dx[STATES.index("heave_rate")] -= F / self.p.sprung_mass
            return dx, info

    monkeypatch.setattr(hc, "HandlingCar", Loaded)
    op = trim_car(P, 20.0)
    assert op.trim.residual <= 1e-8
    z, theta = op.x[STATES.index("heave")], op.x[STATES.index("pitch")]
    kt = P.tyre_vertical_stiffness
    ks = np.array([P.spring_front] * 2 + [P.spring_rear] * 2)
    k = ks * kt / (ks + kt)
    xs = np.array([P.sprung_cg_to_front] * 2 + [P.sprung_cg_to_front - P.wheelbase] * 2)
    # -K z + Kx theta = F;  Kx z - (Kxx - m_s g h_s) theta = 0
    M = np.array([[-k.sum(), (k * xs).sum()], [(k * xs).sum(), -(k * xs**2).sum() + P.sprung_mass * G * P.sprung_cg_height]])
    z_expected, theta_expected = np.linalg.solve(M, [F, 0.0])
    assert z < 0  # z up: a load sinks the body
    assert z == pytest.approx(z_expected, rel=1e-4)
    assert theta == pytest.approx(theta_expected, rel=1e-3)
    # about -F / sum k (the pitch moves it by a few per cent only)
    assert z == pytest.approx(-F / k.sum(), rel=0.1)


def test_steady_cornering_heaves_only_by_the_pitch_of_the_centripetal_acceleration(op30):
    """No jacking in this model (the roll-centre forces reach the axles as a vertical pair), linear springs
    alike left and right: roll and load transfer leave the body's height alone. What moves it is the
    body-x part of the centripetal acceleration, a_x = -v_y r (the car turns with a body slip angle):
    the sprung mass pitches on the axles' springs, and the uneven front and rear springs turn that
    pitch into a little heave. Expected from the statics of the symmetric parts alone,
    k_f (z - x_f theta) + k_r (z - x_r theta) = 0 (the weight still carried) and
    2 x_f k_f (z - x_f theta) + 2 x_r k_r (z - x_r theta) + m_s g h_s theta = m_s h_s a_x (pitch)."""
    op = trim_car(P, 30.0, math.radians(30.0), guess=op30)
    assert op.trim.residual <= 1e-8
    vx, vy, r = op.x[:3]
    z, theta = op.x[STATES.index("heave")], op.x[STATES.index("pitch")]
    assert op.x[3] > 0.01  # it does roll
    kt = P.tyre_vertical_stiffness
    kf, kr = (ks * kt / (ks + kt) for ks in (P.spring_front, P.spring_rear))
    xf, xr = P.sprung_cg_to_front, P.sprung_cg_to_front - P.wheelbase
    ms, hs = P.sprung_mass, P.sprung_cg_height
    M = np.array([[kf + kr, -(kf * xf + kr * xr)],
                  [2 * (xf * kf + xr * kr), -2 * (kf * xf**2 + kr * xr**2) + ms * G * hs]])
    z_expected, theta_expected = np.linalg.solve(M, [0.0, ms * hs * (-vy * r)])
    assert theta == pytest.approx(theta_expected, rel=1e-3)
    assert z == pytest.approx(z_expected, rel=1e-3)
    assert 0 < abs(z) < 2e-4  # a tenth of a millimetre at a_y = 4 m/s^2: small, as a car without jacking
