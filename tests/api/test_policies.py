"""Per-assignment feedback policy (issue 11.2) and scoring policy (issue 14.8).

Feedback: "how far off" gives the reference to better than the tolerance (two attempts solve any
numeric task), so the teacher chooses what a wrong answer's feedback says; the default tells the
direction only. Scoring: "best_per_task" (the default, as PrairieLearn keeps the best per question)
or "best_attempt"; the JSON gradebook, the CSV and the student's page show the same thing.
"""

from __future__ import annotations

import csv
import io
import re

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text

from tests.api.test_grading import FAKE_LAB, G, fake_lab  # noqa: F401 (fixture)
from tests.conftest import enrol

API = "/api/v1"


@pytest.fixture
def client(app):
    return TestClient(app)  # no run workers needed


@pytest.fixture
def course(app, client, people):
    r = client.post(f"{API}/courses", headers=people["teacher"].headers, json={"code": "PO1", "title": "Policies"})
    cid = r.json()["id"]
    enrol(app, cid, people["alice"], "student")
    return cid


def make_assignment(client, people, course, **body):
    r = client.post(f"{API}/courses/{course}/assignments", headers=people["teacher"].headers,
                    json={"lab": FAKE_LAB.id, "title": "Brakes", **body})
    assert r.status_code == 201, r.text
    aid = r.json()["id"]
    r = client.put(f"{API}/assignments/{aid}/parameters/{people['alice'].id}", headers=people["teacher"].headers,
                   json={"values": {"mass": 1000.0, "friction": 0.5, "speed": 20.0}})
    assert r.status_code == 200, r.text
    return aid


def submit(client, person, aid, answers):
    r = client.post(f"{API}/assignments/{aid}/submissions", headers=person.headers, json={"answers": answers})
    assert r.status_code == 201, r.text
    return r.json()


FORCE = 1000 * 0.5 * G  # the reference brake_force of alice's set


# --------------------------------------------------------------------------------------------
# feedback
# --------------------------------------------------------------------------------------------


def test_the_default_feedback_tells_the_direction_not_the_distance(client, people, course, fake_lab):
    aid = make_assignment(client, people, course)
    assert client.get(f"{API}/assignments/{aid}", headers=people["alice"].headers).json()["feedback"] == "direction"
    res = submit(client, people["alice"], aid, {"brake_force": FORCE * 0.567})["results"]["brake_force"]
    assert res["feedback"] == "incorrect (too low)"
    # before the fix: "off by 43.3 % (too low)" -> FORCE = s / (1 - 0.433) to 3 digits, better than the 1 % tolerance
    assert not re.search(r"\d", res["feedback"])


@pytest.mark.parametrize("policy, expected", [
    ("correct", "incorrect"), ("direction", "incorrect (too high)"), ("distance", "off by 20 % (too high)")])
def test_the_teacher_chooses_the_feedback(client, people, course, fake_lab, policy, expected):
    aid = make_assignment(client, people, course, feedback=policy)
    res = submit(client, people["alice"], aid, {"brake_force": FORCE * 1.2, "stop_time": "4 s"})["results"]
    assert res["brake_force"]["feedback"] == expected
    # a unit slip is still named (it tells no more than "correct" would)
    slip = submit(client, people["alice"], aid, {"brake_force": f"{FORCE / 1000:.4f}"})["results"]["brake_force"]
    assert "N vs kN" in " ".join(slip["hints"])


def test_a_feedback_policy_that_does_not_exist_is_422(client, people, course, fake_lab):
    r = client.post(f"{API}/courses/{course}/assignments", headers=people["teacher"].headers,
                    json={"lab": FAKE_LAB.id, "title": "x", "feedback": "everything"})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "feedback"
    aid = make_assignment(client, people, course)
    r = client.patch(f"{API}/assignments/{aid}", headers=people["teacher"].headers, json={"scoring": "average"})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "scoring"


# --------------------------------------------------------------------------------------------
# scoring
# --------------------------------------------------------------------------------------------

NUMERIC_RIGHT = {"brake_force": FORCE, "stop_time": f"{20 / (0.5 * G):.4f} s"}  # weights 1 + 1 of 4
DESIGN_RIGHT = {"design": {"gain": 10.0, "margin": 1.0}}  # weight 2 of 4


