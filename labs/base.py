"""The lab interface: what every lab declares, and the one result shape every experiment returns.

A lab is a module under ``labs/`` with a module-level ``LAB = Lab(...)``. It declares, in one place:

- its parameters: a pydantic model whose fields are made with :func:`param` (unit, physical bounds,
  the range per-student generation draws from, and whether students may see the value);
- its experiments: each an :class:`Experiment` with a pydantic inputs model, a ``run`` function and
  the signals, metrics, plots and animation it returns;
- its tasks: :class:`Task` objects whose reference answer is computed from the parameter set by the
  same code the student runs;
- its student-facing texts (``labs/texts/<lab>.md``, sections explore / execute / evaluate).

Nothing here knows about HTTP or databases (``labs`` never imports ``backend``).
Units are SI inside; every spec carries its unit so the API and the UI can show it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Collection, Literal, Mapping, Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

# --------------------------------------------------------------------------------------------
# Parameters and inputs
# --------------------------------------------------------------------------------------------


class StrictModel(BaseModel):
    """Base for parameter and input models: unknown fields, NaN and inf are errors."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, validate_default=True)


class ParameterSet(StrictModel):
    """Base class of every lab's parameter model (fields made with :func:`param`)."""


class ExperimentInputs(StrictModel):
    """Base class of every experiment's inputs model (fields made with :func:`param` or Field)."""


def param(
    default: Any,
    *,
    unit: str,
    description: str,
    ge: float | None = None,
    le: float | None = None,
    gt: float | None = None,
    lt: float | None = None,
    gen: tuple[float, float, float] | None = None,
    hidden: bool = False,
    symbol: str | None = None,
    teacher_set: bool = False,
) -> Any:
    """A parameter or input field with its unit and bounds.

    ``ge/le/gt/lt`` are the physical bounds (violations are 422s naming the field and the range).
    ``gen = (low, high, step)`` is the default range per-student generation draws from; values are
    rounded to ``step`` (the precision the student sees) before reference answers are computed.
    ``hidden`` parameters are never shown to students: they find them by experiment.
    ``teacher_set`` marks settings of the exercise (not of the vehicle) that a teacher usually fixes.
    """
    extra: dict[str, Any] = {"unit": unit, "hidden": hidden, "teacher_set": teacher_set}
    if symbol:
        extra["symbol"] = symbol
    if gen is not None:
        low, high, step = gen
        extra["gen"] = {"low": low, "high": high, "step": step}
    return Field(default, description=description, ge=ge, le=le, gt=gt, lt=lt, json_schema_extra=extra)


def field_meta(model: type[BaseModel], name: str) -> dict[str, Any]:
    """The unit / hidden / gen / symbol metadata of one field (empty dict when it has none)."""
    extra = model.model_fields[name].json_schema_extra
    return dict(extra) if isinstance(extra, dict) else {}


def parameter_specs(model: type[BaseModel]) -> list[dict[str, Any]]:
    """A flat, JSON-ready description of every field: name, unit, bounds, default, gen, hidden."""
    schema = model.model_json_schema()
    props = schema.get("properties", {})
    specs = []
    for name, info in model.model_fields.items():
        prop = _unwrap_optional(props.get(name, {}))
        meta = field_meta(model, name)
        specs.append(
            {
                "name": name,
                "description": info.description or "",
                "unit": meta.get("unit", "-"),
                "symbol": meta.get("symbol"),
                "type": prop.get("type", "string" if "enum" in prop or "$ref" in prop else None),
                "enum": _enum_values(schema, prop),
                "default": info.get_default(call_default_factory=True),
                "minimum": prop.get("minimum"),
                "maximum": prop.get("maximum"),
                "exclusive_minimum": prop.get("exclusiveMinimum"),
                "exclusive_maximum": prop.get("exclusiveMaximum"),
                "gen": meta.get("gen"),
                "hidden": bool(meta.get("hidden", False)),
                "teacher_set": bool(meta.get("teacher_set", False)),
            }
        )
    return specs


def _unwrap_optional(prop: dict) -> dict:
    """An optional field (``float | None``, e.g. an estimate input) described by its non-null branch, so its
    spec has the number type and bounds a form needs; default and description stay the field's."""
    branches = [b for b in prop.get("anyOf", []) if b.get("type") != "null"]
    if len(branches) != 1 or len(branches) == len(prop.get("anyOf", [])):
        return prop
    return {**{k: v for k, v in prop.items() if k != "anyOf"}, **branches[0]}


