"""FastAPI dependencies: the database session, the current user, and course-scoped roles.

Authentication: ``Authorization: Bearer <token>`` (API clients), or the HttpOnly cookie
``vdlab_session`` set by the browser login. Cookie-authenticated requests that change state must
send the login's CSRF secret in the ``X-CSRF-Token`` header (double submit: the secret is also in
the readable ``vdlab_csrf`` cookie). Bearer requests need no CSRF token: a browser never attaches
them by itself.
"""

from __future__ import annotations

from typing import Annotated, Iterator

from fastapi import Depends, Path, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute
from fastapi.security import OAuth2PasswordBearer
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.config import Settings
from backend.db.tables import Assignment, Course, Membership, Token, User
from backend.errors import ApiError
from backend.security import csrf_matches, lookup_token

SESSION_COOKIE = "vdlab_session"
CSRF_COOKIE = "vdlab_csrf"
CSRF_HEADER = "X-CSRF-Token"
SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}


def get_settings_dep(request: Request) -> Settings:
    return request.app.state.settings


def get_db(request: Request) -> Iterator[Session]:
    """One session per request, committed when the route returns.

    Used with ``scope="function"`` so the commit happens *before* the response is sent: a client
    never gets a 200 for a write that then fails to commit, and its next request sees the write.
    """
    db = request.app.state.sessionmaker()
    try:
        yield db
        db.commit()
    except BaseException:
        db.rollback()
        raise
    finally:
        db.close()


DB = Annotated[Session, Depends(get_db, scope="function")]
SettingsDep = Annotated[Settings, Depends(get_settings_dep)]

# Ids are INTEGER columns: 32-bit on PostgreSQL (SQLAlchemy binds them as ``::INTEGER``, and a larger value
# is a DataError there) and 64-bit on SQLite (an OverflowError when bound). A larger number must be a 422,
# not a 500: every id and offset in a path, a query or a body is bounded by MAX_ID, the smaller of the two.
MAX_ID = 2**31 - 1
IdPath = Annotated[int, Path(ge=1, le=MAX_ID)]


def bearer_token(request: Request) -> str | None:
    header = request.headers.get("authorization", "")
    scheme, _, value = header.partition(" ")
    return value.strip() if scheme.lower() == "bearer" and value.strip() else None


# For OpenAPI only: marks every signed-in route as secured and makes the /docs "Authorize" button
# sign in through POST /auth/token. The checking is done below (bearer or cookie).
oauth2_scheme = OAuth2PasswordBearer(tokenUrl="/api/v1/auth/token", auto_error=False)


def presented_token(request: Request) -> tuple[str, bool]:
    """The token the request presents, and whether it came in the session cookie; 401 when none."""
    token = bearer_token(request)
    via_cookie = False
    if token is None:
        token = request.cookies.get(SESSION_COOKIE)
        via_cookie = token is not None
    if not token:
        raise ApiError(401, "sign in first: send 'Authorization: Bearer <token>' from POST /api/v1/auth/token",
                       headers={"WWW-Authenticate": "Bearer"})
    return token, via_cookie


async def require_token(request: Request, _openapi: Annotated[str | None, Depends(oauth2_scheme)] = None) -> None:
    """For a route that authenticates inside its own thread hop (``authenticate``): a request without
    any token is a 401 before its body is validated, as with ``CurrentUser``. No I/O."""
    presented_token(request)


def authenticate(request: Request, db: Session) -> Token:
    """The login of this request (bearer token or session cookie + CSRF), its user loaded; 401/403.

    The one way a request is authenticated: the ``current_login`` dependency calls it, and so does a
    route that does all of its database work in one thread hop (``POST /runs``)."""
    token, via_cookie = presented_token(request)
    row = lookup_token(db, token)
    if row is None:
        raise ApiError(401, "your session has expired or was signed out; sign in again",
                       headers={"WWW-Authenticate": "Bearer"})
    if via_cookie and request.method not in SAFE_METHODS and not csrf_matches(row, request.headers.get(CSRF_HEADER)):
        raise ApiError(403, f"missing or wrong {CSRF_HEADER} header (copy it from the {CSRF_COOKIE} cookie)",
                       code="csrf")
    request.state.login = row
    return row


