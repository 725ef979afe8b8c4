"""The authorisation matrix: every route under /api/v1, for every kind of caller.

One course (teacher = people["teacher"], students alice and bob), one assignment of clutch-start
and one of truck-braking (whose masses and CoG positions are hidden parameters), a finished run
and a submission by alice. For every route of the app a row gives the expected status for

    anon            no credentials
    alice           the owner of the run / submission, a student of the course
    bob             another student of the same course
    other_teacher   the teacher of another course
    teacher         the course teacher
    admin

A route that has no row fails ``test_every_route_has_a_row``, so a new route cannot be added
without deciding who may call it.

Also checked: nothing a student gets back contains the values (or names with values) of the
hidden truck parameters, and a 404 for someone else's object is the same body as for an id that
does not exist (no existence leak).
"""

from __future__ import annotations

import itertools
import json
import re
from dataclasses import dataclass, field
from typing import Any, Callable

import pytest

from labs.driveline_builder import baseline_document
from models.rotational.modelica import to_modelica
from tests.conftest import enrol, login, make_user

API = "/api/v1"
ACTORS = ("anon", "alice", "bob", "other_teacher", "teacher", "admin")
OK_RUN = (201, 202)  # finished (or cached) within ?wait, or still queued

# Alice's hidden truck values: distinctive digits, so finding them in a response text is no accident.
HIDDEN = {
    "mass_unladen": 8123.457,
    "mass_laden": 17345.679,
    "cg_x_unladen": 1.734567,
    "cg_x_laden": 2.456789,
    "cg_height_unladen": 0.912345,
}
OVERRIDE = {"cg_height_laden": 1.345679}  # a hidden parameter fixed by the assignment's overrides

_unique = itertools.count(1)
BASELINE = baseline_document()
BASELINE_MO = to_modelica(BASELINE)


def _exp(anon=401, alice=200, bob=200, other_teacher=200, teacher=200, admin=200) -> dict[str, Any]:
    return dict(anon=anon, alice=alice, bob=bob, other_teacher=other_teacher, teacher=teacher, admin=admin)


def staff_only(ok=200) -> dict[str, Any]:
    """A course-teacher route: students 403, a teacher of another course 404 (not a member)."""
    return _exp(alice=403, bob=403, other_teacher=404, teacher=ok, admin=ok)


def members(ok=200) -> dict[str, Any]:
    return _exp(alice=ok, bob=ok, other_teacher=404, teacher=ok, admin=ok)


def signed_in(ok=200) -> dict[str, Any]:
    return _exp(alice=ok, bob=ok, other_teacher=ok, teacher=ok, admin=ok)


@dataclass
class Row:
    method: str
    template: str  # the route's path template, e.g. /courses/{course_id}
    expect: dict[str, Any]
    ids: dict[str, Any] = field(default_factory=dict)  # template fields -> value or f(actor)
    query: str = ""
    json: Any = None  # or f(actor)
    data: Any = None  # form fields, or f(actor)
    content: Any = None  # raw body, or f(actor)
    headers: dict[str, str] = field(default_factory=dict)
    fresh_token: bool = False  # sign in again for this call (the route revokes the token it is called with)
    relogin: bool = False  # sign the actor in again afterwards (the route revokes other tokens)


def _value(v, actor):
    return v(actor) if callable(v) else v


