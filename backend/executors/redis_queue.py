"""The queue executor: runs go to a queue on Redis; ``vdlab worker`` (queue_worker.py) executes them anywhere.

Chosen when ``VDLAB_QUEUE_URL`` (redis://...) is set. The queue is Redis's reliable-queue pattern (a run
moves atomically from the waiting set into the hash of the worker that took it, and stays there until
that worker acknowledges it; a worker's lease key expires when it stops beating, and any worker's
maintenance timer hands a lapsed worker's runs back), written as four short Lua scripts, so each step is
one round trip and atomic. Why not RQ any more: its worker spent 21 Redis round trips (66 commands) and
3.6 ms of Python per no-op job (SimpleWorker, measured with rq 3.1; its forking worker more), where the
issue allows ~10 round trips per run all told; and its maintenance ran only between jobs.

Keys, under ``vdlab:<queue_name>:``

* ``pending`` sorted set of run ids waiting, scored for fair share (below); ``jobs`` hash run id ->
  payload (JSON, with ``attempt``, ``limit`` and ``owner``): the job exists from enqueue to acknowledgement;
* ``wake`` list of tokens (at most one per waiting run) that idle workers block on;
* ``workers`` set of worker ids; ``lease:<id>`` expires when the worker stops beating; ``active:<id>``
  hash of the runs it holds;
* ``fair`` hash owner -> the round of their last queued run, ``round`` the round last served;
* channel ``finished``: a run id, published after its outcome is committed (wakes ``?wait=S``).

Fair share by owner: a run is queued in round max(round served, its owner's last round) + 1, and runs
are taken by round, then by run id. So each user with runs waiting gets one run per round, whoever
queued 500 at once: a new user's first run waits for at most one run of each other user, not for the
500 (start-time fair queueing with unit cost).

Per run, all told: enqueue 1 round trip (web), take 1 and acknowledge 1 (worker), plus a wake-up 1 when
the worker was idle; ``?wait=S`` none (one subscription per web process, registered before the enqueue,
so no database read is needed to learn that the run finished before the wait began).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import logging
import threading
import time
from typing import Any

import anyio
import redis
from redis.exceptions import RedisError
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from backend.config import Settings
from backend.db.tables import Run
from backend.executors import ExecutorUnavailable
from backend.executors.instances import QUEUE_OWNER
from backend.executors.job import ACTIVE, wall_limit
from backend.redact import mask_url

log = logging.getLogger("vdlab.runs")

RETRY_AFTER_S = 10  # told to a client when Redis is unreachable

# Each script's KEYS are the same list (Keys.all) so one call site fits every script.
_ENQUEUE = """
local v = tonumber(redis.call('GET', KEYS[6]) or '0')
local last = tonumber(redis.call('HGET', KEYS[5], ARGV[3]) or '0')
local r = math.max(v, last) + 1
redis.call('HSET', KEYS[5], ARGV[3], r)
redis.call('HSET', KEYS[2], ARGV[1], ARGV[2])
redis.call('ZADD', KEYS[1], r, ARGV[1])
redis.call('LPUSH', KEYS[3], '1')
return r
"""
# ARGV: n, n pairs (run id, announcement), want (1/0). Acknowledge finished runs (forget, announce), then
# take one.
_TAKE = """
local n = tonumber(ARGV[1])
for i = 0, n - 1 do
  redis.call('HDEL', KEYS[4], ARGV[2 + 2 * i])
  redis.call('HDEL', KEYS[2], ARGV[2 + 2 * i])
  redis.call('PUBLISH', KEYS[7], ARGV[3 + 2 * i])
end
if ARGV[2 * n + 2] ~= '1' then return false end
while true do
  local m = redis.call('ZPOPMIN', KEYS[1])
  if #m == 0 then
    redis.call('DEL', KEYS[3])
    return false
  end
  redis.call('SET', KEYS[6], m[2])
  local left = redis.call('ZCARD', KEYS[1])
  if left == 0 then redis.call('DEL', KEYS[3]) else redis.call('LTRIM', KEYS[3], 0, left - 1) end
  local payload = redis.call('HGET', KEYS[2], m[1])
  if payload then
    redis.call('HSET', KEYS[4], m[1], '1')
    return payload
  end
