"""Registering a platform (an LMS) with vdlab: the values the LMS shows when the tool is added.

Used by ``vdlab lti add-platform`` and ``POST /api/v1/lti/platforms`` (admins). A URL must be
http(s) with a host; an issuer is the platform's URL as it puts it in ``iss``. The same issuer may
have several client ids (one per tool registration), so (issuer, client id) is the key; registering
it again updates the URLs and adds deployment ids.
"""

from __future__ import annotations

from typing import Any, Iterable
from urllib.parse import urlparse

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.tables import LtiPlatform
from backend.errors import ApiError

URL_FIELDS = ("issuer", "auth_login_url", "auth_token_url", "jwks_url")


def _url_problem(value: str) -> str | None:
    u = urlparse(value or "")
    if u.scheme not in ("http", "https") or not u.netloc:
        return "an http(s) URL with a host, e.g. https://canvas.instructure.com"
    if any(c.isspace() for c in value):
        return "a URL has no spaces"
    return None


def add_platform(db: Session, *, issuer: str, client_id: str, auth_login_url: str, auth_token_url: str,
                 jwks_url: str, deployment_ids: Iterable[str], name: str = "",
                 auth_audience: str | None = None) -> tuple[LtiPlatform, bool]:
    """Create or update the registration; (row, created). 422 naming the field for a bad value."""
    values = {"issuer": issuer.strip(), "auth_login_url": auth_login_url.strip(),
              "auth_token_url": auth_token_url.strip(), "jwks_url": jwks_url.strip()}
    fields = [{"field": k, "message": p} for k, v in values.items() if (p := _url_problem(v))]
    client_id = (client_id or "").strip()
    if not client_id or len(client_id) > 200:
        fields.append({"field": "client_id", "message": "the client id the LMS gave the tool (1-200 characters)"})
    deployments = [d.strip() for d in deployment_ids if d and d.strip()]
    if not deployments:
        fields.append({"field": "deployment_ids", "message": "at least one deployment id (the LMS shows it)"})
    if any(len(d) > 255 for d in deployments):
        fields.append({"field": "deployment_ids", "message": "a deployment id has at most 255 characters"})
    if auth_audience is not None and auth_audience.strip() and (p := _url_problem(auth_audience.strip())):
        fields.append({"field": "auth_audience", "message": p})
    if fields:
        raise ApiError(422, "invalid platform: " + "; ".join(f"{f['field']}: {f['message']}" for f in fields),
                       fields=fields)
    row = db.scalar(select(LtiPlatform).where(LtiPlatform.issuer == values["issuer"],
                                              LtiPlatform.client_id == client_id))
    created = row is None
    if row is None:
        row = LtiPlatform(issuer=values["issuer"], client_id=client_id, deployment_ids=[])
        db.add(row)
    row.name = (name or row.name or "").strip()[:200]
    row.auth_login_url, row.auth_token_url, row.jwks_url = (values["auth_login_url"], values["auth_token_url"],
                                                            values["jwks_url"])
    row.auth_audience = auth_audience.strip() if auth_audience and auth_audience.strip() else None
    row.deployment_ids = list(dict.fromkeys([*(row.deployment_ids or []), *deployments]))
    db.flush()
    return row, created


def platform_dict(p: LtiPlatform) -> dict[str, Any]:
    return {"id": p.id, "name": p.name, "issuer": p.issuer, "client_id": p.client_id,
            "auth_login_url": p.auth_login_url, "auth_token_url": p.auth_token_url,
            "auth_audience": p.auth_audience, "jwks_url": p.jwks_url, "deployment_ids": list(p.deployment_ids or []),
            "created_at": p.created_at}


def tool_urls(base_url: str) -> dict[str, str]:
    """What to paste into the LMS: vdlab's login, launch (redirect), deep-linking and JWKS URLs."""
    base = base_url.rstrip("/")
    api = f"{base}/api/v1/lti"
    return {"login_url": f"{api}/login", "launch_url": f"{api}/launch", "redirect_uris": f"{api}/launch",
            "deep_linking_url": f"{api}/launch", "jwks_url": f"{api}/jwks", "target_link_uri": f"{api}/launch",
            "domain": base.split("://", 1)[-1]}
