"""The queue executor: runs go to RQ (python-rq) on Redis; ``vdlab worker`` executes them anywhere.

Chosen when ``VDLAB_QUEUE_URL`` (redis://...) is set. Why RQ, from what each candidate guarantees:

* Each job runs in a work horse forked from the worker, and the worker can SIGKILL it. Our wall-time
  limit must stop a stuck numba / scipy kernel (C code): Dramatiq's and arq's time limits raise an
  exception inside the thread / task, which C code never sees; Procrastinate has no time limit; a
  Celery prefork pool could, but brings a broker, a result backend and far more configuration.
* Acknowledgement is the StartedJobRegistry with execution heartbeats: a job whose worker died stops
  beating, and the registry's clean-up (a worker's maintenance) retries it while it has retries
  left (``Retry(max=N)``), else calls its failure callback with ``AbandonedJobError``. A work horse
  killed mid-job (OOM, kill -9) is seen by its worker at once and retried the same way.
* One Redis server to run, and synchronous job code like our labs.
Costs: a fork per job (measured in benchmarks/bench_queue.py) and one more server.

Where the truth lives: the Run row. The work horse counts each execution (``job.claim``) before it
runs, writes status "running" after 0.5 s and progress at most every 0.5 s, and stores the outcome
itself (one UPDATE, only while the row is unfinished, committed before anyone is told); then it
publishes on the run's channel so ``POST /runs?wait=S`` in any web process wakes without a thread.

What happens when (``Run.error`` names it; nothing stays queued or running):

* the run is over its wall-time limit (the experiment's ``wall_time_s`` or VDLAB_RUN_WALL_TIME_S, the
  RQ job timeout): RQ's alarm raises in the horse and the run fails with the embedded pool's message;
  a horse stuck in C code (no Python bytecode runs, so no alarm) is SIGKILLed by its worker at the
  next heartbeat after the limit (``VdlabWorker.maintain_heartbeats``), after the row was failed;
  never retried;
* the horse is killed (signal) or the worker dies with it: retried ``queue_retries`` times (a new
  execution, ``Run.executions`` + 1), then failed with what happened;
* Redis down when submitting: the run is failed at once and the client gets 503 + Retry-After.
"""

from __future__ import annotations

import gc
import logging
import math
import os
import signal
import sys
import threading
import time
from typing import Any

import anyio
import redis
import redis.asyncio
from redis.exceptions import RedisError
from rq import Queue, Retry, Worker, get_current_job
from rq.callbacks import Callback
from rq.timeouts import JobTimeoutException
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from backend.config import Settings
from backend.db.tables import Run
from backend.executors import ExecutorUnavailable
from backend.executors.instances import QUEUE_OWNER
from backend.executors.job import (ACTIVE, PROGRESS_DB_INTERVAL_S, RUNNING_WRITE_DELAY_S, STATUS_RUNNING, claim,
                                   execute, failed, import_labs, outcome_values, store_outcome, update_active,
                                   utcnow, wall_time_message, warm_up_labs)

log = logging.getLogger("vdlab.runs")

RETRY_AFTER_S = 10  # told to a client when Redis is unreachable
HARD_KILL_GRACE_S = 1.0  # past the limit, RQ's alarm had its chance: a horse still running is stuck in C code
RESULT_TTL_S = 600  # the Run row holds the outcome; RQ's copy is only for inspection
FAILURE_TTL_S = 7 * 24 * 3600


def job_id(queue_name: str, run_id: int) -> str:
    """The RQ job id of a run: derived from the run id (one job per run, found again by it)."""
    return f"{queue_name}-run-{run_id}"


def channel(queue_name: str, run_id: int) -> str:
    """Published on (after the outcome is committed) when a run finishes: wakes ?wait=S waiters."""
    return f"vdlab:{queue_name}:finished:{run_id}"


def wall_limit(settings: Settings, experiment_limit_s: float | None) -> float:
    """The setting, or the experiment's own limit when larger (as in the embedded pool)."""
    return max(settings.run_wall_time_s, experiment_limit_s or 0.0)


