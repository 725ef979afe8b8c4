"""``vdlab worker``: executes the queue's runs (redis_queue.py) in long-lived, pre-warmed processes.

The processes are the embedded pool's (``EmbeddedExecutor``, imported, not copied): each is started
once, warmed up (every lab imported, each lab's warm-up run done), and reused run after run; the pool's
dispatcher thread kills one whose run passes its wall-time limit (C code included: SIGKILL) or that
crashes, and starts another. Why the embedded pool and not RQ's SimpleWorker in a supervised child or
RQ's WorkerPool: it already keeps processes, enforces the wall time from outside and replaces the dead,
and it is tested; RQ's workers would have kept RQ's bookkeeping (21 round trips per job), which the
issue's bar of ~10 does not allow.

What this module adds around the pool:

* a consumer (the main thread) that takes a run from the queue only while a process is ready and
  idle (so no run waits behind another on a busy machine while a process elsewhere is free); a stored
  run is acknowledged (forgotten, announced) by the pool's thread right after the database write;
* a lease: ``lease:<id>`` set every ``queue_beat_s`` to expire after ``queue_lease_s``. A worker
  that cannot renew it in time kills its running runs itself (``fence``) before the lease lapses and
  another worker may take them, so no run executes twice while its first execution lives; it then
  goes on under a new id;
* maintenance on a timer (every ``queue_maintenance_interval_s``, whether the worker is busy or idle,
  one worker at a time): a lapsed worker's runs are run again (``queue_retries`` times) or failed, and
  queue runs whose job is gone (the web process died before enqueueing, Redis lost its data) failed;
* a run whose process died: counted (``Run.executions``), put back at the front of the queue while it
  has retries left, else failed with what happened. A run over its wall-time limit is never retried.

A process never outlives the wall-time guard: the pool's processes are children of the fork server,
which exits when this process dies, and each process asks the kernel (PR_SET_PDEATHSIG) to be killed
when its parent goes, so a worker killed alone takes its runs with it (they are retried elsewhere).
Redis down: nothing exits; the consumer retries with backoff, acknowledgements wait, and runs that
finished meanwhile were stored in the database already.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import sys
import threading
import time
import uuid
from datetime import timedelta
from typing import Any

from redis.exceptions import RedisError
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from backend.config import Settings
from backend.db.tables import Run
from backend.executors.embedded import EmbeddedExecutor, _worker_main
from backend.executors.instances import QUEUE_OWNER
from backend.executors.job import ACTIVE, claim, failed, outcome_values, store_outcome, utcnow, warm_up_labs
from backend.executors.redis_queue import QueueStore, announcement, check_redis, connect, member
from backend.redact import mask_logging, mask_url

log = logging.getLogger("vdlab.worker")

IDLE_WAIT_S = 2.0  # an idle worker's blocking wait for a wake-up; missed wake-ups cost at most this
READY_TIMEOUT_S = 180.0
LOST_AFTER_S = 60.0  # a web process enqueues within milliseconds of committing the row
LOST_MESSAGE = ("the queue lost its job (the web process stopped before handing it over, or Redis lost its "
                "data); submit it again")


def lost_worker_message(attempts: int) -> str:
    return (f"the worker running it stopped (killed, or lost its connection to the queue), on each of {attempts} "
            "attempt(s); submit it again")


def died_message(exitcode: int | None, attempts: int) -> str:
    if exitcode is not None and exitcode < 0:
        how = f"was killed (signal {-exitcode})"
    elif exitcode is not None:
        how = f"exited with status {exitcode}"
    else:
        how = "ended without an outcome"
    return f"the process running it {how}, on each of {attempts} attempt(s); submit it again"


def die_with_parent() -> None:
    """SIGKILL this process when its parent dies (Linux prctl PR_SET_PDEATHSIG; elsewhere a no-op)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
    except (OSError, AttributeError):
        pass


