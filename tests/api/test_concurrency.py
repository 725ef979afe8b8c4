"""A class at the deadline against a real ``vdlab serve`` on loopback (issue 8).

Before the admission gate these collapsed: the token lookup of each request held a pooled
connection while its next step waited for one of AnyIO's 40 threads, and those threads were all
held by requests waiting for a connection (pool timeouts after 30 s, "database is locked", attempts
stored for requests whose client had given up). Every test here is bounded: a fixed number of
requests, a client timeout per request, loopback only, the server stopped at the end.
"""

from __future__ import annotations

import asyncio
import collections

import pytest

from backend.admission import Gate, Overloaded
from benchmarks.load_class import check, run_class

pytestmark = pytest.mark.timeout(180)

CLIENT_TIMEOUT_S = 60.0  # a request without an answer by then counts as lost


def test_400_class_requests_with_200_concurrent_submissions_all_answered_attempts_exact(tmp_path):
    # 40 students x (5 submissions, 3 GET /auth/me, 2 run polls), all released at once; 3 attempts
    students, per_student, max_attempts = 40, 5, 3
    report = run_class(students, per_student, max_attempts, me=3, polls=2, timeout=CLIENT_TIMEOUT_S, tmp=tmp_path)
    assert len(report.outcomes) == 400 and len(report.codes("submit")) and sum(report.codes("submit").values()) == 200
    assert report.codes("submit") == {201: students * max_attempts, 409: students * (per_student - max_attempts)}
    assert report.codes("me") == {200: students * 3} and report.codes("poll") == {200: students * 2}
    assert all(n == max_attempts for n in report.stored_attempts.values()), report.stored_attempts
    assert check(report, students, per_student, max_attempts) == []
    assert max(report.latencies()) < 30.0  # "within seconds" on a loaded 2-core machine, with room


def test_overload_is_a_fast_503_with_retry_after_and_stores_nothing(tmp_path):
    # One request at a time and no queue: everything that arrives meanwhile is refused at once.
    env = {"VDLAB_MAX_CONCURRENT_REQUESTS": "1", "VDLAB_MAX_QUEUED_REQUESTS": "2"}
    students, per_student, max_attempts = 40, 5, 3
    report = run_class(students, per_student, max_attempts, timeout=CLIENT_TIMEOUT_S, env=env, tmp=tmp_path)
    codes = report.codes("submit")
    assert None not in codes and not any(c >= 500 and c != 503 for c in codes), codes
    refused = [o for o in report.outcomes if o.status == 503]
    assert refused, codes  # 200 at once cannot all fit through one slot and a queue of two
    assert all(o.retry_after and int(o.retry_after) >= 1 for o in refused)
    assert max(o.seconds for o in refused) < 5.0  # refused fast, not after a timeout
    # a refused submission stored nothing: stored attempts are exactly the 201s each student got
    got = collections.Counter(o.student for o in report.outcomes if o.status == 201)
    for k, user_id in enumerate(sorted(report.stored_attempts)):
        assert report.stored_attempts[user_id] == got[k] <= max_attempts
    assert report.attempt_numbers_ok


# --------------------------------------------------------------------------------------------
# The gate itself (no server)
# --------------------------------------------------------------------------------------------


def test_gate_is_fifo_and_passes_a_released_slot_on():
    async def main():
        gate = Gate(slots=1, queue_timeout_s=5, max_queued=10)
        order = []
        await gate.acquire()

        async def waiter(name):
            await gate.acquire()
            order.append(name)
            gate.release()

        tasks = [asyncio.create_task(waiter(n)) for n in "abc"]
        await asyncio.sleep(0.01)
        assert gate.waiting == 3 and gate.busy == 1
        gate.release()
        await asyncio.gather(*tasks)
        assert order == ["a", "b", "c"] and gate.busy == 0 and gate.waiting == 0

    asyncio.run(main())