@pytest.fixture
def world(app, client, people):
    """The course, the two assignments, alice's finished run and her submission."""
    teacher, admin = people["teacher"], people["admin"]
    r = client.post(f"{API}/courses", headers=teacher.headers, json={"code": "VD-M", "title": "Matrix"})
    assert r.status_code == 201, r.text
    cid = r.json()["id"]
    enrol(app, cid, people["alice"], "student")
    enrol(app, cid, people["bob"], "student")
    r = client.post(f"{API}/courses", headers=people["other_teacher"].headers, json={"code": "OT-M", "title": "Other"})
    assert r.status_code == 201, r.text
    other_cid = r.json()["id"]
    outsider = make_user(app, "student", "carol")  # a student of the other course only
    enrol(app, other_cid, outsider, "student")

    r = client.post(f"{API}/courses/{cid}/assignments", headers=teacher.headers,
                    json={"lab": "clutch-start", "title": "Clutch"})
    assert r.status_code == 201, r.text
    clutch = r.json()["id"]
    r = client.post(f"{API}/courses/{cid}/assignments", headers=teacher.headers,
                    json={"lab": "truck-braking", "title": "Truck", "parameter_overrides": OVERRIDE})
    assert r.status_code == 201, r.text
    truck = r.json()["id"]
    r = client.put(f"{API}/assignments/{truck}/parameters/{people['alice'].id}", headers=teacher.headers,
                   json={"values": HIDDEN})
    assert r.status_code == 200, r.text
    assert all(r.json()["values"][k] == v for k, v in {**HIDDEN, **OVERRIDE}.items())

    alice = people["alice"]
    r = client.post(f"{API}/runs?wait=60", headers=alice.headers,
                    json={"lab": "truck-braking", "experiment": "axle-scales", "assignment": truck,
                          "inputs": {"load_state": "laden"}})
    assert r.status_code == 201, r.text
    assert r.json()["status"] == "done", r.text
    run = r.json()["id"]
    # wrong on purpose: her own right answer would be the hidden value in the response
    r = client.post(f"{API}/assignments/{truck}/submissions", headers=alice.headers,
                    json={"answers": {"mass_laden": "12 t", "cg_x_laden": 1.0, "cg_height_unladen": "0,5 m"}})
    assert r.status_code == 201, r.text
    submission = r.json()["id"]
    return dict(course=cid, other_course=other_cid, outsider=outsider, clutch=clutch, truck=truck, run=run,
                submission=submission, alice=alice.id, bob=people["bob"].id)


