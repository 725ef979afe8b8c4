"""Browser tests of the account and teacher tools, the sweep overlay and the truck design task.

- a student signed in with a one-time-looking password is nudged, changes the password from the
  user menu (a wrong current password is shown next to its field) and signs in with the new one;
- a teacher edits one student's value by hand on the parameter-sets page (a bad value is refused
  next to its field; a good one changes the reference answers in the table) and in the gradebook
  details panel, imports a CSV with a bad line (per-line error shown), re-rolls one student after a
  confirmation, and reads the audit log;
- the clutch-start sweep overlays every swept dataset (traces = swept values x plotted series
  present) with the swept value in each legend entry, and its table has one row per value;
- the truck-braking design task, submitted from Evaluate, shows one feedback line per check.
Each test fails on any console error (see conftest.new_page).
"""

from __future__ import annotations

import itertools

import pytest

from backend.db.tables import User

from tests.e2e.conftest import make_person, shot, sign_in
from tests.e2e.test_course_flow import api_json

pytestmark = pytest.mark.e2e
_n = itertools.count(1)


def _has_lab(lab_id: str) -> bool:
    import labs

    return lab_id in labs.registry()


def _course_with_student(live_server, page, lab_id: str, n_students: int = 2):
    """Teacher page signed in; a course with students and one assignment, made through the API."""
    k = next(_n)
    course = api_json(page, "POST", "/courses", {"code": f"TT-{k}", "title": f"Teacher tools {k}"})
    assert course["status"] in (200, 201), course
    cid = course["body"]["id"]
    students = []
    for i in range(n_students):
        r = api_json(page, "POST", f"/courses/{cid}/members", {"username": f"tt{k}s{i}", "name": f"Student {k}.{i}", "role": "student"})
        assert r["status"] in (200, 201), r
        students.append({"id": r["body"]["user"]["id"], "username": f"tt{k}s{i}", "password": r["body"].get("password")})
    a = api_json(page, "POST", f"/courses/{cid}/assignments", {"lab": lab_id, "title": f"{lab_id} ({k})"})
    assert a["status"] in (200, 201), a
    return cid, a["body"]["id"], students


def test_change_password_from_the_user_menu(live_server, new_page):
    # an account with a one-time password: the server flags it and the app nudges to change it
    person = make_person(live_server.app, "student", "pwchanger", "abcd-efgh-jkmn-pqrs")
    with live_server.app.state.sessionmaker() as db:
        db.get(User, person.id).must_change_password = True
        db.commit()
    page, log = new_page()
    log.allow(422, "/api/v1/auth/password")  # the wrong current password, on purpose
    sign_in(page, live_server.url, "pwchanger", "abcd-efgh-jkmn-pqrs")
    page.wait_for_selector("[data-testid=password-nudge]")
    page.click("[data-testid=user-menu]")
    page.click("[data-testid=change-password]")
    page.wait_for_selector("[data-testid=password-form]")
    assert page.locator("[data-testid=password-nudge]").count() == 0  # not on the form itself
    # client-side checks, next to the fields
    page.fill("#pw-current", "abcd-efgh-jkmn-pqrs")
    page.fill("#pw-new", "short")
    page.fill("#pw-repeat", "other")
    page.click("[data-testid=password-form] button[type=submit]")
    assert "8 characters" in page.locator("#pw-new-err").inner_text()
    assert "differ" in page.locator("#pw-repeat-err").inner_text()
    # the server's answer to a wrong current password, next to that field
    page.fill("#pw-current", "not-my-password")
    page.fill("#pw-new", "a-new-long-password")
    page.fill("#pw-repeat", "a-new-long-password")
    page.click("[data-testid=password-form] button[type=submit]")
    page.wait_for_function("() => document.querySelector('#pw-current-err').textContent.length > 0")
    assert page.get_attribute("#pw-current", "aria-invalid") == "true"
    shot(page, "11-change-password-error")
    page.fill("#pw-current", "abcd-efgh-jkmn-pqrs")
    page.click("[data-testid=password-form] button[type=submit]")
    page.wait_for_selector("[data-testid=password-status]:has-text('changed')")
    page.goto(f"{live_server.url}/#/courses")
    page.wait_for_selector("h1:has-text('My courses')")
    assert page.locator("[data-testid=password-nudge]").count() == 0
    page.click("[data-testid=user-menu]")
    page.click("[data-testid=logout]")
    page.wait_for_selector("#login-username")
    sign_in(page, live_server.url, "pwchanger", "a-new-long-password")


