"""An LMS launch inside the LMS's iframe with third-party cookies blocked (issue 21, finding 6), in
headless Chromium: the test LMS's course page is served from another origin (``localhost``, its own
port) than vdlab (``127.0.0.1``), with Canvas's storage frame ``post_message_forwarding`` beside the
tool's iframe. The whole OIDC login -> auth -> launch runs in the frame: state and nonce go through the
LMS's platform storage (``lti.put_data`` / ``lti.get_data``), the session is a bearer token handed to
the page, and no vdlab cookie is needed (none is stored)."""

from __future__ import annotations

import html
import socket
import threading
from pathlib import Path
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlencode, urlparse

import pytest

from tests.api import lti_platform as lp
from tests.e2e.conftest import CHROMIUM_ARGS, ConsoleLog, browser_unavailable, chromium_path, shot

pytestmark = pytest.mark.e2e

# Canvas's storage frame: answers lti.put_data / lti.get_data for each tool origin separately
HEAD = '<!doctype html><meta charset="utf-8"><link rel="icon" href="data:,">'
STORAGE_FRAME = HEAD + """<title>storage</title><script>
const store = new Map();
window.vdlabSeen = [];
window.addEventListener("message", (ev) => {
  const m = ev.data || {};
  if (m.subject !== "lti.put_data" && m.subject !== "lti.get_data") return;
  window.vdlabSeen.push(m.subject + " " + m.key);
  const key = ev.origin + " " + m.key;
  if (m.subject === "lti.put_data") store.set(key, m.value);
  const answer = { subject: m.subject + ".response", message_id: m.message_id, key: m.key };
  if (store.has(key)) answer.value = store.get(key);
  else answer.error = { code: "bad_request", message: "no such key" };
  ev.source.postMessage(answer, ev.origin);
});
</script>"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LmsPages:
    """The LMS's browser-facing pages on http://localhost:<port>: course page, storage frame, OIDC auth."""

    def __init__(self, platform: lp.TestPlatform, tool_url: str):
        self.platform, self.tool_url = platform, tool_url
        self.port = _free_port()
        self.url = f"http://localhost:{self.port}"
        lms = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):  # quiet
                pass

            def do_GET(self):  # noqa: N802 - http.server's interface
                u = urlparse(self.path)
                if u.path == "/course":
                    body = lms.course_page()
                elif u.path == "/storage":
                    body = STORAGE_FRAME
                elif u.path == "/auth":
                    body = lms.auth_answer({k: v[0] for k, v in parse_qs(u.query).items()})
                else:
                    self.send_error(404)
                    return
                data = body.encode()
                self.send_response(200)
                self.send_header("Content-Type", "text/html; charset=utf-8")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

        self.server = ThreadingHTTPServer(("127.0.0.1", self.port), Handler)
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def registration(self) -> dict:
        return {**self.platform.registration(), "auth_login_url": f"{self.url}/auth"}

    def course_page(self) -> str:
        login = f"{self.tool_url}/api/v1/lti/login?" + urlencode({
            "iss": lp.ISSUER, "login_hint": "student-hint", "client_id": lp.CLIENT_ID,
            "lti_deployment_id": lp.DEPLOYMENT, "target_link_uri": f"{self.tool_url}/api/v1/lti/launch",
            "lti_storage_target": "post_message_forwarding"})
        return (f'{HEAD}<title>LMS course</title><h1>LMS course</h1>'
                f'<iframe name="post_message_forwarding" src="/storage" style="display:none"></iframe>'
                f'<iframe name="tool" src="{html.escape(login)}" style="width:1200px;height:800px"></iframe>')

    def auth_answer(self, q: dict) -> str:
        """The OIDC authorisation endpoint: checks what the tool sent, posts the id_token to it."""
        assert q["client_id"] == lp.CLIENT_ID and q["redirect_uri"] == f"{self.tool_url}/api/v1/lti/launch"
        assert q["response_mode"] == "form_post" and q["login_hint"] == "student-hint"
        token = self.platform.id_token(q["nonce"], "s-iframe", [lp.ROLE + "Learner"],
                                       **{lp.CLAIM + "target_link_uri": f"{self.tool_url}/api/v1/lti/launch"})
        fields = "".join(f'<input type="hidden" name="{k}" value="{html.escape(v)}">'
                         for k, v in (("id_token", token), ("state", q["state"])))
        return (f'{HEAD}<form id="f" method="post" action="{html.escape(q["redirect_uri"])}">'
                f'{fields}</form><script>document.getElementById("f").submit()</script>')

    def __enter__(self) -> "LmsPages":
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture(scope="module")
def cookieless_browser():
    """Chromium with third-party cookies blocked (the test switch for Chrome's third-party cookie
    phase-out); the tool's frame is a third party of the LMS page."""
    exe = chromium_path()
    if not exe:
        browser_unavailable("Chromium is not installed: browser tests skipped")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        browser_unavailable("playwright (Python) is not installed: pip install -e '.[test]'")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=[*CHROMIUM_ARGS, "--test-third-party-cookie-phaseout"])
        yield b
        b.close()


