"""The model editor in a browser (issue 23): a student builds the paper's baseline (Inertia, Clutch,
Inertia) from the library by drag and connect, runs it, extends it with a spring-damper and a backlash
(the validation's messages show on the components they name), submits it as a model answer and sees it
graded; the same model built with the keyboard only; a phone views and runs a saved model; the teacher
reads the student's model read-only. One server for the module (the live_server fixture)."""

from __future__ import annotations

import itertools

import pytest

from tests.conftest import enrol
from tests.e2e.conftest import make_person, shot, sign_in
from tests.e2e.test_course_flow import api_json

pytestmark = pytest.mark.e2e
_n = itertools.count(1)
VALIDATE = "/api/v1/model-documents/validate"   # a model being built is invalid on the way: 422s expected

BASELINE = {  # the paper's baseline with the student's own parameters, as the editor saves it
    "schema": "vdlab.rotational-model", "version": 1, "name": "Vehicle start, baseline",
    "components": [
        {"name": "engine", "type": "Inertia", "parameters": {"J": "$engine_inertia", "w": "$engine_speed_initial"},
         "layout": {"x": 30, "y": 40}},
        {"name": "clutch", "type": "Clutch", "parameters": {"fn_max": "$clutch_torque", "mu_pos": 1},
         "layout": {"x": 170, "y": 40}},
        {"name": "vehicle", "type": "Inertia", "parameters": {"J": "$vehicle_inertia"}, "layout": {"x": 310, "y": 40}},
    ],
    "connections": [["engine.flange_b", "clutch.flange_a"], ["clutch.flange_b", "vehicle.flange_a"]],
    "outputs": ["engine.w", "vehicle.w", "clutch.tau"],
    "experiment": {"stop_time": 1.0, "tolerance": 1e-6, "interval": 0.002},
}


@pytest.fixture(scope="module")
def course(live_server):
    """A course with a teacher and an assignment of clutch-start (students added per test)."""
    from backend.db.tables import Course

    app = live_server.app
    teacher = make_person(app, "teacher", "model_teacher", "pw-model-teacher-secret")
    with app.state.sessionmaker() as db:
        c = Course(code="MODEL-1", title="Model editor course")
        db.add(c)
        db.commit()
        course_id = c.id
    enrol(app, course_id, teacher, "teacher")
    return {"id": course_id, "teacher": teacher}


def _signed_in(new_page, url: str, person, viewport=(1360, 900)):
    """A page signed in as person. The first load (plotly, KaTeX) may be slow on a loaded machine: a
    generous timeout for it, the ordinary ones after."""
    page, log = new_page(viewport=viewport)
    page.goto(f"{url}/#/login", timeout=90_000)
    sign_in(page, url, person.username, person.password)
    return page, log


def _assignment(page, course_id: int) -> int:
    res = api_json(page, "POST", f"/courses/{course_id}/assignments", {"lab": "clutch-start", "title": "Build the start"})
    assert res["status"] == 201, res
    return res["body"]["id"]


def _student(live_server, course):
    k = next(_n)
    s = make_person(live_server.app, "student", f"modeller{k}", "pw-modeller-secret")
    enrol(live_server.app, course["id"], s, "student")
    return s


def _open_editor(page, log, url: str, aid: int):
    log.allow(422, VALIDATE)
    page.goto(f"{url}/#/model/assignment/{aid}")
    page.wait_for_selector("[data-testid=model-editor] [data-testid=model-canvas]")


def _centre(locator):
    """The element's centre on the screen (the diagram redraws after a check: asked again then)."""
    for _ in range(20):
        box = locator.bounding_box()
        if box:
            return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        locator.page.wait_for_timeout(50)
    raise AssertionError(f"{locator} is not on the page")


def _drop(page, kind: str, x: float, y: float) -> str:
    """Drag a library entry onto the diagram, its centre at (x, y) of the drawing; the new component's name."""
    before = set(page.eval_on_selector_all("[data-testid=model-canvas] .comp", "els => els.map(e => e.dataset.name)"))
    sx, sy = _centre(page.locator(f"[data-testid=palette-{kind}]"))
    tx, ty = page.evaluate("""([x, y]) => { const svg = document.querySelector('[data-testid=model-canvas]');
        const p = new DOMPoint(x, y).matrixTransform(svg.getScreenCTM()); return [p.x, p.y]; }""", [x, y])
    page.mouse.move(sx, sy)
    page.mouse.down()
    page.mouse.move(sx + 40, sy + 10, steps=3)
    page.mouse.move(tx, ty, steps=6)
    page.mouse.up()
    after = set(page.eval_on_selector_all("[data-testid=model-canvas] .comp", "els => els.map(e => e.dataset.name)"))
    (name,) = after - before
    return name


