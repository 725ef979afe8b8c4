"""The embedded executor (the default): an in-process pool of simulation worker processes.

``make run`` needs nothing else. The pool lives in the web process, so one web process runs its own
runs; the runs it owns carry its service-instance id (``Run.runner``, see ``instances``), so another
process starting up does not fail them while this one is alive.

Flow of one run::

    start()  -> job on the in-memory queue (one per user, served in turn: FairQueue)
    dispatcher thread -> an idle worker process gets the job over its own pipe
    worker    -> ("started") -> job.execute(...) with a throttled progress callback ("progress")
              -> ("done") | ("failed") with the outcome (summarized and packed in the worker)
    dispatcher -> Run row running / progress / done | failed (job.store_outcome); wakes waiters (?wait=S)

Why own processes instead of ``concurrent.futures.ProcessPoolExecutor``: a run over the wall-time
limit must be stopped and its worker freed; an executor cannot cancel a running task, and killing
one of its processes breaks the whole pool. Here each worker is a ``multiprocessing`` process
('forkserver' context where available, else 'spawn': safe next to the threads of uvicorn and
TestClient) with its own pipe, so killing one leaves the others and their pipes untouched; a killed
or crashed worker is replaced.

Progress: the worker sends at most ~10 messages a second; the executor keeps the latest value in
memory (read by ``GET /runs/{id}`` of this process) and writes it to the database at most every 0.5 s
per run.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import gc
import heapq
import itertools
import logging
import multiprocessing
import os
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime
from multiprocessing.connection import Connection, wait as wait_connections
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from backend.config import Settings
from backend.executors import ExecutorUnavailable
from backend.executors.instances import InstanceHeartbeat, take_over_orphaned_runs
from backend.executors.job import (PROGRESS_DB_INTERVAL_S, RUNNING_WRITE_DELAY_S, STATUS_DONE, STATUS_FAILED,
                                   STATUS_RUNNING, execute, failed, import_labs, outcome_values, store_outcome,
                                   update_active, utcnow, wall_limit, wall_time_message)

log = logging.getLogger("vdlab.runs")

WORKER_START_TIMEOUT_S = 120.0  # a worker that has not even imported the labs by then is broken


def _worker_main(conn: Connection) -> None:
    """Loop of one worker process: receive a job, run it, send the outcome. ``None`` ends it."""
    import_labs()
    # What exists now (numpy, scipy, every lab) lives as long as the worker: out of the garbage
    # collector's way. Unfrozen, its full collections walked all of it and took a tenth of the
    # worker's CPU on short runs (py-spy, clutch vehicle-start).
    gc.collect()
    gc.freeze()
    conn.send(("ready", os.getpid()))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        run_id = job["run_id"]
        outcome = execute(job, progress=lambda f: conn.send(("progress", run_id, f)),
                          started=lambda: conn.send(("started", run_id)))
        conn.send(("outcome", run_id, outcome))


# Imported once by the fork server; every worker forked from it starts with these loaded (a new
# worker is ready in milliseconds instead of re-importing numpy, scipy and the backend). Only
# dependencies here: a lab module that raised on import would take the fork server down.
# "__main__" asks the fork server to import the main script once instead of once per worker
# (CPython 3.11 ignores it: the main path never reaches the server, so each worker re-imports the
# main module, ~0.1-1 s per worker start). Scripts need the ``if __name__ == "__main__":`` guard.
FORKSERVER_PRELOAD = ["__main__", "backend.executors.embedded", "backend.executors.job", "backend.results",
                      "numpy", "scipy.integrate", "scipy.optimize", "control"]


def worker_context(start_method: str | None = None):
    """'forkserver' where the platform has it (a clean single-threaded parent to fork workers from,
    safe next to the threads of uvicorn and TestClient), else 'spawn'."""
    if start_method is None:
        start_method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    ctx = multiprocessing.get_context(start_method)
    if start_method == "forkserver":
        ctx.set_forkserver_preload(FORKSERVER_PRELOAD)
    return ctx


@dataclass
class _Job:
    run_id: int
    payload: dict[str, Any]
    wall_limit_s: float | None = None  # the experiment's own wall-time limit, if above the setting
    # Result: the stored outcome (the values written to the Run row), or None when storing failed.
    future: concurrent.futures.Future = field(default_factory=concurrent.futures.Future)
    started_at: datetime | None = None  # when its worker said "started" (UTC)
    running_stored: bool = False  # status "running" written to the Run row


class FairQueue:
    """Queued jobs taken from their users in turn (``payload["owner"]``): start-time fair queueing.

    Each job gets a tag when queued: its user's previous tag + 1, or the tag of the job being served
    now when the user had none waiting; the job with the smallest tag goes next (ties: the older job).
    A user's hundred queued runs get tags 1..100; a classmate's run queued meanwhile gets the current
    tag and goes before the next of the hundred: it waits at most one run per worker, not the hundred
    (issue 20), and two users with many queued runs alternate."""

    def __init__(self) -> None:
        self._heap: list[tuple[int, int, _Job]] = []
        self._last_tag: dict[Any, int] = {}  # per user: the tag of their latest queued job
        self._now = 0  # the tag of the job served last
        self._seq = itertools.count()

    def __len__(self) -> int:
        return len(self._heap)

    def append(self, job: _Job) -> None:
        user = job.payload.get("owner")
        tag = max(self._last_tag.get(user, self._now - 1) + 1, self._now)
        self._last_tag[user] = tag
        heapq.heappush(self._heap, (tag, next(self._seq), job))

    def popleft(self) -> _Job:
        tag, _, job = heapq.heappop(self._heap)
        self._now = tag
        if len(self._last_tag) > 4 * len(self._heap) + 64:  # forget users with nothing queued
            # a user whose last tag is this one may still have a job queued at it (ties go by age)
            self._last_tag = {u: t for u, t in self._last_tag.items() if t >= tag}
        return job

    def clear(self) -> None:
        self._heap.clear()
        self._last_tag.clear()

    def drain(self) -> list[_Job]:
        """Every queued job, in the order they would have been served; the queue is left empty."""
        jobs = [job for _tag, _seq, job in sorted(self._heap, key=lambda e: e[:2])]
        self.clear()
        return jobs


@dataclass
class _Worker:
    process: multiprocessing.process.BaseProcess
    conn: Connection
    spawned_at: float
    job: _Job | None = None
    ready: bool = False  # it imported everything and said so
    job_started: float | None = None  # monotonic time of the worker's "started"
    dispatched_at: float | None = None


class EmbeddedExecutor:
    """Executes runs on ``settings.workers`` worker processes of this process."""

    worker_main = staticmethod(_worker_main)  # what a worker process runs (the queue's worker wraps it)
    adopts_orphans = True  # runs of a stopped embedded server are taken over here (instances.py)

    def __init__(self, settings: Settings, sessionmaker_: sessionmaker[Session], *, start_method: str | None = None):
        self.settings = settings
        self.sessionmaker = sessionmaker_
        self._ctx = worker_context(start_method)
        if self._ctx.get_start_method() == "forkserver":
            # Start the fork server now (it imports the preloads in its own process, in the
            # background), so the first run does not wait for numpy / scipy / control to import.
            from multiprocessing import forkserver

            forkserver.ensure_running()
        self._lock = threading.Lock()
        self._queue = FairQueue()
        self._jobs: dict[int, _Job] = {}
        self._progress: dict[int, float] = {}
        self._progress_written: dict[int, float] = {}
        self._workers: list[_Worker] = []
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self.stats = {"started_workers": 0, "killed_workers": 0}
        sweep = (lambda: take_over_orphaned_runs(sessionmaker_, settings, self)) if self.adopts_orphans else None
        self._heartbeat = InstanceHeartbeat(sessionmaker_, settings.instance_heartbeat_s, settings.instance_stale_s,
                                            sweep=sweep)
        self.owner = self._heartbeat.id  # Run.runner of the runs this process executes

    # -- the executor interface ----------------------------------------------------------------

    def start(self, run_id: int, payload: dict[str, Any], wall_limit_s: float | None) -> None:
        job = _Job(run_id, payload, wall_limit_s=wall_limit_s)
        with self._lock:
            if self._stopping.is_set():
                raise ExecutorUnavailable("the server is shutting down; submit the run again in a moment",
                                          status_code=409)
            self._jobs[run_id] = job
            self._queue.append(job)
        self._ensure_thread()
        self._wake()

    def future(self, run_id: int) -> concurrent.futures.Future | None:
        """A future that completes when the run finishes (None when it is not in flight)."""
        with self._lock:
            job = self._jobs.get(run_id)
        return job.future if job else None

    def wait(self, run_id: int, timeout: float) -> bool:
        """Block up to ``timeout`` s for the run; True when it is finished (or not in flight)."""
        fut = self.future(run_id)
        if fut is None:
            return True
        try:
            fut.result(timeout=timeout)
            return True
        except concurrent.futures.TimeoutError:
            return False

    async def wait_outcome_async(self, run_id: int, timeout: float) -> dict[str, Any] | None:
        """The stored outcome (the values written to the Run row, ``data`` included) if the run
        finishes within ``timeout`` s and was stored; else None (read the Run row instead)."""
        fut = self.future(run_id)
        if fut is None or timeout <= 0:
            return None
        done, _ = await asyncio.wait({asyncio.wrap_future(fut)}, timeout=timeout)
        return fut.result() if done else None

    def live_progress(self, run_id: int) -> float | None:
        with self._lock:
            return self._progress.get(run_id)

    def live_status(self, run_id: int) -> str | None:
        """"running" for a run a worker has started (the Run row may still say queued), else None."""
        with self._lock:
            job = self._jobs.get(run_id)
        return STATUS_RUNNING if job is not None and job.started_at is not None else None

    # -- lifecycle -----------------------------------------------------------------------------

    def _ensure_thread(self) -> None:
        # Under the lock: two first submissions at once each started a dispatcher, and two threads
        # reading one worker pipe split its messages ("Ran out of input"; the run failed as "the
        # worker process died" while the worker was alive).
        with self._lock:
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._dispatch_loop, name="vdlab-runs", daemon=True)
                self._thread.start()

    def shutdown(self, timeout: float = 5.0) -> None:
        """Stop the dispatcher and the workers; runs still unfinished are marked failed."""
        self._stopping.set()
        self._wake()
        if self._thread is not None:
            self._thread.join(timeout)
        with self._lock:
            workers, self._workers = self._workers, []
            pending = list(self._jobs.values())
            self._jobs.clear()
            self._queue.clear()
        for w in workers:
            try:
                w.conn.send(None)
            except (OSError, ValueError):
                pass
        deadline = time.monotonic() + 1.0
        for w in workers:
            w.process.join(max(0.0, deadline - time.monotonic()))
            if w.process.is_alive():
                w.process.kill()
                w.process.join(1.0)
            w.conn.close()
        for job in pending:
            self._finish(job, failed("server shut down before the run finished; submit it again"))
        self._heartbeat.stop()
        self._wake_r.close()
        self._wake_w.close()

    # -- the dispatcher thread -----------------------------------------------------------------

    def _wake(self) -> None:
        try:
            self._wake_w.send_bytes(b"w")
        except (OSError, ValueError):
            pass

    def _spawn_worker(self) -> _Worker:
        parent, child = self._ctx.Pipe(duplex=True)
        process = self._ctx.Process(target=self.worker_main, args=(child,), name="vdlab-run-worker", daemon=True)
        process.start()
        child.close()
        self.stats["started_workers"] += 1
        return _Worker(process, parent, time.monotonic())

    def _kill_worker(self, w: _Worker) -> None:
        self.stats["killed_workers"] += 1
        try:
            w.process.kill()
            w.process.join(2.0)
        finally:
            w.conn.close()
        with self._lock:
            if w in self._workers:
                self._workers.remove(w)
            # Keep the pool warm after a wall-time kill or a crash in a run, so the next run does
            # not wait for a worker to start. A worker that never became ready is not replaced
            # here (that could loop forever); the next queued run starts a new one.
            replace = w.ready and not self._stopping.is_set() and len(self._workers) < self.settings.workers
        if replace:
            try:
                new = self._spawn_worker()
            except Exception:  # noqa: BLE001
                log.exception("could not start a replacement worker")
            else:
                with self._lock:
                    self._workers.append(new)

    def _assign_jobs(self) -> None:
        failures: list[tuple[_Job, str]] = []
        with self._lock:
            if not self._queue:
                return
            idle = [w for w in self._workers if w.job is None]
            while len(self._workers) < self.settings.workers and len(idle) < len(self._queue):
                try:
                    w = self._spawn_worker()
                except Exception as exc:  # noqa: BLE001 - fail the run instead of retrying forever
                    log.exception("could not start a worker process")
                    if not idle:
                        failures.append((self._queue.popleft(),
                                         f"could not start a worker process: {type(exc).__name__}: {exc}"))
                    break
                self._workers.append(w)
                idle.append(w)
            assignments = []
            while self._queue and idle:
                w, job = idle.pop(0), self._queue.popleft()
                w.job, w.job_started, w.dispatched_at = job, None, time.monotonic()
                assignments.append((w, job))
        for job, message in failures:
            self._finish(job, failed(message))
        for w, job in assignments:
            try:
                w.conn.send(job.payload)
            except (OSError, ValueError) as exc:
                self._worker_died(w, f"could not hand the run to a worker: {exc}")

    def _dispatch_loop(self) -> None:
        while not self._stopping.is_set():
            try:
                self._assign_jobs()
                self._step()
            except Exception:  # noqa: BLE001 - the loop must survive anything
                log.exception("run dispatcher error")
                time.sleep(0.1)

    def _step(self) -> None:
        with self._lock:
            workers = list(self._workers)
        now = time.monotonic()
        timeout = 0.5
        for w in workers:
            if w.job is not None:
                if w.job_started is not None:
                    timeout = min(timeout, w.job_started + self._wall_limit(w.job) - now)
        waitables: list[Any] = [self._wake_r]
        by_handle: dict[Any, _Worker] = {}
        for w in workers:
            waitables.append(w.conn)
            by_handle[w.conn] = w
            waitables.append(w.process.sentinel)
            by_handle[w.process.sentinel] = w
        ready = wait_connections(waitables, timeout=max(0.0, timeout))
        for obj in ready:
            if obj is self._wake_r:
                while self._wake_r.poll():
                    self._wake_r.recv_bytes()
                continue
            w = by_handle.get(obj)
            if w is None or w not in self._workers:
                continue
            if obj is w.conn:
                self._drain(w)
            elif not w.process.is_alive() and w in self._workers:
                self._drain(w)  # whatever it sent before it died
                if w in self._workers:
                    self._worker_died(w, f"the worker process died (exit code {w.process.exitcode})")
        self._check_deadlines()

    def _drain(self, w: _Worker) -> None:
        try:
            while w.conn.poll():
                self._handle(w, w.conn.recv())
        except (EOFError, OSError):
            if w in self._workers:
                w.process.join(1.0)
                self._worker_died(w, f"the worker process died (exit code {w.process.exitcode})")

    def _worker_died(self, w: _Worker, message: str) -> None:
        job = w.job
        self._kill_worker(w)
        if job is not None:
            self._finish(job, failed(message))

    def _wall_limit(self, job: _Job) -> float:
        """The wall-time limit of one job: the setting, or the experiment's own limit when larger."""
        return wall_limit(self.settings, job.wall_limit_s)

    def _store_running(self) -> None:
        """Write status "running" for runs going longer than RUNNING_WRITE_DELAY_S."""
        now = time.monotonic()
        with self._lock:
            started = [w.job for w in self._workers if w.job is not None and not w.job.running_stored
                       and w.job_started is not None and now - w.job_started >= RUNNING_WRITE_DELAY_S]
        for job in started:
            job.running_stored = True
            update_active(self.sessionmaker, job.run_id, status=STATUS_RUNNING, started_at=job.started_at)

    def _check_deadlines(self) -> None:
        self._store_running()
        now = time.monotonic()
        with self._lock:
            workers = list(self._workers)
        for w in workers:
            if w.job is None:
                continue
            limit = self._wall_limit(w.job)
            if w.job_started is not None and now - w.job_started > limit:
                job = w.job
                self._kill_worker(w)
                self._finish(job, failed(wall_time_message(limit), now - w.job_started))
            elif w.job_started is None and w.dispatched_at is not None and \
                    now - w.dispatched_at > WORKER_START_TIMEOUT_S + limit:
                self._worker_died(w, "the worker process did not start the run; submit it again")

    def _handle(self, w: _Worker, msg: tuple) -> None:
        kind = msg[0]
        if kind == "ready":
            w.ready = True
            return
        job = w.job
        if job is None or msg[1] != job.run_id:
            return  # a late message of a run that was already finished
        if kind == "started":
            # Not written yet: most runs finish within milliseconds, and their outcome carries
            # started_at. A run still going after RUNNING_WRITE_DELAY_S is marked running in the
            # Run row by _store_running (GET /runs/{id} shows it running from memory meanwhile).
            w.job_started = time.monotonic()
            job.started_at = utcnow()
        elif kind == "progress":
            fraction = float(msg[2])
            with self._lock:
                self._progress[job.run_id] = fraction
            # The first write after an interval of running too (not at the first message): a run that
            # short is written once, when it ends.
            last = self._progress_written.get(job.run_id, w.job_started or time.monotonic())
            if time.monotonic() - last >= PROGRESS_DB_INTERVAL_S:
                self._progress_written[job.run_id] = time.monotonic()
                update_active(self.sessionmaker, job.run_id, progress=fraction)
        elif kind == "outcome":
            w.job = None
            # The next queued run goes to the worker first, then this outcome is stored: the worker
            # computes while the dispatcher writes (storing first left it idle for the write, and
            # for the GIL the dispatcher waited for under load).
            self._assign_jobs()
            self._finish(job, msg[2])

    def _finish(self, job: _Job, outcome: dict[str, Any]) -> None:
        values = outcome_values(outcome, job.started_at)
        stored: dict[str, Any] | None = None
        try:
            # The embedded pool never retries: a run that started was executed once, counted here in
            # the same UPDATE (no extra write per run).
            if store_outcome(self.sessionmaker, job.run_id, values, count_execution=job.started_at is not None):
                stored = values
        except Exception:  # noqa: BLE001
            log.exception("could not store the outcome of run %s", job.run_id)
        finally:
            self._complete(job, stored)

    def _complete(self, job: _Job, stored: dict[str, Any] | None) -> None:
        """Forget a finished job and wake its waiters with the stored values (None: read the row)."""
        with self._lock:
            self._jobs.pop(job.run_id, None)
            self._progress.pop(job.run_id, None)
        self._progress_written.pop(job.run_id, None)
        if not job.future.done():
            job.future.set_result(stored)
