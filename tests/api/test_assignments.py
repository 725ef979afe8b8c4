"""Assignments, the student's view, submissions, teacher views and the authorisation matrix."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from backend.db.tables import Submission
from tests.api.test_grading import FAKE_LAB, G, fake_lab  # noqa: F401 (fixture)
from tests.conftest import enrol

API = "/api/v1"


@pytest.fixture
def client(app):
    # no run workers needed: skip the lifespan (and its process pool)
    return TestClient(app)


@pytest.fixture
def course(app, client, people):
    r = client.post(f"{API}/courses", headers=people["teacher"].headers, json={"code": "VD1", "title": "VD"})
    assert r.status_code == 201, r.text
    cid = r.json()["id"]
    enrol(app, cid, people["alice"], "student")
    enrol(app, cid, people["bob"], "student")
    return cid


@pytest.fixture
def other_course(app, client, people):
    r = client.post(f"{API}/courses", headers=people["other_teacher"].headers, json={"code": "OT1", "title": "other"})
    return r.json()["id"]


def create(client, person, course_id, **body):
    body = {"lab": FAKE_LAB.id, "title": "Brakes", **body}
    return client.post(f"{API}/courses/{course_id}/assignments", headers=person.headers, json=body)


@pytest.fixture
def assignment(client, people, course, fake_lab):
    r = create(client, people["teacher"], course, max_attempts=3, description="stop it")
    assert r.status_code == 201, r.text
    return r.json()


def set_values(client, people, aid, person, **values):
    r = client.put(f"{API}/assignments/{aid}/parameters/{person.id}", headers=people["teacher"].headers,
                   json={"values": values})
    assert r.status_code == 200, r.text
    return r.json()


def submit(client, aid, person, answers):
    return client.post(f"{API}/assignments/{aid}/submissions", headers=person.headers, json={"answers": answers})


def err_fields(r):
    return {f["field"]: f["message"] for f in r.json()["error"]["fields"]}


# --------------------------------------------------------------------------------------------
# creating and changing assignments
# --------------------------------------------------------------------------------------------


def test_create_get_list_patch(client, people, course, assignment):
    assert assignment["lab"] == FAKE_LAB.id and assignment["max_attempts"] == 3 and assignment["course_id"] == course
    aid = assignment["id"]
    r = client.get(f"{API}/assignments/{aid}", headers=people["alice"].headers)
    assert r.status_code == 200 and r.json()["title"] == "Brakes"
    r = client.get(f"{API}/courses/{course}/assignments", headers=people["teacher"].headers)
    assert r.json()["total"] == 1 and r.json()["items"][0]["id"] == aid
    r = client.patch(f"{API}/assignments/{aid}", headers=people["teacher"].headers,
                     json={"title": "Brakes II", "tolerances": {"brake_force": {"rtol": 0.05}}, "max_attempts": 5})
    assert r.status_code == 200, r.text
    assert r.json()["title"] == "Brakes II" and r.json()["tolerances"] == {"brake_force": {"rtol": 0.05}}
    assert r.json()["description"] == "stop it" and r.json()["max_attempts"] == 5
    r = client.get(f"{API}/assignments/{aid}/audit", headers=people["teacher"].headers)
    assert r.json()["items"][0]["action"] == "assignment.update"


def test_create_bad_input(client, people, course, fake_lab):
    t = people["teacher"]
    r = create(client, t, course, lab="warp-drive")
    assert r.status_code == 422 and "warp-drive" in r.json()["error"]["message"]
    assert FAKE_LAB.id in err_fields(r)["lab"]
    r = create(client, t, course, tolerances={"nope": {"rtol": 0.1}})
    assert r.status_code == 422 and "tolerances.nope" in err_fields(r)
    assert "brake_force" in err_fields(r)["tolerances.nope"]
    r = create(client, t, course, tolerances={"design": {"rtol": 0.1}})
    assert r.status_code == 422 and "numeric tasks only" in err_fields(r)["tolerances.design"]
    r = create(client, t, course, tolerances={"brake_force": {"rtol": -1}})
    assert r.status_code == 422
    r = create(client, t, course, parameter_overrides={"wheels": 4})
    assert r.status_code == 422 and "unknown parameter 'wheels'" in err_fields(r)["parameter_overrides.wheels"]
    r = create(client, t, course, parameter_overrides={"mass": -1})
    assert r.status_code == 422 and "parameter_overrides.mass" in err_fields(r)
    r = create(client, t, course, parameter_overrides={"speed": {"low": 30, "high": 10, "step": 1}})
    assert r.status_code == 422 and "above high" in err_fields(r)["parameter_overrides.speed"]
    r = create(client, t, course, parameter_overrides={"speed": {"low": 10, "high": 30, "step": 0}})
    assert r.status_code == 422 and "step must be > 0" in err_fields(r)["parameter_overrides.speed"]
    r = create(client, t, course, max_attempts=0)
    assert r.status_code == 422
    r = create(client, t, course, title="   ")
    assert r.status_code == 422
    r = create(client, t, course, surprise=1)
    assert r.status_code == 422 and err_fields(r)["surprise"] == "unknown field"


def test_patch_lab_locked_once_sets_exist(client, people, assignment, fake_lab):
    aid = assignment["id"]
    client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers)
    r = client.patch(f"{API}/assignments/{aid}", headers=people["teacher"].headers, json={"lab": "other"})
    assert r.status_code == 422  # unknown lab first
    r = client.patch(f"{API}/assignments/{aid}", headers=people["teacher"].headers,
                     json={"parameter_overrides": {"mass": 1e12}})
    assert r.status_code == 422 and "parameter_overrides.mass" in err_fields(r)


# --------------------------------------------------------------------------------------------
# the student's view
# --------------------------------------------------------------------------------------------


def test_me_shows_visible_parameters_only_and_no_answers(client, people, assignment):
    aid = assignment["id"]
    r = client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers)
    assert r.status_code == 200, r.text
    me = r.json()
    names = [p["name"] for p in me["parameters"]]
    assert names == ["mass", "speed"]
    assert all("value" in p for p in me["parameters"])
    assert [t["id"] for t in me["tasks"]] == ["brake_force", "stop_time", "design"]
    assert me["tasks"][2]["design_schema"]["properties"].keys() == {"gain", "margin"}
    assert me["attempts_used"] == 0 and me["attempts_left"] == 3 and me["best_score"] is None
    # the hidden parameter and the reference answers appear nowhere in the response
    text = r.text
    assert "friction" not in text and "reference" not in text and "seed" not in text
    # a reload gives the same values
    assert client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers).json()["parameters"] == me["parameters"]


def test_hidden_override_not_shown_to_students(client, people, course, fake_lab):
    r = create(client, people["teacher"], course, parameter_overrides={"friction": 0.55, "mass": 1700})
    aid = r.json()["id"]
    assert r.json()["parameter_overrides"] == {"friction": 0.55, "mass": 1700}
    for path in (f"/assignments/{aid}", f"/assignments/{aid}/me", f"/courses/{course}/assignments"):
        body = client.get(API + path, headers=people["alice"].headers).text
        assert "friction" not in body and "0.55" not in body, path
    me = client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers).json()
    assert {p["name"]: p["value"] for p in me["parameters"]}["mass"] == 1700


# --------------------------------------------------------------------------------------------
# submissions
# --------------------------------------------------------------------------------------------


def test_submission_flow(client, people, assignment):
    aid, alice = assignment["id"], people["alice"]
    set_values(client, people, aid, alice, mass=1500.0, speed=20.0, friction=0.7)
    force = 1500 * 0.7 * G
    # the teacher lets this assignment say how far off (the default says only the direction)
    assert client.patch(f"{API}/assignments/{aid}", headers=people["teacher"].headers,
                        json={"feedback": "distance"}).status_code == 200
    # wrong: a factor 1000 off
    r = submit(client, aid, alice, {"brake_force": f"{force / 1000:.3f}"})
    assert r.status_code == 201, r.text
    s1 = r.json()
    res = s1["results"]["brake_force"]
    assert not res["correct"] and res["feedback"].startswith("off by 99.9 %") and "N vs kN" in " ".join(res["hints"])
    assert s1["attempt"] == 1 and s1["attempts_left"] == 2 and s1["score"] == 0.0
    assert s1["results"]["stop_time"]["feedback"] == "not answered"
    # malformed: 422 naming the field, and no attempt used
    r = submit(client, aid, alice, {"brake_force": "12 kg", "stop_time": "1.5"})
    assert r.status_code == 422
    assert err_fields(r) == {"answers.brake_force": "'12 kg' is a mass; this task wants N (force)"}
    assert "no attempt used" in r.json()["error"]["message"]
    r = submit(client, aid, alice, {"wheels": 4})
    assert r.status_code == 422 and "unknown task 'wheels'" in err_fields(r)["answers.wheels"]
    r = submit(client, aid, alice, {})
    assert r.status_code == 422
    # right, with a decimal comma and a unit; partial design credit
    r = submit(client, aid, alice, {"brake_force": f"{force / 1000:.4f}".replace(".", ",") + " kN",
                                    "stop_time": f"{20 / (0.7 * G):.3f} s", "design": {"gain": 15, "margin": 0.1}})
    assert r.status_code == 201, r.text
    s2 = r.json()
    assert s2["attempt"] == 2 and s2["attempts_left"] == 1
    assert s2["results"]["brake_force"]["correct"] and s2["results"]["stop_time"]["correct"]
    assert s2["results"]["design"]["score"] == pytest.approx(2 / 3)
    assert [c["passed"] for c in s2["results"]["design"]["checks"]] == [True, False]
    assert s2["score"] == pytest.approx((1 + 1 + 2 * 2 / 3) / 4)
    assert s2["best_score"] == pytest.approx(s2["score"])
    assert s2["results"]["brake_force"]["tolerance"] == {"rtol": 0.01, "atol": 0.0}
    # a worse last attempt: the best score is kept
    r = submit(client, aid, alice, {"brake_force": 1})
    assert r.status_code == 201 and r.json()["attempts_left"] == 0
    assert r.json()["best_score"] == pytest.approx(s2["score"])
    # no attempts left
    r = submit(client, aid, alice, {"brake_force": force})
    assert r.status_code == 409 and r.json()["error"]["message"] == "no attempts left (3 of 3 used)"
    me = client.get(f"{API}/assignments/{aid}/me", headers=alice.headers).json()
    assert me["attempts_used"] == 3 and me["attempts_left"] == 0 and me["best_score"] == pytest.approx(s2["score"])
    assert [s["attempt"] for s in me["submissions"]] == [1, 2, 3]
    lst = client.get(f"{API}/courses/{assignment['course_id']}/assignments", headers=alice.headers).json()
    assert lst["items"][0]["attempts_used"] == 3 and lst["items"][0]["my_best_score"] == pytest.approx(s2["score"])
    # the stored row keeps raw and parsed answers, the results and the tolerance used
    with client.app.state.sessionmaker() as db:
        row = db.scalar(select(Submission).where(Submission.attempt == 2))
        assert row.raw_answers["brake_force"].endswith(" kN")
        assert row.parsed_answers["brake_force"] == pytest.approx(force, rel=1e-4)
        assert row.results["brake_force"]["tolerance"] == {"rtol": 0.01, "atol": 0.0}
        assert row.score == pytest.approx(s2["score"])


def test_none_answer_for_an_answer_that_does_not_exist(client, people, assignment):
    aid, bob = assignment["id"], people["bob"]
    set_values(client, people, aid, bob, speed=30.0)  # never stops: reference None
    r = submit(client, aid, bob, {"stop_time": "no value"})
    assert r.json()["results"]["stop_time"]["correct"]
    r = submit(client, aid, bob, {"stop_time": "4 s"})
    assert not r.json()["results"]["stop_time"]["correct"]


def test_due_date(client, people, course, fake_lab):
    past = (datetime.now(timezone.utc) - timedelta(hours=1)).isoformat()
    aid = create(client, people["teacher"], course, due_at=past).json()["id"]
    r = submit(client, aid, people["alice"], {"brake_force": 1})
    assert r.status_code == 409 and "due date" in r.json()["error"]["message"]
    r = submit(client, aid, people["teacher"], {"brake_force": 1})  # staff may still try it out
    assert r.status_code == 201
    future = (datetime.now(timezone.utc) + timedelta(days=1)).replace(tzinfo=None).isoformat()  # no zone: UTC
    r = client.patch(f"{API}/assignments/{aid}", headers=people["teacher"].headers, json={"due_at": future})
    assert r.status_code == 200
    assert submit(client, aid, people["alice"], {"brake_force": 1}).status_code == 201


def test_submissions_list_mine_and_teachers(client, people, assignment):
    aid = assignment["id"]
    submit(client, aid, people["alice"], {"brake_force": 1})
    submit(client, aid, people["bob"], {"brake_force": 2})
    submit(client, aid, people["bob"], {"brake_force": 3})
    mine = client.get(f"{API}/assignments/{aid}/submissions", headers=people["alice"].headers).json()
    assert mine["total"] == 1 and mine["items"][0]["results"]["brake_force"]["submitted"] == "1"
    assert mine["items"][0]["student"] is None
    r = client.get(f"{API}/assignments/{aid}/submissions?student={people['bob'].id}", headers=people["alice"].headers)
    assert r.status_code == 404
    everyone = client.get(f"{API}/assignments/{aid}/submissions", headers=people["teacher"].headers).json()
    assert everyone["total"] == 3
    bobs = client.get(f"{API}/assignments/{aid}/submissions?student={people['bob'].id}",
                      headers=people["teacher"].headers).json()
    assert bobs["total"] == 2 and {i["student"]["username"] for i in bobs["items"]} == {"bob"}
    page = client.get(f"{API}/assignments/{aid}/submissions?limit=1&offset=1", headers=people["teacher"].headers).json()
    assert page["limit"] == 1 and page["offset"] == 1 and len(page["items"]) == 1


# --------------------------------------------------------------------------------------------
# teacher views: parameters, overrides, re-roll, gradebook, audit
# --------------------------------------------------------------------------------------------


def test_teacher_parameter_views_and_changes(client, people, assignment):
    aid, t = assignment["id"], people["teacher"]
    r = client.post(f"{API}/assignments/{aid}/parameters/generate", headers=t.headers)
    assert r.json() == {"created": 2, "existing": 0}
    assert client.post(f"{API}/assignments/{aid}/parameters/generate", headers=t.headers).json() == \
        {"created": 0, "existing": 2}
    sets = client.get(f"{API}/assignments/{aid}/parameters", headers=t.headers).json()
    assert sets["total"] == 2 and sets["students_without_set"] == 0
    alice_set = next(s for s in sets["items"] if s["student"]["username"] == "alice")
    assert "friction" in alice_set["values"] and "brake_force" in alice_set["reference_answers"]
    # the student sees the same visible values the teacher sees
    me = client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers).json()
    assert {p["name"]: p["value"] for p in me["parameters"]} == \
        {k: v for k, v in alice_set["values"].items() if k != "friction"}
    # by hand
    r = client.put(f"{API}/assignments/{aid}/parameters/{people['alice'].id}", headers=t.headers,
                   json={"values": {"mass": 1111.0}})
    assert r.status_code == 200 and r.json()["values"]["mass"] == 1111.0 and r.json()["source"] == "manual"
    r = client.put(f"{API}/assignments/{aid}/parameters/{people['alice'].id}", headers=t.headers,
                   json={"values": {"mass": -1}})
    assert r.status_code == 422 and "values.mass" in err_fields(r)
    r = client.put(f"{API}/assignments/{aid}/parameters/{people['other_teacher'].id}", headers=t.headers,
                   json={"values": {"mass": 1000}})
    assert r.status_code == 404
    # CSV import (text/csv body and multipart)
    r = client.post(f"{API}/assignments/{aid}/parameters.csv", headers={**t.headers, "Content-Type": "text/csv"},
                    content="username,mass,friction\nalice,1222,0.6\nbob,0,0.6\n")
    assert r.status_code == 200, r.text
    assert r.json()["updated"] == ["alice"] and r.json()["errors"][0]["line"] == 3
    r = client.post(f"{API}/assignments/{aid}/parameters.csv", headers=t.headers,
                    files={"file": ("p.csv", b"username,mass\nbob,1333\n", "text/csv")})
    assert r.json()["updated"] == ["bob"]
    # re-roll one, then everyone
    submit(client, aid, people["alice"], {"brake_force": 1})
    r = client.post(f"{API}/assignments/{aid}/reroll", headers=t.headers, json={"student_id": people["alice"].id})
    assert r.status_code == 200 and r.json()["rerolled"] == 1 and r.json()["items"][0]["roll"] == 1
    r = client.post(f"{API}/assignments/{aid}/reroll", headers=t.headers, json={"student_id": None})
    assert r.json()["rerolled"] == 2
    # the old submission is kept, marked as made on an earlier roll; attempts start again
    subs = client.get(f"{API}/assignments/{aid}/submissions", headers=people["alice"].headers).json()["items"]
    assert len(subs) == 1 and subs[0]["roll"] == 0 and subs[0]["current"] is False
    me = client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers).json()
    assert me["attempts_used"] == 0 and me["attempts_left"] == 3
    audit = client.get(f"{API}/assignments/{aid}/audit", headers=t.headers).json()
    actions = [e["action"] for e in audit["items"]]
    assert actions.count("parameters.reroll") == 3 and actions.count("parameters.import") == 2
    assert actions.count("parameters.set") == 1
    assert all(e["actor"]["username"] == "teacher" for e in audit["items"])


def test_gradebook(client, people, assignment):
    aid = assignment["id"]
    set_values(client, people, aid, people["alice"], mass=1000.0, friction=0.5)
    submit(client, aid, people["alice"], {"brake_force": 1000 * 0.5 * G})
    submit(client, aid, people["alice"], {"brake_force": 7})
    gb = client.get(f"{API}/assignments/{aid}/gradebook", headers=people["teacher"].headers).json()
    assert gb["tasks"] == ["brake_force", "stop_time", "design"]
    rows = {r["student"]["username"]: r for r in gb["rows"]}
    assert set(rows) == {"alice", "bob"}
    a = rows["alice"]
    assert a["attempts"] == 2 and a["best_score"] == pytest.approx(0.25) and a["runs"] == 0
    assert a["tasks"]["brake_force"]["correct"] is True and a["tasks"]["stop_time"]["correct"] is False
    assert rows["bob"]["attempts"] == 0 and rows["bob"]["best_score"] is None


# --------------------------------------------------------------------------------------------
# authorisation matrix
# --------------------------------------------------------------------------------------------

TEACHER_ROUTES = [
    ("patch", "/assignments/{aid}", {"json": {"title": "x"}}),
    ("post", "/assignments/{aid}/parameters/generate", {}),
    ("get", "/assignments/{aid}/parameters", {}),
    ("get", "/assignments/{aid}/parameters.csv", {}),
    ("put", "/assignments/{aid}/parameters/{bob}", {"json": {"values": {"mass": 1000}}}),
    ("post", "/assignments/{aid}/parameters.csv", {"content": "username,mass\nbob,1000\n"}),
    ("post", "/assignments/{aid}/reroll", {"json": {"student_id": None}}),
    ("get", "/assignments/{aid}/gradebook", {}),
    ("get", "/assignments/{aid}/gradebook.csv", {}),
    ("get", "/assignments/{aid}/audit", {}),
]
MEMBER_ROUTES = [
    ("get", "/assignments/{aid}", {}),
    ("get", "/assignments/{aid}/me", {}),
    ("post", "/assignments/{aid}/submissions", {"json": {"answers": {"brake_force": 1}}}),
    ("get", "/assignments/{aid}/submissions", {}),
    ("get", "/courses/{cid}/assignments", {}),
]


def _call(client, person, method, path, kw, aid, cid, bob):
    url = API + path.format(aid=aid, cid=cid, bob=bob)
    return getattr(client, method)(url, headers=person.headers, **kw)


def test_teacher_routes(client, people, assignment):
    # one test over every route (each test's setup hashes passwords: keep their number small)
    aid, cid, bob = assignment["id"], assignment["course_id"], people["bob"].id
    for method, path, kw in TEACHER_ROUTES:
        r = _call(client, people["alice"], method, path, kw, aid, cid, bob)
        assert r.status_code == 403, (path, "student of the course", r.text)
        r = _call(client, people["other_teacher"], method, path, kw, aid, cid, bob)
        assert r.status_code == 404 and "assignment" in r.json()["error"]["message"], (path, "other teacher")
        assert _call(client, people["teacher"], method, path, kw, aid, cid, bob).status_code == 200, path
        assert _call(client, people["admin"], method, path, kw, aid, cid, bob).status_code == 200, path


def test_member_routes(app, client, people, assignment, other_course):
    from tests.conftest import login, make_user

    aid, cid, bob = assignment["id"], assignment["course_id"], people["bob"].id
    dave = login(client, make_user(app, "student", "dave"))
    enrol(app, other_course, dave, "student")
    for method, path, kw in MEMBER_ROUTES:
        # a teacher of another course and a student of another course: 404, as if it did not exist
        r = _call(client, people["other_teacher"], method, path, kw, aid, cid, bob)
        assert r.status_code == 404, (path, "other teacher")
        assert _call(client, dave, method, path, kw, aid, cid, bob).status_code == 404, (path, "other student")
        assert _call(client, people["alice"], method, path, kw, aid, cid, bob).status_code in (200, 201), path


def test_unknown_assignment_is_404_for_everyone(client, people, fake_lab):
    for who in ("admin", "teacher", "alice"):
        assert client.get(f"{API}/assignments/9999/me", headers=people[who].headers).status_code == 404
    assert client.get(f"{API}/assignments/9999/gradebook", headers=people["admin"].headers).status_code == 404


def test_student_never_sees_another_students_things(client, people, assignment):
    aid = assignment["id"]
    submit(client, aid, people["bob"], {"brake_force": 12345})
    bob_me = client.get(f"{API}/assignments/{aid}/me", headers=people["bob"].headers).json()
    alice_me = client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers).json()
    assert alice_me["submissions"] == [] and len(bob_me["submissions"]) == 1
    r = client.get(f"{API}/assignments/{aid}/submissions", headers=people["alice"].headers)
    assert "12345" not in r.text
    r = client.get(f"{API}/assignments/{aid}/submissions?student={people['bob'].id}", headers=people["alice"].headers)
    assert r.status_code == 404


def test_unauthenticated_is_401(client, assignment):
    assert client.get(f"{API}/assignments/{assignment['id']}/me").status_code == 401


def test_openapi_documents_the_routes(client):
    spec = client.get("/openapi.json").json()
    op = spec["paths"]["/api/v1/assignments/{assignment_id}/submissions"]["post"]
    assert {"404", "409", "422"} <= set(op["responses"])


def test_concurrent_submissions_respect_the_attempt_limit(client, people, assignment):
    import threading

    aid, alice = assignment["id"], people["alice"]
    client.get(f"{API}/assignments/{aid}/me", headers=alice.headers)  # the set exists
    barrier = threading.Barrier(8, timeout=30)
    codes = []

    def go():
        barrier.wait()
        codes.append(submit(client, aid, alice, {"brake_force": 1}).status_code)

    threads = [threading.Thread(target=go) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(codes) == [201, 201, 201] + [409] * 5
    subs = client.get(f"{API}/assignments/{aid}/submissions", headers=alice.headers).json()["items"]
    assert sorted(s["attempt"] for s in subs) == [1, 2, 3]


def test_patch_lab_only_before_any_parameter_set(client, people, assignment, monkeypatch):
    import dataclasses

    other = dataclasses.replace(FAKE_LAB, id="fake-lab-2")
    monkeypatch.setattr("labs.registry", lambda: {FAKE_LAB.id: FAKE_LAB, other.id: other})
    aid, t = assignment["id"], people["teacher"]
    r = client.patch(f"{API}/assignments/{aid}", headers=t.headers, json={"lab": other.id})
    assert r.status_code == 200 and r.json()["lab"] == other.id
    client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers)
    r = client.patch(f"{API}/assignments/{aid}", headers=t.headers, json={"lab": FAKE_LAB.id})
    assert r.status_code == 409 and "parameter set" in r.json()["error"]["message"]
