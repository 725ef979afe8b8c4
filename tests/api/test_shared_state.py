"""State that must be one for the whole installation, not one per web process (issue 12.3).

Two apps (create_app twice: two `vdlab serve` processes) on one database share the generated server
secret (so a student's parameter set and reference answers do not depend on which process drew
them) and the login rate limits. The secret lives in the database: no process writes it to its own
disk, an old install's secret file is moved in once, VDLAB_SECRET_KEY still wins.
"""

from __future__ import annotations

import threading
import time

from fastapi.testclient import TestClient
from sqlalchemy import select

from backend.app import create_app
from backend.config import Settings, secret_file_for
from backend.db.session import init_database
from backend.db.tables import Assignment, ServerValue
from backend.params import draw
from backend.secrets_store import SECRET_NAME, stored_secret
from tests.api.test_grading import FAKE_LAB, fake_lab  # noqa: F401 (fixture)
from tests.api.test_lti import platform  # noqa: F401 (fixture)
from tests.conftest import make_user

API = "/api/v1"


def _settings(url: str, **extra) -> Settings:
    return Settings(database_url=url, workers=1, run_wall_time_s=20.0, **extra)


def _stored_rows(url: str) -> list[str]:
    with init_database(url)() as db:
        return list(db.scalars(select(ServerValue.value).where(ServerValue.name == SECRET_NAME)))


def test_two_apps_on_one_database_share_the_generated_secret(database_url, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the old non-SQLite key file (./.vdlab-secret) would land here: none must
    url = database_url
    first, second = create_app(_settings(url)), create_app(_settings(url))
    assert first.state.secret == second.state.secret
    assert len(first.state.secret) == 64  # 32 random bytes, hex
    assert _stored_rows(url) == [first.state.secret]
    # nothing on either process's disk: another machine could not have read it
    assert not secret_file_for(url).exists() and not (tmp_path / ".vdlab-secret").exists()
    # the same student's parameter set and reference answers, whichever process draws them
    import labs

    lab = next(iter(labs.registry().values()))
    assignment = Assignment(id=7, course_id=1, lab_id=lab.id, title="t")
    assert draw(lab, first.state.secret, assignment, 42, 0) == draw(lab, second.state.secret, assignment, 42, 0)


def test_an_existing_secret_file_is_moved_into_the_database_once(database_url, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    url = database_url
    legacy = secret_file_for(url)  # <db>.secret beside SQLite, ./.vdlab-secret for PostgreSQL
    legacy.write_text("a-secret-from-before-issue-12\n")
    assert create_app(_settings(url)).state.secret == "a-secret-from-before-issue-12"  # seeds unchanged
    legacy.unlink()  # e.g. another machine, which never had the file
    assert create_app(_settings(url)).state.secret == "a-secret-from-before-issue-12"
    assert _stored_rows(url) == ["a-secret-from-before-issue-12"]


def test_a_second_machines_different_file_does_not_split_the_secret(database_url, tmp_path, caplog):
    make_session = init_database(database_url)
    machine_a, machine_b = tmp_path / "a.secret", tmp_path / "b.secret"
    machine_a.write_text("from-machine-a")
    machine_b.write_text("from-machine-b")
    assert stored_secret(make_session, machine_a) == "from-machine-a"
    assert stored_secret(make_session, machine_b) == "from-machine-a"
    assert "holds a different secret from the database's" in caplog.text


def test_the_configured_secret_key_wins_and_stores_nothing(database_url):
    url = database_url
    app = create_app(_settings(url, secret_key="configured"))
    assert app.state.secret == "configured"
    assert _stored_rows(url) == []


def test_processes_starting_together_end_with_one_secret(database_url):
    url = database_url
    make_session = init_database(url)
    barrier, got = threading.Barrier(8), []

    def start() -> None:
        barrier.wait()
        got.append(stored_secret(make_session))  # each proposes its own random value

    threads = [threading.Thread(target=start) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert len(got) == 8 and len(set(got)) == 1, got
    assert _stored_rows(url) == got[:1]


def test_login_limits_hold_across_two_apps_on_one_database(database_url):
    url = database_url
    first, second = create_app(_settings(url, secret_key="s")), create_app(_settings(url, secret_key="s"))
    person = make_user(first, "student", "shared")
    limit = first.state.settings.login_max_failures
    with TestClient(first) as a, TestClient(second) as b:
        for i in range(limit):
            client = a if i % 2 else b  # the failures are spread over both processes
            r = client.post(f"{API}/auth/token", data={"username": person.username, "password": "typo"})
            assert r.status_code == 401, r.text
        for client in (a, b):  # locked on both, with the right password, though each saw only some failures
            r = client.post(f"{API}/auth/token", data={"username": person.username, "password": person.password})
            assert r.status_code == 429, r.text


def test_a_score_another_process_left_pending_is_sent_by_the_next_one_to_start(app, client, people, platform,
                                                                               fake_lab):  # noqa: F811
    """The LTI retry schedule lived only in the sender thread of the process that queued the score: a
    retry due after that process stopped waited for someone else's next score. Now any process that
    starts delivers what is pending."""
    from datetime import datetime, timedelta, timezone

    from sqlalchemy import update

    from backend.db.tables import LtiScoreSend
    from backend.lti import services
    from tests.api import lti_platform as lp
    from tests.api.test_lti import browser, csrf, launch

    app.state.lti_send_in_background = False  # the first process sends once, by hand, then "stops"
    teacher = browser(app)
    r, _t, _a = launch(teacher, platform, "t-7", [lp.ROLE + "Instructor"], message_type="LtiDeepLinkingRequest")
    launch_id = r.headers["location"].rsplit("/", 1)[-1]
    aid = teacher.post(f"{API}/lti/deep-link/{launch_id}", headers=csrf(teacher),
                       json={"lab": FAKE_LAB.id}).json()["assignment_id"]
    student = browser(app)
    launch(student, platform, "s-7", [lp.ROLE + "Learner"], custom={"assignment_id": str(aid)})
    platform.fail_scores = 1
    r = student.post(f"{API}/assignments/{aid}/submissions", headers=csrf(student), json={"answers": {"stop_time": "1 s"}})
    assert r.status_code == 201, r.text
    with app.state.sessionmaker() as db:
        assert services.deliver_due(db, app.state.lti_http) == {"sent": 0, "retry": 1, "failed": 0}
        # the retry's time comes while that process is gone
        db.execute(update(LtiScoreSend).values(next_try_at=datetime.now(timezone.utc) - timedelta(seconds=1)))
        db.commit()
    assert platform.scores == []
    second = create_app(app.state.settings)  # another process on the same database starts
    second.state.lti_http = app.state.lti_http  # its platform calls reach the test platform
    with TestClient(second):
        for _ in range(200):
            if platform.scores:
                break
            time.sleep(0.05)
    assert len(platform.scores) == 1 and platform.scores[0]["userId"] == "s-7"
    with app.state.sessionmaker() as db:
        row = db.scalar(select(LtiScoreSend))
        assert (row.status, row.tries) == ("sent", 2)
