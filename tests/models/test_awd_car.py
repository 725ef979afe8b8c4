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


@pytest.mark.parametrize("mode", ["off", "on-demand", "locked", "active"])
def test_scalar_right_hand_side_equals_the_vectorised_one(mode):
    car = AwdCar().with_coupling(mode=mode)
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


# UNECE Regulation 83, Annex 4a, Appendix 1, Table 1 (elementary urban cycle): its operations as
# (kind, duration s, speed at the end km/h), typed in from the regulation, independent of ece15.csv
R83_OPERATIONS = [
    ("idle", 11, 0), ("accel", 4, 15), ("steady", 8, 15), ("decel", 2, 10), ("decel_clutch", 3, 0),
    ("idle", 21, 0), ("accel", 5, 15), ("gear", 2, 15), ("accel", 5, 32), ("steady", 24, 32),
    ("decel", 8, 10), ("decel_clutch", 3, 0), ("idle", 21, 0), ("accel", 5, 15), ("gear", 2, 15),
    ("accel", 9, 35), ("gear", 2, 35), ("accel", 8, 50), ("steady", 12, 50), ("decel", 8, 35),
    ("steady", 13, 35), ("gear", 2, 35), ("decel", 7, 10), ("decel_clutch", 3, 0), ("idle", 7, 0),
]


def test_ece15_is_regulation_83s_table_linear_between_its_breakpoints():
    from models.cycles import builtin_cycle

    t = np.cumsum([0] + [d for _, d, _ in R83_OPERATIONS])
    v = np.array([0] + [e for _, _, e in R83_OPERATIONS]) / 3.6
    # the regulation's own summary: 195 s, idling 60 s, accelerations 36 s, steady 57 s, decelerations
    # 25 s + 9 s with the clutch disengaged, gear changes 8 s
    time_of = lambda kind: sum(d for k, d, _ in R83_OPERATIONS if k == kind)  # noqa: E731
    assert t[-1] == 195 and time_of("idle") == 60 and time_of("accel") == 36 and time_of("steady") == 57
    assert time_of("decel") == 25 and time_of("decel_clutch") == 9 and time_of("gear") == 8
    cycle = builtin_cycle("ece15x4")
    assert cycle.duration == 780.0
    ref = Reference.from_cycle(cycle)
    for k in range(4):  # the reference at every breakpoint of every elementary cycle, and between them
        assert np.allclose(np.interp(t + 195 * k, ref.t, ref.v), v, atol=1e-9)
        mid = t[:-1] + 0.5 * np.diff(t) + 195 * k
        assert np.allclose(np.interp(mid, ref.t, ref.v), 0.5 * (v[1:] + v[:-1]), atol=1e-9)
    # the check points: 11.25, 6.67 and 10 km/h at 14, 26 and 93 s (linear, not a spline)
    assert np.allclose(np.interp([14.0, 26.0, 93.0], ref.t, ref.v) * 3.6, [11.25, 20 / 3, 10.0], atol=1e-9)
    assert np.abs(ref.a).max() == pytest.approx(15 / 3.6 / 4)  # 1.04 m/s^2, the regulation's largest
    # distance of one elementary cycle: the trapezoids of the table (1018.3 m), the regulation's
    # rounded "theoretical distance 1.013 km" within 1 %
    one = float(np.interp(195.0, ref.t, ref.s))
    assert one == pytest.approx(float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t))), rel=1e-9)
    assert one == pytest.approx(1013.0, rel=0.01)
    assert ref.stops() == 12  # three stops in each elementary cycle
    # the reference the model outputs is this trace; the driver smooths only what it aims at
    sim = AwdSimulation(AwdCar(), ref, Route.build([], ref.s[-1] + 200.0))
    times = np.array([14.0, 26.0, 93.0, 450.0])
    x = np.stack([sim.initial_state(tt) for tt in times], axis=1)
    _, out = sim.core(times, x, np.zeros(times.size, dtype=int), outputs=True)
    assert np.allclose(out["v_ref"], np.interp(times, ref.t, ref.v), atol=1e-12)


def test_a_run_is_the_same_on_any_output_grid_and_a_window_from_its_state_repeats_it():
    car = AwdCar().with_coupling(mode="on-demand")
    corner = Corner(20.0, 5.0, 10.0, 10.0, 1)

    def sim():
        return sim_for(car, [0, 3, 9, 14, 20, 30], [0, 0, 30 / 3.6, 30 / 3.6, 0, 0], corners=[corner])

    coarse, fine = sim().run(0.0, 30.0, 0.1), sim().run(0.0, 30.0, 0.02)
    assert np.array_equal(coarse.states, fine.states[:, ::5])  # bit for bit: LSODA interpolates to outputs
    # a window from a shift time, started from the state the whole run had there, is that run
    t0 = sorted(coarse.segment_states)[2]
    window = sim().run(t0, 30.0, 0.05, x0=coarse.segment_state(t0), extra_times=[25.0])
    k = np.searchsorted(coarse.t, 25.0 - 1e-9)
    assert np.allclose(window.extra[:, 0], coarse.states[:, k], rtol=0, atol=1e-12)


def test_coupling_friction_power_is_never_negative_stuck_or_slipping():
    """Locked (stuck nearly always) and on demand (slipping, engaging) over a start, a corner and a
    stop: the coupling's loss power is >= 0 at every sample and its integral closes the balance."""
    corner = Corner(40.0, 6.0, 14.0, 12.0, 1)
    for mode in ("locked", "on-demand"):
        res = sim_for(AwdCar().with_coupling(mode=mode), [0, 8, 20, 25], [0, 7, 7, 0], corners=[corner]).run(0, 25, 0.01)
        assert res.outputs["P_coupling"].min() >= 0.0, mode
        assert energy_balance(AwdCar().with_coupling(mode=mode), res)["relative_error"] < 1e-3
