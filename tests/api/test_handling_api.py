"""The handling lab through the HTTP API: a student's linearisation downloads as Dymola's
dslin.mat (GET /runs/{id}/data?format=mat) holding the same matrices and names as the JSON, a run
with several state spaces picks one with ?system=, a run without matrices is a 422 naming the
field, and the hidden parameters never reach the student."""

from __future__ import annotations

import csv
import io
import math
import re

import numpy as np
import pytest
import scipy.io

from models.linear import read_dslin
from tests.conftest import enrol

API = "/api/v1"
LAB_ID = "handling-linear"
HIDDEN = {"sprung_cg_to_front": 1.037, "steering_ratio": 17.3, "cornering_scale_front": 0.937,
          "cornering_scale_rear": 1.063}


@pytest.fixture
def setup(app, client, people):
    t, alice = people["teacher"], people["alice"]
    r = client.post(f"{API}/courses", headers=t.headers, json={"code": "VD4", "title": "Vehicle dynamics"})
    assert r.status_code == 201, r.text
    cid = r.json()["id"]
    enrol(app, cid, alice, "student")
    r = client.post(f"{API}/courses/{cid}/assignments", headers=t.headers, json={"lab": LAB_ID, "title": "Handling"})
    assert r.status_code == 201, r.text
    aid = r.json()["id"]
    r = client.put(f"{API}/assignments/{aid}/parameters/{alice.id}", headers=t.headers, json={"values": HIDDEN})
    assert r.status_code == 200, r.text
    return aid, alice


def _run(client, person, aid, experiment, inputs=None):
    r = client.post(f"{API}/runs?wait=60", headers=person.headers,
                    json={"lab": LAB_ID, "experiment": experiment, "assignment": aid, "inputs": inputs or {}})
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["status"] == "done", body
    return body


def test_linearisation_downloads_as_dslin_mat(client, setup):
    aid, alice = setup
    run = _run(client, alice, aid, "linearise", {"speed": 25.0, "points": 50})
    assert not (set(HIDDEN) & set(run["parameters"]))
    data = client.get(f"{API}/runs/{run['id']}/data", headers=alice.headers).json()
    mats = {m["name"]: m for m in data["matrices"]}
    r = client.get(f"{API}/runs/{run['id']}/data?format=mat", headers=alice.headers)
    assert r.status_code == 200, r.text
    assert 'filename="dslin.mat"' in r.headers["content-disposition"]
    raw = scipy.io.loadmat(io.BytesIO(r.content), chars_as_strings=True)
    assert set(raw) >= {"Aclass", "nx", "ABCD", "xuyName"}
    assert raw["nx"].dtype == np.int32 and int(raw["nx"][0, 0]) == len(mats["A"]["rows"]) == 31
    sys = read_dslin(io.BytesIO(r.content))
    np.testing.assert_array_equal(sys.A, np.array(mats["A"]["values"]))
    np.testing.assert_array_equal(sys.B, np.array(mats["B"]["values"]))
    np.testing.assert_array_equal(sys.C, np.array(mats["C"]["values"]))
    np.testing.assert_array_equal(sys.D, np.array(mats["D"]["values"]))
    assert list(sys.state_labels) == mats["A"]["rows"]
    assert list(sys.input_labels) == ["steering_wheel_angle"]
    assert list(sys.output_labels) == ["yaw_rate", "lateral_acceleration"]


def test_several_state_spaces_pick_one_by_system(client, setup):
    aid, alice = setup
    run = _run(client, alice, aid, "driver-loop", {"preview_times": [0.8, 0.4], "points": 30})
    r = client.get(f"{API}/runs/{run['id']}/data?format=mat&system=T_p 0.4 s", headers=alice.headers)
    assert r.status_code == 200, r.text
    loop = read_dslin(io.BytesIO(r.content))
    data = client.get(f"{API}/runs/{run['id']}/data", headers=alice.headers).json()
    a = next(m for m in data["matrices"] if m["name"] == "A:T_p 0.4 s")
    np.testing.assert_array_equal(loop.A, np.array(a["values"]))
    assert list(loop.input_labels) == ["y_ref"] and list(loop.output_labels) == ["y"]
    r = client.get(f"{API}/runs/{run['id']}/data?format=mat&system=nope", headers=alice.headers)
    assert r.status_code == 422
    assert "system" in r.text and "T_p 0.8 s" in r.text


