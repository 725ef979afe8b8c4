"""Browser tests of the LTI pages (issue 13): an admin registers a platform on the LMS platforms page
(and reads the URLs to paste into the LMS); a teacher coming from the LMS with a deep-linking
request picks a lab, and the page posts the signed response to the LMS (intercepted here and
validated with the tool's JWKS, as the LMS would). Fails on any console error."""

from __future__ import annotations

from urllib.parse import parse_qs, urlparse

import pytest

from tests.api import lti_platform as lp
from tests.e2e.conftest import make_person, shot, sign_in

pytestmark = pytest.mark.e2e


def _test_lms(live_server):
    """(app, an in-process client, the test LMS whose server side the tool talks to in process)."""
    import labs
    from fastapi.testclient import TestClient

    if "clutch-start" not in labs.registry():
        pytest.skip("the clutch-start lab is not installed")
    app = live_server.app
    tc = TestClient(app)
    platform = lp.TestPlatform(tool_jwks=lambda: tc.get("/api/v1/lti/jwks").json())
    app.state.lti_http = lp.tool_session(platform)
    return app, tc, platform


def test_register_platform_and_deep_link(live_server, new_page):
    app, tc, platform = _test_lms(live_server)

    # --- the admin registers the platform through the page
    make_person(app, "admin", "admin_lti", "pw-admin-lti-secret")
    page, log = new_page()
    sign_in(page, live_server.url, "admin_lti", "pw-admin-lti-secret")
    page.click("text=LMS platforms")
    page.wait_for_selector("[data-testid=lti-tool-urls]")
    assert f"{live_server.url}/api/v1/lti/login" in page.inner_text("[data-testid=lti-tool-urls]")
    reg = platform.registration()
    for name in ("name", "issuer", "client_id", "auth_login_url", "auth_token_url", "jwks_url"):
        page.fill(f"#lti-{name}", reg[name])
    page.fill("#lti-deployment_ids", ", ".join(reg["deployment_ids"]))
    page.click("[data-testid=lti-register] button[type=submit]")
    page.wait_for_selector("[data-testid=lti-platforms]")
    assert lp.ISSUER in page.inner_text("[data-testid=lti-platforms]")
    shot(page, "13-lti-platforms")

    # --- a teacher's deep-linking launch (the LMS side done by the test platform), then the browser
    auth = lp.start_login(tc)
    token = platform.id_token(auth["nonce"], "t-e2e", [lp.ROLE + "Instructor"], message_type="LtiDeepLinkingRequest")
    r = tc.post("/api/v1/lti/launch", data={"id_token": token, "state": auth["state"]}, follow_redirects=False)
    assert r.status_code == 303, r.text
    target = r.headers["location"]
    t_page, _ = new_page()
    host = urlparse(live_server.url).hostname
    t_page.context.add_cookies([{"name": n, "value": tc.cookies.get(n), "domain": host, "path": "/"}
                                for n in ("vdlab_session", "vdlab_csrf")])
    posted = {}

    def lms(route):
        posted["body"] = route.request.post_data
        route.fulfill(status=200, content_type="text/html", body="<p>LMS: content added</p>")

    t_page.route(f"{lp.ISSUER}/**", lms)
    t_page.goto(f"{live_server.url}{target}")
    t_page.wait_for_selector("[data-testid=deep-link]")
    t_page.check("input[value='l:clutch-start']")
    shot(t_page, "13-lti-deep-link")
    t_page.click("[data-testid=deep-link] button[type=submit]")
    t_page.wait_for_selector("text=LMS: content added")
    jwt_value = parse_qs(posted["body"])["JWT"][0]
    message = platform.read_deep_link_response(jwt_value)
    (item,) = message["https://purl.imsglobal.org/spec/lti-dl/claim/content_items"]
    aid = int(item["custom"]["assignment_id"])
    with app.state.sessionmaker() as db:
        from backend.db.tables import Assignment

        course_id = db.get(Assignment, aid).course_id
        assert db.get(Assignment, aid).lab_id == "clutch-start"

    # --- the course page of an LMS-linked course offers the roster sync (NRPS)
    platform.members = [lp.Member("t-e2e", "Person t-e2e", [lp.ROLE + "Instructor"]),
                        lp.Member("s-e2e", "Lms Student", [lp.ROLE + "Learner"])]
    t_page.goto(f"{live_server.url}/#/courses/{course_id}")
    t_page.click("[data-testid=lti-roster-sync] button")
    t_page.wait_for_selector("text=1 added here")
    t_page.wait_for_selector("[data-testid=roster] >> text=Lms Student")
    shot(t_page, "13-lti-roster-sync")