end
"""
# ARGV: run id, payload of the next attempt. Back to the front of the queue, if this holder still holds it.
_REQUEUE = """
if redis.call('HDEL', KEYS[4], ARGV[1]) == 0 then return 0 end
redis.call('HSET', KEYS[2], ARGV[1], ARGV[2])
redis.call('ZADD', KEYS[1], tonumber(redis.call('GET', KEYS[6]) or '0'), ARGV[1])
redis.call('LPUSH', KEYS[3], '1')
return 1
"""
# A lapsed worker with nothing left to hand back: forgotten.
_RETIRE = """
if redis.call('EXISTS', KEYS[8]) == 1 or redis.call('HLEN', KEYS[4]) > 0 then return 0 end
redis.call('SREM', KEYS[9], ARGV[1])
return 1
"""


class Keys:
    """The Redis keys of one queue, and of one worker on it (``holder``)."""

    def __init__(self, queue_name: str, holder: str = ""):
        p = f"vdlab:{queue_name}:"
        self.prefix, self.holder = p, holder
        self.pending, self.jobs, self.wake, self.fair, self.round = (p + k for k in
                                                                     ("pending", "jobs", "wake", "fair", "round"))
        self.finished, self.workers, self.maintenance = p + "finished", p + "workers", p + "maintenance"

    def lease(self, holder: str) -> str:
        return f"{self.prefix}lease:{holder}"

    def active(self, holder: str) -> str:
        return f"{self.prefix}active:{holder}"

    def all(self, holder: str | None = None) -> list[str]:
        h = self.holder if holder is None else holder
        return [self.pending, self.jobs, self.wake, self.active(h), self.fair, self.round, self.finished,
                self.lease(h), self.workers]


def connect(url: str, timeout_s: float = 10.0) -> redis.Redis:
    # Short connect timeout: a submission must learn quickly that Redis is down (503), not hang.
    return redis.Redis.from_url(url, socket_connect_timeout=min(3.0, timeout_s), socket_timeout=timeout_s,
                                health_check_interval=30)


def member(run_id: int) -> str:
    """A run's name in the queue: zero-padded, so runs of one round are taken in the order of their ids."""
    return f"{int(run_id):012d}"


_TIMES = ("started_at", "finished_at")


def announcement(run_id: int, stored: dict[str, Any] | None = None) -> str:
    """What the finished channel carries: the run id, and the values its outcome stored (without the
    arrays), so a waiting web process answers ``?wait=S`` without reading the row back, as the embedded
    pool's waiters do. Without ``stored`` (an outcome someone else stored): waiters read the row."""
    if stored is None:
        return member(run_id)
    values = {k: (v.isoformat() if k in _TIMES and v is not None else v) for k, v in stored.items() if k != "data"}
    return f"{member(run_id)} {json.dumps(values, separators=(',', ':'))}"


def read_announcement(data: bytes) -> tuple[int, bytes]:
    head, _, body = data.partition(b" ")
    return int(head), body


def stored_values(body: bytes) -> dict[str, Any] | None:
    """The values of an announcement (times as datetimes again), or None when it named only the run."""
    if not body:
        return None
    from datetime import datetime

    values = json.loads(body)
    for k in _TIMES:
        if values.get(k):
            values[k] = datetime.fromisoformat(values[k])
    return values


class QueueStore:
    """The queue's operations, one round trip each (the scripts above, loaded once per connection)."""

    def __init__(self, connection: redis.Redis, queue_name: str, holder: str = ""):
        self.redis = connection
        self.keys = Keys(queue_name, holder)
        self._enqueue, self._take, self._requeue, self._retire = (
            connection.register_script(s) for s in (_ENQUEUE, _TAKE, _REQUEUE, _RETIRE))

    def enqueue(self, run_id: int, payload: dict[str, Any]) -> None:
        self._enqueue(keys=self.keys.all(), args=[member(run_id), json.dumps(payload), payload.get("owner") or ""])

    def take(self, acks: list[tuple[int, str]], want: bool) -> dict[str, Any] | None:
        """Acknowledge ``acks`` (run id, :func:`announcement`: stored runs, forgotten and announced),
        then take the next run if ``want``."""
        pairs = [x for run_id, message in acks for x in (member(run_id), message)]
        raw = self._take(keys=self.keys.all(), args=[len(acks), *pairs, "1" if want else "0"])
        return json.loads(raw) if raw else None

    def requeue(self, payload: dict[str, Any], holder: str | None = None) -> bool:
        """Back to the front of the queue as its next attempt; False when ``holder`` no longer held it."""
        return bool(self._requeue(keys=self.keys.all(holder), args=[member(payload["run_id"]), json.dumps(payload)]))

    def forget(self, run_id: int, holder: str) -> None:
        """A finished run someone else stored: out of ``holder``'s hash and the jobs, announced."""
        self._take(keys=self.keys.all(holder), args=[1, member(run_id), announcement(run_id), "0"])

    def retire(self, holder: str) -> bool:
        return bool(self._retire(keys=self.keys.all(holder), args=[holder]))


