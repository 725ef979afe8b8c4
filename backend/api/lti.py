"""Routes: vdlab as an LTI 1.3 tool. Logic in backend/lti/ (pylti1p3 does the protocol).

For the LMS (no vdlab sign-in; the messages are signed):
    GET  /lti/jwks            the tool's public keys
    GET|POST /lti/login       OIDC third-party login initiation -> 302 to the platform's auth URL
    POST /lti/launch          the id_token: validated, mapped to an account and course, signed in
                              (session cookie), 303 to the assignment (or the deep-linking page);
                              a refusal is a page for the person in the LMS frame (JSON when asked for);
                              without cookies, through the platform's storage (backend/lti/platform_storage.py)
    POST /lti/session         a launch's one-time code -> bearer token (the page without cookies)
Teachers:
    POST /lti/deep-link/{launch_id}         pick (or create) the assignment; the signed response for the LMS
    POST /courses/{id}/lti/roster-sync      NRPS: the LMS course's members become course members
    GET  /assignments/{id}/lti/scores       the AGS passback log; POST .../resend sends failed ones again
Admins:
    GET|POST /lti/platforms, DELETE /lti/platforms/{id}   registration (also `vdlab lti add-platform`)
"""

from __future__ import annotations

import asyncio
from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, Form, Path, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse
from pydantic import BaseModel, ConfigDict, Field
from pylti1p3.exception import LtiException
from sqlalchemy import event, select

import labs
from backend import admission
from backend.api.auth import client_address
from backend.db.tables import Assignment, LtiContext, LtiPlatform, User
from backend.deps import CSRF_COOKIE, DB, MAX_ID, SESSION_COOKIE, CurrentUser, IdPath, SettingsDep, get_assignment_for, get_course_for, \
    require_global_role
from backend.errors import ERRORS, ApiError
from backend.lti import keys, launch as lti_launch, platform_storage, platforms, refusal as lti_refusal, services
from backend.lti.adapter import http_session
from backend.lti.keysets import key_set_cache
from backend.security import issue_token
from labs.base import LabError

router = APIRouter(tags=["lti"])

REDIRECT = {"description": "Redirect (Location header)", "headers": {"Location": {"schema": {"type": "string"}}}}


class Jwk(BaseModel):
    model_config = ConfigDict(extra="allow")
    kty: str
    kid: str
    alg: str
    use: str
    n: str
    e: str


class JwksOut(BaseModel):
    keys: list[Jwk]


class PlatformIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(default="", max_length=200)
    issuer: str = Field(max_length=500, description="the platform's iss, e.g. https://canvas.instructure.com")
    client_id: str = Field(max_length=200)
    auth_login_url: str = Field(max_length=1000, description="the platform's OIDC authorisation endpoint")
    auth_token_url: str = Field(max_length=1000, description="the platform's OAuth2 token endpoint (services)")
    auth_audience: str | None = Field(default=None, max_length=1000)
    jwks_url: str = Field(max_length=1000, description="the platform's public keys")
    deployment_ids: list[Annotated[str, Field(max_length=255)]] = Field(min_length=1, max_length=100)


class PlatformOut(BaseModel):
    id: int
    name: str
    issuer: str
    client_id: str
    auth_login_url: str
    auth_token_url: str
    auth_audience: str | None
    jwks_url: str
    deployment_ids: list[str]
    created_at: datetime


class ToolUrls(BaseModel):
    login_url: str
    launch_url: str
    redirect_uris: str
    deep_linking_url: str
    jwks_url: str
    target_link_uri: str
    domain: str


class PlatformsOut(BaseModel):
    items: list[PlatformOut]
    tool: ToolUrls


class DeepLinkIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    assignment_id: int | None = Field(default=None, ge=1, le=MAX_ID, description="an assignment of the course")
    lab: str | None = Field(default=None, min_length=1, max_length=64, description="or: create one from this lab")
    title: str | None = Field(default=None, min_length=1, max_length=200)


class DeepLinkOut(BaseModel):
    assignment_id: int
    return_url: str
    jwt: str
    form_html: str = Field(description="an auto-submitting form that posts the JWT to the LMS")


class RosterSyncOut(BaseModel):
    members: int
    new_accounts: int
    new_memberships: int
    inactive: int


class ScoreSendOut(BaseModel):
    id: int
    student: dict[str, Any]
    status: str
    tries: int
    score: float | None
    lineitem_url: str | None
    last_error: str | None
    created_at: datetime
    sent_at: datetime | None
    next_try_at: datetime | None


class ScoreLogOut(BaseModel):
    items: list[ScoreSendOut]
    total: int
    limit: int
    offset: int


class ResendOut(BaseModel):
    requeued: int


def _base(request: Request) -> str:
    return str(request.base_url).rstrip("/")