def connect(url: str) -> redis.Redis:
    # Short connect timeout: a submission must learn quickly that Redis is down (503), not hang.
    return redis.Redis.from_url(url, socket_connect_timeout=3, socket_timeout=10, health_check_interval=30)


# --------------------------------------------------------------------------------------------
# The web side
# --------------------------------------------------------------------------------------------


class QueueExecutor:
    """Enqueues runs on RQ; waits for them via Redis pub/sub; the Run row is the only state."""

    owner = QUEUE_OWNER

    def __init__(self, settings: Settings, sessionmaker_: sessionmaker[Session]):
        if not settings.queue_url:
            raise ValueError("QueueExecutor needs settings.queue_url")
        self.settings = settings
        self.sessionmaker = sessionmaker_
        self.redis = connect(settings.queue_url)
        self.queue = Queue(settings.queue_name, connection=self.redis)
        self.stats = {"enqueued": 0, "enqueue_failures": 0}
        self._async: dict[int, redis.asyncio.Redis] = {}  # per event loop
        try:
            self.redis.ping()
        except RedisError as exc:  # runs submitted meanwhile get a 503; the server still starts
            log.warning("the run queue at %s is unreachable: %s", settings.queue_url, exc)

    def start(self, run_id: int, payload: dict[str, Any], wall_limit_s: float | None) -> None:
        limit = wall_limit(self.settings, wall_limit_s)
        try:
            self.queue.enqueue_call(
                "backend.executors.rq_queue.perform_run", args=(payload, limit),
                job_id=job_id(self.settings.queue_name, run_id),
                timeout=max(1, math.ceil(limit)),  # RQ's alarm takes whole seconds
                retry=Retry(max=self.settings.queue_retries) if self.settings.queue_retries else None,
                on_failure=Callback("backend.executors.rq_queue.on_job_failure"),
                result_ttl=RESULT_TTL_S, failure_ttl=FAILURE_TTL_S,
                description=f"run {run_id}: {payload['lab']}/{payload['experiment']}")
        except RedisError as exc:
            self.stats["enqueue_failures"] += 1
            log.error("could not enqueue run %s: %s", run_id, exc)
            raise ExecutorUnavailable(f"the run queue is unreachable ({type(exc).__name__}); the run was not "
                                      f"started: submit it again in {RETRY_AFTER_S} s",
                                      status_code=503, retry_after=RETRY_AFTER_S) from None
        self.stats["enqueued"] += 1

    def _async_redis(self) -> redis.asyncio.Redis:
        import asyncio

        loop = id(asyncio.get_running_loop())
        client = self._async.get(loop)
        if client is None:
            client = self._async[loop] = redis.asyncio.Redis.from_url(self.settings.queue_url,
                                                                     socket_connect_timeout=3)
        return client

    def _finished(self, run_id: int) -> bool:
        with self.sessionmaker() as db:
            return db.scalar(select(Run.status).where(Run.id == run_id)) not in ACTIVE

    async def wait_outcome_async(self, run_id: int, timeout: float) -> dict[str, Any] | None:
        """Wait up to ``timeout`` s for the run's channel (subscribed first, then the Run row checked, so
        a run that finished in between is not missed). Always None: the caller reads the Run row,
        which the worker committed before publishing. Redis gone: the row is polled with backoff."""
        if timeout <= 0:
            return None
        deadline = time.monotonic() + timeout
        try:
            pubsub = self._async_redis().pubsub()
            try:
                await pubsub.subscribe(channel(self.settings.queue_name, run_id))
                if await anyio.to_thread.run_sync(self._finished, run_id):
                    return None
                while (left := deadline - time.monotonic()) > 0:
                    if await pubsub.get_message(ignore_subscribe_messages=True, timeout=left) is not None:
                        return None
                return None
            finally:
                try:
                    await pubsub.aclose()
                except RedisError:
                    pass
        except RedisError as exc:
            log.warning("waiting on the queue failed (%s): polling the database", exc)
        pause = 0.05
        while (left := deadline - time.monotonic()) > 0:
            if await anyio.to_thread.run_sync(self._finished, run_id):
                return None
            await anyio.sleep(min(pause, left))
            pause = min(pause * 2, 1.0)
        return None

    def live_progress(self, run_id: int) -> float | None:
        return None  # the Run row has it (written by the worker)

    def live_status(self, run_id: int) -> str | None:
        return None

    def shutdown(self) -> None:
        """Queued runs stay queued: they belong to the queue, not to this process."""
        self.redis.close()
        self._async.clear()  # their loops are closing; connections go with them


