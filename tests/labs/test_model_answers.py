"""Model answers in clutch-start (issue 23.4): graded by what the model does, with each student's parameters."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from labs import model_answers
from labs.clutch_start import LAB, STARTUP_MODEL, reference_startup_document

TASK = LAB.task("startup_model")


def students(n=3):
    rng = np.random.default_rng(23)
    return [LAB.validate_parameters(LAB.generate_parameters(rng)) for _ in range(n)]


def own_startup_model(p):
    """A student's own build of the full start-up model, not the lab's: the vehicle as J2 at the clutch
    shaft (no gear, no massless gear input), other names, drawn in another order."""
    ramp = {"signal": "ramp", "height": 1, "duration": float(p.assigned_ramp_time)}
    return {"schema": "vdlab.rotational-model", "version": 1, "name": "my start-up", "components": [
        {"name": "J2", "type": "Inertia", "parameters": {"J": "$vehicle_inertia"}, "layout": {"x": 400, "y": 100}},
        {"name": "lash", "type": "ElastoBacklash", "parameters": {"c": "$shaft_stiffness", "d": "$shaft_damping",
                                                                  "b": "$backlash"}},
        {"name": "Jd", "type": "Inertia", "parameters": {"J": "$disc_inertia", "phi": "$disc_angle_coast"}},
        {"name": "K", "type": "Clutch", "parameters": {"fn_max": "$clutch_torque", "mu_pos": 1, "normal_force": ramp}},
        {"name": "J1", "type": "Inertia", "parameters": {"J": "$engine_inertia", "w": "$engine_speed_initial"}},
        {"name": "Me", "type": "ConstantTorque", "parameters": {"tau_constant": "$engine_torque"}}],
        "connections": [["Me.flange", "J1.flange_a"], ["J1.flange_b", "K.flange_a"], ["K.flange_b", "Jd.flange_a"],
                        ["Jd.flange_b", "lash.flange_a"], ["lash.flange_b", "J2.flange_a"]],
        "outputs": ["J1.w", "J2.w"], "experiment": {"stop_time": 1.0}}


def test_a_right_model_is_graded_right_for_every_students_parameters():
    for p in students():
        g = TASK.model.grade(p, own_startup_model(p))
        assert g.score == 1.0, [c["detail"] for c in g.checks]
        assert {c["name"] for c in g.checks} == {"lockup_time", "lockup_speed", "shuffle_frequency", "shunt_jerk"}


def test_numbers_from_another_student_are_graded_wrong():
    p, q = students(2)
    doc = own_startup_model(p)
    doc["components"][0]["parameters"]["J"] = STARTUP_MODEL.parameters(q)["vehicle_inertia"]  # q's J2 typed in
    assert TASK.model.grade(p, doc).score < 1.0


def test_a_model_missing_the_backlash_is_graded_wrong_saying_what_differs():
    p = students(1)[0]
    doc = own_startup_model(p)
    doc["components"][1] = {"name": "lash", "type": "SpringDamper",
                            "parameters": {"c": "$shaft_stiffness", "d": "$shaft_damping"}}
    g = TASK.model.grade(p, doc)
    assert g.score < 1.0
    details = [c["detail"] for c in g.checks]
    assert any(d.startswith("shunt") and "your model has none" in d for d in details), details
    assert "missing component: the reference model has 1 ElastoBacklash, yours 0" in details


def test_a_wrong_ramp_says_which_output_is_off_and_by_how_much():
    p = students(1)[0]
    doc = own_startup_model(p)
    doc["components"][3]["parameters"]["normal_force"]["duration"] = float(p.assigned_ramp_time) * 2
    g = TASK.model.grade(p, doc)
    lock = next(c for c in g.checks if c["name"] == "lockup_time")
    assert not lock["passed"] and "off by +" in lock["detail"] and "tolerance 1 %" in lock["detail"]


def test_the_same_model_submitted_again_is_not_simulated_again():
    p = students(1)[0]
    doc = own_startup_model(p)
    TASK.model.grade(p, doc)
    before = model_answers.simulations_run()
    moved = copy.deepcopy(doc)
    moved["components"][0]["layout"] = {"x": 10, "y": 10}  # only the drawing changed
    assert TASK.model.grade(p, moved).score == 1.0
    assert model_answers.simulations_run() == before


def test_a_teachers_reference_model_replaces_the_labs():
    p = students(1)[0]
    ref = own_startup_model(p)
    ref["components"][1] = {"name": "lash", "type": "SpringDamper", "parameters": {"c": "$shaft_stiffness"}}
    ref["experiment"] = {"stop_time": 4.0, "tolerance": 1e-5}
    assert TASK.model.grade(p, copy.deepcopy(ref), ref).score == 1.0
    assert TASK.model.grade(p, own_startup_model(p), ref).score < 1.0
    assert reference_startup_document(p)["experiment"]["stop_time"] >= 3.0


def test_a_model_that_cannot_run_is_graded_wrong_not_an_error():
    p = students(1)[0]
    doc = own_startup_model(p)
    doc["components"][2]["parameters"]["J"] = 0.0  # the disc massless between a clutch and a spring
    g = TASK.model.grade(p, doc)
    assert g.score == 0.0 and "could not be simulated" in g.checks[0]["detail"]


def test_parse_names_the_place_of_a_broken_answer():
    from models.rotational.document import DocumentInvalid

    with pytest.raises(DocumentInvalid) as err:
        STARTUP_MODEL.parse({"components": [{"name": "J1", "type": "Inertia", "parameters": {"J": "$nobody"}}]})
    assert err.value.errors[0].loc == ("components", 0, "parameters", "J")
