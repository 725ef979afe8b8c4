"""uvicorn's h11 protocol with the two limits a slow client needs: a request-head timeout and a
per-client-address connection cap (``vdlab serve`` uses it; issue 20).

- Head timeout. uvicorn closes a keep-alive connection after ``timeout_keep_alive`` idle seconds, but
  any byte received cancels that timer and nothing re-arms it, and a new connection has no timer at
  all: a client sending one header byte a second (or nothing) kept its connection forever. Here a
  request head must be complete within ``header_timeout_s`` of the connection opening or of the
  previous answer; otherwise the connection gets a 408 and is closed.
- Connections per client address. More than ``max_per_client`` open connections from one address are
  answered 429 and closed at once (0: no limit). Behind a reverse proxy every connection comes from the
  proxy: turn it off there and let the proxy bound its clients.

The body's own time limit is the app's (``backend.request_body``): it holds no admission slot.
"""

from __future__ import annotations

import asyncio
import collections
import json

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol


def _raw_response(status: int, reason: str, code: str, message: str, extra: str = "") -> bytes:
    body = json.dumps({"error": {"code": code, "message": message, "fields": []}}).encode()
    head = (f"HTTP/1.1 {status} {reason}\r\ncontent-type: application/json\r\ncontent-length: {len(body)}\r\n"
            f"{extra}connection: close\r\n\r\n")
    return head.encode() + body


def guarded_protocol(header_timeout_s: float, max_per_client: int) -> type[H11Protocol]:
    """An ``H11Protocol`` class for ``uvicorn.run(http=...)`` with these limits (a class per server:
    the open connections per address are counted on it)."""
    open_connections: collections.Counter[str] = collections.Counter()
    too_many = _raw_response(429, "Too Many Requests", "rate_limited",
                             f"more than {max_per_client} open connections from this address; close some "
                             "and try again", "retry-after: 1\r\n")
    too_slow = _raw_response(408, "Request Timeout", "timeout",
                             f"the request head did not arrive within {header_timeout_s:g} s")

    class GuardedH11Protocol(H11Protocol):
        _head_timer: asyncio.TimerHandle | None = None
        _counted: str | None = None

        def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
            super().connection_made(transport)
            host = self.client[0] if self.client else None
            if max_per_client and host is not None:
                if open_connections[host] >= max_per_client:
                    transport.write(too_many)
                    transport.close()
                    return
                open_connections[host] += 1
                self._counted = host
            self._arm_head_timer()

        def connection_lost(self, exc: Exception | None) -> None:
            self._disarm_head_timer()
            if self._counted is not None:
                open_connections[self._counted] -= 1
                if not open_connections[self._counted]:
                    del open_connections[self._counted]
                self._counted = None
            super().connection_lost(exc)

        def data_received(self, data: bytes) -> None:
            super().data_received(data)
            if self.conn.their_state is not h11.IDLE:  # the head of a request has arrived
                self._disarm_head_timer()

        def on_response_complete(self) -> None:
            super().on_response_complete()
            if not self.transport.is_closing() and self.conn.their_state is h11.IDLE:
                self._arm_head_timer()  # the next request's head has the same time limit

        def _arm_head_timer(self) -> None:
            self._disarm_head_timer()
            self._head_timer = self.loop.call_later(header_timeout_s, self._head_timed_out)

        def _disarm_head_timer(self) -> None:
            if self._head_timer is not None:
                self._head_timer.cancel()
                self._head_timer = None

        def _head_timed_out(self) -> None:
            self._head_timer = None
            if self.transport.is_closing() or self.conn.their_state is not h11.IDLE:
                return
            if self.conn.our_state is h11.IDLE and self.conn.trailing_data[0]:
                self.transport.write(too_slow)  # a partial head: say why it is closed
            self.transport.close()

    return GuardedH11Protocol
