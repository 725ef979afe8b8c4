"""Routes: the teacher's class analytics of an assignment (JSON and CSV). Logic: backend.analytics.

Course teachers (and admins) only: a student gets 403, someone outside the course 404, as on the
gradebook. The numbers are over the course's students; each answer is named by its student, which
is why no student may call these.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Response
from pydantic import BaseModel

import labs
from backend import analytics
from backend.db.tables import Assignment
from backend.deps import DB, CurrentUser, IdPath, get_assignment_for
from backend.errors import ERRORS, ApiError
from labs.base import Lab, LabError

router = APIRouter(tags=["analytics"])


class AttemptsToSuccess(BaseModel):
    median: float | None
    mean: float | None
    counts: dict[str, int]  # attempt number -> students who first solved the task on it


class Histogram(BaseModel):
    edges: list[float]  # relative error (s - t)/|t|; values beyond the outer edges are counted in the outer bins
    counts: list[int]


class ParameterPoint(BaseModel):
    student: str
    x: float | None
    submitted: Any = None
    reference: Any = None
    correct: bool | None


class FailingCheck(BaseModel):
    check: str
    failed: int
    answered: int


class TaskAnalytics(BaseModel):
    id: str
    kind: str
    unit: str
    prompt: str
    students: int
    attempted: int
    solved: int
    success_rate: float | None
    attempts_to_success: AttemptsToSuccess
    relative_error: Histogram | None = None
    slips: dict[str, int] | None = None
    over_parameters: dict[str, list[ParameterPoint]] | None = None
    failing_checks: list[FailingCheck] | None = None


class ClassAnalytics(BaseModel):
    assignment: int
    lab: str
    students: int
    with_parameter_set: int
    submitting: int
    varied_parameters: list[str]
    slip_labels: dict[str, str]
    hist_edges: list[float]
    tasks: list[TaskAnalytics]


def _lab_of(a: Assignment) -> Lab:
    try:
        return labs.get_lab(a.lab_id)
    except LabError:
        raise ApiError(409, f"this assignment's lab {a.lab_id!r} is not installed on this server") from None


@router.get("/assignments/{assignment_id}/analytics", response_model=ClassAnalytics, responses={**ERRORS})
def class_analytics(assignment_id: IdPath, user: CurrentUser, db: DB) -> ClassAnalytics:
    """Per task: success rate, attempts to success, a histogram of the relative error of the answers
    against each student's own reference with the typical slips counted, failing design checks, and
    each student's last answer over the parameters that differ between students."""
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    return ClassAnalytics(**analytics.class_analytics(db, a, _lab_of(a)))


@router.get("/assignments/{assignment_id}/analytics.csv", response_class=Response, responses={
    **ERRORS, 200: {"content": {"text/csv": {"schema": {"type": "string"}}},
                    "description": "username,task,attempts,first_correct_attempt,correct,last_value,reference,"
                                   "relative_error,slip,<parameter>..."}})
def class_analytics_csv(assignment_id: IdPath, user: CurrentUser, db: DB) -> Response:
    a, _ = get_assignment_for(db, user, assignment_id, "teacher")
    return Response(analytics.analytics_csv(db, a, _lab_of(a)), media_type="text/csv; charset=utf-8",
                    headers={"Content-Disposition": f'attachment; filename="assignment-{a.id}-analytics.csv"'})