def _enum_values(schema: dict, prop: dict) -> list | None:
    if "enum" in prop:
        return prop["enum"]
    ref = prop.get("$ref") or next((a.get("$ref") for a in prop.get("allOf", []) if "$ref" in a), None)
    if ref:
        return schema.get("$defs", {}).get(ref.rsplit("/", 1)[-1], {}).get("enum")
    return None


# --------------------------------------------------------------------------------------------
# The result shape (one for every lab)
# --------------------------------------------------------------------------------------------


@dataclass
class Series:
    """One named signal with its unit. ``values`` is a 1-D float array."""

    name: str
    unit: str
    values: np.ndarray
    label: str = ""  # a longer human name, e.g. "engine speed"

    def __post_init__(self) -> None:
        self.values = np.asarray(self.values, dtype=float).reshape(-1)


@dataclass
class Dataset:
    """Series over one independent variable (time, frequency, z, distance...).

    A sweep returns several datasets, one per swept value, each with a ``label``.
    """

    name: str
    x: Series
    series: list[Series]
    label: str = ""
    meta: dict[str, Any] = field(default_factory=dict)  # e.g. {"sweep_value": 0.5}

    def __post_init__(self) -> None:
        for s in self.series:
            if s.values.shape != self.x.values.shape:
                raise ValueError(
                    f"series {s.name!r} has {s.values.size} points, x {self.x.name!r} has {self.x.values.size}"
                )

    def get(self, name: str) -> Series:
        if name == self.x.name:
            return self.x
        for s in self.series:
            if s.name == name:
                return s
        raise KeyError(name)


@dataclass
class Metric:
    """A named scalar with a unit. ``value`` is None when it does not exist (``note`` says why)."""

    value: float | bool | str | None
    unit: str = "-"
    label: str = ""
    note: str = ""


@dataclass
class Matrix:
    """A named 2-D array with row and column names (e.g. A with state names)."""

    name: str
    values: np.ndarray
    rows: list[str]
    cols: list[str]


@dataclass
class Table:
    """A small table of scalars, e.g. the metrics of every value of a sweep."""

    name: str
    columns: list[str]
    units: list[str]
    rows: list[list[float | str | bool | None]]


@dataclass
class Result:
    metrics: dict[str, Metric] = field(default_factory=dict)
    datasets: list[Dataset] = field(default_factory=list)
    matrices: list[Matrix] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)  # notes a person should read

    def metric(self, name: str) -> float | bool | str | None:
        return self.metrics[name].value

    def dataset(self, name: str) -> Dataset:
        for d in self.datasets:
            if d.name == name:
                return d
        raise KeyError(name)

    def n_points(self) -> int:
        return sum(d.x.values.size * (1 + len(d.series)) for d in self.datasets) + sum(
            m.values.size for m in self.matrices
        )


# --------------------------------------------------------------------------------------------
# Plots and animations: what the browser draws, declared by the lab
# --------------------------------------------------------------------------------------------


@dataclass
class Plot:
    """One figure: which series of which dataset go on the y axes (shared x)."""

    id: str
    title: str
    dataset: str  # dataset name; for sweeps every dataset of that name is overlaid
    y: list[str]
    y2: list[str] = field(default_factory=list)  # series on a secondary y axis
    log_x: bool = False
    log_y: bool = False
    x: str | None = None  # default: the dataset's x
    # "markers": points, e.g. a pole map (real vs imaginary part); "stacked": areas stacked on each other
    # (loss powers adding up to the total); "bars": each series' last value as a bar (energy per part)
    mode: Literal["lines", "markers", "stacked", "bars"] = "lines"
    labels: dict[str, str] = field(default_factory=dict)  # legend names by series, where the series' own label is terse


@dataclass
class Animation:
    """Which animation the browser shows and which signals drive it.

    ``kind`` names a frontend animation ("driveline", "vehicle-topview"); ``signals`` maps the
    animation's roles (e.g. "angle_engine") to series names of ``dataset``.
    """

    kind: str
    dataset: str
    signals: dict[str, str]
    options: dict[str, Any] = field(default_factory=dict)


