"""Hidden parameters cannot be probed through POST /runs (issue 11.1).

With an assignment, the answer to a sent parameter must not depend on a hidden value: a hidden key
is refused the same way whatever its value, and no bound or cross-field rule is evaluated with a
sent value next to a hidden one. A sandbox run never reports a cache hit on an assignment run.
"""

from __future__ import annotations

import pytest

from tests.conftest import enrol

API = "/api/v1"
LAB_ID = "truck-braking"
HIDDEN = {"mass_unladen": 8230.0, "mass_laden": 17340.0, "cg_x_unladen": 1.737, "cg_x_laden": 2.513,
          "cg_height_unladen": 0.973, "cg_height_laden": 1.387}
VISIBLE = {"wheelbase": 4.6, "tyre_radius": 0.5}


@pytest.fixture
def setup(app, client, people):
    t, alice = people["teacher"], people["alice"]
    r = client.post(f"{API}/courses", headers=t.headers, json={"code": "VD9", "title": "Vehicle dynamics"})
    cid = r.json()["id"]
    enrol(app, cid, alice, "student")
    r = client.post(f"{API}/courses/{cid}/assignments", headers=t.headers, json={"lab": LAB_ID, "title": "Truck"})
    aid = r.json()["id"]
    r = client.put(f"{API}/assignments/{aid}/parameters/{alice.id}", headers=t.headers,
                   json={"values": {**HIDDEN, **VISIBLE}})
    assert r.status_code == 200, r.text
    return aid, alice


def _post(client, person, aid, parameters, inputs=None, experiment="axle-scales"):
    r = client.post(f"{API}/runs", headers=person.headers,
                    json={"lab": LAB_ID, "experiment": experiment, "assignment": aid, "parameters": parameters,
                          "inputs": inputs or {}})
    return r.status_code, r.json()


@pytest.mark.parametrize("name", sorted(HIDDEN))
def test_a_hidden_key_is_refused_alike_whatever_its_value(client, setup, name):
    aid, alice = setup
    bad_inputs = {"acceleration": 99.0}  # invalid: before the fix the right value answered 422, a wrong one 403
    right = _post(client, alice, aid, {name: HIDDEN[name]}, bad_inputs)
    wrong = _post(client, alice, aid, {name: HIDDEN[name] * 1.01}, bad_inputs)
    assert right == wrong
    assert right[0] == 403 and right[1]["error"]["code"] == "locked"
    assert str(HIDDEN[name]) not in str(right[1])


def test_no_cross_field_rule_answers_with_a_hidden_value(client, setup):
    aid, alice = setup
    # mass_unladen above / below the hidden mass_laden; before the fix only the first said
    # "mass_laden must be greater than mass_unladen" (bisection found it to 1 kg in 14 requests)
    above = _post(client, alice, aid, {"mass_unladen": HIDDEN["mass_laden"] + 1})
    below = _post(client, alice, aid, {"mass_unladen": HIDDEN["mass_laden"] - 1})
    assert above == below and above[0] == 403
    # a visible parameter in a rule with a hidden one: cg_x_laden < wheelbase
    short = _post(client, alice, aid, {"wheelbase": HIDDEN["cg_x_laden"] - 0.01})
    long = _post(client, alice, aid, {"wheelbase": HIDDEN["cg_x_laden"] + 0.01})
    assert short[0] == long[0] == 403
    assert short[1]["error"]["fields"][0]["field"] == long[1]["error"]["fields"][0]["field"] == "parameters.wheelbase"
    assert "cg_x" not in str(short[1]) and "cg_x" not in str(long[1])


def test_the_stored_visible_value_is_accepted_and_unknown_keys_are_422(client, setup):
    aid, alice = setup
    ok = client.post(f"{API}/runs?wait=60", headers=alice.headers,
                     json={"lab": LAB_ID, "experiment": "axle-scales", "assignment": aid,
                           "parameters": {"wheelbase": 4.6, "tyre_radius": "0.5"}})
    assert ok.status_code == 201, ok.text
    status, body = _post(client, alice, aid, {"no_such": 1})
    assert status == 422 and body["error"]["fields"][0]["field"] == "parameters.no_such"


def test_a_sandbox_run_with_the_hidden_values_is_not_a_cache_hit(client, setup):
    aid, alice = setup
    first = client.post(f"{API}/runs?wait=60", headers=alice.headers,
                        json={"lab": LAB_ID, "experiment": "axle-scales", "assignment": aid})
    assert first.status_code == 201 and first.json()["status"] == "done", first.text
    with client.app.state.sessionmaker() as db:
        from backend.db.tables import Run

        full = db.get(Run, first.json()["id"]).parameters
    guess = client.post(f"{API}/runs?wait=60", headers=alice.headers,
                        json={"lab": LAB_ID, "experiment": "axle-scales", "parameters": full})
    assert guess.status_code == 201, guess.text
    assert guess.json()["cached"] is False  # a hit would confirm the guess
    again = client.post(f"{API}/runs?wait=60", headers=alice.headers,
                        json={"lab": LAB_ID, "experiment": "axle-scales", "parameters": full})
    assert again.json()["cached"] is True  # sandbox runs still share the cache among themselves