def queue_process_main(conn) -> None:
    """A pool process of ``vdlab worker``: bound to its parent, warmed up, then the embedded pool's loop."""
    die_with_parent()
    # Ctrl+C and a SIGTERM to the process group reach the worker, which finishes the runs in flight
    # and then stops its pool: a process ending on the signal would end its run with it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    warm_up_labs()
    _worker_main(conn)


class QueuePool(EmbeddedExecutor):
    """The embedded pool, answering a run's end as the queue needs: stored runs are acknowledged
    (``on_stored``), a run whose process died goes to ``on_died`` (which retries it or not)."""

    worker_main = staticmethod(queue_process_main)
    # A queue worker runs only what it took from the queue (under its lease, fenced): runs an embedded
    # server left behind are for the next embedded server to take over, not for a run outside the queue.
    adopts_orphans = False

    def __init__(self, settings: Settings, sessionmaker_: sessionmaker[Session], on_stored, on_died):
        super().__init__(settings, sessionmaker_)
        self.on_stored, self.on_died = on_stored, on_died
        self._fenced: set[int] = set()

    def _wall_limit(self, job) -> float:
        """The limit the web process put in the payload (its setting or the experiment's, redis_queue
        wall_limit), not this worker's setting again: a worker with a larger one would raise it."""
        return job.wall_limit_s if job.wall_limit_s is not None else super()._wall_limit(job)

    def prestart(self) -> None:
        """Start every process now (each warms up), not at the first run."""
        with self._lock:
            while len(self._workers) < self.settings.workers:
                self._workers.append(self._spawn_worker())
        self._ensure_thread()

    def ready(self) -> bool:
        with self._lock:
            return len(self._workers) >= self.settings.workers and all(w.ready for w in self._workers)

    def busy(self) -> int:
        with self._lock:
            return len(self._jobs)

    def idle(self) -> tuple[int, bool]:
        """(processes ready and free for one more run, whether any process is still warming up). A
        run is taken only for a ready process: a replacement still warming up (seconds) must not hold
        a run that another worker could start now."""
        with self._lock:
            free = sum(1 for w in self._workers if w.ready and w.job is None) - len(self._queue)
            return free, any(not w.ready for w in self._workers)

    def fence(self) -> list[int]:
        """Kill the process of every run in flight and drop the waiting ones; those runs (returned) are
        forgotten here, not stored (another worker runs them once this worker's lease has lapsed)."""
        with self._lock:
            busy = [w for w in self._workers if w.job is not None]
            stopped = sorted(self._jobs)
            self._fenced.update(stopped)
            waiting = self._queue.drain()
        for w in busy:
            try:
                os.kill(w.process.pid, signal.SIGKILL)  # the dispatcher sees it die: _worker_died
            except (ProcessLookupError, TypeError):
                pass
        for job in waiting:
            self._complete(job, None)
        return stopped

    def _complete(self, job, stored) -> None:
        super()._complete(job, stored)
        if job.run_id in self._fenced:
            self._fenced.discard(job.run_id)
        else:
            self.on_stored(job.run_id, stored)

    def _worker_died(self, w, message: str) -> None:
        job = w.job
        exitcode = w.process.exitcode
        self._kill_worker(w)
        if job is None:
            return
        if job.run_id in self._fenced:
            self._complete(job, None)
        elif self.on_died(job.payload):
            EmbeddedExecutor._complete(self, job, None)  # run again from the queue: not acknowledged
        else:
            self._finish(job, failed(died_message(exitcode, job.payload.get("attempt", 1))))


