"""GET /labs and GET /labs/{lab}: everything a lab declares, hidden values kept from students."""

from __future__ import annotations

import json

import pytest
from pydantic import BaseModel, Field

import labs
from labs.base import (
    Animation,
    DesignGrade,
    Experiment,
    ExperimentInputs,
    Lab,
    MetricSpec,
    ParameterSet,
    Plot,
    Result,
    SignalSpec,
    Task,
    param,
)
from tests.conftest import Person, make_user

API = "/api/v1"


class SpringParams(ParameterSet):
    mass: float = param(1200.0, unit="kg", description="vehicle mass", gt=0, le=50_000, gen=(1000, 2000, 10),
                        symbol="m")
    stiffness: float = param(3.5e4, unit="N/m", description="spring stiffness", gt=0, gen=(2e4, 5e4, 1e3),
                             hidden=True)
    road: str = param("dry", unit="-", description="road surface", teacher_set=True)


class ShakeInputs(ExperimentInputs):
    duration: float = param(2.0, unit="s", description="simulated time", gt=0, le=60)
    amplitude: float = param(0.01, unit="m", description="road amplitude", ge=0, le=0.2)


class SpringDesign(BaseModel):
    stiffness: float = Field(gt=0, description="chosen stiffness [N/m]")


def shake(p, i, progress) -> Result:
    return Result()


SPRING = Lab(
    id="test-spring",
    title="Spring (test lab)",
    summary="a mass on a spring",
    version="3",
    parameters=SpringParams,
    experiments=[
        Experiment("shake", "Shake", "road excitation", ShakeInputs, shake,
                   signals=[SignalSpec("z", "m", "body travel")], metrics=[MetricSpec("peak", "m", "peak travel")],
                   plots=[Plot("travel", "Body travel", "time", ["z"], y2=["a"], log_y=True)],
                   animation=Animation("quarter-car", "time", {"body": "z"}, {"scale": 2.0})),
    ],
    tasks=[
        Task("frequency", "Natural frequency?", "Hz", rtol=0.02, reference=lambda p: 1.0),
        Task("design", "Choose a stiffness", kind="design", design_inputs=SpringDesign,
             grade_design=lambda p, d: DesignGrade(1.0, []), weight=2.0),
    ],
    diagram=[{"id": "m", "kind": "mass", "label": "body"}],
)


@pytest.fixture(autouse=True)
def spring_lab(monkeypatch, tmp_path):
    text = tmp_path / "spring.md"
    text.write_text("# Spring\n\n## Explore\nA mass $m$ on a spring.\n\n## Execute\nRun it.\n\n## Evaluate\n$$f = 1$$\n")
    monkeypatch.setattr(SPRING, "text_file", text)
    monkeypatch.setitem(labs.registry(), SPRING.id, SPRING)
    return SPRING


def signed_in(app, role: str) -> Person:
    from backend.db.tables import User
    from backend.security import issue_token

    person = make_user(app, role)
    with app.state.sessionmaker() as db:
        person.token, _, _ = issue_token(db, db.get(User, person.id), "bearer", 1.0)
        db.commit()
    return person


@pytest.fixture
def student(app, client) -> Person:
    return signed_in(app, "student")


@pytest.fixture
def teacher(app, client) -> Person:
    return signed_in(app, "teacher")


def test_labs_list(client, student):
    r = client.get(f"{API}/labs", headers=student.headers)
    assert r.status_code == 200
    by_id = {lab["id"]: lab for lab in r.json()}
    assert by_id[SPRING.id] == {"id": SPRING.id, "title": "Spring (test lab)", "summary": "a mass on a spring",
                                "version": "3", "experiments": ["shake"], "tasks": 2}
    assert set(by_id) == set(labs.registry())


