"""The teacher's class analytics (issue 13, item 5), on the small FAKE_LAB with hand-made answers.

Expected numbers are worked out here from the lab's formula (brake force = m mu g) and the answers
the test sends, not taken from the code under test.
"""

from __future__ import annotations

import csv
import io
import math

import pytest
from fastapi.testclient import TestClient

from backend import analytics
from tests.api.test_grading import FAKE_LAB, G, fake_lab  # noqa: F401 (fixture)
from tests.conftest import enrol, login, make_user

API = "/api/v1"


@pytest.fixture
def client(app):
    return TestClient(app)  # no run workers needed


SETS = {  # student -> (mass, friction); speed is the same for everyone
    "alice": (1000.0, 0.5),
    "bob": (1500.0, 0.6),
    "carol": (2000.0, 0.8),
}


def force(student: str) -> float:
    m, mu = SETS[student]
    return m * mu * G


@pytest.fixture
def graded_class(app, client, people, fake_lab):  # noqa: F811
    teacher = people["teacher"]
    r = client.post(f"{API}/courses", headers=teacher.headers, json={"code": "AN1", "title": "Analytics"})
    cid = r.json()["id"]
    students = {"alice": people["alice"], "bob": people["bob"], "carol": login(client, make_user(app, "student", "carol"))}
    for p in students.values():
        enrol(app, cid, p, "student")
    r = client.post(f"{API}/courses/{cid}/assignments", headers=teacher.headers,
                    json={"lab": FAKE_LAB.id, "title": "Brakes"})
    aid = r.json()["id"]
    for name, (m, mu) in SETS.items():
        r = client.put(f"{API}/assignments/{aid}/parameters/{students[name].id}", headers=teacher.headers,
                       json={"values": {"mass": m, "friction": mu, "speed": 20.0}})
        assert r.status_code == 200, r.text

    def submit(who, answers):
        r = client.post(f"{API}/assignments/{aid}/submissions", headers=students[who].headers, json={"answers": answers})
        assert r.status_code == 201, r.text

    # alice: the sign wrong, then right; her design's margin too small
    submit("alice", {"brake_force": f"{-force('alice')!r}", "design": {"gain": 10.0, "margin": 0.1}})
    submit("alice", {"brake_force": f"{force('alice')!r} N"})
    # bob: in kN without saying so (a factor 1000 too small); his gain is far off
    submit("bob", {"brake_force": f"{force('bob') / 1000!r}", "design": {"gain": 1.0, "margin": 1.0}})
    # carol: right at once; margin too small
    submit("carol", {"brake_force": f"{force('carol')!r}", "design": {"gain": 20.0, "margin": 0.2}})
    # the teacher's own preview submission is not part of the class
    r = client.post(f"{API}/assignments/{aid}/submissions", headers=teacher.headers,
                    json={"answers": {"brake_force": "1 N"}})
    assert r.status_code == 201, r.text
    return aid


def test_per_task_success_slips_histogram_and_checks(client, people, graded_class):
    r = client.get(f"{API}/assignments/{graded_class}/analytics", headers=people["teacher"].headers)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["students"] == 3 and body["submitting"] == 3
    assert body["varied_parameters"] == ["mass", "friction"]
    tasks = {t["id"]: t for t in body["tasks"]}

    bf = tasks["brake_force"]
    assert (bf["attempted"], bf["solved"]) == (3, 2)
    assert bf["success_rate"] == pytest.approx(2 / 3)
    assert bf["attempts_to_success"]["counts"] == {"1": 1, "2": 1}  # carol at once, alice on her 2nd
    assert bf["attempts_to_success"]["median"] == 1.5
    assert bf["slips"]["sign"] == 1 and bf["slips"]["power_of_ten"] == 1 and bf["slips"]["other"] == 0
    # relative errors: alice -2 and 0, bob 1/1000 - 1 = -0.999, carol 0
    edges, counts = bf["relative_error"]["edges"], bf["relative_error"]["counts"]
    assert sum(counts) == 4

    def bin_of(x):
        return max(i for i, e in enumerate(edges[:-1]) if e <= x)

    expected = [0] * len(counts)
    for x in (-2.0, 0.0, 1 / 1000 - 1, 0.0):
        expected[bin_of(x)] += 1
    assert counts == expected

    # each student's last answer over their own mass, with their own reference
    points = {p["student"]: p for p in bf["over_parameters"]["mass"]}
    assert set(points) == {"alice", "bob", "carol"}
    for who in SETS:
        assert points[who]["x"] == SETS[who][0]
        assert points[who]["reference"] == pytest.approx(force(who))
    assert points["bob"]["submitted"] == pytest.approx(force("bob") / 1000) and points["bob"]["correct"] is False

    stop = tasks["stop_time"]
    assert stop["attempted"] == 0 and stop["success_rate"] is None

    checks = tasks["design"]["failing_checks"]
    assert checks == [{"check": "margin", "failed": 2, "answered": 3}, {"check": "gain", "failed": 1, "answered": 3}]
    assert "relative_error" not in tasks["design"] or tasks["design"]["relative_error"] is None


