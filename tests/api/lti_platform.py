"""A small LTI 1.3 platform (an LMS) for the tests: its own RSA keys, its own endpoints.

It signs id_tokens as a real LMS does (RS256, ``kid`` of its JWKS), serves its JWKS, answers the
OAuth2 client-credentials token request (checking the tool's client assertion against the tool's
own JWKS from ``GET /api/v1/lti/jwks``), the NRPS membership list, and the AGS line items and
scores (checking the bearer token it issued). Nothing leaves the machine: the tool's
``requests.Session`` (``app.state.lti_http``) gets :class:`PlatformTransport` mounted for
``https://lms.test/``, the way an httpx mock transport would serve an httpx client.
"""

from __future__ import annotations

import json
import secrets
import time
import uuid
from dataclasses import dataclass, field
from typing import Any, Callable
from urllib.parse import parse_qs, urlparse

import jwt
import requests
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric import rsa
from requests.adapters import BaseAdapter
from requests.structures import CaseInsensitiveDict

ISSUER = "https://lms.test"
CLIENT_ID = "vdlab-client-1"
DEPLOYMENT = "deployment-1"
CONTEXT = {"id": "course-ctx-1", "label": "VD-LMS", "title": "Vehicle dynamics (LMS)"}
CLAIM = "https://purl.imsglobal.org/spec/lti/claim/"
ROLE = "http://purl.imsglobal.org/vocab/lis/v2/membership#"
SUB_ROLE = "http://purl.imsglobal.org/vocab/lis/v2/membership/"  # + "Instructor#TeachingAssistant"
INSTITUTION_ROLE = "http://purl.imsglobal.org/vocab/lis/v2/institution/person#"
SYSTEM_ROLE = "http://purl.imsglobal.org/vocab/lis/v2/system/person#"
AGS_SCOPES = ["https://purl.imsglobal.org/spec/lti-ags/scope/lineitem",
              "https://purl.imsglobal.org/spec/lti-ags/scope/result.readonly",
              "https://purl.imsglobal.org/spec/lti-ags/scope/score"]


def canvas_roles(*course_roles: str, teaches_somewhere: bool = False, account_admin: bool = False) -> list[str]:
    """The roles claim as Canvas sends it: the course (membership) roles, plus institution roles that
    say what the person is anywhere in the school (``institution/person#Instructor`` for anyone who
    teaches any course, ``#Administrator`` for an account admin) and the system role ``User``."""
    roles = [ROLE + r if "#" not in r else SUB_ROLE + r for r in course_roles]
    roles.append(INSTITUTION_ROLE + ("Instructor" if teaches_somewhere else "Student"))
    if account_admin:
        roles += [INSTITUTION_ROLE + "Administrator", SYSTEM_ROLE + "Administrator"]
    return roles + [SYSTEM_ROLE + "User"]


def new_key() -> tuple[str, dict[str, Any]]:
    key = rsa.generate_private_key(public_exponent=65537, key_size=2048)
    pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                            serialization.NoEncryption()).decode()
    public = json.loads(jwt.algorithms.RSAAlgorithm.to_jwk(key.public_key()))
    return pem, public


@dataclass
class Member:
    sub: str
    name: str
    roles: list[str]
    email: str = ""
    status: str = "Active"


