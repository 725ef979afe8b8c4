"""Routes: runs. Thin: validation, caching and execution live in ``backend.runs``."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse, PlainTextResponse
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy import func, select
from sqlalchemy.orm import Session, defer

from backend import admission, params
from backend.db.tables import Assignment, Run, User
from backend.deps import (DB, MAX_ID, CurrentUser, IdPath, SettingsDep, authenticate, course_role, is_staff,
                          require_token)
from backend.errors import ERRORS, ApiError
from backend.results import (DataSelectionError, data_csv, data_json, data_mat, matrix_csv, unpack,
                             visible_parameters)
from labs import registry
from labs.base import Lab

router = APIRouter(tags=["runs"])


# --------------------------------------------------------------------------------------------
# Schemas
# --------------------------------------------------------------------------------------------


class RunCreate(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_extra={
        "examples": [{"lab": "clutch-start", "experiment": "vehicle-start", "parameters": {}, "inputs": {},
                      "assignment": None}]})

    lab: str = Field(description="lab id, see GET /labs")
    experiment: str = Field(description="experiment id of that lab")
    # max_length: a lab has a few dozen parameters; 60,000 unknown keys must not make a huge 422
    parameters: dict[str, Any] = Field(default_factory=dict, max_length=200,
                                       description="parameter values; defaults (or your stored set) for missing ones")
    inputs: dict[str, Any] = Field(default_factory=dict, max_length=200,
                                   description="experiment inputs; defaults for missing ones")
    assignment: int | None = Field(default=None, ge=1, le=MAX_ID,
                                   description="run with your stored parameter set of this assignment")


class MetricOut(BaseModel):
    value: float | bool | str | None
    unit: str = "-"
    label: str = ""
    note: str = ""


class AxisOut(BaseModel):
    name: str
    unit: str


class SeriesInfo(BaseModel):
    name: str
    unit: str
    label: str = ""


class DatasetInfo(BaseModel):
    name: str
    label: str = ""
    x: AxisOut
    meta: dict[str, Any] = {}
    series: list[SeriesInfo]


class MatrixInfo(BaseModel):
    name: str
    rows: list[str]
    cols: list[str]


class TableOut(BaseModel):
    name: str
    columns: list[str]
    units: list[str]
    rows: list[list[Any]]


class RunOut(BaseModel):
    id: int
    lab: str
    experiment: str
    assignment: int | None
    status: Literal["queued", "running", "done", "failed"]
    progress: float
    error: str | None
    inputs: dict[str, Any]
    parameters: dict[str, Any] = Field(description="visible parameters only, for a student's assignment run")
    model_version: str
    cached: bool
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    wall_time_s: float | None
    metrics: dict[str, MetricOut] = {}
    datasets: list[DatasetInfo] = []
    matrices: list[MatrixInfo] = []
    tables: list[TableOut] = []
    messages: list[str] = []


class RunPage(BaseModel):
    items: list[RunOut]
    total: int
    limit: int
    offset: int


class DataAxis(BaseModel):
    name: str
    unit: str
    values: list[float | None]


class DataSeries(BaseModel):
    name: str
    unit: str
    label: str = ""
    values: list[float | None]


class DataDataset(BaseModel):
    name: str
    label: str = ""
    meta: dict[str, Any] = {}
    x: DataAxis
    series: list[DataSeries]


class DataEigen(BaseModel):
    real: float
    imag: float  # >= 0: a complex pair is listed once
    damping: float
    natural_frequency: float  # rad/s
    dominant_states: list[str]  # the states with the largest participation factors


class DataMatrix(BaseModel):
    name: str
    rows: list[str]
    cols: list[str]
    values: list[list[float | None]]
    eigen: list[DataEigen] | None = None  # state matrices (A, A:<system>) only


class RunData(BaseModel):
    datasets: list[DataDataset]
    matrices: list[DataMatrix]


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------


def _lab_or_none(lab_id: str) -> Lab | None:
    return registry().get(lab_id)


def _viewer_is_staff(db: Session, viewer: User, run: Run) -> bool:
    if viewer.role == "admin":
        return True
    if run.assignment_id is None:
        return False
    assignment = db.get(Assignment, run.assignment_id)
    return assignment is not None and is_staff(course_role(db, viewer, assignment.course_id))


def run_out(db: Session, viewer: User, run: Run, live_progress: float | None = None,
            live_status: str | None = None) -> dict[str, Any]:
    """The ``Run`` JSON; a student's assignment run shows visible parameters only.

    ``live_status`` ("running" from the runner's memory) overrides a stored "queued": a run's
    start is written to the database only once it has run for a while (backend.runs)."""
    parameters = dict(run.parameters or {})
    if run.assignment_id is not None and not _viewer_is_staff(db, viewer, run):
        parameters = visible_parameters(_lab_or_none(run.lab_id), parameters)
    summary = run.summary or {}
    status = live_status if live_status and run.status == "queued" else run.status
    progress = run.progress if live_progress is None or status not in ("queued", "running") else live_progress
    return {
        "id": run.id, "lab": run.lab_id, "experiment": run.experiment_id, "assignment": run.assignment_id,
        "status": status, "progress": 1.0 if status == "done" else float(progress or 0.0),
        "error": run.error, "inputs": run.inputs or {}, "parameters": parameters,
        "model_version": run.model_version, "cached": run.cached_from is not None,
        "created_at": run.created_at, "started_at": run.started_at, "finished_at": run.finished_at,
        "wall_time_s": run.wall_time_s,
        "metrics": run.metrics or summary.get("metrics") or {},
        "datasets": summary.get("datasets", []), "matrices": summary.get("matrices", []),
        "tables": summary.get("tables", []), "messages": summary.get("messages", []),
    }


def readable_run(db: Session, user: User, run_id: int) -> Run:
    """The run when the user owns it or is staff of its assignment's course; 404 otherwise.

    Its arrays (``data``) are read only when used: a poll of GET /runs/{id} needs none of them."""
    run = db.get(Run, run_id, options=[defer(Run.data)])
    if run is None or (run.user_id != user.id and not _viewer_is_staff(db, user, run)):
        raise ApiError(404, f"no run {run_id} of yours")
    return run


# --------------------------------------------------------------------------------------------
# Routes
# --------------------------------------------------------------------------------------------


@router.post("/runs", response_model=RunOut, status_code=202,
             responses={201: {"model": RunOut, "description": "Finished within ?wait seconds (or from the cache)"},
                        202: {"model": RunOut, "description": "Accepted: queued or running; poll GET /runs/{id}"},
                        **ERRORS})
async def create_run(body: RunCreate, request: Request, response: Response,
                     wait: float = Query(0, ge=0, le=60, description="seconds to wait for the result"),
                     _signed_in: Annotated[None, Depends(require_token)] = None) -> dict:
    """Validate and start a run. With ``?wait=S`` the answer waits up to S s for the result.

    In a student's assignment run, an experiment's estimate inputs (``Experiment.estimates``, e.g.
    brake-design's ``mass_laden_estimate``) stand in for hidden parameters and are required: a missing
    one is a 422 naming ``inputs.<name>`` and what to measure. Elsewhere an omitted one means the
    parameter's own value."""
    runner = request.app.state.runner
    sessionmaker = request.app.state.sessionmaker

    # Every run passes here: its database work (sign-in, validation against the stored parameter set,
    # the cache, the new row) is done in one thread hop and one session, committed before the answer.
    # The DB / CurrentUser dependencies would take four hops (session in, login, route, session out),
    # each about 0.15 ms of CPU: as much as the rest of the request's own work.
    def start() -> tuple[int, dict]:
        with sessionmaker() as db:
            user = authenticate(request, db).user
            run = runner.submit(db, user, body.lab, body.experiment, body.parameters, body.inputs, body.assignment)
            out = run_out(db, user, run)
            db.commit()  # no connection is held while the run is waited for
        return run.id, out

    try:
        run_id, out = await run_in_threadpool(start)
    except params.ParameterSetMissing as missing:
        await first_parameter_set(request, missing)
        run_id, out = await run_in_threadpool(start)
    if out["status"] not in ("done", "failed") and wait > 0:
        # Waiting needs neither a thread nor a connection: the admission slot goes back meanwhile.
        admission.release_slot(request.state)
        outcome = await runner.wait_outcome_async(run_id, wait)
        if outcome is not None:
            out = with_outcome(out, outcome)  # what was just stored, without reading it back
        else:  # still running after ?wait (or its outcome could not be stored): the database says
            try:
                await admission.reacquire_slot(request.state)
            except admission.Overloaded:
                out["status"] = runner.live_status(run_id) or out["status"]
            else:
                def reload() -> dict:
                    with sessionmaker() as db:
                        run = db.get(Run, run_id, options=[defer(Run.data)])
                        return run_out(db, request.state.login.user, run, runner.live_progress(run_id),
                                       runner.live_status(run_id))

                out = await run_in_threadpool(reload)
    response.status_code = 201 if out["status"] in ("done", "failed") else 202
    return out


async def first_parameter_set(request: Request, missing: params.ParameterSetMissing) -> None:
    """Draw and store a student's set on their first run of an assignment: the draw shared with their other
    requests (params.draw_once) and waited for without an admission slot, as the assignment routes do."""
    runner, sessionmaker = request.app.state.runner, request.app.state.sessionmaker

    def read() -> Assignment:
        with sessionmaker() as db:
            return db.get(Assignment, missing.assignment_id)

    assignment = await run_in_threadpool(read)
    lab = registry()[assignment.lab_id]
    drawn = await admission.without_slot(request.state, params.draw_once(lab, runner.secret, assignment,
                                                                         missing.student_id))

    def store() -> None:
        with sessionmaker() as db:
            params.get_or_create_parameter_set(db, runner.secret, assignment,
                                               missing.student_id, drawn=drawn)
            db.commit()

    await run_in_threadpool(store)


def with_outcome(out: dict[str, Any], outcome: dict[str, Any]) -> dict[str, Any]:
    """The Run JSON ``out`` updated with a finished run's stored values (see RunService._finish)."""
    summary = outcome.get("summary") or {}
    status = outcome["status"]
    return {**out, "status": status, "progress": 1.0 if status == "done" else out["progress"],
            "error": outcome.get("error"), "started_at": outcome.get("started_at"),
            "finished_at": outcome.get("finished_at"), "wall_time_s": outcome.get("wall_time_s"),
            "metrics": outcome.get("metrics") or summary.get("metrics") or {},
            "datasets": summary.get("datasets", []), "matrices": summary.get("matrices", []),
            "tables": summary.get("tables", []), "messages": summary.get("messages", [])}


@router.get("/runs", response_model=RunPage, responses={**ERRORS})
def list_runs(db: DB, user: CurrentUser, settings: SettingsDep, request: Request,
              assignment: int | None = Query(None, ge=-MAX_ID, le=MAX_ID, description="only runs of this assignment"),
              lab: str | None = Query(None, description="only runs of this lab"),
              experiment: str | None = Query(None, description="only runs of this experiment"),
              status: Literal["queued", "running", "done", "failed"] | None = Query(None),
              limit: int = Query(50, ge=1), offset: int = Query(0, ge=0, le=MAX_ID)) -> dict:
    """My runs, newest first."""
    limit = min(limit, settings.page_size_max)
    where = [Run.user_id == user.id]
    if assignment is not None:
        where.append(Run.assignment_id == assignment)
    if lab is not None:
        where.append(Run.lab_id == lab)
    if experiment is not None:
        where.append(Run.experiment_id == experiment)
    if status is not None:
        where.append(Run.status == status)
    total = db.scalar(select(func.count()).select_from(Run).where(*where)) or 0
    rows = db.scalars(select(Run).where(*where).order_by(Run.id.desc()).limit(limit).offset(offset)).all()
    runner = request.app.state.runner
    return {"items": [run_out(db, user, r, runner.live_progress(r.id)) for r in rows], "total": total,
            "limit": limit, "offset": offset}


@router.get("/runs/{run_id}", response_model=RunOut, responses={**ERRORS})
def get_run(run_id: IdPath, db: DB, user: CurrentUser, request: Request) -> dict:
    """One run: status, progress 0..1, metrics, dataset and signal names with units, error."""
    run = readable_run(db, user, run_id)
    runner = request.app.state.runner
    return run_out(db, user, run, runner.live_progress(run.id), runner.live_status(run.id))


def stored_arrays(db: Session, run: Run) -> bytes | None:
    """The packed arrays of a finished run: its own, or (a cache hit stores none) its source run's."""
    if run.data is not None or run.cached_from is None:
        return run.data
    return db.scalar(select(Run.data).where(Run.id == run.cached_from))


@router.get("/runs/{run_id}/data", response_model=RunData,
            responses={200: {"content": {"text/csv": {"schema": {"type": "string"}},
                                         "application/x-matlab-data": {"schema": {"type": "string", "format": "binary"}}},
                             "description": "RunData JSON, CSV with ?format=csv, MATLAB v4 with ?format=mat"},
                       **ERRORS})
def get_run_data(run_id: IdPath, db: DB, user: CurrentUser,
                 format: Literal["json", "csv", "mat"] = Query(
                     "json", description="json (every dataset), csv (one) or mat (the matrices: a state space as "
                                         "Dymola's dslin.mat, MATLAB v4)"),
                 dataset: str | None = Query(None, description="csv: dataset name or 0-based index (default: first)"),
                 signals: str | None = Query(None, description="comma-separated series names to pick"),
                 max_points: int | None = Query(None, ge=2, le=10_000_000,
                                                description="json: at most this many samples per dataset (every "
                                                            "k-th sample: a view for drawing a long run)"),
                 system: str | None = Query(None, max_length=200,
                                            description="mat: which state space when a run has several (the name "
                                                        "after ':' in A:<name>); required then: a 422 lists them"),
                 matrix: str | None = Query(None, max_length=200,
                                            description="csv: one matrix by name (e.g. A) instead of a dataset")) -> Response:
    """The arrays of a finished run. Non-finite numbers are null in JSON and empty cells in CSV."""
    run = readable_run(db, user, run_id)
    if run.status != "done" or run.summary is None:
        raise ApiError(409, f"run {run_id} is {run.status}; its data exists once it is done"
                       + (f" (error: {run.error})" if run.error else ""))
    result = unpack(run.summary, stored_arrays(db, run))
    picked = [s for s in (signals or "").split(",") if s.strip()] or None  # empty: every series
    try:
        if format == "mat":
            blob, stem = data_mat(result, system)
            filename = f"{stem}.mat" if stem.startswith("dslin") else f"run-{run.id}-{run.lab_id}-{run.experiment_id}.mat"
            return Response(blob, media_type="application/x-matlab-data",
                            headers={"Content-Disposition": f'attachment; filename="{filename}"'})
        if format == "csv" and matrix:
            filename = f"run-{run.id}-{run.lab_id}-{''.join(c if c.isalnum() else '_' for c in matrix)}.csv"
            return PlainTextResponse(matrix_csv(result, matrix), media_type="text/csv",
                                     headers={"Content-Disposition": f'attachment; filename="{filename}"'})
        if format == "csv":
            text = data_csv(result, dataset, picked)
            filename = f"run-{run.id}-{run.lab_id}-{run.experiment_id}.csv"
            return PlainTextResponse(text, media_type="text/csv",
                                     headers={"Content-Disposition": f'attachment; filename="{filename}"'})
        return JSONResponse(data_json(result, picked, max_points))
    except DataSelectionError as exc:
        raise ApiError(422, exc.message, fields=[{"field": exc.field, "message": exc.message}]) from None
