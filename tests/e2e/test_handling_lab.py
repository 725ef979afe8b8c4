"""The handling lab in the browser: Bode diagrams on a log frequency axis with two models and two
speeds overlaid, a pole map drawn as markers, the dslin.mat download link, and the car-from-behind
animation of the step steer showing roll."""

from __future__ import annotations

import itertools

import pytest

from tests.e2e.conftest import make_person, shot, sign_in

pytestmark = pytest.mark.e2e
_n = itertools.count(1)


@pytest.fixture
def page(live_server, new_page):
    name = f"handler{next(_n)}"
    make_person(live_server.app, "student", name, "pw-handling-secret")
    page, _log = new_page()
    sign_in(page, live_server.url, name, "pw-handling-secret")
    page.goto(f"{live_server.url}/#/sandbox/handling-linear/execute")
    page.wait_for_selector("[data-testid=experiment-select]")
    return page


def _choose(page, experiment: str):
    page.select_option("[data-testid=experiment-select]", experiment)
    page.wait_for_selector(f".experiment[data-experiment={experiment}] [data-testid=run]")
    return page.locator(f".experiment[data-experiment={experiment}]")


def test_bicycle_bode_overlay_on_log_axes_and_pole_map(page):
    view = _choose(page, "bicycle")
    view.locator("[data-testid=run]").click()
    page.wait_for_function("""() => { const d = document.querySelector('.experiment[data-experiment=bicycle] [data-testid=plot-yaw_phase]');
                                      return d && d.data && d.data.length === 4; }""", timeout=60_000)
    fig = page.evaluate("""() => { const d = document.querySelector('.experiment[data-experiment=bicycle] [data-testid=plot-yaw_phase]');
                                   return {type: d.layout.xaxis.type, names: d.data.map(t => t.name), n: d.data.map(t => t.x.length),
                                           last: d.data.map(t => t.y[t.y.length - 1])}; }""")
    assert fig["type"] == "log"
    assert any("complex 20 m/s" in n for n in fig["names"]) and any("bicycle 30 m/s" in n for n in fig["names"])
    assert min(fig["n"]) >= 100
    assert min(fig["last"]) < -180  # the complex model's phase is unwrapped past -180 deg
    poles = page.evaluate("""() => { const d = document.querySelector('.experiment[data-experiment=bicycle] [data-testid=plot-poles]');
                                     return d.data.map(t => t.mode); }""")
    assert poles and set(poles) == {"markers"}
    # the overlaid datasets share a name: one CSV link each, by index, and each downloads
    link = view.locator("[data-testid=csv-all-bode-1]")
    assert "dataset=1" in link.get_attribute("href")
    with page.expect_download() as dl:
        link.click()
    with open(dl.value.path(), encoding="utf-8") as fh:
        header = fh.readline()
    assert header.startswith("frequency [rad/s],yaw_rate_magnitude [dB]")
    shot(page, "handling-bicycle")


def test_linearise_offers_dslin_mat(page):
    view = _choose(page, "linearise")
    view.locator("[data-testid=run]").click()
    page.wait_for_selector(".experiment[data-experiment=linearise] [data-testid=mat-0]", timeout=60_000)
    href = view.locator("[data-testid=mat-0]").get_attribute("href")
    assert "format=mat" in href
    with page.expect_download() as dl:
        view.locator("[data-testid=mat-0]").click()
    assert dl.value.suggested_filename == "dslin.mat"
    with open(dl.value.path(), "rb") as fh:
        head = fh.read(20)
    assert head[:4] == b"\x33\x00\x00\x00"  # MATLAB v4 text matrix (Aclass), as Dymola writes it


def test_step_steer_animation_shows_roll(page):
    view = _choose(page, "step-steer")
    view.locator("[data-testid=run]").click()
    page.wait_for_selector(".experiment[data-experiment=step-steer] canvas.anim-canvas", timeout=60_000)
    scrub = view.locator("[data-testid=anim-scrub]")
    scrub.fill("0")
    page.wait_for_timeout(100)
    roll0 = float(view.locator("[data-testid=animation] .anim-stage").get_attribute("data-roll"))
    scrub.fill("800")
    page.wait_for_timeout(200)
    roll = float(view.locator("[data-testid=animation] .anim-stage").get_attribute("data-roll"))
    assert abs(roll0) < 1e-6 and roll > 0.2  # a left step: the body rolls, left side up
    shot(page, "handling-step-steer")
