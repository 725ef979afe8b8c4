"""Routes: model documents (schema, palette, validation, Modelica) and saved models of an assignment.

Thin: the document logic is in :mod:`models.rotational.document` (and ``modelica``), storage and the
parameter values in :mod:`backend.model_documents`. Authorisation as for every assignment route: a
course member may read; someone outside the course gets 404; a student on a teacher route 403. A student
reads and writes only their own model (and may read the starting model); teachers of the course read
every student's model and write the starting and reference models.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from fastapi import APIRouter, Response
from pydantic import BaseModel, ConfigDict, Field

from backend import model_documents as store
from backend.db.tables import ModelDocumentRow
from backend.deps import DB, MAX_ID, CurrentUser, IdPath, get_assignment_for, is_staff
from backend.errors import ERRORS, ApiError
from models.rotational import catalog
from models.rotational import document as doc
from models.rotational import modelica

router = APIRouter(tags=["model documents"])


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class DocumentIn(Strict):
    document: dict[str, Any] = Field(description="a model document (schema vdlab.rotational-model, version 1)")


class ValidateIn(DocumentIn):
    assignment: int | None = Field(default=None, ge=1, le=MAX_ID,
                                   description="resolve \"$name\" with your parameter set of this assignment")


class ValidateOut(BaseModel):
    ok: bool
    outputs: list[dict[str, str]]
    parameters_used: list[str]
    points: int = Field(description="samples per output on the output grid")


class JsonSchemaOut(BaseModel):
    """A JSON Schema document (every keyword of it is passed through)."""

    model_config = ConfigDict(extra="allow")
    title: str
    type: str
    properties: dict[str, Any]


class DocumentOut(BaseModel):
    """A model document (see GET /model-documents/schema)."""

    model_config = ConfigDict(populate_by_name=True)
    schema_: str = Field(alias="schema")
    version: int
    name: str
    components: list[dict[str, Any]]
    connections: list[list[str]]
    outputs: list[str]
    experiment: dict[str, float]


class SavedModelOut(BaseModel):
    document: dict[str, Any] | None
    slot: str
    source: str | None = Field(description="saved: this slot's own document; starting: the assignment's starting "
                                           "model (nothing saved yet); null: neither exists")
    updated_at: datetime | None = None
    updated_by: int | None = None


@router.get("/model-documents/schema", response_model=JsonSchemaOut, responses={**ERRORS})
def schema(_user: CurrentUser) -> dict[str, Any]:
    """The JSON Schema of a model document (version 1)."""
    return catalog.json_schema()


@router.get("/model-documents/components", responses={**ERRORS})
def components(_user: CurrentUser) -> list[dict[str, Any]]:
    """The palette: per component type its flanges, parameters (unit, default, range, kind), outputs and
    equations (markdown with KaTeX maths, from the component's docstring)."""
    return catalog.palette()


@router.post("/model-documents/validate", response_model=ValidateOut, responses={**ERRORS})
def validate(body: ValidateIn, user: CurrentUser, db: DB) -> ValidateOut:
    """Check a document with your parameter values: 200 with its outputs, or a 422 whose ``fields`` each
    carry a ``loc`` naming the component, parameter or connection."""
    assignment = get_assignment_for(db, user, body.assignment)[0] if body.assignment is not None else None
    built = store.validate(body.document, store.parameters_for(db, assignment, user))
    return ValidateOut(ok=True, outputs=[{"name": n, "unit": u} for n, u, _ in built.outputs],
                       parameters_used=built.parameters_used, points=built.experiment.points())


class ModelicaIn(ValidateIn):
    pass


class FromModelicaIn(Strict):
    source: str = Field(max_length=modelica.MAX_SOURCE, description="Modelica source written by /model-documents/modelica")


@router.post("/model-documents/modelica", response_class=Response, responses={
    **ERRORS, 200: {"content": {"text/x-modelica": {"schema": {"type": "string"}}},
                    "description": "the model as Modelica source (.mo)"}})
def to_modelica(body: ModelicaIn, user: CurrentUser, db: DB) -> Response:
    """The document as a Modelica model on ``Modelica.Mechanics.Rotational`` (MSL 4.0): components,
    signal blocks, connect equations, the experiment annotation; each ``"$name"`` a parameter with your value."""
    assignment = get_assignment_for(db, user, body.assignment)[0] if body.assignment is not None else None
    values = store.parameters_for(db, assignment, user)
    store.validate(body.document, values)
    text = modelica.to_modelica(body.document, values)
    name = modelica.model_identifier(str(body.document.get("name", "model")))
    return Response(text, media_type="text/x-modelica",
                    headers={"Content-Disposition": f'attachment; filename="{name}.mo"'})


@router.post("/model-documents/from-modelica", response_model=DocumentOut, responses={**ERRORS})
def from_modelica(body: FromModelicaIn, user: CurrentUser, db: DB) -> dict[str, Any]:
    """The document of a Modelica model in the subset /model-documents/modelica writes (a 422 names the
    line or, once read, the component)."""
    try:
        document = modelica.from_modelica(body.source)
    except doc.DocumentInvalid as err:
        raise store.invalid_422(err, ("source",)) from None
    store.validate(document, store.parameters_for(db, None, user))
    return document


def _out(row: ModelDocumentRow | None, slot: str, fallback: ModelDocumentRow | None = None) -> SavedModelOut:
    if row is None and fallback is not None:
        return SavedModelOut(document=fallback.document, slot=slot, source="starting")
    if row is None:
        return SavedModelOut(document=None, slot=slot, source=None)
    return SavedModelOut(document=row.document, slot=slot, source="saved", updated_at=row.updated_at,
                         updated_by=row.updated_by)


@router.get("/assignments/{assignment_id}/model", response_model=SavedModelOut, responses={**ERRORS})
def my_model(assignment_id: IdPath, user: CurrentUser, db: DB) -> SavedModelOut:
    """My saved model of this assignment; before I save one, the assignment's starting model (if any)."""
    a, _role = get_assignment_for(db, user, assignment_id)
    slot = store.student_slot(user.id)
    return _out(store.saved(db, a.id, slot), slot, store.saved(db, a.id, "starting"))


@router.put("/assignments/{assignment_id}/model", response_model=SavedModelOut, responses={**ERRORS})
def put_my_model(assignment_id: IdPath, body: DocumentIn, user: CurrentUser, db: DB) -> SavedModelOut:
    """Save my model (validated with my parameters; a 422 names the place and stores nothing)."""
    a, _role = get_assignment_for(db, user, assignment_id)
    slot = store.student_slot(user.id)
    return _out(store.save(db, a, slot, body.document, user, student_id=user.id), slot)


@router.get("/assignments/{assignment_id}/models/{user_id}", response_model=SavedModelOut, responses={**ERRORS})
def student_model(assignment_id: IdPath, user_id: IdPath, user: CurrentUser, db: DB) -> SavedModelOut:
    """A student's saved model, read-only (teachers of the course)."""
    a, _role = get_assignment_for(db, user, assignment_id, "teacher")
    slot = store.student_slot(user_id)
    return _out(store.saved(db, a.id, slot), slot)


def _teacher_slot_get(assignment_id: int, slot: str, user, db) -> SavedModelOut:
    a, role = get_assignment_for(db, user, assignment_id)
    if slot == "reference" and not is_staff(role):
        raise ApiError(403, f"this needs the course role teacher; you are {role} here")
    return _out(store.saved(db, a.id, slot), slot)


def _teacher_slot_put(assignment_id: int, slot: str, body: DocumentIn, user, db) -> SavedModelOut:
    a, _role = get_assignment_for(db, user, assignment_id, "teacher")
    return _out(store.save(db, a, slot, body.document, user), slot)


@router.get("/assignments/{assignment_id}/starting-model", response_model=SavedModelOut, responses={**ERRORS})
def starting_model(assignment_id: IdPath, user: CurrentUser, db: DB) -> SavedModelOut:
    """The model students of this assignment start from (every course member may read it)."""
    return _teacher_slot_get(assignment_id, "starting", user, db)


@router.put("/assignments/{assignment_id}/starting-model", response_model=SavedModelOut, responses={**ERRORS})
def put_starting_model(assignment_id: IdPath, body: DocumentIn, user: CurrentUser, db: DB) -> SavedModelOut:
    """Set the starting model (teachers of the course)."""
    return _teacher_slot_put(assignment_id, "starting", body, user, db)


@router.get("/assignments/{assignment_id}/reference-model", response_model=SavedModelOut, responses={**ERRORS})
def reference_model(assignment_id: IdPath, user: CurrentUser, db: DB) -> SavedModelOut:
    """The reference model model answers are graded against (teachers of the course)."""
    return _teacher_slot_get(assignment_id, "reference", user, db)


@router.put("/assignments/{assignment_id}/reference-model", response_model=SavedModelOut, responses={**ERRORS})
def put_reference_model(assignment_id: IdPath, body: DocumentIn, user: CurrentUser, db: DB) -> SavedModelOut:
    """Set the reference model (teachers of the course)."""
    return _teacher_slot_put(assignment_id, "reference", body, user, db)