# --------------------------------------------------------------------------------------------
# The web side
# --------------------------------------------------------------------------------------------


class FinishedListener:
    """One subscription to the ``finished`` channel per web process (a thread), waking ``?wait=S``
    waiters by run id. While it is not subscribed (Redis down), ``connected`` is False and waiters
    read the Run row instead; after a reconnect every waiter re-reads it once (``generation``)."""

    def __init__(self, url: str, channel: str):
        self.url, self.channel = url, channel
        self.connected = False
        self.generation = 0
        self._lock = threading.Lock()
        self._waiters: dict[int, list[concurrent.futures.Future]] = {}
        # Runs enqueued by this process under the current subscription, not yet announced (bounded by
        # the runs in flight; a run that never finishes stays until the next reconnect).
        self._expected: dict[int, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="vdlab-queue-finished", daemon=True)
        self._thread.start()

    def register(self, run_id: int) -> concurrent.futures.Future:
        """A future woken when ``run_id`` is announced (or the subscription is renewed)."""
        fut: concurrent.futures.Future = concurrent.futures.Future()
        with self._lock:
            self._waiters.setdefault(run_id, []).append(fut)
        return fut

    def expect(self, run_id: int, expected: bool = True) -> None:
        """Before enqueueing a run: a waiter that comes later can rely on the announcement alone
        (``expected=False``: the enqueue failed, forget it)."""
        with self._lock:
            if expected and self.connected:
                self._expected[run_id] = self.generation
            else:
                self._expected.pop(run_id, None)

    def expected(self, run_id: int) -> bool:
        """Whether ``run_id`` was expected under the current subscription and not yet announced."""
        with self._lock:
            return self._expected.get(run_id) == self.generation and self.connected

    def unregister(self, run_id: int, fut: concurrent.futures.Future) -> None:
        with self._lock:
            futures = self._waiters.get(run_id, [])
            if fut in futures:
                futures.remove(fut)
            if not futures:
                self._waiters.pop(run_id, None)

    def _wake(self, run_ids: list[int] | None, body: bytes = b"") -> None:
        """Wake the waiters of ``run_ids`` (all, after a reconnect) with the announced values, if any."""
        with self._lock:
            if run_ids is None:
                self._expected.clear()
            for i in run_ids or ():
                self._expected.pop(i, None)
            futures = [f for i in (run_ids if run_ids is not None else list(self._waiters))
                       for f in self._waiters.pop(i, [])]
        values = stored_values(body) if futures else None  # parsed only when someone here waits
        for f in futures:
            if not f.done():
                f.set_result(values)

    def _loop(self) -> None:
        pause = 0.1
        while not self._stop.is_set():
            client = pubsub = None
            try:
                client = redis.Redis.from_url(self.url, socket_connect_timeout=3, socket_timeout=5)
                pubsub = client.pubsub(ignore_subscribe_messages=True)
                pubsub.subscribe(self.channel)
                self.connected, self.generation = True, self.generation + 1
                self._wake(None)  # anything finished while we were away: the waiters read their rows
                pause = 0.1
                while not self._stop.is_set():
                    message = pubsub.get_message(timeout=1.0)
                    if message and message.get("type") == "message":
                        run_id, body = read_announcement(message["data"])
                        self._wake([run_id], body)
            except (RedisError, OSError, ValueError) as exc:
                if self.connected:
                    log.warning("the queue's finished channel was lost (%s): reconnecting", exc)
            finally:
                self.connected = False
                for c in (pubsub, client):
                    try:
                        if c is not None:
                            c.close()
                    except (RedisError, OSError):
                        pass
            self._stop.wait(pause)
            pause = min(2 * pause, 2.0)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(3.0)
        self._wake(None)


