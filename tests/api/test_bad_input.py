"""No input gives a 500: a bounded, deterministic fuzz of every route, and the body-size limit.

For every POST/PUT/PATCH route a valid body (``BODIES``) is mutated: broken JSON, every leaf
replaced by a wrong type, a huge or negative number, a long string, NaN/Infinity literals in the
raw JSON; unknown fields; an empty body; the wrong content type. Every route with ids in its path
gets non-integers and integers too large for SQLite; every query parameter gets the same. Every
answer must be below 500 and, when it is an error, in the one error shape
``{"error": {"code", "message", "fields"}}``. Bodies over ``settings.max_body_bytes`` are a 413,
with a Content-Length and chunked without one.

Hand-written loops rather than a schema fuzzer (schemathesis): deterministic, offline, and a few
seconds; the mutations below are what such a fuzzer would find first, and the table of bodies
fails when a route is added without one.
"""

from __future__ import annotations

import copy
import json
from typing import Any, Iterator

import pytest

from labs.driveline_builder import baseline_document
from tests.conftest import enrol, login, make_user

API = "/api/v1"

# leaf replacements: wrong types, extremes, long strings
HOSTILE: list[Any] = [None, True, "", "x" * 20_000, "12,5 kN", [1, 2], {"a": 1}, -1, 1.5, 10**30, 2**63, 1e308,
                      5e-324, "NaN", "\x00😀"]
HOSTILE_SHORT = [None, "x" * 20_000, {}, -1, 10**30, 2**63, 5e-324, "NaN"]
# raw JSON tokens (not valid JSON, but Python's parser and others accept some of them)
RAW_TOKENS = ["NaN", "Infinity", "-Infinity", "1e999", "123456789012345678901234567890123"]
RAW_BODIES = [b"", b"{", b"not json", b"[1, 2", b"\xff\xfe\x00", b"null", b"[]", b"123", b'"text"', b"{}",
              b'{"a": NaN}', b"{" + b'"a":' * 5000 + b"1" + b"}" * 5000, b"[" * 10_000 + b"]" * 10_000]
BAD_IDS = ["abc", "1.5", "-1", "0", "-99999999999999999999999", "99999999999999999999999", str(2**63), str(2**63 - 1), "1e3", "%20", "NaN"]
BAD_QUERY = ["abc", "-1", "0", "-99999999999999999999999", "1.5", "99999999999999999999999", str(2**63), "NaN", "inf", "", "x" * 5000, "%00"]
CSV_BODIES = [b"", b"username\n", b"username,vehicle_mass\nalice,nan\n", b"username,vehicle_mass\nalice,inf\n",
              b"username,vehicle_mass\nalice,1e999\n", b"username,vehicle_mass\nalice,-1\n",
              b"username,vehicle_mass\nalice,99999999999999999999999999\n", b"username,nope\nalice,1\n",
              b"\xff\xfe\x00garbage", b"a,b,c\n1,2,3\n", b"username;name;email\n;;\n", b"username\n" + b"x" * 5000 + b"\n",
              b"username,name,email\n" + b"bad user!,n,e\n" * 50, b'"unclosed\n', b"\x00\x00\x00",
              b"username,vehicle_mass,vehicle_mass\nalice,1,2\n", "username,vehicle_mass\nalice,1 500,5\n".encode(),
              b"username,roll,seed,vehicle_mass\nalice,99999999999999999999,x,1500\n"]


def error_shape_ok(r) -> bool:
    try:
        body = r.json()
    except ValueError:
        return False
    err = body.get("error") if isinstance(body, dict) else None
    return (isinstance(err, dict) and set(body) == {"error"} and isinstance(err.get("code"), str)
            and isinstance(err.get("message"), str) and isinstance(err.get("fields"), list))


@pytest.fixture
def settings(settings):
    settings.max_body_bytes = 200_000  # the limit test sends a bit more than this
    settings.login_max_failures = 1_000_000  # fuzzed sign-ins must reach the code, not the rate limit
    return settings