def matrix(app, people, w) -> list[Row]:
    def creds(actor):
        p = people.get(actor)
        return {"username": p.username, "password": p.password} if p else {"username": "nobody", "password": "x" * 12}

    def victim(actor):
        """A fresh course student for each DELETE, so every caller deletes someone who is there."""
        v = make_user(app, "student", f"victim{next(_unique)}")
        enrol(app, w["course"], v, "student")
        return v.id

    def new_platform(actor):
        """A fresh platform registration for each DELETE."""
        from backend.db.tables import LtiPlatform

        with app.state.sessionmaker() as db:
            row = LtiPlatform(issuer=f"https://lms{next(_unique)}.test", client_id="c", auth_login_url="https://x.test/a",
                              auth_token_url="https://x.test/t", jwks_url="https://x.test/j", deployment_ids=["1"])
            db.add(row)
            db.commit()
            return row.id

    def new_name(prefix):
        return lambda actor: f"{prefix}{next(_unique)}"

    course, clutch, truck = w["course"], w["clutch"], w["truck"]
    return [
        # --- auth
        Row("POST", "/auth/token", _exp(anon=401, alice=200, bob=200, other_teacher=200, teacher=200, admin=200),
            data=creds),
        Row("POST", "/auth/login", _exp(anon=401, alice=200, bob=200, other_teacher=200, teacher=200, admin=200),
            json=creds),
        Row("POST", "/auth/logout", signed_in(204), fresh_token=True),
        Row("GET", "/auth/me", signed_in()),
        Row("POST", "/auth/password", signed_in(204), fresh_token=True, relogin=True,
            json=lambda a: {"current_password": creds(a)["password"], "new_password": creds(a)["password"]}),
        # --- users
        Row("POST", "/users", _exp(alice=403, bob=403, other_teacher=201, teacher=201, admin=201),
            json=lambda a: {"username": f"new{next(_unique)}", "role": "student"}),
        Row("GET", "/users", _exp(alice=403, bob=403, other_teacher=403, teacher=403, admin=200)),
        # --- labs
        Row("GET", "/labs", signed_in()),
        Row("GET", "/labs/{lab_id}", signed_in(), ids={"lab_id": "truck-braking"}),
        # --- runs
        Row("POST", "/runs", signed_in(OK_RUN),
            json={"lab": "clutch-start", "experiment": "vehicle-start", "inputs": {"duration": 0.5}}),
        Row("POST", "/runs", _exp(alice=OK_RUN, bob=OK_RUN, other_teacher=404, teacher=OK_RUN, admin=OK_RUN),
            json={"lab": "truck-braking", "experiment": "axle-scales", "assignment": truck,
                  "inputs": {"load_state": "laden"}}),
        Row("GET", "/runs", signed_in()),
        Row("GET", "/runs/{run_id}", _exp(alice=200, bob=404, other_teacher=404, teacher=200, admin=200),
            ids={"run_id": w["run"]}),
        Row("GET", "/runs/{run_id}/data", _exp(alice=200, bob=404, other_teacher=404, teacher=200, admin=200),
            ids={"run_id": w["run"]}),
        # --- courses
        Row("POST", "/courses", _exp(alice=403, bob=403, other_teacher=201, teacher=201, admin=201),
            json=lambda a: {"code": f"C{next(_unique)}", "title": "another"}),
        Row("GET", "/courses", signed_in()),
        Row("GET", "/courses/{course_id}", members(), ids={"course_id": course}),
        Row("GET", "/courses/{course_id}/members", staff_only(), ids={"course_id": course}),
        Row("POST", "/courses/{course_id}/members", staff_only(201), ids={"course_id": course},
            json=lambda a: {"username": f"member{next(_unique)}", "role": "student"}),
        Row("POST", "/courses/{course_id}/members.csv", staff_only(), ids={"course_id": course},
            content=lambda a: f"username,name,email\ncsv{next(_unique)},Csv Person,csv@example.org\n",
            headers={"Content-Type": "text/csv"}),
        Row("DELETE", "/courses/{course_id}/members/{user_id}", staff_only(204),
            ids={"course_id": course, "user_id": victim}),
        # --- assignments
        Row("POST", "/courses/{course_id}/assignments", staff_only(201), ids={"course_id": course},
            json={"lab": "clutch-start", "title": "Another"}),
        Row("GET", "/courses/{course_id}/assignments", members(), ids={"course_id": course}),
        Row("GET", "/assignments/{assignment_id}", members(), ids={"assignment_id": truck}),
        Row("PATCH", "/assignments/{assignment_id}", staff_only(), ids={"assignment_id": clutch},
            json={"title": "Clutch (patched)"}),
        Row("GET", "/assignments/{assignment_id}/me", members(), ids={"assignment_id": truck}),
        Row("POST", "/assignments/{assignment_id}/submissions", members(201), ids={"assignment_id": clutch},
            json={"answers": {"vehicle_inertia": "1 kg m^2"}}),
        Row("GET", "/assignments/{assignment_id}/submissions", members(), ids={"assignment_id": truck}),
        # bob asking for alice's submissions: 404, as for a student id that does not exist
        Row("GET", "/assignments/{assignment_id}/submissions", members() | {"bob": 404}, ids={"assignment_id": truck},
            query=f"student={w['alice']}"),
        Row("POST", "/assignments/{assignment_id}/parameters/generate", staff_only(), ids={"assignment_id": clutch}),
        Row("GET", "/assignments/{assignment_id}/parameters", staff_only(), ids={"assignment_id": truck}),
        Row("GET", "/assignments/{assignment_id}/parameters.csv", staff_only(), ids={"assignment_id": truck}),
        Row("PUT", "/assignments/{assignment_id}/parameters/{student_id}", staff_only(),
            ids={"assignment_id": clutch, "student_id": w["bob"]}, json={"values": {"vehicle_mass": 1400}}),
        # a student of another course is not a student of this assignment
        Row("PUT", "/assignments/{assignment_id}/parameters/{student_id}", staff_only(404),
            ids={"assignment_id": clutch, "student_id": w["outsider"].id}, json={"values": {"vehicle_mass": 1400}}),
        Row("POST", "/assignments/{assignment_id}/parameters.csv", staff_only(), ids={"assignment_id": clutch},
            content="username,vehicle_mass\nbob,1450\n", headers={"Content-Type": "text/csv"}),
        Row("POST", "/assignments/{assignment_id}/reroll", staff_only(), ids={"assignment_id": clutch},
            json={"student_id": w["bob"]}),
        Row("GET", "/assignments/{assignment_id}/gradebook", staff_only(), ids={"assignment_id": truck}),
        Row("GET", "/assignments/{assignment_id}/gradebook.csv", staff_only(), ids={"assignment_id": truck}),
        Row("GET", "/assignments/{assignment_id}/audit", staff_only(), ids={"assignment_id": truck}),
        # an observer's (LMS Mentor's) mentees: nobody else has any (tests/api/test_lti_mentors.py)
        Row("GET", "/assignments/{assignment_id}/mentees", _exp(alice=403, bob=403, other_teacher=404, teacher=403),
            ids={"assignment_id": truck}),
        # --- model documents (issue 23): a student's own model, the teacher's starting and reference models
        Row("GET", "/model-documents/schema", signed_in()),
        Row("GET", "/model-documents/components", signed_in()),
        Row("POST", "/model-documents/validate", signed_in(), json={"document": BASELINE}),
        Row("POST", "/model-documents/validate", members(), json={"document": BASELINE, "assignment": clutch}),
        Row("POST", "/model-documents/modelica", signed_in(), json={"document": BASELINE}),
        Row("POST", "/model-documents/from-modelica", signed_in(), json={"source": BASELINE_MO}),
        Row("GET", "/assignments/{assignment_id}/model", members(), ids={"assignment_id": clutch}),
        Row("PUT", "/assignments/{assignment_id}/model", members(), ids={"assignment_id": clutch},
            json={"document": BASELINE}),
        Row("GET", "/assignments/{assignment_id}/models/{user_id}", staff_only(),
            ids={"assignment_id": clutch, "user_id": w["alice"]}),
        Row("GET", "/assignments/{assignment_id}/starting-model", members(), ids={"assignment_id": clutch}),
        Row("PUT", "/assignments/{assignment_id}/starting-model", staff_only(), ids={"assignment_id": clutch},
            json={"document": BASELINE}),
        Row("GET", "/assignments/{assignment_id}/reference-model", staff_only(), ids={"assignment_id": clutch}),
        Row("PUT", "/assignments/{assignment_id}/reference-model", staff_only(), ids={"assignment_id": clutch},
            json={"document": BASELINE}),
        # --- class analytics (issue 13): every student's answers by name, so teachers only
        Row("GET", "/assignments/{assignment_id}/analytics", staff_only(), ids={"assignment_id": truck}),
        Row("GET", "/assignments/{assignment_id}/analytics.csv", staff_only(), ids={"assignment_id": truck}),
        # --- LTI 1.3 (issue 13). Protocol endpoints take no vdlab sign-in: the LMS's signed messages are
        # the credentials (tests/api/test_lti.py runs them for real); here, what each caller gets without them.
        Row("GET", "/lti/jwks", _exp(anon=200)),
        Row("GET", "/lti/login", _exp(anon=400, alice=400, bob=400, other_teacher=400, teacher=400, admin=400),
            query="iss=https%3A%2F%2Funregistered.test&login_hint=x"),
        Row("POST", "/lti/login", _exp(anon=400, alice=400, bob=400, other_teacher=400, teacher=400, admin=400),
            data={"iss": "https://unregistered.test", "login_hint": "x"}),
        Row("POST", "/lti/launch", _exp(anon=401, alice=401, bob=401, other_teacher=401, teacher=401, admin=401),
            data={"id_token": "a.b.c", "state": "state-none"}),
        # a launch's one-time code (a launch without third-party cookies) is the credential: none, 401
        Row("POST", "/lti/session", _exp(anon=401, alice=401, bob=401, other_teacher=401, teacher=401, admin=401),
            json={"code": "not-a-code-anyone-was-given"}),
        # a deep-linking launch belongs to the teacher who made it: anyone else, 404
        Row("GET", "/lti/deep-link/{launch_id}", _exp(alice=404, bob=404, other_teacher=404, teacher=404, admin=404),
            ids={"launch_id": "no-such-launch"}),
        Row("POST", "/lti/deep-link/{launch_id}", _exp(alice=404, bob=404, other_teacher=404, teacher=404, admin=404),
            ids={"launch_id": "no-such-launch"}, json={"assignment_id": clutch}),
        Row("GET", "/lti/platforms", _exp(alice=403, bob=403, other_teacher=403, teacher=403, admin=200)),
        Row("POST", "/lti/platforms", _exp(alice=403, bob=403, other_teacher=403, teacher=403, admin=201),
            json=lambda a: {"issuer": f"https://lms{next(_unique)}.test", "client_id": "c",
                            "auth_login_url": "https://lms.test/auth", "auth_token_url": "https://lms.test/token",
                            "jwks_url": "https://lms.test/jwks", "deployment_ids": ["1"]}),
        Row("DELETE", "/lti/platforms/{platform_id}", _exp(alice=403, bob=403, other_teacher=403, teacher=403, admin=204),
            ids={"platform_id": new_platform}),
        Row("GET", "/courses/{course_id}/lti", staff_only(), ids={"course_id": course}),
        # the course has no LMS context: the teacher's sync is a 409 saying so
        Row("POST", "/courses/{course_id}/lti/roster-sync", staff_only(409), ids={"course_id": course}),
        Row("GET", "/assignments/{assignment_id}/lti/scores", staff_only(), ids={"assignment_id": truck}),
        Row("POST", "/assignments/{assignment_id}/lti/scores/resend", staff_only(), ids={"assignment_id": truck}),
        # --- meta
        Row("GET", "/health", _exp(anon=200)),
    ]