def _wire(page, a: str, b: str) -> None:
    """Drag from flange a to flange b."""
    ax, ay = _centre(page.locator(f"[data-testid='flange-{a}']"))
    bx, by = _centre(page.locator(f"[data-testid='flange-{b}']"))
    page.mouse.move(ax, ay)
    page.mouse.down()
    page.mouse.move(ax + 15, ay + 25, steps=3)
    page.mouse.move(bx, by, steps=6)
    page.mouse.up()
    page.wait_for_selector(f"[data-testid='wire-{a}-{b}']", state="attached")


def _set(page, comp: str, values: dict) -> None:
    page.locator(f"[data-testid=comp-{comp}]").click()
    for param, text in values.items():
        field = page.locator(f"[data-testid='param-{comp}-{param}']")
        field.fill(text)
        field.press("Tab")  # the change is committed as one undo step


def _series(page) -> dict:
    """The plotted series of the model's run: name -> [first, last] value."""
    return page.evaluate("""() => { const out = {};
        for (const d of document.querySelectorAll('.model-results .plot')) for (const t of d.data || [])
            out[t.meta.series] = [t.y[0], t.y[t.y.length - 1], t.y.length];
        return out; }""")


def _run(page) -> dict:
    page.locator("[data-testid=run-model]").click()
    page.wait_for_function("() => /Run #\\d+ done/.test(document.querySelector('[data-testid=editor-status]').textContent)",
                           timeout=60_000)
    page.wait_for_function("() => [...document.querySelectorAll('.model-results .plot')].some(d => d.data && d.data.length)")
    return _series(page)


def _submit_and_see_grade(page) -> None:
    task = page.locator("[data-testid^=submit-model-]").first
    task.click()
    page.wait_for_selector(".model-task .feedback .verdict", timeout=60_000)
    assert page.locator(".model-task .feedback .verdict").inner_text().strip()


