"""Credentials never printed: database and queue URLs shown with their password masked.

Every banner, log line and error that names a URL goes through :func:`mask_url` (one URL) or
:func:`mask_secrets` (any text that may contain one, e.g. an exception's message): a password in the
URL's user info (``postgresql+psycopg://vdlab:SECRET@host``, ``redis://:SECRET@host``) or in its query
(``?password=SECRET``, which redis-py and libpq both accept) becomes ``***``.
:class:`MaskingFilter` does the same to every record of a logging handler, for messages we do not
write ourselves (uvicorn, a library's error).
"""

from __future__ import annotations

import logging
import re

MASK = "***"

# scheme://user:password@  (the user may be empty: redis://:password@host)
_USERINFO = re.compile(r"(?P<head>\b[A-Za-z][A-Za-z0-9+.-]*://[^:/?#@\s]*:)(?P<secret>[^\s/]*)@")
# ?password=... / &password=... (and passwd, pwd) in a URL's query
_QUERY = re.compile(r"(?P<head>[?&](?:password|passwd|pwd)=)(?P<secret>[^&#\s]*)", re.IGNORECASE)


def mask_secrets(text: object) -> str:
    """``text`` with the password of every URL in it replaced by ``***``."""
    out = _USERINFO.sub(lambda m: f"{m['head']}{MASK}@" if m["secret"] else m[0], str(text))
    return _QUERY.sub(lambda m: f"{m['head']}{MASK}" if m["secret"] else m[0], out)


def mask_url(url: object) -> str:
    """One URL (a string or a SQLAlchemy ``URL``) for showing: SQLAlchemy's own masking for its URL
    objects (``render_as_string(hide_password=True)``), :func:`mask_secrets` for any string (a
    SQLAlchemy URL string and a redis URL alike; the same masking, and no parse that could fail)."""
    render = getattr(url, "render_as_string", None)
    if render is not None:
        return mask_secrets(render(hide_password=True))
    return mask_secrets(url)


class MaskingFilter(logging.Filter):
    """A handler filter: each record's message (arguments merged in) and exception text masked."""

    def filter(self, record: logging.LogRecord) -> bool:
        try:
            message = record.getMessage()
        except Exception:  # noqa: BLE001 - a broken record is logging's problem, not ours
            return True
        masked = mask_secrets(message)
        if masked != message:
            record.msg, record.args = masked, None
        if record.exc_info and not record.exc_text:
            record.exc_text = logging.Formatter().formatException(record.exc_info)
        if record.exc_text:
            record.exc_text = mask_secrets(record.exc_text)
        return True


def mask_logging() -> None:
    """Add :class:`MaskingFilter` to every handler configured so far (the root's, each logger's, and
    logging's last resort, which prints warnings when nothing is configured)."""
    loggers = [logging.getLogger(), *(logging.getLogger(name) for name in logging.root.manager.loggerDict)]
    handlers = [h for logger in loggers for h in getattr(logger, "handlers", ())]
    for handler in [*handlers, *([logging.lastResort] if logging.lastResort else [])]:
        if not any(isinstance(f, MaskingFilter) for f in handler.filters):
            handler.addFilter(MaskingFilter())