# --------------------------------------------------------------------------------------------
# The worker side (``vdlab worker``): the job function, the failure handlers, the worker class
# --------------------------------------------------------------------------------------------

_settings: Settings | None = None  # set by run_workers before the workers fork
_engine = None  # the worker's engine; each forked process drops the inherited pool, keeps the rest
_engine_pid = 0


def _worker_settings() -> Settings:
    return _settings or Settings()


def _sessionmaker() -> sessionmaker[Session]:
    """This process's sessions. A connection must never be shared across a fork: a work horse (or a
    pool's worker) disposes the pool it inherited without closing its connections (they are the
    parent's) and opens its own. The engine itself is kept: its dialect and its cache of compiled
    statements (warmed by run_workers) spare each horse ~30 ms of SQL compilation per run."""
    global _engine, _engine_pid

    url = _worker_settings().database_url
    if _engine is None or _engine.url.render_as_string(hide_password=False) != _engine_url(url):
        from backend.db.session import make_engine

        _engine, _engine_pid = make_engine(url), os.getpid()
    elif _engine_pid != os.getpid():
        _engine.dispose(close=False)
        _engine_pid = os.getpid()
    return sessionmaker(bind=_engine, expire_on_commit=False)


def _engine_url(url: str) -> str:
    from backend.db.session import normalise_url

    return normalise_url(url).render_as_string(hide_password=False)


def _warm_statements() -> None:
    """Compile, once in the worker, the statements every run executes (on run id 0: no row changes)."""
    sm = _sessionmaker()
    claim(sm, 0)
    update_active(sm, 0, status=STATUS_RUNNING, started_at=utcnow(), progress=0.0)
    update_active(sm, 0, progress=0.5)
    for outcome in (failed("warm-up", 0.0), {"status": "done", "summary": {}, "blob": b"", "wall_time_s": 0.0}):
        store_outcome(sm, 0, outcome_values(outcome, utcnow()))
    with sm() as db:
        db.scalar(select(Run.executions).where(Run.id == 0))


def _announce(connection: redis.Redis | None, queue_name: str, run_id: int) -> None:
    if connection is None:
        return
    try:
        connection.publish(channel(queue_name, run_id), "finished")
    except RedisError as exc:  # waiters fall back to their deadline and read the row
        log.warning("could not announce run %s: %s", run_id, exc)


def _fail_run(job, run_id: int, message: str) -> bool:
    """Fail an unfinished run with ``message`` and announce it (no-op on a finished one)."""
    stored = store_outcome(_sessionmaker(), run_id, outcome_values(failed(message), None))
    if stored:
        _announce(getattr(job, "connection", None), job.origin, run_id)
    return stored


class _Reporter:
    """Status "running" after RUNNING_WRITE_DELAY_S and progress at most every PROGRESS_DB_INTERVAL_S,
    written by a thread of the horse, so a run also shows running while its lab computes in C code
    that releases the GIL (numpy, most of scipy) and does not call back."""

    def __init__(self, sm: sessionmaker[Session], run_id: int):
        self.sm, self.run_id = sm, run_id
        self.fraction: float | None = None
        self.started_at = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def started(self) -> None:
        self.started_at = utcnow()
        self._thread = threading.Thread(target=self._loop, name="vdlab-run-progress", daemon=True)
        self._thread.start()

    def progress(self, fraction: float) -> None:
        self.fraction = fraction

    def _loop(self) -> None:
        if self._stop.wait(RUNNING_WRITE_DELAY_S):
            return
        written = self.fraction
        try:
            update_active(self.sm, self.run_id, status=STATUS_RUNNING, started_at=self.started_at,
                          progress=written or 0.0)
            while not self._stop.wait(PROGRESS_DB_INTERVAL_S):
                if self.fraction is not None and self.fraction != written:
                    written = self.fraction
                    update_active(self.sm, self.run_id, progress=written)
        except Exception:  # noqa: BLE001 - progress is best effort; the outcome is what counts
            log.exception("could not write the progress of run %s", self.run_id)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)


