"""Grades a course can trust (issue 19): the answer path attacked as a hostile student would.

Overflowing units, infinite JSON numbers, and what the class view shows of numbers an older grader
stored. On the FAKE_LAB of tests/api/test_grading.py (no simulation).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from fastapi.testclient import TestClient

from backend import analytics
from tests.api.test_grading import FAKE_LAB, G, fake_lab  # noqa: F401 (fixture)
from tests.conftest import enrol

API = "/api/v1"


@pytest.fixture
def client(app):
    return TestClient(app)  # no run workers needed


@pytest.fixture
def assignment(app, client, people, fake_lab):  # noqa: F811
    teacher, alice = people["teacher"], people["alice"]
    cid = client.post(f"{API}/courses", headers=teacher.headers, json={"code": "AT1", "title": "VD"}).json()["id"]
    enrol(app, cid, alice, "student")
    r = client.post(f"{API}/courses/{cid}/assignments", headers=teacher.headers,
                    json={"lab": FAKE_LAB.id, "title": "Brakes", "max_attempts": 2})
    aid = r.json()["id"]
    r = client.put(f"{API}/assignments/{aid}/parameters/{alice.id}", headers=teacher.headers,
                   json={"values": {"mass": 1500.0, "speed": 20.0, "friction": 0.7}})
    assert r.status_code == 200, r.text
    return aid


def _attempts_used(client, aid, person) -> int:
    return client.get(f"{API}/assignments/{aid}/me", headers=person.headers).json()["attempts_used"]


def test_overflowing_answers_are_a_422_naming_each_task_and_cost_no_attempt(client, people, assignment):
    # before issue 19: 201, score 1.0, every task {"correct": true, "value": null}
    alice = people["alice"]
    for answers in ({"brake_force": "1e308 MN", "stop_time": "1e308 ks"}, {"brake_force": "1.7e308 kN"},
                    {"brake_force": "1,5×10^308 kN"}):
        r = client.post(f"{API}/assignments/{assignment}/submissions", headers=alice.headers, json={"answers": answers})
        assert r.status_code == 422, r.text
        fields = {f["field"]: f["message"] for f in r.json()["error"]["fields"]}
        assert set(fields) == {f"answers.{t}" for t in answers}
        assert all("finite" in m for m in fields.values())
    assert _attempts_used(client, assignment, alice) == 0


def test_non_finite_json_numbers_are_a_422(client, people, assignment):
    alice = people["alice"]
    for number in ("Infinity", "-Infinity", "NaN", "1e999", "1" + "0" * 400):
        r = client.post(f"{API}/assignments/{assignment}/submissions",
                        headers={**alice.headers, "Content-Type": "application/json"},
                        content='{"answers": {"brake_force": %s}}' % number)
        assert r.status_code == 422, (number, r.text)
        assert r.json()["error"]["fields"][0]["field"] == "answers.brake_force"
    assert _attempts_used(client, assignment, alice) == 0


def test_a_right_answer_still_scores(client, people, assignment):
    alice = people["alice"]
    r = client.post(f"{API}/assignments/{assignment}/submissions", headers=alice.headers,
                    json={"answers": {"brake_force": f"{1500 * 0.7 * G / 1000:.5f} kN"}})
    assert r.status_code == 201 and r.json()["results"]["brake_force"]["correct"]


def test_the_class_view_never_shows_a_stored_non_finite_number():
    # rows as the grader before issue 19 could store them (SQLite kept inf as JSON "Infinity")
    student = SimpleNamespace(id=1, username="mallory")
    row_set = SimpleNamespace(values={"mass": 1500.0, "speed": 20.0, "friction": 0.7}, roll=0,
                              reference_answers={"brake_force": 10300.5, "stop_time": math.inf})
    subs = [SimpleNamespace(attempt=1, roll=0, results={
        "brake_force": {"value": math.inf, "correct": True, "score": 1.0, "tolerance": {"rtol": 0.01, "atol": 0.0},
                        "feedback": "correct"},
        "stop_time": {"value": math.nan, "correct": False, "score": 0.0, "tolerance": {"rtol": 0.02, "atol": 0.05},
                      "feedback": "incorrect"}})]
    rows = analytics.answer_rows(FAKE_LAB, [student], {1: row_set}, {1: subs})

    def numbers(x):
        if isinstance(x, dict):
            return [n for v in x.values() for n in numbers(v)]
        if isinstance(x, list):
            return [n for v in x for n in numbers(v)]
        return [x] if isinstance(x, float) else []

    assert all(math.isfinite(n) for n in numbers(rows))
    from backend.exports import write_csv

    text = write_csv(["a", "b", "c"], [[math.inf, -math.inf, math.nan]])
    assert "inf" not in text.lower() and "nan" not in text.lower()


ELSEWHERE = [
    ("/courses/{cid}/assignments", '{"lab":"handling-linear","title":"x","tolerances":{"front_distance":{"atol":Infinity}}}',
     "tolerances.front_distance.atol"),
    ("/courses/{cid}/assignments", '{"lab":"handling-linear","title":"x","tolerances":{"front_distance":{"rtol":NaN}}}',
     "tolerances.front_distance.rtol"),
    ("/courses/{cid}/assignments", '{"lab":"handling-linear","title":"x","parameter_overrides":{"sprung_mass":Infinity}}',
     "parameter_overrides.sprung_mass"),
    ("/courses/{cid}/assignments", '{"lab":"handling-linear","title":"x","parameter_overrides":{"sprung_mass":"inf"}}',
     "parameter_overrides.sprung_mass"),
    ("/runs", '{"lab":"awd-coupling","experiment":"urban-cycle","inputs":{"cycle":"custom","custom_time":[0,Infinity],'
              '"custom_speed":[0,1]}}', "inputs.custom_time.1"),
    ("/runs", '{"lab":"awd-coupling","experiment":"urban-cycle","inputs":{"cycle":"custom","custom_time":[0,1],'
              '"custom_speed":[0,NaN]}}', "inputs.custom_speed.1"),
    ("/runs", '{"lab":"handling-linear","experiment":"straight-ahead","inputs":{"speed":Infinity}}', "inputs.speed"),
    ("/runs", '{"lab":"clutch-start","experiment":"sweep","inputs":{"variable":"clutch_ramp_time","values":[0.1,Infinity]}}',
     "inputs.values.1"),
]


def test_non_finite_numbers_elsewhere_are_a_422_naming_the_field(app, people):
    # the same pattern as the answers (a user's number meeting a comparison), checked once everywhere
    t = people["teacher"]
    with TestClient(app) as client:  # with the lifespan: POST /runs needs the run service
        cid = client.post(f"{API}/courses", headers=t.headers, json={"code": "NF1", "title": "x"}).json()["id"]
        for path, body, field in ELSEWHERE:
            r = client.post(API + path.format(cid=cid), headers={**t.headers, "Content-Type": "application/json"},
                            content=body)
            assert r.status_code == 422, (body, r.text)
            assert r.json()["error"]["fields"][0]["field"] == field


def test_a_unit_of_another_dimension_is_a_422_saying_the_unit_and_costs_no_attempt(client, people, assignment):
    alice = people["alice"]
    for answer, wanted in (("10300 N/rad", "this task wants N"), ("10300 -", "this task wants N"),
                           ("10300 kg", "this task wants N")):
        r = client.post(f"{API}/assignments/{assignment}/submissions", headers=alice.headers,
                        json={"answers": {"brake_force": answer}})
        assert r.status_code == 422, (answer, r.text)
        (field,) = r.json()["error"]["fields"]
        assert field["field"] == "answers.brake_force" and wanted in field["message"], field
    assert _attempts_used(client, assignment, alice) == 0
    # the same task with a unit of its own dimension is graded
    r = client.post(f"{API}/assignments/{assignment}/submissions", headers=alice.headers,
                    json={"answers": {"stop_time": "2,91 s", "brake_force": f"{1500 * 0.7 * G:.1f} N"}})
    assert r.status_code == 201 and r.json()["results"]["brake_force"]["correct"], r.text