def _secure(request: Request, settings) -> bool:
    return request.url.scheme == "https" or bool(settings.cookie_secure)


# --------------------------------------------------------------------------------------------
# protocol endpoints (called by the LMS / the browser coming from it)
# --------------------------------------------------------------------------------------------


@router.get("/lti/jwks", response_model=JwksOut, summary="The tool's public keys (JWKS), for the LMS")
def jwks(db: DB) -> JwksOut:
    return JwksOut(**keys.jwks(db))


def _refused(request: Request, db, exc: ApiError, step: str, looked_up: dict) -> Response:
    """A refused login or launch: nothing it did is kept; a page for the person in the LMS frame (JSON
    for a client that asks for JSON: the ApiError is raised again), the same words in the log."""
    db.rollback()
    out = lti_refusal.refused(exc, step, looked_up, request.headers.get("accept", ""))
    if isinstance(out, ApiError):
        raise out
    return out


def _login(request: Request, params: dict[str, Any], db, settings) -> Response:
    launch_url = platforms.tool_urls(_base(request))["launch_url"]
    try:
        return lti_launch.login_redirect(db, params, request.cookies, _secure(request, settings), launch_url,
                                         client_address(request))
    except ApiError as exc:
        return _refused(request, db, exc, "login", lti_refusal.looked_up_in_login(params))


@router.get("/lti/login", status_code=302, response_class=Response, responses={302: REDIRECT, **ERRORS},
            summary="OIDC login initiation (the LMS sends the browser here)")
def login_get(request: Request, db: DB, settings: SettingsDep,
              iss: str = Query(max_length=500), login_hint: str = Query(max_length=2000),
              target_link_uri: str | None = Query(None, max_length=2000),
              lti_message_hint: str | None = Query(None, max_length=4000),
              client_id: str | None = Query(None, max_length=200),
              lti_deployment_id: str | None = Query(None, max_length=255),
              lti_storage_target: str | None = Query(None, max_length=100,
                                                     description="the platform's storage frame (platform storage)")) -> Response:
    return _login(request, dict(request.query_params), db, settings)


@router.post("/lti/login", status_code=302, response_class=Response, responses={302: REDIRECT, **ERRORS},
             summary="OIDC login initiation (form post)")
def login_post(request: Request, db: DB, settings: SettingsDep,
               iss: Annotated[str, Form(max_length=500)], login_hint: Annotated[str, Form(max_length=2000)],
               target_link_uri: Annotated[str | None, Form(max_length=2000)] = None,
               lti_message_hint: Annotated[str | None, Form(max_length=4000)] = None,
               client_id: Annotated[str | None, Form(max_length=200)] = None,
               lti_deployment_id: Annotated[str | None, Form(max_length=255)] = None,
               lti_storage_target: Annotated[str | None, Form(max_length=100)] = None) -> Response:
    params = {k: v for k, v in dict(iss=iss, login_hint=login_hint, target_link_uri=target_link_uri,
                                    lti_message_hint=lti_message_hint, client_id=client_id,
                                    lti_deployment_id=lti_deployment_id,
                                    lti_storage_target=lti_storage_target).items() if v is not None}
    return _login(request, params, db, settings)


class LaunchNext(BaseModel):
    location: str = Field(description="where the page goes on to: the app")
    session_code: str = Field(description="the one-time code the page swaps for a bearer token (POST /lti/session)")


@router.post("/lti/launch", status_code=303, response_class=Response, responses={
    303: REDIRECT, 200: {"model": LaunchNext, "description": "a launch without cookies (platform storage): "
                         "the checking page (text/html), then, for its own post with X-Vdlab-Lti-Storage, this"},
    **ERRORS},
             summary="The LTI launch (id_token): signs the LMS user in and opens the linked assignment")
async def launch(request: Request, db: DB, settings: SettingsDep,
                 id_token: Annotated[str, Form(max_length=100_000)],
                 state: Annotated[str, Form(max_length=500)]) -> Response:
    # The platform's key set first, from the cache or fetched with the admission slot given back (and no
    # thread or connection held): a slow JWKS URL must not hold the slots of everyone else's requests.
    http, key_sets = http_session(request.app.state), key_set_cache(request.app.state)
    wanted = await run_in_threadpool(lti_launch.key_set_wanted, db, id_token)
    if wanted is not None and key_sets.needs_fetch(*wanted):
        async def fetch() -> dict:  # started only once the slot is given back (inside without_slot)
            return await asyncio.wrap_future(key_sets.fetch(wanted[0], http))

        try:
            await admission.without_slot(request.state, fetch())
        except LtiException:
            pass  # the signature check below refuses the launch, saying why
    return await run_in_threadpool(_launch, request, db, settings, id_token, state, http, key_sets)