def _views(client, people, aid):
    gb = client.get(f"{API}/assignments/{aid}/gradebook", headers=people["teacher"].headers).json()
    row = next(r for r in gb["rows"] if r["student"]["username"] == "alice")
    csv_text = client.get(f"{API}/assignments/{aid}/gradebook.csv", headers=people["teacher"].headers).text
    csv_row = next(r for r in csv.DictReader(io.StringIO(csv_text)) if r["username"] == "alice")
    me = client.get(f"{API}/assignments/{aid}/me", headers=people["alice"].headers).json()
    listed = client.get(f"{API}/courses/{course_of(client, people, aid)}/assignments",
                        headers=people["alice"].headers).json()["items"][0]
    return gb, row, csv_row, me, listed


def course_of(client, people, aid):
    return client.get(f"{API}/assignments/{aid}", headers=people["teacher"].headers).json()["course_id"]


def test_best_per_task_is_the_default_and_keeps_each_solved_task(client, people, course, fake_lab):
    """The issue's case: attempt 1 has the numeric tasks right, attempt 2 the design task. Before the fix
    the best score was one attempt's and the gradebook showed the design (or the numeric tasks) as wrong."""
    aid = make_assignment(client, people, course)
    s1 = submit(client, people["alice"], aid, NUMERIC_RIGHT)
    s2 = submit(client, people["alice"], aid, DESIGN_RIGHT)
    assert s1["score"] == pytest.approx(0.5) and s2["score"] == pytest.approx(0.5)
    assert s2["best_score"] == pytest.approx(1.0)
    gb, row, csv_row, me, listed = _views(client, people, aid)
    assert gb["scoring"] == "best_per_task"
    assert row["best_score"] == pytest.approx(1.0)
    assert all(row["tasks"][t]["correct"] for t in ("brake_force", "stop_time", "design"))
    assert row["tasks"]["brake_force"]["attempt"] == 1 and row["tasks"]["design"]["attempt"] == 2
    assert float(csv_row["best_score"]) == pytest.approx(1.0)
    assert all(float(csv_row[t]) == pytest.approx(1.0) for t in ("brake_force", "stop_time", "design"))
    assert me["best_score"] == pytest.approx(1.0) and listed["my_best_score"] == pytest.approx(1.0)
    assert {t: c["correct"] for t, c in me["credited"].items()} == {t: True for t in ("brake_force", "stop_time", "design")}


def test_best_attempt_counts_one_submission_everywhere(client, people, course, fake_lab):
    aid = make_assignment(client, people, course, scoring="best_attempt")
    submit(client, people["alice"], aid, NUMERIC_RIGHT)
    submit(client, people["alice"], aid, {**DESIGN_RIGHT, "brake_force": 1.0})
    submit(client, people["alice"], aid, {"brake_force": 2.0})  # a worse third attempt changes nothing
    gb, row, csv_row, me, listed = _views(client, people, aid)
    assert gb["scoring"] == "best_attempt"
    assert row["best_score"] == pytest.approx(0.5) == me["best_score"] == listed["my_best_score"]
    # the latest of the equal best attempts (attempt 2) counts, with its own per-task results
    assert row["tasks"]["design"]["correct"] is True and row["tasks"]["brake_force"]["correct"] is False
    assert row["tasks"]["design"]["attempt"] == 2
    assert [float(csv_row[t]) for t in ("brake_force", "stop_time", "design")] == [0.0, 0.0, 1.0]
    assert me["credited"]["design"]["correct"] is True and me["credited"]["brake_force"]["correct"] is False
    # the teacher switches the policy: every view follows at once
    assert client.patch(f"{API}/assignments/{aid}", headers=people["teacher"].headers,
                        json={"scoring": "best_per_task"}).status_code == 200
    gb, row, csv_row, me, listed = _views(client, people, aid)
    assert row["best_score"] == pytest.approx(1.0) == me["best_score"] == float(csv_row["best_score"])


def test_the_migration_gives_existing_assignments_the_defaults(tmp_path):
    from alembic import command

    from backend.db.session import alembic_config

    url = f"sqlite:///{tmp_path / 'old.db'}"
    cfg = alembic_config(url)
    command.upgrade(cfg, "dc5008ae5247")
    engine = create_engine(url)
    with engine.begin() as c:
        c.execute(text("INSERT INTO courses (id, code, title, created_at) VALUES (1, 'C', 'c', '2026-01-01')"))
        c.execute(text("INSERT INTO assignments (id, course_id, lab_id, title, description, tolerances, "
                       "parameter_overrides, created_at) VALUES (1, 1, 'x', 't', '', '{}', '{}', '2026-01-01')"))
    command.upgrade(cfg, "head")
    with engine.begin() as c:
        assert c.execute(text("SELECT feedback, scoring FROM assignments")).one() == ("direction", "best_per_task")
    engine.dispose()
