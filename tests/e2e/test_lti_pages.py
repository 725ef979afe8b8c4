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


def test_register_platform_and_deep_link(live_server, new_page):
    import labs
    from fastapi.testclient import TestClient

    if "clutch-start" not in labs.registry():
        pytest.skip("the clutch-start lab is not installed")
    app = live_server.app
    tc = TestClient(app)
    platform = lp.TestPlatform(tool_jwks=lambda: tc.get("/api/v1/lti/jwks").json())
    app.state.lti_http = lp.tool_session(platform)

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
