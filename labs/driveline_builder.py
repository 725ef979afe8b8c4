"""Lab "driveline-builder": simulate a rotational model the student built (a model document).

The student composes ``Modelica.Mechanics.Rotational`` components in the browser's editor; the document
(see :mod:`models.rotational.document`) comes in as the input ``model`` of the experiment ``simulate``
and runs on the same solver as every prepared driveline. Its ``"$name"`` values are the student's own
clutch-start parameters (and the quantities derived from them, :func:`labs.clutch_start.model_parameters`),
so a clutch-start assignment can run it with each student's parameter set.

The inputs keep the document in its canonical form without the editor's layout, so the run cache
(keyed by the validated inputs) treats two drawings of one model as one model.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from typing import Any

from pydantic import Field, field_validator

from labs.base import (
    TEXTS_DIR,
    Dataset,
    Plot,
    Experiment,
    ExperimentInputs,
    Lab,
    LabError,
    Metric,
    MetricSpec,
    ProgressFn,
    Result,
    Series,
    grid_points,
    no_progress,
)
from labs.clutch_start import ClutchStartParameters, model_parameters
from models.rotational import ModelError
from models.rotational.catalog import SCHEMA_NAME, VERSION
from models.rotational.document import CompiledDocument, DocumentInvalid, canonical, compile_document

LAB_ID = "driveline-builder"
MAX_EVENT_MESSAGES = 50


def baseline_document() -> dict[str, Any]:
    """The paper's baseline: engine J1 driven by M_e, a clutch with constant torque M_K, the vehicle J2."""
    return {
        "schema": SCHEMA_NAME, "version": VERSION, "name": "Vehicle start, baseline",
        "components": [
            {"name": "engine_torque", "type": "ConstantTorque", "parameters": {"tau_constant": "$engine_torque"}},
            {"name": "engine", "type": "Inertia", "parameters": {"J": "$engine_inertia", "w": "$engine_speed_initial"}},
            {"name": "clutch", "type": "Clutch", "parameters": {"fn_max": "$clutch_torque", "mu_pos": 1.0,
                                                                "normal_force": {"signal": "constant", "value": 1.0}}},
            {"name": "vehicle", "type": "Inertia", "parameters": {"J": "$vehicle_inertia"}},
        ],
        "connections": [["engine_torque.flange", "engine.flange_a"], ["engine.flange_b", "clutch.flange_a"],
                        ["clutch.flange_b", "vehicle.flange_a"]],
        "outputs": ["engine.w", "vehicle.w", "clutch.tau", "clutch.w_rel", "clutch.mode", "clutch.energy"],
        "experiment": {"stop_time": 3.0, "tolerance": 1e-5, "interval": 0.001},
    }


DEFAULT_PARAMETERS = model_parameters(ClutchStartParameters())


def document_parameters(values: dict[str, Any] | None) -> dict[str, float]:
    """The ``"$name"`` values of a stored parameter set (None: the lab's defaults)."""
    if not values:
        return dict(DEFAULT_PARAMETERS)
    return model_parameters(ClutchStartParameters.model_validate({**ClutchStartParameters().model_dump(), **values}))


def model_labs() -> tuple[str, ...]:
    """Labs whose assignments hold model documents (their parameter set is this lab's)."""
    return (LAB_ID, *LAB.assignments_of)


def without_layout(document: dict[str, Any]) -> dict[str, Any]:
    """The document as the physics sees it (the canonical form, as a dict)."""
    return json.loads(canonical(document))


class SimulateInputs(ExperimentInputs):
    model: dict[str, Any] = Field(default_factory=baseline_document, json_schema_extra={"unit": "-"},
                                  description="the model document (schema vdlab.rotational-model, version 1)")

    @field_validator("model")
    @classmethod
    def _valid_document(cls, document: dict[str, Any]) -> dict[str, Any]:
        # structure, names, references and the network, checked with the lab's default parameter values
        # (every "$name" must exist; the run compiles it again with the student's own values)
        compile_document(document, DEFAULT_PARAMETERS)
        return without_layout(document)


