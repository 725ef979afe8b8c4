"""Shared fixtures: a fresh app on a temporary database (SQLite file or PostgreSQL), users, logins.

Every test that needs the service uses ``client`` (a fastapi TestClient with the lifespan
running, so the run worker pool exists) and the helpers below to make users and sign in.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.config import Settings
from backend.db.tables import Membership, User
from backend.security import hash_password

_counter = itertools.count(1)


@pytest.fixture(autouse=True, scope="session")
def _cheap_argon2():
    """Argon2id with test-sized cost: the same algorithm and code path, a fraction of the time.

    The production parameters (pwdlib's recommended ones) cost ~0.4 s a hash on these machines,
    which would dominate a suite that signs in hundreds of times.
    """
    from pwdlib import PasswordHash
    from pwdlib.hashers.argon2 import Argon2Hasher

    import backend.security as security

    saved = security._hasher, security._DUMMY_HASH
    security._hasher = PasswordHash((Argon2Hasher(time_cost=1, memory_cost=1024, parallelism=1),))
    security._DUMMY_HASH = security._hasher.hash("vdlab-dummy-password-for-timing")
    yield
    security._hasher, security._DUMMY_HASH = saved


def strict_ci() -> bool:
    """CI=true (or any value but false/0/no): tests that need a server must run, never be skipped."""
    return os.environ.get("CI", "").strip().lower() not in ("", "false", "0", "no")


def server_unavailable(reason: str):
    """A user without PostgreSQL/Redis gets a skip with the reason; CI gets a failure (green means they ran)."""
    if strict_ci():
        pytest.fail(f"{reason} (CI is set: the tests on real servers may not be skipped)", pytrace=False)
    pytest.skip(reason)


# The API suite and the CLI tests run once per database backend (test ids end in [sqlite] or
# [postgresql]); everything else (models, labs, browser) has no database of its own to vary.
DB_BACKENDS = ("sqlite", "postgresql")
_BOTH_BACKENDS = ("tests/api/", "tests/test_cli.py")
PG_TEMPLATE = "vdlab_migrated"


def pytest_generate_tests(metafunc):
    path = str(metafunc.definition.path).replace("\\", "/")
    if "db_backend" in metafunc.fixturenames and any(part in path for part in _BOTH_BACKENDS):
        metafunc.parametrize("db_backend", DB_BACKENDS, indirect=True)


@pytest.fixture(scope="session")
def postgres_server(tmp_path_factory):
    """One throw-away PostgreSQL cluster for the session (tests/servers.py), with a migrated template."""
    from tests import servers

    reason = servers.postgres_missing()
    if reason:
        server_unavailable(reason)
    server = servers.start_postgres(tmp_path_factory.mktemp("postgres"))
    try:
        # Migrated once; every test's database is a copy of it (CREATE DATABASE ... TEMPLATE, ~0.1 s)
        # instead of running the migrations again (~0.5 s). The app still runs them at start: a no-op.
        from backend.db.session import dispose_engines, migrate

        template_url = server.create_database(name=PG_TEMPLATE)
        migrate(template_url)
        dispose_engines(template_url)  # a template may have no open connection while it is copied
        yield server
    finally:
        server.stop()


@pytest.fixture
def postgres_url(postgres_server) -> str:
    """A fresh, migrated PostgreSQL database of its own for one test; dropped afterwards."""
    from backend.db.session import dispose_engines

    url = postgres_server.create_database(template=PG_TEMPLATE)
    yield url
    dispose_engines(url)
    postgres_server.drop_database(url.rsplit("/", 1)[1])


@pytest.fixture(scope="session")
def redis_server(tmp_path_factory):
    """One throw-away redis-server for the session (no persistence)."""
    from tests import servers

    reason = servers.redis_missing()
    if reason:
        server_unavailable(reason)
    server = servers.start_redis(tmp_path_factory.mktemp("redis"))
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture
def redis_url(redis_server) -> str:
    """The session's redis-server, emptied (FLUSHALL) before each test that uses it."""
    redis_server.flushall()
    return redis_server.url


@pytest.fixture
def db_backend(request) -> str:
    """"sqlite" or "postgresql": both for tests/api and tests/test_cli.py, SQLite elsewhere."""
    return getattr(request, "param", "sqlite")


@pytest.fixture
def database_url(db_backend: str, tmp_path: Path, request) -> str:
    if db_backend == "postgresql":
        return request.getfixturevalue("postgres_url")
    return f"sqlite:///{tmp_path / 'test.db'}"


@pytest.fixture
def empty_database_url(db_backend: str, tmp_path: Path, request) -> str:
    """A database with no tables at all (for tests of the migrations themselves)."""
    if db_backend == "postgresql":
        from backend.db.session import dispose_engines

        server = request.getfixturevalue("postgres_server")
        url = server.create_database()
        request.addfinalizer(lambda: (dispose_engines(url), server.drop_database(url.rsplit("/", 1)[1])))
        return url
    return f"sqlite:///{tmp_path / 'empty.db'}"


@pytest.fixture
def settings(database_url: str) -> Settings:
    return Settings(database_url=database_url, workers=1, secret_key="test-secret", run_wall_time_s=20.0)


@pytest.fixture
def app(settings: Settings):
    return create_app(settings)


@pytest.fixture
def client(app):
    with TestClient(app) as c:
        yield c


@dataclass
class Person:
    id: int
    username: str
    password: str
    role: str
    token: str = ""

    @property
    def headers(self) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.token}"}


def make_user(app, role: str = "student", username: str | None = None, password: str | None = None) -> Person:
    username = username or f"{role}{next(_counter)}"
    password = password or f"pw-{username}-secret"
    with app.state.sessionmaker() as db:
        user = User(username=username, name=username.title(), email=f"{username}@example.org", role=role,
                    password_hash=hash_password(password))
        db.add(user)
        db.commit()
        return Person(user.id, username, password, role)


def login(client: TestClient, person: Person) -> Person:
    r = client.post("/api/v1/auth/token", data={"username": person.username, "password": person.password})
    assert r.status_code == 200, r.text
    person.token = r.json()["access_token"]
    return person


def enrol(app, course_id: int, person: Person, role: str) -> None:
    with app.state.sessionmaker() as db:
        db.add(Membership(course_id=course_id, user_id=person.id, role=role))
        db.commit()


@pytest.fixture
def people(app, client):
    """An admin, two teachers and two students, all signed in with bearer tokens."""
    return {
        "admin": login(client, make_user(app, "admin", "admin")),
        "teacher": login(client, make_user(app, "teacher", "teacher")),
        "other_teacher": login(client, make_user(app, "teacher", "teacher_b")),
        "alice": login(client, make_user(app, "student", "alice")),
        "bob": login(client, make_user(app, "student", "bob")),
    }
