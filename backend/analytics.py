"""What a teacher sees about a class: per-task success, typical slips, answers over the parameter ranges.

Everything comes from stored rows: each student's parameter set (values and reference answers) and
their submissions (parsed values, per-task results with the tolerance used). Nothing is simulated
again. Only the course's students count (a teacher's own preview set is left out).

Which submissions count: a submission is compared with the reference of the parameter set it was
graded against. The stored set holds the *current* roll's reference only, so the relative errors and
slips use the submissions on the current roll; success and attempts to success use every submission
(credit earned before a re-roll is kept, as the gradebook keeps it).

The typical slips are the grader's own (:func:`backend.grading.slip_hints`): this module only sorts
the hint it returns into a category, so a slip the class is told about and a slip counted here are
always the same thing.
"""

from __future__ import annotations

import math
import statistics
from typing import Any, Iterable

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend import exports, grading, params
from backend.db.tables import Assignment, ParameterSetRow, Submission, User
from labs.base import Lab

# The grader's hint texts start with these words (backend/grading.py slip_hints); the category is the
# first that matches. tests/api/test_analytics.py makes each slip and checks it lands here, so a
# reworded hint fails a test instead of silently dropping out of the count.
SLIP_CATEGORIES: list[tuple[str, str]] = [
    ("rpm vs rad/s", "rpm_vs_rad_s"),
    ("Hz vs rad/s", "hz_vs_rad_s"),
    ("km/h vs m/s", "kmh_vs_ms"),
    ("degrees vs radians", "deg_vs_rad"),
    ("g vs m/s", "g_vs_ms2"),
    ("% vs fraction", "percent_vs_fraction"),
    ("your answer is a factor of 10^", "power_of_ten"),
    ("check the sign", "sign"),
]
SLIP_LABELS = {
    "sign": "wrong sign", "power_of_ten": "a power of ten", "rpm_vs_rad_s": "rpm vs rad/s",
    "hz_vs_rad_s": "Hz vs rad/s", "kmh_vs_ms": "km/h vs m/s", "deg_vs_rad": "degrees vs radians",
    "g_vs_ms2": "g vs m/s²", "percent_vs_fraction": "% vs fraction", "other": "no typical slip",
}

# Relative error (s - t)/|t| bins: finer near zero where the tolerance lives, then decades; the outer
# bins catch everything beyond +-10 (a unit slip of 1000 lands there).
HIST_EDGES = [-10.0, -1.0, -0.5, -0.2, -0.1, -0.05, -0.02, -0.01, 0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 10.0]


def slip_of(value: float, reference: float, tolerance: dict[str, float], unit: str) -> str | None:
    """The category of the typical slip that explains a wrong answer, or None ("other")."""
    hints = grading.slip_hints(value, reference, float(tolerance.get("rtol", 0.0)),
                               float(tolerance.get("atol", 0.0)), unit)
    for hint in hints:
        for prefix, category in SLIP_CATEGORIES:
            if hint.startswith(prefix):
                # a unit factor with the opposite sign is counted as the unit slip (the larger one)
                return category
    return None


def relative_error(value: float, reference: float) -> float | None:
    if reference == 0 or not (math.isfinite(value) and math.isfinite(reference)):
        return None
    return (value - reference) / abs(reference)


def histogram(errors: Iterable[float]) -> dict[str, Any]:
    """Counts per bin of HIST_EDGES, with everything outside the outer edges in the outer bins."""
    values = np.clip(np.asarray(list(errors), dtype=float), HIST_EDGES[0], HIST_EDGES[-1])
    counts, _ = np.histogram(values, bins=HIST_EDGES)
    return {"edges": HIST_EDGES, "counts": [int(c) for c in counts]}