def test_an_observer_sees_the_progress_of_their_mentees(live_server, new_page):
    """Issue 21: a Mentor's launch names the students they mentor (role_scope_mentor); their assignment
    page shows those students' attempts and results, nobody else's, and says they cannot submit."""
    from tests.api.test_lti import browser, csrf, launch

    app, tc, platform = _test_lms(live_server)
    app.state.lti_send_in_background = False
    make_person(app, "admin", "admin_obs", "pw-admin-obs-secret")
    admin = tc.post("/api/v1/auth/token", data={"username": "admin_obs", "password": "pw-admin-obs-secret"})
    headers = {"Authorization": f"Bearer {admin.json()['access_token']}"}
    assert tc.post("/api/v1/lti/platforms", json=platform.registration(), headers=headers).status_code in (201, 409)
    app.state.lti_key_sets = None  # another test's platform had another key at the same JWKS URL

    def person(sub: str, roles: list[str], **claims):
        b = browser(app)
        r, _t, _a = launch(b, platform, sub, roles, **claims)
        assert r.status_code == 303, r.text
        return b, r

    teacher, r = person("t-obs", [lp.ROLE + "Instructor"], message_type="LtiDeepLinkingRequest")
    launch_id = r.headers["location"].rsplit("/", 1)[-1]
    r = teacher.post(f"/api/v1/lti/deep-link/{launch_id}", headers=csrf(teacher),
                     json={"lab": "clutch-start", "title": "Clutch from the LMS"})
    assert r.status_code == 200, r.text
    aid = r.json()["assignment_id"]
    custom = {"assignment_id": str(aid)}
    kid, _r = person("s-obs-kid", [lp.ROLE + "Learner"], custom=custom)
    r = kid.post(f"/api/v1/assignments/{aid}/submissions", headers=csrf(kid),
                 json={"answers": {"vehicle_inertia": "1 kg m^2"}})
    assert r.status_code == 201, r.text
    person("s-obs-other", [lp.ROLE + "Learner"], custom=custom)  # a classmate nobody named
    parent, _r = person("p-obs", [lp.ROLE + "Mentor"], custom=custom, **{lp.CLAIM + "role_scope_mentor": ["s-obs-kid"]})

    page, _log = new_page()
    host = urlparse(live_server.url).hostname
    page.context.add_cookies([{"name": n, "value": parent.cookies.get(n), "domain": host, "path": "/"}
                              for n in ("vdlab_session", "vdlab_csrf")])
    page.goto(f"{live_server.url}/#/assignments/{aid}")
    page.wait_for_selector("[data-testid=mentees]")
    card = page.inner_text("[data-testid=mentee-progress]")
    assert "Person s-obs-kid" in card and "Person s-obs-other" not in card, card
    assert "not submit" in card
    assert page.inner_text("[data-testid=mentees] tbody tr td.num") == "1"  # one attempt
    page.click("#tab-evaluate")
    assert page.is_disabled("[data-testid=submit-answers]")  # the API would refuse it: 403 observer_read_only
    assert "only its students submit" in page.inner_text("#panel-evaluate")
    shot(page, "21-observer-mentees")
