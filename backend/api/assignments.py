"""Routes: assignments, per-student parameter sets, submissions, gradebook, audit.

Thin: the logic is in :mod:`backend.params` (parameter sets), :mod:`backend.grading` (answers)
and :mod:`backend.exports` (gradebook and CSV). Authorisation: a course member may read an
assignment; teacher routes need the course role teacher (admin always); someone outside the
course gets 404, a student on a teacher route 403. Students never see hidden parameters or
reference answers, and never anything of another student (404).

Attempts and scores: ``attempts_used`` counts the submissions on the student's current parameter
set (a teacher's re-roll gives fresh attempts); ``best_score`` follows the assignment's scoring
policy over all the student's submissions (``grading.credited``: each task's best result, or the
best single attempt; credit earned before a re-roll is kept).
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field, field_validator
from sqlalchemy import func, select
from sqlalchemy.orm import Session

import labs
from backend import accounts, admission, exports, grading, grading_models, params
from backend.db.tables import Assignment, AuditEntry, Membership, ParameterSetRow, Submission, User
from backend.deps import DB, MAX_ID, CurrentUser, IdPath, get_assignment_for, get_course_for, is_staff
from backend.api.labs import TaskOut, task_out
from backend.api.uploads import CsvUpload, csv_request_body
from backend.lti import services as lti_services
from backend.lti import identity as lti_identity
from backend.lti.identity import OBSERVER
from backend.errors import ERRORS, ApiError
from labs.base import Lab, LabError

router = APIRouter(tags=["assignments"])

# --------------------------------------------------------------------------------------------
# models
# --------------------------------------------------------------------------------------------


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


MAX_KEYS = 200  # answers, tolerances, overrides, values: a lab has far fewer tasks and parameters
FeedbackPolicy = Literal["correct", "direction", "distance"]  # grading.FEEDBACK_POLICIES
ScoringPolicy = Literal["best_attempt", "best_per_task"]  # grading.SCORING_POLICIES
FEEDBACK_DOC = ("what a wrong numeric answer's feedback says: correct (correct or not), direction (and too high / "
                "too low; default), distance (and how far off in %: gives the answer to better than the tolerance)")
SCORING_DOC = ("how attempts make the score: best_per_task (each task's best result over all attempts; default) "
               "or best_attempt (the best single submission)")


class Tolerance(Strict):
    rtol: float | None = Field(default=None, ge=0, le=1, allow_inf_nan=False)
    atol: float | None = Field(default=None, ge=0, allow_inf_nan=False)


def _plain(v: str, what: str, multiline: bool = False) -> str:
    """NUL, control and bidirectional-override characters are refused (422 naming the field)."""
    if problem := accounts.text_problem(v, what, multiline):
        raise ValueError(problem)
    return v


def _utc(v: datetime | None) -> datetime | None:
    """Times without a zone are taken as UTC (the API's convention)."""
    if v is None:
        return None
    return v.replace(tzinfo=timezone.utc) if v.tzinfo is None else v.astimezone(timezone.utc)


class AssignmentCreate(Strict):
    lab: str = Field(min_length=1, max_length=64)
    title: str = Field(min_length=1, max_length=200)
    description: str = Field(default="", max_length=20_000)
    due_at: datetime | None = None
    max_attempts: int | None = Field(default=None, ge=1, le=1000)
    feedback: FeedbackPolicy = Field(default=grading.DEFAULT_FEEDBACK, description=FEEDBACK_DOC)
    scoring: ScoringPolicy = Field(default=grading.DEFAULT_SCORING, description=SCORING_DOC)
    tolerances: dict[str, Tolerance] = Field(default_factory=dict, max_length=MAX_KEYS)
    parameter_overrides: dict[str, Any] = Field(default_factory=dict, max_length=MAX_KEYS,
                                                description="param -> fixed value, or {low, high, step}")

    @field_validator("title")
    @classmethod
    def _title(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("the title must not be blank")
        return _plain(v, "the title").strip()

    @field_validator("description")
    @classmethod
    def _description(cls, v: str) -> str:
        return _plain(v, "the description", multiline=True)

    @field_validator("due_at")
    @classmethod
    def _due(cls, v: datetime | None) -> datetime | None:
        return _utc(v)


class AssignmentPatch(Strict):
    lab: str | None = Field(default=None, min_length=1, max_length=64)
    title: str | None = Field(default=None, min_length=1, max_length=200)
    description: str | None = Field(default=None, max_length=20_000)
    due_at: datetime | None = None
    max_attempts: int | None = Field(default=None, ge=1, le=1000)
    feedback: FeedbackPolicy | None = Field(default=None, description=FEEDBACK_DOC)
    scoring: ScoringPolicy | None = Field(default=None, description=SCORING_DOC)
    tolerances: dict[str, Tolerance] | None = Field(default=None, max_length=MAX_KEYS)
    parameter_overrides: dict[str, Any] | None = Field(default=None, max_length=MAX_KEYS)

    @field_validator("title")
    @classmethod
    def _title(cls, v: str | None) -> str | None:
        return None if v is None else _plain(v, "the title")

    @field_validator("description")
    @classmethod
    def _description(cls, v: str | None) -> str | None:
        return None if v is None else _plain(v, "the description", multiline=True)

    @field_validator("due_at")
    @classmethod
    def _due(cls, v: datetime | None) -> datetime | None:
        return _utc(v)


class AssignmentOut(BaseModel):
    id: int
    course_id: int
    lab: str
    title: str
    description: str
    due_at: datetime | None
    max_attempts: int | None
    feedback: FeedbackPolicy = grading.DEFAULT_FEEDBACK
    scoring: ScoringPolicy = grading.DEFAULT_SCORING
    tolerances: dict[str, dict[str, float | None]]
    parameter_overrides: dict[str, Any]
    created_at: datetime
    # for students only (in lists and /me): their own progress
    my_best_score: float | None = None
    attempts_used: int | None = None
    my_role: Literal["admin", "teacher", "student", "observer"] | None = Field(
        None, description="my role in the assignment's course (one assignment and /me; 'observer': an LMS Mentor, "
                          "read-only, sees their mentees' progress at /assignments/{id}/mentees)")


class AssignmentPage(BaseModel):
    items: list[AssignmentOut]
    total: int
    limit: int
    offset: int



class TaskResult(BaseModel):
    correct: bool
    score: float
    submitted: Any = None
    value: Any = None
    unit: str
    feedback: str
    hints: list[str] = []
    tolerance: dict[str, float]
    checks: list[dict[str, Any]] | None = None


class SubmissionOut(BaseModel):
    id: int
    attempt: int
    created_at: datetime
    score: float
    attempts_left: int | None
    best_score: float | None
    results: dict[str, TaskResult]
    roll: int = 0
    current: bool = True  # graded against the student's current parameter set (False after a re-roll)
    student: dict[str, Any] | None = None  # teacher views only


class SubmissionPage(BaseModel):
    items: list[SubmissionOut]
    total: int
    limit: int
    offset: int


class MyAssignment(BaseModel):
    assignment: AssignmentOut
    parameters: list[dict[str, Any]]  # ParamSpec + value, visible parameters only
    tasks: list[TaskOut]
    attempts_used: int
    attempts_left: int | None
    best_score: float | None
    submissions: list[SubmissionOut]
    # per task what counts under the assignment's scoring policy (as the gradebook shows it):
    # {task: {correct, score, answer, attempt}}
    credited: dict[str, dict[str, Any]] = {}


class SubmissionCreate(Strict):
    answers: dict[str, Any] = Field(description='task id -> "12,5 kN" | 12.5 | {design object}', max_length=MAX_KEYS)


class GenerateOut(BaseModel):
    created: int
    existing: int


class ParameterSetOut(BaseModel):
    id: int
    student: dict[str, Any]
    roll: int
    seed: str
    source: str
    values: dict[str, Any]
    reference_answers: dict[str, Any]
    model_version: str
    created_at: datetime
    updated_at: datetime


class ParameterSetPage(BaseModel):
    items: list[ParameterSetOut]
    total: int
    limit: int
    offset: int
    students_without_set: int


class ManualValues(Strict):
    values: dict[str, Any] = Field(max_length=MAX_KEYS)


class ImportError_(BaseModel):
    line: int
    message: str


class ImportOut(BaseModel):
    updated: list[str]
    errors: list[ImportError_]


class RerollIn(Strict):
    student_id: int | None = Field(default=None, ge=1, le=MAX_ID)


class RerollOut(BaseModel):
    rerolled: int
    items: list[ParameterSetOut]


class GradebookRow(BaseModel):
    student: dict[str, Any]
    attempts: int
    attempts_total: int
    best_score: float | None
    tasks: dict[str, dict[str, Any]]
    runs: int


class GradebookOut(BaseModel):
    tasks: list[str]
    scoring: ScoringPolicy = grading.DEFAULT_SCORING
    rows: list[GradebookRow]


class AuditOut(BaseModel):
    id: int
    at: datetime
    actor: dict[str, Any] | None
    action: str
    assignment_id: int | None
    student_id: int | None
    details: dict[str, Any]


class AuditPage(BaseModel):
    items: list[AuditOut]
    total: int
    limit: int
    offset: int


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def _secret(request: Request) -> str:
    return request.app.state.secret


def _limit(request: Request, limit: int) -> int:
    return max(1, min(limit, request.app.state.settings.page_size_max))


def _lab_or_422(lab_id: str) -> Lab:
    try:
        return labs.get_lab(lab_id)
    except LabError as exc:
        raise ApiError(422, str(exc), fields=[{"field": "lab", "message": str(exc)}]) from None


def _lab_of(assignment: Assignment) -> Lab:
    try:
        return labs.get_lab(assignment.lab_id)
    except LabError:
        raise ApiError(409, f"this assignment's lab {assignment.lab_id!r} is not installed on this server") from None


def _check_tolerances(lab: Lab, tolerances: dict[str, Tolerance]) -> dict[str, dict[str, float]]:
    tasks = {t.id: t for t in lab.tasks}
    fields = []
    clean: dict[str, dict[str, float]] = {}
    for task_id, tol in tolerances.items():
        task = tasks.get(task_id)
        if task is None:
            fields.append({"field": f"tolerances.{task_id}",
                           "message": f"unknown task {task_id!r}; valid: {', '.join(tasks) or '(none)'}"})
        elif task.kind != "numeric":
            fields.append({"field": f"tolerances.{task_id}", "message": "tolerances apply to numeric tasks only"})
        else:
            clean[task_id] = {k: v for k, v in tol.model_dump().items() if v is not None}
    if fields:
        raise ApiError(422, "invalid tolerances: " + "; ".join(f"{f['field']}: {f['message']}" for f in fields),
                       fields=fields)
    return clean


def _assignment_out(lab: Lab | None, a: Assignment, staff: bool, **extra: Any) -> AssignmentOut:
    overrides = dict(a.parameter_overrides or {})
    if not staff:
        # an override of a hidden parameter would give its value away
        hidden = lab.hidden_parameters() if lab else set(overrides)
        overrides = {k: v for k, v in overrides.items() if k not in hidden}
    return AssignmentOut(
        id=a.id, course_id=a.course_id, lab=a.lab_id, title=a.title, description=a.description, due_at=a.due_at,
        max_attempts=a.max_attempts, feedback=a.feedback or grading.DEFAULT_FEEDBACK,
        scoring=a.scoring or grading.DEFAULT_SCORING, tolerances=dict(a.tolerances or {}), parameter_overrides=overrides,
        created_at=a.created_at, **extra,
    )


def _maybe_lab(lab_id: str) -> Lab | None:
    try:
        return labs.get_lab(lab_id)
    except LabError:
        return None


def _tasks_out(lab: Lab, a: Assignment) -> list[TaskOut]:
    out = []
    for t in lab.tasks:
        tol = grading.tolerance_for(t, a.tolerances)
        out.append(task_out(t, tol["rtol"], tol["atol"]))
    return out


def _my_submissions(db: Session, assignment_id: int, student_id: int) -> list[Submission]:
    return list(db.scalars(select(Submission).where(Submission.assignment_id == assignment_id,
                                                    Submission.student_id == student_id).order_by(Submission.id)))


def _progress(a: Assignment, subs: list[Submission], roll: int | None) -> tuple[int, int | None, float | None]:
    used = sum(1 for s in subs if roll is not None and s.roll == roll)
    left = None if a.max_attempts is None else max(0, a.max_attempts - used)
    best = grading.credited(_maybe_lab(a.lab_id), subs, a.scoring or grading.DEFAULT_SCORING)["score"]
    return used, left, best


def _submission_out(s: Submission, current_roll: int | None, attempts_left: int | None, best: float | None,
                    student: User | None = None) -> SubmissionOut:
    return SubmissionOut(
        id=s.id, attempt=s.attempt, created_at=s.created_at, score=s.score, attempts_left=attempts_left,
        best_score=best, results=s.results, roll=s.roll, current=current_roll is not None and s.roll == current_roll,
        student=exports.user_dict(student) if student is not None else None,
    )


def _set_out(row: ParameterSetRow, student: User) -> ParameterSetOut:
    return ParameterSetOut(**exports.parameter_set_dict(row, student))


def _now() -> datetime:
    return datetime.now(timezone.utc)


# --------------------------------------------------------------------------------------------
# assignments
# --------------------------------------------------------------------------------------------


@router.post("/courses/{course_id}/assignments", response_model=AssignmentOut, status_code=201, responses={**ERRORS})
def create_assignment(course_id: IdPath, body: AssignmentCreate, user: CurrentUser, db: DB) -> AssignmentOut:
    """Create an assignment from a lab (course teacher). Overrides and tolerances are checked against the lab."""
    get_course_for(db, user, course_id, "teacher")
    lab = _lab_or_422(body.lab)
    tolerances = _check_tolerances(lab, body.tolerances)
    overrides = params.validate_overrides(lab, body.parameter_overrides)
    a = Assignment(course_id=course_id, lab_id=lab.id, title=body.title, description=body.description,
                   due_at=body.due_at, max_attempts=body.max_attempts, feedback=body.feedback, scoring=body.scoring,
                   tolerances=tolerances,
                   parameter_overrides=overrides)
    db.add(a)
    db.flush()
    return _assignment_out(lab, a, staff=True)


@router.get("/courses/{course_id}/assignments", response_model=AssignmentPage, responses={**ERRORS})
def list_assignments(course_id: IdPath, request: Request, user: CurrentUser, db: DB,
                     limit: int = Query(50, ge=1), offset: int = Query(0, ge=0, le=MAX_ID)) -> AssignmentPage:
    """The course's assignments (members). Students also get their best score and attempts used."""
    get_course_for(db, user, course_id)
    from backend.deps import course_role

    role = course_role(db, user, course_id)
    staff = is_staff(role)
    limit = _limit(request, limit)
    q = select(Assignment).where(Assignment.course_id == course_id)
    total = db.scalar(select(func.count()).select_from(q.subquery())) or 0
    items = []
    for a in db.scalars(q.order_by(Assignment.id).limit(limit).offset(offset)):
        lab = _maybe_lab(a.lab_id)
        if staff:
            items.append(_assignment_out(lab, a, staff=True))
            continue
        subs = _my_submissions(db, a.id, user.id)
        row = params.current_parameter_set(db, a.id, user.id)
        used, _left, best = _progress(a, subs, row.roll if row else None)
        items.append(_assignment_out(lab, a, staff=False, my_best_score=best, attempts_used=used))
    return AssignmentPage(items=items, total=total, limit=limit, offset=offset)


@router.get("/assignments/{assignment_id}", response_model=AssignmentOut, responses={**ERRORS})
def get_assignment(assignment_id: IdPath, user: CurrentUser, db: DB) -> AssignmentOut:
    a, role = get_assignment_for(db, user, assignment_id)
    return _assignment_out(_maybe_lab(a.lab_id), a, staff=is_staff(role), my_role=role)


@router.patch("/assignments/{assignment_id}", response_model=AssignmentOut, responses={**ERRORS})
def patch_assignment(assignment_id: IdPath, body: AssignmentPatch, user: CurrentUser, db: DB) -> AssignmentOut:
    """Change an assignment (course teacher). The lab can change only while no parameter set exists;
    new overrides apply to sets created from now on (re-roll to apply them to existing ones); new
    tolerances apply to submissions from now on (each submission keeps the tolerance it was graded with)."""
    a, _role = get_assignment_for(db, user, assignment_id, "teacher")
    changes = body.model_dump(exclude_unset=True)
    if "title" in changes and (changes["title"] is None or not changes["title"].strip()):
        raise ApiError(422, "the title must not be blank", fields=[{"field": "title", "message": "must not be blank"}])
    lab = _lab_of(a) if changes.get("lab") in (None, a.lab_id) else _lab_or_422(changes["lab"])
    if lab.id != a.lab_id:
        n = db.scalar(select(func.count(ParameterSetRow.id)).where(ParameterSetRow.assignment_id == a.id)) or 0
        if n:
            raise ApiError(409, f"the lab cannot change: {n} parameter set(s) exist; create a new assignment instead")
        a.lab_id = lab.id
    if "tolerances" in changes:
        a.tolerances = _check_tolerances(lab, body.tolerances or {})
    elif lab.id != a.lab_id or "lab" in changes:
        a.tolerances = _check_tolerances(lab, {k: Tolerance(**v) for k, v in (a.tolerances or {}).items()})
    if "parameter_overrides" in changes:
        a.parameter_overrides = params.validate_overrides(lab, body.parameter_overrides or {})
    elif "lab" in changes:
        a.parameter_overrides = params.validate_overrides(lab, a.parameter_overrides or {})
    for key in ("feedback", "scoring"):  # a new policy applies to the gradebook at once, to feedback from now on
        if changes.get(key) is not None:
            setattr(a, key, changes[key])
    for key in ("title", "description", "due_at", "max_attempts"):
        if key in changes:
            value = changes[key]
            if key == "description" and value is None:
                value = ""
            setattr(a, key, value.strip() if key == "title" else value)
    db.add(AuditEntry(actor_id=user.id, action="assignment.update", assignment_id=a.id, student_id=None,
                      details={"changed": sorted(changes)}))
    db.flush()
    return _assignment_out(lab, a, staff=True)


# --------------------------------------------------------------------------------------------
# the student's own view and submissions
# --------------------------------------------------------------------------------------------


@dataclass
class MySet:
    """What the routes of a student's own assignment need: the assignment, the caller's role in its
    course, and the caller's parameter set (made on first access)."""
    assignment: Assignment
    role: str
    row: ParameterSetRow


async def my_parameter_set(assignment_id: IdPath, request: Request, user: CurrentUser, db: DB) -> MySet:
    """Dependency: the assignment and the caller's parameter set, drawn on first access in the reference
    pool (its reference answers may simulate for seconds) with the admission slot given back meanwhile.
    The request's session is committed before that wait: no pooled connection is held through it (a
    waiting request holding one was the deadlock of issue 8)."""
    def find() -> tuple[Assignment, str, Lab, ParameterSetRow | None]:
        a, role = get_assignment_for(db, user, assignment_id)
        lab = _lab_of(a)
        row = params.current_parameter_set(db, a.id, user.id)
        db.commit()
        return a, role, lab, row

    a, role, lab, row = await run_in_threadpool(find)
    if row is None:  # one draw per student and assignment at a time, shared by concurrent first accesses
        drawn = await admission.without_slot(request.state, params.draw_once(lab, _secret(request), a, user.id))

        def store() -> ParameterSetRow:
            stored = params.get_or_create_parameter_set(db, _secret(request), a, user, drawn=drawn)
            db.commit()  # the set is stored now, whatever happens later in this request
            return stored

        row = await run_in_threadpool(store)
    elif params.is_stale(lab, row):  # answers of an older model version: recomputed once, before any grading
        answers = await admission.without_slot(request.state, params.refresh_once(lab, row))

        def refresh() -> ParameterSetRow:
            stored = params.store_refreshed_answers(db, a, row, lab, answers)
            db.commit()
            return stored

        row = await run_in_threadpool(refresh)
    return MySet(a, role, row)


MyParameterSet = Annotated[MySet, Depends(my_parameter_set)]


@router.get("/assignments/{assignment_id}/me", response_model=MyAssignment, responses={**ERRORS})
def my_assignment(assignment_id: IdPath, request: Request, user: CurrentUser, db: DB,
                  mine: MyParameterSet) -> MyAssignment:
    """My parameters (visible ones only), the tasks, my attempts and scores. Creates my parameter set
    on first access; a reload or a second tab gets the same set. Staff get a preview set of their own."""
    a, role, row = mine.assignment, mine.role, mine.row
    lab = _lab_of(a)
    subs = _my_submissions(db, a.id, user.id)
    used, left, best = _progress(a, subs, row.roll)
    return MyAssignment(
        assignment=_assignment_out(lab, a, staff=is_staff(role), my_best_score=best, attempts_used=used, my_role=role),
        parameters=params.visible_specs_with_values(lab, row.values),
        tasks=_tasks_out(lab, a),
        attempts_used=used, attempts_left=left, best_score=best,
        submissions=[_submission_out(s, row.roll, left, best) for s in subs],
        credited=grading.credited(lab, subs, a.scoring or grading.DEFAULT_SCORING)["tasks"],
    )


@router.post("/assignments/{assignment_id}/submissions", response_model=SubmissionOut, status_code=201,
             responses={**ERRORS})
def submit(assignment_id: IdPath, body: SubmissionCreate, request: Request, user: CurrentUser, db: DB,
           mine: MyParameterSet) -> SubmissionOut:
    """Submit answers: graded at once against my stored parameter set.

    A malformed answer or an unknown task is a 422 naming ``answers.<task>`` and uses no attempt.
    After the due date (students) or with no attempts left: 409.
    """
    a, role = mine.assignment, mine.role
    if role == OBSERVER:
        raise ApiError(403, "you observe this course (the LMS gave you the Mentor role): you can see the assignment "
                            "but only students submit answers", code="observer_read_only")
    staff = is_staff(role)
    lab = _lab_of(a)
    if not staff and a.due_at is not None and _now() > a.due_at:
        raise ApiError(409, f"the due date {a.due_at.isoformat()} has passed; submissions are closed", code="past_due")
    if not body.answers:
        raise ApiError(422, "no answers given; send {\"answers\": {\"task_id\": value}}",
                       fields=[{"field": "answers", "message": "give at least one answer"}])
    # One submission of a student at a time on PostgreSQL: the set's row lock is held until this request
    # commits, so a second tab counts after this one's submission is visible (READ COMMITTED would let
    # both count the same number and both pass the limit).
    row = params.lock_parameter_set(db, mine.row)
    subs = _my_submissions(db, a.id, user.id)
    used, left, best = _progress(a, subs, row.roll)
    if left is not None and left <= 0:
        raise ApiError(409, f"no attempts left ({used} of {a.max_attempts} used)", code="no_attempts_left")
    try:
        graded = grading.grade_submission(lab, row.values, row.reference_answers, body.answers, a.tolerances,
                                          a.feedback or grading.DEFAULT_FEEDBACK,
                                          reference_models=grading_models.reference_models(db, a.id, lab))
    except grading.AnswersInvalid as exc:
        db.commit()  # ends the set's row lock; no submission is stored
        raise ApiError(422, f"some answers cannot be read (no attempt used): {exc}", fields=exc.fields) from None
    s = Submission(
        assignment_id=a.id, student_id=user.id, parameter_set_id=row.id, attempt=used + 1, roll=row.roll,
        raw_answers=dict(body.answers), parsed_answers=graded["parsed"], results=graded["results"],
        score=graded["score"],
    )
    db.add(s)
    db.flush()
    # Re-count after the INSERT: on SQLite the INSERT took the database's single write lock (it has no row
    # locks), so a second tab's submission cannot be counted in between; on PostgreSQL the row lock above
    # already made the first count exact and this one agrees with it.
    used_now = db.scalar(select(func.count(Submission.id)).where(
        Submission.assignment_id == a.id, Submission.student_id == user.id, Submission.roll == row.roll)) or 0
    if a.max_attempts is not None and used_now > a.max_attempts:
        db.rollback()
        raise ApiError(409, f"no attempts left ({a.max_attempts} of {a.max_attempts} used)", code="no_attempts_left")
    s.attempt = used_now  # the tolerance used is stored per task in results[task]["tolerance"]
    lti_services.after_graded_submission(request, db, a, user)  # AGS: queues the score for the LMS (if linked)
    best = grading.credited(lab, [*subs, s], a.scoring or grading.DEFAULT_SCORING)["score"]
    left = None if a.max_attempts is None else max(0, a.max_attempts - used_now)
    return _submission_out(s, row.roll, left, best)


@router.get("/assignments/{assignment_id}/submissions", response_model=SubmissionPage, responses={**ERRORS})
def list_submissions(assignment_id: IdPath, request: Request, user: CurrentUser, db: DB,
                     student: int | None = Query(None, ge=-MAX_ID, le=MAX_ID, description="teachers: one student's submissions"),
                     limit: int = Query(50, ge=1), offset: int = Query(0, ge=0, le=MAX_ID)) -> SubmissionPage:
    """Students: their own submissions. Teachers: everyone's, or one student's with ``?student=id``."""
    a, role = get_assignment_for(db, user, assignment_id)
    limit = _limit(request, limit)
    staff = is_staff(role)
    if not staff:
        if student is not None and student != user.id:
            raise ApiError(404, f"no submissions of student {student} that you may see")
        student = user.id
    q = select(Submission).where(Submission.assignment_id == a.id)
    if student is not None:
        q = q.where(Submission.student_id == student)
    total = db.scalar(select(func.count()).select_from(q.subquery())) or 0
    rows = list(db.scalars(q.order_by(Submission.id).limit(limit).offset(offset)))
    sets = {r.student_id: r for r in db.scalars(select(ParameterSetRow).where(ParameterSetRow.assignment_id == a.id))}
    users = {u.id: u for u in db.scalars(select(User).where(User.id.in_({r.student_id for r in rows})))} if rows else {}
    progress: dict[int, tuple] = {}
    items = []
    for s in rows:
        if s.student_id not in progress:
            cur = sets.get(s.student_id)
            progress[s.student_id] = (cur.roll if cur else None,
                                      *_progress(a, _my_submissions(db, a.id, s.student_id), cur.roll if cur else None))
        roll, _used, left, best = progress[s.student_id]
        items.append(_submission_out(s, roll, left, best, users.get(s.student_id) if staff else None))
    return SubmissionPage(items=items, total=total, limit=limit, offset=offset)


# --------------------------------------------------------------------------------------------
# parameter sets (teachers)
# --------------------------------------------------------------------------------------------


@router.post("/assignments/{assignment_id}/parameters/generate", response_model=GenerateOut, responses={**ERRORS})
def generate_parameters(assignment_id: IdPath, request: Request, user: CurrentUser, db: DB) -> GenerateOut:
    """Create the missing parameter set of every student of the course (existing ones are kept)."""
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    _lab_of(a)
    return GenerateOut(**params.generate_all(db, _secret(request), a))


def _all_sets(db: Session, a: Assignment) -> list[tuple[ParameterSetRow, User]]:
    """The sets of the course's students (staff preview sets from /me are left out)."""
    return list(db.execute(
        select(ParameterSetRow, User).join(User, User.id == ParameterSetRow.student_id)
        .join(Membership, (Membership.user_id == User.id) & (Membership.course_id == a.course_id))
        .where(ParameterSetRow.assignment_id == a.id, Membership.role == "student").order_by(User.username)).tuples())


@router.get("/assignments/{assignment_id}/parameters", response_model=ParameterSetPage, responses={**ERRORS})
def list_parameters(assignment_id: IdPath, request: Request, user: CurrentUser, db: DB,
                    limit: int = Query(50, ge=1), offset: int = Query(0, ge=0, le=MAX_ID)) -> ParameterSetPage:
    """Every student's set with all values (hidden ones too) and the reference answers."""
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    limit = _limit(request, limit)
    rows = _all_sets(db, a)
    student_ids = {u.id for u in params.course_students(db, a.course_id)}
    missing = len(student_ids - {r.student_id for r, _u in rows})
    return ParameterSetPage(items=[_set_out(r, u) for r, u in rows[offset:offset + limit]], total=len(rows),
                            limit=limit, offset=offset, students_without_set=missing)


@router.get("/assignments/{assignment_id}/parameters.csv", response_class=Response, responses={
    **ERRORS, 200: {"content": {"text/csv": {"schema": {"type": "string"}}}, "description": "username,roll,seed,<param>...,answer:<task>..."}})
def parameters_csv(assignment_id: IdPath, user: CurrentUser, db: DB,
                   seed: bool = Query(True, description="include the seed column")) -> Response:
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    lab = _lab_of(a)
    sets = [exports.parameter_set_dict(r, u) for r, u in _all_sets(db, a)]
    text = exports.parameter_sets_csv(list(lab.parameters.model_fields), [t.id for t in lab.tasks
                                                                           if t.reference is not None], sets, seed)
    return Response(text, media_type="text/csv; charset=utf-8",
                    headers={"Content-Disposition": f'attachment; filename="assignment-{a.id}-parameters.csv"'})


@router.put("/assignments/{assignment_id}/parameters/{student_id}", response_model=ParameterSetOut,
            responses={**ERRORS})
def put_parameters(assignment_id: IdPath, student_id: IdPath, body: ManualValues, request: Request, user: CurrentUser,
                   db: DB) -> ParameterSetOut:
    """Set some or all of one student's values by hand (validated; reference answers recomputed; audited)."""
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    row = params.set_manually(db, _secret(request), a, student_id, body.values, user)
    return _set_out(row, db.get(User, student_id))


@router.post("/assignments/{assignment_id}/parameters.csv", response_model=ImportOut, responses={**ERRORS},
             openapi_extra=csv_request_body("header `username,<parameter>,...` (the parameters CSV export can be edited "
                                            "and sent back)", "username,vehicle_mass\nanna,1450\n"))
def import_parameters(assignment_id: IdPath, request: Request, user: CurrentUser, db: DB,
                      text: CsvUpload) -> ImportOut:
    """Import ``username,<param>,...`` (text/csv body or multipart ``file``); each line checked on its own,
    good lines applied, bad ones listed; audited. Columns roll, seed and answer:* of the export are ignored."""
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    result = params.import_csv(db, _secret(request), a, text, user)
    return ImportOut(**result)


@router.post("/assignments/{assignment_id}/reroll", response_model=RerollOut, responses={**ERRORS})
def reroll(assignment_id: IdPath, body: RerollIn, request: Request, user: CurrentUser, db: DB) -> RerollOut:
    """New values for one student (``student_id``) or everyone (null): roll + 1, new seed; audited.
    Earlier submissions are kept, marked with the roll they were graded against."""
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    rows = params.reroll(db, _secret(request), a, body.student_id, user)
    users = {u.id: u for u in db.scalars(select(User).where(User.id.in_({r.student_id for r in rows})))} if rows else {}
    return RerollOut(rerolled=len(rows), items=[_set_out(r, users[r.student_id]) for r in rows])


# --------------------------------------------------------------------------------------------
# gradebook and audit (teachers)
# --------------------------------------------------------------------------------------------


def _gradebook(db: Session, a: Assignment) -> dict[str, Any]:
    lab = _maybe_lab(a.lab_id)
    task_ids = [t.id for t in lab.tasks] if lab else []
    return exports.build_gradebook(db, a, params.course_students(db, a.course_id), task_ids)


@router.get("/assignments/{assignment_id}/gradebook", response_model=GradebookOut, responses={**ERRORS})
def gradebook(assignment_id: IdPath, user: CurrentUser, db: DB) -> GradebookOut:
    """Students x tasks: attempts, best score, and per task the result of the best submission."""
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    return GradebookOut(**_gradebook(db, a))


@router.get("/assignments/{assignment_id}/gradebook.csv", response_class=Response, responses={
    **ERRORS, 200: {"content": {"text/csv": {"schema": {"type": "string"}}}, "description": "username,name,email,attempts,best_score,<task>..."}})
def gradebook_csv(assignment_id: IdPath, user: CurrentUser, db: DB) -> Response:
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    return Response(exports.gradebook_csv(_gradebook(db, a)), media_type="text/csv; charset=utf-8",
                    headers={"Content-Disposition": f'attachment; filename="assignment-{a.id}-gradebook.csv"'})


class MenteeProgressOut(BaseModel):
    tasks: list[str]
    scoring: ScoringPolicy = grading.DEFAULT_SCORING
    rows: list[GradebookRow] = Field(description="the gradebook's rows of the caller's mentees; answers left out")
    not_here: int = Field(description="mentees the LMS named who are no student of this course in vdlab (yet): "
                                      "they have not opened vdlab, or are not enrolled here")


@router.get("/assignments/{assignment_id}/mentees", response_model=MenteeProgressOut, responses={**ERRORS})
def mentee_progress(assignment_id: IdPath, user: CurrentUser, db: DB) -> MenteeProgressOut:
    """An observer's (LMS Mentor's) view: the progress of the students the LMS named as theirs at their
    last launch (``role_scope_mentor``): attempts, best score and per task the credited result, as the
    gradebook shows it, without the answers themselves. Nobody else's row; 403 for other roles."""
    a, _ = get_assignment_for(db, user, assignment_id, OBSERVER)
    students, not_here = lti_identity.mentees(db, a.course_id, user.id)
    lab = _maybe_lab(a.lab_id)
    book = exports.build_gradebook(db, a, students, [t.id for t in lab.tasks] if lab else [])
    for row in book["rows"]:
        row["tasks"] = {t: {**cell, "answer": None} for t, cell in row["tasks"].items()}
    return MenteeProgressOut(**book, not_here=not_here)


@router.get("/assignments/{assignment_id}/audit", response_model=AuditPage, responses={**ERRORS})
def audit_log(assignment_id: IdPath, request: Request, user: CurrentUser, db: DB,
              limit: int = Query(50, ge=1), offset: int = Query(0, ge=0, le=MAX_ID)) -> AuditPage:
    """Re-rolls, manual values, imports and assignment changes, newest first."""
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    limit = _limit(request, limit)
    q = select(AuditEntry).where(AuditEntry.assignment_id == a.id)
    total = db.scalar(select(func.count()).select_from(q.subquery())) or 0
    entries = list(db.scalars(q.order_by(AuditEntry.id.desc()).limit(limit).offset(offset)))
    actors = {u.id: u for u in db.scalars(select(User).where(User.id.in_({e.actor_id for e in entries if e.actor_id})))}
    return AuditPage(items=[AuditOut(id=e.id, at=e.at, actor=exports.user_dict(actors[e.actor_id])
                                     if e.actor_id in actors else None, action=e.action,
                                     assignment_id=e.assignment_id, student_id=e.student_id, details=e.details)
                            for e in entries], total=total, limit=limit, offset=offset)

