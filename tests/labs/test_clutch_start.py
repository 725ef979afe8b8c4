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
    assert res_b.tables[0].rows[0][0] == 0.02 and any("with_backlash" in m for m in res_b.messages)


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
    assert set(ref) == {t.id for t in LAB.tasks}
    assert all(isinstance(v, float) and math.isfinite(v) for v in ref.values())
    ramp = LAB.run("vehicle-start", P, {"clutch_ramp_time": P["assigned_ramp_time"], "duration": 3.5})
    assert ref["friction_energy_ramp"] == pytest.approx(ramp.metric("clutch_energy"), rel=1e-9)
    assert ref["friction_energy_ramp"] > ref["clutch_energy_analytic"]
    for t in LAB.tasks:
        assert t.unit and t.rtol > 0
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
