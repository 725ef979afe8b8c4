"""One JSON error shape for every failure: {"error": {"code", "message", "fields"}}.

``fields`` lists per-field problems ({"field": "parameters.vehicle_mass", "message": ...}) so a
browser can show each message next to its input.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException

from labs.base import LabError

log = logging.getLogger("vdlab")


class FieldError(BaseModel):
    field: str
    message: str


class ErrorBody(BaseModel):
    code: str
    message: str
    fields: list[FieldError] = []


class ErrorResponse(BaseModel):
    error: ErrorBody


# For route decorators: responses={**ERRORS} documents the error shape in OpenAPI.
ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorResponse, "description": desc}
    for code, desc in {
        400: "Bad request",
        401: "Not signed in",
        403: "Not allowed",
        404: "Not found",
        409: "Conflict",
        413: "Body too large",
        422: "Invalid input (see error.fields)",
        429: "Too many attempts",
    }.items()
}


class ApiError(HTTPException):
    """Raise from any layer of the backend: a status, a short code and a message for a person."""

    def __init__(self, status: int, message: str, code: str | None = None, fields: list[dict] | None = None,
                 headers: dict[str, str] | None = None):
        super().__init__(status_code=status, detail=message, headers=headers)
        self.code = code or _default_code(status)
        self.fields = fields or []


def _default_code(status: int) -> str:
    return {400: "bad_request", 401: "unauthenticated", 403: "forbidden", 404: "not_found", 405: "method_not_allowed",
            409: "conflict", 413: "too_large", 422: "invalid", 429: "rate_limited"}.get(status, "error")


def body(status: int, code: str, message: str, fields: list[dict] | None = None, headers=None) -> JSONResponse:
    return JSONResponse({"error": {"code": code, "message": message, "fields": fields or []}},
                        status_code=status, headers=headers)


def validation_fields(errors: list[dict], prefix: str = "") -> list[dict]:
    """pydantic errors -> [{"field": "a.b", "message": "..."}], with the allowed range in the text."""
    out = []
    for e in errors:
        loc = [str(p) for p in e.get("loc", ()) if p not in ("body",)]
        name = ".".join(([prefix] if prefix else []) + loc)
        msg = e.get("msg", "invalid")
        if e.get("type") == "extra_forbidden":
            msg = "unknown field"
        out.append({"field": name or prefix or "body", "message": msg})
    return out


def pydantic_422(exc: ValidationError, prefix: str) -> ApiError:
    fields = validation_fields(exc.errors(), prefix)
    summary = "; ".join(f"{f['field']}: {f['message']}" for f in fields[:5])
    return ApiError(422, f"invalid {prefix or 'input'}: {summary}", fields=fields)


def install(app: FastAPI) -> None:
    @app.exception_handler(ApiError)
    async def _api_error(_req: Request, exc: ApiError):
        return body(exc.status_code, exc.code, str(exc.detail), exc.fields, exc.headers)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_req: Request, exc: StarletteHTTPException):
        message = exc.detail if isinstance(exc.detail, str) else "request failed"
        if exc.status_code == 404 and message == "Not Found":
            message = "no such route; the API is described at /docs"
        return body(exc.status_code, _default_code(exc.status_code), message, headers=getattr(exc, "headers", None))

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        from backend.deps import sign_in_refusal  # deps imports this module

        refusal = await sign_in_refusal(request)  # sign-in comes before validation
        if refusal is not None:
            return await _api_error(request, refusal)
        fields = validation_fields(list(exc.errors()))
        summary = "; ".join(f"{f['field']}: {f['message']}" for f in fields[:5])
        return body(422, "invalid", f"invalid request: {summary}", fields)

    @app.exception_handler(LabError)
    async def _lab_error(_req: Request, exc: LabError):
        status = 404 if str(exc).startswith("unknown") else 422
        return body(status, "not_found" if status == 404 else "invalid", str(exc))

    @app.exception_handler(Exception)
    async def _unexpected(_req: Request, exc: Exception):
        log.exception("unexpected error", exc_info=exc)
        return body(500, "internal", "internal error; it has been logged")
