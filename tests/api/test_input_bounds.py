"""Bounded answers to hostile input (issue 11.6): many unknown answer keys give a small 422; NUL,
control and bidirectional-override characters are refused in names and titles, naming the field.
(The request-head limit of `vdlab serve` is tested in test_fresh_start.py.)"""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from tests.api.test_grading import FAKE_LAB, fake_lab  # noqa: F401 (fixture)
from tests.conftest import enrol

API = "/api/v1"


@pytest.fixture
def client(app):
    return TestClient(app)  # no run workers needed


@pytest.fixture
def course(app, client, people):
    r = client.post(f"{API}/courses", headers=people["teacher"].headers, json={"code": "BND", "title": "Bounds"})
    cid = r.json()["id"]
    enrol(app, cid, people["alice"], "student")
    return cid


@pytest.fixture
def aid(client, people, course, fake_lab):
    r = client.post(f"{API}/courses/{course}/assignments", headers=people["teacher"].headers,
                    json={"lab": FAKE_LAB.id, "title": "Brakes"})
    return r.json()["id"]


@pytest.mark.parametrize("n_keys", [60_000, 150])
def test_many_unknown_answer_keys_give_a_small_422(client, people, aid, n_keys):
    body = json.dumps({"answers": {f"k{i:05d}": 1 for i in range(n_keys)}}).encode()
    r = client.post(f"{API}/assignments/{aid}/submissions", content=body,
                    headers={**people["alice"].headers, "Content-Type": "application/json"})
    assert r.status_code == 422
    # before the fix the 422 for 60,000 keys was 28.9 times the request's size
    assert len(r.content) <= min(len(body), 5000), (len(r.content), len(body))
    assert r.json()["error"]["fields"][0]["field"].startswith("answers")


def test_a_long_unknown_key_is_not_echoed_whole(client, people, aid):
    key = "x" * 500_000
    r = client.post(f"{API}/assignments/{aid}/submissions", headers=people["alice"].headers,
                    json={"answers": {key: 1}})
    assert r.status_code == 422 and len(r.content) < 2000


BAD = {"NUL": "Anna\x00Berg", "right-to-left override": "Anna \u202egreB", "isolate": "\u2067x\u2069",
       "escape": "a\x1b[31mred"}


@pytest.mark.parametrize("what", sorted(BAD))
def test_names_and_titles_refuse_control_and_bidi_characters(client, people, course, fake_lab, what):
    text = BAD[what]
    t, admin = people["teacher"], people["admin"]
    checks = [
        (client.post(f"{API}/courses", headers=t.headers, json={"code": "X1", "title": text}), "title"),
        (client.post(f"{API}/courses/{course}/assignments", headers=t.headers,
                     json={"lab": FAKE_LAB.id, "title": text}), "title"),
        (client.post(f"{API}/courses/{course}/assignments", headers=t.headers,
                     json={"lab": FAKE_LAB.id, "title": "ok", "description": text}), "description"),
        (client.post(f"{API}/users", headers=admin.headers,
                     json={"username": "newbie", "role": "student", "name": text}), "name"),
    ]
    for r, field in checks:
        assert r.status_code == 422, (field, r.status_code, r.text)
        fields = {f["field"] for f in r.json()["error"]["fields"]}
        assert field in fields, (field, r.json())
        assert "character" in r.text
    aid = client.post(f"{API}/courses/{course}/assignments", headers=t.headers,
                      json={"lab": FAKE_LAB.id, "title": "fine"}).json()["id"]
    r = client.patch(f"{API}/assignments/{aid}", headers=t.headers, json={"title": text})
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"] == "title"
    # the roster import reports the line and goes on with the others
    roster = f"username,name,email\nbadname,{text},\ngoodname,Good Name,\n".encode()
    r = client.post(f"{API}/courses/{course}/members.csv", headers={**t.headers, "Content-Type": "text/csv"},
                    content=roster)
    if what == "NUL":
        assert r.status_code == 422  # a NUL makes it a binary file, refused whole
    else:
        assert r.status_code == 200, r.text
        assert [e["line"] for e in r.json()["errors"]] == [2] and "character" in r.json()["errors"][0]["message"]
        assert [c["username"] for c in r.json()["created"]] == ["goodname"]


def test_ordinary_text_is_still_fine(client, people, course, fake_lab):
    t = people["teacher"]
    r = client.post(f"{API}/courses/{course}/assignments", headers=t.headers,
                    json={"lab": FAKE_LAB.id, "title": "Bromsar – Åsa's «test» עברית",
                          "description": "Line one\nline two\ttabbed"})
    assert r.status_code == 201, r.text
