"""The truck-braking lab through the HTTP API: a teacher's assignment, a student who weighs the truck on
the virtual axle scales, computes mass and CoG from the readings, submits a brake design and the
stopping distance of that design; hidden values never reach the student."""

from __future__ import annotations

import json
import math
import re

import pytest

from tests.conftest import enrol

API = "/api/v1"
LAB_ID = "truck-braking"
G = 9.81

# distinctive hidden values (within the lab's bounds and the EU axle limits), so a leak is detectable
HIDDEN = {"mass_unladen": 8230.0, "mass_laden": 17340.0, "cg_x_unladen": 1.737, "cg_x_laden": 2.513,
          "cg_height_unladen": 0.973, "cg_height_laden": 1.387}
VISIBLE = {"wheelbase": 4.6, "tyre_radius": 0.5}
FAILING_DESIGN = {"front_brake_gain": 11169.0, "rear_brake_gain": 11169.0, "valve": "none"}  # unladen rear locks first


@pytest.fixture
def setup(app, client, people):
    t, alice = people["teacher"], people["alice"]
    r = client.post(f"{API}/courses", headers=t.headers, json={"code": "VD2", "title": "Vehicle dynamics"})
    assert r.status_code == 201, r.text
    cid = r.json()["id"]
    enrol(app, cid, alice, "student")
    r = client.post(f"{API}/courses/{cid}/assignments", headers=t.headers,
                    json={"lab": LAB_ID, "title": "Truck brakes", "max_attempts": 10})
    assert r.status_code == 201, r.text
    aid = r.json()["id"]
    r = client.put(f"{API}/assignments/{aid}/parameters/{alice.id}", headers=t.headers,
                   json={"values": {**HIDDEN, **VISIBLE}})
    assert r.status_code == 200, r.text
    return aid, t, alice, r.json()


