"""Races that the database must decide, on SQLite and on a real PostgreSQL server (issue 12.1).

Each test runs once per backend ([sqlite], [postgresql]: tests/conftest.py). Real threads, each with its
own session and so its own connection, start together at a barrier; on PostgreSQL (READ COMMITTED, row
locks, many writers at once) a check-then-write that is only safe under SQLite's single writer fails here.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

import backend.api.auth as auth_api
from backend import params
from backend.db.tables import Assignment, LoginFailure, ParameterSetRow, Submission
from tests.api.test_grading import FAKE_LAB, fake_lab  # noqa: F401 (fixture)
from tests.conftest import enrol, login, make_user

API = "/api/v1"


@pytest.fixture
def settings(settings):
    # All 50 requests admitted at once (backend.admission would queue or refuse some): the database, not
    # the gate, must decide the races. The pool is sized from this, so each request has its connection.
    settings.max_concurrent_requests = 64
    return settings


@pytest.fixture
def client(app):
    return TestClient(app)  # no run workers needed: no lifespan


def together(n: int, work) -> list:
    """``work(i)`` in ``n`` threads released at once; their results in order (an exception is re-raised)."""
    barrier = threading.Barrier(n, timeout=30)

    def one(i: int):
        barrier.wait()
        return work(i)

    with ThreadPoolExecutor(max_workers=n) as pool:
        return list(pool.map(one, range(n)))


@pytest.fixture
def course_with_student(app, client, fake_lab):
    teacher = login(client, make_user(app, "teacher"))
    student = login(client, make_user(app, "student"))
    r = client.post(f"{API}/courses", headers=teacher.headers, json={"code": "RACE1", "title": "Races"})
    assert r.status_code == 201, r.text
    enrol(app, r.json()["id"], student, "student")
    return teacher, student, r.json()["id"]


def test_concurrent_first_access_creates_one_parameter_set(app, course_with_student):
    teacher, student, course_id = course_with_student
    with app.state.sessionmaker() as db:
        assignment = Assignment(course_id=course_id, lab_id=FAKE_LAB.id, title="first access")
        db.add(assignment)
        db.commit()

    def first_access(_i: int) -> int:
        with app.state.sessionmaker() as db:
            a = db.get(Assignment, assignment.id)
            row = params.get_or_create_parameter_set(db, app.state.secret, a, student.id)
            # Keep the transaction open a moment: the others' INSERTs meet this uncommitted row (on
            # PostgreSQL they wait on the unique index, then fail and must find the winner's row).
            time.sleep(0.2)
            db.commit()
            return row.id

    ids = together(8, first_access)
    assert len(set(ids)) == 1
    with app.state.sessionmaker() as db:
        rows = db.scalars(select(ParameterSetRow).where(ParameterSetRow.assignment_id == assignment.id)).all()
    assert [r.id for r in rows] == ids[:1]


def test_concurrent_first_opening_through_the_api_gives_every_tab_the_same_values(app, client, course_with_student):
    teacher, student, course_id = course_with_student
    r = client.post(f"{API}/courses/{course_id}/assignments", headers=teacher.headers,
                    json={"lab": FAKE_LAB.id, "title": "tabs"})
    assert r.status_code == 201, r.text
    aid = r.json()["id"]
    answers = together(12, lambda _i: client.get(f"{API}/assignments/{aid}/me", headers=student.headers))
    assert {a.status_code for a in answers} == {200}, [a.text for a in answers if a.status_code != 200][:2]
    assert len({str(a.json()["parameters"]) for a in answers}) == 1
    with app.state.sessionmaker() as db:
        assert db.scalar(select(func.count(ParameterSetRow.id)).where(ParameterSetRow.assignment_id == aid)) == 1


def test_50_concurrent_submissions_store_exactly_max_attempts(app, client, course_with_student):
    teacher, student, course_id = course_with_student
    r = client.post(f"{API}/courses/{course_id}/assignments", headers=teacher.headers,
                    json={"lab": FAKE_LAB.id, "title": "deadline", "max_attempts": 7})
    assert r.status_code == 201, r.text
    aid = r.json()["id"]
    client.get(f"{API}/assignments/{aid}/me", headers=student.headers)  # the set exists: only the count races

    def send(i: int):
        return client.post(f"{API}/assignments/{aid}/submissions", headers=student.headers,
                           json={"answers": {"brake_force": f"{1000 + i} N"}})

    codes = Counter(r.status_code for r in together(50, send))
    assert codes == {201: 7, 409: 43}
    with app.state.sessionmaker() as db:
        attempts = sorted(db.scalars(select(Submission.attempt).where(Submission.assignment_id == aid,
                                                                       Submission.student_id == student.id)))
    assert attempts == list(range(1, 8))  # exactly 7 stored, numbered 1..7 without a gap or a twin


def test_concurrent_wrong_passwords_are_verified_at_most_the_limit(app, client, monkeypatch):
    victim = make_user(app, "student")
    app.state.settings.login_max_failures = 5
    app.state.settings.login_window_s = 300.0
    verified = []
    real_verify = auth_api.verify_password

    def slow_verify(password, password_hash):
        verified.append(password)
        time.sleep(0.05)  # production Argon2 costs ~0.4 s: the window in which the others arrive
        return real_verify(password, password_hash)

    monkeypatch.setattr(auth_api, "verify_password", slow_verify)

    def guess(i: int):
        return client.post(f"{API}/auth/token", data={"username": victim.username, "password": f"guess-{i}-wrong"})

    codes = Counter(r.status_code for r in together(50, guess))
    assert codes == {401: 5, 429: 45}
    assert len(verified) == 5  # a blocked guess is never checked against the hash
    with app.state.sessionmaker() as db:
        assert db.scalar(select(func.count(LoginFailure.id)).where(LoginFailure.username == victim.username)) == 5
    # the right password is refused too while the account is blocked, and nothing more is counted
    r = client.post(f"{API}/auth/token", data={"username": victim.username, "password": victim.password})
    assert r.status_code == 429 and int(r.headers["Retry-After"]) > 0
    assert len(verified) == 5


def test_the_migrations_give_the_declared_schema(empty_database_url):
    """Alembic's own comparison (types and server defaults included) finds nothing between the migrated
    database and backend/db/tables.py, on SQLite and on PostgreSQL alike."""
    from alembic.autogenerate import compare_metadata
    from alembic.migration import MigrationContext

    from backend.db.session import dispose_engines, engine_for, migrate
    from backend.db.tables import Base

    migrate(empty_database_url)
    with engine_for(empty_database_url).connect() as connection:
        context = MigrationContext.configure(connection, opts={"compare_type": True, "compare_server_default": True})
        assert compare_metadata(context, Base.metadata) == []
    dispose_engines(empty_database_url)


def test_ids_past_a_32_bit_integer_are_a_422_naming_the_field(app, client):
    """PostgreSQL's INTEGER id columns end at 2**31 - 1 (a larger bound value was a DataError, a 500)."""
    teacher = login(client, make_user(app, "teacher"))
    for url, field in ((f"/runs/{2**31}", "run_id"), (f"/courses/{2**31}", "course_id"),
                       (f"/runs?offset={2**31}", "offset"), (f"/runs?assignment={2**31}", "assignment")):
        r = client.get(API + url, headers=teacher.headers)
        assert r.status_code == 422, (url, r.text)
        assert any(field in f["field"] for f in r.json()["error"]["fields"]), (url, r.text)
    assert client.get(f"{API}/runs/{2**31 - 1}", headers=teacher.headers).status_code == 404


