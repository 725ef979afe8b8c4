"""OIDC login initiation and the launch: validated by pylti1p3, then mapped to vdlab.

pylti1p3 checks the state (cookie set at login), the nonce (one we issued), the registration
(issuer + client id = the ``aud``), the signature against the platform's JWKS (fetched from the
registered URL), ``exp``/``iat`` (PyJWT), the deployment id and the message claims; the adapter's
:class:`~backend.lti.adapter.Launch` adds what pylti1p3 leaves out (``exp``/``iat`` required, the client
id anywhere in ``aud``, ``azp``). Added here: the nonce is *used up* (pylti1p3 only checks that it was
issued, so the same id_token posted twice would pass: a replay).
"""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import dataclass
from typing import Any, Mapping
from urllib.parse import urlparse

import jwt as pyjwt
from pylti1p3.exception import LtiException, OIDCException
from sqlalchemy import select
from sqlalchemy.orm import Session
from starlette.responses import HTMLResponse

from backend.db.tables import Assignment, LtiContext, LtiPlatform, LtiResourceLink, User
from backend.errors import ApiError
from backend.lti import identity, platform_storage
from backend.lti.adapter import (CookieJar, DbLaunchStorage, DbToolConf, Launch, Login, LtiRequest, purge_expired,
                                 session_service)
from backend.lti.keysets import KeySetCache

CLAIM = "https://purl.imsglobal.org/spec/lti/claim/"
NRPS_CLAIM = "https://purl.imsglobal.org/spec/lti-nrps/claim/namesroleservice"
AGS_CLAIM = "https://purl.imsglobal.org/spec/lti-ags/claim/endpoint"
DL_CLAIM = "https://purl.imsglobal.org/spec/lti-dl/claim/deep_linking_settings"

LOGIN_STATE_TTL_S = 600  # a login's nonce and state: the browser comes back within seconds
LOGIN_STATES_PER_ADDRESS = 300  # live logins per client address (a class behind one NAT fits)
LAUNCH_KEPT_S = 3600  # a validated launch, for the deep-linking page that answers it


def _rejected(message: str) -> ApiError:
    return ApiError(401, f"LTI launch rejected: {message}", code="lti_rejected")


def redirect_target_problem(url: Any, tool_url: str | None = None) -> str | None:
    """Why ``url`` may not be sent a browser to (None: it may). http(s) with a host only (a
    ``javascript:`` or ``data:`` URL would run script in vdlab's origin); with ``tool_url``, on the
    tool's own origin too (its host and port; https also for a tool behind a TLS proxy that sees http)."""
    u = urlparse(str(url or ""))
    if u.scheme not in ("http", "https") or not u.netloc:
        return "is not an http(s) URL"
    if tool_url is not None:
        tool = urlparse(tool_url)
        if u.netloc.lower() != tool.netloc.lower() or u.scheme not in (tool.scheme, "https"):
            return f"is not on vdlab's own origin ({tool.scheme}://{tool.netloc})"
    return None


def login_redirect(db: Session, params: Mapping[str, Any], cookies: Mapping[str, str], secure: bool,
                   launch_url: str, client: str):
    """The platform's third-party login initiation -> 302 to its auth URL, with state cookie and nonce."""
    target = params.get("target_link_uri")
    if target is not None and (problem := redirect_target_problem(target, launch_url)):
        raise ApiError(400, f"LTI login: the target_link_uri {problem}", code="lti_login",
                       fields=[{"field": "target_link_uri", "message": problem}])
    request = LtiRequest(params, cookies, secure)
    storage = DbLaunchStorage(db)
    purge_expired(db)
    # the login's nonce and state are kept minutes, not a day, and one address (a school's NAT: a class
    # behind it) keeps a bounded number alive: login initiation needs no sign-in, anyone can call it
    marker = f"vdlab-login-{hashlib.sha256(client.encode()).hexdigest()[:20]}-"
    if storage.count_live(marker) >= LOGIN_STATES_PER_ADDRESS:
        raise ApiError(429, f"LTI login: more than {LOGIN_STATES_PER_ADDRESS} logins were started from your address "
                            f"in the last {LOGIN_STATE_TTL_S // 60} minutes; open the link again in a minute",
                       code="lti_login_limit", headers={"Retry-After": "60"})
    jar = CookieJar(request)
    login = Login(request, DbToolConf(db), session_service(request, storage, LOGIN_STATE_TTL_S), jar)
    try:
        response = login.redirect(launch_url)
    except OIDCException as exc:
        raise ApiError(400, f"LTI login: {exc}", code="lti_login",
                       fields=[{"field": "iss", "message": str(exc)}]) from None
    storage.set_value(marker + secrets.token_hex(8), True, exp=LOGIN_STATE_TTL_S)
    target = platform_storage.storage_target(params)
    if target is None:
        return response
    # the platform offers storage: state and nonce go there too (the page), the cookie stays as a fallback
    location = response.headers["location"]
    origin, state, nonce = platform_storage.auth_request(location)
    platform_storage.remember_login(db, state, origin, target, LOGIN_STATE_TTL_S)
    return jar.apply(HTMLResponse(platform_storage.login_page(location, origin, state, nonce, target)))


