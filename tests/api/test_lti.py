"""LTI 1.3 end to end against the test platform (tests/api/lti_platform.py): login initiation ->
authentication response -> launch -> deep linking -> roster (NRPS) -> score passback (AGS), all
messages signed and validated; and the launches a tool must reject."""

from __future__ import annotations

import time
from datetime import datetime, timedelta, timezone

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from backend.db.tables import LtiScoreSend, Membership, User
from backend.lti import services
from tests.api import lti_platform as lp
from tests.api.test_grading import FAKE_LAB, G, fake_lab  # noqa: F401 (fixture)

API = "/api/v1"


@pytest.fixture
def platform(app, client, people):
    p = lp.TestPlatform(tool_jwks=lambda: client.get(f"{API}/lti/jwks").json())
    app.state.lti_http = lp.tool_session(p)
    r = client.post(f"{API}/lti/platforms", headers=people["admin"].headers, json=p.registration())
    assert r.status_code == 201, r.text
    return p


def browser(app, accept: str = "*/*") -> TestClient:
    """One person's browser (its own cookie jar). JSON refusals by default (what these tests read);
    ``accept=BROWSER_ACCEPT`` for what a browser's form post asks for (a refusal is then a page)."""
    return TestClient(app, headers={"Accept": accept})


BROWSER_ACCEPT = "text/html,application/xhtml+xml,application/xml;q=0.9,*/*;q=0.8"


def launch(b: TestClient, platform: lp.TestPlatform, sub: str, roles: list[str], **claims):
    auth = lp.start_login(b)
    assert auth["redirect_uri"] == "http://testserver/api/v1/lti/launch" and auth["client_id"] == lp.CLIENT_ID
    token = platform.id_token(auth["nonce"], sub, roles, **claims)
    return b.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]}, follow_redirects=False), token, auth


def csrf(b: TestClient) -> dict[str, str]:
    return {"X-CSRF-Token": b.cookies.get("vdlab_csrf")}


