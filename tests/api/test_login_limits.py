"""Login rate limits (issue 11.4): per account, and per address only at a much higher count.

A classroom shares one address behind NAT: one student's typos must not lock out the class, the
teacher included. The lockout message is said once and gives the wait in seconds, no clock time.
"""

from __future__ import annotations

import re

from backend.config import Settings
from tests.conftest import make_user

API = "/api/v1"


def token_login(client, username, password):
    return client.post(f"{API}/auth/token", data={"username": username, "password": password})


def test_one_students_typos_do_not_lock_out_the_class(app, client):
    defaults = Settings(database_url="sqlite://")
    assert defaults.login_client_max_failures >= 20 * defaults.login_max_failures
    clumsy = make_user(app, "student", "clumsy")
    teacher = make_user(app, "teacher", "teach")
    classmates = [make_user(app, "student", f"kid{i}") for i in range(3)]
    for _ in range(defaults.login_max_failures):
        assert token_login(client, clumsy.username, "typo").status_code == 401
    # before the fix: "too many failed sign-ins from your address" for everyone from this address
    assert token_login(client, teacher.username, teacher.password).status_code == 200
    for kid in classmates:
        assert token_login(client, kid.username, kid.password).status_code == 200
    r = token_login(client, clumsy.username, clumsy.password)
    assert r.status_code == 429  # the account itself is limited
    message = r.json()["error"]["message"]
    seconds = int(r.headers["Retry-After"])
    assert message == f"too many failed sign-ins for this account; try again in {seconds} s"
    assert "UTC" not in message and not re.search(r"\d\d:\d\d", message)


def test_an_address_is_limited_at_the_higher_count(app, client):
    app.state.settings.login_client_max_failures = 8  # smaller than the default for a quick test
    for i in range(8):
        assert token_login(client, f"guess{i}", "wrong").status_code == 401
    p = make_user(app)
    r = token_login(client, p.username, p.password)
    assert r.status_code == 429
    assert r.json()["error"]["message"].startswith("too many failed sign-ins from your address; try again in ")
