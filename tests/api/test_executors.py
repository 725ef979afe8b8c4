"""The executors behind RunService (backend/executors): which one runs, who owns a run, the queue down.

On SQLite and PostgreSQL (database_url). The queue's behaviour with real workers is in
tests/scaleout/test_queue.py; here nothing needs a worker.
"""

from __future__ import annotations

import time
from datetime import timedelta

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from backend.app import create_app
from backend.config import Settings
from backend.db.session import init_database
from backend.db.tables import Run, ServiceInstance, User
from backend.executors import executor_for
from backend.executors.embedded import EmbeddedExecutor
from backend.executors.instances import retried_out_message, take_over_orphaned_runs
from backend.executors.job import utcnow
from backend.security import issue_token
from tests.conftest import make_user
from tests.servers import free_port


def test_the_embedded_pool_is_the_default_and_a_queue_url_chooses_the_queue(database_url):
    from backend.executors.redis_queue import QueueExecutor

    sm = init_database(database_url)
    embedded = executor_for(Settings(database_url=database_url, secret_key="k"), sm)
    try:
        assert isinstance(embedded, EmbeddedExecutor)
        with sm() as db:  # it beats in service_instances and owns its runs by that id
            assert db.get(ServiceInstance, embedded.owner) is not None
    finally:
        embedded.shutdown()
    with sm() as db:
        assert db.get(ServiceInstance, embedded.owner) is None  # a clean stop removes its row
    queue = executor_for(Settings(database_url=database_url, secret_key="k",
                                  queue_url=f"redis://127.0.0.1:{free_port()}/0"), sm)
    assert isinstance(queue, QueueExecutor) and queue.owner == "queue"
    queue.shutdown()


def _run(db, user_id: int, runner: str | None, status: str = "running", executions: int = 0) -> Run:
    run = Run(user_id=user_id, lab_id="clutch-start", experiment_id="vehicle-start", parameters={}, inputs={},
              status=status, model_version="2", cache_key="x" * 64, runner=runner, executions=executions)
    db.add(run)
    return run


class _Recorder:
    """An executor that only records what it is handed."""
    owner = "me"

    def __init__(self):
        self.started: list[tuple[int, dict]] = []

    def start(self, run_id, payload, wall_limit_s):
        self.started.append((run_id, payload))


def test_start_up_takes_over_only_the_runs_of_owners_that_stopped_beating(database_url):
    # issue 20: a stopped server's runs are run (queued) or run again once (running), failed only after that
    sm = init_database(database_url)
    now = utcnow()
    with sm() as db:
        user = User(username="u", name="", email="", role="student", password_hash="!")
        db.add(user)
        db.flush()
        db.add_all([ServiceInstance(id="live", host="a", pid=1, heartbeat_at=now),
                    ServiceInstance(id="me", host="c", pid=3, heartbeat_at=now),  # the process taking over
                    ServiceInstance(id="stale", host="b", pid=2, heartbeat_at=now - timedelta(seconds=1200))])
        runs = [_run(db, user.id, "live"), _run(db, user.id, "live", "queued"), _run(db, user.id, "stale"),
                _run(db, user.id, "gone", executions=1), _run(db, user.id, None, "queued"), _run(db, user.id, "queue"),
                _run(db, user.id, "stale", "done")]
        db.commit()
        ids = [r.id for r in runs]
    executor = _Recorder()
    settings = Settings(database_url=database_url, secret_key="k", instance_stale_s=600, queue_retries=1)
    assert take_over_orphaned_runs(sm, settings, executor) == {"requeued": 2, "failed": 1}
    assert take_over_orphaned_runs(sm, settings, _Recorder()) == {"requeued": 0, "failed": 0}  # taken once only
    with sm() as db:
        rows = {r.id: r for r in db.scalars(select(Run))}
        assert [rows[i].status for i in ids] == ["running", "queued", "queued", "failed", "queued", "running", "done"]
        assert [rows[i].executions for i in ids[2:5]] == [1, 2, 0]  # the lost execution counted
        assert rows[ids[2]].runner == rows[ids[4]].runner == "me" and rows[ids[1]].runner == "live"
        assert rows[ids[3]].error == retried_out_message(2) and rows[ids[3]].finished_at
        # the stale instance is forgotten, the live one kept
        assert {i.id for i in db.scalars(select(ServiceInstance))} == {"live", "me"}
    assert [(run_id, p["lab"], p["owner"]) for run_id, p in executor.started] == \
        [(ids[2], "clutch-start", user.id), (ids[4], "clutch-start", user.id)]