def test_deep_link_launch_roster_and_score_passback(app, client, people, platform, fake_lab):  # noqa: F811
    # --- the teacher adds vdlab to the LMS course (deep linking) and creates an assignment from a lab
    teacher = browser(app)
    r, _tok, _auth = launch(teacher, platform, "t-1", [lp.ROLE + "Instructor"], message_type="LtiDeepLinkingRequest")
    assert r.status_code == 303, r.text
    assert r.headers["location"].startswith("/#/lti/deep-link/")
    launch_id = r.headers["location"].rsplit("/", 1)[-1]
    me = teacher.get(f"{API}/auth/me").json()  # signed in without a password
    assert me["role"] == "teacher"
    info = teacher.get(f"{API}/lti/deep-link/{launch_id}")
    assert info.status_code == 200, info.text
    r = teacher.post(f"{API}/lti/deep-link/{launch_id}", headers=csrf(teacher),
                     json={"lab": FAKE_LAB.id, "title": "Brakes from the LMS"})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["return_url"] == f"{lp.ISSUER}/deep_links/return" and 'name="JWT"' in out["form_html"]
    message = platform.read_deep_link_response(out["jwt"])  # signature, aud and iss checked by the platform
    assert message[lp.CLAIM + "message_type"] == "LtiDeepLinkingResponse"
    assert message[lp.CLAIM + "deployment_id"] == lp.DEPLOYMENT
    assert message["https://purl.imsglobal.org/spec/lti-dl/claim/data"] == "opaque-dl-data"
    (item,) = message["https://purl.imsglobal.org/spec/lti-dl/claim/content_items"]
    aid = out["assignment_id"]
    assert item["type"] == "ltiResourceLink" and item["custom"] == {"assignment_id": str(aid)}
    assert item["url"] == "http://testserver/api/v1/lti/launch" and item["lineItem"]["scoreMaximum"] == 100
    lineitem = platform.create_lineitem({**item["lineItem"], "resourceLinkId": "link-1"})  # the LMS makes the column

    a = client.get(f"{API}/assignments/{aid}", headers=people["admin"].headers).json()
    course_id = a["course_id"]
    assert info.json()["course_id"] == course_id
    # another teacher's browser cannot use this launch
    r = client.post(f"{API}/lti/deep-link/{launch_id}", headers=people["teacher"].headers, json={"assignment_id": aid})
    assert r.status_code == 404, r.text
    course = client.get(f"{API}/courses/{course_id}", headers=people["admin"].headers).json()
    assert course["code"] == lp.CONTEXT["label"] and course["title"] == lp.CONTEXT["title"]

    # --- a student opens the link: account + membership made, signed in, the assignment opened
    student = browser(app)
    r, _tok, _auth = launch(student, platform, "s-1", [lp.ROLE + "Learner"], custom={"assignment_id": str(aid)},
                            lineitem=lineitem["id"])
    assert r.status_code == 303, r.text
    assert r.headers["location"] == f"/#/assignments/{aid}"
    mine = student.get(f"{API}/assignments/{aid}/me")
    assert mine.status_code == 200, mine.text
    with app.state.sessionmaker() as db:
        user = db.scalar(select(User).where(User.name == "Person s-1"))
        role = db.scalar(select(Membership.role).where(Membership.user_id == user.id, Membership.course_id == course_id))
        assert role == "student" and user.role == "student" and user.email == "s-1@lms.test"
    # a teacher gives the student's set known values, so the reference is known here: m mu g
    r = client.put(f"{API}/assignments/{aid}/parameters/{user.id}", headers=people["admin"].headers,
                   json={"values": {"mass": 1200.0, "friction": 0.5, "speed": 20.0}})
    assert r.status_code == 200, r.text

    # --- the student submits: the score goes to the LMS line item (in the background, after the commit)
    r = student.post(f"{API}/assignments/{aid}/submissions", headers=csrf(student),
                     json={"answers": {"brake_force": f"{1200.0 * 0.5 * G!r}", "stop_time": "1 s"}})
    assert r.status_code == 201, r.text
    expected = r.json()["best_score"]
    assert 0 < expected < 1  # one numeric task right, one wrong, the design task unanswered
    for _ in range(100):
        if platform.scores:
            break
        time.sleep(0.05)
    (score,) = platform.scores
    assert score["lineitem"] == lineitem["id"] and score["userId"] == "s-1"
    assert score["scoreGiven"] == pytest.approx(100 * expected) and score["scoreMaximum"] == 100
    assert score["gradingProgress"] == "FullyGraded"
    log = client.get(f"{API}/assignments/{aid}/lti/scores", headers=people["admin"].headers).json()
    assert log["total"] == 1 and log["items"][0]["status"] == "sent"
    assert log["items"][0]["score"] == pytest.approx(expected)

    # --- roster sync (NRPS): the LMS's members become course members with their roles
    platform.members = [lp.Member("t-1", "Person t-1", [lp.ROLE + "Instructor"]),
                        lp.Member("s-1", "Person s-1", [lp.ROLE + "Learner"]),
                        lp.Member("s-2", "New Student", ["Learner"], email="s2@lms.test"),
                        lp.Member("s-3", "Gone Student", ["Learner"], status="Inactive")]
    assert teacher.get(f"{API}/courses/{course_id}/lti").json()["roster_service"] is True
    r = teacher.post(f"{API}/courses/{course_id}/lti/roster-sync", headers=csrf(teacher))
    assert r.status_code == 200, r.text
    assert r.json() == {"members": 4, "new_accounts": 1, "new_memberships": 1, "inactive": 1}
    with app.state.sessionmaker() as db:
        new = db.scalar(select(User).where(User.name == "New Student"))
        assert new.email == "s2@lms.test"
        assert db.scalar(select(Membership.role).where(Membership.user_id == new.id,
                                                       Membership.course_id == course_id)) == "student"
        assert db.scalar(select(User).where(User.name == "Gone Student")) is None
    # a student may not sync
    r = student.post(f"{API}/courses/{course_id}/lti/roster-sync", headers=csrf(student))
    assert r.status_code == 403, r.text


