"""Model documents through the API (issue 23): palette, schema, validation 422s naming the place, saved
models per student and assignment, runs of the driveline builder and model answers."""

from __future__ import annotations

import copy
import math

import pytest

from labs.driveline_builder import baseline_document
from tests.conftest import enrol
from tests.labs.test_model_answers import own_startup_model
from tests.models.test_model_document import MALFORMED

API = "/api/v1"


@pytest.fixture
def clutch(app, client, people):
    r = client.post(f"{API}/courses", headers=people["teacher"].headers, json={"code": "MD1", "title": "models"})
    cid = r.json()["id"]
    enrol(app, cid, people["alice"], "student")
    enrol(app, cid, people["bob"], "student")
    r = client.post(f"{API}/courses/{cid}/assignments", headers=people["teacher"].headers,
                    json={"lab": "clutch-start", "title": "Build it"})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def test_palette_and_schema(client, people):
    h = people["alice"].headers
    palette = client.get(f"{API}/model-documents/components", headers=h).json()
    assert {e["type"] for e in palette} >= {"Inertia", "Clutch", "ElastoBacklash", "Brake", "TorqueSensor"}
    assert all(e["equations"] and e["flanges"] for e in palette)
    schema = client.get(f"{API}/model-documents/schema", headers=h).json()
    assert schema["properties"]["schema"]["const"] == "vdlab.rotational-model"


def test_validate_with_my_parameters(client, people, clutch):
    r = client.post(f"{API}/model-documents/validate", headers=people["alice"].headers,
                    json={"document": baseline_document(), "assignment": clutch})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["ok"] and "clutch_torque" in body["parameters_used"]
    assert {"name": "engine.w", "unit": "rad/s"} in body["outputs"] and body["points"] == 3001


# JSON cannot carry NaN or infinity (the client refuses to send them): those rows are sent as the
# JSON text Python writes, NaN / Infinity, which the server's parser reads
def _send(client, method, url, headers, document):
    import json
    return client.request(method, url, headers={**headers, "Content-Type": "application/json"},
                          content=json.dumps({"document": document}, allow_nan=True))


@pytest.mark.parametrize("case", list(MALFORMED), ids=list(MALFORMED))
def test_malformed_documents_are_422s_naming_the_place_and_store_nothing(client, people, clutch, case):
    document, loc, words = MALFORMED[case]
    h = people["alice"].headers
    for method, url in (("POST", f"{API}/model-documents/validate"), ("PUT", f"{API}/assignments/{clutch}/model")):
        r = _send(client, method, url, h, document)
        assert r.status_code == 422, (case, r.status_code, r.text[:300])
        fields = r.json()["error"]["fields"]
        field = ".".join(map(str, ["document", *loc]))
        # (a document that is no object at all is refused by the body's own model: its message is pydantic's)
        assert any(f["field"] == field and (words in f["message"] or "loc" not in f) for f in fields), fields
        assert all(f.get("loc", ["document"])[0] == "document" for f in fields)
    assert client.get(f"{API}/assignments/{clutch}/model", headers=h).json()["document"] is None


def test_saved_models_per_student_and_the_teachers_models(client, people, clutch):
    alice, bob, teacher = people["alice"].headers, people["bob"].headers, people["teacher"].headers
    start = baseline_document()
    r = client.put(f"{API}/assignments/{clutch}/starting-model", headers=teacher, json={"document": start})
    assert r.status_code == 200 and r.json()["source"] == "saved"
    mine = client.get(f"{API}/assignments/{clutch}/model", headers=alice).json()
    assert mine["source"] == "starting" and mine["document"] == start
    extended = copy.deepcopy(start)
    extended["components"][1]["layout"] = {"x": 120, "y": 80}  # the editor's layout is kept
    r = client.put(f"{API}/assignments/{clutch}/model", headers=alice, json={"document": extended})
    assert r.status_code == 200, r.text
    assert client.get(f"{API}/assignments/{clutch}/model", headers=alice).json()["document"] == extended
    assert client.get(f"{API}/assignments/{clutch}/model", headers=bob).json()["source"] == "starting"
    r = client.get(f"{API}/assignments/{clutch}/models/{people['alice'].id}", headers=teacher)
    assert r.json()["document"] == extended and r.json()["updated_by"] == people["alice"].id
    assert client.get(f"{API}/assignments/{clutch}/models/{people['alice'].id}", headers=bob).status_code == 403
    assert client.get(f"{API}/assignments/{clutch}/reference-model", headers=alice).status_code == 403
    assert client.put(f"{API}/assignments/{clutch}/starting-model", headers=alice,
                      json={"document": start}).status_code == 403