def perform_run(payload: dict[str, Any], wall_limit_s: float) -> str:
    """The RQ job (in the work horse): claim, execute (backend.executors.job), store, announce."""
    job = get_current_job()
    sm = _sessionmaker()
    run_id = payload["run_id"]
    if not claim(sm, run_id):
        return "finished already"  # a retry of a run that was stored or failed meanwhile: not run again
    reporter = _Reporter(sm, run_id)
    t0 = time.perf_counter()
    try:
        outcome = execute(payload, progress=reporter.progress, started=reporter.started)
    except JobTimeoutException:
        outcome = failed(wall_time_message(wall_limit_s), time.perf_counter() - t0)
    finally:
        reporter.stop()
    store_outcome(sm, run_id, outcome_values(outcome, reporter.started_at))
    _announce(getattr(job, "connection", None), job.origin if job else "", run_id)
    return outcome["status"]


def _run_id_of(job) -> int | None:
    try:
        return int(job.args[0]["run_id"])
    except (AttributeError, IndexError, KeyError, TypeError, ValueError):
        return None


def _limit_of(job) -> float:
    try:
        return float(job.args[1])
    except (AttributeError, IndexError, TypeError, ValueError):
        return float(job.timeout or 0)


def on_job_failure(job, connection, exc_type, exc_value, tb) -> None:
    """RQ's failure callback: in the horse when the job raised, in a worker's maintenance when the job
    was abandoned (its worker stopped beating). A run that will be retried is left as it is."""
    from rq.exceptions import AbandonedJobError

    run_id = _run_id_of(job)
    if run_id is None:
        return
    if exc_type is not None and issubclass(exc_type, JobTimeoutException):
        _fail_run(job, run_id, wall_time_message(_limit_of(job)))
        return
    if job.retries_left:
        log.warning("run %s: %s; it will be retried", run_id, getattr(exc_type, "__name__", exc_type))
        return
    if exc_type is not None and issubclass(exc_type, AbandonedJobError):
        message = "the worker running it stopped (killed, or lost its connection to the queue); submit it again"
    else:
        message = f"the worker failed: {getattr(exc_type, '__name__', exc_type)}: {exc_value}; submit it again"
    _fail_run(job, run_id, message)


def on_horse_killed(job, retpid, ret_val, rusage) -> None:
    """The work horse running ``job`` died without finishing it (a signal, e.g. the OOM killer or kill
    -9). Called in the worker before RQ retries the job: fail the run only when no retry is left."""
    run_id = _run_id_of(job)
    if run_id is None or job.should_retry:
        return
    if ret_val and os.WIFSIGNALED(ret_val):
        how = f"was killed (signal {os.WTERMSIG(ret_val)})"
    elif ret_val and os.WIFEXITED(ret_val):
        how = f"exited with status {os.WEXITSTATUS(ret_val)}"
    else:
        how = f"ended without an outcome (wait status {ret_val})"
    with _sessionmaker()() as db:
        tries = db.scalar(select(Run.executions).where(Run.id == run_id)) or 1
    _fail_run(job, run_id, f"the process running it {how}, on each of {tries} attempt(s); submit it again")