def api_routes(app) -> set[tuple[str, str]]:
    """(method, template) of every route under /api/v1 (FastAPI before and after lazily included routers)."""
    try:
        from fastapi.routing import iter_route_contexts
    except ImportError:  # older FastAPI: app.routes is flat
        routes = [(r.path, r.methods) for r in app.routes if hasattr(r, "methods")]
    else:
        routes = [(c.path, getattr(c.original_route, "methods", None)) for c in iter_route_contexts(app.routes)]
    out = set()
    for path, methods in routes:
        if path and path.startswith(API) and methods:
            out |= {(m, path[len(API):]) for m in methods if m not in ("HEAD", "OPTIONS")}
    return out


def call(client, people, row: Row, actor: str):
    ids = {k: _value(v, actor) for k, v in row.ids.items()}
    url = API + row.template.format(**ids) + (f"?{row.query}" if row.query else "")
    headers = dict(row.headers)
    if actor != "anon":
        person = people[actor]
        token = person.token
        if row.fresh_token:
            token = login(client, _Copy(person)).token
        headers["Authorization"] = f"Bearer {token}"
    kwargs: dict[str, Any] = {"headers": headers}
    for name in ("json", "data", "content"):
        value = _value(getattr(row, name), actor)
        if value is not None:
            kwargs[name] = value
    try:
        return client.request(row.method, url, **kwargs)
    finally:
        client.cookies.clear()  # a browser login must not sign in the next (anonymous) call
        if row.relogin and actor != "anon":
            login(client, people[actor])