def test_a_run_of_my_model_with_my_parameters(client, people, clutch):
    alice = people["alice"]
    me = client.get(f"{API}/assignments/{clutch}/me", headers=alice.headers).json()
    values = {p["name"]: p["value"] for p in me["parameters"]}
    r = client.post(f"{API}/runs?wait=60", headers=alice.headers,
                    json={"lab": "driveline-builder", "experiment": "simulate", "assignment": clutch,
                          "inputs": {"model": baseline_document()}})
    assert r.status_code == 201, r.text
    run = r.json()
    assert run["status"] == "done", run
    data = client.get(f"{API}/runs/{run['id']}/data", headers=alice.headers).json()
    ds = data["datasets"][0]
    names = [s["name"] for s in ds["series"]]
    assert names[:2] == ["engine.w", "vehicle.w"]
    assert ds["series"][0]["values"][0] == pytest.approx(values["engine_speed_initial"])
    # the same model drawn elsewhere is the same run (the cache ignores the layout)
    moved = baseline_document()
    moved["components"][0]["layout"] = {"x": 1, "y": 2}
    r2 = client.post(f"{API}/runs?wait=60", headers=alice.headers,
                     json={"lab": "driveline-builder", "experiment": "simulate", "assignment": clutch,
                           "inputs": {"model": moved}})
    assert r2.status_code == 201 and r2.json().get("cached") in (True, None)
    # a broken model is a 422 before anything runs
    bad = baseline_document()
    bad["connections"] = bad["connections"][:2]
    r = client.post(f"{API}/runs", headers=alice.headers,
                    json={"lab": "driveline-builder", "experiment": "simulate", "inputs": {"model": bad}})
    assert r.status_code == 422 and "clutch.flange_b is open" in r.text


def test_a_model_answer_is_graded_with_feedback(client, people, clutch):
    alice = people["alice"]
    client.get(f"{API}/assignments/{clutch}/me", headers=alice.headers)
    ramp = next(p["value"] for p in client.get(f"{API}/assignments/{clutch}/me", headers=alice.headers).json()["parameters"]
                if p["name"] == "assigned_ramp_time")

    class P:  # what own_startup_model reads
        assigned_ramp_time = ramp

    right = own_startup_model(P)
    r = client.post(f"{API}/assignments/{clutch}/submissions", headers=alice.headers,
                    json={"answers": {"startup_model": right}})
    assert r.status_code == 201, r.text
    result = r.json()["results"]["startup_model"]
    assert result["correct"] and result["score"] == 1.0, result
    no_lash = copy.deepcopy(right)
    no_lash["components"][1] = {"name": "lash", "type": "SpringDamper", "parameters": {"c": "$shaft_stiffness"}}
    r = client.post(f"{API}/assignments/{clutch}/submissions", headers=alice.headers,
                    json={"answers": {"startup_model": no_lash}})
    result = r.json()["results"]["startup_model"]
    assert not result["correct"] and "shunt" in result["feedback"]
    assert any("ElastoBacklash" in c["detail"] for c in result["checks"])
    # a broken document: 422 naming the place inside the answer, no attempt used
    broken = copy.deepcopy(right)
    broken["components"][0]["parameters"]["J"] = math.nan
    r = _send_answers(client, clutch, alice.headers, {"startup_model": broken})
    assert r.status_code == 422
    assert {"answers", "startup_model", "components", 0, "parameters", "J"} <= set(r.json()["error"]["fields"][0]["loc"])


def _send_answers(client, aid, headers, answers):
    import json
    return client.post(f"{API}/assignments/{aid}/submissions", headers={**headers, "Content-Type": "application/json"},
                       content=json.dumps({"answers": answers}, allow_nan=True))


def test_modelica_out_and_back(client, people, clutch):
    h = people["alice"].headers
    r = client.post(f"{API}/model-documents/modelica", headers=h, json={"document": baseline_document(), "assignment": clutch})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/x-modelica")
    assert "Modelica.Mechanics.Rotational.Components.Clutch clutch(" in r.text
    assert 'filename="VehicleStartBaseline.mo"' in r.headers["content-disposition"]
    back = client.post(f"{API}/model-documents/from-modelica", headers=h, json={"source": r.text})
    assert back.status_code == 200 and back.json()["components"][2]["parameters"]["fn_max"] == "$clutch_torque"
    bad = client.post(f"{API}/model-documents/from-modelica", headers=h, json={"source": "model X\n  Real x;\nend X;"})
    assert bad.status_code == 422 and bad.json()["error"]["fields"][0]["loc"] == ["source", "line 2"]


def test_the_demo_clutch_assignment_starts_from_the_baseline(app):
    from backend.demo import seed_demo
    from backend.model_documents import saved

    with app.state.sessionmaker() as db:
        report = seed_demo(db, "demo-secret")
        db.commit()
        clutch = next(a for a, _ in report.assignments if a.lab_id == "clutch-start")
        assert saved(db, clutch.id, "starting").document == baseline_document()
