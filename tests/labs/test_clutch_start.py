"""The clutch-start lab: the issue's quality bars, checked against hand formulas and balances."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from labs import get_lab
from labs.clutch_start import DISC_INERTIA_FRACTION, LAB, vehicle_inertia

P = LAB.default_parameters()


def j2(p=P):
    return p["vehicle_mass"] * p["wheel_radius"] ** 2 / p["gear_ratio"] ** 2


def hand_baseline(p=P):
    J1, J2, Me, MK, w10 = p["engine_inertia"], j2(p), p["engine_torque"], p["clutch_torque"], p["engine_speed_initial"]
    ts = w10 / (MK / J2 - (Me - MK) / J1)
    return ts, w10 + (Me - MK) / J1 * ts, MK * w10 * ts / 2


def test_registered_and_texts_have_the_three_sections():
    assert get_lab("clutch-start") is LAB
    texts = LAB.texts()
    assert {"explore", "execute", "evaluate"} <= set(texts)
    assert "$$" in texts["explore"] and "t_s" in texts["execute"]


def test_rigid_constant_torque_equals_hand_solution():
    res = LAB.run("vehicle-start", P, {"duration": 2.0})
    ts, ws, W = hand_baseline()
    assert res.metric("lockup_time") == pytest.approx(ts, rel=1e-6)
    assert res.metric("clutch_energy") == pytest.approx(W, rel=1e-6)
    d = res.dataset("time")
    t = d.x.values
    J1, J2, Me = P["engine_inertia"], j2(), P["engine_torque"]
    w1 = np.where(t < ts, P["engine_speed_initial"] + (Me - P["clutch_torque"]) / J1 * t, ws + Me / (J1 + J2) * (t - ts))
    w2 = np.where(t < ts, P["clutch_torque"] / J2 * t, ws + Me / (J1 + J2) * (t - ts))
    scale = P["engine_speed_initial"]
    assert np.allclose(d.get("omega_1").values, w1, rtol=1e-6, atol=1e-6 * scale)
    assert np.allclose(d.get("omega_2").values, w2, rtol=1e-6, atol=1e-6 * scale)
    assert np.allclose(d.get("omega_1_analytic").values, w1, rtol=1e-9, atol=1e-9 * scale)
    assert np.allclose(d.get("vehicle_speed").values, w2 * P["wheel_radius"] / P["gear_ratio"], rtol=1e-6, atol=1e-6)
    # reference answers of the analytical tasks are the same numbers
    ref = LAB.reference_answers(P)
    assert ref["vehicle_inertia"] == pytest.approx(J2, rel=1e-12)
    assert ref["lockup_time_analytic"] == pytest.approx(ts, rel=1e-12)
    assert ref["lockup_speed"] == pytest.approx(ws, rel=1e-12)
    assert ref["clutch_energy_analytic"] == pytest.approx(W, rel=1e-12)


def test_free_engine_before_engagement_then_hand_solution():
    te = 0.3
    res = LAB.run("vehicle-start", P, {"clutch_engage_time": te, "duration": 2.0})
    J1, J2, Me, MK = P["engine_inertia"], j2(), P["engine_torque"], P["clutch_torque"]
    w1e = P["engine_speed_initial"] + Me / J1 * te  # the engine revs up freely until the clutch engages
    ts = w1e / (MK / J2 - (Me - MK) / J1)
    assert res.metric("lockup_time") == pytest.approx(te + ts, rel=1e-6)
    assert res.metric("clutch_energy") == pytest.approx(MK * w1e * ts / 2, rel=1e-6)
    d = res.dataset("time")
    assert np.allclose(d.get("omega_1").values, d.get("omega_1_analytic").values, rtol=1e-6, atol=1e-4)
    assert np.allclose(d.get("omega_2").values, d.get("omega_2_analytic").values, rtol=1e-6, atol=1e-4)


CONFIGS = [
    {},
    {"flexible_shaft": True},
    {"flexible_shaft": True, "with_backlash": True},
    {"clutch_ramp_time": 0.7, "clutch_engage_time": 0.3},
    {"road_load": True},
    {"road_load": True, "with_backlash": True, "clutch_ramp_time": 1.0, "duration": 4.0},
]


@pytest.mark.parametrize("inputs", CONFIGS)
def test_energy_balance_closes(inputs):
    res = LAB.run("vehicle-start", P, inputs)
    assert res.metric("energy_balance_error") < 1e-4
    assert res.metric("lockup_time") is not None


def test_shuffle_frequency_matches_two_mass_formula():
    p = {**P, "shaft_damping": 0.05}
    res = LAB.run("vehicle-start", p, {"flexible_shaft": True, "duration": 4.0})
    J1, J2, c = p["engine_inertia"], j2(p), p["shaft_stiffness"]
    f0 = math.sqrt(c * (J1 + J2) / (J1 * J2)) / (2 * math.pi)
    assert res.metric("shuffle_frequency") == pytest.approx(f0, rel=0.02)
    # the small disc inertia J_d is the only difference: with it the match is much closer
    J1d = J1 * (1 + DISC_INERTIA_FRACTION)
    assert res.metric("shuffle_frequency") == pytest.approx(math.sqrt(c * (J1d + J2) / (J1d * J2)) / (2 * math.pi), rel=2e-3)


def test_backlash_contact_rules_in_the_lab():
    res = LAB.run("vehicle-start", {**P, "clutch_torque": 400.0}, {"with_backlash": True, "flexible_shaft": True})
    d = res.dataset("time")
    twist, tau = d.get("shaft_twist").values, d.get("shaft_torque").values
    bh = P["backlash"] / 2
    inside = np.abs(twist) < bh * (1 - 1e-9)
    assert inside.any()
    assert np.allclose(tau[inside], 0.0, atol=1e-9)
    assert np.all(tau[twist > bh] >= -1e-9) and np.all(tau[twist < -bh] <= 1e-9)
    assert res.metric("energy_balance_error") < 1e-4


def test_clutch_that_cannot_lock_gives_none_with_note():
    # capacity below Me*J2/(J1+J2): the engine keeps racing ahead of the vehicle
    p = {**P, "clutch_torque": 50.0}
    res = LAB.run("vehicle-start", p, {"duration": 2.0})
    m = res.metrics["lockup_time"]
    assert m.value is None and "never locks" in m.note
    assert LAB.reference_answers(p)["lockup_time_analytic"] is None
    res0 = LAB.run("vehicle-start", {**P, "clutch_torque": 0.0}, {"flexible_shaft": True, "duration": 1.0})
    assert res0.metrics["lockup_time"].value is None and res0.metrics["lockup_time"].note
    assert res0.metrics["shuffle_frequency"].value is None


@pytest.mark.parametrize("field,value", [("vehicle_mass", -1.0), ("engine_inertia", 0.0), ("wheel_radius", 0.0),
                                         ("shaft_stiffness", 0.0), ("backlash", -0.01), ("clutch_torque", -5.0),
                                         ("gear_ratio", float("nan"))])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValidationError) as err:
        LAB.run("vehicle-start", {**P, field: value}, {})
    assert field in {e["loc"][0] for e in err.value.errors()}


def test_bad_inputs_name_the_field():
    with pytest.raises(ValidationError) as err:
        LAB.run("vehicle-start", P, {"duration": -1})
    assert err.value.errors()[0]["loc"] == ("duration",)
    with pytest.raises(ValidationError) as err:
        LAB.run("sweep", P, {"variable": "shaft_stiffness", "values": [100.0, 0.0]})
    assert err.value.errors()[0]["loc"] == ("values",)
    with pytest.raises(ValidationError):
        LAB.run("sweep", P, {"values": list(range(26))})


def test_generated_parameters_give_realistic_starts():
    rng = np.random.default_rng(7)
    for _ in range(200):
        p = LAB.generate_parameters(rng)
        ts, _, _ = hand_baseline(p)
        assert 0.3 <= ts <= 3.0
        J1, J2 = p["engine_inertia"], j2(p)
        f = math.sqrt(p["shaft_stiffness"] * (J1 + J2) / (J1 * J2)) / (2 * math.pi)
        assert 2.0 <= f <= 8.0
        assert "assigned_ramp_time" in p


def test_sweep_returns_one_dataset_per_value_and_a_table():
    values = [0.0, 0.5, 1.0]
    res = LAB.run("sweep", P, {"variable": "clutch_ramp_time", "values": values, "duration": 3.0})
    assert [d.name for d in res.datasets] == ["time"] * 3
    assert [d.meta["sweep_value"] for d in res.datasets] == values
    table = res.tables[0]
    assert table.name == "sweep" and table.columns[0] == "clutch_ramp_time" and len(table.rows) == 3
    col = table.columns.index("clutch_energy")
    energies = [row[col] for row in table.rows]
    assert energies[0] == pytest.approx(hand_baseline()[2], rel=1e-6)
    assert energies[0] < energies[1] < energies[2]  # a slower clutch burns more energy
    res_b = LAB.run("sweep", P, {"variable": "backlash", "values": [0.02, 0.08]})
    assert res_b.tables[0].rows[0][0] == 0.02 and any("backlash" in m.lower() and "switched on" in m for m in res_b.messages)


def test_declared_signals_plots_and_animation_exist():
    exp = LAB.experiment("vehicle-start")
    res = LAB.run("vehicle-start", P, {"with_backlash": True})
    d = res.dataset("time")
    names = {s.name for s in d.series}
    assert {s.name for s in exp.signals} - names == {"omega_1_analytic", "omega_2_analytic"}
    assert set(exp.animation.signals.values()) <= names
    for plot in exp.plots:
        assert set(plot.y) - {"omega_1_analytic", "omega_2_analytic"} <= names
    assert {m.name for m in exp.metrics} == set(res.metrics)
    assert {c["id"] for c in LAB.diagram} >= {"engine", "clutch", "shaft", "gear", "vehicle"}


def test_task_references_are_finite_and_come_from_the_simulation():
    ref = LAB.reference_answers(P)
    assert set(ref) == {t.id for t in LAB.tasks if t.kind != "model"}  # model answers: graded by simulation
    assert all(isinstance(v, float) and math.isfinite(v) for v in ref.values())
    ramp = LAB.run("vehicle-start", P, {"clutch_ramp_time": P["assigned_ramp_time"], "duration": 3.5})
    assert ref["friction_energy_ramp"] == pytest.approx(ramp.metric("clutch_energy"), rel=1e-9)
    assert ref["friction_energy_ramp"] > ref["clutch_energy_analytic"]
    for t in LAB.tasks:
        assert t.kind == "model" or (t.unit and t.rtol > 0)
    assert vehicle_inertia(LAB.validate_parameters(P)) == pytest.approx(j2())


@pytest.mark.parametrize("experiment, inputs", [
    ("vehicle-start", {"clutch_ramp_time": 5e-324, "road_load": True}),
    ("sweep", {"variable": "clutch_ramp_time", "values": [0.0, 1e-9]}),
])
def test_a_ramp_too_short_to_resolve_is_refused_naming_the_field(experiment, inputs):
    with pytest.raises(ValidationError) as err:
        LAB.run(experiment, {}, inputs)
    assert "ramp time must be 0 (a step) or at least" in str(err.value)
    assert ("clutch_ramp_time" if experiment == "vehicle-start" else "values") in str(err.value)


# ---------------------------------------------------------------------------------------------
# Issue 14 item 11: the shunt is measured at the backlash contact, and backlash changes it
# ---------------------------------------------------------------------------------------------


def _take_up_by_hand(p, b, ramp):
    """Ramped clutch from t = 0, lash on the coast flank: the clutch slides (engine far faster) and its
    torque M_K t/T turns the disc J_d alone through the whole gap b, the vehicle at rest:
    t_c = (6 T J_d b / M_K)^(1/3), w_c = M_K t_c^2 / (2 T J_d); the ElastoBacklash law then starts with
    tau = 2 c (phi_diff - b/2), so the jerk jumps to 2 c w_c / J_2."""
    Jd = DISC_INERTIA_FRACTION * p["engine_inertia"]
    t_c = (6 * ramp * Jd * b / p["clutch_torque"]) ** (1 / 3)
    w_c = p["clutch_torque"] * t_c**2 / (2 * ramp * Jd)
    return t_c, w_c, 2 * p["shaft_stiffness"] * w_c / j2(p)


def _first_contact(d) -> int:
    """Index of the first output point in contact: the gap position reaches +b/2 (drive flanks) and the
    jerk is no longer zero (inside the gap the vehicle feels no torque at all)."""
    gap, jerk = d.get("backlash_gap").values, d.get("jerk_2").values
    k = int(np.nonzero(jerk != 0.0)[0][0])
    assert gap[k] == pytest.approx(np.max(np.abs(gap)), rel=1e-12) and gap[k] > 0
    return k


def test_ramped_start_shunt_is_the_jerk_at_the_take_up_contact_and_grows_with_backlash():
    ramp = P["assigned_ramp_time"]
    inputs = {"flexible_shaft": True, "with_backlash": True, "clutch_ramp_time": ramp, "duration": 3.0}
    jerks, accels, peaks = [], [], []
    for b in (0.02, 0.05, 0.1, 0.2):
        res = LAB.run("vehicle-start", {**P, "backlash": b}, inputs)
        t_c, w_c, jerk_c = _take_up_by_hand(P, b, ramp)
        d = res.dataset("time")
        t, jerk, w2, phi2 = d.x.values, d.get("jerk_2").values, d.get("omega_2").values, d.get("phi_2").values
        k = _first_contact(d)  # the first point in contact (the contact side of the event)
        assert t[k] == pytest.approx(t_c, rel=1e-4)  # the lab integrates with rtol 1e-5
        # nothing reaches the vehicle before (to the tolerance of the step that crossed the edge)
        assert np.all(np.abs(w2[:k]) < 1e-4) and np.all(np.abs(phi2[:k]) < 1e-6)
        assert jerk[k] == pytest.approx(jerk_c, rel=1e-3)
        assert res.metric("shunt_jerk") >= jerk[k] * (1 - 1e-9)  # the peak of the contact window
        jerks.append(res.metric("shunt_jerk"))
        accels.append(res.metric("shunt_acceleration"))
        peaks.append(res.metric("peak_alpha_2"))
    assert all(a < b for a, b in zip(jerks, jerks[1:]))  # the effect of backlash on shunt magnitude
    assert all(a < b for a, b in zip(accels, accels[1:]))
    assert max(peaks) - min(peaks) < 1e-3 * max(peaks)  # the overall peak is the ramp, not the shunt


def test_lash_in_the_centre_crosses_half_the_gap():
    ramp, b = 0.5, 0.1
    res = LAB.run("vehicle-start", {**P, "backlash": b}, {"with_backlash": True, "clutch_ramp_time": ramp,
                                                          "lash_at_start": "centre"})
    t_c, _, _ = _take_up_by_hand(P, b / 2, ramp)
    d = res.dataset("time")
    assert d.get("backlash_gap").values[0] == 0.0
    assert d.x.values[_first_contact(d)] == pytest.approx(t_c, rel=1e-4)


def test_no_backlash_no_shunt_metric():
    res = LAB.run("vehicle-start", P, {"flexible_shaft": True})
    assert res.metric("shunt_jerk") is None and res.metrics["shunt_jerk"].note
    assert res.metric("shunt_acceleration") is None


def test_a_strong_clutch_reopens_the_gap_after_lock_up_and_the_engine_closes_it():
    """Lock-up shunt (course figure 6): if the clutch held far more than the locked driveline needs, the
    shaft torque swings below zero after lock-up, the gap opens, and engine + disc (now one body)
    close it again. Momentum of the locked driveline: with no external load the drive flanks meet
    again, and the total angular momentum J1 w1 + J_d w_d + J2 w2 grows exactly by M_e t."""
    p = {**P, "clutch_torque": 250.0, "backlash": 0.1}
    res = LAB.run("vehicle-start", p, {"with_backlash": True, "clutch_ramp_time": 0.3, "duration": 1.5})
    lock = res.metric("lockup_time")
    d = res.dataset("time")
    t, gap, alpha = d.x.values, d.get("backlash_gap").values, d.get("alpha_2").values
    bh = p["backlash"] / 2
    after = t > lock + 1e-9
    opened = after & (np.abs(gap) < bh * (1 - 1e-6))
    assert opened.any()  # the gap opened after lock-up...
    assert np.any(after & (t > t[opened][0]) & (gap == bh))  # ...and the drive flanks met again
    # the engine-side impact gives a larger acceleration peak than the take-up contact of the disc
    k = _first_contact(d)
    Jd_ = DISC_INERTIA_FRACTION * P["engine_inertia"]
    half = math.pi / math.sqrt(p["shaft_stiffness"] * (1 / Jd_ + 1 / j2(p)))
    take_up = (t >= t[k]) & (t <= t[k] + half)
    assert res.metric("shunt_acceleration") > 2 * np.max(np.abs(alpha[take_up]))
    J1, Jd, J2 = P["engine_inertia"], DISC_INERTIA_FRACTION * P["engine_inertia"], j2(p)
    w1, w2 = d.get("omega_1").values, d.get("omega_2").values
    t = d.x.values
    after = t > lock + 1e-9
    # after lock-up the disc turns with the engine: L = (J1 + Jd) w1 + J2 w2 = L(lock) + Me (t - lock)
    L = (J1 + Jd) * w1 + J2 * w2
    k0 = np.nonzero(after)[0][0]
    assert np.allclose(L[after], L[k0] + P["engine_torque"] * (t[after] - t[k0]), rtol=1e-5)


def test_the_backlash_sweep_the_text_names_shows_the_shunt_growing():
    """The text's recipe: sweep backlash with a ramped clutch and read shunt_jerk in the table."""
    values = [0.02, 0.06, 0.1]
    res = LAB.run("sweep", P, {"variable": "backlash", "values": values, "flexible_shaft": True,
                               "clutch_ramp_time": P["assigned_ramp_time"]})
    table = res.tables[0]
    col = table.columns.index("shunt_jerk")
    assert table.units[col] == "rad/s^3"
    jerks = [row[col] for row in table.rows]
    assert all(a < b for a, b in zip(jerks, jerks[1:]))
    hand = [_take_up_by_hand(P, b, P["assigned_ramp_time"])[2] for b in values]
    assert all(j >= h * (1 - 1e-3) for j, h in zip(jerks, hand))  # at least the jump at the contact
    texts = {k: v.lower().replace("_", " ") for k, v in LAB.texts().items()}  # ids or labels, either way
    assert "shunt" in texts["evaluate"] and "lash at start" in texts["explore"] and "backlash" in texts["evaluate"]


@pytest.mark.parametrize("experiment, inputs", [
    ("vehicle-start", {"duration": 1.0}),
    ("vehicle-start", {"flexible_shaft": True, "with_backlash": True, "clutch_ramp_time": 0.3, "duration": 1.5}),
    ("sweep", {"variable": "backlash", "values": [0.0, 0.1], "flexible_shaft": True, "with_backlash": True,
               "duration": 1.0}),
])
def test_declared_output_size_is_a_close_lower_bound_of_the_real_one(experiment, inputs):
    """The up-front output check (issue 8.3) must never refuse a run that fits: the declared size is at
    most the real one, and close to it (within 15 %: some switches add two signals)."""
    exp = LAB.experiment(experiment)
    params = LAB.validate_parameters({})
    declared = exp.expected_points(params, exp.inputs.model_validate(inputs))
    real = LAB.run(experiment, {}, inputs).n_points()
    assert declared <= real <= 1.15 * declared