@pytest.fixture
def world(app, client, people):
    teacher = people["teacher"]
    r = client.post(f"{API}/courses", headers=teacher.headers, json={"code": "FZ", "title": "Fuzz"})
    cid = r.json()["id"]
    enrol(app, cid, people["alice"], "student")
    enrol(app, cid, people["bob"], "student")
    r = client.post(f"{API}/courses/{cid}/assignments", headers=teacher.headers,
                    json={"lab": "clutch-start", "title": "Clutch"})
    aid = r.json()["id"]
    r = client.post(f"{API}/runs?wait=30", headers=people["alice"].headers,
                    json={"lab": "clutch-start", "experiment": "vehicle-start", "assignment": aid,
                          "inputs": {"duration": 0.5}})
    assert r.status_code == 201, r.text
    victim = make_user(app, "student", "victim")
    enrol(app, cid, victim, "student")
    pw_user = login(client, make_user(app, "student", "pwuser"))
    return {"course_id": cid, "assignment_id": aid, "run_id": r.json()["id"], "student_id": people["bob"].id,
            "user_id": victim.id, "lab_id": "clutch-start", "pw_user": pw_user,
            "launch_id": "no-such-launch", "platform_id": 1}


def bodies(w, people) -> dict[tuple[str, str], dict[str, Any]]:
    """A valid request per body route: {"json"|"data"|"csv": ..., "as": actor}."""
    pw = w["pw_user"].password
    assignment = {"lab": "clutch-start", "title": "T", "description": "d", "due_at": "2099-01-01T00:00:00Z",
                  "max_attempts": 1000, "tolerances": {"vehicle_inertia": {"rtol": 0.01, "atol": 0.0}},
                  "parameter_overrides": {"vehicle_mass": {"low": 1200, "high": 1300, "step": 50}, "gear_ratio": 11}}
    model = baseline_document()
    return {
        ("POST", "/auth/token"): {"data": {"username": "alice", "password": people["alice"].password}, "as": None},
        ("POST", "/auth/login"): {"json": {"username": "alice", "password": people["alice"].password}, "as": None},
        ("POST", "/auth/logout"): {"json": None, "as": "fresh"},
        ("POST", "/auth/password"): {"json": {"current_password": pw, "new_password": pw}, "as": "fresh"},
        ("POST", "/users"): {"json": {"username": "fz1", "name": "N", "email": "e@x.org", "role": "student",
                                      "password": "long-enough-pw"}, "as": "admin"},
        ("POST", "/runs"): {"json": {"lab": "clutch-start", "experiment": "vehicle-start",
                                     "parameters": {"vehicle_mass": 1500, "gear_ratio": 11.5},
                                     "inputs": {"duration": 0.5, "clutch_ramp_time": 0.1},
                                     "assignment": None}, "as": "admin"},
        ("POST", "/courses"): {"json": {"code": "C1", "title": "T"}, "as": "teacher"},
        ("POST", "/courses/{course_id}/members"): {"json": {"username": "newbie", "name": "N", "email": "e",
                                                            "role": "student"}, "as": "teacher"},
        ("POST", "/courses/{course_id}/members.csv"): {"csv": b"username,name,email\nfzcsv,F,f@x.org\n",
                                                       "as": "teacher"},
        ("POST", "/courses/{course_id}/assignments"): {"json": assignment, "as": "teacher"},
        ("PATCH", "/assignments/{assignment_id}"): {"json": {
            "lab": None, "title": "T2", "due_at": None, "max_attempts": 3, "tolerances": {"vehicle_inertia": {"rtol": 0.1}},
            "parameter_overrides": {"gear_ratio": {"low": 10, "high": 12, "step": 0.5}}}, "as": "teacher"},
        ("POST", "/assignments/{assignment_id}/submissions"): {"json": {"answers": {
            "vehicle_inertia": "1,5 kg m^2", "lockup_time_analytic": 0.5, "lockup_speed": "100 rpm"}}, "as": "alice"},
        ("POST", "/assignments/{assignment_id}/parameters/generate"): {"json": None, "as": "teacher"},
        ("PUT", "/assignments/{assignment_id}/parameters/{student_id}"): {"json": {"values": {
            "vehicle_mass": 1400, "gear_ratio": 11}}, "as": "teacher"},
        ("POST", "/assignments/{assignment_id}/parameters.csv"): {"csv": b"username,vehicle_mass\nbob,1450\n",
                                                                  "as": "teacher"},
        ("POST", "/assignments/{assignment_id}/reroll"): {"json": {"student_id": w["student_id"]}, "as": "teacher"},
        ("DELETE", "/courses/{course_id}/members/{user_id}"): {"json": None, "as": "teacher"},
        # LTI (issue 13): the protocol endpoints take the LMS's form posts without a sign-in
        ("POST", "/lti/login"): {"data": {"iss": "https://unregistered.test", "login_hint": "x"}, "as": None},
        ("POST", "/lti/launch"): {"data": {"id_token": "a.b.c", "state": "state-x"}, "as": None},
        ("POST", "/lti/deep-link/{launch_id}"): {"json": {"assignment_id": w["assignment_id"]}, "as": "teacher"},
        ("POST", "/lti/platforms"): {"json": {"name": "N", "issuer": "https://lms.test", "client_id": "c",
                                              "auth_login_url": "https://lms.test/a", "auth_token_url": "https://lms.test/t",
                                              "auth_audience": None, "jwks_url": "https://lms.test/j",
                                              "deployment_ids": ["1"]}, "as": "admin"},
        ("POST", "/courses/{course_id}/lti/roster-sync"): {"json": None, "as": "teacher"},
        ("POST", "/assignments/{assignment_id}/lti/scores/resend"): {"json": None, "as": "teacher"},
        ("DELETE", "/lti/platforms/{platform_id}"): {"json": None, "as": "admin"},
        ("POST", "/lti/session"): {"json": {"code": "no-such-session-code"}, "as": None},
        # model documents (issue 23): the paper's baseline, as a student and as the course's teacher
        ("POST", "/model-documents/validate"): {"json": {"document": model, "assignment": w["assignment_id"]},
                                                "as": "alice"},
        ("POST", "/model-documents/modelica"): {"json": {"document": model}, "as": "alice"},
        ("POST", "/model-documents/from-modelica"): {"json": {"source": "model M\nend M;"}, "as": "alice"},
        ("PUT", "/assignments/{assignment_id}/model"): {"json": {"document": model}, "as": "alice"},
        ("PUT", "/assignments/{assignment_id}/starting-model"): {"json": {"document": model}, "as": "teacher"},
        ("PUT", "/assignments/{assignment_id}/reference-model"): {"json": {"document": model}, "as": "teacher"},
    }