def varied_parameters(sets: list[ParameterSetRow]) -> list[str]:
    """Numeric parameters whose value differs between the students' sets (the per-student ranges)."""
    if len(sets) < 2:
        return []
    names = []
    for name, first in sets[0].values.items():
        if isinstance(first, bool) or not isinstance(first, (int, float)):
            continue
        values = {s.values.get(name) for s in sets}
        if len(values) > 1 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            names.append(name)
    return names


def _first_correct(subs: list[Submission], task_id: str) -> int | None:
    """Which of the student's answers to the task (1-based; submissions that left it empty are not
    counted) first solved it: "attempts to success" counts tries at this task, not whole submissions."""
    for n, s in enumerate(subs, start=1):
        if (s.results.get(task_id) or {}).get("correct"):
            return n
    return None


def _answered(s: Submission, task_id: str) -> bool:
    r = s.results.get(task_id)
    return r is not None and r.get("feedback") != "not answered"


def _load(db: Session, assignment: Assignment) -> tuple[list[User], dict[int, ParameterSetRow], dict[int, list[Submission]]]:
    """The course's students, their parameter sets and their submissions (oldest first)."""
    students = params.course_students(db, assignment.course_id)
    ids = [u.id for u in students]
    sets = {r.student_id: r for r in db.scalars(select(ParameterSetRow).where(
        ParameterSetRow.assignment_id == assignment.id, ParameterSetRow.student_id.in_(ids)))} if ids else {}
    subs: dict[int, list[Submission]] = {i: [] for i in ids}
    if ids:
        for s in db.scalars(select(Submission).where(Submission.assignment_id == assignment.id,
                                                     Submission.student_id.in_(ids)).order_by(Submission.id)):
            subs[s.student_id].append(s)
    return students, sets, subs


def class_analytics(db: Session, assignment: Assignment, lab: Lab) -> dict[str, Any]:
    """The class view of one assignment (see the module text). JSON-ready."""
    students, sets, subs = _load(db, assignment)
    ids = [u.id for u in students]
    varied = varied_parameters([sets[i] for i in ids if i in sets])
    rows = answer_rows(lab, students, sets, subs)

    tasks_out = []
    for task in lab.tasks:
        mine = [r for r in rows if r["task"] == task.id]
        attempted = [r for r in mine if r["attempts"] > 0]
        solved = [r for r in attempted if r["first_correct_attempt"] is not None]
        to_success = [r["first_correct_attempt"] for r in solved]
        entry: dict[str, Any] = {
            "id": task.id, "kind": task.kind, "unit": task.unit, "prompt": task.prompt,
            "students": len(students), "attempted": len(attempted), "solved": len(solved),
            "success_rate": len(solved) / len(attempted) if attempted else None,
            "attempts_to_success": {
                "median": statistics.median(to_success) if to_success else None,
                "mean": statistics.fmean(to_success) if to_success else None,
                "counts": _counts(to_success),
            },
        }
        if task.kind == "numeric":
            errors, slips = [], {k: 0 for k in SLIP_LABELS}
            for r in mine:
                for a in r["answers"]:
                    if a["relative_error"] is not None:
                        errors.append(a["relative_error"])
                    if a["correct"] is False and a["relative_error"] is not None:
                        slips[a["slip"] or "other"] += 1
            entry["relative_error"] = histogram(errors)
            entry["slips"] = slips
            entry["over_parameters"] = {
                name: [{"student": r["username"], "x": r["parameters"].get(name), "submitted": r["last_value"],
                        "reference": r["reference"], "correct": r["correct"]}
                       for r in mine if r["parameters"]]
                for name in varied}
        else:
            entry["failing_checks"] = _failing_checks(task.id, students, subs)
        tasks_out.append(entry)
    return {"assignment": assignment.id, "lab": lab.id, "students": len(students),
            "with_parameter_set": len(sets), "submitting": sum(1 for i in ids if subs[i]),
            "varied_parameters": varied, "slip_labels": SLIP_LABELS, "hist_edges": HIST_EDGES, "tasks": tasks_out}


