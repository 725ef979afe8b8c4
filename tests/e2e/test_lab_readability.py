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


def _page(new_page, size=DESKTOP):
    page, _log = new_page(viewport=size)
    return page


def _student(live_server, new_page, size, lab):
    name = f"reader{next(_n)}"
    make_person(live_server.app, "student", name, "pw-reader-secret")
    page = _page(new_page, size)
    sign_in(page, live_server.url, name, "pw-reader-secret")
    page.goto(f"{live_server.url}/#/sandbox/{lab}/execute")
    page.wait_for_selector("[data-testid=experiment-select]")
    return page


def _run(page, experiment, fill=None, timeout=120_000):
    page.select_option("[data-testid=experiment-select]", experiment)
    view = page.locator(f".experiment[data-experiment={experiment}]")
    view.locator("[data-testid=run]").wait_for()
    for name, value in (fill or {}).items():
        field = view.locator(f".inputs-card [data-name={name}]")
        if field.locator("select").count():
            field.locator("select").select_option(value)
        else:
            field.locator("input").fill(value)
    view.locator("[data-testid=run]").click()
    page.wait_for_function("v => / done/.test(v.querySelector('.status').textContent)", arg=view.element_handle(), timeout=timeout)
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
    # page budgets, measured heights + ~10 % (before: 12,785 and 40,901 px on the desktop, state names one
    # letter per line). Measured in headless Chromium after each run (sandbox, all parameters editable):
    # desktop linearise 7,596, driver-loop 7,352; phone 8,565 and 7,883 px. The phone's driver loop was
    # 15,329 px: the lab's instructions 3,878 (now folded on a phone), three 31-state systems in three
    # matrix cards of 1,236 each (now one card with a System choice, 1,352), 18 metrics 1,328 (now
    # behind "All 18 metrics" on a phone); linearise's four model-variant switches were 516 px of its
    # inputs on a phone (now one group, folded there).
    budgets = {"linearise": 8400 if size == DESKTOP else 9400, "driver-loop": 8100 if size == DESKTOP else 8700}
    for experiment, bound in budgets.items():
        view = _run(page, experiment)
        folded = size == PHONE  # the long parts are folded on a phone, open on a wide screen
        if experiment == "linearise":
            switches = view.locator("[data-testid=switch-group]")
            assert switches.evaluate("d => d.open") is not folded
            assert switches.locator("summary").inner_text() == "4 switches: all on"
        else:
            assert view.locator("[data-testid=metrics-all]").evaluate("d => d.open") is not folded
            assert view.locator("[data-testid=metrics-all] summary").inner_text() == "All 18 metrics"
            assert view.locator("[data-testid^=matrices-]").count() == 1  # one card, a system at a time
        assert page.locator("details.text-card").evaluate("d => d.open") is not folded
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
        assert not view.locator("[data-testid=to-animation]").is_visible()  # this experiment has no animation
    # driver-loop: the systems one at a time; the eigenvalues follow the choice
    first = card.locator("[data-testid=eigenvalues] tbody").inner_text()
    card.locator("[data-testid=system-select]").select_option(label="T_p 0.2 s")
    assert card.locator("[data-testid=eigenvalues] tbody").inner_text() != first
    assert "T_p 0.2 s" in card.locator("[data-testid=eigenvalues]").locator("..").get_attribute("aria-label")
    # one dslin.mat per system, named after it
    links = view.locator("[data-testid^=matrix-mat-]")
    assert links.count() == 3
    with page.expect_download() as dl:
        links.nth(1).click()
    assert dl.value.suggested_filename.startswith("dslin_T_p_") and dl.value.suggested_filename.endswith("_s.mat")
    shot(page, f"matrices-{size[0]}")


def test_the_animation_link_comes_with_an_animation(live_server, new_page):
    page = _student(live_server, new_page, DESKTOP, "handling-linear")
    page.select_option("[data-testid=experiment-select]", "step-steer")
    assert not page.locator("[data-testid=to-animation]:visible").count()  # before a run: nothing to go to
    view = _run(page, "step-steer")
    link = view.locator("[data-testid=to-animation]")
    link.wait_for(state="visible")
    link.click()
    assert page.evaluate("() => document.activeElement.dataset.testid") == "anim-play"


SHORT_CYCLE = {"cycle": "custom", "custom_time": "0, 8, 20, 28", "custom_speed": "0, 9, 9, 0"}


def _figure(view, plot_id):
    return view.locator(f"[data-testid=plot-{plot_id}]").evaluate(
        "d => ({data: d.data.map(t => ({name: t.name, type: t.type, stack: t.stackgroup || null, yaxis: t.yaxis || 'y',"
        " colour: t.line && t.fillcolor ? t.line.color : (t.line ? t.line.color : t.marker.color), series: t.meta && t.meta.series,"
        " n: (t.y || []).length})), axes: Object.keys(d.layout).filter(k => k.startsWith('yaxis'))})")