def test_build_by_drag_run_extend_and_submit(live_server, course, new_page):
    t_page, _ = _signed_in(new_page, live_server.url, course["teacher"])
    aid = _assignment(t_page, course["id"])
    student = _student(live_server, course)
    page, log = _signed_in(new_page, live_server.url, student)
    _open_editor(page, log, live_server.url, aid)

    engine = _drop(page, "Inertia", 70, 80)
    clutch = _drop(page, "Clutch", 210, 80)
    vehicle = _drop(page, "Inertia", 350, 80)
    assert (engine, clutch, vehicle) == ("inertia1", "clutch1", "inertia2")
    _wire(page, "inertia1.flange_b", "clutch1.flange_a")
    _wire(page, "clutch1.flange_b", "inertia2.flange_a")
    _set(page, "inertia1", {"J": "$engine_inertia", "w": "$engine_speed_initial"})
    # the component's equations are shown beside its form (rendered with KaTeX)
    assert page.locator("[data-testid=equations] .katex").count() > 0
    _set(page, "clutch1", {"fn_max": "$clutch_torque", "mu_pos": "1"})
    _set(page, "inertia2", {"J": "$vehicle_inertia"})
    page.locator("[data-testid=exp-stop_time]").fill("1")
    page.locator("[data-testid=exp-stop_time]").press("Tab")
    series = _run(page)
    # the clutch locks: engine and vehicle end at one speed, from the engine's start speed and rest
    w1, w2 = series["inertia1.w"], series["inertia2.w"]
    assert w1[0] > 0 and w2[0] == pytest.approx(0, abs=1e-9)
    assert w1[1] == pytest.approx(w2[1], rel=1e-6)
    assert page.locator("[data-testid=animation] canvas.anim-canvas").count() == 1
    shot(page, "model-editor-baseline")

    # extend: an elastic shaft (spring-damper) and a backlash between the clutch and the vehicle
    page.locator("[data-testid='wire-clutch1.flange_b-inertia2.flange_a']").focus()
    page.keyboard.press("Delete")
    page.locator(f"[data-testid=comp-{vehicle}]").focus()
    for _ in range(25):
        page.keyboard.press("ArrowRight")  # out of the way: 250 px to the right
    spring = _drop(page, "SpringDamper", 250, 190)
    lash = _drop(page, "ElastoBacklash", 450, 190)
    _wire(page, "clutch1.flange_b", f"{spring}.flange_a")
    _wire(page, f"{spring}.flange_b", f"{lash}.flange_a")
    _wire(page, f"{lash}.flange_b", "inertia2.flange_a")
    page.locator("[data-testid=check-model]").click()
    # a spring on a flange without inertia: the message is on the components it names
    page.wait_for_selector("[data-testid=model-canvas] .comp.has-error")
    assert "inertia" in page.locator("[data-testid=model-errors]").inner_text().lower()
    flagged = page.eval_on_selector_all(".comp.has-error", "els => els.map(e => e.dataset.name)")
    assert set(flagged) & {clutch, spring, lash}
    # ... so a disc (an inertia) between clutch and spring and a hub between spring and backlash
    for wire in (f"clutch1.flange_b-{spring}.flange_a", f"{spring}.flange_b-{lash}.flange_a"):
        page.locator(f"[data-testid='wire-{wire}']").focus()
        page.keyboard.press("Delete")
    disc = _drop(page, "Inertia", 110, 300)
    hub = _drop(page, "Inertia", 350, 300)
    _wire(page, "clutch1.flange_b", f"{disc}.flange_a")
    _wire(page, f"{disc}.flange_b", f"{spring}.flange_a")
    _wire(page, f"{spring}.flange_b", f"{hub}.flange_a")
    _wire(page, f"{hub}.flange_b", f"{lash}.flange_a")
    _set(page, disc, {"J": "$disc_inertia"})
    _set(page, hub, {"J": "0.01"})
    _set(page, spring, {"c": "$shaft_stiffness", "d": "$shaft_damping"})
    _set(page, lash, {"c": "1e5", "b": "$backlash"})
    page.locator("[data-testid=check-model]").click()
    page.wait_for_function("() => /valid/.test(document.querySelector('[data-testid=editor-status]').textContent)")
    assert page.locator(".comp.has-error").count() == 0
    _run(page)
    recorded = page.eval_on_selector_all("[data-testid=variable-picker] input[data-series]", "els => els.map(e => e.dataset.series)")
    assert {f"{spring}.tau", f"{lash}.tau", f"{lash}.phi_rel"} <= set(recorded)
    # any recorded variable can be plotted: tick the backlash's torque
    page.locator(f"[data-testid=variable-picker] input[data-series='{lash}.tau']").check()
    page.wait_for_function("(n) => [...document.querySelectorAll('.model-results .plot')].some(d => (d.data || []).some(t => t.meta.series === n))",
                           arg=f"{lash}.tau")
    shot(page, "model-editor-extended")

    # undo / redo from the keyboard (focus on the diagram)
    page.locator(f"[data-testid=comp-{hub}]").focus()
    page.keyboard.press("ArrowRight")
    moved = page.locator(f"[data-testid=comp-{hub}]").get_attribute("transform")
    page.keyboard.press("Control+z")
    assert page.locator(f"[data-testid=comp-{hub}]").get_attribute("transform") != moved
    page.keyboard.press("Control+y")
    assert page.locator(f"[data-testid=comp-{hub}]").get_attribute("transform") == moved

    _submit_and_see_grade(page)
    shot(page, "model-editor-graded")

    # the teacher reads the student's saved model, read-only
    t_page.goto(f"{live_server.url}/#/model/assignment/{aid}/student/{student.id}")
    t_page.wait_for_selector(f"[data-testid=comp-{lash}]")
    assert t_page.locator("[data-testid=model-editor]").get_attribute("data-readonly") == "true"
    assert t_page.locator("[data-testid=palette-Inertia]").is_disabled()
    t_page.locator(f"[data-testid=comp-{spring}]").click()
    assert t_page.locator(f"[data-testid='param-{spring}-c']").get_attribute("readonly") is not None


