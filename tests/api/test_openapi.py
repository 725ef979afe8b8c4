"""OpenAPI (/openapi.json) is complete: every route has a success schema and documents its errors."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

API = "/api/v1"
PUBLIC = {("post", f"{API}/auth/token"), ("post", f"{API}/auth/login"), ("get", f"{API}/health"),
          # LTI 1.3 protocol endpoints: the LMS's signed messages are the credentials (backend/api/lti.py)
          ("get", f"{API}/lti/jwks"), ("get", f"{API}/lti/login"), ("post", f"{API}/lti/login"),
          ("post", f"{API}/lti/launch"),
          # a launch's one-time code is the credential (a launch without third-party cookies)
          ("post", f"{API}/lti/session")}


@pytest.fixture
def spec(app):
    r = TestClient(app).get("/openapi.json")
    assert r.status_code == 200
    return r.json()


def operations(spec):
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            yield method, path, op


def test_every_route_has_a_success_schema(spec):
    problems = []
    for method, path, op in operations(spec):
        ok = {code: r for code, r in op["responses"].items() if code.startswith("2")}
        redirects = {code: r for code, r in op["responses"].items() if code in ("302", "303")}
        if not ok and not redirects:
            problems.append(f"{method} {path}: no 2xx response")
        for code, response in redirects.items():  # a redirect's "result" is where it sends the browser
            if "Location" not in (response.get("headers") or {}):
                problems.append(f"{method} {path} {code}: no Location header documented")
        for code, response in ok.items():
            if code == "204":
                continue
            content = response.get("content") or {}
            if not content:
                problems.append(f"{method} {path} {code}: no content")
            for ctype, media in content.items():
                schema = media.get("schema") or {}
                # a generic object (a handler typed "-> dict" without a response model) documents nothing
                if not schema or schema == {"type": "object"} or (schema.get("additionalProperties") is True
                                                                  and "properties" not in schema):
                    problems.append(f"{method} {path} {code} {ctype}: no schema ({schema})")
    assert not problems, "\n".join(problems)


def test_every_route_documents_its_errors_in_the_error_shape(spec):
    assert "ErrorResponse" in spec["components"]["schemas"]
    problems = []
    for method, path, op in operations(spec):
        errors = {code: r for code, r in op["responses"].items() if code[0] in "45"}
        for code, response in errors.items():
            ref = (response.get("content") or {}).get("application/json", {}).get("schema", {}).get("$ref", "")
            if not ref.endswith("/ErrorResponse"):
                problems.append(f"{method} {path} {code}: not the ErrorResponse shape")
        needed = set()
        if "{" in path:
            needed |= {"404", "422"}  # unknown or not yours; not an integer
        if op.get("parameters"):
            needed |= {"422"}
        if (method, path) not in PUBLIC and path.startswith(API):
            needed |= {"401", "403"}
        if "requestBody" in op:
            needed |= {"413", "422"}
        if missing := needed - set(errors):
            problems.append(f"{method} {path}: errors {sorted(missing)} not documented")
    assert not problems, "\n".join(problems)


def test_signed_in_routes_are_marked_secured(spec):
    for method, path, op in operations(spec):
        if (method, path) not in PUBLIC and path.startswith(API):
            assert op.get("security"), f"{method} {path}"
