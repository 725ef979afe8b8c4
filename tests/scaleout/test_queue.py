"""Runs through the real job queue (Redis) and `vdlab worker` processes (issues 12.2, 12.5 and 24).

Real `vdlab worker` processes (tests/scaleout/processes.py) on a throw-away PostgreSQL database and
redis-server (tests/servers.py), loopback only. Web processes are real `vdlab serve` processes where
only real labs are needed (500 runs, a web process killed), and an in-process app where a test lab
must run slowly, get stuck or crash (tests/scaleout/queue_lab.py: the workers import it from the
payload's module; the repository is on their PYTHONPATH).

The queue's recovery intervals are shortened (VDLAB_QUEUE_*) where a test is not about them, so a dead
worker's run is found in a few seconds; the behaviour is the same. tests/scaleout/test_faults.py checks
the documented bound with the default settings.
"""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import httpx2 as httpx
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select
from sqlalchemy.orm import defer

import labs
from backend.app import create_app
from backend.config import Settings
from backend.db.session import init_database, session_factory
from backend.db.tables import Run, User
from backend.security import issue_token
from tests.conftest import make_user
from tests.scaleout.queue_lab import QUEUE_LAB

ROOT = Path(__file__).resolve().parents[2]
API = "/api/v1"
WALL_LIMIT_S = 4.0
# Beat every 0.5 s, a lease lapses 3 s after the last beat, maintenance every second: a dead worker's
# run is retried within ~4 s.
FAST_RECOVERY = {"VDLAB_QUEUE_BEAT_S": "0.5", "VDLAB_QUEUE_LEASE_S": "3", "VDLAB_QUEUE_MAINTENANCE_INTERVAL_S": "1"}
READY = "listening on queue"
FINISHED = ("done", "failed")


def queue_env(database_url: str, redis_url: str, **extra: str) -> dict[str, str]:
    return {"VDLAB_DATABASE_URL": database_url, "VDLAB_QUEUE_URL": redis_url, "VDLAB_SECRET_KEY": "queue-test",
            "VDLAB_RUN_WALL_TIME_S": f"{WALL_LIMIT_S:g}", "PYTHONPATH": str(ROOT), **FAST_RECOVERY, **extra}


def start_workers(service_processes, env: dict[str, str], n: int, per_process: int = 1) -> list:
    """``n`` `vdlab worker -n per_process` processes, each ready when its log says it listens."""
    return [service_processes.worker(["worker", "-n", str(per_process)], env, ready=READY, timeout_s=90)
            for _ in range(n)]


def bearer(database_url: str, username: str = "student") -> dict[str, str]:
    """A student and a bearer token made directly in the shared database."""
    from backend import accounts

    with init_database(database_url)() as db:
        user, _ = accounts.create_user(db, username, "student", password="a-long-test-password")
        token, _, _ = issue_token(db, user, "bearer", 2.0)
        db.commit()
    return {"Authorization": f"Bearer {token}"}


def rows(database_url: str, *where) -> list[Run]:
    with session_factory(database_url)() as db:  # the migrated database's cached engine
        return list(db.scalars(select(Run).where(*where).options(defer(Run.data)).order_by(Run.id)))


def count(database_url: str, *where) -> int:
    with session_factory(database_url)() as db:
        return db.scalar(select(func.count()).select_from(Run).where(*where)) or 0


def wait_until(condition, timeout_s: float, what: str, logs=lambda: ""):
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"{what}: not within {timeout_s:g} s\n{logs()}", pytrace=False)
        time.sleep(0.2)


# --------------------------------------------------------------------------------------------
# An in-process web app on the queue, with the test lab
# --------------------------------------------------------------------------------------------


@pytest.fixture
def queue_app(postgres_url, redis_url, monkeypatch):
    monkeypatch.setitem(labs.registry(), QUEUE_LAB.id, QUEUE_LAB)
    settings = Settings(database_url=postgres_url, queue_url=redis_url, secret_key="queue-test",
                        run_wall_time_s=WALL_LIMIT_S, workers=1)
    app = create_app(settings)
    with TestClient(app) as client:
        yield app, client


def post(client, headers, experiment="sleep", wait: float = 30, **body):
    body.setdefault("lab", QUEUE_LAB.id)
    return client.post(f"{API}/runs", params={"wait": wait}, json={"experiment": experiment, **body},
                       headers=headers)


def signed_in(app) -> dict[str, str]:
    person = make_user(app, "student")
    with app.state.sessionmaker() as db:
        token, _, _ = issue_token(db, db.get(User, person.id), "bearer", 1.0)
        db.commit()
    return {"Authorization": f"Bearer {token}"}


