"""models.rotational checked against closed-form solutions and conservation laws it does not compute."""

from __future__ import annotations

import math

import numpy as np
import pytest

from models.rotational import (
    BACKWARD,
    FORWARD,
    FREE,
    STUCK,
    Clutch,
    ConstantTorque,
    ElastoBacklash,
    Fixed,
    Function,
    IdealGear,
    Inertia,
    Model,
    ModelError,
    QuadraticSpeedDependentTorque,
    Ramp,
    SpringDamper,
    Step,
    TableTorque,
    TimeTable,
    Torque,
)

J1, J2, ME, MK, W10 = 0.25, 1.2, 150.0, 250.0, 200.0


def two_inertia(mk=MK, command=1.0, w20=0.0):
    e = Inertia("engine", J1, w=W10)
    v = Inertia("vehicle", J2, w=w20)
    return Model([e, v, ConstantTorque("Me", e, ME), Clutch("clutch", e, v, fn_max=mk, mu=1.0, f_normalized=command)])


# ---------------------------------------------------------------------------------------------
# rigid baseline: the hand solution
# ---------------------------------------------------------------------------------------------


def test_rigid_constant_clutch_matches_hand_solution():
    res = two_inertia().simulate(2.0, dt_out=1e-3)
    ts = W10 / (MK / J2 - (ME - MK) / J1)  # derived by hand in the course text
    ws = W10 + (ME - MK) / J1 * ts
    t = res.t
    slip = t < ts
    w1 = np.where(slip, W10 + (ME - MK) / J1 * t, ws + ME / (J1 + J2) * (t - ts))
    w2 = np.where(slip, MK / J2 * t, ws + ME / (J1 + J2) * (t - ts))
    lock = [te for te, what in res.events if what == "clutch: w_rel = 0 -> stuck"]
    assert lock and lock[0] == pytest.approx(ts, rel=1e-9)
    assert np.allclose(res.w("engine"), w1, rtol=1e-6, atol=1e-6 * W10)
    assert np.allclose(res.w("vehicle"), w2, rtol=1e-6, atol=1e-6 * W10)
    assert res.energy("clutch")[-1] == pytest.approx(MK * W10 * ts / 2, rel=1e-6)
    # after lock-up: stuck, w_rel = 0, torque = (J2*Me)/(J1+J2) (derived)
    after = t > ts + 1e-9
    assert np.all(res.mode("clutch")[after] == STUCK)
    assert np.allclose(res.w_rel("clutch")[after], 0.0, atol=1e-9)
    # clutch(a=engine, b=vehicle): w_rel < 0 -> tau < 0 (pulls the engine back, pushes the vehicle)
    assert np.all(res.mode("clutch")[t < ts - 1e-9] == BACKWARD)
    assert np.allclose(res.tau("clutch")[t < ts - 1e-9], -MK)
    assert np.allclose(res.tau("clutch")[after], -J2 * ME / (J1 + J2), rtol=1e-9)


def test_clutch_that_cannot_hold_slips_again_in_the_other_direction():
    # vehicle spinning faster than the engine: forward sliding, lock, then breakaway needs > capacity
    e = Inertia("engine", 1.0, w=0.0)
    v = Inertia("vehicle", 1.0, w=10.0)
    m = Model([e, v, ConstantTorque("Me", e, 30.0), Clutch("clutch", e, v, fn_max=5.0, mu=1.0, peak=1.2)])
    res = m.simulate(3.0)
    modes = set(np.unique(res.mode("clutch")).astype(int))
    assert FORWARD in modes and BACKWARD in modes
    # needed torque to lock = J2*Me/(J1+J2) = 15 > peak*capacity = 6: never stuck for longer than an instant
    stuck_time = np.sum(np.diff(res.t)[res.mode("clutch")[:-1] == STUCK])
    assert stuck_time < 1e-9
    assert res.energy_balance()["relative_error"] < 1e-6


def test_free_clutch_transmits_nothing_and_engages_on_command():
    e = Inertia("engine", J1, w=W10)
    v = Inertia("vehicle", J2)
    m = Model([e, v, ConstantTorque("Me", e, ME),
               Clutch("clutch", e, v, fn_max=MK, mu=1.0, f_normalized=Step(1.0, 0.3))])
    res = m.simulate(1.0)
    before = res.t < 0.3 - 1e-9
    assert np.all(res.mode("clutch")[before] == FREE)
    assert np.allclose(res.tau("clutch")[before], 0.0)
    assert np.allclose(res.w("engine")[before], W10 + ME / J1 * res.t[before], rtol=1e-9)
    assert np.allclose(res.w("vehicle")[before], 0.0)


