"""A refused LTI login or launch, told to whoever sent it: a page for a person in the LMS frame, JSON
for an API client that asks for JSON, and the same words in the log.

The person sees what went wrong and that the link can be opened again from the course; the admin
(who gets a screenshot of it) sees what vdlab looked up: the issuer, the client id and the
deployment id the LMS sent. Nothing the LMS sent is trusted: the values are read without checking the
signature, cut short and HTML-escaped.
"""

from __future__ import annotations

import base64
import html
import json
import logging
from typing import Any, Mapping

from starlette.responses import HTMLResponse

from backend.errors import ApiError

log = logging.getLogger("vdlab.lti")

DEPLOYMENT_CLAIM = "https://purl.imsglobal.org/spec/lti/claim/deployment_id"


def _short(value: Any) -> str | None:
    if value is None:
        return None
    text = value if isinstance(value, str) else json.dumps(value)
    return text[:300]


def looked_up_in_token(id_token: str | None) -> dict[str, str | None]:
    """Issuer, audience and deployment id named by an id_token (not verified: only to be shown)."""
    try:
        body = json.loads(base64.urlsafe_b64decode(str(id_token).split(".")[1] + "==="))
    except (ValueError, IndexError, TypeError):
        body = None
    if not isinstance(body, dict):
        return {"issuer": None, "client_id": None, "deployment_id": None}
    return {"issuer": _short(body.get("iss")), "client_id": _short(body.get("aud")),
            "deployment_id": _short(body.get(DEPLOYMENT_CLAIM))}


def looked_up_in_login(params: Mapping[str, Any]) -> dict[str, str | None]:
    return {"issuer": _short(params.get("iss")), "client_id": _short(params.get("client_id")),
            "deployment_id": _short(params.get("lti_deployment_id"))}


def wants_page(accept: str) -> bool:
    """A person's browser: its navigations and form posts (the LMS's auto-submitted launch) ask for
    text/html; API clients (JSON, or */*) keep the JSON error."""
    return "text/html" in accept.lower()


def refused(exc: ApiError, step: str, looked_up: Mapping[str, str | None], accept: str):
    """Log the refusal; the response for a person (HTML), or the ApiError again for a JSON client."""
    message = str(exc.detail)
    log.warning("LTI %s refused (%s %s): %s; looked up: issuer=%r client_id=%r deployment_id=%r", step,
                exc.status_code, exc.code, message, looked_up.get("issuer"), looked_up.get("client_id"),
                looked_up.get("deployment_id"))
    if not wants_page(accept):
        return exc
    return HTMLResponse(page(step, message, looked_up, exc.code), status_code=exc.status_code,
                        headers=exc.headers)


def page(step: str, message: str, looked_up: Mapping[str, str | None], code: str) -> str:
    e = html.escape
    rows = "".join(f"<dt>{e(label)}</dt><dd><code>{e(looked_up.get(key) or '(none sent)')}</code></dd>"
                   for key, label in (("issuer", "Issuer (iss)"), ("client_id", "Client id (aud / client_id)"),
                                      ("deployment_id", "Deployment id")))
    return f"""<!doctype html>
<html lang="en">
<head>
  <meta charset="utf-8">
  <meta name="viewport" content="width=device-width, initial-scale=1">
  <title>vdlab · the LMS link could not be opened</title>
  <link rel="icon" href="data:,">
  <link rel="stylesheet" href="/css/app.css">
</head>
<body>
<main id="main">
  <section class="card lti-refusal" data-testid="lti-refusal" data-code="{e(code)}">
    <h1>vdlab could not open this link</h1>
    <p class="error" role="alert">{e(message)}</p>
    <p>Open the activity again from your course in the LMS. If it keeps failing, send this page to
    whoever runs vdlab at your school: the details below tell them what to check.</p>
    <h2>For the administrator</h2>
    <p class="muted">The LTI {e(step)} was refused. vdlab looked up the platform registration with these values
    (as the LMS sent them); compare them with <em>LMS platforms</em> in vdlab (docs/LTI.md).</p>
    <dl class="tool-urls">{rows}</dl>
  </section>
</main>
</body>
</html>
"""