def test_queue_runs_answer_as_the_embedded_pool_does(queue_app, postgres_url, redis_url, service_processes,
                                                     tmp_path, monkeypatch):
    app, client = queue_app
    start_workers(service_processes, queue_env(postgres_url, redis_url), 1)
    headers = signed_in(app)
    assert app.state.runner.executor.owner == "queue"

    embedded = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'embedded.db'}", secret_key="e",
                                   run_wall_time_s=WALL_LIMIT_S, workers=1))
    with TestClient(embedded) as eclient:
        eheaders = signed_in(embedded)
        for experiment, extra in (("sleep", {"inputs": {"seconds": 0.1}, "parameters": {"gain": 3.0}}),
                                  ("boom", {})):
            q, e = post(client, headers, experiment, **extra), post(eclient, eheaders, experiment, **extra)
            assert q.status_code == e.status_code == 201, (q.text, e.text, service_processes.logs())
            volatile = {"id", "created_at", "started_at", "finished_at", "wall_time_s"}
            qj, ej = q.json(), e.json()
            assert {k: v for k, v in qj.items() if k not in volatile} == \
                   {k: v for k, v in ej.items() if k not in volatile}
            got = client.get(f"{API}/runs/{qj['id']}", headers=headers).json()
            assert {k: v for k, v in got.items() if k != "wall_time_s"} == \
                   {k: v for k, v in qj.items() if k != "wall_time_s"}
        assert "ZeroDivisionError" in qj["error"]

    # Progress and "running" come from the database, written by the worker.
    r = post(client, headers, inputs={"seconds": 3.0, "steps": 30}, wait=0)
    assert r.status_code == 202 and r.json()["status"] == "queued"
    seen = set()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        run = client.get(f"{API}/runs/{r.json()['id']}", headers=headers).json()
        seen.add((run["status"], run["progress"]))
        if run["status"] in FINISHED:
            break
        time.sleep(0.1)
    assert run["status"] == "done"
    assert {p for s, p in seen if s == "running" and 0 < p < 1}, seen
    assert [row.executions for row in rows(postgres_url)] == [1, 1, 1]
    assert {row.runner for row in rows(postgres_url)} == {"queue"}


def test_wall_time_limit_in_the_queue_also_stops_a_run_stuck_in_c_code(queue_app, postgres_url, redis_url,
                                                                        service_processes):
    app, client = queue_app
    start_workers(service_processes, queue_env(postgres_url, redis_url), 1)
    headers = signed_in(app)
    for experiment, bound in (("sleep", WALL_LIMIT_S + 4), ("stuck", WALL_LIMIT_S + 8)):
        t0 = time.monotonic()
        r = post(client, headers, experiment, inputs={"seconds": 60, "steps": 60}, wait=40)
        elapsed = time.monotonic() - t0
        assert r.status_code == 201, (r.text, service_processes.logs())
        assert r.json()["status"] == "failed"
        assert r.json()["error"].startswith(f"stopped after {WALL_LIMIT_S:g} s: the wall-time limit"), r.json()
        assert elapsed < bound, (experiment, elapsed)
    assert [row.executions for row in rows(postgres_url)] == [1, 1]  # a run over its limit is not retried
    nxt = post(client, headers, inputs={"seconds": 0.1})
    assert nxt.status_code == 201 and nxt.json()["status"] == "done"


def test_a_run_that_kills_its_process_is_retried_once_then_failed_with_a_message(queue_app, postgres_url,
                                                                                 redis_url, service_processes):
    app, client = queue_app
    start_workers(service_processes, queue_env(postgres_url, redis_url), 1)
    headers = signed_in(app)
    r = post(client, headers, "crash", wait=40)
    assert r.status_code == 201, (r.text, service_processes.logs())
    run = r.json()
    assert run["status"] == "failed" and "exited with status 3" in run["error"], run["error"]
    assert rows(postgres_url)[0].executions == 2  # the first execution and its one retry


def holder_of(redis_url: str, run_id: int, queue_name: str = "vdlab-runs") -> tuple[str, int]:
    """The worker id holding a run in the queue, and that worker's pid (ids are host-pid-random)."""
    from redis import Redis

    from backend.executors.redis_queue import Keys, member

    connection, keys = Redis.from_url(redis_url), Keys(queue_name)
    for raw in connection.smembers(keys.workers):
        holder = raw.decode()
        if connection.hexists(keys.active(holder), member(run_id)):
            return holder, int(holder.rsplit("-", 2)[1])
    raise AssertionError(f"no worker holds run {run_id}")