def test_loss_powers_stacked_one_colour_per_part_and_bars_per_run(live_server, new_page):
    page = _student(live_server, new_page, DESKTOP, "awd-coupling")
    view = _run(page, "urban-cycle", {**SHORT_CYCLE, "coupling_mode": "off"})
    powers = _figure(view, "loss_powers")
    assert len(powers["data"]) >= 10 and all(t["stack"] for t in powers["data"])
    colours = [t["colour"] for t in powers["data"]]
    assert len(set(colours)) == len(colours)  # 10 parts, 10 colours
    energies = {t["series"]: t["colour"] for t in _figure(view, "energies")["data"]}
    for t in powers["data"]:  # a part has one colour in every plot: P_gearbox and E_gearbox alike
        assert energies["E_" + t["series"][2:]] == t["colour"]
    bars = _figure(view, "energy_parts")
    assert [t["type"] for t in bars["data"]] == ["bar"]
    assert bars["data"][0]["colour"] == [energies["E_" + t["series"][2:]] for t in powers["data"]]
    assert "null" not in view.locator(".runs-list").inner_text()  # "Custom time null" never
    # a second run overlaid: the stacked powers as one panel per run, the bars grouped by run
    _run(page, "urban-cycle", {**SHORT_CYCLE, "coupling_mode": "locked"})
    view.locator(".runs-list input[type=checkbox]").nth(1).check()
    page.wait_for_function("() => document.querySelector('.experiment[data-experiment=urban-cycle] [data-testid=plot-energy_parts]')"
                           ".data.length === 2")
    powers = _figure(view, "loss_powers")
    assert {t["yaxis"] for t in powers["data"]} == {"y", "y2"} and len(powers["axes"]) == 2
    assert len(_figure(view, "energy_parts")["data"]) == 2
    shot(page, "awd-loss-powers")


@SIZES
def test_torque_flow_is_a_drawing_that_fits_a_phone(live_server, new_page, size):
    page = _student(live_server, new_page, size, "awd-coupling")
    page.goto(f"{live_server.url}/#/sandbox/awd-coupling/explore")
    fig = page.locator("[data-testid=text-diagram]")
    fig.wait_for()
    assert fig.locator("svg g.component").count() >= 8
    assert fig.locator("svg path[marker-end]").count() >= 8  # the branches are arrows
    assert not page.locator(".prose pre").count()  # no ASCII art left
    box = fig.locator("svg").bounding_box()
    assert box["x"] >= 0 and box["x"] + box["width"] <= size[0]
    assert _no_sideways_scroll(page)
    # every label fits its box (nothing cut at the card's edge)
    assert fig.evaluate("f => [...f.querySelectorAll('.diagram-label')].every(l => l.scrollHeight <= l.clientHeight + 1)")
    fig.screenshot(path=str(shot.__globals__["ARTIFACTS"] / f"awd-flow-{size[0]}.png"))


# every word of at most 12 letters on one line: a Range over the word has one box (a word broken
# mid-word has two); hidden elements have none and are skipped
BROKEN_WORDS = """() => {
  const out = [];
  const walker = document.createTreeWalker(document.querySelector('main'), NodeFilter.SHOW_TEXT);
  const clipped = (e) => { for (; e && e !== document.body; e = e.parentElement) if (getComputedStyle(e).clip !== 'auto') return true; return false; };
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    if (clipped(n.parentElement)) continue;  // visually hidden text (for screen readers) has no lines
    for (const m of n.textContent.matchAll(/\\p{L}{2,12}/gu)) {
      const r = document.createRange();
      r.setStart(n, m.index); r.setEnd(n, m.index + m[0].length);
      const boxes = [...r.getClientRects()].filter(b => b.width > 0);
      if (boxes.length > 1 && new Set(boxes.map(b => Math.round(b.top))).size > 1) out.push(m[0]);
    }
  }
  return out;
}"""


def _assignment(live_server, new_page, lab, values):
    from tests.conftest import enrol
    from tests.e2e.test_course_flow import api_json

    k = next(_n)
    teacher = make_person(live_server.app, "teacher", f"teacher{k}", "pw-reader-secret")
    student = make_person(live_server.app, "student", f"student{k}", "pw-reader-secret")
    t_page = _page(new_page)
    sign_in(t_page, live_server.url, teacher.username, teacher.password)
    res = api_json(t_page, "POST", "/courses", {"code": f"VD{k}", "title": "Vehicle dynamics"})
    assert res["status"] == 201, res
    cid = res["body"]["id"]
    enrol(live_server.app, cid, student, "student")
    res = api_json(t_page, "POST", f"/courses/{cid}/assignments", {"lab": lab, "title": "Handling, unlimited"})
    assert res["status"] == 201, res
    aid = res["body"]["id"]
    res = api_json(t_page, "PUT", f"/assignments/{aid}/parameters/{student.id}", {"values": values})
    assert res["status"] == 200, res
    return t_page, teacher, student, cid, aid