@pytest.mark.skipif(not _has_lab("clutch-start"), reason="the clutch-start lab is not installed")
def test_teacher_edits_imports_rerolls_and_reads_the_audit(live_server, new_page):
    make_person(live_server.app, "teacher", "tt_teacher", "pw-tt-teacher-secret")
    page, log = new_page()
    sign_in(page, live_server.url, "tt_teacher", "pw-tt-teacher-secret")
    _cid, aid, students = _course_with_student(live_server, page, "clutch-start")
    log.allow(422, f"/api/v1/assignments/{aid}/parameters/{students[0]['id']}")  # the refused value, on purpose
    page.goto(f"{live_server.url}/#/teach/assignments/{aid}/parameters")
    page.click("[data-testid=generate]")
    page.wait_for_selector("[data-testid=parameter-sets] tbody tr")
    first = students[0]["username"]
    row = page.locator(f"[data-testid=parameter-sets] tr[data-student={first}]")
    before = row.locator("td[data-answer=vehicle_inertia]").inner_text()

    # edit one value by hand: a bad value is refused next to its field, a good one is stored
    row.locator("[data-testid=edit-set]").click()
    editor = page.locator("[data-testid=parameter-editor]")
    mass = editor.locator(".field[data-name=vehicle_mass] input")
    mass.fill("-5")
    editor.locator("[data-testid=save-parameters]").click()
    page.wait_for_selector("[data-testid=parameter-editor] .field[data-name=vehicle_mass].invalid")
    assert editor.locator(".field[data-name=vehicle_mass] .field-error").inner_text().strip()
    mass.fill("abc")
    editor.locator("[data-testid=save-parameters]").click()
    assert "number" in editor.locator(".field[data-name=vehicle_mass] .field-error").inner_text()
    mass.fill("2345")
    editor.locator("[data-testid=save-parameters]").click()
    page.wait_for_function(
        "([u, b]) => { const c = document.querySelector(`[data-testid=parameter-sets] tr[data-student=${u}] td[data-answer=vehicle_inertia]`); return c && c.textContent !== b; }",
        arg=[first, before])
    assert row.locator("td[data-param=vehicle_mass]").inner_text() == "2345"
    assert "set by hand" in row.locator("th").inner_text()
    shot(page, "12-teacher-edit-parameters")

    # import a CSV: one good line, one unknown student -> that line's error is shown
    second = students[1]["username"]
    page.fill("#params-csv", f"username;vehicle_mass\n{second};1234,5\nnobody;1500")
    page.click("[data-testid=params-import] button[type=submit]")
    page.wait_for_selector("[data-testid=import-result] .line-errors li[data-line='3']")
    assert second in page.locator("[data-testid=import-result]").inner_text()
    page.wait_for_function(
        "(u) => { const c = document.querySelector(`[data-testid=parameter-sets] tr[data-student=${u}] td[data-param=vehicle_mass]`); return c && c.textContent === '1234.5'; }",
        arg=second)

    # re-roll one student, after a confirmation (dismissed first: nothing changes)
    messages = []
    page.once("dialog", lambda d: (messages.append(d.message), d.dismiss()))
    page.locator(f"[data-testid=parameter-sets] tr[data-student={second}] [data-testid=reroll-one]").click()
    assert messages and "new parameters" in messages[0]
    assert page.locator(f"[data-testid=parameter-sets] tr[data-student={second}] td[data-param=vehicle_mass]").inner_text() == "1234.5"
    page.once("dialog", lambda d: d.accept())
    page.locator(f"[data-testid=parameter-sets] tr[data-student={second}] [data-testid=reroll-one]").click()
    page.wait_for_selector("[data-testid=sets-status]:has-text('New set drawn')")
    shot(page, "13-teacher-import-reroll")

    # the gradebook details panel edits a value too; its reference answers follow
    page.goto(f"{live_server.url}/#/teach/assignments/{aid}/gradebook")
    page.locator(f"[data-testid=gradebook] tr[data-student={first}]").get_by_role("button", name="Details").click()
    page.click("[data-testid=detail-edit-parameters]")
    ref_before = page.locator("[data-testid=student-detail] td[data-reference=vehicle_inertia]").inner_text()
    page.locator("[data-testid=student-detail] [data-testid=parameter-editor] .field[data-name=vehicle_mass] input").fill("1111")
    page.click("[data-testid=student-detail] [data-testid=save-parameters]")
    page.wait_for_function(
        "(b) => { const c = document.querySelector('[data-testid=student-detail] td[data-reference=vehicle_inertia]'); return c && c.textContent !== b; }",
        arg=ref_before)

    # the audit log lists the manual edits, the import and the re-roll
    page.goto(f"{live_server.url}/#/teach/assignments/{aid}/audit")
    page.wait_for_selector("[data-testid=audit] tbody tr")
    actions = page.eval_on_selector_all("[data-testid=audit] tbody tr", "rows => rows.map(r => r.dataset.action)")
    assert {"parameters.set", "parameters.import", "parameters.reroll"} <= set(actions), actions
    assert "2345" in page.locator("[data-testid=audit]").inner_text()
    shot(page, "14-teacher-audit-log")


