"""pylti1p3's interfaces over FastAPI and the database (the "small adapter" it needs per framework).

- :class:`LtiRequest`: the form or query parameters and the cookies of one request;
- :class:`CookieJar`: cookies pylti1p3 sets (the OIDC state), written onto our response;
- :class:`DbLaunchStorage`: pylti1p3's key-value launch storage in ``lti_launch_state`` (nonces,
  launches kept for deep linking), so a login started in one web process finishes in any other;
- :class:`DbToolConf`: registrations and deployments from ``lti_platforms`` with the tool's key;
- :func:`http_session`: the ``requests.Session`` for calls to platforms, with a timeout.
"""

from __future__ import annotations

from datetime import datetime, timedelta, timezone
from typing import Any, Mapping

import requests
from pylti1p3.cookie import CookieService
from pylti1p3.deployment import Deployment
from pylti1p3.exception import LtiException
from pylti1p3.launch_data_storage.base import LaunchDataStorage
from pylti1p3.message_launch import MessageLaunch
from pylti1p3.oidc_login import OIDCLogin
from pylti1p3.redirect import Redirect
from pylti1p3.registration import Registration
from pylti1p3.request import Request as PyltiRequest
from pylti1p3.session import SessionService
from pylti1p3.tool_config.abstract import ToolConfAbstract
from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session
from starlette.responses import RedirectResponse, Response

from backend.db.tables import LtiLaunchState, LtiPlatform
from backend.lti.keys import tool_key
from backend.lti.keysets import KeySetCache

PLATFORM_TIMEOUT_S = 10.0  # a platform that does not answer must not hold a request (or the sender) forever


class TimeoutSession(requests.Session):
    """requests has no session-wide timeout; pylti1p3 passes none. Every call gets one here."""

    def request(self, *args: Any, **kwargs: Any):  # type: ignore[override]
        kwargs.setdefault("timeout", PLATFORM_TIMEOUT_S)
        return super().request(*args, **kwargs)


def http_session(state: Any) -> requests.Session:
    """The app's session for platform calls (``app.state.lti_http``; the tests put their platform there)."""
    session = getattr(state, "lti_http", None)
    if session is None:
        session = TimeoutSession()
        session.headers["User-Agent"] = "vdlab-lti"
        state.lti_http = session
    return session


class LtiRequest(PyltiRequest):
    def __init__(self, params: Mapping[str, Any], cookies: Mapping[str, str], secure: bool):
        self._params, self._cookies, self._secure = dict(params), dict(cookies), secure
        self._session: dict[str, Any] = {}  # unused: the session service stores in the database

    @property
    def session(self) -> dict[str, Any]:
        return self._session

    def get_param(self, key: str) -> Any:
        return self._params.get(key)

    def get_cookie(self, key: str) -> str | None:
        return self._cookies.get(key)

    def is_secure(self) -> bool:
        return self._secure


class CookieJar(CookieService):
    def __init__(self, request: LtiRequest):
        self._request = request
        self.to_set: dict[str, tuple[str, int]] = {}

    def _key(self, name: str) -> str:
        return f"{self._cookie_prefix}-{name}"

    def get_cookie(self, name: str) -> str | None:
        return self._request.get_cookie(self._key(name))

    def set_cookie(self, name: str, value: str | int, exp: int | None = 3600) -> None:
        self.to_set[self._key(name)] = (str(value), int(exp or 3600))

    def apply(self, response: Response) -> Response:
        for key, (value, max_age) in self.to_set.items():
            # the launch comes back as a cross-site POST from the LMS: SameSite=None (which needs
            # Secure) is the only way the state cookie comes with it; over plain http (development,
            # tests) Lax is what a browser accepts, and a top-level form POST then still fails, as it should
            secure = self._request.is_secure()
            response.set_cookie(key, value, max_age=max_age, path="/", httponly=True, secure=secure,
                                samesite="none" if secure else "lax")
        return response