# ---------------------------------------------------------------------------------------------
# sources, gear, spring
# ---------------------------------------------------------------------------------------------


def test_quadratic_drag_source_matches_closed_form():
    k, w0, J = 0.02, 50.0, 0.5
    b = Inertia("b", J, w=w0)
    res = Model([b, QuadraticSpeedDependentTorque("drag", b, -k, 1.0, torque_direction=False)]).simulate(2.0)
    assert np.allclose(res.w("b"), w0 / (1 + k * w0 * res.t / J), rtol=1e-5)
    assert res.energy_balance()["relative_error"] < 1e-6


def test_ramp_and_table_torques_integrate_exactly():
    b = Inertia("b", 2.0)
    c = Inertia("c", 1.0)
    m = Model([b, c, Torque("ramp", b, Ramp(4.0, 1.0, 0.5)), TableTorque("table", c, [0, 1, 2], [0, 2, 0])])
    res = m.simulate(3.0)
    t = res.t
    # ramp: tau = 4*(t-0.5) on [0.5, 1.5] then 4 -> w = integral/J
    w_ramp = np.where(t < 0.5, 0, np.where(t < 1.5, 2 * (t - 0.5) ** 2, 2 + 4 * (t - 1.5))) / 2.0
    w_tab = np.where(t < 1, t**2, np.where(t < 2, 2 - (2 - t) ** 2, 2.0))
    assert np.allclose(res.w("b"), w_ramp, atol=1e-7)
    assert np.allclose(res.w("c"), w_tab, atol=1e-7)


def test_ideal_gear_reflects_inertia_and_torque():
    i = 4.0
    a = Inertia("a", 0.1)
    b = Inertia("b", 2.0)
    m = Model([a, b, ConstantTorque("T", a, 10.0), IdealGear("gear", a, b, ratio=i)])
    res = m.simulate(1.0)
    acc_a = 10.0 / (0.1 + 2.0 / i**2)  # J_b seen from a: J_b/i^2
    assert np.allclose(res.a("a"), acc_a, rtol=1e-12)
    assert np.allclose(res.w("a"), i * res.w("b"), rtol=1e-9)
    # flange_b.tau: torque acting on the gear at b = -(J_b * a_b)
    assert np.allclose(res.tau("gear"), -2.0 * acc_a / i, rtol=1e-9)


def test_spring_damper_two_mass_frequency_and_energy():
    ja, jb, c = 0.3, 1.1, 400.0
    a = Inertia("a", ja, w=1.0)
    b = Inertia("b", jb)
    res = Model([a, b, SpringDamper("s", a, b, c=c, d=0.0)]).simulate(2.0, dt_out=1e-4, rtol=1e-9, atol=1e-10)
    wr = res.w_rel("s")
    idx = np.nonzero(np.sign(wr[:-1]) * np.sign(wr[1:]) < 0)[0]
    tc = res.t[idx] - wr[idx] * (res.t[idx + 1] - res.t[idx]) / (wr[idx + 1] - wr[idx])
    f = (tc.size - 1) / (2 * (tc[-1] - tc[0]))
    assert f == pytest.approx(math.sqrt(c * (ja + jb) / (ja * jb)) / (2 * math.pi), rel=1e-4)
    e = res.kinetic + res.potential
    assert np.allclose(e, e[0], rtol=1e-7)
    # momentum: no external torque
    p = ja * res.w("a") + jb * res.w("b")
    assert np.allclose(p, ja * 1.0, rtol=1e-9)