class VdlabWorker(Worker):
    """RQ's forking worker with our intervals, and a hard wall-time limit for horses stuck in C code."""

    def __init__(self, *args: Any, **kwargs: Any):
        s = _worker_settings()
        kwargs.setdefault("maintenance_interval", s.queue_maintenance_interval_s)
        kwargs.setdefault("job_monitoring_interval", s.queue_job_monitoring_s)
        kwargs.setdefault("worker_ttl", s.queue_worker_ttl_s)
        kwargs.setdefault("work_horse_killed_handler", on_horse_killed)
        super().__init__(*args, **kwargs)
        self.heartbeat_grace_s = s.queue_heartbeat_grace_s

    def get_heartbeat_ttl(self, job, working_time: float = 0.0) -> int:
        """How long after its last beat a running job counts as abandoned. RQ adds 60 s to what is left
        of the job's time; a constant beat interval + grace keeps a live job (even one past its
        limit, about to be killed) from being taken for abandoned, and a dead worker's job found
        within ``queue_heartbeat_grace_s`` + one maintenance interval."""
        return int(self.job_monitoring_interval + self.heartbeat_grace_s)

    def subscribe(self) -> None:
        """RQ's command channel (stop a job, shut down), read by a thread that waits at most 1 s per
        read: RQ's 60 s made a warm shutdown hang up to a minute (closing the channel waits for that
        thread's read)."""
        self.log.info("Worker %s: subscribing to channel %s", self.name, self.pubsub_channel_name)
        self.pubsub = self.connection.pubsub()
        self.pubsub.subscribe(**{self.pubsub_channel_name: self.handle_payload})
        self.pubsub_thread = self.pubsub.run_in_thread(sleep_time=1.0, daemon=True,
                                                       exception_handler=self._pubsub_exception_handler)

    def run_maintenance_tasks(self) -> None:
        """RQ's maintenance (abandoned jobs retried or failed), then runs whose job was lost."""
        super().run_maintenance_tasks()
        for queue in self.queues:
            try:
                fail_lost_runs(self.connection, queue.name)
            except Exception:  # noqa: BLE001 - maintenance must not take the worker down
                self.log.exception("could not check for lost runs")

    def maintain_heartbeats(self, job, execution) -> None:
        super().maintain_heartbeats(job, execution)
        if not job.started_at or not job.timeout or job.timeout < 0:
            return
        working = (utcnow() - job.started_at).total_seconds()
        if working > job.timeout + HARD_KILL_GRACE_S and self.horse_pid:
            run_id = _run_id_of(job)
            if run_id is not None:
                _fail_run(job, run_id, wall_time_message(_limit_of(job)))
            job.retries_left = 0  # a run over its limit is not run again
            self.log.warning("run %s: horse %s over the wall-time limit, killing it", run_id, self.horse_pid)
            self.kill_horse()


LOST_AFTER_S = 60.0  # a web process enqueues within milliseconds of committing the row
LOST_MESSAGE = ("the queue lost its job (the web process stopped before handing it over, or Redis lost its "
                "data); submit it again")


def fail_lost_runs(connection: redis.Redis, queue_name: str, older_than_s: float = LOST_AFTER_S) -> int:
    """Fail queue runs still unfinished whose RQ job does not exist: nothing would ever run them.

    (A job exists from enqueue until RESULT_TTL_S after success or FAILURE_TTL_S after failure, and a
    run is finished long before either expires.)"""
    from datetime import timedelta

    from rq.job import Job

    cutoff = utcnow() - timedelta(seconds=older_than_s)
    with _sessionmaker()() as db:
        ids = list(db.scalars(select(Run.id).where(Run.runner == QUEUE_OWNER, Run.status.in_(ACTIVE),
                                                   Run.created_at < cutoff).order_by(Run.id).limit(1000)))
    lost = [i for i in ids if not Job.exists(job_id(queue_name, i), connection=connection)]
    for run_id in lost:
        if store_outcome(_sessionmaker(), run_id, outcome_values(failed(LOST_MESSAGE), None)):
            _announce(connection, queue_name, run_id)
    if lost:
        log.warning("failed %d queue run(s) whose job was lost", len(lost))
    return len(lost)


def check_redis(url: str) -> str | None:
    """None when Redis answers, else why not (for the worker's and the server's start-up messages)."""
    try:
        connect(url).ping()
    except RedisError as exc:
        return f"cannot reach Redis at {url}: {exc}"
    return None


