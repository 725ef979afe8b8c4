"""Model documents in the backend: validation as a 422 naming the place, saved models per assignment.

A document is checked by :func:`models.rotational.document.compile_document` with the caller's own
parameter values (``"$name"`` references), so "valid" means "this student can run it". Saved models:
one per student and assignment (slot ``student:<id>``), and the teacher's ``starting`` and ``reference``
models of the assignment (table ``model_documents``).
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend import params
from backend.db.races import create_or_winner
from backend.db.tables import Assignment, ModelDocumentRow, User, utcnow
from backend.errors import ApiError
from labs import driveline_builder
from models.rotational.document import CompiledDocument, DocumentInvalid, compile_document

TEACHER_SLOTS = ("starting", "reference")


def student_slot(user_id: int) -> str:
    return f"student:{user_id}"


def invalid_422(err: DocumentInvalid, prefix: tuple[str, ...] = ("document",)) -> ApiError:
    fields = [e.as_dict(prefix) for e in err.errors]
    summary = "; ".join(f"{f['field']}: {f['message']}" for f in fields[:3])
    return ApiError(422, f"the model document is not valid: {summary}", fields=fields)


def parameters_for(db: Session, assignment: Assignment | None, user: User) -> dict[str, float]:
    """The values ``"$name"`` resolves to: the caller's parameter set of the assignment, else the defaults."""
    if assignment is None:
        return driveline_builder.document_parameters(None)
    if assignment.lab_id not in driveline_builder.model_labs():
        message = f"assignment {assignment.id} is for lab {assignment.lab_id!r}, which has no model documents"
        raise ApiError(422, message, fields=[{"field": "assignment", "message": message}])
    row = params.current_parameter_set(db, assignment.id, user.id)
    return driveline_builder.document_parameters(None if row is None else dict(row.values))


def validate(document: Any, parameters: dict[str, float]) -> CompiledDocument:
    try:
        return compile_document(document, parameters)
    except DocumentInvalid as err:
        raise invalid_422(err) from None


def saved(db: Session, assignment_id: int, slot: str) -> ModelDocumentRow | None:
    return db.scalar(select(ModelDocumentRow).where(ModelDocumentRow.assignment_id == assignment_id,
                                                    ModelDocumentRow.slot == slot))


def save(db: Session, assignment: Assignment, slot: str, document: dict[str, Any], user: User,
         student_id: int | None = None) -> ModelDocumentRow:
    """Store (or replace) the document of this slot; validated first (a 422 stores nothing)."""
    validate(document, parameters_for(db, assignment, user))
    row = saved(db, assignment.id, slot)
    if row is None:
        def create() -> ModelDocumentRow:
            new = ModelDocumentRow(assignment_id=assignment.id, slot=slot, student_id=student_id, document=document,
                                   updated_by=user.id, updated_at=utcnow())
            db.add(new)
            db.flush()
            return new

        row, created = create_or_winner(db, create, lambda: saved(db, assignment.id, slot))
        if created:
            return row
    row.document, row.updated_by, row.updated_at = document, user.id, utcnow()
    db.flush()
    return row
