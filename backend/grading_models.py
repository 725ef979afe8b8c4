"""Grading of model answers (task kind "model"): the hooks :mod:`backend.grading` calls.

The work is the lab's (:class:`labs.model_answers.ModelTask`: simulate the student's document with
the student's parameters, compare its outputs with the reference model's); here are the answer's
parsing into the submission's shape (a 422 naming ``answers.<task>.<place in the document>``), the
result entry of a graded task, and the assignment's reference model, which replaces the lab's own
reference when the teacher set one.
"""

from __future__ import annotations

import json
from typing import Any, Mapping

from sqlalchemy.orm import Session

from labs.base import Lab, Task
from models.rotational.document import DocumentInvalid


def parse(task: Task, raw: Any, fields: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The model document of a model answer, or None with its problems appended to ``fields``."""
    if isinstance(raw, str):
        try:
            raw = json.loads(raw)
        except ValueError:
            raw = None
    if not isinstance(raw, Mapping):
        fields.append({"field": f"answers.{task.id}", "message": "a model answer is a model document (a JSON object)"})
        return None
    try:
        return task.model.parse(dict(raw))
    except DocumentInvalid as err:
        fields.extend(e.as_dict(("answers", task.id)) for e in err.errors)
        return None


def grade(task: Task, params: Any, document: dict[str, Any], base: dict[str, Any],
          reference_document: dict[str, Any] | None) -> dict[str, Any]:
    """The result entry of a model task (the shape of a design task's: checks with one detail line each)."""
    g = task.model.grade(params, document, reference_document)
    score = min(1.0, max(0.0, float(g.score)))
    correct = score >= 1.0 - 1e-9
    outputs = [c for c in g.checks if c["weight"] > 0]
    wrong = [c["detail"] for c in g.checks if not c["passed"]]
    feedback = "correct: your model does what the reference model does" if correct else (
        f"{sum(1 for c in outputs if c['passed'])} of {len(outputs)} outputs as the reference model's: "
        + "; ".join(wrong[:4]))
    return {**base, "value": None, "correct": correct, "score": score, "feedback": feedback,
            "checks": list(g.checks)}


def reference_models(db: Session, assignment_id: int, lab: Lab) -> dict[str, dict[str, Any]]:
    """{model task: the assignment's reference model} when the teacher saved one (else each task's own)."""
    if not any(t.kind == "model" for t in lab.tasks):
        return {}
    from backend.model_documents import saved  # the storage module imports labs only, not grading

    row = saved(db, assignment_id, "reference")
    if row is None:
        return {}
    return {t.id: dict(row.document) for t in lab.tasks if t.kind == "model"}
