"""A request's body is read in full before the request takes an admission slot, under a time limit.

Why (issue 20): the admission gate (``backend.admission``) admitted a request when its head had
arrived, and the route then read the body while holding the slot. 16 clients sending
``Content-Length: 1000`` and then one byte a second held all 16 slots, and every other request of the
class got a 503 after the 10 s queue wait. Here, outside the gate, the body is received first:

- a ``Content-Length`` over ``max_bytes`` is a 413 before anything is read; a chunked body (or a
  client lying in its ``Content-Length``) is a 413 when the bytes received pass the limit;
- a body that has not arrived within ``timeout_s`` is a 408 (and the connection is closed): the slow
  client held a connection and a buffer of at most ``max_bytes``, never a slot;
- the app then gets the whole body from memory at once (every route reads JSON or a small CSV file in
  full anyway), and later ``receive()`` calls (a disconnect) go to the server as before;
- the bodies being received at one time hold at most ``buffered_max`` bytes in all (default
  BUFFERED_BODIES x ``max_bytes``): past it a request is a 503 with ``Retry-After`` (and its connection
  closed), so a thousand connections each sending most of a megabyte slowly cannot hold a gigabyte.

A request without a body (GET, ``Content-Length: 0``) passes straight through.
"""

from __future__ import annotations

import asyncio

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend import errors


BUFFERED_BODIES = 64  # bodies of the largest size that may be in memory at once, being received


class ReadBodyFirst:
    """ASGI middleware: the whole body is received (at most ``max_bytes``, within ``timeout_s``) before
    the wrapped app (the admission gate) sees the request."""

    def __init__(self, app: ASGIApp, max_bytes: int, timeout_s: float, buffered_max: int | None = None):
        self.app, self.max_bytes, self.timeout_s = app, max_bytes, timeout_s
        self.buffered_max = BUFFERED_BODIES * max_bytes if buffered_max is None else buffered_max
        self.buffered = 0  # bytes held by bodies being received now (one event loop: no lock)

    def _too_large(self) -> str:
        return f"request body over {self.max_bytes} bytes"

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or ())
        length = headers.get(b"content-length", b"")
        if length.isdigit() and int(length) > self.max_bytes:
            await errors.body(413, "too_large", self._too_large())(scope, receive, send)
            return
        if length in (b"", b"0") and b"transfer-encoding" not in headers:
            await self.app(scope, receive, send)  # no body to wait for
            return
        held = [0]
        try:
            async with asyncio.timeout(self.timeout_s):
                chunks = await self._receive_all(receive, held)
        except _BuffersFull:
            await errors.body(503, "busy", "the server is receiving too many request bodies at once; send it again "
                                           "in a moment", headers={"Connection": "close", "Retry-After": "1"})(
                scope, receive, send)
            return
        except TimeoutError:
            message = (f"the request body did not arrive within {self.timeout_s:g} s "
                       "(VDLAB_REQUEST_BODY_TIMEOUT_S); send it again")
            await errors.body(408, "timeout", message, headers={"Connection": "close"})(scope, receive, send)
            return
        except _BodyTooLarge:
            await errors.body(413, "too_large", self._too_large(), headers={"Connection": "close"})(
                scope, receive, send)
            return
        finally:
            self.buffered -= held[0]  # received in full (the app has it now) or given up
        if chunks is None:
            return  # the client went away while sending: nobody to answer
        await self.app(scope, _replay(b"".join(chunks), receive), send)

    async def _receive_all(self, receive: Receive, held: list[int]) -> list[bytes] | None:
        """The body's chunks (None: the client went away); ``held[0]`` counts what this request holds
        of ``self.buffered``."""
        chunks = []
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return None
            chunk = message.get("body", b"")
            if held[0] + len(chunk) > self.max_bytes:
                raise _BodyTooLarge
            if self.buffered + len(chunk) > self.buffered_max:
                raise _BuffersFull
            held[0] += len(chunk)
            self.buffered += len(chunk)
            chunks.append(chunk)
            if not message.get("more_body", False):
                return chunks


class _BodyTooLarge(Exception):
    pass


class _BuffersFull(Exception):
    pass


def _replay(body: bytes, receive: Receive) -> Receive:
    """A ``receive`` that gives the app the buffered body first, then whatever the server sends next."""
    sent = False

    async def replay() -> Message:
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replay
