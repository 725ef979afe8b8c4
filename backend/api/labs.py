"""Routes: labs. Everything a lab declares (parameters, experiments, tasks, texts), as JSON."""

from __future__ import annotations

import copy
import dataclasses
from typing import Any, Literal

from fastapi import APIRouter
from pydantic import BaseModel
from pydantic_core import to_jsonable_python

from backend.deps import CurrentUser, SettingsDep
from backend.errors import ERRORS
from labs import get_lab, registry
from labs.base import Lab, Task, parameter_specs

router = APIRouter(tags=["labs"])


class GenRange(BaseModel):
    low: float
    high: float
    step: float


class ParamSpec(BaseModel):
    name: str
    description: str = ""
    unit: str = "-"
    symbol: str | None = None
    type: str | None = None
    enum: list[Any] | None = None
    default: Any = None
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: float | None = None
    exclusive_maximum: float | None = None
    gen: GenRange | None = None
    hidden: bool = False
    teacher_set: bool = False


class SignalOut(BaseModel):
    name: str
    unit: str
    label: str = ""


class PlotOut(BaseModel):
    id: str
    title: str
    dataset: str
    x: str | None = None
    y: list[str]
    y2: list[str] = []
    log_x: bool = False
    log_y: bool = False
    mode: Literal["lines", "markers", "stacked", "bars"] = "lines"
    labels: dict[str, str] = {}


class AnimationOut(BaseModel):
    kind: str
    dataset: str
    signals: dict[str, str]
    options: dict[str, Any] = {}


class ExperimentOut(BaseModel):
    id: str
    title: str
    description: str
    inputs: list[ParamSpec]
    inputs_schema: dict[str, Any]
    signals: list[SignalOut]
    metrics: list[SignalOut]
    plots: list[PlotOut]
    animation: AnimationOut | None
    # this experiment's simulated-time limit on this server (the setting, or the experiment's own
    # max_duration when larger); filled in by GET /labs/{lab}
    max_sim_duration_s: float | None = None


class TaskOut(BaseModel):
    id: str
    prompt: str
    unit: str
    rtol: float
    atol: float
    kind: Literal["numeric", "design", "model"]  # model: the answer is a model document (GET /model-documents/schema)
    design_schema: dict[str, Any] | None
    weight: float
    hint: str = ""


def task_out(t: Task, rtol: float | None = None, atol: float | None = None) -> TaskOut:
    """A task as the API shows it; an assignment passes its own tolerances."""
    return TaskOut(id=t.id, prompt=t.prompt, unit=t.unit, rtol=t.rtol if rtol is None else rtol,
                   atol=t.atol if atol is None else atol, kind=t.kind,
                   design_schema=t.design_inputs.model_json_schema() if t.design_inputs is not None else None,
                   weight=t.weight, hint=t.hint)


class LabSummary(BaseModel):
    id: str
    title: str
    summary: str
    version: str
    experiments: list[str]
    tasks: int


class RunLimits(BaseModel):
    """This server's limits on one run (a sweep counts every value's simulated time together)."""
    max_sim_duration_s: float
    max_sweep_values: int


class LabDetail(BaseModel):
    id: str
    title: str
    summary: str
    version: str
    parameters: list[ParamSpec]
    parameters_schema: dict[str, Any]
    experiments: list[ExperimentOut]
    tasks: list[TaskOut]
    texts: dict[str, str]
    diagram: list[dict[str, str]]
    parts: list[str] = []  # series named after a part keep its colour in every plot
    limits: RunLimits



def lab_summary(lab: Lab) -> dict[str, Any]:
    return {"id": lab.id, "title": lab.title, "summary": lab.summary, "version": lab.version,
            "experiments": [e.id for e in lab.experiments], "tasks": len(lab.tasks)}


def _specs(model, hide_hidden: bool) -> list[dict[str, Any]]:
    specs = to_jsonable_python(parameter_specs(model), fallback=str)
    if hide_hidden:
        for spec in specs:
            if spec["hidden"]:
                spec["default"] = None
                spec["gen"] = None
    return specs


def _schema(model, hide_hidden: bool) -> dict[str, Any]:
    schema = copy.deepcopy(model.model_json_schema())
    if hide_hidden:
        for prop in schema.get("properties", {}).values():
            if prop.get("hidden"):
                prop.pop("default", None)
                prop.pop("gen", None)
                prop.pop("examples", None)
    return schema


def lab_detail(lab: Lab, hide_hidden: bool) -> dict[str, Any]:
    """The ``LabDetail`` JSON; ``hide_hidden`` drops default and gen of hidden parameters (students)."""
    experiments = []
    for e in lab.experiments:
        experiments.append({
            "id": e.id, "title": e.title, "description": e.description,
            "inputs": _specs(e.inputs, False), "inputs_schema": e.inputs.model_json_schema(),
            "signals": [dataclasses.asdict(s) for s in e.signals],
            "metrics": [dataclasses.asdict(m) for m in e.metrics],
            "plots": [dataclasses.asdict(p) for p in e.plots],
            "animation": dataclasses.asdict(e.animation) if e.animation else None,
        })
    tasks = [task_out(t).model_dump() for t in lab.tasks]
    return {
        **{k: v for k, v in lab_summary(lab).items() if k not in ("experiments", "tasks")},
        "parameters": _specs(lab.parameters, hide_hidden),
        "parameters_schema": _schema(lab.parameters, hide_hidden),
        "experiments": to_jsonable_python(experiments, fallback=str),
        "tasks": tasks,
        # a lab text's "Teachers" section (notes on sources, grading) is for staff only
        "texts": {k: v for k, v in lab.texts().items() if not (hide_hidden and k == "teachers")},
        "diagram": [dict(d) for d in lab.diagram],
        "parts": list(lab.parts),
    }


@router.get("/labs", response_model=list[LabSummary], responses={**ERRORS})
def list_labs(user: CurrentUser) -> list[dict[str, Any]]:
    """Every lab on this server."""
    return [lab_summary(lab) for lab in registry().values()]


@router.get("/labs/{lab_id}", response_model=LabDetail, responses={**ERRORS})
def get_lab_detail(lab_id: str, user: CurrentUser, settings: SettingsDep) -> dict[str, Any]:
    """Parameters (with units, bounds, generation ranges), experiments, tasks, texts, diagram and the
    server's run limits (so a form can say them before a run is refused).

    Students never get the default or the generation range of a hidden parameter.
    """
    lab = get_lab(lab_id)
    limits = {"max_sim_duration_s": settings.max_sim_duration_s, "max_sweep_values": settings.max_sweep_values}
    detail = lab_detail(lab, hide_hidden=user.role == "student")
    for out, exp in zip(detail["experiments"], lab.experiments):
        out["max_sim_duration_s"] = max(settings.max_sim_duration_s, getattr(exp, "max_duration", None) or 0.0)
    return {**detail, "limits": limits}
