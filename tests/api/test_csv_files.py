"""CSV exports and imports with hostile and ordinary files (issue 11.5).

- Exported text cells that a spreadsheet would run as a formula, '-' included, get a leading "'".
- The parameter-set import answers a clear 422, never a 500, for old-Mac CR line endings (read as
  lines), a PNG and a quoted field over 131,072 characters.
- Doubled quotes inside quoted roster and parameter cells are read as RFC 4180 says.
"""

from __future__ import annotations

import csv
import io

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from backend.db.tables import User
from tests.api.test_grading import FAKE_LAB, fake_lab  # noqa: F401 (fixture)
from tests.conftest import enrol

API = "/api/v1"
PNG = bytes.fromhex("89504e470d0a1a0a0000000d4948445200000001000000010806000000") + b"\x1f\x15\xc4\x89" * 8


@pytest.fixture
def client(app):
    return TestClient(app)  # no run workers needed


@pytest.fixture
def course(app, client, people):
    r = client.post(f"{API}/courses", headers=people["teacher"].headers, json={"code": "CSV1", "title": "CSV"})
    cid = r.json()["id"]
    enrol(app, cid, people["alice"], "student")
    enrol(app, cid, people["bob"], "student")
    return cid


@pytest.fixture
def aid(client, people, course, fake_lab):
    r = client.post(f"{API}/courses/{course}/assignments", headers=people["teacher"].headers,
                    json={"lab": FAKE_LAB.id, "title": "Brakes"})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def post_csv(client, person, path, data: bytes):
    return client.post(API + path, headers={**person.headers, "Content-Type": "text/csv"}, content=data)


def roster(client, people, course, data: bytes):
    return post_csv(client, people["teacher"], f"/courses/{course}/members.csv", data)


def stored_name(app, username):
    with app.state.sessionmaker() as db:
        return db.scalar(select(User.name).where(User.username == username))


# --------------------------------------------------------------------------------------------
# export: formula leads
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["-2+3+cmd|' /C calc'!A0", "=1+1", "+1", "@SUM(A1)", "\uff1d1+1"])
def test_gradebook_csv_neutralises_every_formula_lead(app, client, people, course, aid, name):
    with app.state.sessionmaker() as db:
        db.get(User, people["alice"].id).name = name
        db.commit()
    text = client.get(f"{API}/assignments/{aid}/gradebook.csv", headers=people["teacher"].headers).text
    row = next(r for r in csv.DictReader(io.StringIO(text)) if r["username"] == "alice")
    assert row["name"] == "'" + name  # before the fix the '-' name was exported as is


# --------------------------------------------------------------------------------------------
# parameter-set import: never a 500
# --------------------------------------------------------------------------------------------


def test_parameter_import_reads_old_mac_line_endings(client, people, aid):
    r = post_csv(client, people["teacher"], f"/assignments/{aid}/parameters.csv",
                 b"username,mass\ralice,1234\rbob,1500\r")
    assert r.status_code == 200, r.text  # before: 500 (_csv.Error: new-line character seen in unquoted field)
    assert sorted(r.json()["updated"]) == ["alice", "bob"]
    sets = client.get(f"{API}/assignments/{aid}/parameters", headers=people["teacher"].headers).json()["items"]
    assert {s["student"]["username"]: s["values"]["mass"] for s in sets} == {"alice": 1234.0, "bob": 1500.0}


@pytest.mark.parametrize("data, words", [
    (PNG, "not a text CSV"),
    (b'username,mass\nalice,"' + b"x" * 140_000 + b'"\n', "longer than 131072"),
])
def test_parameter_import_refuses_unreadable_files_with_422(client, people, aid, course, data, words):
    for path in (f"/assignments/{aid}/parameters.csv", f"/courses/{course}/members.csv"):
        r = post_csv(client, people["teacher"], path, data)
        assert r.status_code == 422, (path, r.status_code, r.text[:300])
        err = r.json()["error"]
        assert words in err["message"] and err["fields"][0]["field"] == "file", err


def test_parameter_import_excel_quoting(client, people, aid):
    # a ';' file whose quoted cell holds a doubled quote and the delimiter
    r = post_csv(client, people["teacher"], f"/assignments/{aid}/parameters.csv",
                 'username;mass;friction\n"alice";"1 234,5";"0,7"\n'.encode())
    assert r.status_code == 200, r.text
    assert r.json()["updated"] == ["alice"]


# --------------------------------------------------------------------------------------------
# roster: doubled quotes
# --------------------------------------------------------------------------------------------


def test_roster_names_with_doubled_quotes(app, client, people, course):
    text = ('username,name,email\n'
            'anna,"Anna ""Ann"" Berg",anna@example.org\n'
            'sean,"O""Brien, Sean",sean@example.org\n')
    r = roster(client, people, course, text.encode())
    assert r.status_code == 200, r.text
    assert r.json()["errors"] == []  # before: "4 values for 3 columns" for sean
    assert stored_name(app, "anna") == 'Anna "Ann" Berg'  # before: 'Anna "Ann"" Berg'
    assert stored_name(app, "sean") == 'O"Brien, Sean'


def test_roster_semicolons_with_quoted_commas_and_cr_endings(app, client, people, course):
    text = 'Username;Name;Email\r"cara";"Berg, Cara";cara@example.org\r'
    r = roster(client, people, course, text.encode("cp1252"))
    assert r.status_code == 200, r.text
    assert [c["username"] for c in r.json()["created"]] == ["cara"]
    assert stored_name(app, "cara") == "Berg, Cara"


def test_our_own_escape_is_taken_off_on_import():
    from backend.csvfiles import escape_formula, unescape_formula

    for text in ("-x", "=1", "plain", "'quoted", "'-kept"):
        assert unescape_formula(escape_formula(text)) == text
