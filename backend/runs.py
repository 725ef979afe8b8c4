"""The run pipeline: validate, cache, queue, execute in worker processes, store.

``RunService`` lives for the lifetime of the app (created in the lifespan of ``backend.app``).

Flow of one run::

    submit()  -> validate lab / experiment / parameters / inputs / limits   (HTTP errors here)
              -> cache hit?  -> new Run row, status done, cached_from = the original  (no simulation)
              -> else Run row status queued, job on the queue
    dispatcher thread -> an idle worker process gets the job over its own pipe
    worker    -> ("started") -> lab.run(...) with a throttled progress callback ("progress")
              -> output size check, summarize + pack in the worker -> ("done") | ("failed")
    dispatcher -> Run row running / progress / done | failed; wakes waiters (?wait=S)

Why own processes instead of ``concurrent.futures.ProcessPoolExecutor``: a run over the wall-time
limit must be stopped and its worker freed; an executor cannot cancel a running task, and killing
one of its processes breaks the whole pool. Here each worker is a ``multiprocessing`` process
('forkserver' context where available, else 'spawn': safe next to the threads of uvicorn and
TestClient) with its own pipe, so killing
one leaves the others and their pipes untouched; a killed or crashed worker is replaced.

Workers resolve the lab by id inside the worker: they import the module that defines the
experiment's run function and look for the ``Lab`` there (so a lab defined outside ``labs/``, e.g.
in a test module, works), else they use the registry ``labs.get_lab``.

Progress: the worker sends at most ~10 messages a second; the service keeps the latest value in
memory (read by ``GET /runs/{id}``) and writes it to the database at most every 0.5 s per run.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import hashlib
import importlib
import json
import logging
import math
import multiprocessing
import os
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass, field
from datetime import datetime, timezone
from multiprocessing.connection import Connection, wait as wait_connections
from typing import Any, Mapping

from pydantic import ValidationError
from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

from backend.config import Settings, server_secret
from backend.db.tables import Run, User
from backend.errors import ApiError, pydantic_422
from labs import get_lab
from labs.base import Lab, MissingEstimates, with_estimates

log = logging.getLogger("vdlab.runs")

STATUS_QUEUED, STATUS_RUNNING, STATUS_DONE, STATUS_FAILED = "queued", "running", "done", "failed"
ACTIVE = (STATUS_QUEUED, STATUS_RUNNING)
PROGRESS_DB_INTERVAL_S = 0.5
PROGRESS_SEND_INTERVAL_S = 0.1
RUNNING_WRITE_DELAY_S = 0.5  # a run going longer than this is marked running in the database
WORKER_START_TIMEOUT_S = 120.0  # a worker that has not even imported the labs by then is broken


def utcnow() -> datetime:
    return datetime.now(timezone.utc)


# --------------------------------------------------------------------------------------------
# Validation helpers (no database, no processes)
# --------------------------------------------------------------------------------------------


def canonical_json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def cache_key(lab: Lab, experiment: str, parameters: Mapping[str, Any], inputs: Mapping[str, Any]) -> str:
    """sha256 over lab id, model version, experiment and the full validated parameters and inputs."""
    text = canonical_json(
        {"lab": lab.id, "version": lab.version, "experiment": experiment,
         "parameters": dict(parameters), "inputs": dict(inputs)}
    )
    return hashlib.sha256(text.encode()).hexdigest()


def simulated_duration(experiment, inputs_model) -> float | None:
    """The simulated time an input asks for: ``Experiment.duration(inputs)``, else ``inputs.duration``."""
    if experiment.duration is not None:
        value = experiment.duration(inputs_model)
    else:
        value = getattr(inputs_model, "duration", None)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value)


def check_limits(settings: Settings, experiment, inputs_model, inputs: Mapping[str, Any]) -> None:
    """422 when a run asks for more simulated time or more sweep values than the settings allow."""
    duration = simulated_duration(experiment, inputs_model)
    max_duration = max(settings.max_sim_duration_s, getattr(experiment, "max_duration", None) or 0.0)
    if duration is not None and (not math.isfinite(duration) or duration > max_duration):
        name = "inputs.duration" if "duration" in type(inputs_model).model_fields else "inputs"
        # Said as the student sees it (a sweep's total is its values times the duration), never by
        # the server setting's name, which a student cannot change.
        total = " in total (number of values × duration)" if any(
            isinstance(v, (list, tuple)) for v in inputs.values()) else ""
        message = (f"asks for {duration:g} s of simulated time{total}; one run may simulate at most "
                   f"{max_duration:g} s")
        raise ApiError(422, f"invalid inputs: {name}: {message}", fields=[{"field": name, "message": message}])
    fields = []
    for name, value in inputs.items():
        if isinstance(value, (list, tuple)) and len(value) > settings.max_sweep_values:
            fields.append({"field": f"inputs.{name}",
                           "message": f"{len(value)} values; at most {settings.max_sweep_values} in one run"})
    if fields:
        raise ApiError(422, "invalid inputs: " + "; ".join(f"{f['field']}: {f['message']}" for f in fields),
                       fields=fields)


def check_output_size(settings: Settings, lab: Lab, experiment, parameters: Mapping[str, Any], inputs_model) -> None:
    """422 before simulating when the experiment declares its output size and it is over the limit.

    ``Experiment.output_points`` is the lab's hook; an experiment without it is checked only after
    its run (in the worker), as before.
    """
    if experiment.output_points is None:
        return
    try:
        n = experiment.expected_points(lab.validate_parameters(parameters), inputs_model)
    except Exception:  # noqa: BLE001 - a broken estimate must not refuse a run; the worker still checks
        log.exception("output_points of %s/%s failed", lab.id, experiment.id)
        return
    if n is None or n <= settings.max_output_points:
        return
    name = "inputs.duration" if "duration" in type(inputs_model).model_fields else "inputs"
    message = (f"the result would have {n} numbers, more than the limit of {settings.max_output_points} per run "
               "(VDLAB_MAX_OUTPUT_POINTS); ask for a shorter duration, a coarser output step or fewer sweep values")
    raise ApiError(422, f"invalid inputs: {name}: {message}", fields=[{"field": name, "message": message}])


def _same_value(a: Any, b: Any) -> bool:
    if isinstance(a, str) and isinstance(b, (int, float)) and not isinstance(b, bool):
        try:  # a number sent as text, as pydantic would read it
            a = float(a)
        except ValueError:
            return False
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0) or float(a) == float(b)
    return a == b


def lab_module_of(lab: Lab) -> str | None:
    """The module that defines the lab's run functions (the worker imports it to find the lab)."""
    for e in lab.experiments:
        module = getattr(e.run, "__module__", None)
        if module:
            return module
    return None