class _Copy:
    """A throwaway Person for a second login (the fixture's token stays as it is)."""

    def __init__(self, person):
        self.username, self.password, self.token = person.username, person.password, ""


def assert_error_shape(r):
    body = r.json()
    assert set(body) == {"error"}, r.text
    assert isinstance(body["error"].get("code"), str) and isinstance(body["error"].get("message"), str), r.text
    assert isinstance(body["error"].get("fields"), list), r.text


# --------------------------------------------------------------------------------------------
# tests
# --------------------------------------------------------------------------------------------


def test_every_route_has_a_row(app, people, world):
    listed = {(row.method, row.template) for row in matrix(app, people, world)}
    routes = api_routes(app)
    assert len(routes) > 30
    missing = routes - listed
    assert not missing, f"routes without a row in the authorisation matrix: {sorted(missing)}"
    stale = listed - routes
    assert not stale, f"matrix rows for routes that do not exist: {sorted(stale)}"


def test_authorisation_matrix(app, client, people, world):
    failures = []
    for row in matrix(app, people, world):
        for actor in ACTORS:
            expected = row.expect[actor]
            expected = expected if isinstance(expected, tuple) else (expected,)
            r = call(client, people, row, actor)
            where = f"{row.method} {row.template}{'?' + row.query if row.query else ''} as {actor}"
            if r.status_code not in expected:
                failures.append(f"{where}: {r.status_code} (expected {'|'.join(map(str, expected))}): {r.text[:200]}")
                continue
            if r.status_code >= 400:
                try:
                    assert_error_shape(r)
                except (AssertionError, ValueError):
                    failures.append(f"{where}: error body not in the error shape: {r.text[:200]}")
    assert not failures, "\n".join(failures)


