"""What a student's page must get from the server, not from one browser tab's memory: runs that
were still queued when the page was reloaded, the answers last submitted, and where the keyboard
focus is after Run."""

from __future__ import annotations

import itertools

import pytest

from tests.conftest import enrol
from tests.e2e.conftest import make_person, sign_in
from tests.e2e.test_course_flow import api_json

pytestmark = pytest.mark.e2e
_n = itertools.count(1)
LAB = "e2e-driveline"


def _run(page, inputs: dict) -> dict:
    res = api_json(page, "POST", "/runs?wait=0", {"lab": LAB, "experiment": "vehicle-start", "inputs": inputs,
                                                  "parameters": {}})
    assert res["status"] in (200, 201, 202), res
    return res["body"]


def _checkbox_state(page, run_id: int):
    return page.evaluate("(id) => { const c = document.querySelector(`.runs input[data-run='${id}']`);"
                         " return c ? {disabled: c.disabled, checked: c.checked} : null; }", run_id)


def test_a_reload_follows_the_run_that_was_waiting_for_a_worker(live_server, new_page):
    name = f"reloader{next(_n)}"
    make_person(live_server.app, "student", name, "pw-reload-secret")
    page, _ = new_page()
    sign_in(page, live_server.url, name, "pw-reload-secret", next_hash=f"/sandbox/{LAB}/execute")
    page.wait_for_selector("[data-testid=run]")
    earlier = _run(page, {"duration": 1.0})
    busy = _run(page, {"duration": 1.1, "worker_hold": 2.5})   # the only worker is busy for 2.5 s
    waiting = _run(page, {"duration": 1.2})                     # queued behind it
    page.reload()
    # the earlier finished run is shown at once, while the last one still waits
    page.wait_for_function("() => { const d = document.querySelector('[data-testid=plot-speeds]'); return d && d.data; }")
    state = _checkbox_state(page, waiting["id"])
    assert state and state["disabled"], "the queued run should be listed, not yet selectable"
    assert _checkbox_state(page, earlier["id"])["checked"]
    # ... and the queued runs are followed until they end; the newest is then shown
    page.wait_for_function("(id) => { const c = document.querySelector(`.runs input[data-run='${id}']`);"
                           " return c && !c.disabled && c.checked; }", arg=waiting["id"], timeout=15_000)
    assert not _checkbox_state(page, busy["id"])["disabled"]
    assert f"Run #{waiting['id']} done" in page.locator(".experiment .status").inner_text()
    page.wait_for_function("() => { const d = document.querySelector('[data-testid=plot-speeds]'); return d && d.data"
                           " && d.data.length === 2; }")


def test_answers_come_from_the_server_and_focus_stays_on_run(live_server, new_page):
    from backend.db.tables import Course

    k = next(_n)
    teacher = make_person(live_server.app, "teacher", f"teach_state{k}", "pw-teach-state-secret")
    student = make_person(live_server.app, "student", f"stud_state{k}", "pw-stud-state-secret")
    with live_server.app.state.sessionmaker() as db:
        course = Course(code=f"ST-{k}", title="State course")
        db.add(course)
        db.commit()
        course_id = course.id
    enrol(live_server.app, course_id, teacher, "teacher")
    enrol(live_server.app, course_id, student, "student")
    t_page, _ = new_page()
    sign_in(t_page, live_server.url, teacher.username, teacher.password)
    res = api_json(t_page, "POST", f"/courses/{course_id}/assignments", {"lab": LAB, "title": "State lab"})
    assert res["status"] == 201, res
    aid = res["body"]["id"]

    # browser 1: answer and submit
    page1, _ = new_page()
    sign_in(page1, live_server.url, student.username, student.password, next_hash=f"/assignments/{aid}/evaluate")
    page1.fill("[data-testid=answer-j_total]", "2,5")
    page1.focus("[data-testid=submit-answers]")
    page1.keyboard.press("Enter")  # from the keyboard: the focus stays on the button
    page1.wait_for_selector("[data-testid=feedback-j_total] .verdict")
    assert page1.evaluate("() => document.activeElement.dataset.testid") == "submit-answers"

    # browser 2 (nothing in its storage): the fields hold the last submission
    page2, _ = new_page()
    sign_in(page2, live_server.url, student.username, student.password, next_hash=f"/assignments/{aid}/evaluate")
    page2.wait_for_selector("[data-testid=feedback-j_total] .verdict")
    assert page2.input_value("[data-testid=answer-j_total]") == "2,5"
    assert page2.input_value("[data-testid=answer-lockup_time]") == ""

    # keyboard: Run pressed with Enter keeps the focus on Run while it runs and after
    page2.get_by_role("tab", name="Execute").click()
    run = page2.locator("[data-testid=run]")
    run.focus()
    page2.keyboard.press("Enter")
    page2.wait_for_function("() => /done/.test(document.querySelector('.experiment .status').textContent)")
    assert page2.evaluate("() => document.activeElement && document.activeElement.dataset.testid") == "run"
    # one Tab on, the animation is one Enter away (not behind every plot's tool bar)
    page2.wait_for_selector("[data-testid=anim-play]")
    page2.keyboard.press("Tab")
    assert page2.evaluate("() => document.activeElement.dataset.testid") == "to-animation"
    page2.keyboard.press("Enter")
    assert page2.evaluate("() => document.activeElement.dataset.testid") == "anim-play"

    # a heading focused after navigation (for screen readers) draws no input-like ring
    page2.keyboard.press("Shift+Tab")  # keyboard modality, so :focus-visible would apply
    page2.goto(f"{live_server.url}/#/courses")
    page2.wait_for_selector("h1:focus")
    ring = page2.evaluate("() => { const s = getComputedStyle(document.activeElement);"
                          " return [document.activeElement.tagName, s.outlineStyle, s.boxShadow]; }")
    assert ring == ["H1", "none", "none"], ring