def test_csv_export_one_line_per_student_and_task(client, people, graded_class):
    r = client.get(f"{API}/assignments/{graded_class}/analytics.csv", headers=people["teacher"].headers)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert len(rows) == 3 * len(FAKE_LAB.tasks)
    by = {(row["username"], row["task"]): row for row in rows}
    alice = by[("alice", "brake_force")]
    assert alice["attempts"] == "2" and alice["first_correct_attempt"] == "2" and alice["correct"] == "true"
    assert float(alice["reference"]) == pytest.approx(force("alice")) and float(alice["mass"]) == 1000.0
    bob = by[("bob", "brake_force")]
    assert bob["slip"] == "power_of_ten" and bob["first_correct_attempt"] == ""
    assert float(bob["relative_error"]) == pytest.approx(1 / 1000 - 1)
    assert by[("carol", "stop_time")]["attempts"] == "0"


def test_students_get_no_analytics(client, people, graded_class):
    for who in ("alice", "bob"):
        for suffix in ("", ".csv"):
            r = client.get(f"{API}/assignments/{graded_class}/analytics{suffix}", headers=people[who].headers)
            assert r.status_code == 403, r.text


@pytest.mark.parametrize("factor, category, unit", [
    (-1.0, "sign", "rad/s"), (1000.0, "power_of_ten", "rad/s"), (0.01, "power_of_ten", "N"),
    (60 / (2 * math.pi), "rpm_vs_rad_s", "rad/s"), (2 * math.pi / 60, "rpm_vs_rad_s", "rad/s"),
    (3.6, "kmh_vs_ms", "m/s"), (1 / 3.6, "kmh_vs_ms", "km/h"), (180 / math.pi, "deg_vs_rad", "rad"),
    (2 * math.pi, "hz_vs_rad_s", "rad/s"), (9.81, "g_vs_ms2", "m/s^2"), (100.0, "percent_vs_fraction", "-"),
    (1.3, None, "rad/s"),
    # a slip the task's unit cannot make is no slip: km/h for an angular speed, g for a force
    (3.6, None, "rad/s"), (9.81, None, "N"),
])
def test_slip_categories_are_the_graders_hints(factor, category, unit):
    """Analytics counts through the grader's own slip hints, which offer a unit slip only where the
    task's unit makes it possible."""
    reference = 123.4
    assert analytics.slip_of(reference * factor, reference, {"rtol": 0.01, "atol": 0.0}, unit) == category


def test_every_slip_category_can_be_reached():
    cases = [(-1, "m/s"), (1e3, "m/s"), (60 / (2 * math.pi), "rad/s"), (2 * math.pi, "rad/s"), (3.6, "m/s"),
             (180 / math.pi, "rad"), (9.81, "m/s^2"), (100.0, "-")]
    reached = {analytics.slip_of(10.0 * f, 10.0, {"rtol": 0.01}, unit) for f, unit in cases}
    assert reached == {c for _p, c in analytics.SLIP_CATEGORIES}