class QueueExecutor:
    """Enqueues runs on Redis; waits for them via the finished channel; the Run row is the only state."""

    owner = QUEUE_OWNER

    def __init__(self, settings: Settings, sessionmaker_: sessionmaker[Session]):
        if not settings.queue_url:
            raise ValueError("QueueExecutor needs settings.queue_url")
        self.settings = settings
        self.sessionmaker = sessionmaker_
        self.store = QueueStore(connect(settings.queue_url), settings.queue_name)
        self.stats = {"enqueued": 0, "enqueue_failures": 0}
        try:
            self.store.redis.ping()
        except RedisError as exc:  # runs submitted meanwhile get a 503; the server still starts
            log.warning("the run queue at %s is unreachable: %s", mask_url(settings.queue_url), exc)
        self.listener = FinishedListener(settings.queue_url, self.store.keys.finished)

    def start(self, run_id: int, payload: dict[str, Any], wall_limit_s: float | None) -> None:
        job = {**payload, "attempt": 1, "limit": wall_limit(self.settings, wall_limit_s)}
        self.listener.expect(run_id)
        try:
            self.store.enqueue(run_id, job)
        except RedisError as exc:
            self.listener.expect(run_id, expected=False)
            self.stats["enqueue_failures"] += 1
            log.error("could not enqueue run %s: %s", run_id, exc)
            raise ExecutorUnavailable(f"the run queue is unreachable ({type(exc).__name__}); the run was not "
                                      f"started: submit it again in {RETRY_AFTER_S} s",
                                      status_code=503, retry_after=RETRY_AFTER_S) from None
        self.stats["enqueued"] += 1

    def _finished(self, run_id: int) -> bool:
        with self.sessionmaker() as db:
            return db.scalar(select(Run.status).where(Run.id == run_id)) not in ACTIVE

    async def wait_outcome_async(self, run_id: int, timeout: float) -> dict[str, Any] | None:
        """Wait up to ``timeout`` s for the run's announcement. Registered first; then, unless this
        process enqueued the run under the current subscription and it is not announced yet (the
        announcement will wake the registration: the listener clears both under one lock), the Run
        row is checked, so a run that finished before the wait began is not missed. Returns the values
        the worker stored (committed before it announced them), or None: the caller reads the Run row.
        Not subscribed (Redis down): the row is polled with backoff until the subscription is back."""
        if timeout <= 0:
            return None
        deadline = time.monotonic() + timeout
        listener = self.listener
        fut = listener.register(run_id)
        try:
            if not listener.expected(run_id) and await anyio.to_thread.run_sync(self._finished, run_id):
                return None
            pause = 0.05
            while (left := deadline - time.monotonic()) > 0:
                generation, subscribed = listener.generation, listener.connected
                step = left if subscribed else min(pause, left)
                done, _ = await asyncio.wait({asyncio.wrap_future(fut)}, timeout=step)
                if done:
                    if subscribed and listener.generation == generation:
                        return fut.result()  # announced: the stored values, or None (read the row)
                    fut = listener.register(run_id)  # woken by a reconnect: look at the row
                if not subscribed or done:
                    if await anyio.to_thread.run_sync(self._finished, run_id):
                        return None
                    pause = min(pause * 2, 1.0)
            return None
        finally:
            listener.unregister(run_id, fut)

    def live_progress(self, run_id: int) -> float | None:
        return None  # the Run row has it (written by the worker)

    def live_status(self, run_id: int) -> str | None:
        return None

    def shutdown(self) -> None:
        """Queued runs stay queued: they belong to the queue, not to this process."""
        self.listener.stop()
        self.store.redis.close()


def check_redis(url: str) -> str | None:
    """None when Redis answers, else why not (for the worker's and the server's start-up messages)."""
    try:
        connect(url).ping()
    except RedisError as exc:
        return f"cannot reach Redis at {mask_url(url)}: {exc}"
    return None

