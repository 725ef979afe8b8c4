"""Browser end-to-end fixtures: the real app on a free localhost port, Debian's Chromium headless.

The server is ``backend.app.create_app(Settings(...))`` on a temporary SQLite file, run by
uvicorn in a thread. The browser is the system Chromium driven by Playwright (no browser
download: school and CI networks are offline). Every page collects console errors and page
errors; a test fails when any were seen.
"""

from __future__ import annotations

import os
import shutil
import socket
import threading
import time
from pathlib import Path

import pytest

ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts" / "e2e"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]


def chromium_path() -> str | None:
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


def strict_ci() -> bool:
    """CI=true (or any value but false/0/no): the browser tests must run, never be skipped."""
    return os.environ.get("CI", "").strip().lower() not in ("", "false", "0", "no")


def browser_unavailable(reason: str):
    """A user without a browser gets a skip with the reason; CI gets a failure (green means they ran)."""
    if strict_ci():
        pytest.fail(f"{reason} (CI is set: the browser tests may not be skipped)", pytrace=False)
    pytest.skip(reason)


def pytest_collection_modifyitems(items):
    for item in items:
        if "tests/e2e" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.e2e)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LiveServer:
    def __init__(self, app, port: int):
        import uvicorn

        self.app = app
        self.port = port
        self.url = f"http://127.0.0.1:{port}"
        config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", lifespan="on")
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def start(self) -> "LiveServer":
        import httpx2 as httpx

        self.thread.start()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                if httpx.get(self.url + "/api/v1/health", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        raise RuntimeError("the app did not start within 30 s")

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=15)


@pytest.fixture(scope="module")
def live_server(tmp_path_factory):
    import labs
    from backend.app import create_app
    from backend.config import Settings
    from tests.e2e.synthetic_labs import LABS

    registry = labs.registry()
    added = [lab.id for lab in LABS if lab.id not in registry]
    for lab in LABS:
        registry.setdefault(lab.id, lab)
    tmp = tmp_path_factory.mktemp("e2e")
    settings = Settings(database_url=f"sqlite:///{tmp / 'e2e.db'}", workers=1, secret_key="e2e-secret",
                        run_wall_time_s=30.0)
    server = LiveServer(create_app(settings), _free_port()).start()
    yield server
    server.stop()
    for lab_id in added:
        registry.pop(lab_id, None)


@pytest.fixture(scope="module")
def browser():
    exe = chromium_path()
    if not exe:
        browser_unavailable("Chromium is not installed (make browser, or apt-get install chromium): browser tests skipped")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        browser_unavailable("playwright (Python) is not installed: pip install -e '.[test]'")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        yield b
        b.close()


class ConsoleLog:
    """Console errors and uncaught page errors of one page."""

    def allow(self, status: int, path: str) -> None:
        """A failed request this test provokes on purpose (e.g. a 422 shown next to a field)."""
        self.allowed.append((status, path))

    def __init__(self, page):
        self.errors: list[str] = []
        # The one failed request the app expects: GET /auth/me before sign-in (401), which Chromium
        # logs as a resource error. A test that provokes an error answer on purpose (a 422 shown
        # next to a field) declares it with allow(status, path); any other failed request counts.
        self.allowed: list[tuple[int, str]] = [(401, "/api/v1/auth/me")]
        page.on("console", self._console)
        page.on("pageerror", lambda exc: self.errors.append(f"pageerror: {exc}"))

    def _console(self, msg):
        if msg.type == "error":
            text = msg.text
            url = (msg.location or {}).get("url", "").split("?")[0]
            if "Failed to load resource" in text and any(
                    f"status of {status}" in text and url.endswith(path) for status, path in self.allowed):
                return
            self.errors.append(f"console.error: {text} @ {(msg.location or {}).get('url', '')}")


@pytest.fixture
def new_page(browser):
    """new_page() -> (page, console log); every page's errors are asserted empty at the end."""
    contexts = []
    logs: list[ConsoleLog] = []

    def make(viewport=(1360, 900)):
        ctx = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]}, accept_downloads=True)
        # generous: the machine may be shared (a page load under a load average of 20 took > 20 s);
        # a test that waits for something that never comes still fails, only later
        ctx.set_default_timeout(60_000)
        contexts.append(ctx)
        page = ctx.new_page()
        log = ConsoleLog(page)
        logs.append(log)
        return page, log

    yield make
    errors = [e for log in logs for e in log.errors]
    for ctx in contexts:
        ctx.close()
    assert not errors, "JavaScript errors in the browser:\n" + "\n".join(errors)


def make_person(app, role: str, username: str, password: str):
    from tests.conftest import make_user

    return make_user(app, role, username, password)


def sign_in(page, base_url: str, username: str, password: str, next_hash: str = "/courses") -> None:
    page.goto(f"{base_url}/#/login?next={next_hash}")
    page.fill("#login-username", username)
    page.fill("#login-password", password)
    page.click("form.login-card button[type=submit]")
    page.wait_for_selector("[data-testid=user-menu]")


def shot(page, name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path), full_page=True)
    return path
