"""One draw of a student's parameter set per student and assignment at a time (issue 20).

Before: 16 concurrent ``POST /runs`` of a student without a set each drew it (and simulated its
reference answers) inside its request, holding its admission slot; 12 concurrent first opens made 12
draws; a classmate's first open took 6x its time alone. The draw here is the reference pool's, slowed to
DRAW_S and counted (in this process, around the pool's own call).
"""

from __future__ import annotations

import asyncio
import threading
import time

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

import labs
from backend import reference_pool
from backend.app import create_app
from backend.config import Settings
from backend.db.tables import Assignment, Course, Membership, ParameterSetRow
from tests.api.test_runs import FIRST_ORDER, signed_in

pytestmark = pytest.mark.timeout(120)

DRAW_S = 1.0


@pytest.fixture
def counted_draws(monkeypatch):
    """Every draw through the app's reference pool, counted per student, each taking DRAW_S longer."""
    counts: dict[int, int] = {}
    original = reference_pool.ReferencePool.draw

    async def slow_draw(self, lab, secret, assignment_id, overrides, student_id, roll):
        counts[student_id] = counts.get(student_id, 0) + 1
        await asyncio.sleep(DRAW_S)
        return await original(self, lab, secret, assignment_id, overrides, student_id, roll)

    monkeypatch.setattr(reference_pool.ReferencePool, "draw", slow_draw)
    return counts


def test_bursts_of_first_accesses_draw_once_and_a_classmate_is_not_delayed(tmp_path, monkeypatch, counted_draws):
    monkeypatch.setitem(labs.registry(), FIRST_ORDER.id, FIRST_ORDER)
    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'draws.db'}", workers=1, secret_key="t",
                              max_concurrent_requests=8))
    with TestClient(app) as client:
        runner, opener, classmate, alone = (signed_in(app, username=n) for n in ("runner", "opener", "mate", "alone"))
        with app.state.sessionmaker() as db:
            course = Course(code="D1", title="draws")
            db.add(course)
            db.flush()
            db.add_all([Membership(course_id=course.id, user_id=p.id, role="student")
                        for p in (runner, opener, classmate, alone)])
            a = Assignment(course_id=course.id, lab_id=FIRST_ORDER.id, title="first order")
            db.add(a)
            db.commit()
            aid = a.id
        me = f"/api/v1/assignments/{aid}/me"
        t0 = time.monotonic()
        assert client.get(me, headers=alone.headers).status_code == 200
        alone_s = time.monotonic() - t0

        codes: list[int] = []
        run = {"lab": FIRST_ORDER.id, "experiment": "step", "assignment": aid}
        burst = [threading.Thread(target=lambda: codes.append(
            client.post("/api/v1/runs", json=run, headers=runner.headers).status_code)) for _ in range(16)]
        burst += [threading.Thread(target=lambda: codes.append(
            client.get(me, headers=opener.headers).status_code)) for _ in range(12)]
        for t in burst:
            t.start()
        time.sleep(0.2)
        t0 = time.monotonic()
        r = client.get(me, headers=classmate.headers)
        classmate_s = time.monotonic() - t0
        for t in burst:
            t.join(60)
        assert r.status_code == 200, r.text
        assert set(codes) <= {200, 201, 202} and len(codes) == 28, codes
        # one draw per student, however many of their requests asked at once
        assert counted_draws == {alone.id: 1, runner.id: 1, opener.id: 1, classmate.id: 1}, counted_draws
        assert classmate_s < 1.5 * alone_s + 1.0, (classmate_s, alone_s)
        with app.state.sessionmaker() as db:
            assert db.scalar(select(func.count(ParameterSetRow.id)).where(ParameterSetRow.assignment_id == aid)) == 4