@dataclass
class LaunchResult:
    user: User
    course_id: int
    role: str
    kind: str  # resource | deep_link
    assignment_id: int | None = None
    launch_id: str | None = None
    via_platform_storage: bool = False  # no cookie came: the session goes to the page, not into a cookie


@dataclass
class StorageCheck:
    """The state cookie did not come back from a login that used platform storage: the page that checks
    the state and nonce there, then posts the launch again (nothing is validated or consumed yet)."""
    page: str


def _state_check(db: Session, params: Mapping[str, Any], cookies: Mapping[str, str],
                 storage_checked: bool) -> tuple[Mapping[str, str], bool] | StorageCheck:
    """(cookies for pylti1p3's state check, whether platform storage stood in for the cookie)."""
    state = str(params.get("state") or "")
    if cookies.get(f"lti1p3-{state}") == state:
        return cookies, False
    used = platform_storage.login_of(db, state)
    if used is None:
        return cookies, False  # no cookie and no platform storage: pylti1p3 refuses ("State not found")
    if not storage_checked:
        try:
            nonce = str(pyjwt.decode(str(params.get("id_token")), options={"verify_signature": False}).get("nonce"))
        except pyjwt.InvalidTokenError:
            nonce = ""
        return StorageCheck(platform_storage.launch_check_page(str(params.get("id_token")), state, nonce,
                                                               used["origin"], used["target"]))
    # the page found this state (and the nonce) in the platform's storage frame: what the cookie proves
    return {**cookies, f"lti1p3-{state}": state}, True


def key_set_wanted(db: Session, id_token: str) -> tuple[str, Any] | None:
    """(JWKS URL, key id) for the platform this id_token names (unverified: only to fetch its keys
    before the checks), None when no registered platform matches. Commits: no connection is held after."""
    try:
        header = pyjwt.get_unverified_header(id_token)
        body = pyjwt.decode(id_token, options={"verify_signature": False})
    except pyjwt.InvalidTokenError:
        return None
    aud = body.get("aud")
    audiences = [a for a in (aud if isinstance(aud, list) else [aud]) if isinstance(a, str)]
    iss = body.get("iss")
    url = None
    if isinstance(iss, str) and audiences:
        url = db.scalar(select(LtiPlatform.jwks_url).where(LtiPlatform.issuer == iss,
                                                           LtiPlatform.client_id.in_(audiences)).limit(1))
    db.commit()
    return (url, header.get("kid")) if url else None


def validate(db: Session, params: Mapping[str, Any], cookies: Mapping[str, str], secure: bool, http,
             key_sets: KeySetCache | None = None) -> Launch:
    request = LtiRequest(params, cookies, secure)
    storage = DbLaunchStorage(db)
    service = session_service(request, storage, LAUNCH_KEPT_S)
    launch = Launch(request, DbToolConf(db), service, CookieJar(request), requests_session=http, key_sets=key_sets)
    if not params.get("id_token"):
        raise ApiError(422, "the launch has no id_token", fields=[{"field": "id_token", "message": "required"}])
    try:
        data = launch.get_launch_data()
    except LtiException as exc:
        message = str(exc)
        if message.startswith("Registration not found"):  # pylti1p3's words do not say what was looked for
            message = ("no platform is registered in vdlab with this issuer and client id "
                       "(Registration not found.)")
        elif message == "Unable to find deployment":
            message = "this deployment id is not registered for the platform in vdlab (Unable to find deployment)"
        raise _rejected(message) from None
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        # a token pylti1p3 trips over (no kid in the header, a claim of the wrong type): refused, not a 500
        raise _rejected(f"malformed id_token ({type(exc).__name__}: {exc})") from None
    if not isinstance(data.get("sub"), str) or not data["sub"]:
        raise _rejected("the id_token has no subject (sub)")
    # used once: a second launch with the same id_token (or nonce) finds it gone
    if not storage.take(service._get_key("nonce", str(data.get("nonce")))):
        raise _rejected("this id_token was used already (replay)")
    return launch


