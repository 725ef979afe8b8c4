"""Gradebook and parameter-set exports: the data (JSON-ready dicts) and their CSV files.

CSV is written with the ``csv`` module (RFC 4180 quoting). Text cells that a spreadsheet would
run as a formula (starting with ``=``, ``+``, ``-``, ``@``, tab, CR or LF, or their full-width
forms, as OWASP's CSV-injection advice lists them) get a leading ``'``; numbers are written as they
are (``repr`` precision) so a file parsed back gives the stored values.

Gradebook rules: the assignment's scoring policy (``backend.grading.credited``) decides a
student's ``best_score`` and the per-task columns: each task's best result over all attempts
("best_per_task", the default) or the best single submission ("best_attempt", the latest of equal
scores). Submissions made before a re-roll count too (credit once earned is kept); ``attempts``
counts the attempts on the current parameter set (a re-roll gives fresh attempts). The JSON
gradebook, the CSV and the student's own page use the same function, so they show the same thing.
"""

from __future__ import annotations

import csv
import io
import math
from typing import Any, Iterable, Mapping, Sequence

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.csvfiles import escape_formula
from backend.db.tables import Assignment, ParameterSetRow, Run, Submission, User



def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""  # no inf/nan cell: a spreadsheet reads neither
    if isinstance(value, str):
        return escape_formula(value)
    return value


def write_csv(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\r\n")
    writer.writerow([_cell(h) for h in header])
    for row in rows:
        writer.writerow([_cell(v) for v in row])
    return buf.getvalue()


def user_dict(user: User) -> dict[str, Any]:
    return {"id": user.id, "username": user.username, "name": user.name, "email": user.email, "role": user.role}


# --------------------------------------------------------------------------------------------
# gradebook
# --------------------------------------------------------------------------------------------


def build_gradebook(db: Session, assignment: Assignment, students: Sequence[User], task_ids: Sequence[str]) -> dict[str, Any]:
    """{tasks, scoring, rows: [{student, attempts, best_score, tasks: {task: {correct, score, answer, attempt}}, runs}]}."""
    from backend.grading import DEFAULT_SCORING, credited
    from labs import registry

    lab = registry().get(assignment.lab_id)
    policy = assignment.scoring or DEFAULT_SCORING
    subs: dict[int, list[Submission]] = {}
    for s in db.scalars(select(Submission).where(Submission.assignment_id == assignment.id).order_by(Submission.id)):
        subs.setdefault(s.student_id, []).append(s)
    rolls = dict(db.execute(select(ParameterSetRow.student_id, ParameterSetRow.roll)
                            .where(ParameterSetRow.assignment_id == assignment.id)).all())
    runs = dict(db.execute(select(Run.user_id, func.count(Run.id)).where(Run.assignment_id == assignment.id)
                           .group_by(Run.user_id)).all())
    rows = []
    for student in students:
        mine = subs.get(student.id, [])
        roll = rolls.get(student.id)
        credit = credited(lab, mine, policy)
        rows.append({
            "student": user_dict(student),
            "attempts": sum(1 for s in mine if s.roll == roll),
            "attempts_total": len(mine),
            "best_score": credit["score"],
            "tasks": {t: credit["tasks"].get(t) or {"correct": None, "score": None, "answer": None, "attempt": None}
                      for t in task_ids},
            "runs": int(runs.get(student.id, 0)),
        })
    return {"tasks": list(task_ids), "scoring": policy, "rows": rows}


def gradebook_csv(gradebook: Mapping[str, Any]) -> str:
    """``username,name,email,attempts,best_score,<task>...`` (task cells: the credited score 0..1 of each
    task under the assignment's scoring policy, as in the JSON gradebook)."""
    tasks = list(gradebook["tasks"])
    header = ["username", "name", "email", "attempts", "best_score", *tasks]
    rows = []
    for r in gradebook["rows"]:
        s = r["student"]
        rows.append([s["username"], s["name"], s["email"], r["attempts"], r["best_score"],
                     *[r["tasks"][t]["score"] for t in tasks]])
    return write_csv(header, rows)


# --------------------------------------------------------------------------------------------
# parameter sets
# --------------------------------------------------------------------------------------------


def parameter_set_dict(row: ParameterSetRow, student: User) -> dict[str, Any]:
    """The teacher's view of one set: every value (hidden too) and the reference answers."""
    return {
        "id": row.id, "student": user_dict(student), "roll": row.roll, "seed": row.seed, "source": row.source,
        "values": dict(row.values), "reference_answers": dict(row.reference_answers),
        "model_version": row.model_version, "created_at": row.created_at, "updated_at": row.updated_at,
    }


def parameter_sets_csv(param_names: Sequence[str], task_ids: Sequence[str], sets: Sequence[Mapping[str, Any]],
                       include_seed: bool = True) -> str:
    """``username,roll[,seed],<param>...,answer:<task>...``; a missing reference answer is an empty cell
    (a design answer is its JSON). The file can be edited and imported again: the import ignores
    roll, seed and answer columns."""
    import json

    header = ["username", "roll", *(["seed"] if include_seed else []), *param_names, *[f"answer:{t}" for t in task_ids]]
    rows = []
    for s in sets:
        refs = s["reference_answers"]
        answers = [json.dumps(refs[t]) if isinstance(refs.get(t), (dict, list)) else refs.get(t) for t in task_ids]
        rows.append([s["student"]["username"], s["roll"], *([s["seed"]] if include_seed else []),
                     *[s["values"].get(p) for p in param_names], *answers])
    return write_csv(header, rows)