def _launch(request: Request, db, settings, id_token: str, state: str, http, key_sets) -> Response:
    checked = request.headers.get(platform_storage.CHECKED_HEADER) == "checked"
    try:
        result = lti_launch.handle_launch(db, {"id_token": id_token, "state": state}, request.cookies,
                                          _secure(request, settings), http,
                                          platforms.tool_urls(_base(request))["launch_url"], key_sets, checked)
    except ApiError as exc:
        return _refused(request, db, exc, "launch", lti_refusal.looked_up_in_token(id_token))
    if isinstance(result, lti_launch.StorageCheck):
        return HTMLResponse(result.page)
    if result.kind == "deep_link":
        target = f"/#/lti/deep-link/{result.launch_id}"
    elif result.assignment_id is not None:
        target = (f"/#/teach/assignments/{result.assignment_id}/gradebook" if result.role == "teacher"
                  else f"/#/assignments/{result.assignment_id}")
    else:
        target = f"/#/courses/{result.course_id}"
    if result.via_platform_storage:  # no cookie reaches vdlab in this frame: a one-time code for the page
        # answered to the launch page's own fetch, which swaps it (POST /lti/session); never in a URL
        code = platform_storage.issue_session_code(db, result.user.id)
        return JSONResponse({"location": target, "session_code": code})
    response = RedirectResponse(target, status_code=303)
    secret, csrf, _row = issue_token(db, result.user, "cookie", settings.token_ttl_hours)
    # inside an LMS iframe the cookie is third-party: only SameSite=None (with Secure) is sent there
    secure = _secure(request, settings)
    common = dict(max_age=int(settings.token_ttl_hours * 3600), path="/", secure=secure,
                  samesite="none" if secure else "lax")
    response.set_cookie(SESSION_COOKIE, secret, httponly=True, **common)
    response.set_cookie(CSRF_COOKIE, csrf, httponly=False, **common)
    return response


class SessionCodeIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    code: str = Field(min_length=8, max_length=200, description="a platform-storage launch's one-time session_code")


class SessionOut(BaseModel):
    access_token: str
    token_type: str = "bearer"
    expires_at: datetime


@router.post("/lti/session", response_model=SessionOut, responses={**ERRORS},
             summary="A launch's one-time code -> a bearer token (a launch without third-party cookies)")
def lti_session(body: SessionCodeIn, db: DB, settings: SettingsDep) -> SessionOut:
    user_id = platform_storage.take_session_code(db, body.code)
    user = db.get(User, user_id) if user_id is not None else None
    if user is None:
        raise ApiError(401, "this sign-in code is unknown, used already or expired (it lasts "
                            f"{platform_storage.SESSION_CODE_TTL_S} s): open the link in the LMS again",
                       fields=[{"field": "code", "message": "unknown, used or expired"}])
    secret, _csrf, row = issue_token(db, user, "bearer", settings.token_ttl_hours)
    return SessionOut(access_token=secret, expires_at=row.expires_at)


# --------------------------------------------------------------------------------------------
# teachers
# --------------------------------------------------------------------------------------------


class DeepLinkInfo(BaseModel):
    course_id: int


def _deep_link_course(db, user, launch_id: str) -> int:
    owner = lti_launch.deep_link_owner(db, launch_id)
    if owner is None or owner["user_id"] != user.id:
        raise ApiError(404, "no deep-linking launch of yours with this id (it lasts an hour)")
    get_course_for(db, user, owner["course_id"], "teacher")
    return owner["course_id"]


@router.get("/lti/deep-link/{launch_id}", response_model=DeepLinkInfo, responses={**ERRORS},
            summary="The course a deep-linking launch is for (the page lists its assignments)")
def deep_link_info(launch_id: Annotated[str, Path(min_length=1, max_length=200)], user: CurrentUser,
                   db: DB) -> DeepLinkInfo:
    return DeepLinkInfo(course_id=_deep_link_course(db, user, launch_id))


@router.post("/lti/deep-link/{launch_id}", response_model=DeepLinkOut, responses={**ERRORS},
             summary="Deep linking: the assignment to place in the LMS (an existing one, or a new one from a lab)")
def deep_link(launch_id: Annotated[str, Path(min_length=1, max_length=200)], body: DeepLinkIn, request: Request,
              user: CurrentUser, db: DB) -> DeepLinkOut:
    course_id = _deep_link_course(db, user, launch_id)
    if body.assignment_id is not None:
        a = db.get(Assignment, body.assignment_id)
        if a is None or a.course_id != course_id:
            raise ApiError(422, f"assignment {body.assignment_id} is not in this course",
                           fields=[{"field": "assignment_id", "message": "not an assignment of this course"}])
    elif body.lab:
        try:
            lab = labs.get_lab(body.lab)
        except LabError as exc:
            raise ApiError(422, str(exc), fields=[{"field": "lab", "message": str(exc)}]) from None
        a = Assignment(course_id=course_id, lab_id=lab.id, title=(body.title or lab.title).strip(), description="",
                       tolerances={}, parameter_overrides={})
        db.add(a)
        db.flush()
    else:
        raise ApiError(422, "give assignment_id or lab", fields=[{"field": "assignment_id", "message": "required"}])
    out = services.deep_link_response(db, launch_id, a, platforms.tool_urls(_base(request))["launch_url"],
                                      http_session(request.app.state))
    return DeepLinkOut(assignment_id=a.id, **out)