@dataclass
class SignalSpec:
    name: str
    unit: str
    label: str = ""


@dataclass
class MetricSpec:
    name: str
    unit: str
    label: str = ""


ProgressFn = Callable[[float], None]


def no_progress(_fraction: float) -> None:
    return None


@dataclass
class Experiment:
    """A virtual experiment: validated inputs in, a :class:`Result` out.

    ``run(params, inputs, progress)`` gets validated model instances and may call
    ``progress(fraction)`` with 0..1. ``duration`` (optional) tells the run limits how much
    simulated time an input asks for; ``max_duration`` and ``wall_time_s`` raise this experiment's
    limits above the server's defaults (never lower them).

    ``output_points(params, inputs)`` (optional, recommended wherever the output grid follows from
    the inputs) returns how many numbers the result will hold, counted as
    :meth:`Result.n_points` counts them (every x and series value of every dataset, every matrix
    entry). The service refuses a run over its output limit with a 422 before simulating it;
    without the hook it can only find out after the run. :func:`grid_points` helps.
    ``output_inputs`` names the inputs that size grows with, for that 422.
    """

    id: str
    title: str
    description: str
    inputs: type[ExperimentInputs]
    run: Callable[[Any, Any, ProgressFn], Result]
    signals: list[SignalSpec] = field(default_factory=list)
    metrics: list[MetricSpec] = field(default_factory=list)
    plots: list[Plot] = field(default_factory=list)
    animation: Animation | None = None
    duration: Callable[[Any], float] | None = None
    # Run limits of this experiment, where it needs more than the server's defaults (a whole driving
    # cycle): the simulated-time limit is max(VDLAB_MAX_SIM_DURATION_S, max_duration) and the wall-time
    # limit max(VDLAB_RUN_WALL_TIME_S, wall_time_s). None = the server's limits.
    max_duration: float | None = None
    wall_time_s: float | None = None
    output_points: Callable[[Any, Any], int] | None = None
    # The inputs the output size grows with: a 422 over the output limit names them (default: the
    # ``duration`` input where there is one, else just "inputs").
    output_inputs: tuple[str, ...] = ()
    # List inputs that are data (a custom cycle's times and speeds), bounded by their own declaration
    # (``max_length``): the server's sweep limit (VDLAB_MAX_SWEEP_VALUES) is for the other list inputs,
    # the values of a parameter study, each of which is one more simulation.
    data_inputs: tuple[str, ...] = ()
    # Estimate inputs: {input name: parameter name}. Each input stands in for a parameter that may be
    # hidden (a mass found on the axle scales): the experiment computes with the student's value, never
    # with the hidden one, which would otherwise come back out of its results. Each such input is an
    # optional field (None = not given) whose description says what to measure.
    # See :meth:`require_estimates` and :func:`with_estimates`.
    estimates: Mapping[str, str] = field(default_factory=dict)

    def expected_points(self, params: Any, inputs: Any) -> int | None:
        """``output_points(params, inputs)`` as an int, None when the experiment does not declare it."""
        if self.output_points is None:
            return None
        return int(self.output_points(params, inputs))

    def require_estimates(self, inputs: Mapping[str, Any], hidden: Collection[str]) -> None:
        """Raise :class:`MissingEstimates` (every missing one named, with what to measure) when an estimate
        input whose parameter is in ``hidden`` (a student's assignment run) is omitted or None.

        Where its parameter is not hidden (sandbox, teachers) an omitted estimate stays None and
        :func:`with_estimates` uses the parameter's value, so results are those of the true values. It is
        not written into the inputs: a run's inputs are shown back to the student, and in the sandbox
        the parameter may be a lab default of a hidden parameter, which students are not shown."""
        missing = [name for name, param_name in self.estimates.items()
                   if param_name in hidden and inputs.get(name) is None]
        if missing:
            raise MissingEstimates(self, missing)


def with_estimates(params: ParameterSet, inputs: BaseModel, estimates: Mapping[str, str]) -> ParameterSet:
    """The parameter set the experiment computes with: each estimated parameter replaced by its estimate
    input (None, allowed only where the parameter is not hidden, leaves it as it is), validated again (raises pydantic.ValidationError, e.g.
    "mass_laden must be greater than mass_unladen" for inconsistent estimates)."""
    update = {p: getattr(inputs, i) for i, p in estimates.items() if getattr(inputs, i, None) is not None}
    if not update:
        return params
    return type(params).model_validate({**params.model_dump(), **update})