def run_workers(settings: Settings, workers: int = 1, burst: bool = False) -> int:
    """``vdlab worker``: N RQ workers on this machine. SIGTERM (or Ctrl+C) = warm shutdown: each
    worker finishes its current run, then exits. Returns the exit code."""
    global _settings

    if not settings.queue_url:
        print("error: no queue: set VDLAB_QUEUE_URL or give --queue-url redis://HOST:6379/0", file=sys.stderr)
        return 2
    problem = check_redis(settings.queue_url)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 1
    from backend.db.session import init_database

    try:
        init_database(settings.database_url)  # applies pending migrations, proves the database is reachable
    except Exception as exc:  # noqa: BLE001 - say it and stop, as for Redis
        print(f"error: cannot use the database {settings.database_url}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    if workers > 1:
        return _supervise(settings, workers, burst)
    _settings = settings
    _warm_statements()
    # Import every lab once here: each horse is forked from this worker, so no run imports numpy /
    # scipy / numba again.
    import_labs()
    import backend.results  # noqa: F401 - summarize / pack, used by every run

    warmed = warm_up_labs()  # compiled kernels loaded once here, not in every horse (docs/deadline-cost.md)

    # Objects that exist now live as long as the worker: keep the garbage collector of every forked
    # horse from walking (and so copying) their memory pages.
    gc.collect()
    gc.freeze()
    print(f"vdlab worker: RQ worker on queue {settings.queue_name!r} at {settings.queue_url} "
          f"(database {settings.database_url}){' until the queue is empty' if burst else ''}; "
          f"warmed up: {', '.join(warmed) or 'nothing'}", flush=True)
    worker = VdlabWorker([settings.queue_name], connection=connect(settings.queue_url))
    worker.work(burst=burst, logging_level="INFO", with_scheduler=False)
    return 0


def _die_with_parent() -> None:
    """In a supervised worker before it starts: SIGKILL when the supervisor dies (Linux prctl)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _supervise(settings: Settings, workers: int, burst: bool) -> int:
    """N ``vdlab worker -n 1`` subprocesses, one replaced when it dies unless stopping.

    Not rq's WorkerPool: it does not pass our worker settings (intervals) to its workers, and each
    of them gets a signal sent to the process group plus the pool's own SIGINT. Here each worker has
    its own process group and gets each SIGTERM / SIGINT sent to this process exactly once (the first:
    warm shutdown; a second: rq's cold shutdown); each imports the labs once itself. (Shutdowns that
    hung for up to a minute were RQ's command-channel reader: see VdlabWorker.subscribe.)"""
    import subprocess

    argv = [sys.executable, "-m", "backend.cli", "worker", "-n", "1", *(["--burst"] if burst else [])]
    # URLs in the environment, not on the command line: `ps` shows a command line to every user.
    env = {**os.environ, "VDLAB_QUEUE_URL": settings.queue_url, "VDLAB_DATABASE_URL": settings.database_url,
           "VDLAB_QUEUE_NAME": settings.queue_name}
    stopping = False
    children: dict[int, subprocess.Popen] = {}

    def spawn() -> None:
        # Own process group: a signal to our group reaches a worker once, from us (rq hung in its
        # shutdown when a group signal and ours both arrived). The kernel kills it when we die.
        child = subprocess.Popen(argv, env=env, process_group=0, preexec_fn=_die_with_parent)
        children[child.pid] = child

    def forward(signum, _frame) -> None:
        nonlocal stopping
        stopping = True
        for child in list(children.values()):
            if child.poll() is None:
                child.send_signal(signum)

    signal.signal(signal.SIGTERM, forward)
    signal.signal(signal.SIGINT, forward)
    print(f"vdlab worker: {workers} RQ workers on queue {settings.queue_name!r} at {settings.queue_url} "
          f"(database {settings.database_url})", flush=True)
    for _ in range(workers):
        spawn()
    while children:
        try:
            pid, status = os.wait()
        except ChildProcessError:
            break
        except InterruptedError:
            continue
        if children.pop(pid, None) is not None and not stopping and not burst:
            log.warning("worker %s ended (wait status %s); starting another", pid, status)
            time.sleep(1.0)  # a worker that dies at once must not spin
            spawn()
    return 0