def test_gate_refuses_after_its_timeout_and_when_the_queue_is_full():
    async def main():
        gate = Gate(slots=1, queue_timeout_s=0.05, max_queued=1)
        await gate.acquire()
        first = asyncio.create_task(gate.acquire())
        await asyncio.sleep(0)
        with pytest.raises(Overloaded) as full:
            await gate.acquire()  # one is queued already: refused at once
        assert full.value.retry_after >= 1
        with pytest.raises(Overloaded):
            await first  # waited its 0.05 s
        assert gate.waiting == 0 and gate.busy == 1
        gate.release()
        assert gate.busy == 0

    asyncio.run(main())


def test_a_queue_longer_than_the_timeout_drains_is_refused_at_once():
    async def main():
        gate = Gate(slots=2, queue_timeout_s=1.0, max_queued=1000)
        gate._hold_s = 0.1  # requests have held a slot 0.1 s lately: 2 slots serve 20 in 1 s
        await gate.acquire()
        await gate.acquire()
        queued = [asyncio.create_task(gate.acquire()) for _ in range(20)]
        await asyncio.sleep(0)
        assert gate.waiting == 20  # the 20th in the queue is expected to start within 1 s
        with pytest.raises(Overloaded) as refused:
            await gate.acquire()  # the 21st would time out: refused without waiting
        assert refused.value.retry_after >= 1
        for _ in range(22):
            gate.release()
        await asyncio.gather(*queued)

    asyncio.run(main())


def test_a_cancelled_waiter_leaves_no_slot_behind():
    async def main():
        gate = Gate(slots=1, queue_timeout_s=5, max_queued=10)
        await gate.acquire()
        task = asyncio.create_task(gate.acquire())
        await asyncio.sleep(0)
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
        assert gate.waiting == 0
        gate.release()
        assert gate.busy == 0

    asyncio.run(main())


def test_pools_are_sized_for_the_admitted_requests(app, settings):
    from anyio import to_thread
    from fastapi.testclient import TestClient

    engine = app.state.sessionmaker.kw["bind"]
    assert engine.pool.size() >= settings.max_concurrent_requests
    with TestClient(app) as client:
        tokens = client.portal.call(lambda: to_thread.current_default_thread_limiter().total_tokens)
    assert tokens >= settings.max_concurrent_requests


def test_a_run_waited_for_gives_its_slot_back(tmp_path, monkeypatch):
    # One slot, a short queue: a POST /runs?wait=S holds no slot while it waits for its run, so
    # other requests are served meanwhile (else they would be refused after the 1 s queue wait).
    import threading
    import time

    from fastapi.testclient import TestClient

    import labs
    from backend.app import create_app
    from backend.config import Settings
    from tests.api.test_runs import FIRST_ORDER, signed_in

    monkeypatch.setitem(labs.registry(), FIRST_ORDER.id, FIRST_ORDER)
    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 't.db'}", workers=1, secret_key="t",
                              max_concurrent_requests=1, request_queue_timeout_s=1.0))
    with TestClient(app) as client:
        alice = signed_in(app)
        client.post("/api/v1/runs", params={"wait": 10}, headers=alice.headers,
                    json={"lab": FIRST_ORDER.id, "experiment": "step"})  # the worker is up
        answer = {}

        def long_run():
            answer["run"] = client.post("/api/v1/runs", params={"wait": 20}, headers=alice.headers,
                                        json={"lab": FIRST_ORDER.id, "experiment": "sleep",
                                              "inputs": {"seconds": 2.5, "steps": 5}})

        t = threading.Thread(target=long_run)
        t.start()
        time.sleep(0.8)
        t0 = time.monotonic()
        me = client.get("/api/v1/auth/me", headers=alice.headers)
        assert me.status_code == 200 and time.monotonic() - t0 < 1.0, me.text
        t.join(30)
        assert answer["run"].status_code == 201 and answer["run"].json()["status"] == "done"
        assert app.state.admission.busy == 0
