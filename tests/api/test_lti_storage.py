"""Launches without third-party cookies (issue 21, finding 6), the server's side: a login initiation
with ``lti_storage_target`` answers a page that puts state and nonce in the platform's storage; a
launch without the state cookie gets the page that checks them there; only the launch posted again
with the checked header signs in, with a one-time code (not a cookie) that the page swaps for a
bearer token. The browser's side (postMessage to the storage frame) is tests/e2e/test_lti_iframe.py."""

from __future__ import annotations

import json
import re
from urllib.parse import parse_qs, urlparse

from fastapi.testclient import TestClient

from tests.api import lti_platform as lp
from tests.api.test_lti import API, _reject, browser, platform  # noqa: F401 (fixture)

CHECKED = {"X-Vdlab-Lti-Storage": "checked"}


def page_data(html: str) -> dict:
    m = re.search(r'<script type="application/json" id="lti-storage-data">(.*?)</script>', html, re.S)
    assert m, html
    assert "<" not in m.group(1) and "&" not in m.group(1)  # nothing in a value can end the block
    return json.loads(m.group(1))


def storage_login(b: TestClient) -> dict:
    r = b.get(f"{API}/lti/login", params={"iss": lp.ISSUER, "login_hint": "h", "client_id": lp.CLIENT_ID,
                                          "lti_deployment_id": lp.DEPLOYMENT,
                                          "lti_storage_target": "post_message_forwarding"}, follow_redirects=False)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html"), r.text
    assert "/js/lti-storage.js" in r.text
    data = page_data(r.text)
    auth = {k: v[0] for k, v in parse_qs(urlparse(data["auth_url"]).query).items()}
    assert data["step"] == "login" and data["target"] == "post_message_forwarding" and data["origin"] == lp.ISSUER
    assert data["state"] == auth["state"] and data["nonce"] == auth["nonce"]
    return auth


def test_launch_through_platform_storage_gives_a_bearer_session_not_a_cookie(app, platform):
    login_browser = browser(app)
    auth = storage_login(login_browser)
    token = platform.id_token(auth["nonce"], "s-ps", [lp.ROLE + "Learner"])
    frame = browser(app)  # the launch arrives without the state cookie (blocked in the LMS frame)
    r = frame.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]}, follow_redirects=False)
    assert r.status_code == 200 and 'data-testid="lti-platform-storage"' in r.text, r.text
    check = page_data(r.text)
    assert check["step"] == "launch" and check["state"] == auth["state"] and check["nonce"] == auth["nonce"]
    assert check["origin"] == lp.ISSUER and check["target"] == "post_message_forwarding"
    assert "vdlab_session" not in frame.cookies

    # the page found state and nonce in the platform's storage: it posts again with the header
    r = frame.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]}, headers=CHECKED,
                   follow_redirects=False)
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["location"].startswith("/#/courses/")  # the code is not in the address: it could be passed on
    assert "session" not in out["location"]
    assert "vdlab_session" not in frame.cookies and "set-cookie" not in r.headers
    code = out["session_code"]
    r = frame.post(f"{API}/lti/session", json={"code": code})
    assert r.status_code == 200, r.text
    bearer = {"Authorization": f"Bearer {r.json()['access_token']}"}
    me = TestClient(app).get(f"{API}/auth/me", headers=bearer)
    assert me.status_code == 200 and me.json()["name"] == "Person s-ps"
    assert frame.post(f"{API}/lti/session", json={"code": code}).status_code == 401  # one time only
    # and the id_token cannot be used again
    r = frame.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]}, headers=CHECKED,
                   follow_redirects=False)
    _reject(frame, r)


def test_the_checked_header_does_nothing_for_a_login_without_platform_storage(app, platform):
    auth = lp.start_login(browser(app))  # a cookie login
    token = platform.id_token(auth["nonce"], "s-ps2", [lp.ROLE + "Learner"])
    other = browser(app)
    r = other.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]}, headers=CHECKED,
                   follow_redirects=False)
    assert "State not found" in _reject(other, r)


def test_where_the_cookie_comes_back_the_storage_login_is_a_cookie_launch(app, platform):
    b = browser(app)
    auth = storage_login(b)  # the page also set the state cookie (the fallback)
    token = platform.id_token(auth["nonce"], "s-ps3", [lp.ROLE + "Learner"])
    r = b.post(f"{API}/lti/launch", data={"id_token": token, "state": auth["state"]}, follow_redirects=False)
    assert r.status_code == 303 and b.cookies.get("vdlab_session"), r.text


def test_unknown_session_code_is_a_401(app):
    r = TestClient(app).post(f"{API}/lti/session", json={"code": "not-a-code-at-all"})
    assert r.status_code == 401 and r.json()["error"]["fields"][0]["field"] == "code"