def test_launch_in_the_lms_iframe_without_third_party_cookies(live_server, cookieless_browser):
    from fastapi.testclient import TestClient

    from tests.e2e.conftest import make_person

    app = live_server.app
    tc = TestClient(app)
    platform = lp.TestPlatform(tool_jwks=lambda: tc.get("/api/v1/lti/jwks").json())
    app.state.lti_http = lp.tool_session(platform)  # the LMS's server side (JWKS, token) in process
    with LmsPages(platform, live_server.url) as lms:
        make_person(app, "admin", "admin_iframe", "pw-admin-iframe-secret")
        admin = tc.post("/api/v1/auth/token", data={"username": "admin_iframe", "password": "pw-admin-iframe-secret"})
        r = tc.post("/api/v1/lti/platforms", json=lms.registration(),
                    headers={"Authorization": f"Bearer {admin.json()['access_token']}"})
        assert r.status_code == 201, r.text

        ctx = cookieless_browser.new_context(viewport={"width": 1360, "height": 900})
        ctx.set_default_timeout(20_000)
        try:
            page = ctx.new_page()
            log = ConsoleLog(page)
            page.goto(f"{lms.url}/course")
            tool = page.frame(name="tool")
            tool.wait_for_selector("[data-testid=user-menu]")  # signed in, inside the LMS frame
            tool.wait_for_selector(f"text={lp.CONTEXT['title']}")
            assert "lti_session" not in tool.url  # the one-time code is gone from the address
            me = tool.evaluate("""async () => (await import('/js/api.js')).api.get('/auth/me')""")
            assert me["name"] == "Person s-iframe" and me["role"] == "student"
            storage = page.frame(name="post_message_forwarding")
            seen = storage.evaluate("window.vdlabSeen")
            assert any(s.startswith("lti.put_data state_") for s in seen), seen
            assert any(s.startswith("lti.get_data nonce_") for s in seen), seen
            # no vdlab cookie was needed, and none got through
            host_cookies = [c["name"] for c in ctx.cookies() if c["domain"] in ("127.0.0.1", "localhost")]
            assert "vdlab_session" not in host_cookies, host_cookies
            shot(page, "21-lti-iframe-no-third-party-cookies")
            # a download link works in the frame too: the click fetches the file with the token (a plain
            # link would carry no credentials: 401)
            run = tool.evaluate("""async () => {
                const { api } = await import('/js/api.js');
                let run = await api.post('/runs?wait=30', {lab: 'clutch-start', experiment: 'vehicle-start', inputs: {duration: 1.0}});
                for (let k = 0; k < 60 && !['done', 'failed'].includes(run.status); k++) {
                    await new Promise((r) => setTimeout(r, 1000));  // a first run may wait for its process
                    run = await api.get(`/runs/${run.id}`);
                }
                return run;
            }""")
            assert run["status"] == "done", run
            with page.expect_download() as download:
                tool.evaluate("""async (path) => {
                    const { downloadLink } = await import('/js/download.js');
                    const a = downloadLink(path, 'CSV', { name: 'run.csv' });
                    document.body.append(a);
                    a.click();
                }""", f"/runs/{run['id']}/data?format=csv")
            csv = Path(download.value.path()).read_text()
            assert csv.splitlines()[0].startswith("time") and len(csv.splitlines()) > 10, csv[:300]
            assert download.value.suggested_filename.endswith(".csv")
            assert not log.errors, log.errors
        finally:
            ctx.close()


def test_a_session_code_passed_on_in_an_address_signs_nobody_in(live_server, cookieless_browser):
    """Login CSRF: someone launches vdlab from their LMS without cookies, takes the one-time code their
    launch got and sends another person /?lti_session=<code>. Where the tab keeps storage (a normal
    tab), the launch page swaps its code itself, so a code in the address is dropped unused."""
    from fastapi.testclient import TestClient

    from tests.api.test_lti import browser
    from tests.api.test_lti_storage import CHECKED, storage_login
    from tests.e2e.conftest import make_person

    app = live_server.app
    tc = TestClient(app)
    platform = lp.TestPlatform(tool_jwks=lambda: tc.get("/api/v1/lti/jwks").json())
    app.state.lti_http = lp.tool_session(platform)
    app.state.lti_key_sets = None  # another test's platform had another key at the same JWKS URL
    make_person(app, "admin", "admin_code", "pw-admin-code-secret")
    admin = tc.post("/api/v1/auth/token", data={"username": "admin_code", "password": "pw-admin-code-secret"})
    assert tc.post("/api/v1/lti/platforms", json=platform.registration(),
                   headers={"Authorization": f"Bearer {admin.json()['access_token']}"}).status_code in (201, 409)
    auth = storage_login(browser(app))
    token = platform.id_token(auth["nonce"], "s-attacker", [lp.ROLE + "Learner"])
    r = browser(app).post("/api/v1/lti/launch", data={"id_token": token, "state": auth["state"]}, headers=CHECKED,
                          follow_redirects=False)
    code = r.json()["session_code"]

    ctx = cookieless_browser.new_context()  # a normal tab (top level: its storage works)
    try:
        page = ctx.new_page()
        page.goto(f"{live_server.url}/?lti_session={code}#/courses")
        page.wait_for_selector("#login-username")  # not signed in as the launcher
        assert "lti_session" not in page.url
    finally:
        ctx.close()
    # and the code was not spent: the launcher's own page could still swap it (nothing was sent)
    assert TestClient(app).post("/api/v1/lti/session", json={"code": code}).status_code == 200