def test_score_passback_retries_until_the_lms_answers(app, client, people, platform, fake_lab):  # noqa: F811
    app.state.lti_send_in_background = False  # the test drives the sender, with its own clock
    teacher = browser(app)
    r, _t, _a = launch(teacher, platform, "t-9", [lp.ROLE + "Instructor"], message_type="LtiDeepLinkingRequest")
    launch_id = r.headers["location"].rsplit("/", 1)[-1]
    aid = teacher.post(f"{API}/lti/deep-link/{launch_id}", headers=csrf(teacher), json={"lab": FAKE_LAB.id}).json()["assignment_id"]
    student = browser(app)
    # no line item in the launch: the tool finds or creates its own (by tag) on the first send
    r, _t, _a = launch(student, platform, "s-9", [lp.ROLE + "Learner"], custom={"assignment_id": str(aid)})
    assert r.headers["location"] == f"/#/assignments/{aid}"
    platform.fail_scores = 2
    r = student.post(f"{API}/assignments/{aid}/submissions", headers=csrf(student), json={"answers": {"stop_time": "1 s"}})
    assert r.status_code == 201, r.text
    http = app.state.lti_http
    now = datetime.now(timezone.utc)
    with app.state.sessionmaker() as db:
        assert services.deliver_due(db, http, now) == {"sent": 0, "retry": 1, "failed": 0}
        db.commit()
        assert services.deliver_due(db, http, now) == {"sent": 0, "retry": 0, "failed": 0}  # not due yet
        later = now + timedelta(seconds=services.RETRY_DELAYS_S[0] + 1)
        assert services.deliver_due(db, http, later) == {"sent": 0, "retry": 1, "failed": 0}
        even_later = later + timedelta(seconds=services.RETRY_DELAYS_S[1] + 1)
        assert services.deliver_due(db, http, even_later) == {"sent": 1, "retry": 0, "failed": 0}
        db.commit()
        row = db.scalar(select(LtiScoreSend))
        assert (row.status, row.tries, row.last_error) == ("sent", 3, None)
    assert len(platform.scores) == 1 and len(platform.lineitems) == 1
    assert platform.lineitems[0]["tag"] == f"vdlab-assignment-{aid}"
    assert platform.scores[0]["scoreGiven"] == 0.0

    # an LMS that never answers: failed after the last retry, visible in the log, and sent again on request
    platform.fail_scores = 100
    r = student.post(f"{API}/assignments/{aid}/submissions", headers=csrf(student), json={"answers": {"stop_time": "2 s"}})
    with app.state.sessionmaker() as db:
        t = datetime.now(timezone.utc)
        for delay in (0, *services.RETRY_DELAYS_S):
            t += timedelta(seconds=delay + 1)
            services.deliver_due(db, http, t)
        db.commit()
    log = teacher.get(f"{API}/assignments/{aid}/lti/scores").json()
    assert [i["status"] for i in log["items"]] == ["failed", "sent"]
    assert "503" in log["items"][0]["last_error"] and log["items"][0]["tries"] == len(services.RETRY_DELAYS_S) + 1
    platform.fail_scores = 0
    r = teacher.post(f"{API}/assignments/{aid}/lti/scores/resend", headers=csrf(teacher))
    assert r.json() == {"requeued": 1}
    with app.state.sessionmaker() as db:
        assert services.deliver_due(db, http)["sent"] == 1
        db.commit()
    assert len(platform.scores) == 2


# --------------------------------------------------------------------------------------------
# rejected launches
# --------------------------------------------------------------------------------------------


def _reject(b, r):
    assert r.status_code == 401, r.text
    assert r.json()["error"]["code"] == "lti_rejected", r.text
    assert "vdlab_session" not in b.cookies
    return r.json()["error"]["message"]


@pytest.mark.parametrize("case, claims, says", [
    ("wrong issuer", {"iss": "https://evil.test"}, "Registration not found"),
    ("expired", {"exp": int(time.time()) - 60, "iat": int(time.time()) - 400}, "expired"),
    ("unknown deployment", {lp.CLAIM + "deployment_id": "deployment-unknown"}, "deployment"),
    ("other audience", {"aud": "someone-else"}, "Registration not found"),
    ("several audiences without azp", {"aud": [lp.CLIENT_ID, "other"]}, "azp"),
])
def test_rejected_launches(app, platform, case, claims, says):
    b = browser(app)
    r, _t, _a = launch(b, platform, "s-x", [lp.ROLE + "Learner"], **claims)
    assert says in _reject(b, r), case


def test_bad_signature_is_rejected(app, platform):
    b = browser(app)
    other_key, _jwk = lp.new_key()  # same kid, another key: what a forger would send
    r, _t, _a = launch(b, platform, "s-x", [lp.ROLE + "Learner"], key_pem=other_key)
    assert "Signature verification failed" in _reject(b, r)


def test_replayed_token_is_rejected(app, platform):
    b = browser(app)
    r, token, auth = launch(b, platform, "s-r", [lp.ROLE + "Learner"])
    assert r.status_code == 303, r.text
    again = browser(app)
    again.cookies.set(f"lti1p3-{auth['state']}", auth["state"])  # even with the state cookie copied
    r = again.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]}, follow_redirects=False)
    assert "replay" in _reject(again, r) or "Nonce" in r.text


