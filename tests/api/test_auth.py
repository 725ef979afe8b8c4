"""Sign-in: bearer tokens, cookie login with CSRF, expiry, revocation, rate limiting, users routes."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import update

from backend.db.tables import LoginFailure, Token
from backend.security import sha256
from tests.conftest import login, make_user

API = "/api/v1"


@pytest.fixture
def client(app):
    # These routes need no run workers: skip the lifespan (and its process pool).
    return TestClient(app)


def other_client(app, host: str) -> TestClient:
    return TestClient(app, client=(host, 50000))


def token_login(client, username, password):
    return client.post(f"{API}/auth/token", data={"username": username, "password": password})


# -- bearer tokens ----------------------------------------------------------------------------


def test_token_login_good_password(app, client):
    p = make_user(app, "student", "sam")
    r = token_login(client, "sam", p.password)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["token_type"] == "bearer" and body["access_token"]
    assert body["user"] == {"id": p.id, "username": "sam", "name": "Sam", "email": "sam@example.org", "role": "student",
                            "must_change_password": False}
    assert datetime.fromisoformat(body["expires_at"].replace("Z", "+00:00")) > datetime.now(timezone.utc)
    me = client.get(f"{API}/auth/me", headers={"Authorization": f"Bearer {body['access_token']}"})
    assert me.status_code == 200 and me.json()["username"] == "sam"


def test_token_is_stored_hashed(app, client):
    p = make_user(app)
    token = token_login(client, p.username, p.password).json()["access_token"]
    with app.state.sessionmaker() as db:
        row = db.query(Token).one()
        assert row.token_hash == sha256(token) and token not in row.token_hash


def test_username_is_case_insensitive(app, client):
    p = make_user(app, "student", "carla")
    assert token_login(client, "Carla", p.password).status_code == 200


def test_bad_password_and_unknown_user_look_the_same(app, client, monkeypatch):
    p = make_user(app, "student", "dora")
    calls = []
    import backend.api.auth as auth_module

    real = auth_module.verify_password
    monkeypatch.setattr(auth_module, "verify_password", lambda pw, h: calls.append(h) or real(pw, h))
    bad_pw = token_login(client, "dora", "not-the-password")
    unknown = token_login(client, "nobody", "not-the-password")
    assert bad_pw.status_code == unknown.status_code == 401
    assert bad_pw.json() == unknown.json()
    assert bad_pw.json()["error"]["code"] == "unauthenticated"
    # Both paths run one Argon2 verification: the unknown user against the dummy hash.
    assert len(calls) == 2 and calls[0] is not None and calls[1] is None
    assert p  # the account exists


def test_missing_and_garbage_tokens_are_401(client):
    assert client.get(f"{API}/auth/me").status_code == 401
    r = client.get(f"{API}/auth/me", headers={"Authorization": "Bearer nonsense"})
    assert r.status_code == 401 and "sign in again" in r.json()["error"]["message"]


def test_expired_token_is_401(app, client):
    p = login(client, make_user(app))
    assert client.get(f"{API}/auth/me", headers=p.headers).status_code == 200
    with app.state.sessionmaker() as db:
        db.execute(update(Token).where(Token.token_hash == sha256(p.token))
                   .values(expires_at=datetime.now(timezone.utc) - timedelta(seconds=1)))
        db.commit()
    r = client.get(f"{API}/auth/me", headers=p.headers)
    assert r.status_code == 401 and r.json()["error"]["code"] == "unauthenticated"


def test_logout_revokes_only_that_token(app, client):
    p = make_user(app)
    t1 = token_login(client, p.username, p.password).json()["access_token"]
    t2 = token_login(client, p.username, p.password).json()["access_token"]
    r = client.post(f"{API}/auth/logout", headers={"Authorization": f"Bearer {t1}"})
    assert r.status_code == 204
    assert client.get(f"{API}/auth/me", headers={"Authorization": f"Bearer {t1}"}).status_code == 401
    assert client.post(f"{API}/auth/logout", headers={"Authorization": f"Bearer {t1}"}).status_code == 401
    assert client.get(f"{API}/auth/me", headers={"Authorization": f"Bearer {t2}"}).status_code == 200


# -- cookie login and CSRF --------------------------------------------------------------------


def test_cookie_login_sets_cookies(app, client):
    p = make_user(app, "teacher", "tess")
    r = client.post(f"{API}/auth/login", json={"username": "tess", "password": p.password})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["user"]["username"] == "tess" and body["csrf_token"] and body["expires_at"]
    cookies = {c.split("=", 1)[0]: c for c in r.headers.get_list("set-cookie")}
    assert "HttpOnly" in cookies["vdlab_session"] and "samesite=lax" in cookies["vdlab_session"].lower()
    assert "HttpOnly" not in cookies["vdlab_csrf"]
    assert "Secure" not in cookies["vdlab_session"]
    assert client.cookies.get("vdlab_csrf") == body["csrf_token"]
    assert client.get(f"{API}/auth/me").json()["username"] == "tess"


def test_cookie_secure_when_configured(app, client):
    app.state.settings.cookie_secure = True
    p = make_user(app)
    r = client.post(f"{API}/auth/login", json={"username": p.username, "password": p.password})
    assert all("Secure" in c for c in r.headers.get_list("set-cookie"))


def test_cookie_login_bad_password(app, client):
    p = make_user(app)
    r = client.post(f"{API}/auth/login", json={"username": p.username, "password": "wrong-password"})
    assert r.status_code == 401 and "vdlab_session" not in r.headers.get("set-cookie", "")


def test_csrf_required_with_cookie_not_with_bearer(app, client):
    p = make_user(app, "teacher", "tina")
    csrf = client.post(f"{API}/auth/login", json={"username": "tina", "password": p.password}).json()["csrf_token"]
    course = {"code": "C1", "title": "Course one"}
    r = client.post(f"{API}/courses", json=course)
    assert r.status_code == 403 and r.json()["error"]["code"] == "csrf"
    r = client.post(f"{API}/courses", json=course, headers={"X-CSRF-Token": "wrong"})
    assert r.status_code == 403 and r.json()["error"]["code"] == "csrf"
    r = client.post(f"{API}/courses", json=course, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 201, r.text
    # Safe methods need no CSRF token.
    assert client.get(f"{API}/courses").status_code == 200
    # Bearer requests need none either (a fresh client: no cookies at all).
    bearer = login(TestClient(app), p)
    r = TestClient(app).post(f"{API}/courses", json={"code": "C2", "title": "Two"}, headers=bearer.headers)
    assert r.status_code == 201, r.text


def test_cookie_logout_needs_csrf_and_revokes(app, client):
    p = make_user(app)
    csrf = client.post(f"{API}/auth/login", json={"username": p.username, "password": p.password}).json()["csrf_token"]
    session = client.cookies.get("vdlab_session")
    assert client.post(f"{API}/auth/logout").status_code == 403
    r = client.post(f"{API}/auth/logout", headers={"X-CSRF-Token": csrf})
    assert r.status_code == 204
    assert 'vdlab_session=""' in r.headers.get("set-cookie", "") or "Max-Age=0" in r.headers.get("set-cookie", "")
    # The old cookie value no longer works even if a browser kept it.
    again = TestClient(app, cookies={"vdlab_session": session})
    assert again.get(f"{API}/auth/me").status_code == 401


# -- rate limiting ----------------------------------------------------------------------------


@pytest.fixture
def limit(app):
    app.state.settings.login_max_failures = 3
    app.state.settings.login_window_s = 300.0
    return 3


def test_rate_limit_per_account(app, client, limit):
    p = make_user(app, "student", "ella")
    for _ in range(limit):
        assert token_login(client, "ella", "wrong-password").status_code == 401
    r = token_login(client, "ella", p.password)  # even the right password is refused now
    assert r.status_code == 429
    assert 0 < int(r.headers["Retry-After"]) <= 300
    assert "try again in" in r.json()["error"]["message"] and r.json()["error"]["code"] == "rate_limited"
    # Per account: another client address is refused too...
    assert token_login(other_client(app, "10.0.0.2"), "ella", p.password).status_code == 429
    # ...while other accounts from another address are not affected.
    q = make_user(app)
    assert token_login(other_client(app, "10.0.0.2"), q.username, q.password).status_code == 200
    # The cookie login shares the limit.
    assert client.post(f"{API}/auth/login", json={"username": "ella", "password": p.password}).status_code == 429


def test_rate_limit_per_client(app, client, limit):
    app.state.settings.login_client_max_failures = limit  # low for the test (the default is far higher)
    for i in range(limit):
        assert token_login(client, f"guess{i}", "wrong-password").status_code == 401
    p = make_user(app)
    r = token_login(client, p.username, p.password)
    assert r.status_code == 429 and "from your address" in r.json()["error"]["message"]
    assert token_login(other_client(app, "10.0.0.3"), p.username, p.password).status_code == 200


def test_per_client_limit_can_be_set_apart(app, client, limit):
    app.state.settings.login_client_max_failures = 2 * limit  # a classroom behind one NAT address
    for i in range(limit):
        assert token_login(client, f"kid{i}", "wrong-password").status_code == 401
    p = make_user(app)
    assert token_login(client, p.username, p.password).status_code == 200
    for i in range(limit):
        token_login(client, f"kid{i + limit}", "wrong-password")
    assert token_login(client, p.username, p.password).status_code == 429


def test_success_does_not_clear_other_accounts_client_count(app, client, limit):
    app.state.settings.login_client_max_failures = limit  # low for the test (the default is far higher)
    mine = make_user(app)
    for i in range(limit - 1):
        assert token_login(client, f"victim{i}", "wrong-password").status_code == 401
    assert token_login(client, mine.username, mine.password).status_code == 200
    assert token_login(client, "victim9", "wrong-password").status_code == 401
    assert token_login(client, mine.username, mine.password).status_code == 429


def test_success_clears_own_failures_from_that_client(app, client, limit):
    p = make_user(app)
    for _ in range(limit - 1):
        token_login(client, p.username, "typo-password")
    assert token_login(client, p.username, p.password).status_code == 200
    for _ in range(limit - 1):
        assert token_login(client, p.username, "typo-password").status_code == 401
    assert token_login(client, p.username, p.password).status_code == 200


def test_rate_limit_ends_after_window(app, client, limit):
    p = make_user(app)
    for _ in range(limit):
        token_login(client, p.username, "wrong-password")
    assert token_login(client, p.username, p.password).status_code == 429
    with app.state.sessionmaker() as db:
        db.execute(update(LoginFailure).values(at=datetime.now(timezone.utc) - timedelta(seconds=301)))
        db.commit()
    assert token_login(client, p.username, p.password).status_code == 200


# -- password change --------------------------------------------------------------------------


def test_change_password(app, client):
    p = make_user(app)
    current = login(client, p)
    other = token_login(client, p.username, p.password).json()["access_token"]
    r = client.post(f"{API}/auth/password", headers=current.headers,
                    json={"current_password": "wrong-one", "new_password": "new-password-1"})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "current_password"
    r = client.post(f"{API}/auth/password", headers=current.headers,
                    json={"current_password": p.password, "new_password": "short"})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "new_password"
    r = client.post(f"{API}/auth/password", headers=current.headers,
                    json={"current_password": p.password, "new_password": "new-password-1"})
    assert r.status_code == 204
    assert token_login(client, p.username, p.password).status_code == 401
    assert token_login(client, p.username, "new-password-1").status_code == 200
    assert client.get(f"{API}/auth/me", headers=current.headers).status_code == 200
    assert client.get(f"{API}/auth/me", headers={"Authorization": f"Bearer {other}"}).status_code == 401


# -- users ------------------------------------------------------------------------------------


def test_users_routes_by_role(app, client, people):
    admin, teacher, alice = people["admin"], people["teacher"], people["alice"]
    r = client.post(f"{API}/users", headers=admin.headers, json={"username": "newteacher", "role": "teacher",
                                                                 "name": "New Teacher", "email": "nt@example.org"})
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["role"] == "teacher" and body["password"]
    assert token_login(client, "newteacher", body["password"]).status_code == 200

    r = client.post(f"{API}/users", headers=teacher.headers, json={"username": "stud1", "password": "given-password"})
    assert r.status_code == 201 and r.json()["password"] is None and r.json()["role"] == "student"
    assert token_login(client, "stud1", "given-password").status_code == 200

    assert client.post(f"{API}/users", headers=teacher.headers,
                       json={"username": "sneaky", "role": "admin"}).status_code == 403
    assert client.post(f"{API}/users", headers=alice.headers, json={"username": "stud2"}).status_code == 403
    r = client.post(f"{API}/users", headers=admin.headers, json={"username": "Stud1"})
    assert r.status_code == 409
    r = client.post(f"{API}/users", headers=admin.headers, json={"username": "bad name!"})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "username"
    r = client.post(f"{API}/users", headers=admin.headers, json={"username": "x" * 65})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "username"
    r = client.post(f"{API}/users", headers=admin.headers, json={"username": "okname", "email": "not-an-email"})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "email"

    r = client.get(f"{API}/users?limit=2&offset=1", headers=admin.headers)
    assert r.status_code == 200
    page = r.json()
    assert page["total"] == 7 and page["limit"] == 2 and page["offset"] == 1 and len(page["items"]) == 2
    assert set(page["items"][0]) == {"id", "username", "name", "email", "role", "must_change_password"}
    assert client.get(f"{API}/users", headers=teacher.headers).status_code == 403
    assert client.get(f"{API}/users", headers=alice.headers).status_code == 403


def test_openapi_documents_auth(client):
    spec = client.get("/openapi.json").json()
    for path in ("/api/v1/auth/token", "/api/v1/auth/login", "/api/v1/auth/logout", "/api/v1/auth/me",
                 "/api/v1/auth/password", "/api/v1/users"):
        assert path in spec["paths"], path
    assert "401" in spec["paths"]["/api/v1/auth/token"]["post"]["responses"]
    # Signed-in routes declare the bearer scheme, so /docs "Authorize" signs in through /auth/token.
    assert spec["components"]["securitySchemes"]["OAuth2PasswordBearer"]["flows"]["password"]["tokenUrl"] \
        == "/api/v1/auth/token"
    assert spec["paths"]["/api/v1/auth/me"]["get"].get("security")
    assert spec["paths"]["/api/v1/courses"]["get"].get("security")
    assert not spec["paths"]["/api/v1/auth/token"]["post"].get("security")


def test_one_time_password_must_be_changed_flag(app, client, people):
    r = client.post(f"{API}/users", headers=people["teacher"].headers, json={"username": "fresh", "role": "student"})
    assert r.status_code == 201, r.text
    one_time = r.json()["password"]
    token = token_login(client, "fresh", one_time).json()["access_token"]
    headers = {"Authorization": f"Bearer {token}"}
    assert client.get(f"{API}/auth/me", headers=headers).json()["must_change_password"] is True
    r = client.post(f"{API}/auth/password", headers=headers,
                    json={"current_password": one_time, "new_password": "a-new-password-9"})
    assert r.status_code == 204
    token = token_login(client, "fresh", "a-new-password-9").json()["access_token"]
    me = client.get(f"{API}/auth/me", headers={"Authorization": f"Bearer {token}"}).json()
    assert me["must_change_password"] is False