def current_login(request: Request, db: DB, _openapi: Annotated[str | None, Depends(oauth2_scheme)] = None) -> Token:
    return authenticate(request, db)


async def current_user(login: Annotated[Token, Depends(current_login)]) -> User:
    # async: no I/O here (lookup_token loads the user with the login), and one thread hop less per request
    return login.user


CurrentUser = Annotated[User, Depends(current_user)]


# Sign-in comes before validation on every signed-in route. FastAPI reads and validates a request's
# body (and query) before, or while, it resolves the dependencies that authenticate, so a request
# with an invalid or expired token and a bad body was a 422 listing the body's fields -- telling a
# caller who is not signed in what the route expects (POST /runs, which authenticates inside its one
# thread hop, even for a well-formed body). The validation error handler (backend.errors) asks here
# first: a route that needs a sign-in answers 401 (or 403 for a cookie without its CSRF header) when
# the request is not signed in, whatever its body. Only refused requests pay for the extra lookup.


def _needs_sign_in(dependant: Dependant) -> bool:
    return any(d.call in (current_login, require_token) or _needs_sign_in(d) for d in dependant.dependencies)


def route_needs_sign_in(route: APIRoute) -> bool:
    """Whether the route authenticates (``CurrentUser``, ``current_login`` or ``require_token``).
    A walk over a few dependencies, done only for refused requests."""
    return _needs_sign_in(route.dependant)


async def sign_in_refusal(request: Request) -> ApiError | None:
    """For a request that failed validation: the 401/403 it gets instead when its route needs a
    sign-in and it has none that is valid; None when it is signed in (or the route is public)."""
    route = request.scope.get("route")
    if not isinstance(route, APIRoute) or not route_needs_sign_in(route):
        return None

    def check() -> None:
        with request.app.state.sessionmaker() as db:
            authenticate(request, db)

    try:
        await run_in_threadpool(check)
    except ApiError as exc:
        return exc
    return None


def require_global_role(user: User, *roles: str) -> None:
    if user.role not in roles:
        raise ApiError(403, f"this needs the role {' or '.join(roles)}; you are {user.role}")


def course_role(db: Session, user: User, course_id: int) -> str | None:
    """'admin', 'teacher', 'student' or None (not a member) for this user in this course."""
    if user.role == "admin":
        return "admin"
    return db.scalar(select(Membership.role).where(Membership.course_id == course_id, Membership.user_id == user.id))


def get_course_for(db: Session, user: User, course_id: int, *roles: str) -> Course:
    """The course when the user holds one of ``roles`` in it (admin always); 404 when not a member."""
    course = db.get(Course, course_id)
    role = course_role(db, user, course_id) if course else None
    if course is None or role is None:
        raise ApiError(404, f"no course {course_id} that you are a member of")
    if role != "admin" and roles and role not in roles:
        raise ApiError(403, f"this needs the course role {' or '.join(roles)}; you are {role} here")
    return course


def get_assignment_for(db: Session, user: User, assignment_id: int, *roles: str) -> tuple[Assignment, str]:
    """The assignment and the user's role in its course; 404 when the user is not in the course."""
    assignment = db.get(Assignment, assignment_id)
    role = course_role(db, user, assignment.course_id) if assignment else None
    if assignment is None or role is None:
        raise ApiError(404, f"no assignment {assignment_id} in a course of yours")
    if role != "admin" and roles and role not in roles:
        raise ApiError(403, f"this needs the course role {' or '.join(roles)}; you are {role} here")
    return assignment, role


def is_staff(role: str | None) -> bool:
    return role in ("admin", "teacher")