def test_nul_in_any_text_is_a_422_naming_the_field(app, client):
    """PostgreSQL cannot store U+0000 (it was a 500 there, SQLite stored it): refused in path, query, form
    and JSON alike, before the route runs."""
    teacher = login(client, make_user(app, "teacher"))
    admin = login(client, make_user(app, "admin"))
    cases = [
        (client.get(f"{API}/runs", params={"lab": "clutch\x00start"}, headers=teacher.headers), "lab"),
        (client.post(f"{API}/auth/token", data={"username": "alice\x00", "password": "whatever-1"}), "username"),
        (client.post(f"{API}/courses", headers=teacher.headers, json={"code": "N1", "title": "a\x00b"}), "title"),
        (client.post(f"{API}/lti/platforms", headers=admin.headers,
                     json={"issuer": "https://lms.example.org", "client_id": "c\x00", "name": "LMS"}), "client_id"),
        (client.post(f"{API}/courses", headers=teacher.headers, json={"code": "N2", "title": "t", "x\x00": 1}), "x\x00"),
    ]
    for r, field in cases:
        assert r.status_code == 422, (field, r.status_code, r.text)
        assert field in {f["field"] for f in r.json()["error"]["fields"]}, (field, r.text)
        assert "NUL" in r.json()["error"]["message"]
    # an escaped backslash before u0000 is ordinary text, not a NUL
    r = client.post(f"{API}/courses", headers=teacher.headers, json={"code": "N3", "title": "path \\u0000 shown"})
    assert r.status_code == 201, r.text
