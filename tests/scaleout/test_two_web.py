"""Two `vdlab serve` processes on one database behave as one (issue 12.3 and 12.5).

Real processes (tests/scaleout/processes.py), each in a working directory of its own (two machines
share only the database), on loopback, on PostgreSQL and on SQLite (one file that two processes on one
machine share). The generated server secret is left unset on purpose: the processes must find the
same one in the database.

- 200 concurrent submissions spread over both processes keep the attempt limit exact;
- a student's parameter set is the same whichever process draws or serves it, and it is the draw
  the stored secret gives (recomputed here from the database, not taken from either process);
- one process killed with SIGKILL: the other keeps serving, and every submission and run the killed
  one had committed is there, with its data.
"""

from __future__ import annotations

import asyncio
import collections
import json
import time
from dataclasses import dataclass

import pytest
from sqlalchemy import select

from backend.db.session import dispose_engines, init_database
from backend.db.tables import Assignment, ParameterSetRow, ServerValue, Submission
from backend.params import draw, lab_of
from backend.secrets_store import SECRET_NAME
from backend.security import derive_seed
from benchmarks.load_class import RawHTTP, create_class

pytestmark = pytest.mark.timeout(180)

LAB = "clutch-start"
ANSWER = json.dumps({"answers": {"vehicle_inertia": "1.5"}}).encode()
CLIENT_TIMEOUT_S = 45.0


@pytest.fixture(params=["postgresql", "sqlite"])
def shared_database(request, tmp_path) -> str:
    if request.param == "postgresql":
        return request.getfixturevalue("postgres_url")
    return f"sqlite:///{tmp_path / 'shared.db'}"


def web_env(url: str) -> dict[str, str]:
    # no VDLAB_SECRET_KEY: the generated secret must be one for both processes
    return {"VDLAB_DATABASE_URL": url, "VDLAB_WORKERS": "1"}


def start_pair(service_processes, url: str):
    a = service_processes.serve(web_env(url), wait=False)
    b = service_processes.serve(web_env(url), wait=False)
    return a.wait_healthy(), b.wait_healthy()


@dataclass
class Seeded:
    assignment_id: int
    user_ids: list[int]
    tokens: list[str]


def seed_class(url: str, students: int, max_attempts: int | None) -> Seeded:
    """A course, ``students`` students with bearer tokens and a clutch-start assignment; no parameter
    sets yet (the processes draw them, racing each other)."""
    make_session = init_database(url)
    with make_session() as db:
        a, people = create_class(db, LAB, students, max_attempts, "TWO")
        db.commit()
        ids, tokens = [u.id for u, _ in people], [t for _, t in people]
        return Seeded(a.id, ids, tokens)


async def request(url: str, method: str, path: str, token: str, body: bytes = b"",
                  timeout: float = CLIENT_TIMEOUT_S) -> tuple[int | None, dict]:
    """One request on its own connection (students on their own machines). A 503 (admission: the
    process is full) is sent again after its Retry-After, as a client should: it stored nothing."""
    host, port = url.removeprefix("http://").split(":")
    deadline = time.monotonic() + timeout
    while True:
        conn = RawHTTP(host, int(port))
        try:
            async with asyncio.timeout(max(0.1, deadline - time.monotonic())):
                status, headers, data = await conn.request(method, path, {"Authorization": f"Bearer {token}"}, body)
        except (TimeoutError, OSError, ConnectionError, asyncio.IncompleteReadError) as exc:
            return None, {"error": type(exc).__name__}
        finally:
            await conn.close()
        if status != 503 or time.monotonic() > deadline:
            return status, json.loads(data) if data else {}
        await asyncio.sleep(min(float(headers.get("retry-after", "1")), 2.0))


def stored_attempts(url: str, assignment_id: int) -> dict[int, list[int]]:
    with init_database(url)() as db:
        rows = db.execute(select(Submission.student_id, Submission.attempt)
                          .where(Submission.assignment_id == assignment_id)).all()
    per: dict[int, list[int]] = collections.defaultdict(list)
    for student, attempt in rows:
        per[student].append(attempt)
    return {k: sorted(v) for k, v in per.items()}


def test_200_concurrent_submissions_over_two_processes_keep_attempt_limits_exact(service_processes, shared_database):
    students, per_student, max_attempts = 20, 10, 7
    seeded = seed_class(shared_database, students, max_attempts)
    a, b = start_pair(service_processes, shared_database)
    path = f"/api/v1/assignments/{seeded.assignment_id}/submissions"

    async def release():
        start = asyncio.Event()

        async def one(k: int, j: int):
            await start.wait()
            server = (a, b)[(k + j) % 2]  # every student's 10 submissions alternate between the processes
            return k, server.name, *(await request(server.url, "POST", path, seeded.tokens[k], ANSWER))

        tasks = [asyncio.create_task(one(k, j)) for k in range(students) for j in range(per_student)]
        await asyncio.sleep(0.05)
        start.set()
        return await asyncio.gather(*tasks)

    outcomes = asyncio.run(release())
    codes = collections.Counter(status for _k, _name, status, _body in outcomes)
    assert codes == {201: students * max_attempts, 409: students * (per_student - max_attempts)}, (
        f"{codes}; {[body for *_, s, body in outcomes if s not in (201, 409)][:3]}\n{service_processes.logs()}")
    assert {name for _k, name, status, _b in outcomes if status == 201} == {a.name, b.name}  # both took some
    stored = stored_attempts(shared_database, seeded.assignment_id)
    assert stored == {uid: list(range(1, max_attempts + 1)) for uid in seeded.user_ids}
    # every 201 named its attempt number: per student they are 1..7, each once
    got = collections.defaultdict(list)
    for k, _name, status, body in outcomes:
        if status == 201:
            got[k].append(body["attempt"])
    assert all(sorted(v) == list(range(1, max_attempts + 1)) for v in got.values()), got
    dispose_engines(shared_database)