def _tab_to(page, testid: str, limit: int = 120) -> None:
    """Press Tab until the element with this test id has the focus (what a keyboard user does)."""
    for _ in range(limit):
        if page.evaluate("(t) => document.activeElement && document.activeElement.dataset.testid === t", testid):
            return
        page.keyboard.press("Tab")
    raise AssertionError(f"Tab never reached {testid}")


def _key_add(page, kind: str) -> str:
    _tab_to(page, f"palette-{kind}")
    page.keyboard.press("Enter")
    # the new component has the focus
    return page.evaluate("() => document.activeElement.dataset.name")


def _key_connect(page, a: str, b: str) -> None:
    _tab_to(page, f"flange-{a}")
    page.keyboard.press("Enter")
    _tab_to(page, f"flange-{b}")
    page.keyboard.press("Enter")
    page.wait_for_selector(f"[data-testid='wire-{a}-{b}']", state="attached")


def _key_set(page, comp: str, values: dict) -> None:
    _tab_to(page, f"comp-{comp}")
    page.keyboard.press("Enter")  # opens the form, focus in it
    for param, text in values.items():
        _tab_to(page, f"param-{comp}-{param}")
        page.keyboard.type(text)
        page.keyboard.press("Tab")
    page.keyboard.press("Escape")  # back to the component on the diagram
    page.wait_for_function("(c) => document.activeElement && document.activeElement.dataset.testid === c", arg=f"comp-{comp}")


def test_keyboard_only(live_server, course, new_page):
    t_page, _ = _signed_in(new_page, live_server.url, course["teacher"])
    aid = _assignment(t_page, course["id"])
    student = _student(live_server, course)
    page, log = _signed_in(new_page, live_server.url, student)
    _open_editor(page, log, live_server.url, aid)
    page.locator("h1").focus()

    names = [_key_add(page, kind) for kind in ("Inertia", "Clutch", "Inertia")]
    assert names == ["inertia1", "clutch1", "inertia2"]
    # the focused component draws a visible ring (its halo), and every control of the editor has a name
    assert page.evaluate("() => getComputedStyle(document.activeElement.querySelector('.halo')).stroke") not in ("none", "")
    unnamed = page.evaluate("""() => [...document.querySelectorAll('.model-editor :is(input, select, textarea, button, [tabindex])')]
        .filter(el => !el.hidden && el.type !== 'hidden' && el.tabIndex >= 0)
        .filter(el => !(el.getAttribute('aria-label') || (el.labels && el.labels.length) || el.textContent.trim()))
        .map(el => el.outerHTML.slice(0, 80))""")
    assert not unnamed, unnamed
    # arrow keys move the focused component
    before = page.locator("[data-testid=comp-inertia2]").get_attribute("transform")
    page.keyboard.press("ArrowDown")
    assert page.locator("[data-testid=comp-inertia2]").get_attribute("transform") != before
    _key_connect(page, "inertia1.flange_b", "clutch1.flange_a")
    _key_connect(page, "clutch1.flange_b", "inertia2.flange_a")
    _key_set(page, "inertia1", {"J": "$engine_inertia", "w": "$engine_speed_initial"})
    _key_set(page, "clutch1", {"fn_max": "$clutch_torque", "mu_pos": "1"})
    _key_set(page, "inertia2", {"J": "$vehicle_inertia"})
    _tab_to(page, "run-model")
    page.keyboard.press("Enter")
    page.wait_for_function("() => /Run #\\d+ done/.test(document.querySelector('[data-testid=editor-status]').textContent)",
                           timeout=60_000)
    w = _series(page)
    assert w["inertia1.w"][1] == pytest.approx(w["inertia2.w"][1], rel=1e-6)

    # extend, by keyboard: remove the clutch-vehicle connection, add disc, spring, hub, backlash
    _tab_to(page, "wire-clutch1.flange_b-inertia2.flange_a")
    page.keyboard.press("Delete")
    disc, spring, hub, lash = (_key_add(page, k) for k in ("Inertia", "SpringDamper", "Inertia", "ElastoBacklash"))
    for a, b in (("clutch1.flange_b", f"{disc}.flange_a"), (f"{disc}.flange_b", f"{spring}.flange_a"),
                 (f"{spring}.flange_b", f"{hub}.flange_a"), (f"{hub}.flange_b", f"{lash}.flange_a"),
                 (f"{lash}.flange_b", "inertia2.flange_a")):
        _key_connect(page, a, b)
    _key_set(page, disc, {"J": "$disc_inertia"})  # in the diagram's order: each a few Tabs on from the last
    _key_set(page, spring, {"c": "$shaft_stiffness", "d": "$shaft_damping"})
    _key_set(page, hub, {"J": "0.01"})
    _key_set(page, lash, {"c": "1e5", "b": "$backlash"})
    _tab_to(page, "run-model")
    page.keyboard.press("Enter")
    page.wait_for_function(
        "(n) => /Run #\\d+ done/.test(document.querySelector('[data-testid=editor-status]').textContent)"
        " && [...document.querySelectorAll('.model-results input[data-series]')].some(c => c.dataset.series === n)",
        arg=f"{lash}.tau", timeout=60_000)
    _tab_to(page, page.locator("[data-testid^=submit-model-]").first.get_attribute("data-testid"))
    page.keyboard.press("Enter")
    page.wait_for_selector(".model-task .feedback .verdict", timeout=60_000)


