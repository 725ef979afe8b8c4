"""CSV uploads: one way to take a file from a multipart field ``file`` or a raw text/csv body."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Depends, Request

from backend.accounts import decode_csv
from backend.errors import ApiError


async def _csv_upload_text(request: Request) -> str:
    """The uploaded CSV as text (UTF-8 with or without BOM, else Windows-1252)."""
    if request.headers.get("content-type", "").startswith("multipart/form-data"):
        # The context closes the spooled upload files (else each upload leaks one: ResourceWarning).
        async with request.form() as form:
            upload = form.get("file")
            if upload is None or isinstance(upload, str):
                message = "send the CSV as the multipart field 'file' (or as a text/csv body)"
                raise ApiError(422, message, fields=[{"field": "file", "message": message}])
            return decode_csv(await upload.read())
    return decode_csv(await request.body())


# A route parameter ``text: CsvUpload`` receives the file; the route itself can stay a plain ``def``
# (run in the thread pool), so its database work never blocks the event loop.
CsvUpload = Annotated[str, Depends(_csv_upload_text)]


def csv_request_body(description: str, example: str) -> dict[str, Any]:
    """``openapi_extra`` documenting both ways of sending the CSV."""
    return {
        "requestBody": {
            "required": True,
            "description": description,
            "content": {
                "multipart/form-data": {"schema": {"type": "object", "required": ["file"],
                                                   "properties": {"file": {"type": "string", "format": "binary"}}}},
                "text/csv": {"schema": {"type": "string"}, "example": example},
            },
        }
    }