@pytest.mark.skipif(not _has_lab("clutch-start"), reason="the clutch-start lab is not installed")
def test_sweep_overlays_every_swept_value(live_server, new_page):
    make_person(live_server.app, "student", "sweeper", "pw-sweeper-secret")
    page, _ = new_page()
    sign_in(page, live_server.url, "sweeper", "pw-sweeper-secret")
    page.goto(f"{live_server.url}/#/sandbox/clutch-start/execute")
    page.select_option("[data-testid=experiment-select]", "sweep")
    exp = page.locator(".experiment[data-experiment=sweep]")
    assert exp.locator(".field[data-name=values] .unit").inner_text() == "s"  # the unit of the swept variable
    exp.locator(".field[data-name=values] input").fill("0; 0,3; 0.6")
    exp.locator("[data-testid=run]").click()
    page.wait_for_function(
        "() => { const d = document.querySelector('.experiment[data-experiment=sweep] [data-testid=plot-speeds]'); return d && d.data && d.data.length > 0; }",
        timeout=60_000)
    run_id = int(exp.locator("[data-testid=json-all]").get_attribute("href").split("/runs/")[1].split("/")[0])
    data = api_json(page, "GET", f"/runs/{run_id}/data", None)["body"]
    lab = api_json(page, "GET", "/labs/clutch-start", None)["body"]
    plot = next(p for e in lab["experiments"] if e["id"] == "sweep" for p in e["plots"] if p["id"] == "speeds")
    swept = [d for d in data["datasets"] if d["name"] == plot["dataset"]]
    assert len(swept) == 3
    expected = sum(1 for d in swept for s in plot["y"] + plot["y2"] if any(x["name"] == s for x in d["series"]))
    assert expected >= 3 * 2
    traces = page.evaluate(
        "() => document.querySelector('.experiment[data-experiment=sweep] [data-testid=plot-speeds]').data.map(t => ({name: t.name, n: t.x.length}))")
    assert len(traces) == expected, traces
    assert all(t["n"] > 10 for t in traces)
    for d in swept:  # every swept value is named in the legend
        assert any(d["label"] in t["name"] for t in traces), (d["label"], traces)
    # one colour per swept value; within a value, one dash per series
    styles = page.evaluate(
        "() => document.querySelector('.experiment[data-experiment=sweep] [data-testid=plot-speeds]').data.map(t => [t.meta.sweep_index, t.line.color, t.line.dash])")
    colours = {i: {c for j, c, _ in styles if j == i} for i, _, _ in styles}
    assert all(len(c) == 1 for c in colours.values()) and len({next(iter(c)) for c in colours.values()}) == 3
    table = exp.locator("[data-testid=table-sweep]")
    assert table.locator("tbody tr").count() == 3
    assert "[s]" in table.locator("thead").inner_text()
    assert "null" not in table.inner_text() and "NaN" not in table.inner_text()
    exp.locator("[data-testid=plot-speeds]").scroll_into_view_if_needed()
    shot(page, "15-sweep-overlay")


