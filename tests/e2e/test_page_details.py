"""The small things a student or teacher sees on the pages (issue 14, item 16), checked in the
browser: numbers and their units on one line, no cut titles, names instead of ids, no settings."""

from __future__ import annotations

import itertools

import pytest

from tests.conftest import enrol
from tests.e2e.conftest import make_person, sign_in
from tests.e2e.test_course_flow import api_json

pytestmark = pytest.mark.e2e
_n = itertools.count(1)


def test_formatting_and_plot_titles(live_server, new_page):
    name = f"details_s{next(_n)}"
    make_person(live_server.app, "student", name, "pw-details-secret")
    page, _ = new_page()
    sign_in(page, live_server.url, name, "pw-details-secret", next_hash="/sandbox/e2e-driveline/explore")
    page.wait_for_selector("#panel-explore svg.diagram")
    assert "from the engine to the road" not in page.locator("#panel-explore").inner_text()
    got = page.evaluate("""async () => {
        const f = await import('/js/format.js');
        const p = await import('/js/plots.js');
        const { tableCard } = await import('/js/views/lab.js');
        const long = { name: 'a2', unit: 'rad/s^2', label: 'vehicle acceleration at the clutch', values: [0, 1] };
        const runs = [{ label: '#1', data: { datasets: [{ name: 'time', x: { name: 'time', unit: 's', values: [0, 1] }, series: [long] }] } }];
        const fig = (width) => p.buildFigure({ id: 'a', title: 'Vehicle acceleration', dataset: 'time', y: ['a2'], y2: [] }, runs, { width }).layout;
        const table = tableCard({ name: 'checks', columns: ['state', 'condition', 'margin'], units: ['-', '-', '-'],
                                  rows: [['laden', 'braking rate', 0.1], ['unladen', 'adhesion', -0.02]] }, null, null);
        return { score: f.fmtScore(0.571), due: f.dueText(null), units: [f.unitText('kg m^2'), f.unitText('kg*m^2')],
                 value: f.withUnit(12.5, 'N*m'),
                 axis: [fig(800).yaxis.title.text, fig(380).yaxis.title.text],
                 heads: [...table.querySelectorAll('thead th')].map((th) => th.textContent) };
    }""")
    assert got["score"] == "57.1\u00a0%"
    assert got["due"] == "no due date"
    assert got["units"] == ["kg·m²", "kg·m²"]
    assert got["value"] == "12.5\u00a0N·m"
    for text in got["axis"]:  # never cut, on two lines when long
        assert "…" not in text and text.replace("<br>", " ") == "vehicle acceleration at the clutch [rad/s²]", text
        assert max(len(part) for part in text.split("<br>")) <= 30, text
    assert got["heads"] == ["State", "Condition", "Margin [–]"], got["heads"]

    # run labels: a switch that is off is not written out as "false"
    page.goto(f"{live_server.url}/#/sandbox/e2e-driveline/execute")
    page.click("[data-testid=run]")
    page.wait_for_function("() => { const c = document.querySelector('.runs input[type=checkbox]'); return c && !c.disabled; }")
    label = page.locator(".runs li").first.inner_text()
    assert "false" not in label and "With backlash" not in label, label


def test_course_and_gradebook_name_things_as_people_do(live_server, new_page):
    import labs
    from backend.db.tables import Course

    k = next(_n)
    teacher = make_person(live_server.app, "teacher", f"details_t{k}", "pw-details-secret")
    with live_server.app.state.sessionmaker() as db:
        course = Course(code=f"SD{k:04d}", title="Details course")
        db.add(course)
        db.commit()
        course_id = course.id
    enrol(live_server.app, course_id, teacher, "teacher")
    page, _ = new_page()
    sign_in(page, live_server.url, teacher.username, teacher.password)
    res = api_json(page, "POST", f"/courses/{course_id}/assignments", {"lab": "e2e-driveline", "title": "Start"})
    assert res["status"] == 201, res
    aid = res["body"]["id"]
    student = make_person(live_server.app, "student", f"details_s{k}b", "pw-details-secret")
    enrol(live_server.app, course_id, student, "student")

    page.goto(f"{live_server.url}/#/courses/{course_id}")
    page.wait_for_selector("main table.data tbody tr")
    row = page.locator("main table.data tbody tr").first.inner_text()
    assert labs.registry()["e2e-driveline"].title in row and "e2e-driveline" not in row, row

    page.goto(f"{live_server.url}/#/teach/assignments/{aid}/gradebook")
    page.wait_for_selector("[data-testid=gradebook]")
    page.wait_for_function("(code) => document.querySelector('.breadcrumb').textContent.includes(code)", arg=f"SD{k:04d}")
    heads = page.locator("[data-testid=gradebook] thead th").all_inner_texts()
    assert [h.replace("\u00a0", " ") for h in heads[3:5]] == ["Task 1", "Task 2"], heads
    assert "no due date" in page.locator("main").inner_text() and "due no due date" not in page.locator("main").inner_text()
    assert page.locator(".task-legend li").count() == 2

    # a sweep says its total simulated time next to the duration, in seconds, not as a setting
    page.goto(f"{live_server.url}/#/sandbox/clutch-start/execute")
    page.wait_for_selector("[data-testid=experiment-select]")
    page.select_option("[data-testid=experiment-select]", "sweep")
    hint = page.locator(".experiment[data-experiment=sweep] [data-testid=sweep-total]").inner_text()
    limit = live_server.app.state.settings.max_sim_duration_s
    assert f"≤ {limit:g} s in total" in hint, hint