def test_phone_views_and_runs_a_saved_model(live_server, course, new_page):
    t_page, _ = _signed_in(new_page, live_server.url, course["teacher"])
    aid = _assignment(t_page, course["id"])
    student = _student(live_server, course)
    page, log = _signed_in(new_page, live_server.url, student, viewport=(390, 844))
    saved = api_json(page, "PUT", f"/assignments/{aid}/model", {"document": BASELINE})
    assert saved["status"] == 200, saved
    _open_editor(page, log, live_server.url, aid)
    page.wait_for_selector("[data-testid=comp-vehicle]")
    no_scroll = "() => document.scrollingElement.scrollWidth <= window.innerWidth"
    assert page.evaluate(no_scroll)
    # the whole diagram is on the screen (it scales to the width)
    box = page.locator("[data-testid=model-canvas]").bounding_box()
    assert box["x"] >= 0 and box["x"] + box["width"] <= 390
    page.locator("[data-testid=comp-clutch]").click()
    assert page.locator("[data-testid='param-clutch-fn_max']").input_value() == "$clutch_torque"
    series = _run(page)
    assert series["engine.w"][1] == pytest.approx(series["vehicle.w"][1], rel=1e-6)
    assert page.evaluate(no_scroll)
    shot(page, "model-editor-phone")


def test_teacher_sets_the_starting_model_students_start_from(live_server, course, new_page):
    t_page, t_log = _signed_in(new_page, live_server.url, course["teacher"])
    aid = _assignment(t_page, course["id"])
    _open_editor(t_page, t_log, live_server.url, aid)  # a teacher lands on the starting model
    assert "starting model" in t_page.locator("h1").inner_text()
    for kind in ("Inertia", "Clutch", "Inertia"):
        t_page.locator(f"[data-testid=palette-{kind}]").click()
    _wire(t_page, "inertia1.flange_b", "clutch1.flange_a")
    _wire(t_page, "clutch1.flange_b", "inertia2.flange_a")
    t_page.locator("[data-testid=save-model]").click()
    t_page.wait_for_function("() => /saved/i.test(document.querySelector('[data-testid=editor-status]').textContent)")
    stored = api_json(t_page, "GET", f"/assignments/{aid}/starting-model")["body"]["document"]
    assert [c["type"] for c in stored["components"]] == ["Inertia", "Clutch", "Inertia"]

    student = _student(live_server, course)
    page, log = _signed_in(new_page, live_server.url, student)
    _open_editor(page, log, live_server.url, aid)
    page.wait_for_selector("[data-testid=comp-clutch1]")
    assert page.locator("[data-testid=model-canvas] .wire").count() == 2
    # work in progress (not valid yet, so not on the server) survives a reload as this browser's draft
    page.locator("[data-testid=palette-Fixed]").click()
    page.wait_for_selector("[data-testid=comp-fixed1]")
    page.wait_for_timeout(400)
    page.reload()
    page.locator("[data-testid=restore-draft]").click()
    page.wait_for_selector("[data-testid=comp-fixed1]")
    # the lab page's Evaluate tab sends the model task to the editor (no text field for it)
    page.goto(f"{live_server.url}/#/assignments/{aid}/evaluate")
    link = page.locator("[data-testid^=model-task-link-]")
    link.first.click()
    page.wait_for_selector("[data-testid=model-editor]")
