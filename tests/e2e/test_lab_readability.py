"""Lab pages that read well, in headless Chromium at 1360x900 and 390x844 (issue 25): matrices as a
heatmap, eigenvalues and a scrolling box of numbers (never a page tens of thousands of pixels tall),
the animation link only where there is an animation, loss powers stacked in one colour per part,
the torque flow as a drawing, equal-scale route plots, no noise or ``null`` in the text."""

from __future__ import annotations

import itertools

import pytest

from tests.e2e.conftest import make_person, shot, sign_in

pytestmark = pytest.mark.e2e
DESKTOP, PHONE = (1360, 900), (390, 844)
SIZES = pytest.mark.parametrize("size", [DESKTOP, PHONE], ids=["desktop", "phone"])
_n = itertools.count(1)


def _student(live_server, new_page, size, lab):
    name = f"reader{next(_n)}"
    make_person(live_server.app, "student", name, "pw-reader-secret")
    page, log = new_page(viewport=size)
    sign_in(page, live_server.url, name, "pw-reader-secret")
    page.goto(f"{live_server.url}/#/sandbox/{lab}/execute")
    page.wait_for_selector("[data-testid=experiment-select]")
    return page


def _run(page, experiment, fill=None, timeout=120_000):
    page.select_option("[data-testid=experiment-select]", experiment)
    view = page.locator(f".experiment[data-experiment={experiment}]")
    view.locator("[data-testid=run]").wait_for()
    for name, value in (fill or {}).items():
        view.locator(f"[name='inputs.{name}']").fill(value)
    view.locator("[data-testid=run]").click()
    view.locator(".downloads").wait_for(timeout=timeout)
    page.wait_for_timeout(300)  # plots drawn
    return view


def _page_height(page):
    return page.evaluate("() => document.documentElement.scrollHeight")


def _no_sideways_scroll(page):
    return page.evaluate("() => document.documentElement.scrollWidth <= window.innerWidth + 1")


@SIZES
def test_matrices_read_as_heatmap_eigenvalues_and_a_scrolling_box(live_server, new_page, size):
    page = _student(live_server, new_page, size, "handling-linear")
    for experiment, bound in (("linearise", 9000 if size == DESKTOP else 11000), ("driver-loop", 12000 if size == DESKTOP else 14000)):
        view = _run(page, experiment)
        card = view.locator("[data-testid^=matrices-]").first
        heat = card.locator("[data-testid=heatmap]")
        fig = heat.evaluate("d => ({type: d.data[0].type, x: d.data[0].x.length, y: d.data[0].y.length, "
                            "text: d.data[0].text[0][0], role: d.getAttribute('role')})")
        assert fig["type"] == "heatmap" and fig["x"] >= 31 and fig["y"] >= 31 and fig["role"] == "figure"
        rows = card.locator("[data-testid=eigenvalues] tbody tr")
        assert rows.count() >= 5
        assert card.locator("[data-testid=eigenvalues] td.states").first.inner_text().strip()
        height = _page_height(page)
        assert height < bound, f"{experiment}: page {height} px tall"
        card.locator("details.matrix-numbers summary").first.click()
        box = card.locator("[data-testid=matrix-numbers]")
        assert box.get_attribute("tabindex") == "0" and box.get_attribute("role") == "region" and box.get_attribute("aria-label")
        assert box.evaluate("b => b.scrollHeight > b.clientHeight")  # the numbers scroll in their box
        assert _page_height(page) < height + 500
        # no state name broken over lines: each row header is one line
        assert box.evaluate("b => [...b.querySelectorAll('tbody th')].every(th => th.getBoundingClientRect().height < 30)")
        assert _no_sideways_scroll(page)
    # driver-loop: one dslin.mat per system, named after it
    links = view.locator("[data-testid^=matrix-mat-]")
    assert links.count() == 3
    with page.expect_download() as dl:
        links.nth(1).click()
    assert dl.value.suggested_filename.startswith("dslin_T_p_") and dl.value.suggested_filename.endswith("_s.mat")
    shot(page, f"matrices-{size[0]}")