@pytest.mark.skipif(not _has_lab("truck-braking"), reason="the truck-braking lab is not installed")
def test_truck_design_task_shows_feedback_per_check(live_server, new_page):
    make_person(live_server.app, "teacher", "truck_teacher", "pw-truck-teacher-secret")
    t_page, _ = new_page()
    sign_in(t_page, live_server.url, "truck_teacher", "pw-truck-teacher-secret")
    _cid, aid, students = _course_with_student(live_server, t_page, "truck-braking", n_students=1)
    s = students[0]
    page, _ = new_page()
    sign_in(page, live_server.url, s["username"], s["password"], next_hash=f"/assignments/{aid}/evaluate")
    page.wait_for_selector("#panel-evaluate .task[data-task=brake_design] .form-grid")
    task = page.locator("#panel-evaluate .task[data-task=brake_design]")
    # every design field has a label and a unit slot (or is a choice)
    for field in task.locator(".field").all():
        fid = field.locator("input, select").first.get_attribute("id")
        assert page.locator(f"label[for='{fid}']").count() == 1
    task.locator(".field[data-name=rear_brake_gain] input").fill("8000")
    task.locator(".field[data-name=front_brake_gain] input").fill("14000")
    page.click("[data-testid=submit-answers]")
    page.wait_for_selector("[data-testid=checks-brake_design] li, #panel-evaluate form.tasks > p.error:not(:empty)")
    assert not page.locator("#panel-evaluate form.tasks > p.error").inner_text().strip(), page.locator("#panel-evaluate").inner_text()[-1500:]
    checks = task.locator("[data-testid=checks-brake_design] li")
    assert checks.count() >= 2
    texts = [checks.nth(i).inner_text() for i in range(checks.count())]
    assert all(("✔" in t) or ("✘" in t) for t in texts), texts
    assert any("laden" in t for t in texts)
    feedback = task.locator("[data-testid=feedback-brake_design]").inner_text()
    assert "[object Object]" not in feedback and "null" not in feedback
    shot(page, "16-truck-design-feedback")


OVERFLOW_JS = """() => {
  const W = document.documentElement.clientWidth;
  const bad = [];
  for (const el of document.querySelectorAll('main *, header *')) {
    if (el.closest('.table-wrap, .katex-display, .js-plotly-plot, .visually-hidden, [hidden]')) continue;
    const r = el.getBoundingClientRect();
    if (r.width && r.right > W + 1) bad.push(`${el.tagName.toLowerCase()}.${el.className}`);
  }
  return {scroll: document.documentElement.scrollWidth, width: W, bad: bad.slice(0, 10)};
}"""


def _no_horizontal_overflow(page, what):
    o = page.evaluate(OVERFLOW_JS)
    assert o["scroll"] <= o["width"] and not o["bad"], (what, o)


@pytest.mark.skipif(not _has_lab("clutch-start"), reason="the clutch-start lab is not installed")
def test_small_screen_pages(live_server, new_page):
    """390 x 844 (a phone): login, course, lab execute, gradebook; only tables scroll sideways."""
    make_person(live_server.app, "teacher", "phone_teacher", "pw-phone-teacher-secret")
    t_page, _ = new_page(viewport=(390, 844))
    t_page.goto(f"{live_server.url}/#/login")
    t_page.wait_for_selector("#login-username")
    _no_horizontal_overflow(t_page, "login")
    shot(t_page, "m1-login-390")
    sign_in(t_page, live_server.url, "phone_teacher", "pw-phone-teacher-secret")
    cid, aid, students = _course_with_student(live_server, t_page, "clutch-start", n_students=1)
    s = students[0]
    page, _ = new_page(viewport=(390, 844))
    sign_in(page, live_server.url, s["username"], s["password"], next_hash=f"/courses/{cid}")
    page.wait_for_selector(f"a[href='#/assignments/{aid}/explore']")
    _no_horizontal_overflow(page, "course")
    shot(page, "m2-course-390")
    page.goto(f"{live_server.url}/#/assignments/{aid}/execute")
    page.click("[data-testid=run]")
    page.wait_for_function(
        "() => { const d = document.querySelector('.results .plot'); return d && d.data && d.data.length > 0; }", timeout=60_000)
    page.wait_for_selector("[data-testid=anim-scrub]")
    _no_horizontal_overflow(page, "execute")
    shot(page, "m3-execute-390")
    t_page.goto(f"{live_server.url}/#/teach/assignments/{aid}/gradebook")
    t_page.wait_for_selector(f"[data-testid=gradebook] tr[data-student={s['username']}]")
    t_page.locator(f"[data-testid=gradebook] tr[data-student={s['username']}]").get_by_role("button", name="Details").click()
    t_page.wait_for_selector("[data-testid=student-detail]")
    _no_horizontal_overflow(t_page, "gradebook")
    shot(t_page, "m4-gradebook-390")