def test_a_second_app_on_the_same_database_leaves_the_first_ones_live_runs_alone(database_url):
    settings = Settings(database_url=database_url, secret_key="k", workers=1)
    first = create_app(settings)
    with TestClient(first):
        owner = first.state.runner.executor.owner
        person = make_user(first, "student")
        with first.state.sessionmaker() as db:
            live = _run(db, person.id, owner)
            db.commit()
            live_id = live.id
        second = create_app(settings)
        with TestClient(second):
            with second.state.sessionmaker() as db:
                assert db.get(Run, live_id).status == "running"


def test_an_unreachable_queue_fails_the_run_and_answers_503_with_retry_after(database_url):
    settings = Settings(database_url=database_url, secret_key="k", queue_url=f"redis://127.0.0.1:{free_port()}/0")
    app = create_app(settings)
    with TestClient(app) as client:
        person = make_user(app, "student")
        with app.state.sessionmaker() as db:
            token, _, _ = issue_token(db, db.get(User, person.id), "bearer", 1.0)
            db.commit()
        r = client.post("/api/v1/runs", params={"wait": 5},
                        json={"lab": "clutch-start", "experiment": "vehicle-start"},
                        headers={"Authorization": f"Bearer {token}"})
        assert r.status_code == 503, r.text
        assert int(r.headers["Retry-After"]) > 0
        assert "queue is unreachable" in r.json()["error"]["message"]
        with app.state.sessionmaker() as db:
            (run,) = db.scalars(select(Run)).all()
            assert run.status == "failed" and "queue is unreachable" in run.error and run.finished_at
            assert run.runner == "queue" and run.executions == 0


@pytest.mark.parametrize("setting", ["queue_name"])
def test_a_queue_name_that_cannot_be_a_job_id_prefix_is_refused(setting):
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match=setting):
        Settings(**{setting: "bad name:with spaces"})


def test_a_queue_run_whose_job_was_lost_is_failed_by_the_workers_maintenance(database_url, redis_url):
    # e.g. the web process died between committing the row and enqueueing its job: nothing would run it
    from backend.executors import queue_worker
    from backend.executors.redis_queue import QueueStore

    sm = init_database(database_url)
    old = utcnow() - timedelta(seconds=2 * queue_worker.LOST_AFTER_S)
    with sm() as db:
        user = User(username="u", name="", email="", role="student", password_hash="!")
        db.add(user)
        db.flush()
        lost, young, enqueued, embedded = (_run(db, user.id, "queue", "queued"), _run(db, user.id, "queue"),
                                           _run(db, user.id, "queue", "queued"), _run(db, user.id, "other"))
        for run in (lost, enqueued, embedded):
            run.created_at = old
        db.commit()
    worker = queue_worker.QueueWorker.__new__(queue_worker.QueueWorker)  # its maintenance only, no pool
    worker.sessionmaker, worker.connection = sm, __import__("redis").Redis.from_url(redis_url)
    worker.store = QueueStore(worker.connection, "vdlab-runs", "test-holder")
    worker.store.enqueue(enqueued.id, {"run_id": enqueued.id, "owner": user.id})
    assert worker.fail_lost_runs() == 1
    with sm() as db:
        assert db.get(Run, lost.id).status == "failed" and db.get(Run, lost.id).error == queue_worker.LOST_MESSAGE
        assert [db.get(Run, r.id).status for r in (young, enqueued, embedded)] == ["running", "queued", "running"]


def test_the_queue_serves_owners_in_turn_and_acknowledges_in_the_take(redis_url):
    """Fair share: one owner's 5 queued runs do not hold back another owner's runs queued after them;
    a take acknowledges (forgets, announces) the runs stored since the last one."""
    import redis

    from backend.executors.redis_queue import QueueStore

    connection = redis.Redis.from_url(redis_url)
    store = QueueStore(connection, "fair", "w1")
    for run_id in range(1, 6):
        store.enqueue(run_id, {"run_id": run_id, "owner": 1})
    store.enqueue(6, {"run_id": 6, "owner": 2})
    store.enqueue(7, {"run_id": 7, "owner": 2})
    first = store.take([], want=True)["run_id"]
    order = [first] + [store.take([], want=True)["run_id"] for _ in range(6)]
    assert order == [1, 6, 2, 7, 3, 4, 5]
    assert store.take([], want=True) is None
    assert connection.hlen(store.keys.active("w1")) == 7
    pubsub = connection.pubsub(ignore_subscribe_messages=True)
    pubsub.subscribe(store.keys.finished)
    store.take([(1, "000000000001"), (6, "000000000006")], want=False)
    assert connection.hlen(store.keys.active("w1")) == 5 and connection.hlen(store.keys.jobs) == 5
    got, deadline = [], time.monotonic() + 5
    while len(got) < 2 and time.monotonic() < deadline:  # a subscribe confirmation reads as None
        if (m := pubsub.get_message(timeout=1)) is not None:
            got.append(int(m["data"]))
    assert got == [1, 6]
    pubsub.close()
    # a run handed back goes to the front, as its next attempt; only its holder can hand it back
    assert store.requeue({"run_id": 3, "attempt": 2}) is True and store.requeue({"run_id": 3, "attempt": 3}) is False
    store.enqueue(8, {"run_id": 8, "owner": 3})
    assert store.take([], want=True) == {"run_id": 3, "attempt": 2}