def grid_points(duration: float, step: float) -> int:
    """Samples of a grid 0, step, 2 step, ... up to and including ``duration`` (a float-safe count)."""
    return int(math.floor(duration / step + 1e-9)) + 1


# --------------------------------------------------------------------------------------------
# Tasks
# --------------------------------------------------------------------------------------------


@dataclass
class DesignGrade:
    """The grade of a design answer: a score in 0..1 and one line of feedback per check."""

    score: float
    checks: list[dict[str, Any]]  # each {"name", "passed", "weight", "detail"}


@dataclass
class Task:
    """A graded question.

    ``kind == "numeric"``: ``reference(params) -> float | None`` gives the answer in ``unit``;
    correct iff ``|s - t| <= max(atol, rtol*|t|)``.
    ``kind == "design"``: the answer is an object validated by ``design_inputs``, graded by
    ``grade_design(params, design) -> DesignGrade`` (partial credit); ``reference`` may give an
    example design for teachers.
    ``kind == "model"``: the answer is a model document, graded by ``model`` (a
    :class:`labs.model_answers.ModelTask`) by simulating it with the student's parameters and comparing
    its outputs with the reference model's.
    """

    id: str
    prompt: str
    unit: str = "-"
    rtol: float = 0.01
    atol: float = 0.0
    kind: Literal["numeric", "design", "model"] = "numeric"
    reference: Callable[[Any], Any] | None = None
    design_inputs: type[BaseModel] | None = None
    grade_design: Callable[[Any, Any], DesignGrade] | None = None
    weight: float = 1.0
    hint: str = ""
    model: Any = None  # kind "model": a labs.model_answers.ModelTask (the answer is a model document)


# --------------------------------------------------------------------------------------------
# The lab
# --------------------------------------------------------------------------------------------


class LabError(ValueError):
    """A problem with a request to a lab that a person can fix (unknown experiment, bad value)."""


class MissingEstimates(LabError):
    """Estimate inputs a run must have because their parameters are hidden (``fields`` as in a 422)."""

    def __init__(self, experiment: Experiment, names: Sequence[str]):
        self.fields = []
        for name in names:
            what = experiment.inputs.model_fields[name].description or name
            self.fields.append({"field": f"inputs.{name}",
                                "message": f"required in this assignment ({experiment.estimates[name]} is hidden, "
                                           f"the experiment computes with your value): {what}"})
        super().__init__("missing estimate(s) " + "; ".join(f"{f['field']}: {f['message']}" for f in self.fields))