# --------------------------------------------------------------------------------------------
# signals: hidden quantities reach a student only through the measurements meant for them
# --------------------------------------------------------------------------------------------

G = 9.81


def _data(client, person, run_id):
    r = client.get(f"{API}/runs/{run_id}/data", headers=person.headers)
    assert r.status_code == 200, r.text
    return {s["name"]: s["values"] for s in r.json()["datasets"][0]["series"]}


def _exact_static_loads(state: str) -> tuple[float, float]:
    m, l1, L = HIDDEN[f"mass_{state}"], HIDDEN[f"cg_x_{state}"], VISIBLE["wheelbase"]
    return m * G * (L - l1) / L, m * G * l1 / L


@pytest.mark.parametrize("experiment, inputs, names", [
    ("straight-braking", {"load_state": "laden", "duration": 3.0}, ("load_front", "load_rear")),
    ("axle-scales", {"load_state": "laden"}, ("axle_load_front", "axle_load_rear")),
])
def test_load_signals_carry_the_scale_error(client, setup, experiment, inputs, names):
    """Before the fix load_front/load_rear at t = 0 gave (W1 + W2)/g = the hidden mass and L W2/(W1 + W2) =
    the hidden CoG position to the last digit, bypassing the scale's 10 kg resolution and 5 kg noise."""
    aid, alice = setup
    r = client.post(f"{API}/runs?wait=60", headers=alice.headers,
                    json={"lab": LAB_ID, "experiment": experiment, "assignment": aid, "inputs": inputs})
    assert r.status_code == 201 and r.json()["status"] == "done", r.text
    series = _data(client, alice, r.json()["id"])
    w1, w2 = series[names[0]][0], series[names[1]][0]
    exact1, exact2 = _exact_static_loads("laden")
    resolution = 10.0  # kg, the lab default the teacher left
    for w, exact in ((w1, exact1), (w2, exact2)):
        kg = w / G
        assert abs(kg / resolution - round(kg / resolution)) < 1e-6, kg  # on the scale's grid
        assert abs(kg - exact / G) < 5 * 5.0 + resolution  # within the noise the teacher set
    mass = (w1 + w2) / G
    cg_x = VISIBLE["wheelbase"] * w2 / (w1 + w2)
    assert abs(mass - HIDDEN["mass_laden"]) > 1e-3 or abs(cg_x - HIDDEN["cg_x_laden"]) > 1e-6
    assert abs(mass - HIDDEN["mass_laden"]) < 60  # still a measurement of the truck


def test_braking_forces_do_not_give_the_mass_exactly(client, setup):
    """Before the fix (force_front + force_rear)/deceleration gave the hidden laden mass to 1e-4 kg."""
    aid, alice = setup
    r = client.post(f"{API}/runs?wait=60", headers=alice.headers,
                    json={"lab": LAB_ID, "experiment": "straight-braking", "assignment": aid,
                          "inputs": {"load_state": "laden", "duration": 3.0}})
    assert r.status_code == 201 and r.json()["status"] == "done", r.text
    s = _data(client, alice, r.json()["id"])
    masses = [(f1 + f2) / a for f1, f2, a in zip(s["force_front"], s["force_rear"], s["deceleration"])
              if a is not None and a > 2.0]
    assert masses
    assert all(abs(m - HIDDEN["mass_laden"]) > 1e-3 for m in masses[:20])
    assert all(abs(m - HIDDEN["mass_laden"]) < 0.02 * HIDDEN["mass_laden"] for m in masses[:20])  # still physics


# --------------------------------------------------------------------------------------------
# brake-design: the check computes with the student's estimates, never with the hidden truck
# --------------------------------------------------------------------------------------------

# a student's measured truck (near the hidden one, but not equal to it)
ESTIMATES = {"mass_unladen_estimate": 8200.0, "mass_laden_estimate": 17400.0, "cg_x_unladen_estimate": 1.75,
             "cg_x_laden_estimate": 2.50, "cg_height_unladen_estimate": 0.95, "cg_height_laden_estimate": 1.40}
DESIGN = {"front_brake_gain": 11169.0, "rear_brake_gain": 11169.0, "threshold_pressure": 0.3, "max_pressure": 7.0,
          "valve": "proportional", "rear_ratio_unladen": 0.5, "rear_ratio_laden": 0.9}


def _brake_design(client, person, aid, inputs):
    r = client.post(f"{API}/runs?wait=60", headers=person.headers,
                    json={"lab": LAB_ID, "experiment": "brake-design", "assignment": aid, "inputs": inputs})
    assert r.status_code == 201 and r.json()["status"] == "done", r.text
    data = client.get(f"{API}/runs/{r.json()['id']}/data", headers=person.headers)
    assert data.status_code == 200, data.text
    body = r.json()
    return ({k: m["value"] for k, m in body["metrics"].items()},
            {d["name"]: {s["name"]: s["values"] for s in [d["x"], *d["series"]]} for d in data.json()["datasets"]},
            data.json().get("tables"))