@dataclass
class TestPlatform:
    tool_jwks: Callable[[], dict]  # the tool's JWKS as the platform fetches it
    kid: str = "platform-key-1"
    private_pem: str = ""
    public_jwk: dict = field(default_factory=dict)
    members: list[Member] = field(default_factory=list)
    lineitems: list[dict] = field(default_factory=list)
    scores: list[dict] = field(default_factory=list)  # (line item id, score) as received
    fail_scores: int = 0  # answer the next N score posts with 503
    tokens: set[str] = field(default_factory=set)
    requests_seen: list[str] = field(default_factory=list)
    # paging as Moodle and Canvas do it: at most page_size entries per answer, the next page in a
    # ``Link: <...>; rel="next"`` header whose URL has an opaque cursor in mixed case (used exactly as sent)
    page_size: int = 1000
    cursors: dict[str, int] = field(default_factory=dict)
    on_jwks: Callable[[], None] | None = None  # called before the JWKS is answered (a slow platform)

    def __post_init__(self) -> None:
        self.private_pem, jwk = new_key()
        self.public_jwk = {**jwk, "kid": self.kid, "alg": "RS256", "use": "sig"}

    def rotate_key(self, kid: str) -> None:
        """A new signing key under a new kid (the JWKS then serves only the new one), as platforms rotate."""
        self.kid = kid
        self.__post_init__()

    # ---------------------------------------------------------------- registration values
    def registration(self, deployments=(DEPLOYMENT,)) -> dict[str, Any]:
        return {"name": "Test LMS", "issuer": ISSUER, "client_id": CLIENT_ID,
                "auth_login_url": f"{ISSUER}/auth", "auth_token_url": f"{ISSUER}/token",
                "jwks_url": f"{ISSUER}/jwks", "deployment_ids": list(deployments)}

    # ---------------------------------------------------------------- messages
    def id_token(self, nonce: str, sub: str, roles: list[str], message_type: str = "LtiResourceLinkRequest",
                 *, resource_link: str | None = "link-1", custom: dict | None = None, lineitem: str | None = None,
                 key_pem: str | None = None, **overrides: Any) -> str:
        now = int(time.time())
        body: dict[str, Any] = {
            "iss": ISSUER, "aud": CLIENT_ID, "sub": sub, "iat": now, "exp": now + 300, "nonce": nonce,
            "name": f"Person {sub}", "email": f"{sub}@lms.test",
            CLAIM + "message_type": message_type, CLAIM + "version": "1.3.0",
            CLAIM + "deployment_id": DEPLOYMENT, CLAIM + "roles": roles, CLAIM + "context": CONTEXT,
            CLAIM + "target_link_uri": "http://testserver/api/v1/lti/launch",
            "https://purl.imsglobal.org/spec/lti-nrps/claim/namesroleservice": {
                "context_memberships_url": f"{ISSUER}/api/contexts/{CONTEXT['id']}/memberships",
                "service_versions": ["2.0"]},
            "https://purl.imsglobal.org/spec/lti-ags/claim/endpoint": {
                "scope": AGS_SCOPES, "lineitems": f"{ISSUER}/api/contexts/{CONTEXT['id']}/lineitems",
                **({"lineitem": lineitem} if lineitem else {})},
        }
        if message_type == "LtiResourceLinkRequest":
            body[CLAIM + "resource_link"] = {"id": resource_link, "title": "vdlab"}
            if custom:
                body[CLAIM + "custom"] = custom
        else:
            body["https://purl.imsglobal.org/spec/lti-dl/claim/deep_linking_settings"] = {
                "deep_link_return_url": f"{ISSUER}/deep_links/return", "accept_types": ["ltiResourceLink"],
                "accept_presentation_document_targets": ["iframe", "window"], "data": "opaque-dl-data"}
        for k, v in overrides.items():
            if v is None:
                body.pop(k, None)
            else:
                body[k] = v
        return jwt.encode(body, key_pem or self.private_pem, algorithm="RS256", headers={"kid": self.kid})

    def read_deep_link_response(self, token: str) -> dict[str, Any]:
        """Validate the tool's LtiDeepLinkingResponse with the tool's JWKS, as the LMS does."""
        header = jwt.get_unverified_header(token)
        jwk = next(k for k in self.tool_jwks()["keys"] if k["kid"] == header["kid"])
        key = jwt.algorithms.RSAAlgorithm.from_jwk(json.dumps(jwk))
        return jwt.decode(token, key, algorithms=["RS256"], audience=ISSUER, issuer=CLIENT_ID)

    def create_lineitem(self, item: dict) -> dict:
        item = {**item, "id": f"{ISSUER}/api/contexts/{CONTEXT['id']}/lineitems/{len(self.lineitems) + 1}"}
        self.lineitems.append(item)
        return item

    # ---------------------------------------------------------------- HTTP endpoints
    def handle(self, method: str, url: str, headers: dict, body: bytes) -> tuple[int, dict, Any]:
        u = urlparse(url)
        path = u.path
        self.requests_seen.append(f"{method} {path}")
        if method == "GET" and path == "/jwks":
            if self.on_jwks is not None:
                self.on_jwks()
            return 200, {}, {"keys": [self.public_jwk]}
        if method == "POST" and path == "/token":
            return self._token(parse_qs(body.decode()))
        auth = headers.get("Authorization", "")
        if not auth.startswith("Bearer ") or auth[7:] not in self.tokens:
            return 401, {}, {"error": "invalid token"}
        base = f"/api/contexts/{CONTEXT['id']}"
        if method == "GET" and path == f"{base}/memberships":
            page, link = self._page(url, [{"user_id": m.sub, "name": m.name, "email": m.email, "status": m.status,
                                           "roles": m.roles} for m in self.members])
            if page is None:
                return 400, {}, {"error": f"unknown cursor in {url}"}
            return 200, {"Content-Type": "application/vnd.ims.lti-nrps.v2.membershipcontainer+json", **link}, {
                "id": url, "context": CONTEXT, "members": page}
        if path == f"{base}/lineitems":
            if method == "GET":
                page, link = self._page(url, self.lineitems)
                if page is None:
                    return 400, {}, {"error": f"unknown cursor in {url}"}
                return 200, link, page
            return 201, {}, self.create_lineitem(json.loads(body))
        if method == "POST" and path.startswith(f"{base}/lineitems/") and path.endswith("/scores"):
            if self.fail_scores > 0:
                self.fail_scores -= 1
                return 503, {}, {"error": "try later"}
            score = json.loads(body)
            self.scores.append({"lineitem": url[: -len("/scores")], **score})
            return 200, {}, {}
        return 404, {}, {"error": f"no {method} {path}"}

    def _page(self, url: str, entries: list) -> tuple[list | None, dict[str, str]]:
        """One page of ``entries`` for this URL (None: a cursor this platform never gave out, e.g. one
        that was lowercased), and the Link header to the next page."""
        u = urlparse(url)
        cursor = (parse_qs(u.query).get("PageCursor") or [None])[0]
        if (cursor is not None and cursor not in self.cursors) or (u.query and cursor is None):
            return None, {}  # a cursor it never gave out (or "pagecursor=...": a lowercased link)
        start = self.cursors.get(cursor, 0) if cursor else 0
        page = entries[start:start + self.page_size]
        if start + self.page_size >= len(entries):
            return page, {}
        nxt = f"Pg{len(self.cursors)}X{secrets.token_hex(4).upper()}qZ"  # opaque, mixed case
        self.cursors[nxt] = start + self.page_size
        link = f"{u.scheme}://{u.netloc}{u.path}?PageCursor={nxt}"
        return page, {"Link": f'<{link}>; rel="next", <{u.scheme}://{u.netloc}{u.path}>; rel="first"'}

    def _token(self, form: dict[str, list[str]]) -> tuple[int, dict, Any]:
        assertion = (form.get("client_assertion") or [""])[0]
        try:
            header = jwt.get_unverified_header(assertion)
            jwk = next(k for k in self.tool_jwks()["keys"] if k["kid"] == header["kid"])
            key = jwt.algorithms.RSAAlgorithm.from_jwk(json.dumps(jwk))
            claims = jwt.decode(assertion, key, algorithms=["RS256"], audience=f"{ISSUER}/token")
        except (jwt.InvalidTokenError, StopIteration, ValueError) as exc:
            return 400, {}, {"error": "invalid_client", "detail": str(exc)}
        if claims.get("iss") != CLIENT_ID or claims.get("sub") != CLIENT_ID:
            return 400, {}, {"error": "invalid_client"}
        token = secrets.token_urlsafe(16)
        self.tokens.add(token)
        return 200, {}, {"access_token": token, "token_type": "Bearer", "expires_in": 3600,
                         "scope": (form.get("scope") or [""])[0]}