def leaves(value, path=()) -> Iterator[tuple]:
    yield path
    if isinstance(value, dict):
        for k, v in value.items():
            yield from leaves(v, path + (k,))


def replaced(value, path, new):
    if not path:
        return new
    out = copy.deepcopy(value)
    node = out
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = new
    return out


SENTINEL = "__raw_token__"


def json_mutations(body, hostile=HOSTILE) -> Iterator[tuple[str, bytes, str]]:
    """(label, raw body, content type)."""
    ctype = "application/json"
    for raw in RAW_BODIES:
        yield f"raw {raw[:20]!r}", raw, ctype
    if body is None:
        return
    text = json.dumps(body)
    yield "valid as text/plain", text.encode(), "text/plain"
    yield "valid as a form", text.encode(), "application/x-www-form-urlencoded"
    yield "valid as multipart", text.encode(), "multipart/form-data; boundary=xyz"
    yield "no content type", text.encode(), ""
    if isinstance(body, dict):
        yield "unknown field", json.dumps({**body, "zzz_unknown": 1}).encode(), ctype
        for key in body:
            yield f"without {key}", json.dumps({k: v for k, v in body.items() if k != key}).encode(), ctype
    for path in leaves(body):
        if not path:
            continue
        for new in hostile:
            yield f"{'.'.join(map(str, path))}={str(new)[:20]!r}", json.dumps(replaced(body, path, new)).encode(), ctype
        for token in RAW_TOKENS:
            raw = json.dumps(replaced(body, path, SENTINEL)).replace(f'"{SENTINEL}"', token)
            yield f"{'.'.join(map(str, path))}={token}", raw.encode(), ctype
        if isinstance(path[-1], str):  # a hostile key next to it
            parent = path[:-1]
            node = body
            for k in parent:
                node = node[k]
            if isinstance(node, dict):
                for key in ("", "x" * 5000, "a.b\x00"):
                    yield (f"{'.'.join(map(str, parent))} key {key[:10]!r}",
                           json.dumps(replaced(body, parent, {**node, key: 1})).encode(), ctype)