def test_mat_of_a_run_without_matrices_is_a_422_naming_format(client, setup):
    aid, alice = setup
    run = _run(client, alice, aid, "straight-ahead", {"speed": 20.0})
    r = client.get(f"{API}/runs/{run['id']}/data?format=mat", headers=alice.headers)
    assert r.status_code == 422
    assert "format" in r.text and "no matrices" in r.text


def test_hidden_values_stay_hidden(client, setup):
    aid, alice = setup
    r = client.get(f"{API}/assignments/{aid}/me", headers=alice.headers)
    assert r.status_code == 200, r.text
    text = r.text
    numbers = [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", text)]
    for name, value in HIDDEN.items():
        assert name not in text or not any(math.isclose(x, value, abs_tol=1e-9) for x in numbers), name


def test_a_matrix_downloads_as_csv_with_its_names(client, setup):
    aid, alice = setup
    run = _run(client, alice, aid, "linearise", {"speed": 20.0, "points": 30})
    data = client.get(f"{API}/runs/{run['id']}/data", headers=alice.headers).json()
    b = next(m for m in data["matrices"] if m["name"] == "B")
    r = client.get(f"{API}/runs/{run['id']}/data?format=csv&matrix=B", headers=alice.headers)
    assert r.status_code == 200, r.text
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0] == ["B", "steering_wheel_angle"]
    assert [row[0] for row in rows[1:]] == b["rows"]
    assert [float(row[1]) for row in rows[1:]] == [v[0] for v in b["values"]]
    r = client.get(f"{API}/runs/{run['id']}/data?format=csv&matrix=Q", headers=alice.headers)
    assert r.status_code == 422 and "matrix" in r.text


def test_the_yaw_rate_gain_task_grades_every_spelling_of_its_unit(client, app, setup):
    """bicycle_yaw_rate_gain is in (rad/s)/rad (it was 1/s): the stored reference is the same number, and
    (rad/s)/rad, rad/s/rad, (deg/s)/deg, 1/s and (deg/s)/rad (times pi/180) all grade it; deg/s is a 422
    naming the wanted unit, costing no attempt."""
    from labs import get_lab

    aid, alice = setup
    task = get_lab(LAB_ID).task("bicycle_yaw_rate_gain")
    assert task.unit == "(rad/s)/rad"
    me = client.get(f"{API}/assignments/{aid}/me", headers=alice.headers).json()
    assert next(t for t in me["tasks"] if t["id"] == task.id)["unit"] == "(rad/s)/rad"
    from backend.db.tables import ParameterSetRow

    with app.state.sessionmaker() as db:
        row = db.query(ParameterSetRow).filter_by(assignment_id=aid, student_id=alice.id).one()
        ref, values = row.reference_answers[task.id], dict(row.values)
    # the stored reference is the model's number for the set, whatever the unit's text says
    assert ref == pytest.approx(get_lab(LAB_ID).reference_answers(values)[task.id], rel=1e-12)
    spellings = [f"{ref:.6g} (rad/s)/rad", f"{ref:.6g} rad/s/rad", f"{ref:.6g} (deg/s)/deg", f"{ref:.6g} 1/s",
                 f"{ref * 180 / math.pi:.6g} (deg/s)/rad", f"{ref:.6g}".replace(".", ",")]
    for n, raw in enumerate(spellings, 1):
        r = client.post(f"{API}/assignments/{aid}/submissions", headers=alice.headers, json={"answers": {task.id: raw}})
        assert r.status_code == 201, (raw, r.text)
        result = r.json()["results"][task.id]
        assert result["correct"] and result["unit"] == "(rad/s)/rad", (raw, result)
        assert r.json()["attempt"] == n
    r = client.post(f"{API}/assignments/{aid}/submissions", headers=alice.headers,
                    json={"answers": {task.id: f"{math.degrees(ref):.6g} deg/s"}})
    assert r.status_code == 422, r.text
    field = r.json()["error"]["fields"][0]
    assert field["field"] == f"answers.{task.id}" and "this task wants (rad/s)/rad" in field["message"], field
    me = client.get(f"{API}/assignments/{aid}/me", headers=alice.headers).json()
    assert me["attempts_used"] == len(spellings)  # the 422 cost no attempt
