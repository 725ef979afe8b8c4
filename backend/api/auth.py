"""Routes: sign in (bearer token or browser cookie), sign out, who am I, change password.

- ``POST /auth/token``: OAuth2 password form -> bearer token (API clients, Swagger's Authorize).
- ``POST /auth/login``: JSON -> HttpOnly ``vdlab_session`` cookie + readable ``vdlab_csrf`` cookie;
  cookie requests that change state must echo the CSRF secret in ``X-CSRF-Token`` (see deps.py).

A wrong username and a wrong password give the same 401 and cost the same Argon2 verification.
Failures are rate-limited per account and per client address (``LoginFailure`` rows; see
``backend.accounts.begin_login_attempt``): over the limit every attempt is a 429 with Retry-After.
"""

from __future__ import annotations

from datetime import datetime, timezone
from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response
from fastapi.security import OAuth2PasswordRequestForm
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy import update
from sqlalchemy.orm import Session

from backend import accounts
from backend.api.users import UserOut
from backend.config import Settings
from backend.db.tables import Token, User
from backend.deps import CSRF_COOKIE, DB, SESSION_COOKIE, CurrentUser, SettingsDep, current_login
from backend.errors import ERRORS, ApiError
from backend.security import issue_token, verify_password

router = APIRouter(prefix="/auth", tags=["auth"])

BAD_LOGIN = "wrong username or password"


class TokenOut(BaseModel):
    access_token: str
    token_type: str = "bearer"
    expires_at: datetime
    user: UserOut


class LoginIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=accounts.PASSWORD_MAX)


class LoginOut(BaseModel):
    user: UserOut
    csrf_token: str = Field(description="send as X-CSRF-Token on POST/PUT/PATCH/DELETE (also in the vdlab_csrf cookie)")
    expires_at: datetime


class PasswordChange(BaseModel):
    model_config = ConfigDict(extra="forbid")
    current_password: str = Field(min_length=1, max_length=accounts.PASSWORD_MAX)
    new_password: str = Field(min_length=accounts.PASSWORD_MIN, max_length=accounts.PASSWORD_MAX)


def client_address(request: Request) -> str:
    # Behind a reverse proxy run uvicorn with --proxy-headers so this is the real client.
    return request.client.host if request.client else "unknown"


def authenticate(db: Session, settings: Settings, request: Request, username: str, password: str) -> User:
    """The user for these credentials, or 401 (same message and cost for a bad name or password) / 429."""
    client = client_address(request)
    # 429, or the attempt is stored (committed) as a failure until the password proves right
    accounts.begin_login_attempt(db, username, client, settings)
    user = accounts.find_user(db, username)
    ok = verify_password(password, user.password_hash if user else None)
    if not ok or user is None:
        raise ApiError(401, f"{BAD_LOGIN}; check both and try again", headers={"WWW-Authenticate": "Bearer"})
    accounts.clear_login_failures(db, username, client)  # this attempt's row too
    return user


@router.post("/token", response_model=TokenOut, responses={**ERRORS},
             summary="Sign in with the OAuth2 password form; returns a bearer token")
def token(form: Annotated[OAuth2PasswordRequestForm, Depends()], request: Request, db: DB,
          settings: SettingsDep) -> TokenOut:
    user = authenticate(db, settings, request, form.username, form.password)
    secret, _, row = issue_token(db, user, "bearer", settings.token_ttl_hours)
    return TokenOut(access_token=secret, expires_at=row.expires_at, user=UserOut.model_validate(user))


@router.post("/login", response_model=LoginOut, responses={**ERRORS},
             summary="Browser sign-in: sets the session and CSRF cookies")
def login(body: LoginIn, request: Request, response: Response, db: DB, settings: SettingsDep) -> LoginOut:
    user = authenticate(db, settings, request, body.username, body.password)
    secret, csrf, row = issue_token(db, user, "cookie", settings.token_ttl_hours)
    max_age = int(settings.token_ttl_hours * 3600)
    common = dict(max_age=max_age, path="/", samesite="lax", secure=settings.cookie_secure)
    response.set_cookie(SESSION_COOKIE, secret, httponly=True, **common)
    response.set_cookie(CSRF_COOKIE, csrf, httponly=False, **common)
    return LoginOut(user=UserOut.model_validate(user), csrf_token=csrf, expires_at=row.expires_at)


def _clear_cookies(response: Response, settings: Settings) -> None:
    for name, httponly in ((SESSION_COOKIE, True), (CSRF_COOKIE, False)):
        response.delete_cookie(name, path="/", samesite="lax", secure=settings.cookie_secure, httponly=httponly)


@router.post("/logout", status_code=204, response_class=Response, responses={**ERRORS},
             summary="Sign out: revokes the token or cookie this request used")
def logout(login: Annotated[Token, Depends(current_login)], db: DB, settings: SettingsDep) -> Response:
    login.revoked_at = datetime.now(timezone.utc)
    db.flush()
    response = Response(status_code=204)
    _clear_cookies(response, settings)
    return response


@router.get("/me", response_model=UserOut, responses={**ERRORS}, summary="The signed-in user")
def me(user: CurrentUser) -> UserOut:
    return UserOut.model_validate(user)


@router.post("/password", status_code=204, response_class=Response, responses={**ERRORS},
             summary="Change my password; signs out my other logins")
def change_password(body: PasswordChange, request: Request, user: CurrentUser, db: DB, settings: SettingsDep,
                    login: Annotated[Token, Depends(current_login)]) -> Response:
    client = client_address(request)
    # A stolen session must not become a password-guessing oracle: same limits as signing in.
    attempt = accounts.begin_login_attempt(db, user.username, client, settings)
    if not verify_password(body.current_password, user.password_hash):
        message = "the current password is wrong"
        raise ApiError(422, message, fields=[{"field": "current_password", "message": message}])
    accounts.forget_login_attempt(db, attempt)
    accounts.set_password(db, user, body.new_password)
    db.execute(update(Token).where(Token.user_id == user.id, Token.id != login.id, Token.revoked_at.is_(None))
               .values(revoked_at=datetime.now(timezone.utc)))
    return Response(status_code=204)