def test_inputs_start_at_the_task_settings_and_words_stay_whole(live_server, new_page):
    t_page, teacher, student, cid, aid = _assignment(live_server, new_page, "handling-linear",
                                                     {"task_speed": 25.0, "task_driver_lag": 0.1, "task_steering_angle": 12.0})
    for size in (DESKTOP, PHONE):
        page = _page(new_page, size)
        sign_in(page, live_server.url, student.username, student.password)
        page.goto(f"{live_server.url}/#/assignments/{aid}/execute")
        page.wait_for_selector("[data-testid=experiment-select]")
        for experiment, expected in (("driver-loop", {"speed": "25", "driver_lag": "0.1"}),
                                     ("steady-cornering", {"speed": "25", "steering_wheel_angle": "12"})):
            page.select_option("[data-testid=experiment-select]", experiment)
            view = page.locator(f".experiment[data-experiment={experiment}]")
            for name, value in expected.items():
                assert view.locator(f".inputs-card [data-name={name}] input").input_value() == value, (experiment, name)
            note = view.locator("[data-testid=task-defaults]").inner_text().replace("\xa0", " ")
            assert "25 m/s" in note and "task speed" in note
        assert page.evaluate(BROKEN_WORDS) == [], size
        if size == DESKTOP:  # values that are zero read 0, never 1e-17; no "null" anywhere
            view = _run(page, "straight-ahead")
            text = view.locator("[data-testid=metrics]").inner_text()
            assert "null" not in text and not any(t in text for t in ("e-1", "e-2", "e-3", "e-9")), text
        page.goto(f"{live_server.url}/#/courses/{cid}")
        page.wait_for_selector("main h1")
        page.wait_for_load_state("networkidle")
        assert page.evaluate(BROKEN_WORDS) == [], size
        shot(page, f"course-{size[0]}")
    for where in (f"#/teach/assignments/{aid}/gradebook", f"#/teach/assignments/{aid}/edit"):
        for size in (DESKTOP, PHONE):
            t_page.set_viewport_size({"width": size[0], "height": size[1]})
            t_page.goto(f"{live_server.url}/{where}")
            t_page.wait_for_selector("main h1")
            t_page.wait_for_load_state("networkidle")
            assert t_page.evaluate(BROKEN_WORDS) == [], (where, size)
            # a tolerance's placeholder is read whole
            cut = t_page.evaluate("() => [...document.querySelectorAll('input[placeholder^=default]')].filter(i => i.scrollWidth > i.clientWidth"
                                  " || i.clientWidth < i.placeholder.length * 6.5).map(i => i.placeholder)")
            assert cut == [], (where, size, cut)
    # Generate (seconds for a lab whose references simulate): busy at once, a second press ignored
    t_page.goto(f"{live_server.url}/#/teach/assignments/{aid}/parameters")
    t_page.wait_for_selector("[data-testid=generate]")
    busy = t_page.evaluate("() => { const b = document.querySelector('[data-testid=generate]'); b.click();"
                           " return [b.getAttribute('aria-disabled'), document.querySelector('[data-testid=sets-status]').textContent]; }")
    assert busy[0] == "true" and busy[1].startswith("Generating"), busy
    t_page.wait_for_function("() => /Created/.test(document.querySelector('[data-testid=sets-status]').textContent)")
    assert t_page.locator("[data-testid=generate]").get_attribute("aria-disabled") is None


def test_the_yaw_rate_gain_task_says_its_unit(live_server, new_page):
    # (rad/s)/rad, as the gain's metrics are labelled (it read 1/s)
    page = _student(live_server, new_page, PHONE, "handling-linear")
    page.goto(f"{live_server.url}/#/sandbox/handling-linear/evaluate")
    answer = page.locator("[data-testid=answer-bicycle_yaw_rate_gain]")
    answer.wait_for()
    unit_id = answer.get_attribute("aria-describedby").split()[0]
    assert page.locator(f"[id='{unit_id}']").inner_text() == "(rad/s)/rad"
    hint = page.locator(f"[id='{answer.get_attribute('aria-describedby').split()[1]}']").inner_text()
    assert "Answer in (rad/s)/rad" in hint
    assert _no_sideways_scroll(page)


@SIZES
def test_route_plots_are_to_scale_with_named_legends(live_server, new_page, size):
    page = _student(live_server, new_page, size, "awd-coupling")
    view = _run(page, "split-mu-corner", timeout=180_000)
    route = view.locator("[data-testid=plot-route]").evaluate(
        "d => ({names: d.data.map(t => t.name), anchor: d.layout.yaxis.scaleanchor,"
        " px: [d._fullLayout.xaxis._m, d._fullLayout.yaxis._m]})")
    assert route["names"] == ["car's path", "route (lane centre)"]
    assert route["anchor"] == "x"
    px_x, px_y = route["px"]
    assert abs(abs(px_y) / px_x - 1) < 0.02  # one metre as long across as up
    assert _no_sideways_scroll(page)
    text = view.inner_text()
    assert "null" not in text