def test_nonce_not_issued_and_state_missing_are_rejected(app, platform):
    b = browser(app)
    auth = lp.start_login(b)
    token = platform.id_token("a-nonce-we-never-issued", "s-n", [lp.ROLE + "Learner"])
    assert "Nonce" in _reject(b, b.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]},
                                        follow_redirects=False))
    fresh = browser(app)  # no state cookie: the launch did not start in this browser
    token = platform.id_token(auth["nonce"], "s-n", [lp.ROLE + "Learner"])
    assert "State" in _reject(fresh, fresh.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]},
                                                follow_redirects=False))


def test_malformed_tokens_are_401_not_500(app, platform):
    import jwt as pyjwt

    b = browser(app)
    auth = lp.start_login(b)
    no_kid = pyjwt.encode({"iss": lp.ISSUER, "aud": lp.CLIENT_ID, "nonce": auth["nonce"], "sub": "x"},
                          platform.private_pem, algorithm="RS256")
    for token in (no_kid, "not-a-jwt", "a.b.c"):
        r = b.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]}, follow_redirects=False)
        _reject(b, r)
    r = b.post(f"{API}/lti/launch", data={"state": auth["state"]}, follow_redirects=False)
    assert r.status_code == 422 and r.json()["error"]["fields"][0]["field"].endswith("id_token"), r.text


def test_learner_cannot_deep_link(app, platform):
    b = browser(app)
    r, _t, _a = launch(b, platform, "s-d", [lp.ROLE + "Learner"], message_type="LtiDeepLinkingRequest")
    assert r.status_code == 403, r.text


def test_login_for_an_unknown_platform_is_a_400(app, platform):
    r = browser(app).get(f"{API}/lti/login", params={"iss": "https://nobody.test", "login_hint": "x"},
                         follow_redirects=False)
    assert r.status_code == 400 and r.json()["error"]["code"] == "lti_login", r.text


def test_platform_registration_names_the_bad_field(client, people):
    body = lp.TestPlatform(tool_jwks=dict).registration() | {"jwks_url": "not a url", "deployment_ids": [" "]}
    r = client.post(f"{API}/lti/platforms", headers=people["admin"].headers, json=body)
    assert r.status_code == 422, r.text
    fields = {f["field"] for f in r.json()["error"]["fields"]}
    assert fields == {"jwks_url", "deployment_ids"}
    r = client.post(f"{API}/lti/platforms", headers=people["teacher"].headers, json=lp.TestPlatform(tool_jwks=dict).registration())
    assert r.status_code == 403


def test_jwks_is_the_key_the_tool_signs_with(client):
    keys = client.get(f"{API}/lti/jwks").json()["keys"]
    assert len(keys) == 1 and keys[0]["kty"] == "RSA" and keys[0]["alg"] == "RS256"
    assert client.get(f"{API}/lti/jwks").json()["keys"] == keys  # made once, kept


def test_concurrent_first_launches_of_one_person_make_one_account_course_and_membership(app, platform):
    """A double click on the LMS link (or two tabs) on someone's very first launch: every launch signs
    them in, and exactly one account, one course and one membership exist (before: the losers of the
    race hit the unique keys, a 500)."""
    from concurrent.futures import ThreadPoolExecutor

    from backend.db.tables import LtiContext, LtiUser

    browsers = [browser(app) for _ in range(6)]
    ready = []
    for b in browsers:  # each tab gets its own login state and nonce first, as a browser would
        auth = lp.start_login(b)
        ready.append((b, platform.id_token(auth["nonce"], "double-click", [lp.ROLE + "Learner"]), auth["state"]))

    def post(item):
        b, token, state = item
        return b.post(f"{API}/lti/launch", data={"id_token": token, "state": state}, follow_redirects=False)

    with ThreadPoolExecutor(len(ready)) as pool:
        responses = list(pool.map(post, ready))
    assert [r.status_code for r in responses] == [303] * len(ready), [r.text[:200] for r in responses]
    with app.state.sessionmaker() as db:
        links = db.scalars(select(LtiUser).where(LtiUser.sub == "double-click")).all()
        assert len(links) == 1
        contexts = db.scalars(select(LtiContext)).all()
        assert len(contexts) == 1
        members = db.scalars(select(Membership).where(Membership.user_id == links[0].user_id)).all()
        assert [(m.course_id, m.role) for m in members] == [(contexts[0].course_id, "student")]
    for b in browsers:
        assert b.get(f"{API}/auth/me").json()["id"] == links[0].user_id


