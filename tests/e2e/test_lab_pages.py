"""The lab page generated from declarations alone: two synthetic labs (driveline, vehicle top view)
run in the sandbox through the real backend; plots hold data, the animation advances and moves the
time cursor, a bad input is shown next to its field, back/forward and deep links work."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from tests.e2e.conftest import make_person, shot, sign_in

pytestmark = pytest.mark.e2e
_n = itertools.count(1)


@pytest.fixture
def signed_in(live_server, new_page):
    name = f"sandboxer{next(_n)}"
    make_person(live_server.app, "student", name, "pw-sandbox-secret")
    page, log = new_page()
    sign_in(page, live_server.url, name, "pw-sandbox-secret")
    return page


def plot_points(page, testid: str) -> list[int]:
    return page.evaluate(
        "(id) => { const d = document.querySelector(`[data-testid=${id}]`); return d && d.data ? d.data.map(t => t.x.length) : []; }",
        testid)


def test_driveline_lab_in_the_sandbox(live_server, signed_in):
    page = signed_in
    page.goto(f"{live_server.url}/#/sandbox")
    page.click("text=Clutch start (browser-test lab)")
    page.wait_for_selector("#panel-explore .katex")
    assert page.locator("#panel-explore svg.diagram .component").count() == 4
    shot(page, "sandbox-explore")

    page.get_by_role("tab", name="Execute").click()
    page.wait_for_url("**/#/sandbox/e2e-driveline/execute")
    # every parameter is editable in the sandbox, with its unit
    field = page.locator("#panel-execute .field[data-name=vehicle_inertia]")
    assert "kg·m²" in field.inner_text()
    # a bad value: the client refuses it next to the field
    duration = page.locator("#panel-execute .field[data-name=duration] input")
    duration.fill("abc")
    page.click("[data-testid=run]")
    assert "number" in page.locator("#panel-execute .field[data-name=duration] .field-error").inner_text()
    # out of bounds: the server's 422 names the field, shown next to it
    duration.fill("25")
    page.click("[data-testid=run]")
    page.wait_for_selector("#panel-execute .field[data-name=duration].invalid")
    duration.fill("1.5")
    page.click("[data-testid=run]")
    page.wait_for_function("() => { const d = document.querySelector('[data-testid=plot-speeds]'); return d && d.data && d.data.length === 2; }")
    assert all(n > 10 for n in plot_points(page, "plot-speeds"))
    assert page.locator("[data-testid=metrics] tr[data-metric=shuffle_frequency]").inner_text().count("rigid shaft") == 1
    lockup = page.locator("[data-testid=metrics] tr[data-metric=lockup_time] td.num").inner_text()
    assert lockup.strip() and lockup.strip() != "—"

    # the animation plays and the time cursor on the plots follows
    page.click("[data-testid=anim-play]")
    page.wait_for_function("() => Number(document.querySelector('.player').dataset.time) > 0.05")
    page.click("[data-testid=anim-play]")  # pause
    cursor = page.evaluate("() => { const d = document.querySelector('[data-testid=plot-speeds]'); return d.layout.shapes.map(s => s.x0); }")
    assert cursor and cursor[0] > 0.0
    # scrub
    page.locator("[data-testid=anim-scrub]").fill("800")
    t = float(page.locator(".player").get_attribute("data-time"))
    assert 1.1 < t < 1.3

    # a second run overlays the first
    page.locator("#panel-execute .field[data-name=clutch_torque] input").fill("180")
    page.click("[data-testid=run]")
    page.wait_for_function("() => document.querySelectorAll('.runs input[type=checkbox]').length === 2")
    # Run stays focusable while busy: it is aria-disabled, not disabled, until the run has ended
    page.wait_for_function("() => !document.querySelector('[data-testid=run]').hasAttribute('aria-disabled')")
    page.locator(".runs input[type=checkbox]").nth(1).check()
    page.wait_for_function("() => { const d = document.querySelector('[data-testid=plot-speeds]'); return d && d.data && d.data.length === 4; }")
    shot(page, "sandbox-execute")

    # downloads point at the run's data with the plotted signals only
    href = page.locator("[data-testid=csv-plotted-time]").get_attribute("href")
    assert "format=csv" in href and "signals=omega_1%2Comega_2" in href
    with page.expect_download() as dl:
        page.click("[data-testid=csv-plotted-time]")
    text = Path(dl.value.path()).read_text(encoding="utf-8")
    assert "omega_1" in text.splitlines()[0]

    # back / forward between tabs, and a deep link
    page.get_by_role("tab", name="Evaluate").click()
    page.wait_for_url("**/evaluate")
    page.go_back()
    page.wait_for_url("**/execute")
    assert page.get_by_role("tab", name="Execute").get_attribute("aria-selected") == "true"
    page.goto(f"{live_server.url}/#/sandbox/e2e-driveline/evaluate")
    page.wait_for_selector("#panel-evaluate .task")
    assert page.locator("#panel-evaluate .task").count() == 2
    # keyboard: arrow keys move between tabs
    page.get_by_role("tab", name="Evaluate").focus()
    page.keyboard.press("ArrowLeft")
    page.wait_for_url("**/execute")


def test_vehicle_topview_lab_in_the_sandbox(live_server, signed_in):
    page = signed_in
    page.goto(f"{live_server.url}/#/sandbox/e2e-topview/execute")
    page.click("[data-testid=run]")
    page.wait_for_function("() => { const d = document.querySelector('[data-testid=plot-speed]'); return d && d.data && d.data.length === 2; }")
    assert all(n > 10 for n in plot_points(page, "plot-speed"))
    page.locator("[data-testid=anim-scrub]").fill("400")
    page.wait_for_timeout(200)
    shot(page, "sandbox-topview")
    assert page.locator("canvas.anim-canvas").count() == 1


def _real_labs():
    import labs
    from tests.e2e.synthetic_labs import LABS

    synthetic = {lab.id for lab in LABS}
    return [lab_id for lab_id in labs.registry() if lab_id not in synthetic]


@pytest.mark.parametrize("lab_id", _real_labs())
def test_every_lab_appears_from_its_declarations(live_server, signed_in, lab_id):
    """Each installed lab: Explore renders, the first experiment runs with defaults and is plotted."""
    import labs

    lab = labs.registry()[lab_id]
    exp = lab.experiments[0]
    page = signed_in
    page.goto(f"{live_server.url}/#/sandbox/{lab_id}/explore")
    page.wait_for_selector("#panel-explore .prose")
    shot(page, f"lab-{lab_id}-explore")
    page.get_by_role("tab", name="Execute").click()
    page.wait_for_selector("[data-testid=run]")
    page.click("[data-testid=run]")
    first = exp.plots[0].id if exp.plots else None
    page.wait_for_function(
        "() => document.querySelector('.results .plot') && document.querySelector('.results .plot').data", timeout=60_000)
    if first:
        counts = plot_points(page, f"plot-{first}")
        assert counts and max(counts) > 10, counts
    if exp.animation:
        page.locator("[data-testid=anim-scrub]").fill("500")
        page.wait_for_timeout(150)
    shot(page, f"lab-{lab_id}-execute")
    page.get_by_role("tab", name="Evaluate").click()
    assert page.locator("#panel-evaluate .task").count() == len(lab.tasks)


def test_driveline_shows_the_declared_speeds_and_never_derives_them(live_server, signed_in):
    """omega_1 = 200, omega_2 = 0 at t = 0 drawn as 200 and 0; with angles alone no speed is made up."""
    page = signed_in
    page.goto(f"{live_server.url}/#/sandbox")
    page.wait_for_selector("main h1")
    texts = page.evaluate("""async () => {
        const { driveline } = await import('/js/anim/driveline.js');
        const drawn = [];
        const fillText = CanvasRenderingContext2D.prototype.fillText;
        CanvasRenderingContext2D.prototype.fillText = function (t, ...rest) { drawn.push(String(t)); return fillText.call(this, t, ...rest); };
        const times = [0, 0.1, 0.2];
        const angles = { angle_engine: { values: [0, 19.99, 39.99] }, angle_vehicle: { values: [0, 0.0065, 0.026] } };
        const run = (roles) => {
            drawn.length = 0;
            const host = document.createElement('div');
            host.style.width = '700px';
            document.querySelector('main').append(host);
            const a = driveline(host, { times, roles, options: {} });
            a.draw(0);
            a.destroy(); host.remove();
            return drawn.filter((t) => t.startsWith('ω')).slice(0, 2);
        };
        const withSpeeds = run({ ...angles, omega_engine: { values: [200, 200, 200] }, omega_vehicle: { values: [0, 0.13, 0.26] } });
        const anglesOnly = run(angles);
        CanvasRenderingContext2D.prototype.fillText = fillText;
        return { withSpeeds, anglesOnly };
    }""")
    assert texts == {"withSpeeds": ["ω = 200 rad/s", "ω = 0 rad/s"], "anglesOnly": []}, texts
