"""The run pipeline: validate, cache, store the Run row, hand it to an executor.

``RunService`` lives for the lifetime of the app (created in the lifespan of ``backend.app``).

Flow of one run::

    submit()  -> validate lab / experiment / parameters / inputs / limits   (HTTP errors here)
              -> cache hit?  -> new Run row, status done, cached_from = the original  (no simulation)
              -> else Run row status queued, owned by the executor (Run.runner), then executor.start()
    executor  -> a worker runs backend.executors.job.execute() and the outcome is stored in the Run row
                 (the embedded pool in this process, or RQ workers anywhere: backend/executors/)

Labs and routers do not know which executor runs: ``POST /runs?wait=S`` and ``GET /runs/{id}`` ask
the service, which asks the executor for what only it knows (live progress, the wake-up at the end).
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import math
from typing import Any, Mapping

from pydantic import ValidationError
from sqlalchemy import Select, bindparam, func, insert, select
from sqlalchemy.orm import Session, sessionmaker

from backend.config import Settings, server_secret
from backend.db.tables import Run, User
from backend.errors import ApiError, pydantic_422
from backend.executors import Executor, ExecutorUnavailable, executor_for
from backend.executors.instances import take_over_orphaned_runs
from backend.executors.job import (ACTIVE, STATUS_DONE, STATUS_FAILED, STATUS_QUEUED, STATUS_RUNNING,  # noqa: F401
                                   lab_module_of, make_payload, store_outcome, utcnow)
from labs import get_lab
from labs.base import Lab, MissingEstimates, with_estimates

log = logging.getLogger("vdlab.runs")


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
    """422 when a run asks for more simulated time or more sweep values than the settings allow (the
    experiment's ``data_inputs`` are not sweeps: their own declaration bounds them)."""
    sweeps = {name: value for name, value in inputs.items()
              if isinstance(value, (list, tuple)) and name not in experiment.data_inputs}  # data lists are not sweeps
    duration = simulated_duration(experiment, inputs_model)
    max_duration = max(settings.max_sim_duration_s, getattr(experiment, "max_duration", None) or 0.0)
    if duration is not None and (not math.isfinite(duration) or duration > max_duration):
        name = "inputs.duration" if "duration" in type(inputs_model).model_fields else "inputs"
        # Said as the student sees it (a sweep's total is its values times the duration), never by
        # the server setting's name, which a student cannot change.
        total = " in total (number of values × duration)" if sweeps else ""
        message = (f"asks for {duration:g} s of simulated time{total}; one run may simulate at most "
                   f"{max_duration:g} s")
        raise ApiError(422, f"invalid inputs: {name}: {message}", fields=[{"field": name, "message": message}])
    fields = []
    for name, value in sweeps.items():
        if len(value) > settings.max_sweep_values:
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
    names = experiment.output_inputs or (("duration",) if "duration" in type(inputs_model).model_fields else ())
    fields = [f"inputs.{name}" for name in names] or ["inputs"]
    message = (f"the result would have {n} numbers, more than the limit of {settings.max_output_points} per run "
               "(VDLAB_MAX_OUTPUT_POINTS); ask for a shorter duration, a coarser output step or fewer sweep values")
    raise ApiError(422, f"invalid inputs: {', '.join(fields)}: {message}",
                   fields=[{"field": name, "message": message} for name in fields])


def check_queued_runs(db: Session, settings: Settings, user_id: int) -> None:
    """429 when the user already has ``max_queued_runs_per_user`` unfinished runs (nothing is stored).

    Both executors take runs from users in turn, so one student's hundred runs cannot delay a
    classmate's; this cap keeps one student from filling the queue at all. ``Retry-After``: the time
    until enough of their own runs should have finished, from how long their recent runs took.
    """
    cap = settings.max_queued_runs_per_user
    active = db.scalar(select(func.count(Run.id)).where(Run.user_id == user_id, Run.status.in_(ACTIVE))) or 0
    if active < cap:
        return
    recent = (select(Run.wall_time_s).where(Run.user_id == user_id, Run.status == STATUS_DONE,
                                            Run.wall_time_s.is_not(None), Run.cached_from.is_(None))
              .order_by(Run.id.desc()).limit(20).subquery())
    per_run = db.scalar(select(func.avg(recent.c.wall_time_s))) or 1.0
    retry_after = max(1, min(3600, math.ceil((active - cap + 1) * float(per_run))))
    raise ApiError(429, f"you have {active} runs queued or running, the most one user may have; send this one "
                        f"again when some have finished (in about {retry_after} s; nothing was stored)",
                   code="too_many_runs", headers={"Retry-After": str(retry_after)})


@functools.lru_cache(maxsize=2)
def _cache_source_query(sandbox: bool) -> Select:
    """The first finished run with the same cache key, model version and lab that has its arrays
    (``:key``, ``:version``, ``:lab``), in the run's own scope. Built once: every submission runs it.

    The scopes never mix, because a hit is observable (``cached``, ``wall_time_s`` 0, its speed) and
    would confirm a guess of hidden values: a sandbox run reuses sandbox runs only (never an assignment
    run), and an assignment run only the same user's runs in the same assignment (``:assignment``,
    ``:user``), i.e. of their own parameter set -- never a sandbox run with the guessed values, nor a
    classmate's run."""
    same = [Run.cache_key == bindparam("key"), Run.status == STATUS_DONE, Run.model_version == bindparam("version"),
            Run.lab_id == bindparam("lab"), Run.data.is_not(None)]
    if sandbox:
        same.append(Run.assignment_id.is_(None))
    else:
        same += [Run.assignment_id == bindparam("assignment"), Run.user_id == bindparam("user")]
    return select(Run.id, Run.cached_from, Run.metrics, Run.summary).where(*same).order_by(Run.id).limit(1)


def _insert(db: Session, run: Run) -> None:
    """INSERT the new run's row and set ``run.id``; ``run`` stays a plain (transient) object.

    Core instead of ``db.add`` + flush: the ORM's unit of work cost about half a millisecond of CPU
    per run for one row that nothing in this request changes afterwards."""
    table = Run.__table__
    values = {c.key: getattr(run, c.key) for c in table.columns if c.key != "id" and getattr(run, c.key) is not None}
    run.id = db.execute(insert(table).values(values)).inserted_primary_key[0]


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


class RunService:
    """Validates and stores runs; an executor (``backend.executors``) executes them."""

    def __init__(self, settings: Settings, sessionmaker_: sessionmaker[Session], *, secret: str | None = None,
                 start_method: str | None = None, executor: Executor | None = None):
        self.settings = settings
        self.sessionmaker = sessionmaker_
        self.secret = secret if secret is not None else server_secret(settings)
        options = {"start_method": start_method} if start_method else {}
        self.executor: Executor = executor or executor_for(settings, sessionmaker_, **options)
        # The runs of processes that stopped beating are this one's now (never those of a live one; queue
        # runs are the queue's to recover): queued ones run, running ones run again once.
        take_over_orphaned_runs(sessionmaker_, settings, self.executor)

    @property
    def stats(self) -> dict[str, int]:
        return self.executor.stats

    def shutdown(self) -> None:
        """Stop the executor (the embedded pool fails its unfinished runs; queued jobs stay queued)."""
        self.executor.shutdown()

    # -- submitting ----------------------------------------------------------------------------

    def submit(self, db: Session, user: User, lab: str | Lab, experiment: str, parameters: Mapping[str, Any] | None,
               inputs: Mapping[str, Any] | None, assignment_id: int | None = None) -> Run:
        """Validate a run request and store it: served from the cache (done) or queued.

        Raises ApiError / LabError (404 unknown lab or experiment, 422 invalid values or limits,
        403 a locked parameter changed, 404 an assignment not of the caller's courses), and
        ``params.ParameterSetMissing`` for a student's first access to an assignment (nothing stored).
        """
        from backend.deps import get_assignment_for, is_staff

        lab_obj = lab if isinstance(lab, Lab) else get_lab(lab)
        exp = lab_obj.experiment(experiment)
        parameters = dict(parameters or {})
        inputs = dict(inputs or {})

        hidden: set[str] = set()  # parameters this run must not compute with (its estimate inputs stand in)
        if assignment_id is not None:
            assignment, role = get_assignment_for(db, user, assignment_id)
            if assignment.lab_id != lab_obj.id and assignment.lab_id not in lab_obj.assignments_of:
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
                  model_version=lab_obj.version, cache_key=key, created_at=utcnow(), executions=0)
        # The arrays are neither read nor copied: a cached run keeps data NULL and is served from its
        # source's row (``cached_from``; backend.api.runs reads it there). A copy per cache hit made a
        # class's reruns of one AWD cycle cost 2.7 MB of database each (docs/deadline-cost.md).
        scope = {} if assignment_id is None else {"assignment": assignment_id, "user": user.id}
        source = db.execute(_cache_source_query(sandbox=assignment_id is None),
                            {"key": key, "version": lab_obj.version, "lab": lab_obj.id, **scope}).first()
        if source is not None:
            run.status, run.progress = STATUS_DONE, 1.0
            run.cached_from = source.cached_from or source.id
            run.metrics, run.summary = source.metrics, source.summary
            run.started_at = run.finished_at = run.created_at
            run.wall_time_s = 0.0
            _insert(db, run)
            db.commit()
            return run

        check_queued_runs(db, self.settings, user.id)  # only runs that will queue count (not cache hits)
        run.runner = self.executor.owner
        _insert(db, run)
        db.commit()
        payload = make_payload(run.id, lab_obj, exp.id, full, inputs_full, self.settings.max_output_points,
                               owner=user.id)
        try:
            self.executor.start(run.id, payload, getattr(exp, "wall_time_s", None))
        except ExecutorUnavailable as exc:
            # Nothing left stuck: the row says why, the client may submit again later.
            store_outcome(self.sessionmaker, run.id, {"status": STATUS_FAILED, "error": exc.message,
                                                      "finished_at": utcnow()})
            headers = {"Retry-After": str(exc.retry_after)} if exc.retry_after else None
            raise ApiError(exc.status_code, exc.message, code="unavailable" if exc.status_code == 503 else None,
                           headers=headers) from None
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
        from backend.params import ParameterSetMissing, current_parameter_set

        unknown = [name[:64] for name in sent if name not in lab.parameters.model_fields]
        if unknown:  # depends on the lab only; the first few named (a 422 stays small however many came)
            valid = ", ".join(lab.parameters.model_fields)
            raise ApiError(422, f"unknown parameter(s) {', '.join(map(repr, unknown[:5]))}; valid: {valid}",
                           fields=[{"field": f"parameters.{n}", "message": "unknown parameter"} for n in unknown[:10]])
        row = current_parameter_set(db, assignment.id, student.id)
        if row is None:  # drawn by the caller, without a slot, once for concurrent requests (params.draw_once)
            raise ParameterSetMissing(assignment.id, student.id)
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

    # -- waiting and progress (what only the executor knows) --------------------------------------

    async def wait_outcome_async(self, run_id: int, timeout: float) -> dict[str, Any] | None:
        """The stored outcome (the values written to the Run row) if the run finishes within
        ``timeout`` s and the executor has it; else None (read the Run row instead). No thread waits."""
        return await self.executor.wait_outcome_async(run_id, timeout)

    def live_progress(self, run_id: int) -> float | None:
        return self.executor.live_progress(run_id)

    def live_status(self, run_id: int) -> str | None:
        return self.executor.live_status(run_id)