# --------------------------------------------------------------------------------------------
# token checks to the letter of LTI 1.3 core 5.1.2 / OIDC core 3.1.3.7 (issue 21, finding 4)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("case, claims, says", [
    ("no exp", {"exp": None}, "exp"),
    ("no iat", {"iat": None}, "iat"),
    ("wrong azp with one audience", {"azp": "someone-else"}, "azp"),
    ("several audiences, azp another one", {"aud": ["other", lp.CLIENT_ID], "azp": "other"}, "azp"),
    ("several audiences, none of them us", {"aud": ["other", "more"], "azp": "other"}, "Registration not found"),
])
def test_token_claims_checked_to_the_letter(app, platform, case, claims, says):
    b = browser(app)
    r, _t, _a = launch(b, platform, "s-l", [lp.ROLE + "Learner"], **claims)
    assert says in _reject(b, r), case


@pytest.mark.parametrize("claims", [
    {"aud": ["other", lp.CLIENT_ID], "azp": lp.CLIENT_ID},  # the client id need not come first
    {"aud": [lp.CLIENT_ID], "azp": lp.CLIENT_ID},
    {"aud": lp.CLIENT_ID, "azp": lp.CLIENT_ID},
])
def test_client_id_found_wherever_it_stands_in_aud(app, platform, claims):
    b = browser(app)
    r, _t, _a = launch(b, platform, lp.unique_sub(), [lp.ROLE + "Learner"], **claims)
    assert r.status_code == 303, r.text


# --------------------------------------------------------------------------------------------
# refusals for a person in the LMS frame (issue 21, finding 5)
# --------------------------------------------------------------------------------------------


def test_refused_launch_is_a_page_for_the_person_and_says_what_was_looked_up(app, platform, caplog):
    import logging

    b = browser(app, accept=BROWSER_ACCEPT)
    with caplog.at_level(logging.WARNING, logger="vdlab.lti"):
        r, _t, _a = launch(b, platform, "s-h", [lp.ROLE + "Learner"], iss="https://unknown-lms.test",
                           **{lp.CLAIM + "deployment_id": "dep-42"})
    assert r.status_code == 401 and r.headers["content-type"].startswith("text/html"), r.text
    page = r.text
    assert 'data-testid="lti-refusal"' in page and '/css/app.css' in page
    assert "no platform is registered in vdlab with this issuer and client id" in page
    for looked_up in ("https://unknown-lms.test", lp.CLIENT_ID, "dep-42"):
        assert looked_up in page
    assert "vdlab_session" not in b.cookies
    (record,) = [rec for rec in caplog.records if "refused" in rec.getMessage()]
    assert "https://unknown-lms.test" in record.getMessage() and "dep-42" in record.getMessage()
    assert "no platform is registered" in record.getMessage()


def test_refusal_page_escapes_what_the_lms_sent(app, platform):
    b = browser(app, accept=BROWSER_ACCEPT)
    r, _t, _a = launch(b, platform, "s-h", [lp.ROLE + "Learner"], **{lp.CLAIM + "deployment_id": "<script>x</script>"})
    assert r.status_code == 401
    assert "<script>x</script>" not in r.text and "&lt;script&gt;x&lt;/script&gt;" in r.text


def test_refused_login_is_a_page_too(app, platform):
    r = browser(app, accept=BROWSER_ACCEPT).get(f"{API}/lti/login", params={
        "iss": "https://nobody.test", "login_hint": "x", "client_id": "cid-7"}, follow_redirects=False)
    assert r.status_code == 400 and 'data-testid="lti-refusal"' in r.text
    assert "https://nobody.test" in r.text and "cid-7" in r.text


# --------------------------------------------------------------------------------------------
# paging links used exactly as sent (issue 21, finding 3)
# --------------------------------------------------------------------------------------------