class QueueWorker:
    """One ``vdlab worker``: a pool of ``settings.workers`` processes fed from the queue."""

    def __init__(self, settings: Settings, sessionmaker_: sessionmaker[Session], burst: bool = False):
        self.settings, self.sessionmaker, self.burst = settings, sessionmaker_, burst
        self.connection = connect(settings.queue_url)
        # the lease's beats on a connection of their own that gives up within a beat: against a Redis that
        # hangs, a beat on the shared one (10 s timeout) could come back after the lease had lapsed, and
        # the fence (queue_lease_s - 2 x queue_beat_s after the last beat) with it
        self.beat_connection = connect(settings.queue_url, timeout_s=settings.queue_beat_s)
        self.store = QueueStore(self.connection, settings.queue_name, self._new_id())
        self.processes = settings.workers
        self.stats = {"taken": 0, "retried": 0, "reclaimed": 0, "fenced": 0, "redis_errors": 0}
        self._lock = threading.Lock()
        self._acks: list[tuple[int, str]] = []  # stored runs to acknowledge, with their announcements
        self._requeue: list[dict[str, Any]] = []  # runs whose process died, to run again
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._closing = threading.Event()
        self._leased = False
        self._last_beat = time.monotonic()
        self.pool = QueuePool(settings, sessionmaker_, self._stored, self._died)

    def _new_id(self) -> str:
        return f"{socket.gethostname()[:40]}-{os.getpid()}-{uuid.uuid4().hex[:8]}"

    # -- what the pool reports (its dispatcher thread) -------------------------------------------

    def _stored(self, run_id: int, stored: dict[str, Any] | None = None) -> None:
        """Acknowledge a stored run at once, from the pool's thread (its waiter hears of it one thread
        hop sooner than through the consumer), announcing what was stored; the consumer retries it
        while Redis is unreachable."""
        ack = (run_id, announcement(run_id, stored))
        try:
            self.store.take([ack], want=False)
        except RedisError:
            with self._lock:
                self._acks.append(ack)
        self._wake.set()  # a process is free: take the next run

    def _died(self, payload: dict[str, Any]) -> bool:
        """The process running ``payload`` died: count it, and run it again if it has a retry left."""
        attempt = int(payload.get("attempt", 1))
        if attempt > self.settings.queue_retries:
            return False
        try:
            if not claim(self.sessionmaker, payload["run_id"]):  # finished meanwhile: nothing to run again
                self._stored(payload["run_id"])
                return True
        except Exception:  # noqa: BLE001 - the database down: fail it as the pool would
            log.exception("could not count the died execution of run %s", payload["run_id"])
            return False
        log.warning("run %s: its process died; running it again (attempt %d)", payload["run_id"], attempt + 1)
        self.stats["retried"] += 1
        with self._lock:
            self._requeue.append({**payload, "attempt": attempt + 1})
        self._wake.set()
        return True

    # -- the consumer --------------------------------------------------------------------------

    def run(self) -> None:
        pause = 0.1
        while True:
            with self._lock:
                acks, self._acks = self._acks, []
                requeue, self._requeue = self._requeue, []
            busy = self.pool.busy()
            free, warming = self.pool.idle()
            want = self._leased and not self._stopping.is_set() and free > 0
            if self._stopping.is_set() and not busy and not acks and not requeue:
                return
            try:
                for payload in requeue:
                    self.store.requeue(payload)
                job = self.store.take(acks, want) if (acks or want) else None
                pause = 0.1
            except RedisError as exc:
                self.stats["redis_errors"] += 1
                with self._lock:
                    self._acks[:0], self._requeue[:0] = acks, requeue
                log.warning("the queue is unreachable (%s); trying again in %.1f s", exc, pause)
                self._stopping.wait(pause)
                pause = min(2 * pause, 2.0)
                continue
            if job is not None:
                self.stats["taken"] += 1
                self.pool.start(job["run_id"], job, job.get("limit"))
                continue
            if want and self.burst and not busy:
                self._stopping.set()
                continue
            if want:
                self._wait_for_work()
            else:  # every process busy (woken when one finishes), or one warming up (looked at often)
                self._wake.wait(0.1 if warming else 1.0)
                self._wake.clear()

    def _wait_for_work(self) -> None:
        """Block until a run is queued (a wake-up token), at most IDLE_WAIT_S."""
        with self._lock:
            if self._acks or self._requeue:
                return
        try:
            self.connection.blpop([self.store.keys.wake], timeout=IDLE_WAIT_S)
        except RedisError as exc:
            self.stats["redis_errors"] += 1
            log.warning("the queue is unreachable (%s)", exc)
            self._stopping.wait(1.0)

    # -- the lease and maintenance timers ------------------------------------------------------

    def beat(self) -> bool:
        keys = self.store.keys
        try:
            pipe = self.beat_connection.pipeline(transaction=False)
            pipe.set(keys.lease(keys.holder), "1", px=int(self.settings.queue_lease_s * 1000))
            pipe.sadd(keys.workers, keys.holder)
            pipe.execute()
        except RedisError as exc:
            self.stats["redis_errors"] += 1
            if self._leased and time.monotonic() - self._last_beat > self.settings.queue_lease_s - \
                    2 * self.settings.queue_beat_s:
                self._fence(exc)
            return False
        self._last_beat, self._leased = time.monotonic(), True
        return True

    def _fence(self, exc: Exception) -> None:
        """Our lease is about to lapse: stop our runs before another worker may start them."""
        self._leased = False
        fenced = self.pool.fence()
        self.stats["fenced"] += len(fenced)
        with self._lock:
            self._acks, self._requeue = [], []  # the maintenance of whoever takes over sees to them
        self.store.keys.holder = self._new_id()
        log.error("the queue is unreachable (%s) for almost %g s: stopped run(s) %s (they will run again "
                  "elsewhere); going on as %s", exc, self.settings.queue_lease_s, fenced, self.store.keys.holder)

    def _timer(self, interval_s: float, action) -> None:
        while not self._closing.wait(interval_s):
            try:
                action()
            except Exception:  # noqa: BLE001 - a timer must survive Redis and the database failing
                log.exception("%s failed", getattr(action, "__name__", action))

    def maintain(self) -> None:
        """One worker at a time (a lock for one interval): hand back the runs of workers whose lease
        lapsed, fail queue runs whose job is gone, forget owners with nothing queued."""
        keys = self.store.keys
        interval_ms = int(self.settings.queue_maintenance_interval_s * 1000)
        if not self.connection.set(keys.maintenance, keys.holder, nx=True, px=max(interval_ms - 200, 100)):
            return
        for raw in self.connection.smembers(keys.workers):
            holder = raw.decode()
            if holder == keys.holder or self.connection.exists(keys.lease(holder)):
                continue
            for m in self.connection.hkeys(keys.active(holder)):
                self._reclaim(holder, int(m))
            self.store.retire(holder)
        self.fail_lost_runs()
        served = float(self.connection.get(keys.round) or 0)
        done = [o for o, r in self.connection.hgetall(keys.fair).items() if float(r) <= served]
        if done:
            self.connection.hdel(keys.fair, *done)

    def _reclaim(self, holder: str, run_id: int) -> None:
        import json

        raw = self.connection.hget(self.store.keys.jobs, member(run_id))
        payload = json.loads(raw) if raw else None
        with self.sessionmaker() as db:
            status = db.scalar(select(Run.status).where(Run.id == run_id))
        if status not in ACTIVE or payload is None:
            self.store.forget(run_id, holder)  # stored before its worker went (or not a run any more)
            return
        attempt = int(payload.get("attempt", 1))
        self.stats["reclaimed"] += 1
        if attempt <= self.settings.queue_retries:
            # counted only by the maintenance pass whose requeue (a compare-and-set on the holder) won
            if self.store.requeue({**payload, "attempt": attempt + 1}, holder):
                claim(self.sessionmaker, run_id)  # the lost execution counts
            log.warning("run %s: its worker %s stopped; running it again (attempt %d)", run_id, holder, attempt + 1)
        else:
            store_outcome(self.sessionmaker, run_id, outcome_values(failed(lost_worker_message(attempt)), None),
                          count_execution=True)
            self.store.forget(run_id, holder)
            log.warning("run %s: its worker %s stopped; failed after %d attempt(s)", run_id, holder, attempt)

    def fail_lost_runs(self, older_than_s: float = LOST_AFTER_S) -> int:
        """Fail queue runs still unfinished whose job is not in the queue: nothing would ever run them."""
        cutoff = utcnow() - timedelta(seconds=older_than_s)
        with self.sessionmaker() as db:
            ids = list(db.scalars(select(Run.id).where(Run.runner == QUEUE_OWNER, Run.status.in_(ACTIVE),
                                                       Run.created_at < cutoff).order_by(Run.id).limit(1000)))
        if not ids:
            return 0
        found = self.connection.hmget(self.store.keys.jobs, [member(i) for i in ids])
        lost = [i for i, payload in zip(ids, found) if payload is None]
        for run_id in lost:
            if store_outcome(self.sessionmaker, run_id, outcome_values(failed(LOST_MESSAGE), None)):
                self.connection.publish(self.store.keys.finished, member(run_id))
        if lost:
            log.warning("failed %d queue run(s) whose job was lost", len(lost))
        return len(lost)

    # -- lifecycle -----------------------------------------------------------------------------

    def serve(self) -> int:
        s = self.settings
        threads = [threading.Thread(target=self._timer, args=(s.queue_beat_s, self.beat), name="vdlab-lease",
                                    daemon=True),
                   threading.Thread(target=self._timer, args=(s.queue_maintenance_interval_s, self.maintain),
                                    name="vdlab-maintenance", daemon=True)]
        self.pool.prestart()
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not self.pool.ready() and time.monotonic() < deadline and not self._stopping.is_set():
            time.sleep(0.05)
        self.beat()
        for t in threads:
            t.start()
        print(f"vdlab worker {self.store.keys.holder}: {self.processes} warmed-up process(es) listening on queue "
              f"{s.queue_name!r} at {mask_url(s.queue_url)} (database {mask_url(s.database_url)})"
              f"{'; until the queue is empty' if self.burst else ''}", flush=True)
        try:
            self.run()
        finally:
            self._closing.set()
            self.pool.shutdown()
            try:
                keys = self.store.keys
                self.connection.delete(keys.lease(keys.holder))
                self.store.retire(keys.holder)
            except RedisError:
                pass
        return 0

    def stop(self, *, now: bool = False) -> None:
        """Warm: take no more runs, finish those in flight. ``now``: also stop the pool (its runs fail)."""
        self._stopping.set()
        self._wake.set()
        if now:
            threading.Thread(target=self.pool.shutdown, daemon=True).start()


def run_worker(settings: Settings, workers: int = 1, burst: bool = False) -> int:
    """``vdlab worker -n N``: one pool of N processes on this machine. SIGTERM (or Ctrl+C) = warm
    shutdown (the runs in flight finish, then it exits); a second one stops at once. Returns the exit code."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    mask_logging()
    if not settings.queue_url:
        print("error: no queue: set VDLAB_QUEUE_URL or give --queue-url redis://HOST:6379/0", file=sys.stderr)
        return 2
    problem = check_redis(settings.queue_url)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 1
    from backend.db.session import init_database

    try:
        sm = init_database(settings.database_url)  # applies pending migrations, proves the database is reachable
    except Exception as exc:  # noqa: BLE001 - say it and stop, as for Redis
        print(f"error: cannot use the database {mask_url(settings.database_url)}: {type(exc).__name__}: "
              f"{mask_url(exc)}", file=sys.stderr)
        return 1
    worker = QueueWorker(settings.model_copy(update={"workers": workers}), sm, burst=burst)
    signals = [0]

    def on_signal(_signum, _frame) -> None:
        signals[0] += 1
        worker.stop(now=signals[0] > 1)

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    return worker.serve()
