"""Fair share of the run workers (issue 20): runs are taken from users in turn, and one user's
unfinished runs are capped (429 with Retry-After, nothing stored).

Before: a classmate's short run waited behind all of one student's hundred queued runs.
"""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

import labs
from backend.app import create_app
from backend.config import Settings
from backend.db.tables import Run
from backend.executors.embedded import FairQueue, _Job
from tests.api.test_runs import FIRST_ORDER, poll, post_run, signed_in

pytestmark = pytest.mark.timeout(120)


@pytest.fixture
def app_with(tmp_path, monkeypatch):
    monkeypatch.setitem(labs.registry(), FIRST_ORDER.id, FIRST_ORDER)

    def make(**settings):
        return create_app(Settings(database_url=f"sqlite:///{tmp_path / 'fair.db'}", workers=1, secret_key="t",
                                   **settings))
    return make


def test_fair_queue_serves_users_in_turn():
    q = FairQueue()
    for user, k in [("a", 1), ("a", 2), ("a", 3), ("b", 1), ("c", 1), ("b", 2)]:
        q.append(_Job(run_id=k, payload={"owner": user, "k": k}))
    order = [(j.payload["owner"], j.payload["k"]) for j in (q.popleft() for _ in range(len(q)))]
    assert order == [("a", 1), ("b", 1), ("c", 1), ("a", 2), ("b", 2), ("a", 3)]
    assert len(q) == 0


def test_forgetting_idle_users_keeps_one_who_still_waits():
    """With many users the queue forgets those with nothing queued; one whose last job shares the tag
    just served still waits, and forgetting them gave their next run that tag again: a turn ahead."""
    q = FairQueue()
    for user in range(100):
        q.append(_Job(run_id=user, payload={"owner": user}))
    q.append(_Job(run_id=1000, payload={"owner": 0}))  # user 0's second run: the next round
    for _ in range(99):
        q.popleft()  # users 0..98 served; user 99's first run still waits in this round
    q.append(_Job(run_id=1099, payload={"owner": 99}))  # user 99's second run
    assert [q.popleft().run_id for _ in range(3)] == [99, 1000, 1099]


def test_a_classmates_run_starts_within_one_run_of_a_students_hundred_queued(app_with):
    run_s = 0.2
    app = app_with(max_queued_runs_per_user=200)
    with TestClient(app) as client:
        greedy, classmate = signed_in(app, username="greedy"), signed_in(app, username="classmate")
        first = post_run(client, classmate, wait=60)  # the worker is up (slow to start on a loaded machine)
        assert poll(client, classmate, first.json()["id"], timeout=60)["status"] == "done"
        for k in range(100):
            r = post_run(client, greedy, wait=0, experiment="sleep", inputs={"seconds": run_s, "steps": 1 + k})
            assert r.status_code == 202, r.text
        def greedy_done() -> int:
            with app.state.sessionmaker() as db:
                return db.scalar(select(func.count(Run.id)).where(Run.user_id == greedy.id, Run.status == "done"))

        before = greedy_done()
        assert before < 90  # most of the hundred still queued
        r = post_run(client, classmate, wait=15, inputs={"duration": 1.5})
        assert r.status_code == 201 and r.json()["status"] == "done", r.text
        # one worker: the classmate's run came after at most the greedy run in progress and the next one
        assert greedy_done() - before <= 2, (before, greedy_done())


def test_one_users_queued_runs_are_capped_with_a_429_that_stores_nothing(app_with):
    app = app_with(max_queued_runs_per_user=3)
    with TestClient(app) as client:
        alice, bob = signed_in(app, username="alice"), signed_in(app, username="bob")
        for k in range(3):
            r = post_run(client, alice, wait=0, experiment="sleep", inputs={"seconds": 3.0, "steps": 1 + k})
            assert r.status_code == 202, r.text
        r = post_run(client, alice, wait=0, experiment="sleep", inputs={"seconds": 3.0, "steps": 9})
        assert r.status_code == 429 and r.json()["error"]["code"] == "too_many_runs", r.text
        assert int(r.headers["Retry-After"]) >= 1 and "nothing was stored" in r.json()["error"]["message"]
        with app.state.sessionmaker() as db:
            assert db.scalar(select(func.count(Run.id)).where(Run.user_id == alice.id)) == 3
        assert post_run(client, bob, wait=0, experiment="sleep", inputs={"seconds": 0.1}).status_code in (201, 202)
