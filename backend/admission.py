"""Admission control: at most N requests inside the app at once, the rest wait briefly or get a 503.

Why (issue 8). A sync FastAPI request hops between worker threads: its session dependency, the
token lookup, the route and the response validation each take a thread from AnyIO's pool (40)
in turn. The token lookup checks a connection out of SQLAlchemy's pool and the request keeps it
(and, after the route's first INSERT, SQLite's write lock) until its commit at the very end. With
more requests than threads, every thread ends up with a request that waits for a connection (or
the write lock) while the requests that hold the connections wait for a thread: a lock-order
inversion that stalls the server until the 30 s pool timeout (500s) and the busy timeout
("database is locked"), with writes committed after their clients gave up.

The gate breaks the cycle by ordering the resources: a request first gets a slot here (waiting in
the event loop, holding nothing), and there are never more slots than threads or than pooled
connections (``backend.db.session`` and the lifespan size both from the same setting). So an
admitted request always finds a thread and a connection, and the only wait left is the SQLite
write lock, whose holder can always make progress.

A request that waits longer than ``request_queue_timeout_s`` for a slot, that would (the queue
ahead of it is longer than the recent service rate drains in that time), or that arrives while
``max_queued_requests`` already wait, is answered ``503`` with ``Retry-After`` before the app reads
its body: it stores nothing, and a client can simply send it again.

Per process, in memory: that is all it has to be. It protects this process's threads and
connections; N web processes each have their own.
"""

from __future__ import annotations

import asyncio
import collections
import math
import time
from contextlib import asynccontextmanager
from typing import AsyncIterator, Awaitable, TypeVar

from starlette.types import ASGIApp, Receive, Scope, Send

from backend import errors

T = TypeVar("T")


class Overloaded(Exception):
    """No slot within the queue timeout (or the queue is full); ``retry_after`` in whole seconds."""

    def __init__(self, retry_after: int, message: str):
        super().__init__(message)
        self.retry_after, self.message = retry_after, message


class Gate:
    """A FIFO counting semaphore with a bounded wait, on the event loop (no threads)."""

    def __init__(self, slots: int, queue_timeout_s: float, max_queued: int):
        self.slots, self.queue_timeout_s, self.max_queued = slots, queue_timeout_s, max_queued
        self.busy = 0
        self._waiting: collections.deque[asyncio.Future] = collections.deque()
        # Exponential average of how long a request holds a slot: the Retry-After estimate.
        self._hold_s = 0.01
        self.stats = {"admitted": 0, "refused": 0, "max_waiting": 0}

    @property
    def waiting(self) -> int:
        return len(self._waiting)

    def expected_wait_s(self) -> float:
        """How long a request joining the queue now should wait, from the recent holding times."""
        return (self.waiting + 1) * self._hold_s / max(1, self.slots)

    def retry_after(self) -> int:
        """Seconds until the queue ahead of a new request should have drained (1 at least)."""
        return max(1, min(60, math.ceil(self.expected_wait_s())))

    async def acquire(self) -> None:
        if self.busy < self.slots and not self._waiting:
            self.busy += 1
            self.stats["admitted"] += 1
            return
        if self.waiting >= self.max_queued:
            self.stats["refused"] += 1
            raise Overloaded(self.retry_after(), f"the server is busy ({self.waiting} requests waiting)")
        if self.expected_wait_s() > self.queue_timeout_s:  # it would time out in the queue: say so now
            self.stats["refused"] += 1
            raise Overloaded(self.retry_after(), f"the server is busy: {self.waiting} requests are ahead, "
                                                 f"more than it serves in {self.queue_timeout_s:g} s")
        fut: asyncio.Future = asyncio.get_running_loop().create_future()
        self._waiting.append(fut)
        self.stats["max_waiting"] = max(self.stats["max_waiting"], self.waiting)
        try:
            await asyncio.wait_for(asyncio.shield(fut), self.queue_timeout_s)
        except BaseException as exc:  # the timeout, or the request's task was cancelled
            self._give_up(fut)
            if not isinstance(exc, asyncio.TimeoutError):
                raise
            self.stats["refused"] += 1
            raise Overloaded(self.retry_after(),
                             f"the server is busy: no capacity within {self.queue_timeout_s:g} s") from None
        self.stats["admitted"] += 1  # the releaser counted us in busy already

    def _give_up(self, fut: asyncio.Future) -> None:
        if fut.done() and not fut.cancelled():
            self._release_slot()  # handed a slot just as the wait ended: pass it on
            return
        fut.cancel()
        try:
            self._waiting.remove(fut)
        except ValueError:
            pass

    def _release_slot(self) -> None:
        while self._waiting:
            fut = self._waiting.popleft()
            if not fut.done():
                fut.set_result(None)  # the slot passes on: busy stays the same
                return
        self.busy -= 1

    def release(self, held_s: float | None = None) -> None:
        if held_s is not None:
            self._hold_s += 0.1 * (held_s - self._hold_s)
        self._release_slot()

    @asynccontextmanager
    async def slot(self) -> AsyncIterator[None]:
        await self.acquire()
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.release(time.perf_counter() - t0)


class AdmissionGate:
    """ASGI middleware: every HTTP request holds a :class:`Gate` slot while the app works on it.

    The gate is kept at ``scope["state"]["admission"]`` (``request.state.admission``) so a route that
    waits a long time without a thread or a connection (``POST /runs?wait=S``) can give its slot
    back meanwhile (:func:`release_slot`, :func:`reacquire_slot`).
    """

    def __init__(self, app: ASGIApp, gate: Gate):
        self.app, self.gate = app, gate

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        try:
            await self.gate.acquire()
        except Overloaded as exc:
            response = errors.body(503, "overloaded", refusal(exc), headers={"Retry-After": str(exc.retry_after)})
            await response(scope, receive, send)
            return
        scope.setdefault("state", {})["admission"] = _Held(self.gate)
        t0 = time.perf_counter()
        try:
            await self.app(scope, receive, send)
        finally:
            held = scope["state"]["admission"]
            if held.holding:
                self.gate.release(time.perf_counter() - t0)


class _Held:
    """Whether this request holds its slot right now."""

    def __init__(self, gate: Gate):
        self.gate, self.holding = gate, True


def release_slot(state) -> None:
    """Give the request's slot back while it waits without a thread or a connection (e.g. for a
    run's result). Nothing of the gate's may be used until :func:`reacquire_slot`; a request that
    ends without it is fine (the middleware releases only a slot that is held)."""
    held: _Held | None = getattr(state, "admission", None)
    if held is not None and held.holding:
        held.holding = False
        held.gate.release()


async def reacquire_slot(state) -> None:
    """Wait for a slot again (raises :class:`Overloaded` as a new request would)."""
    held: _Held | None = getattr(state, "admission", None)
    if held is not None and not held.holding:
        await held.gate.acquire()
        held.holding = True


def refusal(exc: Overloaded) -> str:
    """What a refused request is told (with ``Retry-After: exc.retry_after``)."""
    return f"{exc.message}; send the request again in {exc.retry_after} s (nothing was stored)"


async def without_slot(state, awaitable: Awaitable[T]) -> T:
    """Await ``awaitable`` (work done elsewhere: another process, another request) with the request's slot
    given back meanwhile, then take a slot again; a 503 ``ApiError`` (nothing stored) when none comes."""
    release_slot(state)
    try:
        return await awaitable
    finally:
        try:
            await reacquire_slot(state)
        except Overloaded as exc:
            raise errors.ApiError(503, refusal(exc), code="overloaded",
                                  headers={"Retry-After": str(exc.retry_after)}) from None
