"""Transactions that mean what they say on both databases (issue 19, finding 3).

SQLite's driver used to begin a transaction only before a write, so a SAVEPOINT opened first was the
outermost statement: releasing it committed, and a rollback afterwards kept the row. An LTI roster
sync then answered 500 "database is locked" (the instance heartbeat's commit while password hashes
were computed inside the sync's transaction) and left a partial roster behind on every retry.
"""

from __future__ import annotations

import threading

import pytest
from sqlalchemy import event, func, select

from backend.config import Settings
from backend.db.races import create_or_winner
from backend.db.tables import Course, LtiUser, Membership, User
from backend.lti import identity
from tests.api import lti_platform as lp
from tests.api.test_lti import browser, csrf, launch, platform  # noqa: F401 (fixture)

API = "/api/v1"
LEARNERS = 200


@pytest.fixture
def settings(database_url: str) -> Settings:
    # the heartbeat commits every 20 ms: any transaction held across slow work meets it
    return Settings(database_url=database_url, workers=1, secret_key="test-secret", run_wall_time_s=20.0,
                    instance_heartbeat_s=0.02)


def test_a_rolled_back_savepoint_insert_leaves_nothing(app):
    with app.state.sessionmaker() as db:
        def create() -> Course:
            course = Course(code="SP1", title="savepoint")
            db.add(course)
            db.flush()
            return course

        _course, created = create_or_winner(db, create, lambda: None)
        assert created
        db.rollback()
    with app.state.sessionmaker() as db:
        assert db.scalar(select(func.count(Course.id)).where(Course.code == "SP1")) == 0


@pytest.fixture
def lms_course(app, client, platform):  # noqa: F811
    teacher = browser(app)
    r, _tok, _auth = launch(teacher, platform, "t-1", [lp.ROLE + "Instructor"])
    assert r.status_code == 303, r.text
    course_id = teacher.get(f"{API}/courses").json()[0]["id"]
    platform.members = [lp.Member("t-1", "Person t-1", [lp.ROLE + "Instructor"])] + [
        lp.Member(f"s-{i}", f"Learner {i}", [lp.ROLE + "Learner"]) for i in range(LEARNERS)]
    return teacher, course_id


def _members(app, course_id: int) -> int:
    with app.state.sessionmaker() as db:
        return db.scalar(select(func.count(Membership.id)).where(Membership.course_id == course_id))


class WriteTracker:
    """Which connections have written in their open transaction (the heartbeat's own are not counted)."""

    def __init__(self, engine):
        self.writing: set[int] = set()
        self.engine = engine
        event.listen(engine, "before_cursor_execute", self._execute)
        event.listen(engine, "commit", self._end)
        event.listen(engine, "rollback", self._end)

    def _execute(self, conn, _cursor, statement, *_args) -> None:  # noqa: ANN001
        if statement.lstrip()[:6].upper() in ("INSERT", "UPDATE", "DELETE") and \
                not threading.current_thread().name.startswith("vdlab-"):
            self.writing.add(id(conn))

    def _end(self, conn) -> None:  # noqa: ANN001
        self.writing.discard(id(conn))

    def close(self) -> None:
        event.remove(self.engine, "before_cursor_execute", self._execute)
        event.remove(self.engine, "commit", self._end)
        event.remove(self.engine, "rollback", self._end)


def test_a_roster_sync_of_200_learners_succeeds_with_no_hash_inside_a_write_transaction(app, lms_course, monkeypatch):
    """200 new LMS accounts in one sync, with the heartbeat committing every 20 ms: all or nothing, and no
    Argon2 hash at all (an LMS user's account gets a password hash no password matches: the LMS signs
    them in), so nothing slow runs while the sync's write transaction holds SQLite's write lock."""
    from backend import security

    teacher, course_id = lms_course
    tracker = WriteTracker(app.state.sessionmaker.kw["bind"])
    hashed = []
    real_hash = security._hasher.hash

    def watched_hash(password: str, *args, **kwargs) -> str:
        hashed.append(bool(tracker.writing))
        return real_hash(password, *args, **kwargs)

    # on the hasher itself: every Argon2 hash goes through it, whatever name a module imported
    monkeypatch.setattr(security._hasher, "hash", watched_hash)
    try:
        r = teacher.post(f"{API}/courses/{course_id}/lti/roster-sync", headers=csrf(teacher))
    finally:
        tracker.close()
    assert r.status_code == 200, r.text
    assert r.json() == {"members": LEARNERS + 1, "new_accounts": LEARNERS, "new_memberships": LEARNERS, "inactive": 0}
    assert hashed == []
    assert _members(app, course_id) == LEARNERS + 1
    with app.state.sessionmaker() as db:
        learner = db.scalar(select(User).join(LtiUser, LtiUser.user_id == User.id).where(LtiUser.sub == "s-7"))
        assert learner.password_hash.startswith(security.UNUSABLE_PREFIX)
        assert not security.verify_password("", learner.password_hash)
        assert not security.verify_password(learner.password_hash, learner.password_hash)


def test_a_roster_sync_that_fails_half_way_stores_nothing(app, lms_course, monkeypatch):
    teacher, course_id = lms_course
    real_enrol, calls = identity.enrol, []

    def failing_enrol(*args, **kwargs):
        calls.append(1)
        if len(calls) > LEARNERS // 2:
            raise RuntimeError("the database went away half-way")
        return real_enrol(*args, **kwargs)

    monkeypatch.setattr(identity, "enrol", failing_enrol)
    with pytest.raises(RuntimeError):
        teacher.post(f"{API}/courses/{course_id}/lti/roster-sync", headers=csrf(teacher))
    assert _members(app, course_id) == 1  # the teacher's own, from the launch; none of the half roster
    monkeypatch.setattr(identity, "enrol", real_enrol)
    r = teacher.post(f"{API}/courses/{course_id}/lti/roster-sync", headers=csrf(teacher))
    assert r.status_code == 200 and r.json()["new_memberships"] == LEARNERS, r.text
    assert _members(app, course_id) == LEARNERS + 1


def test_a_roster_csv_hashes_the_new_passwords_before_its_first_write(app, client, people, monkeypatch):
    """The CSV roster import computes every new account's one-time password hash (Argon2, ~0.4 s in
    production) before the transaction's first write, not between inserts with the write lock held."""
    from backend import accounts

    teacher = people["teacher"]
    r = client.post(f"{API}/courses", headers=teacher.headers, json={"code": "CSV1", "title": "c"})
    cid = r.json()["id"]
    tracker = WriteTracker(app.state.sessionmaker.kw["bind"])
    hashed_while_writing = []
    real_hash = accounts.hash_password

    def watched_hash(password: str) -> str:
        hashed_while_writing.append(bool(tracker.writing))
        return real_hash(password)

    monkeypatch.setattr(accounts, "hash_password", watched_hash)
    csv = "username,name,email\n" + "".join(f"csv{i},Learner {i},\n" for i in range(20))
    try:
        r = client.post(f"{API}/courses/{cid}/members.csv", headers=teacher.headers,
                        files={"file": ("roster.csv", csv.encode(), "text/csv")})
    finally:
        tracker.close()
    assert r.status_code == 200, r.text
    assert len(r.json()["created"]) == 20
    assert len(hashed_while_writing) == 20 and not any(hashed_while_writing)
