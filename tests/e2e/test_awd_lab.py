"""The awd-coupling lab page: the split-friction corner runs in the sandbox, its plots are drawn
and the car-route animation shows the car on its route, with wheel slip read from the run."""

from __future__ import annotations

import pytest

from tests.e2e.conftest import make_person, shot, sign_in

pytestmark = pytest.mark.e2e


def test_split_mu_corner_with_the_car_route_animation(live_server, new_page):
    make_person(live_server.app, "student", "awdstudent", "pw-awd-secret")
    page, log = new_page()
    sign_in(page, live_server.url, "awdstudent", "pw-awd-secret")
    page.goto(f"{live_server.url}/#/sandbox/awd-coupling/execute")
    page.wait_for_selector("[data-testid=experiment-select]")
    page.select_option("[data-testid=experiment-select]", "split-mu-corner")
    page.locator("[data-testid=run]:visible").click()
    page.wait_for_function(
        "() => { const d = document.querySelector('[data-testid=plot-coupling_speeds]:not([hidden])');"
        " return d && d.data && d.data.length >= 2 && d.data[0].x.length > 100; }", timeout=120_000)
    assert page.locator("canvas.anim-canvas").count() == 1
    stage = page.locator(".anim-stage")
    page.locator("[data-testid=anim-scrub]").fill("0")
    page.wait_for_timeout(150)
    slip_start = float(stage.get_attribute("data-max-slip"))
    # scrub through the run: somewhere on the patch a wheel slips more than at the start
    most = slip_start
    for frac in (0.3, 0.4, 0.5, 0.6, 0.7):
        n = page.locator("[data-testid=anim-scrub]").get_attribute("max")
        page.locator("[data-testid=anim-scrub]").fill(str(int(float(n) * frac)))
        page.wait_for_timeout(100)
        most = max(most, float(stage.get_attribute("data-max-slip")))
    assert most > slip_start
    shot(page, "awd-split-mu-corner")
