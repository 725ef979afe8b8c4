"""A 422 for text containing the NUL character (U+0000), wherever it arrives: path, query, form or JSON.

PostgreSQL's text types cannot hold NUL (psycopg refuses to send it: an error, a 500), SQLite stores it,
and no name, title, answer or identifier of this service has a use for it. One check for every route,
before the route runs, so a new route or field cannot forget it; the error names the field like any
other validation error. Uploaded files (multipart) are left to their readers (backend.csvfiles).
"""

from __future__ import annotations

import json
from typing import Any, Iterator

from fastapi import Request

from backend.errors import ApiError

NUL = "\x00"
_MESSAGE = "contains the NUL character (U+0000), which no text here may contain; remove it"


def _nul_paths(value: Any, path: str) -> Iterator[str]:
    if isinstance(value, str):
        if NUL in value:
            yield path
    elif isinstance(value, dict):
        for key, item in value.items():
            name = f"{path}.{key}" if path else str(key)
            if NUL in str(key):
                yield name
            yield from _nul_paths(item, name)
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _nul_paths(item, f"{path}.{i}" if path else str(i))


def _refuse(fields: list[str]) -> None:
    if fields:
        raise ApiError(422, f"{fields[0]} {_MESSAGE}", fields=[{"field": f, "message": _MESSAGE} for f in fields])


async def refuse_nul_characters(request: Request) -> None:
    """Router dependency: path and query parameters, form fields and JSON strings (keys too)."""
    _refuse([name for name, value in request.path_params.items() if isinstance(value, str) and NUL in value])
    _refuse([name or "query" for name, value in request.query_params.multi_items() if NUL in name + value])
    if request.method in ("GET", "HEAD", "OPTIONS", "DELETE"):
        return
    content_type = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if content_type == "application/x-www-form-urlencoded":
        # FastAPI parsed the form before the dependencies run; Starlette keeps it on the request
        form = await request.form()
        _refuse([name for name, value in form.multi_items() if isinstance(value, str) and NUL in name + value])
    elif content_type == "application/json" or content_type.endswith("+json"):
        raw = await request.body()  # cached by FastAPI's own read
        # In JSON a NUL can only be written \u0000 (a raw one is invalid JSON, refused by the parser): most
        # bodies are let through by this byte search alone.
        if b"\\u0000" in raw:
            try:
                parsed = json.loads(raw)
            except ValueError:
                return  # the route's own validation answers malformed JSON
            _refuse(list(_nul_paths(parsed, "")))