def test_a_students_parameter_set_is_the_same_from_either_process(service_processes, shared_database):
    students = 12
    seeded = seed_class(shared_database, students, None)
    a, b = start_pair(service_processes, shared_database)
    path = f"/api/v1/assignments/{seeded.assignment_id}/me"

    async def open_on_both():
        # each student opens the assignment on both processes at once: both race to draw the set
        tasks = [request(s.url, "GET", path, seeded.tokens[k]) for k in range(students) for s in (a, b)]
        return await asyncio.gather(*tasks)

    answers = asyncio.run(open_on_both())
    assert all(status == 200 for status, _ in answers), [body for status, body in answers if status != 200][:3]
    for k in range(students):
        on_a, on_b = answers[2 * k][1], answers[2 * k + 1][1]
        assert on_a["parameters"] == on_b["parameters"], k
    # and it is the stored secret's draw: recomputed here, from the database alone
    with init_database(shared_database)() as db:
        secrets = list(db.scalars(select(ServerValue.value).where(ServerValue.name == SECRET_NAME)))
        assert len(secrets) == 1
        assignment = db.get(Assignment, seeded.assignment_id)
        rows = list(db.scalars(select(ParameterSetRow).where(ParameterSetRow.assignment_id == assignment.id)))
        assert sorted(r.student_id for r in rows) == sorted(seeded.user_ids)  # one set each, none twice
        lab = lab_of(assignment)
        for row in rows:
            assert row.seed == derive_seed(secrets[0], assignment.id, row.student_id, 0)
            seed, values, answers_ref = draw(lab, secrets[0], assignment, row.student_id, 0)
            assert row.values == json.loads(json.dumps(values))
            assert row.reference_answers == json.loads(json.dumps(answers_ref))
    # neither process wrote a secret of its own to its disk (each has its own working directory)
    for proc in (a, b):
        assert not [p.name for p in proc.cwd.iterdir() if "secret" in p.name]
    dispose_engines(shared_database)


def test_one_process_killed_the_other_serves_and_nothing_committed_is_lost(service_processes, shared_database):
    seeded = seed_class(shared_database, 4, None)
    doomed, survivor = start_pair(service_processes, shared_database)
    submit = f"/api/v1/assignments/{seeded.assignment_id}/submissions"

    def run_body(acceleration: float) -> bytes:
        return json.dumps({"lab": "truck-braking", "experiment": "axle-scales",
                           "inputs": {"acceleration": acceleration}}).encode()

    async def on_doomed():
        subs = await asyncio.gather(*[request(doomed.url, "POST", submit, t, ANSWER)
                                      for t in seeded.tokens for _ in range(2)])
        runs = await asyncio.gather(*[request(doomed.url, "POST", "/api/v1/runs?wait=40", t, run_body(0.5 + k / 10))
                                      for k, t in enumerate(seeded.tokens)])
        return subs, runs

    subs, runs = asyncio.run(on_doomed())
    assert [s for s, _ in subs] == [201] * 8, subs
    assert [s for s, _ in runs] == [201] * 4 and all(r["status"] == "done" for _, r in runs), runs
    doomed.kill()  # SIGKILL to its whole process group: a machine lost, no clean shutdown
    assert not doomed.group_alive()

    async def on_survivor():
        lists = await asyncio.gather(*[request(survivor.url, "GET", submit, t) for t in seeded.tokens])
        got_runs = await asyncio.gather(*[request(survivor.url, "GET", f"/api/v1/runs/{r['id']}", t)
                                          for (_, r), t in zip(runs, seeded.tokens)])
        data = await asyncio.gather(*[request(survivor.url, "GET", f"/api/v1/runs/{r['id']}/data", t)
                                      for (_, r), t in zip(runs, seeded.tokens)])
        more_sub = await request(survivor.url, "POST", submit, seeded.tokens[0], ANSWER)
        more_run = await request(survivor.url, "POST", "/api/v1/runs?wait=40", seeded.tokens[0], run_body(1.5))
        return lists, got_runs, data, more_sub, more_run

    lists, got_runs, data, more_sub, more_run = asyncio.run(on_survivor())
    committed = collections.defaultdict(set)
    for (_, body), k in zip(subs, [k for k in range(4) for _ in range(2)]):
        committed[k].add(body["id"])
    for k, (status, page) in enumerate(lists):
        assert status == 200, page
        assert {s["id"] for s in page["items"]} == committed[k], (k, page)
    for (_, before), (status, after) in zip(runs, got_runs):
        assert status == 200 and after["status"] == "done" and after["metrics"] == before["metrics"], after
    assert all(status == 200 and body.get("datasets") for status, body in data), [s for s, _ in data]
    assert more_sub[0] == 201 and more_sub[1]["attempt"] == 3, more_sub
    assert more_run[0] == 201 and more_run[1]["status"] == "done", (more_run, service_processes.logs())
    dispose_engines(shared_database)
