"""A student's first open of an assignment whose reference answers simulate (truck-braking, awd-coupling:
~3 s of CPU each) must not stall the rest of the class: the draw runs in the reference pool, outside the
web process, and the request gives its admission slot back while it waits (backend/reference_pool.py).

Against a real ``vdlab serve`` (the pool's processes, the admission gate and the GIL are the point)."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import time
from pathlib import Path

import pytest
from sqlalchemy import select

from backend.db.session import dispose_engines, init_database
from backend.db.tables import Assignment, ParameterSetRow
from backend.params import draw
from benchmarks.load_class import RawHTTP, Server, create_class
from labs import get_lab

pytestmark = pytest.mark.timeout(180)

LAB = "truck-braking"
SECRET = "reference-pool-test"


async def _get(url: str, path: str, token: str) -> tuple[int, dict]:
    host, port = url.removeprefix("http://").split(":")
    conn = RawHTTP(host, int(port))
    try:
        status, _, data = await conn.request("GET", path, {"Authorization": f"Bearer {token}"})
    finally:
        await conn.close()
    return status, json.loads(data)


def test_a_slow_first_draw_leaves_the_one_admission_slot_to_other_requests(tmp_path):
    url = f"sqlite:///{tmp_path / 'pool.db'}"
    with init_database(url)() as db:
        assignment, people = create_class(db, LAB, 3, None, "POOL")
        db.commit()
        aid, tokens, student_ids = assignment.id, [t for _, t in people], [u.id for u, _ in people]
    # One request inside the app at a time, and a short queue wait: before the pool, a first open held the
    # slot (and the GIL) for its whole draw, and everything behind it was refused after the 1.5 s wait.
    env = {"VDLAB_SECRET_KEY": SECRET, "VDLAB_MAX_CONCURRENT_REQUESTS": "1", "VDLAB_REQUEST_QUEUE_TIMEOUT_S": "1.5"}
    with Server(url, env=env, workers=1) as server:
        async def scenario():
            opening = asyncio.create_task(_get(server.url, f"/api/v1/assignments/{aid}/me", tokens[0]))
            await asyncio.sleep(0.5)  # the draw (about 3 s of simulation) is under way
            during = [await _get(server.url, "/api/v1/auth/me", token) for token in tokens[1:]]
            drawing_still = not opening.done()
            return await opening, during, drawing_still

        (open_status, me), during, drawing_still = asyncio.run(scenario())
    assert [status for status, _ in during] == [200, 200], during  # before the pool: 503 for the first
    assert drawing_still, "the draw finished before the other requests were answered: nothing was shown"
    assert open_status == 200, me
    # What the pool drew and stored is the student's draw, computed here in this process.
    with init_database(url)() as db:
        row = db.scalar(select(ParameterSetRow).where(ParameterSetRow.student_id == student_ids[0]))
        seed, values, answers = draw(get_lab(LAB), SECRET, db.get(Assignment, aid), student_ids[0], 0)
    dispose_engines(url)
    assert (row.seed, row.values, row.reference_answers) == (seed, values, answers)
    assert answers  # truck-braking grades against simulated references
    shown = {p["name"]: p["value"] for p in me["parameters"]}
    assert shown and all(values[name] == value for name, value in shown.items())


def _descendants(pid: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                parent = int(Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except OSError:
                continue
            children.setdefault(parent, []).append(int(entry))
    out, todo = [], list(children.get(pid, []))
    while todo:
        p = todo.pop()
        out.append(p)
        todo += children.get(p, [])
    return out


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_the_pool_processes_end_when_the_server_is_killed(tmp_path):
    url = f"sqlite:///{tmp_path / 'kill.db'}"
    with init_database(url)() as db:
        assignment, people = create_class(db, "clutch-start", 1, None, "KILL")
        db.commit()
        aid, token = assignment.id, people[0][1]
    server = Server(url, workers=1)
    with server:
        status, _ = asyncio.run(_get(server.url, f"/api/v1/assignments/{aid}/me", token))
        assert status == 200
        left = _descendants(server.proc.pid)  # the fork server, its resource tracker, the pool's process
        assert left
        os.kill(server.proc.pid, signal.SIGKILL)
        server.proc.wait(5)
        deadline = time.monotonic() + 10.0
        while any(_running(p) for p in left) and time.monotonic() < deadline:
            time.sleep(0.2)
    dispose_engines(url)
    assert not [p for p in left if _running(p)], "processes of the killed server are still running"


def test_a_draw_that_fails_in_the_pool_is_the_same_409_and_stores_nothing(tmp_path):
    # Overrides valid one by one but not together (laden lighter than unladen), as a database edited by
    # hand could hold: the draw fails in the pool's process, and its ApiError must come back as it was.
    url = f"sqlite:///{tmp_path / 'bad.db'}"
    with init_database(url)() as db:
        assignment, people = create_class(db, LAB, 1, None, "BAD")
        assignment.parameter_overrides = {"mass_unladen": 15000.0, "mass_laden": 12000.0}
        db.commit()
        aid, token = assignment.id, people[0][1]
    with Server(url, workers=1) as server:
        status, body = asyncio.run(_get(server.url, f"/api/v1/assignments/{aid}/me", token))
    with init_database(url)() as db:
        stored = db.scalar(select(ParameterSetRow).where(ParameterSetRow.assignment_id == aid))
    dispose_engines(url)
    assert status == 409, body
    assert "parameter overrides do not give a valid parameter set" in body["error"]["message"]
    assert "mass_laden must be greater than mass_unladen" in body["error"]["message"]
    assert stored is None