# --------------------------------------------------------------------------------------------
# The worker process
# --------------------------------------------------------------------------------------------


def _resolve_lab(lab_id: str, module_name: str | None) -> Lab:
    if module_name:
        try:
            module = importlib.import_module(module_name)
        except Exception:  # noqa: BLE001 - fall back to the registry
            module = None
        for value in vars(module).values() if module else ():
            if isinstance(value, Lab) and value.id == lab_id:
                return value
    return get_lab(lab_id)


def _worker_main(conn: Connection) -> None:
    """Loop of one worker process: receive a job, run it, send the outcome. ``None`` ends it."""
    from backend.results import pack, summarize

    try:
        import labs

        labs.registry()  # import every lab (numpy, scipy, control...) once, before the first job
    except Exception:  # noqa: BLE001 - a broken lab must not take the worker down
        traceback.print_exc()
    conn.send(("ready", os.getpid()))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        run_id = job["run_id"]
        try:
            lab = _resolve_lab(job["lab"], job.get("module"))
            experiment = lab.experiment(job["experiment"])  # noqa: F841 - raises a clear LabError
        except Exception as exc:  # noqa: BLE001
            conn.send(("failed", run_id, f"could not load the lab: {type(exc).__name__}: {exc}", 0.0))
            continue
        conn.send(("started", run_id))
        last = [0.0, -1.0]

        def progress(fraction: float) -> None:
            try:
                f = min(1.0, max(0.0, float(fraction)))
            except (TypeError, ValueError):
                return
            now = time.monotonic()
            if now - last[0] >= PROGRESS_SEND_INTERVAL_S and abs(f - last[1]) >= 0.005:
                last[0], last[1] = now, f
                conn.send(("progress", run_id, f))

        t0 = time.perf_counter()
        try:
            result = lab.run(job["experiment"], job["parameters"], job["inputs"], progress)
            wall = time.perf_counter() - t0
            n = result.n_points()
            if n > job["max_points"]:
                conn.send(("failed", run_id,
                           f"the result has {n} numbers, more than the limit of {job['max_points']} per run "
                           "(VDLAB_MAX_OUTPUT_POINTS); ask for a shorter duration, a coarser output step or "
                           "fewer sweep values", wall))
                continue
            summary = summarize(result)
            blob = pack(result)
            conn.send(("done", run_id, summary, blob, time.perf_counter() - t0))
        except Exception as exc:  # noqa: BLE001 - a lab exception is a failed run, never a crash
            wall = time.perf_counter() - t0
            text = str(exc)
            if isinstance(exc, ValidationError):
                text = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())
            conn.send(("failed", run_id, f"the experiment failed: {type(exc).__name__}: {text}", wall))
            traceback.print_exc()