def _hidden_leaks(text: str) -> list[str]:
    found = []
    for name, value in {**HIDDEN, **OVERRIDE}.items():
        # the number as JSON or CSV would print it (8123.457), and a few roundings of it
        for shown in {repr(value), f"{value:g}", f"{value:.4g}", f"{value:.5g}"}:
            if re.search(rf"(?<![\d.]){re.escape(shown)}(?!\d)", text):
                found.append(f"{name}={shown}")
        # the name with any number: "mass_laden": 17345.6 or mass_laden=17345.6
        if re.search(rf'"{name}"\s*:\s*-?\d', text) or re.search(rf"\b{name}\s*=\s*-?\d", text):
            found.append(f"{name} with a value")
    return found


def test_students_never_see_hidden_parameters(client, people, world):
    alice = people["alice"]
    truck, run = world["truck"], world["run"]
    urls = [
        f"/assignments/{truck}/me", f"/assignments/{truck}", f"/courses/{world['course']}/assignments",
        "/labs/truck-braking", "/labs", f"/runs/{run}", f"/runs/{run}/data", f"/runs/{run}/data?format=csv",
        f"/runs?assignment={truck}", f"/assignments/{truck}/submissions",
    ]
    # her own run and submission are there (else the check below proves nothing)
    assert client.get(f"{API}/runs/{run}", headers=alice.headers).json()["status"] == "done"
    assert client.get(f"{API}/assignments/{truck}/submissions", headers=alice.headers).json()["total"] == 1
    leaks = {}
    for url in urls:
        r = client.get(API + url, headers=alice.headers)
        assert r.status_code == 200, (url, r.text)
        if found := _hidden_leaks(r.text):
            leaks[url] = found
    # the new submission's answer (and a run with a locked hidden parameter sent: the 403 must not say its value)
    r = client.post(f"{API}/assignments/{truck}/submissions", headers=alice.headers,
                    json={"answers": {"mass_unladen": "1 kg", "cg_x_unladen": "0.1"}})
    assert r.status_code == 201, r.text
    if found := _hidden_leaks(r.text):
        leaks["POST submissions"] = found
    r = client.post(f"{API}/runs", headers=alice.headers,
                    json={"lab": "truck-braking", "experiment": "axle-scales", "assignment": truck,
                          "parameters": {"mass_laden": 17000.0}})
    assert r.status_code == 403, r.text
    if found := _hidden_leaks(r.text):
        leaks["POST runs (locked)"] = found
    assert not leaks, f"hidden parameter values in student responses: {leaks}"
    # the detector does find them where they belong (the teacher's view of every set)
    r = client.get(f"{API}/assignments/{truck}/parameters", headers=people["teacher"].headers)
    assert len(_hidden_leaks(r.text)) >= 2 * len({**HIDDEN, **OVERRIDE}), r.text[:500]

    # the structure too: no default, no generation range and no value of a hidden parameter
    me = client.get(f"{API}/assignments/{truck}/me", headers=alice.headers).json()
    names = {p["name"] for p in me["parameters"]}
    assert names and not names & (set(HIDDEN) | set(OVERRIDE))
    lab = client.get(f"{API}/labs/truck-braking", headers=alice.headers).json()
    for spec in lab["parameters"]:
        if spec["hidden"]:
            assert spec["default"] is None and spec["gen"] is None, spec
    for name in (*HIDDEN, *OVERRIDE):
        prop = lab["parameters_schema"]["properties"][name]
        assert "default" not in prop and "gen" not in prop and "examples" not in prop, prop
    assert not set(client.get(f"{API}/assignments/{truck}", headers=alice.headers).json()["parameter_overrides"]) \
        & set(OVERRIDE)
    run_params = client.get(f"{API}/runs/{run}", headers=alice.headers).json()["parameters"]
    assert run_params and not set(run_params) & (set(HIDDEN) | set(OVERRIDE))
    # ... while the teacher sees them all
    teacher_run = client.get(f"{API}/runs/{run}", headers=people["teacher"].headers).json()
    assert teacher_run["parameters"]["mass_laden"] == HIDDEN["mass_laden"]


