"""The AWD car model on short manoeuvres, against formulas it did not produce: steady road load,
a friction-element coupling, a start and a stop, the energy balance."""

import numpy as np
import pytest

from models.cycles import Corner, Cycle, Reference, Route
from models.vehicles.awd_car import (GRAVITY, I_W, N_DYN, N_STATES, AwdCar, AwdSimulation, energy_balance)


def sim_for(car, time, speed, corners=(), patch=None):
    ref = Reference.from_cycle(Cycle("test", np.asarray(time, float), np.asarray(speed, float)))
    route = Route.build(list(corners), ref.s[-1] + 200.0, patch=patch)
    return AwdSimulation(car, ref, route)


def test_scalar_right_hand_side_equals_the_vectorised_one():
    car = AwdCar().with_coupling(mode="on-demand")
    sim = sim_for(car, [0, 10, 30, 40], [0, 12, 12, 0], corners=[Corner(60.0, 10.0, 20.0, 20.0, 1)])
    rng = np.random.default_rng(7)
    for _ in range(40):
        t = rng.uniform(0, 40)
        x = sim.initial_state(t)
        x[:N_DYN] += rng.normal(0, 1, N_DYN) * np.r_[1, 1, 0.05, 0.5, 0.3, 0.1, [1] * 4, [0.02] * 8, 50, 0.05, 5, 1, 1]
        g = int(rng.integers(0, 5))
        a = np.asarray(sim._rhs_scalar(x, t, g))
        b = sim._rhs_vectorised(x, t, g)
        assert np.allclose(a, b, rtol=1e-12, atol=1e-9 * np.abs(b).max())


def test_steady_cruise_engine_torque_is_the_road_load():
    car = AwdCar().with_coupling(mode="off")
    v = 50 / 3.6
    sim = sim_for(car, [0, 15, 60], [0, v, v])
    res = sim.run(0.0, 60.0, 0.5)
    k = -1
    assert res.state("vx")[k] == pytest.approx(v, abs=0.01)
    road = 0.5 * car.air_density * car.drag_area * v**2 + car.rolling_coefficient() * car.mass * GRAVITY
    dl = car.driveline
    i_g = dl.gearbox.ratios[res.gear[k] - 1]
    expected = road * car.wheel_radius / (i_g * dl.front.ratio * dl.gearbox.efficiency * dl.front.efficiency)
    assert res.outputs["engine_torque"][k] == pytest.approx(expected, rel=2e-3)


def test_start_and_stop_without_oscillation_or_rolling_back():
    car = AwdCar().with_coupling(mode="on-demand")
    sim = sim_for(car, [0, 3, 9, 14, 20, 30], [0, 0, 30 / 3.6, 30 / 3.6, 0, 0])
    res = sim.run(0.0, 30.0, 0.01)
    t, vx = res.t, res.state("vx")
    w = res.states[I_W:I_W + 4]
    assert w.min() > -0.01  # rad/s: no wheel turns backwards (3 mm/s at the tread at most)
    # the cycle reaches 0 at a constant deceleration (linear, as regulations define it): the body
    # rocks back on the tyres' carcass and the pitch as it stops, by millimetres per second only
    assert vx.min() > -0.01
    stopped = t > 21.0  # a second after the cycle's stop
    assert np.abs(vx[stopped]).max() < 0.003
    # no ringing at the stop: the longitudinal acceleration changes sign at most twice after it
    a = np.gradient(vx, t)
    near = (t > 19.0) & (t < 23.0)
    sign_changes = np.count_nonzero(np.diff(np.sign(np.where(np.abs(a[near]) > 0.02, a[near], 0.0)[np.abs(a[near]) > 0.02])))
    assert sign_changes <= 2
    eb = energy_balance(car, res)
    assert eb["relative_error"] < 1e-3


def test_locked_coupling_ties_the_propshafts_and_off_carries_nothing():
    corner = Corner(40.0, 6.0, 14.0, 12.0, 1)
    locked = sim_for(AwdCar().with_coupling(mode="locked"), [0, 8, 20, 25], [0, 7, 7, 0], corners=[corner]).run(0, 25, 0.05)
    dw = locked.outputs["prop_speed_difference"]
    cp = AwdCar().driveline.coupling
    # the plates stick: the shafts turn together but for the twist of their compliance (T/k_t), in
    # the corner too (where front and rear paths differ); the loss is the damper's only (no slip)
    twist = locked.state("coupling_twist")
    assert np.abs(cp.stiffness * twist + cp.damping * dw).max() < cp.capacity
    assert np.allclose(locked.outputs["P_coupling"], cp.damping * locked.outputs["coupling_twist_rate"] ** 2)
    assert np.abs(dw).max() < 0.2  # rad/s
    assert np.abs(locked.outputs["coupling_torque"]).max() > 20.0  # and it carries torque (wind-up)
    off = sim_for(AwdCar().with_coupling(mode="off"), [0, 8, 20, 25], [0, 7, 7, 0], corners=[corner]).run(0, 25, 0.05)
    assert np.all(off.outputs["coupling_torque"] == 0.0)
    assert np.all(off.outputs["rear_axle_torque"] == 0.0)
    assert np.abs(off.outputs["prop_speed_difference"]).max() > 0.05  # the shafts are free to differ


def test_kernels_compile_without_a_writable_cache(monkeypatch):
    """A read-only install with no user cache directory: numba finds no cache location and refuses
    cache=True; models.jit then compiles without caching instead of failing at import."""
    import warnings

    from numba.core import caching

    from models.jit import njit_cached

    monkeypatch.setattr(caching.CacheImpl, "_locator_classes", [])

    def twice(x):
        return 2.0 * x

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        compiled = njit_cached(twice)
    assert compiled(1.5) == 3.0
    assert any("cannot cache" in str(w.message) for w in caught)


def test_compiled_jacobian_matches_differences_of_the_vectorised_model():
    """The solver's compiled Jacobian against central differences of :meth:`AwdSimulation.core`
    (the readable numpy model, not the compiled twin)."""
    car = AwdCar().with_coupling(mode="on-demand")
    sim = sim_for(car, [0, 10, 30, 40], [0, 12, 12, 0], corners=[Corner(60.0, 10.0, 20.0, 20.0, 1)])
    rng = np.random.default_rng(3)
    for t in (5.0, 18.0, 33.0):
        x = sim.initial_state(t)
        x[:N_DYN] += rng.normal(0, 1, N_DYN) * np.r_[0.3, 0.3, 0.02, 0.2, 0.1, 0.05, [0.5] * 4, [0.01] * 8, 20, 0.02, 2, 0.5, 0.5]
        J = sim._jac(x, t, 1)
        h = 1e-6 * np.maximum(np.abs(x[:N_DYN]), 1e-2)
        X = np.repeat(x[:, None], 2 * N_DYN, axis=1)
        X[np.arange(N_DYN), np.arange(N_DYN)] += h
        X[np.arange(N_DYN), N_DYN + np.arange(N_DYN)] -= h
        F = sim.core(t, X, 1)
        J_ref = (F[:, :N_DYN] - F[:, N_DYN:]) / (2 * h)
        scale = np.abs(J_ref).max(axis=1, keepdims=True) + 1e-6
        assert np.all(np.abs(J[:, :N_DYN] - J_ref) <= 1e-3 * scale)
        assert np.all(J[:, N_DYN:] == 0.0)  # nothing depends on an energy integral
