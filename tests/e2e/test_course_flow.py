"""The whole course in a browser: teacher sets up, a student works the lab, the teacher grades.

Teacher (made in the database) signs in, creates a course, imports a roster CSV and creates an
assignment of clutch-start; a student signs in with the one-time password shown, opens the lab,
runs an experiment, sees a plot with data, plays the animation, submits answers and sees feedback;
the teacher sees the score in the gradebook and downloads the gradebook CSV, parsed here.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest

from tests.e2e.conftest import make_person, shot, sign_in

pytestmark = pytest.mark.e2e

NEEDED_ROUTES = ["/api/v1/courses/{course_id}/assignments", "/api/v1/assignments/{assignment_id}/me",
                 "/api/v1/assignments/{assignment_id}/gradebook.csv"]


def _missing_routes(app) -> list[str]:
    paths = set(app.openapi()["paths"])
    import re

    norm = {re.sub(r"\{[^}]+\}", "{}", p) for p in paths}
    return [r for r in NEEDED_ROUTES if re.sub(r"\{[^}]+\}", "{}", r) not in norm]


def api_json(page, method: str, path: str, body=None):
    """A fetch from inside the page (cookie + CSRF header), for reading what the test needs to know."""
    return page.evaluate(
        """async ([method, path, body]) => {
            const csrf = (document.cookie.split('; ').find(c => c.startsWith('vdlab_csrf=')) || '').slice(11);
            const r = await fetch('/api/v1' + path, {method, headers: {'Content-Type': 'application/json',
                'X-CSRF-Token': decodeURIComponent(csrf)}, body: body === null ? undefined : JSON.stringify(body)});
            return {status: r.status, body: await r.json().catch(() => null)};
        }""", [method, path, body])


def test_teacher_and_student_do_a_lab(live_server, new_page):
    import labs

    missing = _missing_routes(live_server.app)
    if missing:
        pytest.skip(f"backend routes not built yet: {', '.join(missing)}")
    lab_id = "clutch-start" if "clutch-start" in labs.registry() else "e2e-driveline"
    lab = labs.registry()[lab_id]
    make_person(live_server.app, "teacher", "teacher_e2e", "pw-teacher-e2e-secret")

    # ---- teacher: course, roster, assignment
    t_page, _ = new_page()
    sign_in(t_page, live_server.url, "teacher_e2e", "pw-teacher-e2e-secret")
    shot(t_page, "01-teacher-courses")
    t_page.fill("#course-code", "VD-E2E")
    t_page.fill("#course-title", "Vehicle dynamics (browser test)")
    t_page.click("[data-testid=create-course] button[type=submit]")
    t_page.wait_for_selector("[data-testid=roster]")
    course_id = int(t_page.url.rsplit("/", 1)[-1])
    t_page.fill("#roster-csv", "username,name,email\nstina,Stina Student,stina@example.org\nolle,Olle Student,olle@example.org")
    t_page.click("[data-testid=roster-upload] button[type=submit]")
    t_page.wait_for_selector("[data-testid=one-time-passwords] code.password")
    rows = t_page.locator("[data-testid=one-time-passwords] tbody tr")
    passwords = {rows.nth(i).locator("td").nth(0).inner_text(): rows.nth(i).locator("td").nth(1).inner_text()
                 for i in range(rows.count())}
    assert set(passwords) == {"stina", "olle"}
    t_page.wait_for_selector("[data-testid=roster] td:text('stina')")
    shot(t_page, "02-teacher-roster")

    t_page.click("[data-testid=new-assignment]")
    t_page.wait_for_selector("[data-testid=assignment-form] table.overrides tbody tr")
    t_page.select_option("#as-lab", lab_id)
    t_page.wait_for_selector(f"[data-testid=assignment-form] tr[data-param='{list(lab.parameters.model_fields)[0]}']")
    t_page.fill("#as-title", "Clutch start, week 1")
    t_page.fill("#as-due", "2031-05-30T17:00")
    t_page.fill("#as-attempts", "3")
    shot(t_page, "03-teacher-new-assignment")
    t_page.click("[data-testid=assignment-form] button[type=submit]")
    t_page.wait_for_url("**/parameters")
    assignment_id = int(t_page.url.split("/")[-2])
    t_page.click("[data-testid=generate]")
    t_page.wait_for_selector("[data-testid=parameter-sets] tbody tr")
    assert t_page.locator("[data-testid=parameter-sets] tbody tr").count() == 2
    shot(t_page, "04-teacher-parameter-sets")
    sets = api_json(t_page, "GET", f"/assignments/{assignment_id}/parameters", None)
    assert sets["status"] == 200, sets
    set_list = sets["body"]["items"] if isinstance(sets["body"], dict) else sets["body"]

    # ---- student: lab, run, plot, animation, answers
    s_page, _ = new_page()
    sign_in(s_page, live_server.url, "stina", passwords["stina"])
    s_page.click(f"a[href='#/courses/{course_id}']")
    s_page.wait_for_selector(f"a[href='#/assignments/{assignment_id}/explore']")
    shot(s_page, "05-student-course")
    s_page.click(f"a[href='#/assignments/{assignment_id}/explore']")
    s_page.wait_for_selector("#panel-explore .prose")
    shot(s_page, "06-student-explore")
    s_page.get_by_role("tab", name="Execute").click()
    s_page.wait_for_selector("[data-testid=run]")
    assert s_page.locator(".params-card table.params tbody tr").count() >= 3  # my fixed parameters
    s_page.click("[data-testid=run]")
    s_page.wait_for_function(
        "() => { const d = document.querySelector('.results .plot'); return d && d.data && d.data.length > 0; }", timeout=60_000)
    points = s_page.evaluate("() => Array.from(document.querySelector('.results .plot').data).map(t => t.x.length)")
    assert max(points) > 10, points
    s_page.click("[data-testid=anim-play]")
    s_page.wait_for_function("() => Number(document.querySelector('.player').dataset.index) > 3")
    s_page.click("[data-testid=anim-play]")
    cursor = s_page.evaluate("() => document.querySelector('.results .plot').layout.shapes.map(s => s.x0)")
    assert cursor and cursor[0] > 0
    shot(s_page, "07-student-execute")

    s_page.get_by_role("tab", name="Evaluate").click()
    s_page.wait_for_selector("#panel-evaluate .task")
    me = api_json(s_page, "GET", f"/assignments/{assignment_id}/me", None)["body"]
    student_id = next(s["student"]["id"] if "student" in s else s["student_id"] for s in set_list
                      if (s.get("student") or {}).get("username", s.get("username")) == "stina")
    mine = next(s for s in set_list if (s.get("student") or {}).get("id", s.get("student_id")) == student_id)
    refs = mine.get("reference_answers") or mine.get("answers") or {}
    numeric = [t for t in me["tasks"] if t.get("kind", "numeric") == "numeric"]
    right, wrong = numeric[0], numeric[1]
    s_page.fill(f"[data-testid=answer-{right['id']}]", f"{refs[right['id']]:.6g}".replace(".", ","))  # decimal comma
    s_page.fill(f"[data-testid=answer-{wrong['id']}]", "1")
    # typed answers survive a reload
    s_page.reload()
    s_page.wait_for_selector(f"[data-testid=answer-{right['id']}]")
    assert s_page.input_value(f"[data-testid=answer-{wrong['id']}]") == "1"
    s_page.click("[data-testid=submit-answers]")
    s_page.wait_for_selector("[data-testid=submission-summary] .score")
    assert "correct" in s_page.locator(f"[data-testid=feedback-{right['id']}]").inner_text()
    assert "not yet" in s_page.locator(f"[data-testid=feedback-{wrong['id']}]").inner_text()
    assert "2 attempt(s) left" in s_page.locator("[data-testid=submission-summary]").inner_text()
    assert "null" not in s_page.locator("#panel-evaluate").inner_text()
    shot(s_page, "08-student-evaluate")

    # ---- teacher: gradebook, view as student, CSV
    t_page.goto(f"{live_server.url}/#/teach/assignments/{assignment_id}/gradebook")
    t_page.wait_for_selector("[data-testid=gradebook] tr[data-student=stina]")
    row = t_page.locator("[data-testid=gradebook] tr[data-student=stina]")
    assert row.locator("td.score").inner_text().replace("\xa0", " ").strip() not in ("—", "0 %")
    row.get_by_role("button", name="Details").click()
    t_page.wait_for_selector("[data-testid=student-detail]")
    shot(t_page, "09-teacher-gradebook")
    with t_page.expect_download() as dl:
        t_page.click("[data-testid=gradebook-csv]")
    text = Path(dl.value.path()).read_text(encoding="utf-8-sig")
    table = list(csv.DictReader(io.StringIO(text)))
    stina = next(r for r in table if r["username"] == "stina")
    assert float(stina["best_score"]) > 0
    assert int(stina["attempts"]) == 1
    t_page.click("[data-testid=gradebook] tr[data-student=stina] a:text('View as student')")
    t_page.wait_for_selector(".as-student")
    shot(t_page, "10-teacher-view-as-student")

    # the user menu signs out
    s_page.click("[data-testid=user-menu]")
    s_page.click("[data-testid=logout]")
    s_page.wait_for_selector("#login-username")