class PlatformTransport(BaseAdapter):
    """A requests transport that answers from the TestPlatform in this process (no sockets)."""

    def __init__(self, platform: TestPlatform):
        super().__init__()
        self.platform = platform

    def send(self, request, **kwargs):  # noqa: D401 - requests' adapter interface
        body = request.body or b""
        if isinstance(body, str):
            body = body.encode()
        status, headers, payload = self.platform.handle(request.method, request.url, dict(request.headers), body)
        response = requests.Response()
        response.status_code = status
        response.headers = CaseInsensitiveDict({"Content-Type": "application/json", **headers})
        response._content = json.dumps(payload).encode()
        response.url = request.url
        response.request = request
        response.encoding = "utf-8"
        return response

    def close(self) -> None:
        pass


def tool_session(platform: TestPlatform) -> requests.Session:
    s = requests.Session()
    s.mount(f"{ISSUER}/", PlatformTransport(platform))
    return s


def start_login(client, **params) -> dict[str, str]:
    """The LMS sends the browser to the tool's login URL; returns the auth request's parameters."""
    query = {"iss": ISSUER, "login_hint": "hint-1", "target_link_uri": "http://testserver/api/v1/lti/launch",
             "client_id": CLIENT_ID, "lti_deployment_id": DEPLOYMENT, **params}
    r = client.get("/api/v1/lti/login", params=query, follow_redirects=False)
    assert r.status_code == 302, r.text
    location = urlparse(r.headers["location"])
    assert f"{location.scheme}://{location.netloc}{location.path}" == f"{ISSUER}/auth"
    return {k: v[0] for k, v in parse_qs(location.query).items()}


def unique_sub() -> str:
    return f"u-{uuid.uuid4().hex[:8]}"