def test_brake_design_output_does_not_depend_on_the_hidden_truck(client, setup, people):
    """Before the fix the check used the true truck: m = (gain_f + gain_r)(p_full - p_0)/(z g) from
    laden_z_full_pressure gave the hidden laden mass to 1e-12. Now: another hidden truck, the same
    estimates, the same output; and the formula gives back the estimate."""
    aid, alice = setup
    first = _brake_design(client, alice, aid, {**DESIGN, **ESTIMATES})
    other = {"mass_unladen": 7500.0, "mass_laden": 16500.0, "cg_x_unladen": 1.6, "cg_x_laden": 2.3,
             "cg_height_unladen": 1.02, "cg_height_laden": 1.22}
    r = client.put(f"{API}/assignments/{aid}/parameters/{alice.id}", headers=people["teacher"].headers,
                   json={"values": {**other, **VISIBLE}})
    assert r.status_code == 200, r.text
    second = _brake_design(client, alice, aid, {**DESIGN, **ESTIMATES})
    assert first == second
    # force balance at full pressure (the curve's last point): m z g = gain_f (p_f - p_0) + gain_r (p_r - p_0)
    metrics, curves, _ = first
    z = metrics["laden_z_full_pressure"]
    laden = curves["adhesion_laden"]
    assert laden["z"][-1] == pytest.approx(z, rel=1e-12)
    p0 = DESIGN["threshold_pressure"]
    force = (DESIGN["front_brake_gain"] * (laden["pressure_front"][-1] - p0)
             + DESIGN["rear_brake_gain"] * (laden["pressure_rear"][-1] - p0))
    assert force / (z * G) == pytest.approx(ESTIMATES["mass_laden_estimate"], rel=1e-9)


def test_a_missing_estimate_is_a_422_naming_it_and_what_to_measure(client, setup):
    aid, alice = setup
    partial = {k: v for k, v in ESTIMATES.items() if k != "cg_height_laden_estimate"}
    status, body = _post(client, alice, aid, {}, {**DESIGN, **partial}, experiment="brake-design")
    assert status == 422, body
    fields = body["error"]["fields"]
    assert [f["field"] for f in fields] == ["inputs.cg_height_laden_estimate"]
    assert "hidden" in fields[0]["message"] and "axle scales" in fields[0]["message"]
    assert str(HIDDEN["cg_height_laden"]) not in str(body)
    status, body = _post(client, alice, aid, {}, DESIGN, experiment="brake-design")
    assert status == 422 and {f["field"] for f in body["error"]["fields"]} == {f"inputs.{n}" for n in ESTIMATES}


def test_inconsistent_estimates_are_a_422_naming_the_inputs(client, setup):
    aid, alice = setup
    swapped = {**ESTIMATES, "mass_unladen_estimate": 17400.0, "mass_laden_estimate": 8200.0}
    status, body = _post(client, alice, aid, {}, {**DESIGN, **swapped}, experiment="brake-design")
    assert status == 422, body
    assert body["error"]["fields"][0]["field"] == "inputs"
    assert "mass_laden must be greater than mass_unladen" in body["error"]["message"]


def test_a_teacher_in_the_assignment_gets_the_true_truck_by_default(client, setup, people):
    """Nothing is hidden from a teacher: omitted estimates are the parameters' values (here the lab
    defaults, as the teacher sends no parameters), so the check is that of the true truck."""
    aid, _ = setup
    from labs.truck_braking import LAB

    teacher = people["teacher"]
    metrics, _, _ = _brake_design(client, teacher, aid, DESIGN)
    direct = LAB.run("brake-design", LAB.default_parameters(), DESIGN)
    assert metrics["laden_z_full_pressure"] == pytest.approx(direct.metric("laden_z_full_pressure"), rel=1e-12)
    assert metrics["all_pass"] == direct.metric("all_pass")


def test_a_sandbox_run_needs_no_estimates_and_echoes_no_hidden_default(client, people):
    """Sandbox: nothing is hidden from the student's own parameters, the check is that of those parameters
    (as before the estimates existed); an omitted estimate is not filled into the run's inputs, which the
    student sees (it would be a lab default of a hidden parameter)."""
    from labs.truck_braking import LAB

    alice = people["alice"]
    r = client.post(f"{API}/runs?wait=60", headers=alice.headers,
                    json={"lab": LAB_ID, "experiment": "brake-design", "inputs": DESIGN})
    assert r.status_code == 201 and r.json()["status"] == "done", r.text
    body = r.json()
    assert all(body["inputs"][name] is None for name in ESTIMATES)
    direct = LAB.run("brake-design", LAB.default_parameters(), DESIGN)
    for name, metric in direct.metrics.items():
        assert body["metrics"][name]["value"] == (pytest.approx(metric.value, rel=1e-12)
                                                  if isinstance(metric.value, float) else metric.value), name