def form_mutations(data) -> Iterator[tuple[str, bytes, str]]:
    from urllib.parse import urlencode

    ctype = "application/x-www-form-urlencoded"
    yield "empty form", b"", ctype
    yield "as JSON", json.dumps(data).encode(), "application/json"
    yield "broken encoding", b"username=%ZZ&password=%", ctype
    yield "binary", b"\xff\xfe\x00", ctype
    for key in data:
        yield f"without {key}", urlencode({k: v for k, v in data.items() if k != key}).encode(), ctype
        for new in ("", "x" * 20_000, "\x00", "😀", "NaN"):
            yield f"{key}={new[:10]!r}", urlencode({**data, key: new}).encode(), ctype
    yield "grant_type wrong", urlencode({**data, "grant_type": "client_credentials"}).encode(), ctype


def csv_mutations(valid: bytes) -> Iterator[tuple[str, bytes, str]]:
    for raw in CSV_BODIES:
        yield f"csv {raw[:20]!r}", raw, "text/csv"
    yield "valid as json", valid, "application/json"
    yield "no content type", valid, ""
    yield "multipart without file", b"--xyz\r\nContent-Disposition: form-data; name=\"other\"\r\n\r\n1\r\n--xyz--\r\n", \
        "multipart/form-data; boundary=xyz"
    yield "multipart broken", b"--xyz\r\nnonsense", "multipart/form-data; boundary=xyz"
    yield "multipart no boundary", valid, "multipart/form-data"
    yield "multipart file", (b"--xyz\r\nContent-Disposition: form-data; name=\"file\"; filename=\"a.csv\"\r\n"
                             b"Content-Type: text/csv\r\n\r\n" + b"\xff\xfe" + b"\r\n--xyz--\r\n"), \
        "multipart/form-data; boundary=xyz"


def body_routes(app) -> set[tuple[str, str]]:
    out = set()
    for path, ops in app.openapi()["paths"].items():
        for method in ops:
            if method.upper() in ("POST", "PUT", "PATCH", "DELETE") and path.startswith(API):
                out.add((method.upper(), path[len(API):]))
    return out


class Caller:
    def __init__(self, client, people, w):
        from fastapi.testclient import TestClient

        # a 500 is an answer to record, not an exception to stop at (the lifespan runs in ``client``)
        self.client = TestClient(client.app, raise_server_exceptions=False)
        self.people, self.w = people, w
        self.failures: list[str] = []
        self.count = 0

    def headers(self, who) -> dict[str, str]:
        if who is None:
            return {}
        if who == "fresh":  # a token of its own: logout and password changes revoke tokens
            from backend.db.tables import User
            from backend.security import issue_token

            with self.client.app.state.sessionmaker() as db:
                secret, _csrf, _row = issue_token(db, db.get(User, self.w["pw_user"].id), "bearer", 1.0)
                db.commit()
            return {"Authorization": f"Bearer {secret}"}
        return self.people[who].headers

    def send(self, method, url, who, label, content=None, ctype=None, **kwargs):
        headers = self.headers(who)
        if ctype is not None:
            headers["Content-Type"] = ctype
        r = self.client.request(method, url, headers=headers, content=content, **kwargs)
        self.client.cookies.clear()
        self.count += 1
        where = f"{method} {url[:120]} [{label}]"
        if r.status_code >= 500:
            self.failures.append(f"{where}: {r.status_code} {r.text[:200]}")
        elif r.status_code >= 400 and not error_shape_ok(r):
            self.failures.append(f"{where}: {r.status_code} not in the error shape: {r.text[:200]}")
        return r

    def check(self):
        assert not self.failures, f"{len(self.failures)} of {self.count} requests failed:\n" + "\n".join(
            self.failures[:60])