def test_vdlab_worker_says_clearly_when_the_queue_is_not_configured_or_unreachable(database_url, monkeypatch,
                                                                                    capsys):
    from backend.cli import main

    monkeypatch.delenv("VDLAB_QUEUE_URL", raising=False)
    assert main(["worker", "--database-url", database_url]) == 2
    assert "VDLAB_QUEUE_URL" in capsys.readouterr().err
    url = f"redis://127.0.0.1:{free_port()}/0"
    assert main(["worker", "--database-url", database_url, "--queue-url", url]) == 1
    assert f"cannot reach Redis at {url}" in capsys.readouterr().err
    assert main(["worker", "--database-url", database_url, "--queue-url", url.replace("//", "//:SECRET@")]) == 1
    assert "cannot reach Redis at redis://:***@127.0.0.1" in capsys.readouterr().err
    assert main(["worker", "--database-url", database_url, "-n", "0"]) == 2


def test_the_queue_worker_warms_up_each_lab_that_names_a_cheap_experiment(monkeypatch):
    """``vdlab worker`` runs each lab's ``warm_up`` experiment before it forks its horses (the compiled
    kernels then load once per worker, not once per run); a failing warm-up costs speed, not the worker."""
    from backend.executors.job import warm_up_labs
    from labs import registry
    from labs.base import Lab

    named = {(lab.id, lab.warm_up) for lab in registry().values() if lab.warm_up}
    assert {("awd-coupling", "split-mu-corner"), ("handling-linear", "step-steer")} <= named
    for lab_id, exp in named:
        registry()[lab_id].experiment(exp)  # an experiment that exists (LabError otherwise)
    calls = []
    monkeypatch.setattr(Lab, "run", lambda self, exp, params, inputs, progress=None: calls.append((self.id, exp)))
    assert sorted(warm_up_labs()) == sorted(f"{a}/{b}" for a, b in named) and set(calls) == named

    def broken(self, exp, params, inputs, progress=None):
        raise RuntimeError("no kernel today")

    monkeypatch.setattr(Lab, "run", broken)
    assert warm_up_labs() == []


def test_a_fenced_queue_worker_forgets_its_waiting_runs_and_adopts_no_orphans(tmp_path):
    """A worker that cannot renew its lease fences: every run it holds is forgotten here (another worker
    runs it once the lease lapsed), none acknowledged as stored. The pool's fair queue was not a list:
    fence() raised TypeError and killed nothing. Nor does a queue worker take over runs an embedded
    server left behind (they are outside the queue: no lease, nothing to fence)."""
    from backend.executors.embedded import _Job
    from backend.executors.queue_worker import QueuePool

    settings = Settings(database_url=f"sqlite:///{tmp_path / 'fence.db'}", workers=1, secret_key="t")
    stored: list[int] = []
    pool = QueuePool(settings, init_database(settings.database_url), lambda run_id, _v: stored.append(run_id),
                     lambda payload: False)
    try:
        assert pool._heartbeat.sweep is None  # no take-over of embedded orphans
        jobs = [_Job(run_id, {"run_id": run_id, "owner": owner}) for run_id, owner in ((7, 1), (8, 2), (9, 1))]
        with pool._lock:
            for job in jobs:
                pool._jobs[job.run_id] = job
                pool._queue.append(job)
        assert pool.fence() == [7, 8, 9]
        assert len(pool._queue) == 0 and all(job.future.done() and job.future.result() is None for job in jobs)
        assert stored == []  # fenced runs are not acknowledged
    finally:
        pool.shutdown()