class DbLaunchStorage(LaunchDataStorage):
    """pylti1p3's launch storage in a table; keys are random (nonces, launch ids), so one global space."""

    def __init__(self, db: Session):
        super().__init__()
        self._db = db

    def can_set_keys_expiration(self) -> bool:
        return True

    def get_session_cookie_name(self) -> None:
        return None

    def get_value(self, key: str) -> Any:
        row = self._db.get(LtiLaunchState, self._prepare_key(key))
        if row is None or row.expires_at < _now():
            return None
        return row.value.get("v")

    def set_value(self, key: str, value: Any, exp: int | None = None) -> None:
        k = self._prepare_key(key)
        row = self._db.get(LtiLaunchState, k) or LtiLaunchState(key=k)
        row.value = {"v": value}
        row.expires_at = _now() + timedelta(seconds=exp or 3600)
        self._db.add(row)
        self._db.flush()

    def check_value(self, key: str) -> bool:
        return self.get_value(key) is not None

    def count_live(self, prefix: str) -> int:
        """How many unexpired keys start with ``prefix`` (vdlab's own keys: no LIKE wildcards in it)."""
        return self._db.scalar(select(func.count()).select_from(LtiLaunchState).where(
            LtiLaunchState.key.startswith(self._prepare_key(prefix)), LtiLaunchState.expires_at >= _now())) or 0

    def take(self, key: str) -> bool:
        """Delete the key; True only for the one caller that found it (a nonce is used once)."""
        result = self._db.execute(delete(LtiLaunchState).where(LtiLaunchState.key == self._prepare_key(key),
                                                               LtiLaunchState.expires_at >= _now()))
        return result.rowcount == 1


def purge_expired(db: Session) -> None:
    db.execute(delete(LtiLaunchState).where(LtiLaunchState.expires_at < _now()))


def _now() -> datetime:
    return datetime.now(timezone.utc)


def session_service(request: LtiRequest, storage: DbLaunchStorage, lifetime_s: int) -> SessionService:
    """pylti1p3's session over the table; what it stores (nonces, state, launches) lasts ``lifetime_s``."""
    service = SessionService(request)
    service.set_data_storage(storage)
    service.set_launch_data_lifetime(lifetime_s)
    return service


def registration_of(db: Session, platform: LtiPlatform) -> Registration:
    key = tool_key(db)
    reg = Registration()
    reg.set_issuer(platform.issuer).set_client_id(platform.client_id).set_key_set_url(platform.jwks_url) \
        .set_auth_login_url(platform.auth_login_url).set_auth_token_url(platform.auth_token_url) \
        .set_tool_private_key(key.private_pem).set_tool_public_key(key.public_pem)
    if platform.auth_audience:
        reg.set_auth_audience(platform.auth_audience)
    return reg


class DbToolConf(ToolConfAbstract):
    """Registrations from ``lti_platforms``: many client ids per issuer (LTI 1.3's own rule)."""

    def __init__(self, db: Session):
        super().__init__()
        self._db = db

    def check_iss_has_one_client(self, iss: str) -> bool:
        return False

    def check_iss_has_many_clients(self, iss: str) -> bool:
        return True

    def platform(self, iss: str, client_id: str | None) -> LtiPlatform | None:
        q = select(LtiPlatform).where(LtiPlatform.issuer == iss)
        rows = list(self._db.scalars(q))
        if client_id is None:  # a login initiation may omit client_id: fine when the issuer has one
            return rows[0] if len(rows) == 1 else None
        return next((p for p in rows if p.client_id == client_id), None)

    def client_ids(self, iss: str) -> set[str]:
        return set(self._db.scalars(select(LtiPlatform.client_id).where(LtiPlatform.issuer == iss)))

    def find_registration_by_issuer(self, iss: str, *args: Any, **kwargs: Any) -> Registration | None:
        p = self.platform(iss, None)
        return registration_of(self._db, p) if p else None

    def find_registration_by_params(self, iss: str, client_id: str | None, *args: Any, **kwargs: Any):
        p = self.platform(iss, client_id)
        return registration_of(self._db, p) if p else None

    def find_deployment(self, iss: str, deployment_id: str) -> Deployment | None:
        return self.find_deployment_by_params(iss, deployment_id, None)

    def find_deployment_by_params(self, iss: str, deployment_id: str, client_id: str | None, *args: Any,
                                  **kwargs: Any) -> Deployment | None:
        p = self.platform(iss, client_id)
        if p is None or deployment_id not in (p.deployment_ids or []):
            return None
        return Deployment().set_deployment_id(deployment_id)