def test_every_body_route_has_a_valid_body(app, people, world):
    assert body_routes(app) <= set(bodies(world, people)), sorted(body_routes(app) - set(bodies(world, people)))


def no_simulations(app):
    """Runs that pass validation stop at the simulated-time limit (422) instead of queueing a simulation:
    this file tests the HTTP layer, and hundreds of queued simulations would only cost time."""
    app.state.settings.max_sim_duration_s = 1e-9


def test_malformed_bodies_never_give_a_500(app, client, people, world):
    no_simulations(app)
    caller = Caller(client, people, world)
    for (method, template), spec in bodies(world, people).items():
        url = API + template.format(**world)
        if method == "DELETE":  # no body: the ids are fuzzed in the next test
            continue
        if "csv" in spec:
            mutations = csv_mutations(spec["csv"])
        elif "data" in spec:
            mutations = form_mutations(spec["data"])
        else:
            mutations = json_mutations(spec["json"])
        for label, raw, ctype in mutations:
            caller.send(method, url, spec["as"], label, content=raw, ctype=ctype)
    # the student's assignment run (stored parameter set, locked parameters)
    run = {"lab": "clutch-start", "experiment": "vehicle-start", "assignment": world["assignment_id"],
           "parameters": {"vehicle_mass": 1500}, "inputs": {"duration": 0.5}}
    for label, raw, ctype in json_mutations(run, HOSTILE_SHORT):
        caller.send("POST", f"{API}/runs", "alice", f"alice: {label}", content=raw, ctype=ctype)
    caller.check()
    assert caller.count > 1000


def test_bad_ids_and_queries_never_give_a_500(app, client, people, world):
    no_simulations(app)
    caller = Caller(client, people, world)
    specs = bodies(world, people)
    for path, ops in app.openapi()["paths"].items():
        if not path.startswith(API):
            continue
        template = path[len(API):]
        for method, op in ops.items():
            method = method.upper()
            spec = specs.get((method, template), {"as": "admin"})
            who = "admin" if spec["as"] in (None, "fresh") and "{" in template else spec["as"]
            kwargs = {}
            if spec.get("json") is not None:
                kwargs["json"] = spec["json"]
            elif "csv" in spec:
                kwargs = {"content": spec["csv"], "ctype": "text/csv"}
            elif "data" in spec:
                kwargs["data"] = spec["data"]
            names = [p["name"] for p in op.get("parameters", []) if p["in"] == "path"]
            for name in names:
                for bad in BAD_IDS:
                    url = API + template.format(**{**world, name: bad})
                    caller.send(method, url, who, f"{name}={bad}", **kwargs)
            for q in (p["name"] for p in op.get("parameters", []) if p["in"] == "query"):
                for bad in BAD_QUERY:
                    url = API + template.format(**world) + f"?{q}={bad}"
                    caller.send(method, url, who, f"?{q}={bad[:20]}", **kwargs)
                    if method == "GET" and who != "alice":  # the student's view of the same
                        caller.send(method, url, "alice", f"alice ?{q}={bad[:20]}", **kwargs)
    caller.check()