FRAME = "() => { const c = document.querySelector('[data-testid=anim-3d] canvas'); const u = c.toDataURL(); let h = 0;" \
        " for (let i = 0; i < u.length; i += 7) h = (h * 31 + u.charCodeAt(i)) | 0; return [h, c.parentElement.dataset.frame]; }"


def _open_3d(page, view):
    view.locator("[data-testid=anim-3d-toggle]").click()
    page.wait_for_function("() => ['ready', 'failed', 'no-webgl'].includes(document.querySelector('[data-testid=anim-3d]').dataset.state)")
    return view.locator("[data-testid=anim-3d]").get_attribute("data-state")


@pytest.mark.parametrize("size,lab,experiment", [(DESKTOP, "awd-coupling", "split-mu-corner"), (PHONE, "handling-linear", "step-steer")],
                         ids=["awd-desktop", "handling-phone"])
def test_animation_plays_at_real_time_multiples_jumps_to_events_and_in_3d(live_server, new_page, size, lab, experiment):
    page = _student(live_server, new_page, size, lab)
    # handling: a large step, so the heave (0.5 mm: the model has no jacking) is drawn (x100, said so)
    view = _run(page, experiment, fill={"steering_wheel_angle": "120"} if lab == "handling-linear" else None, timeout=180_000)
    rates = view.locator("[data-testid=anim-rate] option").evaluate_all("os => os.map(o => Number(o.value))")
    assert {1, 10, 60} <= set(rates)
    # the numbers and the legend are text under the drawing, not painted over the car
    canvas = view.locator(".anim-stage canvas").bounding_box()
    readout = view.locator("[data-testid=anim-readout]").bounding_box()
    assert readout["y"] >= canvas["y"] + canvas["height"] - 1
    if lab == "awd-coupling":
        jump = view.locator("[data-testid=anim-jump]", has_text="split-friction patch")
        assert jump.count() == 1
        jump.click()
        t = float(view.locator(".player").get_attribute("data-time"))
        assert t > 1.0  # the patch is met well into the run, and the player went there
        assert "split-friction patch" in view.locator("[data-testid=anim-legend]").inner_text()
    assert _open_3d(page, view) == "ready"
    if lab == "handling-linear":
        view.locator("[data-testid=anim-rate]").select_option("1")  # real time: past the step at 0.5 s
    before = page.evaluate(FRAME)
    view.locator("[data-testid=anim-play]").click()
    page.wait_for_timeout(1500)
    view.locator("[data-testid=anim-play]").click()  # pause
    after = page.evaluate(FRAME)
    assert after[1] != before[1] and after[0] != before[0], (before, after)  # the frames moved on
    legend = view.locator("[data-testid=anim-3d-legend]").inner_text()
    lift = [float(view.locator("[data-testid=anim-3d]").get_attribute("data-body-lift"))]
    if lab == "handling-linear":  # the body heaves (down: the car pitches as it slows), drawn x100
        assert "roll and pitch as simulated" in legend and "heave (+ = up) drawn ×100" in legend, legend
        view.locator("[data-testid=anim-play]").click()
        page.wait_for_timeout(700)
        view.locator("[data-testid=anim-play]").click()
        lift.append(float(view.locator("[data-testid=anim-3d]").get_attribute("data-body-lift")))
        assert lift[0] < -1e-3 and lift[1] != lift[0], lift  # at least a millimetre as drawn, and moving
    else:  # the AWD car is planar: said, and its body stays level
        assert "planar (no roll, pitch or heave)" in legend, legend
        assert lift == [0.0]
    assert _no_sideways_scroll(page)
    shot(page, f"anim-3d-{lab}-{size[0]}")


def test_the_3d_view_falls_back_to_2d_without_webgl(live_server, new_page):
    page = _student(live_server, new_page, DESKTOP, "handling-linear")
    page.add_init_script("""(() => { const get = HTMLCanvasElement.prototype.getContext;
      HTMLCanvasElement.prototype.getContext = function (kind, ...rest) { return /webgl/.test(kind) ? null : get.call(this, kind, ...rest); }; })()""")
    page.reload()
    page.wait_for_selector("[data-testid=experiment-select]")
    view = _run(page, "step-steer")
    assert _open_3d(page, view) == "no-webgl"
    assert view.locator("[data-testid=anim-3d-fallback]").is_visible()
    assert view.locator(".anim-stage canvas").is_visible()  # the 2D drawing stays
