"""Browser test of the teacher's class analytics page (issue 13, item 5).

Two students answer the clutch-start vehicle inertia task (one right, computed here as m r^2/i^2 from
her own parameters; one a factor 1000 off); the teacher's page shows the success line, the
histogram, the slip table with the power-of-ten slip counted, the plot over the vehicle mass, and
the CSV link. Fails on any console error (see conftest.new_page).
"""

from __future__ import annotations

import pytest

from tests.e2e.conftest import make_person, shot, sign_in
from tests.e2e.test_course_flow import api_json

pytestmark = pytest.mark.e2e


def test_class_analytics_page(live_server, new_page):
    import labs

    if "clutch-start" not in labs.registry():
        pytest.skip("the clutch-start lab is not installed")
    from fastapi.testclient import TestClient

    make_person(live_server.app, "teacher", "teacher_an", "pw-teacher-an-secret")
    page, _log = new_page()
    sign_in(page, live_server.url, "teacher_an", "pw-teacher-an-secret")
    cid = api_json(page, "POST", "/courses", {"code": "AN-E2E", "title": "Analytics"})["body"]["id"]
    aid = api_json(page, "POST", f"/courses/{cid}/assignments", {"lab": "clutch-start", "title": "Clutch"})["body"]["id"]
    api = TestClient(live_server.app)  # the same app and database, in this process
    for i, slip in enumerate((1.0, 1e-3)):
        r = api_json(page, "POST", f"/courses/{cid}/members", {"username": f"an{i}", "name": f"An {i}", "role": "student"})
        token = api.post("/api/v1/auth/token", data={"username": f"an{i}", "password": r["body"]["password"]}).json()["access_token"]
        auth = {"Authorization": f"Bearer {token}"}
        me = api.get(f"/api/v1/assignments/{aid}/me", headers=auth).json()
        p = {q["name"]: q["value"] for q in me["parameters"]}
        inertia = p["vehicle_mass"] * p["wheel_radius"] ** 2 / p["gear_ratio"] ** 2
        r = api.post(f"/api/v1/assignments/{aid}/submissions", headers=auth,
                     json={"answers": {"vehicle_inertia": repr(inertia * slip)}})
        assert r.status_code == 201, r.text

    page.goto(f"{live_server.url}/#/teach/assignments/{aid}/analytics")
    page.wait_for_selector("[data-testid=success-vehicle_inertia]")
    assert "Solved by 1 of 2" in page.inner_text("[data-testid=success-vehicle_inertia]")
    slips = page.inner_text("[data-testid=slips-vehicle_inertia]")
    assert "a power of ten" in slips and "1" in slips
    page.wait_for_selector("[data-testid=hist-vehicle_inertia].js-plotly-plot")
    page.select_option("[data-testid=over-select-vehicle_inertia]", "vehicle_mass")
    page.wait_for_selector("[data-testid=over-vehicle_inertia-vehicle_mass].js-plotly-plot")
    # two points (one per student) against their own masses
    n = page.evaluate("""() => document.querySelector('[data-testid=over-vehicle_inertia-vehicle_mass]').data
                           .filter((t) => t.name !== 'reference').reduce((k, t) => k + t.x.length, 0)""")
    assert n == 2
    assert page.get_attribute("[data-testid=analytics-csv]", "href").endswith(f"/assignments/{aid}/analytics.csv")
    shot(page, "13-class-analytics")
