"""Sign-in before validation on every signed-in route that takes a body (issue 19, finding 5).

Before: ``POST /runs`` with a garbage bearer token answered 422 with the body's field errors, and
every route answered a malformed JSON body with 422 whatever its token. Now a request that is not
signed in (no token, a garbage one, an expired or signed-out one) is a 401 first, on every route the
OpenAPI document marks as secured and with a request body; a signed-in caller still gets the 422.
"""

from __future__ import annotations

import re
from datetime import datetime, timedelta, timezone

from fastapi.testclient import TestClient
from sqlalchemy import update

from backend.db.tables import Token
from backend.security import sha256
from tests.conftest import login, make_user

BAD_BODIES = ('{"zzz": [}', '{"zzz": 1}', '[]')


def _signed_in_routes_with_a_body(client) -> list[tuple[str, str]]:
    spec = client.get("/openapi.json").json()
    out = [(method, re.sub(r"\{[^}]+\}", "1", path)) for path, ops in spec["paths"].items()
           for method, op in ops.items() if "requestBody" in op and op.get("security")]
    assert len(out) >= 12 and ("post", "/api/v1/runs") in out  # the document is what we think it is
    return out


def _send(client, method, path, headers, body):
    return client.request(method, path, headers={**headers, "Content-Type": "application/json"}, content=body)


def test_an_invalid_or_expired_token_is_a_401_before_any_validation(app):
    client = TestClient(app, raise_server_exceptions=False)
    routes = _signed_in_routes_with_a_body(client)
    expired = login(client, make_user(app, "teacher"))
    with app.state.sessionmaker() as db:
        db.execute(update(Token).where(Token.token_hash == sha256(expired.token))
                   .values(expires_at=datetime.now(timezone.utc) - timedelta(minutes=1)))
        db.commit()
    for headers in ({"Authorization": "Bearer garbage"}, expired.headers, {}):
        for method, path in routes:
            for body in BAD_BODIES:
                r = _send(client, method, path, headers, body)
                assert r.status_code == 401, (method, path, headers, body, r.status_code, r.text)
                assert r.json()["error"]["fields"] == []  # nothing about the body


def test_a_signed_in_caller_still_gets_the_422(app):
    client = TestClient(app, raise_server_exceptions=False)
    teacher = login(client, make_user(app, "admin"))
    for method, path in (("post", "/api/v1/runs"), ("post", "/api/v1/courses"), ("post", "/api/v1/users")):
        r = _send(client, method, path, teacher.headers, '{"zzz": 1}')
        assert r.status_code == 422, (path, r.text)
    assert _send(client, "post", "/api/v1/courses", teacher.headers, '{"zzz": [}').status_code == 422
