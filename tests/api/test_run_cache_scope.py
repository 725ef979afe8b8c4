"""The run cache tells nothing about hidden values (issue 19, finding 2).

The attack: a sandbox run with the visible parameters plus a guessed hidden set, then the same
experiment and inputs with ``"assignment": id``. Before the fix the assignment run came back
``"cached": true, "wall_time_s": 0.0`` exactly when the guess was the student's hidden set. Now an
assignment run reuses only the same student's runs in that assignment.
"""

from __future__ import annotations

from sqlalchemy import select

from backend.db.tables import ParameterSetRow, Run
from tests.api.test_hidden_probe import LAB_ID, setup  # noqa: F401 (fixture)
from tests.conftest import enrol

API = "/api/v1"
EXPERIMENT = {"lab": LAB_ID, "experiment": "axle-scales", "inputs": {"load_state": "laden"}}


def _run(client, person, **extra):
    r = client.post(f"{API}/runs?wait=60", headers=person.headers, json={**EXPERIMENT, **extra})
    assert r.status_code == 201 and r.json()["status"] == "done", r.text
    return r.json()


def _stored_set(client, aid, student_id) -> dict:
    with client.app.state.sessionmaker() as db:
        return dict(db.scalar(select(ParameterSetRow.values).where(
            ParameterSetRow.assignment_id == aid, ParameterSetRow.student_id == student_id)))


def _cache_key(client, run_id) -> str:
    with client.app.state.sessionmaker() as db:
        return db.get(Run, run_id).cache_key


def test_a_sandbox_run_with_the_right_guess_is_not_reused_by_the_assignment_run(client, setup):  # noqa: F811
    aid, alice = setup
    guess = _stored_set(client, aid, alice.id)  # the exact hidden set: the best guess there is
    sandbox = _run(client, alice, parameters=guess)
    mine = _run(client, alice, assignment=aid)
    # the guess was right (the same cache key) and still nothing says so
    assert _cache_key(client, sandbox["id"]) == _cache_key(client, mine["id"])
    assert mine["cached"] is False and mine["wall_time_s"] > 0.0
    # the student's own earlier run is still reused
    again = _run(client, alice, assignment=aid)
    assert again["cached"] is True and again["wall_time_s"] == 0.0


def test_an_assignment_run_never_reuses_a_classmates_run(app, client, people, setup):  # noqa: F811
    aid, alice = setup
    bob, teacher = people["bob"], people["teacher"]
    with app.state.sessionmaker() as db:
        from backend.db.tables import Assignment

        course_id = db.get(Assignment, aid).course_id
    enrol(app, course_id, bob, "student")
    r = client.put(f"{API}/assignments/{aid}/parameters/{bob.id}", headers=teacher.headers,
                   json={"values": _stored_set(client, aid, alice.id)})  # the same truck as alice's
    assert r.status_code == 200, r.text
    first = _run(client, alice, assignment=aid)
    theirs = _run(client, bob, assignment=aid)
    assert _cache_key(client, first["id"]) == _cache_key(client, theirs["id"])
    assert theirs["cached"] is False  # a hit would tell bob his hidden truck is alice's