def test_oversize_bodies_are_413(app, client, people, world):
    limit = app.state.settings.max_body_bytes
    big = b'{"lab": "' + b"x" * (limit + 10) + b'"}'
    json_type, form_type = "application/json", "application/x-www-form-urlencoded"
    routes = [("POST", f"{API}/runs", json_type), ("POST", f"{API}/courses/{world['course_id']}/members.csv", "text/csv"),
              ("POST", f"{API}/assignments/{world['assignment_id']}/parameters.csv", "text/csv"),
              ("POST", f"{API}/auth/token", form_type), ("POST", f"{API}/auth/login", json_type),
              ("PATCH", f"{API}/assignments/{world['assignment_id']}", json_type),
              ("POST", f"{API}/courses/{world['course_id']}/members.csv", "multipart/form-data; boundary=xyz")]

    def chunks(data: bytes, size: int = 16_384):
        for i in range(0, len(data), size):
            yield data[i:i + size]

    for method, url, ctype in routes:
        headers = {**people["teacher"].headers, "Content-Type": ctype}
        r = client.request(method, url, headers=headers, content=big)
        assert r.status_code == 413 and error_shape_ok(r), (url, ctype, r.status_code, r.text[:200])
        # chunked, without Content-Length: the limit counts the bytes as they arrive
        r = client.request(method, url, headers=headers, content=chunks(big))
        assert "content-length" not in {k.lower() for k in r.request.headers}, r.request.headers
        assert r.status_code == 413 and error_shape_ok(r), (url, ctype, "chunked", r.status_code, r.text[:200])
    # just under the limit is read (and then judged on its content)
    ok = b'{"lab": "' + b"x" * (limit - 100) + b'"}'
    r = client.post(f"{API}/runs", headers={**people["teacher"].headers, "Content-Type": "application/json"},
                    content=chunks(ok))
    assert r.status_code == 422, r.text[:200]
    # the service still works afterwards
    assert client.get(f"{API}/auth/me", headers=people["alice"].headers).status_code == 200


def test_regressions_found_by_the_fuzz(app, client, people, world):
    """Each of these was a 500 before."""
    teacher, aid, cid = people["teacher"].headers, world["assignment_id"], world["course_id"]
    # ids past SQLite's 64-bit INTEGER (OverflowError when bound): 422 naming the field
    for url in (f"/runs/{2**63}", f"/courses/{10**20}", f"/runs?offset={2**63}", f"/runs?assignment={10**20}",
                f"/assignments/{aid}/submissions?student={10**20}"):
        r = client.get(API + url, headers=teacher)
        assert r.status_code == 422 and r.json()["error"]["fields"], (url, r.text)
    r = client.post(f"{API}/runs", headers=teacher, json={"lab": "clutch-start", "experiment": "vehicle-start",
                                                          "assignment": 2**63})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "assignment", r.text
    # a generation step so small the grid overflows
    r = client.post(f"{API}/courses/{cid}/assignments", headers=teacher, json={
        "lab": "clutch-start", "title": "t", "parameter_overrides": {"vehicle_mass": {"low": 1200, "high": 1300,
                                                                                     "step": 5e-324}}})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "parameter_overrides.vehicle_mass.step"
    # within bounds, but the reference answers divide by zero (gear_ratio**2 == 0): 422, not a broken assignment
    r = client.patch(f"{API}/assignments/{aid}", headers=teacher, json={"parameter_overrides": {"gear_ratio": 5e-324}})
    assert r.status_code == 422 and "reference answers" in r.json()["error"]["message"], r.text
    assert client.get(f"{API}/assignments/{aid}/me", headers=people["bob"].headers).status_code == 200
    before = client.get(f"{API}/assignments/{aid}/parameters", headers=teacher).json()
    r = client.put(f"{API}/assignments/{aid}/parameters/{world['student_id']}", headers=teacher,
                   json={"values": {"gear_ratio": 5e-324}})
    assert r.status_code == 422 and r.json()["error"]["fields"], r.text
    r = client.post(f"{API}/assignments/{aid}/parameters.csv", headers={**teacher, "Content-Type": "text/csv"},
                    content=b"username,gear_ratio\nbob,1e-200\n")
    assert r.status_code == 200 and r.json()["updated"] == [] and "reference answers" in r.json()["errors"][0]["message"]
    after = client.get(f"{API}/assignments/{aid}/parameters", headers=teacher).json()
    assert [i["values"] for i in after["items"]] == [i["values"] for i in before["items"]]  # nothing half-applied