def test_a_worker_killed_mid_run_with_its_process_is_retried_by_another_worker(queue_app, postgres_url, redis_url,
                                                                                service_processes):
    app, client = queue_app
    workers = start_workers(service_processes, queue_env(postgres_url, redis_url), 2)
    headers = signed_in(app)
    run_id = post(client, headers, inputs={"seconds": 3.0, "steps": 30}, wait=0).json()["id"]
    wait_until(lambda: rows(postgres_url, Run.id == run_id)[0].status == "running", 20, "the run started",
               service_processes.logs)
    _, pid = holder_of(redis_url, run_id)
    victim = next(p for p in workers if p.pid == pid)
    killed_at = time.monotonic()
    victim.kill()  # the worker, its fork server and its simulation processes: a machine lost
    row = wait_until(lambda: next((r for r in rows(postgres_url, Run.id == run_id) if r.status in FINISHED), None),
                     40, "the killed run finished", service_processes.logs)
    assert row.status == "done", row.error
    assert row.executions == 2  # once on the killed worker, once on the other
    assert time.monotonic() - killed_at < 40
    assert client.get(f"{API}/runs/{run_id}", headers=headers).json()["status"] == "done"


# --------------------------------------------------------------------------------------------
# Real web processes: 500 runs, a web process killed
# --------------------------------------------------------------------------------------------


async def _submit_all(urls: list[str], headers: dict[str, str], bodies: list[dict]) -> list[tuple[int, dict]]:
    limits = httpx.Limits(max_connections=16)
    async with httpx.AsyncClient(timeout=60, limits=limits) as client:
        semaphore = asyncio.Semaphore(16)

        async def one(k: int, body: dict):
            async with semaphore:
                r = await client.post(f"{urls[k % len(urls)]}{API}/runs", json=body, headers=headers)
                return r.status_code, r.json()

        return await asyncio.gather(*(one(k, b) for k, b in enumerate(bodies)))


def clutch_bodies(n: int, offset: int = 0) -> list[dict]:
    # distinct vehicle masses: no run is served from the cache
    return [{"lab": "clutch-start", "experiment": "vehicle-start",
             "parameters": {"vehicle_mass": 1200.0 + 0.5 * (k + offset)}} for k in range(n)]


def test_500_runs_over_two_web_processes_and_two_workers_all_finish_each_executed_once(
        postgres_url, redis_url, service_processes):
    # one user's 500 runs: above the per-user cap of queued runs (fair share, tested on its own)
    env = queue_env(postgres_url, redis_url, VDLAB_MAX_QUEUED_RUNS_PER_USER="1000")
    webs = [service_processes.serve(env) for _ in range(2)]
    # Two worker commands of two simulation processes each.
    start_workers(service_processes, env, 2, per_process=2)
    headers = bearer(postgres_url)
    t0 = time.monotonic()
    answers = asyncio.run(_submit_all([w.url for w in webs], headers, clutch_bodies(500)))
    assert [code for code, _ in answers] == [202] * 500, answers[:3]
    wait_until(lambda: count(postgres_url, Run.status.in_(FINISHED)) == 500, 240, "500 runs finished",
               service_processes.logs)
    elapsed = time.monotonic() - t0
    done = rows(postgres_url)
    assert len(done) == 500 and {r.status for r in done} == {"done"}, {r.error for r in done}
    assert [r.executions for r in done] == [1] * 500  # none twice, none skipped
    assert all(r.cached_from is None for r in done)
    assert len({a["id"] for _, a in answers}) == 500
    print(f"500 runs through 2 web + 2 workers in {elapsed:.1f} s")


def test_a_killed_web_process_loses_nothing_committed_and_the_other_keeps_serving(
        postgres_url, redis_url, service_processes):
    env = queue_env(postgres_url, redis_url)
    a, b = (service_processes.serve(env) for _ in range(2))
    start_workers(service_processes, env, 1)
    headers = bearer(postgres_url)
    answers = asyncio.run(_submit_all([a.url], headers, clutch_bodies(40)))
    assert [code for code, _ in answers] == [202] * 40
    a.kill()  # SIGKILL, runs still queued in Redis
    ids = [body["id"] for _, body in answers]
    with httpx.Client(base_url=b.url, headers=headers, timeout=30) as client:
        r = client.post(f"{API}/runs", params={"wait": 30}, json=clutch_bodies(1, offset=1000)[0])
        assert r.status_code == 201 and r.json()["status"] == "done", r.text
        wait_until(lambda: all(client.get(f"{API}/runs/{i}").json()["status"] == "done" for i in ids), 60,
                   "the killed process's runs finished", service_processes.logs)
    with init_database(postgres_url)() as db:
        assert db.scalar(select(func.count()).select_from(Run)) == 41
        assert db.scalar(select(func.sum(Run.executions))) == 41