# --------------------------------------------------------------------------------------------
# The service
# --------------------------------------------------------------------------------------------

# Imported once by the fork server; every worker forked from it starts with these loaded (a new
# worker is ready in milliseconds instead of re-importing numpy, scipy and the backend). Only
# dependencies here: a lab module that raised on import would take the fork server down.
# "__main__" asks the fork server to import the main script once instead of once per worker
# (CPython 3.11 ignores it: the main path never reaches the server, so each worker re-imports the
# main module, ~0.1-1 s per worker start). Scripts need the ``if __name__ == "__main__":`` guard.
FORKSERVER_PRELOAD = ["__main__", "backend.runs", "backend.results", "numpy", "scipy.integrate", "scipy.optimize", "control"]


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


@dataclass
class _Worker:
    process: multiprocessing.process.BaseProcess
    conn: Connection
    spawned_at: float
    job: _Job | None = None
    ready: bool = False  # it imported everything and said so
    job_started: float | None = None  # monotonic time of the worker's "started"
    dispatched_at: float | None = None


class RunService:
    """Validates and stores runs; executes them on ``settings.workers`` worker processes."""

    def __init__(self, settings: Settings, sessionmaker_: sessionmaker[Session], *, secret: str | None = None,
                 start_method: str | None = None):
        self.settings = settings
        self.sessionmaker = sessionmaker_
        self.secret = secret if secret is not None else server_secret(settings)
        self._ctx = worker_context(start_method)
        if self._ctx.get_start_method() == "forkserver":
            # Start the fork server now (it imports the preloads in its own process, in the
            # background), so the first run does not wait for numpy / scipy / control to import.
            from multiprocessing import forkserver

            forkserver.ensure_running()
        self._lock = threading.Lock()
        self._queue: deque[_Job] = deque()
        self._jobs: dict[int, _Job] = {}
        self._progress: dict[int, float] = {}
        self._progress_written: dict[int, float] = {}
        self._workers: list[_Worker] = []
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self.stats = {"started_workers": 0, "killed_workers": 0}
        self._fail_leftovers()

    # -- lifecycle -----------------------------------------------------------------------------

    def _fail_leftovers(self) -> None:
        """Runs left queued or running by a previous process can never finish: mark them failed."""
        with self.sessionmaker() as db:
            n = db.execute(
                update(Run).where(Run.status.in_(ACTIVE)).values(
                    status=STATUS_FAILED, error="server restarted before the run finished; submit it again",
                    finished_at=utcnow())
            ).rowcount
            db.commit()
        if n:
            log.warning("marked %d unfinished run(s) of a previous server as failed", n)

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
            self._finish(job, STATUS_FAILED, error="server shut down before the run finished; submit it again")
        self._wake_r.close()
        self._wake_w.close()

    # -- submitting ----------------------------------------------------------------------------

    def submit(self, db: Session, user: User, lab: str | Lab, experiment: str, parameters: Mapping[str, Any] | None,
               inputs: Mapping[str, Any] | None, assignment_id: int | None = None) -> Run:
        """Validate a run request and store it: served from the cache (done) or queued.

        Raises ApiError / LabError (404 unknown lab or experiment, 422 invalid values or limits,
        403 a locked parameter changed, 404 an assignment not of the caller's courses).
        """
        from backend.deps import get_assignment_for, is_staff

        lab_obj = lab if isinstance(lab, Lab) else get_lab(lab)
        exp = lab_obj.experiment(experiment)
        parameters = dict(parameters or {})
        inputs = dict(inputs or {})

        hidden: set[str] = set()  # parameters this run must not compute with (its estimate inputs stand in)
        if assignment_id is not None:
            assignment, role = get_assignment_for(db, user, assignment_id)
            if assignment.lab_id != lab_obj.id:
                message = f"assignment {assignment_id} is for lab {assignment.lab_id!r}, not {lab_obj.id!r}"
                raise ApiError(422, message, fields=[{"field": "lab", "message": message}])
            if is_staff(role):
                full = self._validate_parameters(lab_obj, parameters)
            else:
                full = self._assignment_parameters(db, lab_obj, assignment, user, parameters)
                hidden = lab_obj.hidden_parameters()
        else:
            full = self._validate_parameters(lab_obj, parameters)

        self._require_estimates(exp, inputs, hidden)
        try:
            inputs_model = exp.inputs.model_validate(inputs)
        except ValidationError as exc:
            raise pydantic_422(exc, "inputs") from None
        self._check_estimates(lab_obj, exp, full, inputs_model)
        inputs_full = inputs_model.model_dump(mode="json")
        check_limits(self.settings, exp, inputs_model, inputs_full)
        check_output_size(self.settings, lab_obj, exp, full, inputs_model)

        key = cache_key(lab_obj, exp.id, full, inputs_full)
        run = Run(user_id=user.id, assignment_id=assignment_id, lab_id=lab_obj.id, experiment_id=exp.id,
                  parameters=full, inputs=inputs_full, status=STATUS_QUEUED, progress=0.0,
                  model_version=lab_obj.version, cache_key=key)
        same = [Run.cache_key == key, Run.status == STATUS_DONE, Run.model_version == lab_obj.version,
                Run.lab_id == lab_obj.id, Run.data.is_not(None)]
        if assignment_id is None:
            # a sandbox run never reuses an assignment run: "cached" (or its speed) would tell a student
            # that the parameters they guessed are exactly someone's hidden values
            same.append(Run.assignment_id.is_(None))
        source = db.scalars(select(Run).where(*same).order_by(Run.id).limit(1)).first()
        if source is not None:
            now = utcnow()
            run.status, run.progress = STATUS_DONE, 1.0
            run.cached_from = source.cached_from or source.id
            run.metrics, run.summary, run.data = source.metrics, source.summary, source.data
            run.started_at = run.finished_at = now
            run.wall_time_s = 0.0
            db.add(run)
            db.commit()
            return run

        db.add(run)
        db.commit()
        payload = {"run_id": run.id, "lab": lab_obj.id, "module": lab_module_of(lab_obj), "experiment": exp.id,
                   "parameters": full, "inputs": inputs_full, "max_points": self.settings.max_output_points}
        job = _Job(run.id, payload, wall_limit_s=getattr(exp, "wall_time_s", None))
        with self._lock:
            if self._stopping.is_set():
                raise ApiError(409, "the server is shutting down; submit the run again in a moment")
            self._jobs[run.id] = job
            self._queue.append(job)
        self._ensure_thread()
        self._wake()
        return run

    @staticmethod
    def _require_estimates(exp, inputs: Mapping[str, Any], hidden: set[str]) -> None:
        """A 422 naming each estimate input (``Experiment.estimates``) this student must give because its
        parameter is hidden, and what to measure. Elsewhere an omitted estimate means the parameter's value."""
        try:
            exp.require_estimates(inputs, hidden)
        except MissingEstimates as exc:
            raise ApiError(422, str(exc), fields=exc.fields) from None

    @staticmethod
    def _check_estimates(lab: Lab, exp, full: Mapping[str, Any], inputs_model) -> None:
        """422 before the run when the estimates do not make a consistent parameter set (laden mass below
        the unladen one), named by the inputs, not by the (possibly hidden) parameters."""
        if not exp.estimates:
            return
        try:
            with_estimates(lab.validate_parameters(full), inputs_model, exp.estimates)
        except ValidationError as exc:
            by_param = {p: i for i, p in exp.estimates.items()}
            fields = []
            for err in exc.errors():
                loc = err.get("loc") or ()
                name = by_param.get(str(loc[0])) if loc else None
                message = str(err.get("msg", "invalid")).removeprefix("Value error, ")
                fields.append({"field": f"inputs.{name}" if name else "inputs",
                               "message": message + " (with your estimates)"})
            raise ApiError(422, "invalid inputs: " + "; ".join(f"{f['field']}: {f['message']}" for f in fields[:5]),
                           fields=fields) from None

    @staticmethod
    def _validate_parameters(lab: Lab, parameters: Mapping[str, Any]) -> dict[str, Any]:
        try:
            return lab.validate_parameters(parameters).model_dump(mode="json")
        except ValidationError as exc:
            raise pydantic_422(exc, "parameters") from None

    def _assignment_parameters(self, db: Session, lab: Lab, assignment, student: User,
                               sent: Mapping[str, Any]) -> dict[str, Any]:
        """The student's stored set; a sent value that differs from it is a 403 naming the parameter.

        The answer must not depend on a hidden value: every hidden key is refused the same way
        (whatever its value), and visible keys are compared one by one with the stored value before
        any validation, so no bound or cross-field rule ("mass_laden must be greater than
        mass_unladen") is ever evaluated with a sent value next to a hidden one.
        """
        try:
            from backend.params import get_or_create_parameter_set
        except ImportError:  # pragma: no cover - params.py is built alongside
            raise ApiError(409, "per-student parameter sets are not available on this server yet") from None
        unknown = [name[:64] for name in sent if name not in lab.parameters.model_fields]
        if unknown:  # depends on the lab only; the first few named (a 422 stays small however many came)
            valid = ", ".join(lab.parameters.model_fields)
            raise ApiError(422, f"unknown parameter(s) {', '.join(map(repr, unknown[:5]))}; valid: {valid}",
                           fields=[{"field": f"parameters.{n}", "message": "unknown parameter"} for n in unknown[:10]])
        row = get_or_create_parameter_set(db, self.secret, assignment, student)
        stored_full = self._validate_parameters(lab, dict(row.values))
        hidden = lab.hidden_parameters()
        locked = [name for name in sent if name in hidden or not _same_value(sent[name], stored_full.get(name))]
        if locked:
            fields = []
            for name in locked:
                shown = "" if name in hidden else f" ({stored_full[name]!r})"
                fields.append({"field": f"parameters.{name}",
                               "message": f"locked by assignment {assignment.id}: your stored value{shown} is used; "
                                          + ("leave it out" if name in hidden else "leave it out or send the same value")})
            raise ApiError(403, f"parameter {', '.join(map(repr, locked))} is locked by the assignment; "
                                "omit 'parameters' to use your own set", code="locked", fields=fields)
        return stored_full

    # -- waiting and progress ------------------------------------------------------------------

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

    async def wait_async(self, run_id: int, timeout: float) -> bool:
        """Like :meth:`wait` without blocking the event loop."""
        fut = self.future(run_id)
        if fut is None:
            return True
        if timeout <= 0:
            return fut.done()
        done, _ = await asyncio.wait({asyncio.wrap_future(fut)}, timeout=timeout)
        return bool(done)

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

    # -- the dispatcher thread -----------------------------------------------------------------

    def _wake(self) -> None:
        try:
            self._wake_w.send_bytes(b"w")
        except (OSError, ValueError):
            pass

    def _spawn_worker(self) -> _Worker:
        parent, child = self._ctx.Pipe(duplex=True)
        process = self._ctx.Process(target=_worker_main, args=(child,), name="vdlab-run-worker", daemon=True)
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
        failed: list[tuple[_Job, str]] = []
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
                        failed.append((self._queue.popleft(),
                                       f"could not start a worker process: {type(exc).__name__}: {exc}"))
                    break
                self._workers.append(w)
                idle.append(w)
            assignments = []
            while self._queue and idle:
                w, job = idle.pop(0), self._queue.popleft()
                w.job, w.job_started, w.dispatched_at = job, None, time.monotonic()
                assignments.append((w, job))
        for job, message in failed:
            self._finish(job, STATUS_FAILED, error=message)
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
            self._finish(job, STATUS_FAILED, error=message)

    def _wall_limit(self, job: _Job) -> float:
        """The wall-time limit of one job: the setting, or the experiment's own limit when larger."""
        return max(self.settings.run_wall_time_s, job.wall_limit_s or 0.0)

    def _store_running(self) -> None:
        """Write status "running" for runs going longer than RUNNING_WRITE_DELAY_S."""
        now = time.monotonic()
        with self._lock:
            started = [w.job for w in self._workers if w.job is not None and not w.job.running_stored
                       and w.job_started is not None and now - w.job_started >= RUNNING_WRITE_DELAY_S]
        for job in started:
            job.running_stored = True
            self._update(job.run_id, status=STATUS_RUNNING, started_at=job.started_at)

    def live_status(self, run_id: int) -> str | None:
        """"running" for a run a worker has started (the Run row may still say queued), else None."""
        with self._lock:
            job = self._jobs.get(run_id)
        return STATUS_RUNNING if job is not None and job.started_at is not None else None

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
                self._finish(job, STATUS_FAILED, wall_time_s=now - w.job_started,
                             error=f"stopped after {limit:g} s: the wall-time limit of one run "
                                   "(VDLAB_RUN_WALL_TIME_S); ask for a shorter duration or a coarser setting")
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
            last = self._progress_written.get(job.run_id, 0.0)
            if time.monotonic() - last >= PROGRESS_DB_INTERVAL_S:
                self._progress_written[job.run_id] = time.monotonic()
                self._update(job.run_id, progress=fraction)
        elif kind == "done":
            _, _, summary, blob, wall = msg
            w.job = None
            self._finish(job, STATUS_DONE, summary=summary, blob=blob, wall_time_s=wall)
        elif kind == "failed":
            _, _, error, wall = msg
            w.job = None
            self._finish(job, STATUS_FAILED, error=error, wall_time_s=wall)

    def _update(self, run_id: int, **values: Any) -> None:
        with self.sessionmaker() as db:
            db.execute(update(Run).where(Run.id == run_id, Run.status.in_(ACTIVE)).values(**values))
            db.commit()

    def _finish(self, job: _Job, status: str, *, error: str | None = None, summary: dict | None = None,
                blob: bytes | None = None, wall_time_s: float | None = None) -> None:
        finished = utcnow()
        values: dict[str, Any] = {"status": status, "finished_at": finished, "error": error,
                                  "started_at": job.started_at or finished}
        if wall_time_s is not None:
            values["wall_time_s"] = float(wall_time_s)
        if status == STATUS_DONE:
            values.update(progress=1.0, summary=summary, metrics=(summary or {}).get("metrics"), data=blob)
        stored: dict[str, Any] | None = None
        try:
            # One UPDATE, no read first; the outcome is committed before anyone hears of it, so a run
            # reported done is stored.
            # Only over an unfinished row (a run finished once stays as it was stored).
            with self.sessionmaker() as db:
                if db.execute(update(Run).where(Run.id == job.run_id, Run.status.in_(ACTIVE))
                              .values(**values)).rowcount:
                    stored = values
                db.commit()
        except Exception:  # noqa: BLE001
            stored = None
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

