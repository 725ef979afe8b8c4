"""Layout that must hold on a desktop and on a 390 px phone: long one-word titles wrap, display
equations stay inside lists and scroll in their own box, the new-assignment form is usable."""

from __future__ import annotations

import itertools

import pytest

from tests.conftest import enrol
from tests.e2e.conftest import make_person, shot, sign_in
from tests.e2e.test_course_flow import api_json

pytestmark = pytest.mark.e2e
_n = itertools.count(1)
PHONE = (390, 844)
DESKTOP = (1360, 900)
LONG = "Fahrzeugdynamik" * 12  # 180 characters, one word


def overflow(page) -> int:
    """How many px the page is wider than the window (0: nothing sticks out)."""
    return page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth")


@pytest.fixture
def teacher_course(live_server, new_page):
    from backend.db.tables import Course

    k = next(_n)
    teacher = make_person(live_server.app, "teacher", f"layout_t{k}", "pw-layout-secret")
    with live_server.app.state.sessionmaker() as db:
        course = Course(code=f"LONG-{k}", title=LONG)
        db.add(course)
        db.commit()
        course_id = course.id
    enrol(live_server.app, course_id, teacher, "teacher")
    return teacher, course_id


def test_a_long_one_word_title_wraps_everywhere(live_server, new_page, teacher_course):
    teacher, course_id = teacher_course
    for size in (DESKTOP, PHONE):
        page, _ = new_page(viewport=size)
        sign_in(page, live_server.url, teacher.username, teacher.password)
        if size == DESKTOP:
            res = api_json(page, "POST", f"/courses/{course_id}/assignments", {"lab": "e2e-driveline", "title": LONG})
            assert res["status"] == 201, res
            aid = res["body"]["id"]
        for where in ("#/courses", f"#/courses/{course_id}", f"#/teach/assignments/{aid}/gradebook",
                      f"#/teach/assignments/{aid}/edit"):
            page.goto(f"{live_server.url}/{where}")
            page.wait_for_selector("main h1")
            page.wait_for_load_state("networkidle")
            assert overflow(page) <= 0, (size, where, overflow(page))
        shot(page, f"long-title-{size[0]}")


MARKDOWN_LIST = """1. First step.
2. Second step.
3. A step with an equation:

   $$\\omega_0 = \\sqrt{\\frac{c\\,(J_1 + J_2)}{J_1 J_2}}, \\qquad f = \\frac{\\omega_0}{2\\pi}, \\qquad
   \\zeta = \\frac{d}{2\\sqrt{c\\,J_1 J_2/(J_1 + J_2)}} + \\frac{d}{2\\sqrt{c\\,J_1 J_2/(J_1 + J_2)}}$$

   Compare it.
4. Fourth step.
5. Fifth step.
"""


def test_display_equations_stay_in_lists_and_scroll_in_their_box_on_a_phone(live_server, new_page):
    name = f"layout_s{next(_n)}"
    make_person(live_server.app, "student", name, "pw-layout-secret")
    page, _ = new_page(viewport=PHONE)
    sign_in(page, live_server.url, name, "pw-layout-secret", next_hash="/sandbox/e2e-driveline/explore")
    page.wait_for_selector("#panel-explore .katex")
    items = page.evaluate("""async (src) => {
        const { markdownToHtml } = await import('/js/markdown.js');
        const host = document.createElement('div');
        host.className = 'prose';
        host.innerHTML = markdownToHtml(src);
        document.querySelector('#panel-explore article').append(host);
        const lis = [...host.querySelectorAll(':scope > ol > li')];
        const eq = host.querySelector('.katex-display');
        return { lists: host.querySelectorAll('ol').length, items: lis.length,
                 eqInThird: !!(lis[2] && lis[2].contains(eq)),
                 eqBox: eq.getBoundingClientRect().right <= host.getBoundingClientRect().right + 0.5,
                 eqScrolls: eq.scrollWidth > eq.clientWidth && getComputedStyle(eq).overflowX === 'auto' };
    }""", MARKDOWN_LIST)
    assert items == {"lists": 1, "items": 5, "eqInThird": True, "eqBox": True, "eqScrolls": True}, items
    assert overflow(page) <= 0
    shot(page, "phone-display-equation")


def test_new_assignment_form_on_a_phone_and_a_desktop(live_server, new_page, teacher_course):
    teacher, course_id = teacher_course
    for size in (DESKTOP, PHONE):
        page, _ = new_page(viewport=size)
        sign_in(page, live_server.url, teacher.username, teacher.password,
                next_hash=f"/teach/courses/{course_id}/assignments/new")
        page.wait_for_selector("table.overrides tbody tr")
        page.select_option("#as-lab", "e2e-driveline")
        page.wait_for_selector("tr[data-param=engine_inertia]")
        fits = page.evaluate("""() => {
            const sel = document.querySelector('#as-lab');
            const probe = document.createElement('span');
            probe.style.cssText = 'position:absolute;visibility:hidden;white-space:nowrap;font:' + getComputedStyle(sel).font;
            document.body.append(probe);
            const widest = Math.max(...[...sel.options].map(o => { probe.textContent = o.text; return probe.getBoundingClientRect().width; }));
            probe.remove();
            return { widest, select: sel.offsetWidth, title: document.querySelector('#as-title').offsetWidth,
                     form: sel.closest('.form-grid').clientWidth };
        }""")
        if size == DESKTOP:  # lab and title show their whole text
            assert fits["select"] >= fits["widest"] + 20 and fits["title"] >= fits["select"], fits
        else:  # on a phone they take the whole width of the form
            assert fits["select"] >= fits["form"] - 1 and fits["title"] >= fits["form"] - 1, fits
        row = page.locator("tr[data-param=engine_inertia]")
        # "lab range": no value, high or step to fill in
        assert row.locator("select").input_value() == "default"
        assert row.locator("input:visible").count() == 0
        assert row.locator("input[id$='-st']").input_value() == ""
        # an own range: low, high and step, each wide enough to type in; step starts at the lab's
        row.locator("select").select_option("range")
        widths = row.locator("input:visible").evaluate_all("els => els.map(e => e.getBoundingClientRect().width)")
        assert len(widths) == 3 and min(widths) >= 60, widths
        spec = next(p for p in api_json(page, "GET", "/labs/e2e-driveline", None)["body"]["parameters"]
                    if p["name"] == "engine_inertia")
        assert float(row.locator("input[id$='-st']").input_value()) == pytest.approx(spec["gen"]["step"])
        assert overflow(page) <= 0, (size, overflow(page))
        shot(page, f"new-assignment-{size[0]}")