@dataclass
class Lab:
    id: str
    title: str
    summary: str
    version: str  # model version: bump when results change (it keys the run cache)
    parameters: type[ParameterSet]
    experiments: Sequence[Experiment]
    tasks: Sequence[Task]
    text_file: Path | None = None  # markdown with '## Explore', '## Execute', '## Evaluate'
    diagram: list[dict[str, str]] = field(default_factory=list)  # components for the Explore view
    # The lab's parts ("gearbox", "coupling"): a series named after one (P_gearbox, E_gearbox) has the
    # part's colour in every plot of the lab, so a part is recognised from plot to plot.
    parts: Sequence[str] = ()
    # A cheap experiment, run once with the defaults by a process that forks a child per run (the queue's
    # `vdlab worker`), so compiled kernels are loaded before the fork instead of in every child.
    warm_up: str | None = None
    # Labs whose assignments may run this lab's experiments (they share this lab's parameter set): the
    # driveline builder runs a clutch-start student's own model with that student's parameters.
    assignments_of: tuple[str, ...] = ()

    def experiment(self, experiment_id: str) -> Experiment:
        for e in self.experiments:
            if e.id == experiment_id:
                return e
        raise LabError(
            f"unknown experiment {experiment_id!r} for lab {self.id!r}; valid: "
            + ", ".join(e.id for e in self.experiments)
        )

    def task(self, task_id: str) -> Task:
        for t in self.tasks:
            if t.id == task_id:
                return t
        raise LabError(f"unknown task {task_id!r}; valid: " + ", ".join(t.id for t in self.tasks))

    # -- parameters ---------------------------------------------------------------------------

    def default_parameters(self) -> dict[str, Any]:
        return self.parameters().model_dump(mode="json")

    def validate_parameters(self, values: Mapping[str, Any]) -> ParameterSet:
        """Full parameter set from defaults plus ``values`` (raises pydantic.ValidationError)."""
        return self.parameters.model_validate({**self.default_parameters(), **dict(values)})

    def hidden_parameters(self) -> set[str]:
        return {n for n in self.parameters.model_fields if field_meta(self.parameters, n).get("hidden")}

    def generate_parameters(
        self, rng: np.random.Generator, overrides: Mapping[str, Any] | None = None
    ) -> dict[str, Any]:
        """Draw one student's parameter set.

        Each field with a ``gen`` range is drawn uniformly on the grid low, low+step, ..., high and
        rounded to the step's decimals. ``overrides`` map a name to a fixed value or to a dict
        ``{"low", "high", "step"}`` that replaces the lab's range. Fields are drawn in declaration
        order so one seed always gives the same set. The result is validated.
        """
        overrides = dict(overrides or {})
        unknown = set(overrides) - set(self.parameters.model_fields)
        if unknown:
            raise LabError(f"unknown parameter(s) {sorted(unknown)}; valid: {sorted(self.parameters.model_fields)}")
        values = self.default_parameters()
        for name in self.parameters.model_fields:
            spec = overrides.get(name, field_meta(self.parameters, name).get("gen"))
            if isinstance(spec, Mapping):
                values[name] = draw_on_grid(rng, float(spec["low"]), float(spec["high"]), float(spec["step"]))
            elif spec is not None and name in overrides:
                values[name] = spec
        return self.validate_parameters(values).model_dump(mode="json")

    # -- running ------------------------------------------------------------------------------

    def run(
        self,
        experiment_id: str,
        parameters: Mapping[str, Any],
        inputs: Mapping[str, Any],
        progress: ProgressFn = no_progress,
    ) -> Result:
        """Validate and run one experiment (pydantic.ValidationError on bad values)."""
        exp = self.experiment(experiment_id)
        p = self.validate_parameters(parameters)
        i = exp.inputs.model_validate(dict(inputs))
        return exp.run(p, i, progress)

    # -- answers ------------------------------------------------------------------------------

    def reference_answers(self, parameters: Mapping[str, Any]) -> dict[str, Any]:
        """Reference answer of every task with a reference function, from this parameter set."""
        p = self.validate_parameters(parameters)
        answers: dict[str, Any] = {}
        for t in self.tasks:
            if t.reference is None:
                continue
            value = t.reference(p)
            if isinstance(value, BaseModel):
                value = value.model_dump(mode="json")
            elif isinstance(value, (float, np.floating)):
                value = float(value) if math.isfinite(value) else None
            answers[t.id] = value
        return answers

    # -- text ---------------------------------------------------------------------------------

    def texts(self) -> dict[str, str]:
        """The student text split into its sections: {"explore": md, "execute": md, "evaluate": md}."""
        if self.text_file is None or not self.text_file.exists():
            return {}
        return split_sections(self.text_file.read_text(encoding="utf-8"))


def draw_on_grid(rng: np.random.Generator, low: float, high: float, step: float) -> float:
    """A uniform draw from low, low+step, ..., <= high, rounded to the step's decimals."""
    if step <= 0:
        return float(rng.uniform(low, high))
    n = int(math.floor((high - low) / step + 1e-9))
    value = low + step * int(rng.integers(0, n + 1))
    return round(value, max(0, -math.floor(math.log10(step)) + 2))


def split_sections(markdown: str) -> dict[str, str]:
    """Split a markdown text at its level-2 headings into lower-cased section names."""
    sections: dict[str, str] = {}
    current = "intro"
    lines: list[str] = []
    for line in markdown.splitlines():
        m = re.match(r"^##\s+(.+?)\s*$", line)
        if m:
            if lines and "".join(lines).strip():
                sections[current] = "\n".join(lines).strip() + "\n"
            current, lines = m.group(1).strip().lower(), []
        else:
            lines.append(line)
    if lines and "".join(lines).strip():
        sections[current] = "\n".join(lines).strip() + "\n"
    return sections


TEXTS_DIR = Path(__file__).with_name("texts")