NOWHERE = 987654321


def _normalised(r, real_id) -> dict:
    assert r.status_code == 404, r.text
    assert_error_shape(r)
    text = re.sub(rf"(?<!\d)({NOWHERE}|{real_id})(?!\d)", "<id>", r.text)
    return {"body": json.loads(text), "headers": {k: v for k, v in r.headers.items() if k.lower() != "content-length"}}


def test_404_for_anothers_object_is_the_404_of_nothing(client, people, world):
    bob, other = people["bob"], people["other_teacher"]
    cases = [  # (who, method, url with {id}, real id, body)
        (bob, "GET", "/runs/{id}", world["run"], None),
        (bob, "GET", "/runs/{id}/data", world["run"], None),
        (bob, "GET", "/runs/{id}/data?format=csv", world["run"], None),
        (other, "GET", "/runs/{id}", world["run"], None),
        (bob, "GET", f"/assignments/{world['truck']}/submissions?student={{id}}", world["alice"], None),
        (other, "GET", "/courses/{id}", world["course"], None),
        (other, "GET", "/courses/{id}/members", world["course"], None),
        (other, "POST", "/courses/{id}/assignments", world["course"], {"lab": "clutch-start", "title": "x"}),
        (other, "GET", "/assignments/{id}", world["truck"], None),
        (other, "GET", "/assignments/{id}/me", world["truck"], None),
        (other, "GET", "/assignments/{id}/parameters", world["truck"], None),
        (other, "GET", "/assignments/{id}/submissions", world["truck"], None),
        (other, "POST", "/assignments/{id}/submissions", world["truck"], {"answers": {"mass_laden": 1}}),
        (other, "GET", "/assignments/{id}/gradebook", world["truck"], None),
        (people["teacher"], "PUT", f"/assignments/{world['truck']}/parameters/{{id}}", world["outsider"].id,
         {"values": {"wheelbase": 4.6}}),
    ]
    for who, method, url, real, body in cases:
        mine = client.request(method, API + url.format(id=real), headers=who.headers, json=body)
        nothing = client.request(method, API + url.format(id=NOWHERE), headers=who.headers, json=body)
        assert _normalised(mine, real) == _normalised(nothing, real), (who.username, method, url)
    # a run with the assignment of a course one is not in: the same 404 as with no such assignment
    body = lambda aid: {"lab": "truck-braking", "experiment": "axle-scales", "assignment": aid}
    mine = client.post(f"{API}/runs", headers=other.headers, json=body(world["truck"]))
    nothing = client.post(f"{API}/runs", headers=other.headers, json=body(NOWHERE))
    assert _normalised(mine, world["truck"]) == _normalised(nothing, world["truck"])
