"""Wording a student reads from the API: run limits said before a run (beside the duration field),
a refused sweep that says its total in the student's terms (never a server setting's name), and
notes for teachers (where the R13 numbers come from) that only staff get."""

from __future__ import annotations

API = "/api/v1"


def test_lab_detail_carries_the_run_limits(app, client, people):
    r = client.get(f"{API}/labs/clutch-start", headers=people["alice"].headers)
    assert r.status_code == 200, r.text
    assert r.json()["limits"] == {"max_sim_duration_s": app.state.settings.max_sim_duration_s,
                                  "max_sweep_values": app.state.settings.max_sweep_values}
    assert {e["id"]: e["max_sim_duration_s"] for e in r.json()["experiments"]} == {
        "vehicle-start": app.state.settings.max_sim_duration_s, "sweep": app.state.settings.max_sim_duration_s}


def test_a_too_long_sweep_is_refused_in_the_students_terms(app, client, people):
    limit = app.state.settings.max_sim_duration_s
    duration = 60.0
    values = [0.0, 0.5, 1.0]  # 3 x 60 s, over the limit (120 s by default)
    assert duration * len(values) > limit >= duration
    body = {"lab": "clutch-start", "experiment": "sweep",
            "inputs": {"variable": "clutch_ramp_time", "values": values, "duration": duration}}
    r = client.post(f"{API}/runs?wait=0", json=body, headers=people["alice"].headers)
    assert r.status_code == 422, r.text
    fields = r.json()["error"]["fields"]
    assert fields and fields[0]["field"] == "inputs.duration"
    message = fields[0]["message"]
    assert "VDLAB_" not in r.text
    assert "in total" in message and f"{limit:g} s" in message and f"{duration * len(values):g} s" in message


def test_r13_notice_is_for_teachers_only(client, people):
    student = client.get(f"{API}/labs/truck-braking", headers=people["alice"].headers).json()["texts"]
    teacher = client.get(f"{API}/labs/truck-braking", headers=people["teacher"].headers).json()["texts"]
    assert "teachers" not in student
    assert "Not confirmed from the official R13 text" in teacher["teachers"]
    assert not any("models/" in text or "tests/" in text for text in student.values())


def test_brake_design_results_carry_no_notice_for_teachers():
    import labs

    res = labs.registry()["truck-braking"].run("brake-design", {}, {})
    assert not any("confirmed" in m or "models/" in m for m in res.messages), res.messages


def test_each_experiment_says_its_own_simulated_time_limit(app, client, people):
    import labs

    setting = app.state.settings.max_sim_duration_s
    for lab_id, lab in labs.registry().items():
        r = client.get(f"{API}/labs/{lab_id}", headers=people["alice"].headers)
        assert r.status_code == 200, r.text
        got = {e["id"]: e["max_sim_duration_s"] for e in r.json()["experiments"]}
        assert got == {e.id: max(setting, getattr(e, "max_duration", None) or 0.0) for e in lab.experiments}
