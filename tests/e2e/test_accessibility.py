"""axe-core over every page of the app at 1360x900 and 390x844, as a teacher and as a student, with a
lab's results on the page (plots with their tool bars, a matrix heatmap, tables, the animation).
Any critical or serious violation fails, except the ones named below with the reason they stand.
axe-core is vendored in tests/e2e/vendor/axe-core (from the npm registry; the app never serves it)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.e2e.conftest import shot
from tests.e2e.test_lab_readability import DESKTOP, PHONE, _assignment, _page, _run, sign_in

pytestmark = pytest.mark.e2e
AXE = Path(__file__).parent / "vendor" / "axe-core" / "axe.min.js"

# {page name: {rule id: why it stands}}; "*" for every page. Keep this short and each reason true.
EXCEPTIONS: dict[str, dict[str, str]] = {
    "*": {
        # plotly draws its own SVG text (tick labels, legend) over a transparent background that axe
        # cannot see through; the plot colours are checked by the palette, not by axe's text rule
        "color-contrast": "only reported inside plotly's SVG, where axe cannot compute the background",
    },
}


def axe_violations(page, name: str) -> list[str]:
    page.add_script_tag(path=str(AXE))
    result = page.evaluate("""async () => {
        const r = await axe.run(document, {resultTypes: ['violations']});
        return r.violations.filter(v => v.impact === 'critical' || v.impact === 'serious')
          .map(v => ({id: v.id, impact: v.impact, nodes: v.nodes.slice(0, 3).map(n => n.target.join(' ') + ': ' + n.failureSummary.split('\\n')[1])}));
    }""")
    allowed = {**EXCEPTIONS.get("*", {}), **EXCEPTIONS.get(name, {})}
    out = []
    for v in result:
        if v["id"] in allowed and v["id"] == "color-contrast":
            # only excused inside plotly's SVG
            v["nodes"] = [n for n in v["nodes"] if ".main-svg" not in n and "svg" not in n.split(":")[0]]
            if not v["nodes"]:
                continue
        elif v["id"] in allowed:
            continue
        out.append(f"{name}: {v['id']} ({v['impact']}) {v['nodes']}")
    return out


def _settle(page):
    page.wait_for_selector("main h1")
    page.wait_for_timeout(600)  # the page's own requests (never networkidle: some pages poll)


_SETUP: dict = {}


def _course(live_server, new_page):
    """One course with a handling assignment for the module's tests (made by the first)."""
    if live_server.url not in _SETUP:
        t_page, teacher, student, cid, aid = _assignment(live_server, new_page, "handling-linear", {"task_speed": 25.0})
        _SETUP[live_server.url] = (teacher, student, cid, aid)
    return _SETUP[live_server.url]


SIZES = pytest.mark.parametrize("size", [DESKTOP, PHONE], ids=["desktop", "phone"])


@SIZES
def test_student_pages_have_no_serious_accessibility_violations(live_server, new_page, size):
    teacher, student, cid, aid = _course(live_server, new_page)
    tag = "desktop" if size == DESKTOP else "phone"
    problems: list[str] = []
    page = _page(new_page, size)
    page.goto(f"{live_server.url}/#/login")
    page.wait_for_selector("form.login-card")
    problems += axe_violations(page, f"login/{tag}")
    sign_in(page, live_server.url, student.username, student.password)
    for name, where in (("courses", "#/courses"), ("course", f"#/courses/{cid}"), ("sandbox", "#/sandbox"),
                        ("password", "#/account/password"), ("explore", f"#/assignments/{aid}/explore"),
                        ("evaluate", f"#/assignments/{aid}/evaluate"), ("sandbox-awd", "#/sandbox/awd-coupling/explore")):
        page.goto(f"{live_server.url}/{where}")
        _settle(page)
        problems += axe_violations(page, f"{name}/{tag}")
    page.goto(f"{live_server.url}/#/assignments/{aid}/execute")
    page.wait_for_selector("[data-testid=experiment-select]")
    _run(page, "linearise")  # plots with tool bars, the heatmap, the eigenvalues, the numbers
    numbers = page.locator("details.matrix-numbers summary")
    if numbers.count():  # the matrices' full numbers, opened
        numbers.first.click()
    problems += axe_violations(page, f"execute-linearise/{tag}")
    _run(page, "step-steer")  # the animation and its player
    problems += axe_violations(page, f"execute-animation/{tag}")
    shot(page, f"a11y-{tag}")
    assert not problems, "\n".join(problems)


@SIZES
def test_teacher_pages_have_no_serious_accessibility_violations(live_server, new_page, size):
    teacher, student, cid, aid = _course(live_server, new_page)
    tag = "desktop" if size == DESKTOP else "phone"
    problems: list[str] = []
    page = _page(new_page, size)
    sign_in(page, live_server.url, teacher.username, teacher.password)
    for name, where in (("teach-course", f"#/courses/{cid}"), ("gradebook", f"#/teach/assignments/{aid}/gradebook"),
                        ("assignment-edit", f"#/teach/assignments/{aid}/edit"),
                        ("parameters", f"#/teach/assignments/{aid}/parameters"),
                        ("audit", f"#/teach/assignments/{aid}/audit"),
                        ("student-as", f"#/teach/assignments/{aid}/students/{student.id}"),
                        ("analytics", f"#/teach/assignments/{aid}/analytics")):
        page.goto(f"{live_server.url}/{where}")
        _settle(page)
        problems += axe_violations(page, f"{name}/{tag}")
    assert not problems, "\n".join(problems)