class CourseLtiOut(BaseModel):
    linked: bool  # launched from an LMS course at least once
    roster_service: bool  # the LMS told vdlab where its roster is (NRPS)
    contexts: list[dict[str, Any]]


@router.get("/courses/{course_id}/lti", response_model=CourseLtiOut, responses={**ERRORS},
            summary="Whether this course is linked to an LMS course (and can sync its roster)")
def course_lti(course_id: IdPath, user: CurrentUser, db: DB) -> CourseLtiOut:
    get_course_for(db, user, course_id, "teacher")
    rows = list(db.scalars(select(LtiContext).where(LtiContext.course_id == course_id)))
    return CourseLtiOut(linked=bool(rows), roster_service=any(r.memberships_url for r in rows),
                        contexts=[{"platform_id": r.platform_id, "context_id": r.context_id} for r in rows])


@router.post("/courses/{course_id}/lti/roster-sync", response_model=RosterSyncOut, responses={**ERRORS},
             summary="Names and Role Provisioning: the LMS course's members become members here")
def roster_sync(course_id: IdPath, request: Request, user: CurrentUser, db: DB) -> RosterSyncOut:
    get_course_for(db, user, course_id, "teacher")
    return RosterSyncOut(**services.sync_roster(db, course_id, http_session(request.app.state)))


@router.get("/assignments/{assignment_id}/lti/scores", response_model=ScoreLogOut, responses={**ERRORS},
            summary="What was sent to the LMS gradebook (AGS), newest first")
def score_log(assignment_id: IdPath, request: Request, user: CurrentUser, db: DB,
              limit: int = Query(50, ge=1), offset: int = Query(0, ge=0, le=MAX_ID)) -> ScoreLogOut:
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    limit = max(1, min(limit, request.app.state.settings.page_size_max))
    total, items = services.score_log(db, a.id, limit, offset)
    return ScoreLogOut(items=[ScoreSendOut(**i) for i in items], total=total, limit=limit, offset=offset)


@router.post("/assignments/{assignment_id}/lti/scores/resend", response_model=ResendOut, responses={**ERRORS},
             summary="Queue the failed score sends of this assignment again")
def resend_scores(assignment_id: IdPath, request: Request, user: CurrentUser, db: DB) -> ResendOut:
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    n = services.resend(db, a.id)
    if n and getattr(request.app.state, "lti_send_in_background", True):
        state, sessionmaker = request.app.state, request.app.state.sessionmaker
        event.listen(db, "after_commit", lambda _s: services.start_sender(state, sessionmaker), once=True)
    return ResendOut(requeued=n)


# --------------------------------------------------------------------------------------------
# admins: platform registration
# --------------------------------------------------------------------------------------------


@router.get("/lti/platforms", response_model=PlatformsOut, responses={**ERRORS},
            summary="Registered LMS platforms, and the tool's URLs to paste into an LMS (admin)")
def list_platforms(request: Request, user: CurrentUser, db: DB) -> PlatformsOut:
    require_global_role(user, "admin")
    rows = db.scalars(select(LtiPlatform).order_by(LtiPlatform.id))
    return PlatformsOut(items=[PlatformOut(**platforms.platform_dict(p)) for p in rows],
                        tool=ToolUrls(**platforms.tool_urls(_base(request))))


@router.post("/lti/platforms", response_model=PlatformOut, status_code=201, responses={**ERRORS},
             summary="Register an LMS platform (or update one: same issuer and client id) (admin)")
def add_platform(body: PlatformIn, user: CurrentUser, db: DB) -> PlatformOut:
    require_global_role(user, "admin")
    row, _created = platforms.add_platform(db, **body.model_dump())
    return PlatformOut(**platforms.platform_dict(row))


@router.delete("/lti/platforms/{platform_id}", status_code=204, responses={**ERRORS},
               summary="Remove a platform registration (its launches stop working) (admin)")
def delete_platform(platform_id: IdPath, user: CurrentUser, db: DB) -> Response:
    require_global_role(user, "admin")
    row = db.get(LtiPlatform, platform_id)
    if row is None:
        raise ApiError(404, f"no platform {platform_id}")
    db.delete(row)
    return Response(status_code=204)