def test_lab_detail_for_a_teacher_has_everything(client, teacher):
    r = client.get(f"{API}/labs/{SPRING.id}", headers=teacher.headers)
    assert r.status_code == 200, r.text
    lab = r.json()
    assert {k: lab[k] for k in ("id", "title", "summary", "version")} == {
        "id": SPRING.id, "title": "Spring (test lab)", "summary": "a mass on a spring", "version": "3"}
    params = {p["name"]: p for p in lab["parameters"]}
    assert list(params) == ["mass", "stiffness", "road"]
    assert params["mass"] == {
        "name": "mass", "description": "vehicle mass", "unit": "kg", "symbol": "m", "type": "number", "enum": None,
        "default": 1200.0, "minimum": None, "maximum": 50000.0, "exclusive_minimum": 0.0, "exclusive_maximum": None,
        "gen": {"low": 1000.0, "high": 2000.0, "step": 10.0}, "hidden": False, "teacher_set": False}
    assert params["stiffness"]["hidden"] is True and params["stiffness"]["default"] == 3.5e4
    assert params["stiffness"]["gen"] == {"low": 2e4, "high": 5e4, "step": 1e3}
    assert params["road"]["teacher_set"] is True and params["road"]["type"] == "string"
    assert lab["parameters_schema"]["properties"]["stiffness"]["default"] == 3.5e4
    assert lab["parameters_schema"]["additionalProperties"] is False

    (exp,) = lab["experiments"]
    assert exp["id"] == "shake" and exp["title"] == "Shake" and exp["description"] == "road excitation"
    assert [i["name"] for i in exp["inputs"]] == ["duration", "amplitude"]
    assert exp["inputs"][0]["unit"] == "s" and exp["inputs"][0]["maximum"] == 60
    assert set(exp["inputs_schema"]["properties"]) == {"duration", "amplitude"}
    assert exp["signals"] == [{"name": "z", "unit": "m", "label": "body travel"}]
    assert exp["metrics"] == [{"name": "peak", "unit": "m", "label": "peak travel"}]
    assert exp["plots"] == [{"id": "travel", "title": "Body travel", "dataset": "time", "x": None, "y": ["z"],
                             "y2": ["a"], "log_x": False, "log_y": True, "mode": "lines", "labels": {}}]
    assert exp["animation"] == {"kind": "quarter-car", "dataset": "time", "signals": {"body": "z"},
                                "options": {"scale": 2.0}}

    tasks = {t["id"]: t for t in lab["tasks"]}
    assert tasks["frequency"] == {"id": "frequency", "prompt": "Natural frequency?", "unit": "Hz", "rtol": 0.02,
                                  "atol": 0.0, "kind": "numeric", "design_schema": None, "weight": 1.0, "hint": ""}
    assert tasks["design"]["kind"] == "design" and tasks["design"]["weight"] == 2.0
    assert tasks["design"]["design_schema"]["properties"]["stiffness"]["exclusiveMinimum"] == 0
    assert set(lab["texts"]) >= {"explore", "execute", "evaluate"}
    assert "$m$" in lab["texts"]["explore"] and "$$f = 1$$" in lab["texts"]["evaluate"]
    assert lab["diagram"] == [{"id": "m", "kind": "mass", "label": "body"}]


def test_students_never_get_default_or_gen_of_hidden_parameters(client, student):
    r = client.get(f"{API}/labs/{SPRING.id}", headers=student.headers)
    assert r.status_code == 200
    lab = r.json()
    params = {p["name"]: p for p in lab["parameters"]}
    assert params["stiffness"]["hidden"] is True
    assert params["stiffness"]["default"] is None and params["stiffness"]["gen"] is None
    assert params["stiffness"]["unit"] == "N/m"  # the rest of the spec stays
    assert params["mass"]["default"] == 1200.0 and params["mass"]["gen"] is not None  # visible ones keep theirs
    schema = lab["parameters_schema"]["properties"]["stiffness"]
    assert "default" not in schema and "gen" not in schema
    text = json.dumps(lab)
    assert "35000" not in text and "20000" not in text and "50000.0" not in text.replace('"maximum": 50000.0', "")


def test_unknown_lab_is_404_naming_the_valid_ones(client, student):
    r = client.get(f"{API}/labs/no-such-lab", headers=student.headers)
    assert r.status_code == 404
    assert r.json()["error"]["code"] == "not_found" and SPRING.id in r.json()["error"]["message"]


def test_labs_need_a_login(client):
    assert client.get(f"{API}/labs").status_code == 401
    assert client.get(f"{API}/labs/{SPRING.id}").status_code == 401


@pytest.mark.parametrize("role", ["student", "teacher"])
def test_every_registered_lab_serialises(app, client, role):
    person = signed_in(app, role)
    for lab_id in labs.registry():
        r = client.get(f"{API}/labs/{lab_id}", headers=person.headers)
        assert r.status_code == 200, (lab_id, r.text)
        assert r.json()["experiments"], lab_id


def test_openapi_documents_labs_and_runs(client):
    spec = client.get("/openapi.json").json()
    paths = spec["paths"]
    for path in ("/api/v1/labs", "/api/v1/labs/{lab_id}", "/api/v1/runs", "/api/v1/runs/{run_id}",
                 "/api/v1/runs/{run_id}/data"):
        assert path in paths, path
    post = paths["/api/v1/runs"]["post"]
    assert {"201", "202", "404", "422"} <= set(post["responses"])
    assert "RunCreate" in json.dumps(post["requestBody"])
    schemas = spec["components"]["schemas"]
    assert {"LabDetail", "ParamSpec", "RunOut", "RunData", "RunPage", "ErrorResponse"} <= set(schemas)
