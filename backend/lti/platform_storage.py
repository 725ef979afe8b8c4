"""Launches without third-party cookies: LTI platform storage and a session handed to the page.

Inside an LMS iframe vdlab is a third party; a browser that blocks third-party cookies (Safari, Chrome
with the setting, Firefox's strict mode) drops both the OIDC state cookie and the session cookie.
pylti1p3 has no answer (its "cookies check" page only tells the person to open a new window), so
this is hand-written after the 1EdTech *LTI Client Side postMessages* spec (platform storage), as
Canvas and Moodle 4.4+ offer it:

1. **Login.** When the login initiation carries ``lti_storage_target`` (the name of the platform's
   storage frame, or ``_parent``), vdlab answers with a page (not a 302) whose script posts
   ``lti.put_data`` for ``state_<state>`` and ``nonce_<nonce>`` to that frame (target origin: the
   platform's OIDC auth URL), waits for the ``lti.put_data.response``\\s, then goes on to the auth URL.
   The state cookie is set too: where cookies work, nothing else is needed.
2. **Launch.** A launch whose state cookie did not come back, for a login that used platform
   storage, is answered with a page whose script asks the same frame (``lti.get_data``, answers
   accepted from the platform's origin only) for the state and nonce and compares them with the
   launch's; only then does it post the launch again with the header ``X-Vdlab-Lti-Storage: checked``.
   That header cannot be sent by another site (it is not a CORS-safelisted header and vdlab answers
   no preflight), so a launch forged from elsewhere never gets past the check the page does in the
   platform's frame: this is what the cookie did (bind the launch to the browser that logged in).
3. **Session.** That launch gets no cookie: it gets a one-time code (``SESSION_CODE_TTL_S``) in the
   URL it goes on to (``/?lti_session=<code>#/assignments/7``); the app's page exchanges it
   (``POST /api/v1/lti/session``) for a bearer token it keeps in the tab (``frontend/js/session.js``).
"""

from __future__ import annotations

import hashlib
import html
import json
import re
import secrets
from typing import Any
from urllib.parse import parse_qs, urlparse

from sqlalchemy.orm import Session

from backend.lti.adapter import DbLaunchStorage

CHECKED_HEADER = "X-Vdlab-Lti-Storage"
FRAME_NAME = re.compile(r"_parent|[A-Za-z0-9_.-]{1,100}")
SESSION_CODE_TTL_S = 120


def storage_target(params: dict[str, Any]) -> str | None:
    """The platform's storage frame from the login initiation (None: it offers no platform storage)."""
    value = params.get("lti_storage_target")
    return value if isinstance(value, str) and FRAME_NAME.fullmatch(value) else None


def _login_key(state: str) -> str:
    return f"vdlab-storage-login-{hashlib.sha256(state.encode()).hexdigest()[:32]}"


def remember_login(db: Session, state: str, origin: str, target: str, ttl_s: int) -> None:
    DbLaunchStorage(db).set_value(_login_key(state), {"origin": origin, "target": target}, exp=ttl_s)


def login_of(db: Session, state: str) -> dict[str, str] | None:
    """The platform storage (origin, frame) a login with this state used, or None."""
    return DbLaunchStorage(db).get_value(_login_key(state))


def auth_request(location: str) -> tuple[str, str, str]:
    """(platform origin, state, nonce) of the auth URL pylti1p3 redirects to."""
    u = urlparse(location)
    query = parse_qs(u.query)
    return f"{u.scheme}://{u.netloc}", query["state"][0], query["nonce"][0]


def _page(title: str, status: str, data: dict[str, Any]) -> str:
    # the values go into a JSON data block, read as raw text (entities are not decoded there): <, > and &
    # as JSON escapes, so no "</script>" or "<!--" in a value can end the block early
    payload = json.dumps(data).replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    return f"""<!doctype html>
<html lang="en">
<head>
  <meta charset="utf-8">
  <meta name="viewport" content="width=device-width, initial-scale=1">
  <title>vdlab · {html.escape(title)}</title>
  <link rel="icon" href="data:,">
  <link rel="stylesheet" href="/css/app.css">
</head>
<body>
<main id="main">
  <section class="card" data-testid="lti-platform-storage">
    <p class="status" role="status">{html.escape(status)}</p>
    <p class="error" role="alert" id="lti-storage-error"></p>
  </section>
</main>
<script type="application/json" id="lti-storage-data">{payload}</script>
<script type="module" src="/js/lti-storage.js"></script>
</body>
</html>
"""


def login_page(auth_url: str, origin: str, state: str, nonce: str, target: str) -> str:
    return _page("opening the LMS link", "Opening vdlab from the LMS…",
                 {"step": "login", "auth_url": auth_url, "origin": origin, "target": target, "state": state,
                  "nonce": nonce})


def launch_check_page(id_token: str, state: str, nonce: str, origin: str, target: str) -> str:
    return _page("signing in", "Signing in through the LMS…",
                 {"step": "launch", "id_token": id_token, "state": state, "nonce": nonce, "origin": origin,
                  "target": target, "header": CHECKED_HEADER})


def _code_key(code: str) -> str:
    return f"vdlab-session-code-{hashlib.sha256(code.encode()).hexdigest()}"


def issue_session_code(db: Session, user_id: int) -> str:
    code = secrets.token_urlsafe(24)
    DbLaunchStorage(db).set_value(_code_key(code), {"user_id": user_id}, exp=SESSION_CODE_TTL_S)
    return code


def take_session_code(db: Session, code: str) -> int | None:
    """The user a one-time code was issued to; None when unknown, expired or used already."""
    storage = DbLaunchStorage(db)
    value = storage.get_value(_code_key(code))
    if value is None or not storage.take(_code_key(code)):
        return None
    return int(value["user_id"])
