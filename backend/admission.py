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
ahead of it is longer than the slots drain in that time: checked on arrival and every ``SHED_CHECK_S``
while it waits, from the recent holding time and, once no slot was released for half the timeout (the
slots are stuck), from the holders' age, so a burst beyond capacity is refused as soon as that is clear
instead of after the whole timeout), or that arrives while ``max_queued_requests``
(or ``max_queued_per_client`` of its client address) already wait, is answered ``503`` with a
``Retry-After`` of the gate's estimate of when a slot frees for it: it stores nothing, and a client
can simply send it again. Its body was read before it came here (``backend.request_body``): a client
that sends slowly holds no slot.

Per process, in memory: that is all it has to be. It protects this process's threads and
connections; N web processes each have their own.
"""

from __future__ import annotations

import asyncio
import collections
import itertools
import math
import time
from contextlib import asynccontextmanager
from dataclasses import dataclass
from typing import AsyncIterator, Awaitable, TypeVar

from starlette.types import ASGIApp, Receive, Scope, Send

from backend import errors

T = TypeVar("T")

SHED_CHECK_S = 0.5  # a waiting request checks this often whether it can still be served within its timeout
SHED_MARGIN = 3.0  # by the holders' age, a waiter is hopeless when a third of its expected wait exceeds its time left
POSITIONS_S = 0.1  # how old the table of places in the queue may be for those checks


class Overloaded(Exception):
    """No slot within the queue timeout (or the queue is full); ``retry_after`` in whole seconds."""

    def __init__(self, retry_after: int, message: str):
        super().__init__(message)
        self.retry_after, self.message = retry_after, message


@dataclass(eq=False)
class _Waiter:
    future: asyncio.Future  # its result: the slot's holder token
    client: str | None


class Gate:
    """A FIFO counting semaphore with a bounded wait, on the event loop (no threads).

    Each slot held has a token (``acquire`` returns it, ``release`` takes it back) and the time it was
    taken, so the gate knows how long its holders have held: the estimate of when a slot frees is the
    larger of the recent holding time and the median age of the current holders (16 slots held by
    clients that never finish say so, where the average of finished requests still said 10 ms).
    """

    def __init__(self, slots: int, queue_timeout_s: float, max_queued: int, max_queued_per_client: int | None = None):
        self.slots, self.queue_timeout_s, self.max_queued = slots, queue_timeout_s, max_queued
        self.max_queued_per_client = max_queued_per_client
        self.busy = 0
        self._waiting: collections.deque[_Waiter] = collections.deque()
        self._queued_of: collections.Counter[str | None] = collections.Counter()
        self._positions: dict[_Waiter, int] = {}  # each waiter's place in the queue, as of _positions_at
        self._positions_at = -math.inf
        self._released_at = time.monotonic()  # when a slot was last given back
        self._holders: dict[int, float] = {}  # token -> when it took its slot (monotonic)
        self._tokens = itertools.count(1)
        # Exponential average of how long a request holds a slot: the Retry-After estimate.
        self._hold_s = 0.01
        self.stats = {"admitted": 0, "refused": 0, "shed": 0, "max_waiting": 0}

    @property
    def waiting(self) -> int:
        return len(self._waiting)

    def hold_estimate_s(self, only_when_stalled: bool = False) -> float:
        """How long a slot is held now: the recent average, or the current holders' median age when longer
        (``only_when_stalled``: their age only once no slot was released for half the queue timeout, i.e.
        the slots are stuck, not a cold start whose first requests are slow)."""
        now = time.monotonic()
        if not self._holders or (only_when_stalled and now - self._released_at < self.queue_timeout_s / 2):
            return self._hold_s
        ages = sorted(now - t0 for t0 in self._holders.values())
        return max(self._hold_s, ages[len(ages) // 2])

    def expected_wait_s(self, ahead: int | None = None) -> float:
        """How long a request with ``ahead`` requests before it (default: joining the queue now) waits."""
        ahead = self.waiting if ahead is None else ahead
        return (ahead + 1) * self.hold_estimate_s() / max(1, self.slots)

    def retry_after(self, ahead: int | None = None) -> int:
        """Whole seconds until a slot should be free for a request with ``ahead`` before it (1..60)."""
        return max(1, min(60, math.ceil(self.expected_wait_s(ahead))))

    def _take(self) -> int:
        token = next(self._tokens)
        self._holders[token] = time.monotonic()
        self.stats["admitted"] += 1
        return token

    def _refuse(self, message: str, ahead: int | None = None, stat: str = "refused") -> Overloaded:
        self.stats[stat] += 1
        return Overloaded(self.retry_after(ahead), message)

    async def acquire(self, client: str | None = None) -> int:
        """Wait for a slot; its holder token (give it to :meth:`release`). Raises :class:`Overloaded`."""
        if self.busy < self.slots and not self._waiting:
            self.busy += 1
            return self._take()
        if self.waiting >= self.max_queued:
            raise self._refuse(f"the server is busy ({self.waiting} requests waiting)")
        if self.max_queued_per_client is not None and self._queued_of[client] >= self.max_queued_per_client:
            raise self._refuse(f"too many requests of this client address are waiting ({self._queued_of[client]})")
        if self._hopeless(self.waiting, self.queue_timeout_s):  # it would time out in the queue: say so now
            raise self._refuse(f"the server is busy: {self.waiting} requests are ahead, "
                               f"more than it serves in {self.queue_timeout_s:g} s")
        waiter = _Waiter(asyncio.get_running_loop().create_future(), client)
        self._waiting.append(waiter)
        self._queued_of[client] += 1
        self.stats["max_waiting"] = max(self.stats["max_waiting"], self.waiting)
        deadline = time.monotonic() + self.queue_timeout_s
        try:
            while True:
                left = deadline - time.monotonic()
                try:
                    return await asyncio.wait_for(asyncio.shield(waiter.future), min(left, SHED_CHECK_S))
                except asyncio.TimeoutError:
                    pass
                ahead = self._ahead(waiter)
                if time.monotonic() >= deadline:
                    raise self._refuse(f"the server is busy: no capacity within {self.queue_timeout_s:g} s",
                                       ahead) from None
                if self._hopeless(ahead, deadline - time.monotonic(), SHED_MARGIN):
                    # Shed now rather than at the deadline (a burst beyond capacity, clients that hold
                    # their slots): the client can come back when Retry-After says.
                    raise self._refuse(f"the server is busy: {ahead} requests ahead of this one will not be "
                                       f"served within {self.queue_timeout_s:g} s", ahead, "shed") from None
        except BaseException:  # refused, or the request's task was cancelled
            self._give_up(waiter)
            raise
        finally:
            self._queued_of[client] -= 1
            if not self._queued_of[client]:
                del self._queued_of[client]

    def _hopeless(self, ahead: int, time_left_s: float, recent_margin: float = 1.0) -> bool:
        """Whether a request with ``ahead`` before it cannot be served within ``time_left_s``: by the recent
        holding time (over ``recent_margin``), or by the current holders' age once the slots are stuck, with
        SHED_MARGIN: a refusal that was not needed is worse than a late one, and the first requests of a
        cold start hold longer than the ones after them."""
        per_slot = (ahead + 1) / max(1, self.slots)
        return (per_slot * self._hold_s / recent_margin > time_left_s
                or per_slot * self.hold_estimate_s(only_when_stalled=True) / SHED_MARGIN > time_left_s)

    def _ahead(self, waiter: _Waiter) -> int:
        """How many wait before ``waiter``: from a table of places rebuilt at most every POSITIONS_S (one
        pass over the queue shared by every waiter's check, not one per waiter)."""
        now = time.monotonic()
        if now - self._positions_at > POSITIONS_S or waiter not in self._positions:
            self._positions = {w: k for k, w in enumerate(self._waiting)}
            self._positions_at = now
        return self._positions.get(waiter, 0)

    def _give_up(self, waiter: _Waiter) -> None:
        fut = waiter.future
        if fut.done() and not fut.cancelled():
            self.release(fut.result())  # handed a slot just as the wait ended: pass it on
            return
        fut.cancel()
        try:
            self._waiting.remove(waiter)
        except ValueError:
            pass

    def release(self, token: int | None = None) -> None:
        """Give a slot back (``token`` from :meth:`acquire`; None: the latest holder's)."""
        if token is None and self._holders:
            token = max(self._holders)
        t0 = self._holders.pop(token, None)
        self._released_at = time.monotonic()
        if t0 is not None:
            self._hold_s += 0.1 * (time.monotonic() - t0 - self._hold_s)
        while self._waiting:
            waiter = self._waiting.popleft()
            if not waiter.future.done():
                waiter.future.set_result(self._take())  # the slot passes on: busy stays the same
                return
        self.busy -= 1

    @asynccontextmanager
    async def slot(self) -> AsyncIterator[None]:
        token = await self.acquire()
        try:
            yield
        finally:
            self.release(token)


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
        client = (scope.get("client") or (None,))[0]
        try:
            token = await self.gate.acquire(client)
        except Overloaded as exc:
            response = errors.body(503, "overloaded", refusal(exc), headers={"Retry-After": str(exc.retry_after)})
            await response(scope, receive, send)
            return
        held = scope.setdefault("state", {})["admission"] = _Held(self.gate, token, client)
        try:
            await self.app(scope, receive, send)
        finally:
            if held.token is not None:
                self.gate.release(held.token)


class _Held:
    """The slot this request holds right now (``token``; None while it has given it back)."""

    def __init__(self, gate: Gate, token: int, client: str | None):
        self.gate, self.token, self.client = gate, token, client


def release_slot(state) -> None:
    """Give the request's slot back while it waits without a thread or a connection (e.g. for a
    run's result). Nothing of the gate's may be used until :func:`reacquire_slot`; a request that
    ends without it is fine (the middleware releases only a slot that is held)."""
    held: _Held | None = getattr(state, "admission", None)
    if held is not None and held.token is not None:
        token, held.token = held.token, None
        held.gate.release(token)


async def reacquire_slot(state) -> None:
    """Wait for a slot again (raises :class:`Overloaded` as a new request would)."""
    held: _Held | None = getattr(state, "admission", None)
    if held is not None and held.token is None:
        held.token = await held.gate.acquire(held.client)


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