def test_elastobacklash_with_zero_gap_is_a_spring_damper():
    def run(part):
        a = Inertia("a", 0.3, w=5.0)
        b = Inertia("b", 1.0)
        return Model([a, b, part(a, b)]).simulate(1.0)

    r1 = run(lambda a, b: SpringDamper("s", a, b, c=300.0, d=2.0))
    r2 = run(lambda a, b: ElastoBacklash("s", a, b, c=300.0, d=2.0, backlash=0.0))
    assert np.allclose(r1.w("b"), r2.w("b"), rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# backlash: the contact rules
# ---------------------------------------------------------------------------------------------


def backlash_start(mk=400.0, b=0.1, d=2.0, duration=2.0):
    """Engine - clutch - disc - ElastoBacklash - vehicle; a strong clutch so the gap opens after lock-up."""
    e = Inertia("engine", 0.25, w=150.0)
    disc = Inertia("disc", 0.005)
    v = Inertia("vehicle", 1.0)
    sh = ElastoBacklash("shaft", disc, v, c=200.0, d=d, backlash=b)
    m = Model([e, disc, v, ConstantTorque("Me", e, 100.0), Clutch("clutch", e, disc, fn_max=mk, mu=1.0), sh])
    return m.simulate(duration, dt_out=2e-4), sh


def test_backlash_no_torque_in_gap_and_never_pulls():
    res, sh = backlash_start()
    dphi = res.phi_rel("shaft")
    tau = res.tau("shaft")
    bh = sh.backlash / 2
    inside = np.abs(dphi) < bh * (1 - 1e-9)
    assert inside.any() and np.all(tau[inside] == 0.0)
    plus, minus = dphi > bh, dphi < -bh
    assert plus.any() and minus.any()
    assert np.all(tau[plus] >= 0.0) and np.all(tau[minus] <= 0.0)  # a contact only pushes
    tau_c = sh.c * (dphi - np.clip(dphi, -bh, bh))
    assert np.all(np.abs(tau) <= 2 * np.abs(tau_c) + 1e-9)  # |tau_d| <= |tau_c|
    assert res.energy_balance()["relative_error"] < 1e-4


def test_shunt_peak_is_at_first_contact_after_lockup():
    """Tip-in: the clutch is locked (engine and disc turn together), the gap is open, then the engine
    torque steps up. The driveline crosses the gap freely and the first contact is the shunt."""
    e = Inertia("engine", 0.25, w=100.0)
    disc = Inertia("disc", 0.005, w=100.0)
    v = Inertia("vehicle", 1.0, w=100.0)
    sh = ElastoBacklash("shaft", disc, v, c=200.0, d=1.0, backlash=0.1)
    m = Model([e, disc, v, Torque("Me", e, Step(100.0, 0.05)), Clutch("clutch", e, disc, fn_max=400.0, mu=1.0), sh])
    res = m.simulate(1.5, dt_out=2e-4)
    assert np.all(res.mode("clutch") == STUCK)  # locked from the start: lock-up at t = 0
    gaps = [te for te, what in res.events if what.startswith("shaft: edge")]
    first_contact = gaps[0]
    # before the contact nothing reaches the vehicle
    before = res.t < first_contact
    assert np.all(res.tau("shaft")[before] == 0.0) and np.all(res.a("vehicle")[before] == 0.0)
    # engine+disc cross half the gap (b/2 = 0.05 rad) with a = 100/0.255 from t = 0.05 (hand solution)
    assert first_contact == pytest.approx(0.05 + math.sqrt(2 * 0.05 * 0.255 / 100.0), rel=1e-6)
    k = int(np.argmax(np.abs(res.a("vehicle"))))
    end_of_contact = gaps[1] if len(gaps) > 1 else res.t[-1]
    assert first_contact <= res.t[k] <= end_of_contact
    # the shunt overshoots the steady acceleration of the locked driveline
    assert abs(res.a("vehicle")[k]) > 1.5 * 100.0 / 1.255
    assert res.energy_balance()["relative_error"] < 1e-4


def test_jerk_of_a_spring_mass_equals_the_closed_form():
    """phi = A cos(w t), w = sqrt(c/J): the jerk is d^3 phi/dt^3 = A w^3 sin(w t)."""
    b = Inertia("b", 2.0, phi=0.1)
    res = Model([b, SpringDamper("s", Fixed(), b, c=50.0)]).simulate(1.0, rtol=1e-10, atol=1e-12)
    assert np.allclose(res.jerk("b"), 0.1 * 5.0**3 * np.sin(5.0 * res.t), rtol=0, atol=1e-6)


def test_jerk_jumps_to_twice_c_times_the_impact_speed_at_a_backlash_contact():
    """A body coasting at w0 from the centre of the gap meets the flank at t = (b/2)/w0. In contact
    tau = tau_c + max(tau_c, tau_d) on the - side, = 2 tau_c while |tau_c| < |d w_rel|, so the jerk
    jumps from 0 to -2 c w0 / J (ElastoBacklash rule, hand derivative)."""
    J, c, d, bl, w0 = 0.5, 400.0, 5.0, 0.2, 3.0
    body = Inertia("body", J, w=w0)
    res = Model([body, ElastoBacklash("lash", body, Fixed(), c=c, d=d, backlash=bl)]).simulate(
        0.2, dt_out=1e-3, rtol=1e-9, atol=1e-10)
    t_hit = next(te for te, what in res.events if what == "lash: edge -b/2 -> contact -")
    # (the edge is found on the interpolant of the step that crossed it: exact to the tolerance)
    assert t_hit == pytest.approx(bl / 2 / w0, rel=1e-7)
    at = np.nonzero(res.t == t_hit)[0]
    assert at.size == 2  # the gap side and the contact side of the event
    assert res.jerk("body")[at[0]] == 0.0
    assert res.jerk("body")[at[1]] == pytest.approx(-2 * c * w0 / J, rel=1e-6)


def test_start_at_rest_with_the_lash_on_a_flank_crosses_the_whole_gap():
    """A driveline at rest with the lash against the coast flank (phi_rel = +b/2), clutch ramped from 0
    (free at t = 0): nothing may fire while nothing moves. The clutch slides (the engine is far faster)
    with M_K t/T on the disc alone, so the disc crosses the whole gap b at
    t_c = (6 T J_d b / M_K)^(1/3) with w_c = M_K t_c^2/(2 T J_d) (hand solution), the vehicle still at
    rest; then the vehicle's jerk jumps to 2 c w_c / J_2."""
    Jd, J2, MK, T, bl, c = 0.005, 1.1, 150.0, 0.3, 0.1, 150.0
    engine = Inertia("engine", 0.25, w=200.0)
    disc = Inertia("disc", Jd, phi=-bl / 2)
    vehicle = Inertia("vehicle", J2)
    shaft = ElastoBacklash("shaft", disc, vehicle, c=c, d=0.5, backlash=bl)
    model = Model([engine, disc, vehicle, ConstantTorque("Me", engine, 110.0), shaft,
                   Clutch("clutch", engine, disc, fn_max=MK, mu=1.0, f_normalized=Ramp(1.0, T))])
    assert model.initial_state()[model.sl_tw.start] == pytest.approx(bl / 2, abs=1e-15)
    res = model.simulate(0.1, dt_out=1e-3, rtol=1e-9, atol=1e-10)
    t_c = (6 * T * Jd * bl / MK) ** (1 / 3)
    w_c = MK * t_c**2 / (2 * T * Jd)
    contact = [te for te, what in res.events if what == "shaft: edge -b/2 -> contact -"]
    assert contact[0] == pytest.approx(t_c, rel=1e-6)
    before = res.t < contact[0]
    assert np.all(res.w("vehicle")[before] == 0.0)
    k = np.nonzero(res.t == contact[0])[0][-1]
    assert res.w("disc")[k] == pytest.approx(w_c, rel=1e-6)
    assert res.jerk("vehicle")[k] == pytest.approx(2 * c * w_c / J2, rel=1e-5)
    assert res.energy_balance()["relative_error"] < 1e-6


# ---------------------------------------------------------------------------------------------
# CoupledClutches-like chain: every mode, momentum on every locked group
# ---------------------------------------------------------------------------------------------


def coupled_clutches():
    J = [Inertia(f"J{k + 1}", 1.0, w=w) for k, w in enumerate([10.0, 0.0, -5.0, 0.0])]
    drive = Torque("drive", J[0], Function(lambda t: 10 * np.sin(2 * np.pi * 5 * t)))
    c1 = Clutch("clutch1", J[0], J[1], fn_max=20, mu=0.5, peak=1.1,
                f_normalized=TimeTable([0, 0.1, 0.15, 1.0, 1.05, 2], [0, 0, 1, 1, 0, 0]))
    c2 = Clutch("clutch2", J[1], J[2], fn_max=20, mu=0.5, peak=1.1, f_normalized=Step(1.0, 0.2))
    c3 = Clutch("clutch3", J[2], J[3], fn_max=4, mu=0.5, peak=1.2, f_normalized=Step(1.0, 0.3))
    return Model([*J, drive, c1, c2, c3]), J, [c1, c2, c3]


def test_coupled_clutches_visit_every_mode_and_conserve_momentum():
    model, J, clutches = coupled_clutches()
    res = model.simulate(1.5, dt_out=1e-4, rtol=1e-9, atol=1e-9)
    kinds = {what.split(": ")[1] for _, what in res.events}
    assert {"engaged -> forward", "engaged -> backward", "w_rel = 0 -> stuck", "breakaway -> backward",
            "released -> free"} <= kinds
    seen = set()
    for c in clutches:
        seen |= set(np.unique(res.mode(c.name)).astype(int))
    assert seen == {BACKWARD, STUCK, FORWARD, FREE}
    t = res.t
    drive = 10 * np.sin(2 * np.pi * 5 * t)
    # sliding torque = sign * mu * cgeo * fn, stuck torque within the limit
    for c in clutches:
        mode, tau = res.mode(c.name), res.tau(c.name)
        cap = c.mu0 * c.cgeo * c.fn_max * c.f_normalized(t)
        sl = (mode == FORWARD) | (mode == BACKWARD)
        assert np.allclose(tau[sl], mode[sl] * cap[sl], atol=1e-9)
        st = mode == STUCK
        assert np.all(np.abs(tau[st]) <= c.peak * cap[st] * (1 + 1e-6) + 1e-9)
        assert np.allclose(res.w_rel(c.name)[st], 0.0, atol=1e-7)
        assert np.all(tau[mode == FREE] == 0.0)
    # momentum of every locked group: L(t2) - L(t1) = integral of the external torques on the group
    checked = 0
    for i0, i1 in _segments(t, np.vstack([res.mode(c.name) for c in clutches])):
        key = [int(res.mode(c.name)[i0]) for c in clutches]
        groups = _groups(key)
        for g in groups:
            if len(g) < 2 or i1 - i0 < 20:
                continue
            L = sum(J[k].J * res.w(J[k].name) for k in g)
            ext = np.zeros_like(t)
            if 0 in g:
                ext += drive
            for j, c in enumerate(clutches):  # clutch j joins body j (flange a) and j+1 (flange b)
                if key[j] == STUCK:
                    continue
                if j in g and j + 1 not in g:
                    ext += res.tau(c.name)
                if j + 1 in g and j not in g:
                    ext -= res.tau(c.name)
            sl = slice(i0 + 1, i1)  # strictly inside the segment
            integral = np.trapezoid(ext[sl], t[sl])
            assert L[i1 - 1] - L[i0 + 1] == pytest.approx(integral, abs=1e-4 * (1 + abs(integral)))
            checked += 1
    assert checked >= 3
    assert res.energy_balance()["relative_error"] < 1e-6


def _segments(t, modes):
    change = np.nonzero(np.any(np.diff(modes, axis=1) != 0, axis=0) | (np.diff(t) == 0))[0]
    bounds = [0, *(change + 1).tolist(), t.size]
    return [(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b - a > 2]


def _groups(key):
    groups, cur = [], [0]
    for j, k in enumerate(key):
        if k == STUCK:
            cur.append(j + 1)
        else:
            groups.append(cur)
            cur = [j + 1]
    groups.append(cur)
    return groups


# ---------------------------------------------------------------------------------------------
# brake to ground, model errors
# ---------------------------------------------------------------------------------------------


def test_brake_to_fixed_holds_then_breaks_away():
    b = Inertia("b", 1.0)
    ground = Fixed()
    m = Model([b, Torque("T", b, Ramp(10.0, 1.0)), Clutch("brake", b, ground, fn_max=4.0, mu=1.0, peak=1.25)])
    res = m.simulate(2.0)
    t_break = next(te for te, what in res.events if what.startswith("brake: breakaway"))
    assert t_break == pytest.approx(0.5, rel=1e-6)  # 10*t = 1.25*4
    assert np.all(res.w("b")[res.t < t_break] == 0.0)
    late = res.t > t_break + 1e-9
    # sliding: J a = T - 4 (the brake takes mu*fn in the direction against motion)
    assert np.allclose(res.a("b")[late], np.minimum(10 * res.t[late], 10.0) - 4.0, atol=1e-9)


def test_each_fixed_flange_keeps_its_own_angle_in_any_order():
    """Issue 14 item 9: a spring to a Fixed flange at phi0 = 0.5 with the body at 0.5 is relaxed,
    whichever Fixed flange the component list names first."""
    for order in ((0, 1), (1, 0)):
        f = [Fixed("f1", phi0=0.0), Fixed("f2", phi0=0.5)]
        b = Inertia("b", 1.0, phi=0.5)
        res = Model([f[order[0]], f[order[1]], b, SpringDamper("s", f[1], b, c=100.0)]).simulate(0.5)
        assert res.phi_rel("s")[0] == 0.0
        assert np.max(np.abs(res.w("b"))) == 0.0


def test_body_between_two_fixed_flanges_oscillates_about_the_weighted_angle():
    """Springs c1 to a wall at phi01 and c2 to a wall at phi02: the body (start phi = 0, at rest)
    swings about phi_eq = (c1 phi01 + c2 phi02)/(c1 + c2) with omega = sqrt((c1 + c2)/J):
    phi(t) = phi_eq (1 - cos(omega t)) (hand solution)."""
    J, c1, c2, phi01, phi02 = 2.0, 30.0, 50.0, -0.2, 0.6
    for swap in (False, True):
        w1, w2 = Fixed("wall1", phi0=phi01), Fixed("wall2", phi0=phi02)
        b = Inertia("b", J)
        parts = [SpringDamper("s1", w1, b, c=c1), SpringDamper("s2", b, w2, c=c2)]
        res = Model([b, *(parts[::-1] if swap else parts)]).simulate(2.0, dt_out=1e-3, rtol=1e-9, atol=1e-10)
        phi_eq = (c1 * phi01 + c2 * phi02) / (c1 + c2)
        om = math.sqrt((c1 + c2) / J)
        assert np.allclose(res.phi("b"), phi_eq * (1 - np.cos(om * res.t)), atol=1e-6)
        assert res.phi_rel("s1")[0] == pytest.approx(0.0 - phi01)
        assert res.phi_rel("s2")[0] == pytest.approx(phi02 - 0.0)


def test_massless_body_without_inertia_is_rejected():
    a = Inertia("a", 0.0)
    b = Inertia("b", 1.0)
    with pytest.raises(ModelError, match="no inertia"):
        Model([a, b, ConstantTorque("T", a, 1.0), SpringDamper("s", a, b, c=1.0)]).simulate(1.0)


def test_fast_rhs_equals_vectorised_equations():
    res_model, J, clutches = coupled_clutches()
    mode = res_model._compile((FORWARD, STUCK, FREE))
    rhs, _ = res_model._make_rhs(mode)
    rng = np.random.default_rng(1)
    x = rng.normal(size=res_model.nx)
    x[[1, 2]] = x[1]  # consistent speeds for the stuck clutch
    assert np.allclose(rhs(0.3, x), res_model._eval(np.array([0.3]), x[:, None], mode)[:, 0], rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# the fast paths: generated right-hand side and the in-house RK45 equal their references
# ---------------------------------------------------------------------------------------------


def _backlash_chain():
    """Every kind of part the generated code handles: backlash, spring, gear, a mu table, a ramp source,
    a speed-dependent source and a brake to the ground."""
    e = Inertia("engine", 0.25, w=150.0)
    disc = Inertia("disc", 0.005)
    gin = Inertia("gear_in", 0.0)
    v = Inertia("vehicle", 2.0)
    ground = Fixed()
    parts = [e, disc, gin, v, ConstantTorque("Me", e, 100.0), Torque("ramp", disc, Ramp(5.0, 0.3)),
             Clutch("clutch", e, disc, fn_max=400.0, mu=[[0, 0.4], [10, 0.3]], peak=1.1, f_normalized=Ramp(1, 0.2)),
             ElastoBacklash("shaft", disc, gin, c=200.0, d=2.0, backlash=0.1),
             IdealGear("gear", gin, v, ratio=3.0), SpringDamper("mount", v, ground, c=5.0, d=0.1),
             Clutch("brake", v, ground, fn_max=20.0, mu=0.5),
             QuadraticSpeedDependentTorque("drag", v, -0.01, 1.0, torque_direction=False)]
    return Model(parts)


@pytest.mark.parametrize("key", [(BACKWARD, FORWARD), (FORWARD, STUCK), (STUCK, BACKWARD), (FREE, FREE)])
def test_generated_rhs_equals_vectorised_equations_in_every_backlash_regime(key):
    model = _backlash_chain()
    mode = model._compile(key)
    rhs, forces = model._make_rhs(mode)
    rng = np.random.default_rng(3)
    ix = model.sl_tw.start  # the backlash's relative angle (b/2 = 0.05)
    # in the gap; pushing contact on each side; contact that would pull; damping-limited contact
    for dphi, wrel in [(0.0, 1.0), (0.08, 3.0), (0.08, -300.0), (-0.08, -3.0), (-0.08, 300.0), (0.051, 40.0)]:
        x = rng.normal(size=model.nx) * 10
        x[ix] = dphi
        x[2] = x[1] + wrel  # gear_in (flange b) against disc (flange a)
        ref, out = model._eval(np.array([0.1]), x[:, None], mode, full=True)
        assert np.allclose(rhs(0.1, x), ref[:, 0], rtol=1e-12, atol=1e-12)
        T, a = forces(0.1, x.tolist())
        assert np.allclose(a, out["a"][:, 0], rtol=1e-12, atol=1e-12)
    assert "def rhs(t, x):" in rhs.source


def test_in_house_rk45_equals_scipy_rk45_with_events():
    from scipy.integrate import solve_ivp

    from models.rotational import _rk45

    e = Inertia("engine", 0.25, w=150.0)
    disc = Inertia("disc", 0.005)
    v = Inertia("vehicle", 1.0)
    model = Model([e, disc, v, ConstantTorque("Me", e, 100.0), Clutch("clutch", e, disc, fn_max=400.0, mu=1.0),
                   ElastoBacklash("shaft", disc, v, c=200.0, d=2.0, backlash=0.1)])
    x0 = model.initial_state()
    key, sides, x0 = model._settle(0.0, x0, None, None)
    mode = model._compile(tuple(key))
    rhs, forces = model._make_rhs(mode)
    atol = np.full(model.nx, 1e-6)
    atol[model.sl_tw] = 1e-8
    # With the events: the segment up to the first gap edge, equal to rounding. Without: 2 s straight
    # through every kink of the contact law; the same steps, and rounding differences (np.dot vs. a
    # written-out sum) amplified by the step-size control at the kinks stay far inside the tolerance.
    for events, tight in ((model._events(mode, sides, forces)[0], True), ([], False)):
        ref = solve_ivp(rhs, (0.0, 2.0), x0, method="RK45", rtol=1e-6, atol=atol, events=events or None,
                        dense_output=True)
        seg = _rk45.integrate(rhs.on_lists, 0.0, 2.0, x0.tolist(), 1e-6, atol.tolist(), np.inf, events,
                              [ev.direction for ev in events], n_read=model.n_read)
        assert seg.status == ref.status and seg.nfev == ref.nfev and len(seg.t) == ref.t.size
        rtol, atol_t = (1e-12, 1e-15) if tight else (1e-5, 1e-8)
        assert np.allclose(seg.t, ref.t, rtol=rtol, atol=atol_t)
        assert np.allclose(np.array(seg.y).T, ref.y, rtol=rtol, atol=1e-6 if not tight else 1e-12)
        tt = np.linspace(0.0, seg.t[-1], 37)[1:-1]
        assert np.allclose(_rk45.dense_states(seg, tt), ref.sol(tt), rtol=rtol, atol=1e-6 if not tight else 1e-12)
        if events:
            assert seg.status == 1 and seg.t[-1] < 0.1  # the first gap edge ends the segment
            assert seg.t[-1] == pytest.approx(ref.t_events[seg.event][0], rel=1e-12)


def test_rk45_and_scipy_method_give_the_same_simulation():
    """The default path (in-house RK45) and solve_ivp with scipy's own RK45 class agree."""
    from scipy.integrate import RK45

    def run(method):
        e = Inertia("engine", 0.25, w=150.0)
        disc = Inertia("disc", 0.005)
        v = Inertia("vehicle", 1.0)
        m = Model([e, disc, v, ConstantTorque("Me", e, 100.0), Clutch("clutch", e, disc, fn_max=400.0, mu=1.0),
                   ElastoBacklash("shaft", disc, v, c=200.0, d=2.0, backlash=0.1)])
        return m.simulate(2.0, dt_out=2e-4, method=method)

    res, ref = run("RK45"), run(RK45)  # a solver class is not "RK45": that run goes through solve_ivp
    assert len(res.events) >= 4
    assert [w for _, w in res.events] == [w for _, w in ref.events]
    assert np.allclose([t for t, _ in res.events], [t for t, _ in ref.events], rtol=1e-9, atol=1e-12)
    assert res.n_rhs == ref.n_rhs
    assert np.allclose(res.w("vehicle"), ref.w("vehicle"), rtol=1e-8, atol=1e-8)
