"""Shared fixtures: a fresh app on a temporary SQLite file, users, logins.

Every test that needs the service uses ``client`` (a fastapi TestClient with the lifespan
running, so the run worker pool exists) and the helpers below to make users and sign in.
"""

from __future__ import annotations

import itertools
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


@pytest.fixture
def settings(tmp_path: Path) -> Settings:
    return Settings(database_url=f"sqlite:///{tmp_path / 'test.db'}", workers=1, secret_key="test-secret",
                    run_wall_time_s=20.0)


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