def test_roster_pages_with_a_mixed_case_cursor(app, platform):
    teacher = browser(app)
    r, _t, _a = launch(teacher, platform, "t-p", [lp.ROLE + "Instructor"])
    course_id = int(r.headers["location"].rsplit("/", 1)[-1])
    platform.page_size = 2
    platform.members = [lp.Member("t-p", "Teacher", [lp.ROLE + "Instructor"])] + \
        [lp.Member(f"s-p{i}", f"Student {i}", [lp.ROLE + "Learner"]) for i in range(4)]
    r = teacher.post(f"{API}/courses/{course_id}/lti/roster-sync", headers=csrf(teacher))
    assert r.status_code == 200, r.text
    assert r.json()["members"] == 5 and r.json()["new_memberships"] == 4
    pages = [seen for seen in platform.requests_seen if seen.startswith("GET /api/contexts/course-ctx-1/memberships")]
    assert len(pages) == 3  # every page, each by its cursor as sent (a lowercased one is a 400 there)


def test_line_items_page_with_a_mixed_case_cursor(app, platform, fake_lab):  # noqa: F811
    app.state.lti_send_in_background = False
    teacher = browser(app)
    r, _t, _a = launch(teacher, platform, "t-q", [lp.ROLE + "Instructor"], message_type="LtiDeepLinkingRequest")
    launch_id = r.headers["location"].rsplit("/", 1)[-1]
    aid = teacher.post(f"{API}/lti/deep-link/{launch_id}", headers=csrf(teacher), json={"lab": FAKE_LAB.id}).json()["assignment_id"]
    for i in range(3):  # other tools' columns first: vdlab's is on the last page
        platform.create_lineitem({"label": f"Other {i}", "scoreMaximum": 10, "tag": f"other-{i}"})
    mine = platform.create_lineitem({"label": "vdlab", "scoreMaximum": 100, "tag": f"vdlab-assignment-{aid}"})
    platform.page_size = 1
    student = browser(app)
    r, _t, _a = launch(student, platform, "s-q", [lp.ROLE + "Learner"], custom={"assignment_id": str(aid)})
    r = student.post(f"{API}/assignments/{aid}/submissions", headers=csrf(student), json={"answers": {"stop_time": "1 s"}})
    assert r.status_code == 201, r.text
    with app.state.sessionmaker() as db:
        assert services.deliver_due(db, app.state.lti_http) == {"sent": 1, "retry": 0, "failed": 0}
        db.commit()
    assert len(platform.lineitems) == 4  # found on page 4, not made again
    (score,) = platform.scores
    assert score["lineitem"] == mine["id"]


# --------------------------------------------------------------------------------------------
# redirect targets: http(s) only, target_link_uri on the tool's own origin (issue 21, finding 7)
# --------------------------------------------------------------------------------------------

DL = "https://purl.imsglobal.org/spec/lti-dl/claim/deep_linking_settings"


@pytest.mark.parametrize("return_url", ["javascript:alert(document.cookie)", "data:text/html,<script>x</script>",
                                        "//no-scheme.test/return"])
def test_deep_link_return_url_must_be_http(app, platform, return_url):
    b = browser(app)
    r, _t, _a = launch(b, platform, "t-j", [lp.ROLE + "Instructor"], message_type="LtiDeepLinkingRequest",
                       **{DL: {"deep_link_return_url": return_url, "accept_types": ["ltiResourceLink"],
                               "accept_presentation_document_targets": ["iframe"]}})
    assert "deep_link_return_url is not an http(s) URL" in _reject(b, r)


@pytest.mark.parametrize("target, says", [
    ("javascript:alert(1)", "not an http(s) URL"),
    ("https://elsewhere.test/api/v1/lti/launch", "not on vdlab's own origin"),
    ("http://testserver:8080/api/v1/lti/launch", "not on vdlab's own origin"),
])
def test_target_link_uri_on_the_tools_own_origin(app, platform, target, says):
    b = browser(app)
    r, _t, _a = launch(b, platform, "s-t", [lp.ROLE + "Learner"], **{lp.CLAIM + "target_link_uri": target})
    assert says in _reject(b, r)
    r = b.get(f"{API}/lti/login", params={"iss": lp.ISSUER, "login_hint": "h", "client_id": lp.CLIENT_ID,
                                          "target_link_uri": target}, follow_redirects=False)
    assert r.status_code == 400 and says in r.json()["error"]["message"], r.text


def test_target_link_uri_https_of_the_same_host_is_accepted(app, platform):
    """Behind a TLS proxy that forwards plain http the LMS still says https://<vdlab's host>."""
    b = browser(app)
    r, _t, _a = launch(b, platform, lp.unique_sub(), [lp.ROLE + "Learner"],
                       **{lp.CLAIM + "target_link_uri": "https://testserver/api/v1/lti/launch"})
    assert r.status_code == 303, r.text