_COMPILED: OrderedDict[str, CompiledDocument] = OrderedDict()  # canonical document + parameters -> model


def compiled(document: dict[str, Any], parameters: dict[str, float]) -> CompiledDocument:
    """The document with these parameter values as a Model (a small per-process cache: a model's
    generated equations are reused by the next run of the same model)."""
    key = canonical(document) + json.dumps(parameters, sort_keys=True)
    hit = _COMPILED.get(key)
    if hit is not None:
        _COMPILED.move_to_end(key)
        return hit
    built = compile_document(document, parameters)
    _COMPILED[key] = built
    if len(_COMPILED) > 32:
        _COMPILED.popitem(last=False)
    return built


def simulate_document(document: dict[str, Any], parameters: dict[str, float]) -> Result:
    """Simulate a document: one dataset over time with every recorded output, events as messages."""
    try:
        model = compiled(document, parameters)
        res, t, values = model.simulate()
    except DocumentInvalid as err:
        raise LabError(str(err)) from err
    except ModelError as err:  # e.g. chattering contacts: something the student can change
        raise LabError(f"the model could not be simulated: {err}") from err
    units = {name: unit for name, unit, _ in model.outputs}
    series = [Series(name, units[name], v, name) for name, v in values.items()]
    balance = res.energy_balance()
    metrics = {
        "events": Metric(len(res.events), "-", "events (mode changes)"),
        "energy_balance_error": Metric(float(balance["relative_error"]), "-", "energy balance error"),
    }
    messages = [f"$t = {te:.5f}$ s: {what}" for te, what in res.events[:MAX_EVENT_MESSAGES]]
    return Result(metrics=metrics, datasets=[Dataset("time", Series("time", "s", t, "time"), series)],
                  messages=messages)


def run_simulate(p: ClutchStartParameters, i: SimulateInputs, progress: ProgressFn = no_progress) -> Result:
    result = simulate_document(i.model, model_parameters(p))
    progress(1.0)
    return result


def output_points(p: ClutchStartParameters, i: SimulateInputs) -> int:
    """Time and every output on the output grid (event instants add a few samples the worker counts)."""
    e = i.model.get("experiment", {})
    outputs = i.model.get("outputs")
    n_out = len(outputs) if isinstance(outputs, list) else len(compile_document(i.model, DEFAULT_PARAMETERS).outputs)
    return grid_points(float(e.get("stop_time", 2.0)), float(e.get("interval", 1e-3))) * (1 + n_out)


LAB = Lab(
    id=LAB_ID,
    title="Driveline builder: your own rotational model",
    summary="Build a driveline from Modelica rotational components (inertias, clutches, springs, backlash, gears, "
            "sources), run it with your parameters and plot any variable.",
    version="1",
    parameters=ClutchStartParameters,
    experiments=[
        Experiment("simulate", "Simulate the model",
                   "Simulate the model document: every recorded output over time, the events as messages.",
                   SimulateInputs, run_simulate,
                   metrics=[MetricSpec("events", "-", "events (mode changes)"),
                            MetricSpec("energy_balance_error", "-", "energy balance error")],
                   # for the baseline's outputs (what a sandbox run with the defaults records); a series a
                   # model does not record is left out of a plot, and the editor plots any recorded one
                   plots=[Plot("speeds", "Speeds", "time", ["engine.w", "vehicle.w"]),
                          Plot("clutch", "Clutch torque", "time", ["clutch.tau"])],
                   duration=lambda i: float(i.model.get("experiment", {}).get("stop_time", 2.0)),
                   output_points=output_points, output_inputs=("model",)),
    ],
    tasks=[],
    text_file=TEXTS_DIR / "driveline-builder.md",
    assignments_of=("clutch-start",),
)