class _Redirect(Redirect):
    def __init__(self, location: str, cookies: CookieJar):
        self._location, self._cookies = location, cookies

    def do_redirect(self) -> Response:
        return self._cookies.apply(RedirectResponse(self._location, status_code=302))

    def do_js_redirect(self) -> Response:  # pragma: no cover - vdlab uses the plain redirect
        return self.do_redirect()

    def set_redirect_url(self, location: str) -> None:
        self._location = location

    def get_redirect_url(self) -> str:
        return self._location


class Login(OIDCLogin):
    def get_redirect(self, url: str) -> _Redirect:
        return _Redirect(url, self._cookie_service)


_fallback_key_sets: KeySetCache | None = None


def _shared_key_sets() -> KeySetCache:
    """One cache for launches made without the app's (a new one per launch had its own thread pool)."""
    global _fallback_key_sets
    if _fallback_key_sets is None:
        _fallback_key_sets = KeySetCache()
    return _fallback_key_sets


class Launch(MessageLaunch):
    """pylti1p3's launch with the OIDC / LTI 1.3 token rules it leaves out (core 5.1.2, OIDC core 3.1.3.7):

    - ``exp`` and ``iat`` are required (PyJWT checks them only when present);
    - the client id is the ``aud`` entry this tool is registered as, wherever it stands in a list
      (pylti1p3 takes ``aud[0]`` and refused ``[other, us]``);
    - ``azp`` is required with several audiences, and whenever present it must be this tool's client id.
    """

    def __init__(self, *args: Any, key_sets: KeySetCache | None = None, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.set_jwt_verify_options({"verify_aud": False, "require": ["exp", "iat"]})  # aud: checked below
        self._key_sets = key_sets  # None: a launch restored from storage (validated already, fetches nothing)

    def fetch_public_key(self, key_set_url: str) -> dict:  # type: ignore[override]
        """The platform's key set from the per-process cache (see keysets.py), not a fetch per launch."""
        cache = self._key_sets or _shared_key_sets()
        return cache.key_set(key_set_url, self._jwt.get("header", {}).get("kid"), self._requests_session)

    def _get_request_param(self, key: str) -> Any:
        return self._request.get_param(key)

    def get_client_id(self) -> str:
        body = self._get_jwt_body()
        aud = body.get("aud")
        if not isinstance(aud, list):
            return aud  # type: ignore[return-value]
        known = self._tool_config.client_ids(str(body.get("iss") or ""))
        ours = [a for a in aud if a in known]
        if body.get("azp") in ours:  # OIDC: azp names the party the token is for
            return body["azp"]
        return ours[0] if ours else (aud[0] if aud else None)  # type: ignore[return-value]

    def validate_registration(self) -> "Launch":
        super().validate_registration()
        body = self._get_jwt_body()
        aud, azp = body.get("aud"), body.get("azp")
        if isinstance(aud, list) and len(aud) > 1 and azp is None:
            raise LtiException("the id_token has several audiences and no azp (LTI 1.3 core 5.1.2 requires it)")
        if azp is not None and azp != self._registration.get_client_id():
            raise LtiException(f"azp {str(azp)[:200]!r} is not this tool's client id")
        # (the client id is in aud: the registration was found by the aud entry get_client_id picked)
        return self
