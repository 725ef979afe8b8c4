"""CSV exports (backend.exports): gradebook and parameter sets, written and parsed back."""

from __future__ import annotations

import csv
import io

import pytest
from fastapi.testclient import TestClient

from backend import exports
from tests.api.test_grading import FAKE_LAB, G, fake_lab  # noqa: F401 (fixture)
from tests.conftest import enrol

API = "/api/v1"


def parse(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


# --------------------------------------------------------------------------------------------
# the writers alone
# --------------------------------------------------------------------------------------------


def test_write_csv_quotes_and_round_trips_numbers():
    x = 0.1 + 0.2
    text = exports.write_csv(["a", "b", "c", "d"], [["O'Brien, Jr.", x, None, True], ['say "hi"\nthere', 3, "", False]])
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == ["a", "b", "c", "d"]
    assert rows[1] == ["O'Brien, Jr.", repr(x), "", "true"] and float(rows[1][1]) == x
    assert rows[2] == ['say "hi"\nthere', "3", "", "false"]


@pytest.mark.parametrize("cell", ["=HYPERLINK(\"x\")", "+1+1", "@SUM(A1)"])
def test_spreadsheet_formulas_are_defused(cell):
    text = exports.write_csv(["name"], [[cell]])
    assert list(csv.reader(io.StringIO(text)))[1] == ["'" + cell]


def test_negative_numbers_are_not_touched():
    assert list(csv.reader(io.StringIO(exports.write_csv(["v"], [[-1.5]]))))[1] == ["-1.5"]


def test_gradebook_csv_writer():
    gb = {"tasks": ["t1", "t2"], "rows": [
        {"student": {"username": "a", "name": "A, B", "email": "a@x"}, "attempts": 2, "best_score": 0.75,
         "tasks": {"t1": {"score": 1.0}, "t2": {"score": 0.5}}},
        {"student": {"username": "b", "name": "B", "email": "b@x"}, "attempts": 0, "best_score": None,
         "tasks": {"t1": {"score": None}, "t2": {"score": None}}},
    ]}
    rows = parse(exports.gradebook_csv(gb))
    assert list(rows[0]) == ["username", "name", "email", "attempts", "best_score", "t1", "t2"]
    assert rows[0] == {"username": "a", "name": "A, B", "email": "a@x", "attempts": "2", "best_score": "0.75",
                       "t1": "1.0", "t2": "0.5"}
    assert rows[1]["best_score"] == "" and rows[1]["t1"] == ""


def test_parameter_sets_csv_writer_with_and_without_seed():
    sets = [{"student": {"username": "a"}, "roll": 1, "seed": "ab12", "values": {"m": 1.5, "k": 2},
             "reference_answers": {"t1": 3.25, "t2": None, "t3": {"gain": 1}}}]
    rows = parse(exports.parameter_sets_csv(["m", "k"], ["t1", "t2", "t3"], sets))
    assert list(rows[0]) == ["username", "roll", "seed", "m", "k", "answer:t1", "answer:t2", "answer:t3"]
    assert rows[0]["seed"] == "ab12" and float(rows[0]["m"]) == 1.5 and rows[0]["answer:t2"] == ""
    assert rows[0]["answer:t3"] == '{"gain": 1}'
    rows = parse(exports.parameter_sets_csv(["m", "k"], ["t1"], sets, include_seed=False))
    assert "seed" not in rows[0]


# --------------------------------------------------------------------------------------------
# over HTTP
# --------------------------------------------------------------------------------------------


@pytest.fixture
def client(app):
    return TestClient(app)  # no run workers needed


@pytest.fixture
def assignment(app, client, people, fake_lab):
    t = people["teacher"]
    cid = client.post(f"{API}/courses", headers=t.headers, json={"code": "EX1", "title": "x"}).json()["id"]
    enrol(app, cid, people["alice"], "student")
    enrol(app, cid, people["bob"], "student")
    r = client.post(f"{API}/courses/{cid}/assignments", headers=t.headers, json={"lab": FAKE_LAB.id, "title": "A"})
    return r.json()


def test_gradebook_csv_parsed_back(client, people, assignment):
    aid, t = assignment["id"], people["teacher"]
    client.put(f"{API}/assignments/{aid}/parameters/{people['alice'].id}", headers=t.headers,
               json={"values": {"mass": 1000.0, "friction": 0.5, "speed": 20.0}})
    client.post(f"{API}/assignments/{aid}/submissions", headers=people["alice"].headers,
                json={"answers": {"brake_force": "4,905 kN", "design": {"gain": 10, "margin": 0}}})
    r = client.get(f"{API}/assignments/{aid}/gradebook.csv", headers=t.headers)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert "attachment" in r.headers["content-disposition"]
    rows = {row["username"]: row for row in parse(r.text)}
    assert list(next(iter(rows.values()))) == ["username", "name", "email", "attempts", "best_score",
                                               "brake_force", "stop_time", "design"]
    a = rows["alice"]
    assert a["email"] == "alice@example.org" and a["attempts"] == "1"
    assert float(a["brake_force"]) == 1.0 and float(a["stop_time"]) == 0.0
    assert float(a["design"]) == pytest.approx(2 / 3)
    assert float(a["best_score"]) == pytest.approx((1 + 0 + 2 * 2 / 3) / 4)
    assert rows["bob"]["attempts"] == "0" and rows["bob"]["best_score"] == ""
    # the CSV agrees with the JSON gradebook
    gb = client.get(f"{API}/assignments/{aid}/gradebook", headers=t.headers).json()
    js = {row["student"]["username"]: row for row in gb["rows"]}
    assert float(a["best_score"]) == pytest.approx(js["alice"]["best_score"])


def test_parameters_csv_parsed_back_and_imported_again(client, people, assignment):
    aid, t = assignment["id"], people["teacher"]
    client.post(f"{API}/assignments/{aid}/parameters/generate", headers=t.headers)
    sets = {s["student"]["username"]: s for s in
            client.get(f"{API}/assignments/{aid}/parameters", headers=t.headers).json()["items"]}
    r = client.get(f"{API}/assignments/{aid}/parameters.csv", headers=t.headers)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = {row["username"]: row for row in parse(r.text)}
    assert list(rows["alice"]) == ["username", "roll", "seed", "mass", "speed", "friction",
                                   "answer:brake_force", "answer:stop_time"]
    for name, s in sets.items():
        row = rows[name]
        assert int(row["roll"]) == s["roll"] and row["seed"] == s["seed"]
        assert {k: float(row[k]) for k in ("mass", "speed", "friction")} == s["values"]
        assert float(row["answer:brake_force"]) == s["reference_answers"]["brake_force"]
    no_seed = parse(client.get(f"{API}/assignments/{aid}/parameters.csv?seed=false", headers=t.headers).text)
    assert "seed" not in no_seed[0]
    # edit the export in a "spreadsheet" and import it again: roll/seed/answer columns are ignored
    rows["alice"]["mass"] = "1234"
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows["alice"]))
    w.writeheader()
    w.writerows(rows.values())
    r = client.post(f"{API}/assignments/{aid}/parameters.csv", headers={**t.headers, "Content-Type": "text/csv"},
                    content=buf.getvalue())
    assert r.status_code == 200, r.text
    assert sorted(r.json()["updated"]) == ["alice", "bob"] and r.json()["errors"] == []
    after = {s["student"]["username"]: s for s in
             client.get(f"{API}/assignments/{aid}/parameters", headers=t.headers).json()["items"]}
    assert after["alice"]["values"]["mass"] == 1234.0
    assert after["alice"]["reference_answers"]["brake_force"] == pytest.approx(
        1234.0 * after["alice"]["values"]["friction"] * G)
    assert after["bob"]["values"] == sets["bob"]["values"]