def handle_launch(db: Session, params: Mapping[str, Any], cookies: Mapping[str, str], secure: bool,
                  http, launch_url: str, key_sets: KeySetCache | None = None,
                  storage_checked: bool = False) -> LaunchResult | StorageCheck:
    checked = _state_check(db, params, cookies, storage_checked)
    if isinstance(checked, StorageCheck):
        return checked
    cookies, via_platform_storage = checked
    launch = validate(db, params, cookies, secure, http, key_sets)
    data = launch.get_launch_data()
    if (problem := redirect_target_problem(data.get(CLAIM + "target_link_uri"), launch_url)) is not None:
        raise _rejected(f"the target_link_uri {problem}")
    if launch.is_deep_link_launch():
        return_url = (data.get(DL_CLAIM) or {}).get("deep_link_return_url")
        if (problem := redirect_target_problem(return_url)) is not None:
            raise _rejected(f"the deep_link_return_url {problem}")
    platform = DbToolConf(db).platform(data["iss"], launch.get_client_id())
    deployment_id = str(data.get(CLAIM + "deployment_id"))
    role = identity.course_role(data.get(CLAIM + "roles") or [])
    user = identity.person(db, platform, str(data["sub"]), data.get("name") or
                           " ".join(x for x in (data.get("given_name"), data.get("family_name")) if x),
                           data.get("email"), role)
    context = data.get(CLAIM + "context")
    if not isinstance(context, dict) or not context.get("id"):
        raise _rejected("vdlab needs a context (a course) in the launch")
    ctx = identity.context_course(db, platform, deployment_id, context)
    identity.enrol(db, ctx.course_id, user, role)
    identity.remember_mentees(db, platform, ctx.course_id, user, role, data.get(CLAIM + "role_scope_mentor"))
    _remember_services(ctx, data)
    if launch.is_deep_link_launch():
        if role != "teacher":
            raise ApiError(403, "only a teacher of the course can add vdlab content to it")
        launch_id = launch.get_launch_id()
        DbLaunchStorage(db).set_value(f"vdlab-deep-link-{launch_id}", {"user_id": user.id, "course_id": ctx.course_id},
                                      exp=LAUNCH_KEPT_S)
        return LaunchResult(user, ctx.course_id, role, "deep_link", launch_id=launch_id,
                            via_platform_storage=via_platform_storage)
    link = _resource_link(db, ctx, data)
    return LaunchResult(user, ctx.course_id, role, "resource", assignment_id=link.assignment_id if link else None,
                        via_platform_storage=via_platform_storage)


def _remember_services(ctx: LtiContext, data: Mapping[str, Any]) -> None:
    nrps = data.get(NRPS_CLAIM) or {}
    if nrps.get("context_memberships_url"):
        ctx.memberships_url = nrps["context_memberships_url"]
    ags = data.get(AGS_CLAIM) or {}
    if ags.get("lineitems"):
        ctx.lineitems_url = ags["lineitems"]
    if ags.get("scope"):
        ctx.ags_scopes = list(ags["scope"])


def _resource_link(db: Session, ctx: LtiContext, data: Mapping[str, Any]) -> LtiResourceLink | None:
    """The link row, bound to the assignment named by the link's custom parameter (deep linking sets it)."""
    claim = data.get(CLAIM + "resource_link") or {}
    if not claim.get("id"):
        return None
    link = db.scalar(select(LtiResourceLink).where(LtiResourceLink.context_id == ctx.id,
                                                   LtiResourceLink.resource_link_id == str(claim["id"])))
    if link is None:
        link = LtiResourceLink(context_id=ctx.id, resource_link_id=str(claim["id"]))
        db.add(link)
    wanted = (data.get(CLAIM + "custom") or {}).get("assignment_id")
    if wanted is not None and str(wanted).isdigit():
        a = db.get(Assignment, int(wanted))
        if a is not None and a.course_id == ctx.course_id:  # never an assignment of another course
            link.assignment_id = a.id
    ags = data.get(AGS_CLAIM) or {}
    if ags.get("lineitem"):
        link.lineitem_url = ags["lineitem"]
    db.flush()
    return link


def deep_link_owner(db: Session, launch_id: str) -> dict[str, Any] | None:
    return DbLaunchStorage(db).get_value(f"vdlab-deep-link-{launch_id}")


def restore(db: Session, launch_id: str, http) -> Launch:
    """A validated deep-linking launch kept in storage (pylti1p3's from_cache)."""
    request = LtiRequest({}, {}, False)
    storage = DbLaunchStorage(db)
    launch = Launch.from_cache(launch_id, request, DbToolConf(db), session_service(request, storage, LAUNCH_KEPT_S),
                               CookieJar(request), requests_session=http)
    return launch


def platform_of(db: Session, platform_id: int) -> LtiPlatform | None:
    return db.get(LtiPlatform, platform_id)
