"""Courses and rosters: roles, no existence leaks, members one by one and by CSV upload."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from backend.db.tables import Membership, User
from tests.conftest import enrol

API = "/api/v1"


@pytest.fixture
def client(app):
    # These routes need no run workers: skip the lifespan (and its process pool).
    return TestClient(app)


@pytest.fixture
def course(client, people):
    r = client.post(f"{API}/courses", headers=people["teacher"].headers, json={"code": "VD1", "title": "Vehicle dynamics"})
    assert r.status_code == 201, r.text
    return r.json()


def token_login(client, username, password):
    return client.post(f"{API}/auth/token", data={"username": username, "password": password})


def members(client, course, person):
    r = client.get(f"{API}/courses/{course['id']}/members", headers=person.headers)
    assert r.status_code == 200, r.text
    return {m["user"]["username"]: m["role"] for m in r.json()}


def test_create_course_roles(client, people, course):
    assert course["code"] == "VD1" and course["my_role"] == "teacher" and course["created_at"]
    assert members(client, course, people["teacher"]) == {"teacher": "teacher"}
    r = client.post(f"{API}/courses", headers=people["alice"].headers, json={"code": "X1", "title": "x"})
    assert r.status_code == 403
    r = client.post(f"{API}/courses", headers=people["other_teacher"].headers, json={"code": "VD1", "title": "again"})
    assert r.status_code == 409
    r = client.post(f"{API}/courses", headers=people["admin"].headers, json={"code": "bad code", "title": "x"})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "code"
    r = client.post(f"{API}/courses", headers=people["admin"].headers, json={"code": "ADM1", "title": "Admin's"})
    assert r.status_code == 201 and r.json()["my_role"] == "teacher"


def test_list_and_get_courses(app, client, people, course):
    cid = course["id"]
    client.post(f"{API}/courses", headers=people["other_teacher"].headers, json={"code": "B1", "title": "Other"})
    enrol(app, cid, people["alice"], "student")
    assert [c["code"] for c in client.get(f"{API}/courses", headers=people["teacher"].headers).json()] == ["VD1"]
    mine = client.get(f"{API}/courses", headers=people["alice"].headers).json()
    assert [(c["code"], c["my_role"]) for c in mine] == [("VD1", "student")]
    assert client.get(f"{API}/courses", headers=people["bob"].headers).json() == []
    everything = client.get(f"{API}/courses", headers=people["admin"].headers).json()
    assert [(c["code"], c["my_role"]) for c in everything] == [("VD1", "admin"), ("B1", "admin")]

    assert client.get(f"{API}/courses/{cid}", headers=people["alice"].headers).json()["my_role"] == "student"
    assert client.get(f"{API}/courses/{cid}", headers=people["admin"].headers).status_code == 200
    # Not a member: 404, the same as a course that does not exist.
    for who in ("bob", "other_teacher"):
        r = client.get(f"{API}/courses/{cid}", headers=people[who].headers)
        assert r.status_code == 404
        assert r.json()["error"]["message"] == client.get(f"{API}/courses/9999", headers=people[who].headers)\
            .json()["error"]["message"].replace("9999", str(cid))


def test_authorisation_matrix_on_roster_routes(app, client, people, course):
    cid = course["id"]
    enrol(app, cid, people["alice"], "student")
    routes = [
        ("get", f"/courses/{cid}/members", None),
        ("post", f"/courses/{cid}/members", {"username": "zed"}),
        ("post", f"/courses/{cid}/members.csv", None),
        ("delete", f"/courses/{cid}/members/{people['alice'].id}", None),
    ]
    for method, path, body in routes:
        kwargs = {"json": body} if body else ({"content": b"username\nzed\n", "headers": {}} if "csv" in path else {})
        for who, status in (("other_teacher", 404), ("bob", 404), ("alice", 403)):
            headers = {**people[who].headers, "Content-Type": "text/csv"} if "csv" in path else people[who].headers
            r = getattr(client, method)(f"{API}{path}", headers=headers,
                                        **{k: v for k, v in kwargs.items() if k != "headers"})
            assert r.status_code == status, (method, path, who, r.text)
        r = client.get(f"{API}{path}") if method == "get" else getattr(client, method)(f"{API}{path}")
        assert r.status_code == 401
    with app.state.sessionmaker() as db:
        assert db.scalar(select(func.count()).select_from(User).where(User.username == "zed")) == 0
    # The admin may do all of it.
    assert client.get(f"{API}/courses/{cid}/members", headers=people["admin"].headers).status_code == 200


def test_add_members(client, people, course):
    cid, teacher = course["id"], people["teacher"]
    r = client.post(f"{API}/courses/{cid}/members", headers=teacher.headers,
                    json={"username": "Newbie", "name": "New Bie", "email": "nb@example.org", "role": "student"})
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["role"] == "student" and body["password"]
    assert body["user"] == {"id": body["user"]["id"], "username": "newbie", "name": "New Bie",
                            "email": "nb@example.org", "role": "student", "must_change_password": True}
    assert token_login(client, "newbie", body["password"]).status_code == 200
    # An existing account is just enrolled: no password, its name stays.
    r = client.post(f"{API}/courses/{cid}/members", headers=teacher.headers, json={"username": "alice", "name": "X"})
    assert r.status_code == 201 and r.json()["password"] is None and r.json()["user"]["name"] == "Alice"
    # Again: 200, nothing new.
    r = client.post(f"{API}/courses/{cid}/members", headers=teacher.headers, json={"username": "alice"})
    assert r.status_code == 200 and r.json()["role"] == "student"
    # A co-teacher (existing account) may be added by the course teacher...
    r = client.post(f"{API}/courses/{cid}/members", headers=teacher.headers,
                    json={"username": "teacher_b", "role": "teacher"})
    assert r.status_code == 201 and r.json()["role"] == "teacher"
    # ...but new teacher accounts only by an admin.
    r = client.post(f"{API}/courses/{cid}/members", headers=teacher.headers, json={"username": "t3", "role": "teacher"})
    assert r.status_code == 403
    r = client.post(f"{API}/courses/{cid}/members", headers=people["admin"].headers,
                    json={"username": "t3", "role": "teacher"})
    assert r.status_code == 201 and r.json()["user"]["role"] == "teacher" and r.json()["password"]
    r = client.post(f"{API}/courses/{cid}/members", headers=teacher.headers, json={"username": "a b"})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "username"
    r = client.post(f"{API}/courses/{cid}/members", headers=teacher.headers, json={"username": "ok", "role": "boss"})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "role"
    assert members(client, course, teacher) == {"teacher": "teacher", "teacher_b": "teacher", "t3": "teacher",
                                                "newbie": "student", "alice": "student"}


def test_remove_members(client, people, course):
    cid, teacher = course["id"], people["teacher"]
    client.post(f"{API}/courses/{cid}/members", headers=teacher.headers, json={"username": "alice"})
    assert client.get(f"{API}/courses/{cid}", headers=people["alice"].headers).status_code == 200
    r = client.delete(f"{API}/courses/{cid}/members/{people['alice'].id}", headers=teacher.headers)
    assert r.status_code == 204
    assert client.get(f"{API}/courses/{cid}", headers=people["alice"].headers).status_code == 404
    assert client.delete(f"{API}/courses/{cid}/members/{people['alice'].id}", headers=teacher.headers).status_code == 404
    # The last teacher cannot leave or be demoted.
    r = client.delete(f"{API}/courses/{cid}/members/{teacher.id}", headers=teacher.headers)
    assert r.status_code == 409
    r = client.post(f"{API}/courses/{cid}/members", headers=teacher.headers, json={"username": "teacher", "role": "student"})
    assert r.status_code == 409


# -- roster CSV -------------------------------------------------------------------------------

GOOD = b"username,name,email\nanna,Anna Berg,anna@example.org\nbjorn,Bj\xc3\xb6rn Ek,\ncecilia,Cecilia,c@example.org\n"


def test_roster_csv_multipart_good_file(app, client, people, course):
    cid = course["id"]
    r = client.post(f"{API}/courses/{cid}/members.csv", headers=people["teacher"].headers,
                    files={"file": ("roster.csv", GOOD, "text/csv")})
    assert r.status_code == 200, r.text
    report = r.json()
    assert report["errors"] == [] and report["added"] == []
    assert [(c["line"], c["username"]) for c in report["created"]] == [(2, "anna"), (3, "bjorn"), (4, "cecilia")]
    assert report["created"][1]["name"] == "Björn Ek"
    for c in report["created"]:
        r = token_login(client, c["username"], c["password"])
        assert r.status_code == 200, c
        assert r.json()["user"]["role"] == "student"
    assert members(client, course, people["teacher"]) == {"teacher": "teacher", "anna": "student",
                                                          "bjorn": "student", "cecilia": "student"}
    # Uploading the same file again changes nothing and shows no passwords.
    again = client.post(f"{API}/courses/{cid}/members.csv", headers=people["teacher"].headers,
                        files={"file": ("roster.csv", GOOD, "text/csv")}).json()
    assert again["created"] == [] and all(a["already_member"] for a in again["added"]) and len(again["added"]) == 3


def test_roster_csv_bad_lines_and_duplicates(app, client, people, course):
    cid = course["id"]
    enrol(app, cid, people["bob"], "student")
    text = (
        "Username;Name;Email\n"          # ';' as spreadsheets in decimal-comma locales save it
        "dave;Dave;dave@example.org\n"    # 2: new
        "alice;Someone Else;\n"           # 3: existing account, enrolled; name unchanged
        "bob;Bob;\n"                      # 4: already a member
        "not valid;X;\n"                  # 5: bad username
        "erin;Erin;not-an-email\n"        # 6: bad email
        "DAVE;Dave again;\n"              # 7: duplicate of line 2
        "\n"                              # 8: blank, skipped
        "teacher;T;\n"                    # 9: the course teacher: stays teacher
        "fred;Fred;f@example.org;extra\n"  # 10: too many values
        ";nobody;\n"                      # 11: empty username
    )
    r = client.post(f"{API}/courses/{cid}/members.csv", headers={**people["teacher"].headers,
                                                                  "Content-Type": "text/csv"},
                    content=("\ufeff" + text).encode())
    assert r.status_code == 200, r.text
    report = r.json()
    assert [c["username"] for c in report["created"]] == ["dave"]
    assert [(a["line"], a["username"], a["already_member"], a["role"]) for a in report["added"]] == [
        (3, "alice", False, "student"), (4, "bob", True, "student"), (9, "teacher", True, "teacher")]
    assert report["added"][0]["name"] == "Alice"
    errors = {e["line"]: e["message"] for e in report["errors"]}
    assert sorted(errors) == [5, 6, 7, 10, 11]
    assert "username" in errors[5] and "email" in errors[6] and "line 2" in errors[7]
    assert token_login(client, "dave", report["created"][0]["password"]).status_code == 200
    with app.state.sessionmaker() as db:
        assert db.scalar(select(User).where(User.username == "erin")) is None
        assert db.scalar(select(User).where(User.username == "alice")).name == "Alice"
    assert members(client, course, people["teacher"]) == {"teacher": "teacher", "dave": "student",
                                                          "alice": "student", "bob": "student"}


def test_roster_csv_bad_file_writes_nothing(app, client, people, course):
    cid, headers = course["id"], people["teacher"].headers
    with app.state.sessionmaker() as db:
        before = db.scalar(select(func.count()).select_from(User)), db.scalar(select(func.count()).select_from(Membership))
    for content in (b"", b"name,email\nAnna,a@example.org\n", b"username,name,phone\nanna,Anna,123\n"):
        r = client.post(f"{API}/courses/{cid}/members.csv", headers={**headers, "Content-Type": "text/csv"},
                        content=content)
        assert r.status_code == 422, (content, r.text)
        assert r.json()["error"]["fields"][0]["field"] == "file"
    r = client.post(f"{API}/courses/{cid}/members.csv", headers=headers, files={"other": ("x.csv", GOOD, "text/csv")})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "file"
    with app.state.sessionmaker() as db:
        after = db.scalar(select(func.count()).select_from(User)), db.scalar(select(func.count()).select_from(Membership))
    assert before == after


def test_roster_csv_with_cookie_needs_csrf(app, client, people, course):
    csrf = client.post(f"{API}/auth/login", json={"username": "teacher", "password": people["teacher"].password})\
        .json()["csrf_token"]
    url = f"{API}/courses/{course['id']}/members.csv"
    assert client.post(url, files={"file": ("r.csv", GOOD, "text/csv")}).status_code == 403
    r = client.post(url, files={"file": ("r.csv", GOOD, "text/csv")}, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 200 and len(r.json()["created"]) == 3


def test_openapi_documents_courses(client):
    spec = client.get("/openapi.json").json()
    op = spec["paths"]["/api/v1/courses/{course_id}/members.csv"]["post"]
    assert {"multipart/form-data", "text/csv"} <= set(op["requestBody"]["content"])
    assert "404" in op["responses"] and "RosterReport" in str(op["responses"]["200"])
    assert "/api/v1/courses/{course_id}/members/{user_id}" in spec["paths"]