def numbers_in(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", text)]


def assert_no_hidden(text: str, where: str) -> None:
    found = numbers_in(text)
    for name, value in HIDDEN.items():
        assert not any(math.isclose(x, value, rel_tol=0, abs_tol=1e-9) for x in found), (where, name)


def without_own_answers(submission: dict) -> str:
    """The submission JSON without the student's own answers (which may equal a hidden value to the digit)."""
    results = {k: {f: v for f, v in res.items() if f not in ("submitted", "value")}
               for k, res in submission["results"].items()}
    return json.dumps({**submission, "results": results})


def run(client, person, aid, experiment, inputs):
    r = client.post(f"{API}/runs?wait=60", headers=person.headers,
                    json={"lab": LAB_ID, "experiment": experiment, "inputs": inputs, "assignment": aid})
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["status"] == "done", body
    assert_no_hidden(r.text, f"POST /runs {experiment}")
    assert not set(HIDDEN) & set(body["parameters"]), body["parameters"]
    return body


def me(client, person, aid):
    r = client.get(f"{API}/assignments/{aid}/me", headers=person.headers)
    assert r.status_code == 200, r.text
    return r


def submit(client, person, aid, answers):
    return client.post(f"{API}/assignments/{aid}/submissions", headers=person.headers, json={"answers": answers})


def test_student_weighs_the_truck_designs_brakes_and_is_graded(client, setup):
    aid, teacher, alice, stored = setup
    # --- what the student may see: visible parameters, tasks, the lab -- never the hidden values
    r = me(client, alice, aid)
    assert_no_hidden(r.text, "/me")
    mine = r.json()
    assert {p["name"]: p["value"] for p in mine["parameters"]}["wheelbase"] == 4.6
    assert not set(HIDDEN) & {p["name"] for p in mine["parameters"]}
    tasks = {t["id"]: t for t in mine["tasks"]}
    assert tasks["brake_design"]["kind"] == "design" and tasks["stopping_distance"]["kind"] == "design"
    assert "stopping_distance" in tasks["stopping_distance"]["design_schema"]["properties"]
    r = client.get(f"{API}/labs/{LAB_ID}", headers=alice.headers)
    assert r.status_code == 200
    assert_no_hidden(r.text, "/labs")
    specs = {p["name"]: p for p in r.json()["parameters"]}
    assert all(specs[n]["hidden"] and specs[n]["default"] is None and specs[n]["gen"] is None for n in HIDDEN)

    # --- axle scales: standstill and +-1.5 m/s^2, laden and unladen
    L = VISIBLE["wheelbase"]
    answers = {}
    for state in ("laden", "unladen"):
        readings = {}
        for acc in (0.0, 1.5, -1.5):
            body = run(client, alice, aid, "axle-scales", {"load_state": state, "acceleration": acc})
            m = body["metrics"]
            assert m["axle_load_front"]["unit"] == "N" and m["measured_acceleration"]["unit"] == "m/s^2"
            readings[acc] = (m["axle_load_front"]["value"], m["axle_load_rear"]["value"],
                             m["measured_acceleration"]["value"])
        W10, W20, _ = readings[0.0]
        mass = (W10 + W20) / G
        l1 = L * W20 / (W10 + W20)
        h = sum(L * (readings[a][1] - W20) / (mass * readings[a][2]) for a in (1.5, -1.5)) / 2
        answers.update({f"mass_{state}": f"{mass:.1f} kg", f"cg_x_{state}": f"{l1:.3f} m", f"cg_height_{state}": h})
    # student runs list shows the visible parameters only as well
    r = client.get(f"{API}/runs?assignment={aid}", headers=alice.headers)
    assert r.json()["total"] == 6
    assert_no_hidden(r.text, "GET /runs")

    # --- malformed design fields: 422 naming the field, no attempt used
    r = submit(client, alice, aid, {**answers, "brake_design": {"front_brake_gain": -5, "valve": "magic"}})
    assert r.status_code == 422, r.text
    fields = {f["field"] for f in r.json()["error"]["fields"]}
    assert fields == {"answers.brake_design.front_brake_gain", "answers.brake_design.valve"}
    assert "no attempt used" in r.json()["error"]["message"]
    r = submit(client, alice, aid, {"brake_design": {"front_brake_gain": 1e4, "wings": 2}})
    assert r.status_code == 422 and {f["field"] for f in r.json()["error"]["fields"]} == {"answers.brake_design.wings"}
    assert me(client, alice, aid).json()["attempts_used"] == 0

    # --- attempt 1: scale answers and a design without a valve (fails unladen)
    r = submit(client, alice, aid, {**answers, "brake_design": FAILING_DESIGN})
    assert r.status_code == 201, r.text
    s1 = r.json()
    assert_no_hidden(without_own_answers(s1), "submission 1")  # feedback never gives the reference away
    for task in answers:
        assert s1["results"][task]["correct"], (task, s1["results"][task])
    bad = s1["results"]["brake_design"]
    assert 0 < bad["score"] < 1 and not bad["correct"]
    checks = {c["name"]: c for c in bad["checks"]}
    assert set(checks) == {f"{s}: {c}" for s in ("laden", "unladen") for c in ("braking_rate", "lock_sequence", "type0")}
    assert not checks["unladen: braking_rate"]["passed"] and not checks["unladen: lock_sequence"]["passed"]
    assert "fails at z" in checks["unladen: braking_rate"]["detail"]
    assert bad["feedback"].endswith(f"({bad['score'] * 100:.0f} %)")

    # --- attempt 2: a design that passes (the teacher's example design for this truck)
    passing = stored["reference_answers"]["brake_design"]
    r = submit(client, alice, aid, {**answers, "brake_design": passing})
    assert r.status_code == 201, r.text
    good = r.json()["results"]["brake_design"]
    assert good["correct"] and good["score"] == pytest.approx(1.0) and all(c["passed"] for c in good["checks"])
    assert good["score"] > bad["score"] and r.json()["score"] > s1["score"]

    # --- stopping distance of the student's own design: run it, report it with the design
    body = run(client, alice, aid, "straight-braking", {**passing, "load_state": "laden", "initial_speed": 60.0,
                                                        "demand_kind": "step", "demand_pressure": passing["max_pressure"],
                                                        "initial_yaw_rate": 0.0})
    dist = body["metrics"]["stopping_distance"]["value"]
    r = submit(client, alice, aid, {"stopping_distance": {**passing, "stopping_distance": dist}})
    assert r.status_code == 201, r.text
    res = r.json()["results"]["stopping_distance"]
    assert res["correct"] and "R13 Type-0 limit" in res["checks"][0]["detail"]
    r = submit(client, alice, aid, {"stopping_distance": {**passing, "max_pressure": 4.0, "stopping_distance": dist}})
    assert not r.json()["results"]["stopping_distance"]["correct"]  # another design, another distance


def test_straight_braking_metrics_and_animation_signals(client, setup):
    aid, _, alice, _ = setup
    body = run(client, alice, aid, "straight-braking", {"load_state": "unladen", "initial_speed": 60.0,
                                                        "demand_pressure": 3.0, "initial_yaw_rate": 0.02})
    m = body["metrics"]
    for name, unit in (("stopping_distance", "m"), ("mfdd", "m/s^2"), ("first_locked_axle", "-"),
                       ("max_yaw_angle", "deg")):
        assert name in m and m[name]["unit"] == unit, name
    assert m["first_locked_axle"]["value"] == "rear"  # unladen, no valve
    assert m["stopping_distance"]["value"] > 0 and m["mfdd"]["value"] > 0 and m["max_yaw_angle"]["value"] > 1
    lab = client.get(f"{API}/labs/{LAB_ID}", headers=alice.headers).json()
    exp = next(e for e in lab["experiments"] if e["id"] == "straight-braking")
    anim = exp["animation"]
    assert anim["kind"] == "vehicle-topview"
    r = client.get(f"{API}/runs/{body['id']}/data", headers=alice.headers)
    assert r.status_code == 200, r.text
    data = r.json()
    ds = next(d for d in data["datasets"] if d["name"] == anim["dataset"])
    series = {s["name"]: s for s in ds["series"]}
    for role, name in anim["signals"].items():
        assert name in series, (role, name)
        assert len(series[name]["values"]) == len(ds["x"]["values"]) > 10
    assert set(series["locked_rear"]["values"]) <= {0.0, 1.0} and 1.0 in series["locked_rear"]["values"]
    assert_no_hidden(json.dumps(data["datasets"][0]["meta"]), "dataset meta")