def _counts(values: list[int]) -> dict[str, int]:
    out: dict[str, int] = {}
    for v in sorted(values):
        out[str(v)] = out.get(str(v), 0) + 1
    return out


def _failing_checks(task_id: str, students: list[User], subs: dict[int, list[Submission]]) -> list[dict[str, Any]]:
    """Per design check: how many students' latest answer to the task fails it, most failed first."""
    failed: dict[str, int] = {}
    seen: dict[str, int] = {}
    for u in students:
        latest = next((s for s in reversed(subs[u.id]) if _answered(s, task_id)), None)
        if latest is None:
            continue
        for check in latest.results[task_id].get("checks") or []:
            name = str(check.get("name"))
            seen[name] = seen.get(name, 0) + 1
            if not check.get("passed"):
                failed[name] = failed.get(name, 0) + 1
    out = [{"check": n, "failed": failed.get(n, 0), "answered": seen[n]} for n in seen]
    return sorted(out, key=lambda c: (-c["failed"], c["check"]))


def answer_rows(lab: Lab, students: list[User], sets: dict[int, ParameterSetRow],
                subs: dict[int, list[Submission]]) -> list[dict[str, Any]]:
    """One row per student and task: attempts, first correct attempt, last answer, reference, slip."""
    rows = []
    for u in students:
        row_set = sets.get(u.id)
        mine = subs.get(u.id, [])
        reference_answers = row_set.reference_answers if row_set else {}
        for task in lab.tasks:
            answered = [s for s in mine if _answered(s, task.id)]
            reference = _finite_or_none(reference_answers.get(task.id)) if task.kind == "numeric" else None
            answers = []
            for s in answered:
                r = s.results[task.id]
                value = _finite_or_none(r.get("value")) if task.kind == "numeric" else None
                on_current = row_set is not None and s.roll == row_set.roll
                rel = slip = None
                if on_current and _number(value) and _number(reference):
                    rel = relative_error(float(value), float(reference))
                    if not r.get("correct"):
                        slip = slip_of(float(value), float(reference), r.get("tolerance") or {}, task.unit)
                answers.append({"attempt": s.attempt, "value": value, "correct": bool(r.get("correct")),
                                "score": r.get("score"), "relative_error": rel, "slip": slip})
            last = answers[-1] if answers else None
            rows.append({
                "username": u.username, "student_id": u.id, "task": task.id,
                "parameters": dict(row_set.values) if row_set else {},
                "attempts": len(answered), "first_correct_attempt": _first_correct(answered, task.id),
                "correct": last["correct"] if last else None,
                "last_value": last["value"] if last else None, "reference": reference,
                "relative_error": last["relative_error"] if last else None,
                "slip": last["slip"] if last else None, "answers": answers,
            })
    return rows


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite_or_none(v: Any) -> Any:
    """A stored number as the class view shows it: inf and NaN (stored by an older grader that let an
    overflowing unit conversion through) become None, so no JSON or CSV cell is ever non-finite."""
    return None if _number(v) and not math.isfinite(v) else v


def analytics_csv(db: Session, assignment: Assignment, lab: Lab) -> str:
    """One line per student and task, with the student's parameter values: for the teacher's own plots."""
    students, sets, subs = _load(db, assignment)
    param_names = list(lab.parameters.model_fields)
    header = ["username", "task", "attempts", "first_correct_attempt", "correct", "last_value", "reference",
              "relative_error", "slip", *param_names]
    rows = [[r["username"], r["task"], r["attempts"], r["first_correct_attempt"], r["correct"],
             r["last_value"] if _number(r["last_value"]) or r["last_value"] is None else str(r["last_value"]),
             r["reference"] if not isinstance(r["reference"], dict) else "", r["relative_error"], r["slip"] or "",
             *(r["parameters"].get(n) for n in param_names)]
            for r in answer_rows(lab, students, sets, subs)]
    return exports.write_csv(header, rows)
