"""The model document: a versioned JSON description of a rotational model, and its translation to a Model.

A document names components by their ``Modelica.Mechanics.Rotational`` class, their parameters by the
MSL parameter names, connects flanges in pairs and lists the outputs to record and the experiment::

    {"schema": "vdlab.rotational-model", "version": 1, "name": "baseline",
     "components": [{"name": "engine", "type": "Inertia", "parameters": {"J": "$engine_inertia", "w": 200}},
                    {"name": "clutch", "type": "Clutch", "parameters": {"fn_max": 1, "mu_pos": 150}},
                    {"name": "vehicle", "type": "Inertia", "parameters": {"J": 0.1}}],
     "connections": [["engine.flange_b", "clutch.flange_a"], ["clutch.flange_b", "vehicle.flange_a"]],
     "outputs": ["engine.w", "vehicle.w", "clutch.tau"],
     "experiment": {"stop_time": 2.0, "tolerance": 1e-6, "interval": 0.001}}

How a document becomes a :class:`~models.rotational.solver.Model`: flanges joined by connections (and
the two flanges of a rigid component: Inertia, Brake) form *nodes*; each node is one body of the solver
(its inertia the sum of the Inertias in it; a node holding a Fixed flange is the ground); every other
component becomes the solver part between the bodies of its flanges. ``"$name"`` values are taken from
a parameter dict (a student's parameter set). Every problem is collected as a :class:`ValidationError`
with the ``loc`` path of the component, parameter or connection it is about; :class:`DocumentInvalid`
carries all of them.

The component types are declared once, in :data:`TYPES` (parameters with units, defaults and ranges,
flanges, outputs, and the solver class whose docstring holds the equations); the palette, the JSON
Schema and the validation all read that declaration.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from models.rotational.components import (
    Brake,
    Clutch,
    Constant,
    Differential,
    ElastoBacklash,
    Fixed,
    IdealGear,
    Inertia,
    QuadraticSpeedDependentTorque,
    Ramp,
    Signal,
    Sine,
    SpringDamper,
    Step,
    TimeTable,
    Torque,
)
from models.rotational.solver import FORWARD, Model, ModelError, Result

SCHEMA_NAME = "vdlab.rotational-model"
VERSION = 1

# Bounds of every document (as every other input is bounded): sizes, nesting, strings, numbers.
MAX_COMPONENTS = 100
MAX_CONNECTIONS = 200
MAX_OUTPUTS = 100
MAX_TABLE_ROWS = 200
MAX_DEPTH = 8  # the deepest legal document: doc > components > [i] > parameters > mu_pos > [row] > value
MAX_NODES = 20_000  # JSON values in the whole document
MAX_NAME = 64
MAX_TEXT = 200
MAX_STOP_TIME = 60.0  # s
MIN_INTERVAL = 1e-5  # s
MAX_OUTPUT_POINTS = 100_001  # per recorded output
MAX_ABS = 1e9  # any number
MAX_RATIO = 1e8  # the speed ratio between bodies that gears tie together
NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
REF_RE = re.compile(r"^\$[A-Za-z_][A-Za-z0-9_]*$")
# Modelica's reserved words cannot name a component (the model exports as Modelica source)
MODELICA_KEYWORDS = frozenset(
    "algorithm and annotation block break class connect connector constant constrainedby der discrete each else "
    "elseif elsewhen encapsulated end enumeration equation expandable extends external false final flow for "
    "function if import impure in initial inner input loop model not operator or outer output package parameter "
    "partial protected public pure record redeclare replaceable return stream then true type when while within "
    "time".split())
ATOL_FRACTION = 0.1  # absolute tolerance = tolerance/10 (rad/s, rad, J) -- see experiment()

# --------------------------------------------------------------------------------------------
# Declarations: parameters, signals, outputs, component types
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Param:
    """One parameter of a component type. ``kind``: number, signal, table (a number or rows), boolean."""

    name: str
    unit: str
    default: Any
    description: str
    kind: str = "number"
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    min_abs: float = 0.0  # |value| must be at least this (a gear ratio: neither 0 nor so small it overflows)

    def range_text(self) -> str:
        low = "" if self.min is None else f"{'>' if self.min_exclusive else '>='} {self.min:g}"
        high = "" if self.max is None else f"<= {self.max:g}"
        return " and ".join(x for x in (low, high) if x) + (f" and |{self.name}| >= {self.min_abs:g}" if self.min_abs else "")

    def out_of_range(self, v: float) -> bool:
        if self.min is not None and (v <= self.min if self.min_exclusive else v < self.min):
            return True
        return (self.max is not None and v > self.max) or abs(v) < self.min_abs


@dataclass(frozen=True)
class Output:
    name: str
    unit: str
    description: str


@dataclass(frozen=True)
class SignalKind:
    """A signal of time (``Modelica.Blocks.Sources``) as a parameter value: its fields and its class."""

    kind: str
    msl: str
    fields: tuple[Param, ...]
    make: Callable[..., Signal]
    doc_of: Any


SIGNALS: dict[str, SignalKind] = {s.kind: s for s in [
    SignalKind("constant", "Modelica.Blocks.Sources.Constant",
               (Param("value", "1", 1.0, "the constant value", min=-MAX_ABS, max=MAX_ABS),),
               lambda value: Constant(value), Constant),
    SignalKind("step", "Modelica.Blocks.Sources.Step",
               (Param("height", "1", 1.0, "height of the step", min=-MAX_ABS, max=MAX_ABS),
                Param("offset", "1", 0.0, "value before the step", min=-MAX_ABS, max=MAX_ABS),
                Param("start_time", "s", 0.0, "time of the step", min=0.0, max=MAX_STOP_TIME)),
               lambda height, offset, start_time: Step(height, start_time, offset), Step),
    SignalKind("ramp", "Modelica.Blocks.Sources.Ramp",
               (Param("height", "1", 1.0, "height of the ramp", min=-MAX_ABS, max=MAX_ABS),
                Param("duration", "s", 1.0, "duration of the ramp (0: a step)", min=0.0, max=MAX_STOP_TIME),
                Param("offset", "1", 0.0, "value before the ramp", min=-MAX_ABS, max=MAX_ABS),
                Param("start_time", "s", 0.0, "time the ramp starts", min=0.0, max=MAX_STOP_TIME)),
               lambda height, duration, offset, start_time: Ramp(height, duration, start_time, offset), Ramp),
    SignalKind("sine", "Modelica.Blocks.Sources.Sine",
               (Param("amplitude", "1", 1.0, "amplitude", min=-MAX_ABS, max=MAX_ABS),
                Param("f", "Hz", 1.0, "frequency", min=0.0, max=1e4),
                Param("phase", "rad", 0.0, "phase at the start time", min=-1e3, max=1e3),
                Param("offset", "1", 0.0, "offset", min=-MAX_ABS, max=MAX_ABS),
                Param("start_time", "s", 0.0, "time the sine starts (offset before)", min=0.0, max=MAX_STOP_TIME)),
               lambda amplitude, f, phase, offset, start_time: Sine(amplitude, f, phase, offset, start_time), Sine),
    SignalKind("table", "Modelica.Blocks.Sources.TimeTable",
               (Param("table", "[s, 1]", [[0.0, 0.0], [1.0, 1.0]], "rows [time, value], times non-decreasing; "
                      "linear between rows, constant outside", kind="rows"),),
               lambda table: TimeTable([r[0] for r in table], [r[1] for r in table]), TimeTable),
]}


@dataclass(frozen=True)
class ComponentType:
    """One component type of the document, declared once (palette, schema and validation read it).

    ``flanges``: the flange names; ``rigid``: its flanges are one node (Inertia, Brake, sensors);
    ``open_ok``: a flange may stay unconnected. ``doc_of``: the solver class or function whose docstring
    holds the equations (the palette shows that text).
    """

    type: str
    title: str
    msl: str
    flanges: tuple[str, ...]
    parameters: tuple[Param, ...]
    outputs: tuple[Output, ...]
    doc_of: Any
    rigid: bool = False
    open_ok: bool = False
    icon: str = ""
    equations_of: Any = None  # where the equations are when not in doc_of's docstring (Brake: the Clutch's)
    # the MSL class's own flange names where they differ, and its fixed modifiers (Differential: an
    # IdealPlanetary(ratio = -2) with ring = carrier, sun = left, carrier = right)
    msl_flanges: Mapping[str, str] | None = None
    msl_fixed: str = ""

    def param(self, name: str) -> Param | None:
        return next((p for p in self.parameters if p.name == name), None)


_TAU = Output("tau", "N*m", "torque (flange_b.tau: positive speeds up flange_a's side, holds back flange_b's)")
_W_REL = Output("w_rel", "rad/s", "relative speed w_b - w_a")
_PHI_REL = Output("phi_rel", "rad", "relative angle phi_b - phi_a")
_LOSS = Output("energy", "J", "dissipated energy since the start")
_FRICTION_PARAMS = (
    Param("fn_max", "N", 1.0, "maximum normal force", min=0.0, max=MAX_ABS),
    Param("mu_pos", "1", 0.5, "friction coefficient: a number, or rows [w_rel, mu] from w_rel = 0 (rad/s), "
          "linear, extrapolated from the last two rows", kind="table", min=0.0, max=1e6),
    Param("peak", "1", 1.0, "peak*mu(0): largest friction coefficient when stuck", min=1.0, max=1e3),
    Param("cgeo", "m", 1.0, "geometry constant (N*(r_o + r_i)/2 for N friction interfaces)", min=0.0, max=1e6),
    Param("normal_force", "1", 1.0, "normalised normal force f_normalized(t) in 0..1 (a signal)", kind="signal"),
)
_START = (Param("phi", "rad", 0.0, "start angle", min=-1e6, max=1e6),
          Param("w", "rad/s", 0.0, "start speed", min=-1e5, max=1e5))

TYPES: dict[str, ComponentType] = {t.type: t for t in [
    ComponentType("Inertia", "Inertia", "Modelica.Mechanics.Rotational.Components.Inertia", ("flange_a", "flange_b"),
                  (Param("J", "kg*m2", 1.0, "moment of inertia", min=0.0, max=MAX_ABS), *_START),
                  (Output("w", "rad/s", "speed"), Output("phi", "rad", "angle"),
                   Output("a", "rad/s2", "angular acceleration")), Inertia, rigid=True, open_ok=True, icon="inertia"),
    ComponentType("Fixed", "Fixed flange", "Modelica.Mechanics.Rotational.Components.Fixed", ("flange",),
                  (Param("phi0", "rad", 0.0, "fixed angle", min=-1e6, max=1e6),), (), Fixed, icon="fixed"),
    ComponentType("IdealGear", "Ideal gear", "Modelica.Mechanics.Rotational.Components.IdealGear",
                  ("flange_a", "flange_b"),
                  (Param("ratio", "1", 1.0, "transmission ratio phi_a/phi_b (1e-4 <= |ratio| <= 1e4)", min=-1e4,
                         max=1e4, min_abs=1e-4),),
                  (Output("tau", "N*m", "flange_b.tau"),), IdealGear, icon="gear"),
    ComponentType("SpringDamper", "Spring-damper", "Modelica.Mechanics.Rotational.Components.SpringDamper",
                  ("flange_a", "flange_b"),
                  (Param("c", "N*m/rad", 1e4, "spring constant", min=0.0, max=MAX_ABS),
                   Param("d", "N*m*s/rad", 0.0, "damping constant", min=0.0, max=MAX_ABS),
                   Param("phi_rel0", "rad", 0.0, "unstretched spring angle", min=-1e3, max=1e3)),
                  (_TAU, _W_REL, _PHI_REL, _LOSS), SpringDamper, icon="spring"),
    ComponentType("ElastoBacklash", "Spring-damper with backlash",
                  "Modelica.Mechanics.Rotational.Components.ElastoBacklash", ("flange_a", "flange_b"),
                  (Param("c", "N*m/rad", 1e5, "spring constant", min=0.0, min_exclusive=True, max=MAX_ABS),
                   Param("d", "N*m*s/rad", 0.0, "damping constant", min=0.0, max=MAX_ABS),
                   Param("b", "rad", 0.0, "total backlash", min=0.0, max=10.0),
                   Param("phi_rel0", "rad", 0.0, "unstretched spring angle", min=-1e3, max=1e3)),
                  (_TAU, _W_REL, _PHI_REL, _LOSS,
                   Output("mode", "1", "-1/+1 in contact on that side, 0 in the gap")), ElastoBacklash, icon="backlash"),
    ComponentType("Clutch", "Clutch", "Modelica.Mechanics.Rotational.Components.Clutch", ("flange_a", "flange_b"),
                  _FRICTION_PARAMS,
                  (_TAU, _W_REL, Output("mode", "1", "-1 backward, 0 stuck, 1 forward, 2 free"), _LOSS),
                  Clutch, icon="clutch"),
    ComponentType("Brake", "Brake", "Modelica.Mechanics.Rotational.Components.Brake", ("flange_a", "flange_b"),
                  _FRICTION_PARAMS,
                  (Output("tau", "N*m", "brake torque (acts against positive w)"), Output("w", "rad/s", "speed"),
                   Output("mode", "1", "-1 backward, 0 stuck, 1 forward, 2 free"), _LOSS),
                  Brake, rigid=True, open_ok=True, icon="brake", equations_of=Clutch),
    ComponentType("ConstantTorque", "Constant torque", "Modelica.Mechanics.Rotational.Sources.ConstantTorque",
                  ("flange",), (Param("tau_constant", "N*m", 1.0, "torque on the flange", min=-MAX_ABS, max=MAX_ABS),),
                  (Output("tau", "N*m", "torque on the flange"), Output("w", "rad/s", "speed of the flange"),
                   Output("energy", "J", "work done since the start")), Torque, icon="torque"),
    ComponentType("Torque", "Torque", "Modelica.Mechanics.Rotational.Sources.Torque", ("flange",),
                  (Param("tau", "N*m", 1.0, "torque on the flange (a signal)", kind="signal"),),
                  (Output("tau", "N*m", "torque on the flange"), Output("w", "rad/s", "speed of the flange"),
                   Output("energy", "J", "work done since the start")), Torque, icon="torque"),
    ComponentType("QuadraticSpeedDependentTorque", "Quadratic speed-dependent torque",
                  "Modelica.Mechanics.Rotational.Sources.QuadraticSpeedDependentTorque", ("flange",),
                  (Param("tau_nominal", "N*m", -1.0, "torque at w_nominal (negative: drag)", min=-MAX_ABS, max=MAX_ABS),
                   Param("w_nominal", "rad/s", 1.0, "nominal speed", min=0.0, min_exclusive=True, max=1e5),
                   Param("TorqueDirection", "", True, "true: same direction in both turning directions; "
                         "false: tau = tau_nominal*sign(w)*(w/w_nominal)^2", kind="boolean")),
                  (Output("tau", "N*m", "torque on the flange"), Output("w", "rad/s", "speed of the flange"),
                   Output("energy", "J", "work done since the start")), QuadraticSpeedDependentTorque, icon="drag"),
    ComponentType("Differential", "Open differential", "Modelica.Mechanics.Rotational.Components.IdealPlanetary",
                  ("carrier", "left", "right"), (), (), Differential, icon="differential",
                  msl_flanges={"carrier": "ring", "left": "sun", "right": "carrier"}, msl_fixed="ratio = -2.0"),
    ComponentType("SpeedSensor", "Speed sensor", "Modelica.Mechanics.Rotational.Sensors.SpeedSensor", ("flange",),
                  (), (Output("w", "rad/s", "speed of the flange"),), None, rigid=True, icon="sensor"),
    ComponentType("TorqueSensor", "Torque sensor", "Modelica.Mechanics.Rotational.Sensors.TorqueSensor",
                  ("flange_a", "flange_b"), (), (Output("tau", "N*m", "torque from flange_a to flange_b"),), None,
                  icon="sensor"),
]}

SENSOR_DOCS = {
    "SpeedSensor": "Ideal speed sensor: $w = \\dot\\varphi_{flange}$; it exerts no torque.",
    "TorqueSensor": "Ideal torque sensor, a rigid cut: $\\varphi_a = \\varphi_b$, "
                    "$\\tau = \\tau_{flange\\_a} = -\\tau_{flange\\_b}$.",
}

# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ValidationError:
    """One problem of a document: ``loc`` the path into it (e.g. ("components", 2, "parameters", "J"))."""

    loc: tuple[str | int, ...]
    message: str

    def as_dict(self, prefix: Sequence[str | int] = ()) -> dict[str, Any]:
        loc = [*prefix, *self.loc]
        return {"loc": loc, "field": ".".join(str(p) for p in loc), "message": self.message}


class DocumentInvalid(ValueError):
    """A document that cannot be simulated; ``errors`` lists every problem found."""

    def __init__(self, errors: Sequence[ValidationError]):
        self.errors = list(errors)
        text = "; ".join(f"{'.'.join(map(str, e.loc)) or 'document'}: {e.message}" for e in self.errors[:5])
        more = f" (and {len(self.errors) - 5} more)" if len(self.errors) > 5 else ""
        super().__init__(f"invalid model document: {text}{more}")


class _Errors:
    def __init__(self) -> None:
        self.items: list[ValidationError] = []

    def add(self, loc: Sequence[str | int], message: str) -> None:
        if len(self.items) < 200:  # a huge broken document gets a bounded answer
            self.items.append(ValidationError(tuple(loc), message))

    def raise_if_any(self) -> None:
        if self.items:
            raise DocumentInvalid(self.items)


# --------------------------------------------------------------------------------------------
# Structure and values
# --------------------------------------------------------------------------------------------


def _shape_problem(doc: Any) -> str | None:
    """Nesting depth and size of a JSON value (iterative: a deep document cannot overflow the stack)."""
    stack, count = [(doc, 1)], 0
    while stack:
        value, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            return f"the document is too large (more than {MAX_NODES} values)"
        if depth > MAX_DEPTH:
            return f"the document is nested too deeply (more than {MAX_DEPTH} levels)"
        if isinstance(value, dict):
            stack.extend((v, depth + 1) for v in value.values())
            if any(not isinstance(k, str) or len(k) > MAX_TEXT for k in value):
                return f"keys must be strings of at most {MAX_TEXT} characters"
        elif isinstance(value, list):
            stack.extend((v, depth + 1) for v in value)
        elif isinstance(value, str) and len(value) > MAX_TEXT:
            return f"a string is longer than {MAX_TEXT} characters"
    return None


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class _Resolver:
    """Numbers and ``"$name"`` references -> floats (every reference used is remembered)."""

    def __init__(self, errors: _Errors, parameters: Mapping[str, float]):
        self.errors, self.parameters, self.used = errors, parameters, set()

    def number(self, value: Any, spec: Param, loc: Sequence[str | int]) -> float | None:
        if isinstance(value, str):
            if not REF_RE.match(value):
                self.errors.add(loc, f"must be a number or a parameter reference \"$name\", got {value[:40]!r}")
                return None
            name = value[1:]
            if name not in self.parameters:
                known = ", ".join(sorted(self.parameters)) or "(none)"
                self.errors.add(loc, f"unknown parameter {value!r}; available: {known}"[:MAX_TEXT * 4])
                return None
            self.used.add(name)
            v = self.parameters[name]
        elif _is_number(value):
            v = value
        else:
            self.errors.add(loc, f"must be a number or a parameter reference \"$name\", got {type(value).__name__}")
            return None
        v = float(v)
        if not math.isfinite(v):
            self.errors.add(loc, "must be a finite number (not NaN or infinity)")
            return None
        if spec.out_of_range(v):
            self.errors.add(loc, f"{v:g} is out of range: {spec.name} must be {spec.range_text()}")
            return None
        return v

    def rows(self, value: Any, loc: Sequence[str | int], columns: str,
             rising: Callable[[float, float], bool], first: float | None = None) -> list[list[float]] | None:
        if not isinstance(value, list) or not 1 <= len(value) <= MAX_TABLE_ROWS:
            self.errors.add(loc, f"must be a list of 1 to {MAX_TABLE_ROWS} rows [{columns}]")
            return None
        out: list[list[float]] = []
        cell = Param("value", "", 0.0, "", min=-MAX_ABS, max=MAX_ABS)
        for r, row in enumerate(value):
            if not isinstance(row, list) or len(row) != 2:
                self.errors.add([*loc, r], f"a row must be [{columns}]")
                return None
            pair = [self.number(x, cell, [*loc, r, c]) for c, x in enumerate(row)]
            if None in pair:
                return None
            if out and not rising(out[-1][0], pair[0]):
                self.errors.add([*loc, r], "the first column must rise from row to row")
                return None
            out.append(pair)  # type: ignore[arg-type]
        if first is not None and out[0][0] != first:
            self.errors.add([*loc, 0], f"the table must start at {columns.split(',')[0]} = {first:g}")
            return None
        return out

    def signal(self, value: Any, loc: Sequence[str | int]) -> Signal | None:
        if _is_number(value) or isinstance(value, str):
            v = self.number(value, SIGNALS["constant"].fields[0], loc)
            return None if v is None else Constant(v)
        if not isinstance(value, dict):
            self.errors.add(loc, "must be a number, a \"$name\" or a signal {\"signal\": "
                                 + "|".join(SIGNALS) + ", ...}")
            return None
        kind = SIGNALS.get(value["signal"]) if isinstance(value.get("signal"), str) else None
        if kind is None:
            self.errors.add([*loc, "signal"], f"unknown signal {str(value.get('signal'))[:40]!r}; valid: "
                                              + ", ".join(SIGNALS))
            return None
        args, ok = {}, True
        for key in value:
            if key != "signal" and all(f.name != key for f in kind.fields):
                self.errors.add([*loc, key], f"unknown field of a {kind.kind} signal; valid: "
                                             + ", ".join(f.name for f in kind.fields))
                ok = False
        for f in kind.fields:
            raw = value.get(f.name, f.default)
            if f.kind == "rows":
                args[f.name] = self.rows(raw, [*loc, f.name], "time, value", lambda a, b: b >= a)
            else:
                args[f.name] = self.number(raw, f, [*loc, f.name])
            ok = ok and args[f.name] is not None
        return kind.make(**args) if ok else None


def _check_text(errors: _Errors, value: Any, loc: Sequence[str | int], what: str, pattern: bool = False) -> bool:
    if not isinstance(value, str) or not value or len(value) > (MAX_NAME if pattern else MAX_TEXT):
        errors.add(loc, f"{what} must be a non-empty string of at most {MAX_NAME if pattern else MAX_TEXT} characters")
        return False
    if pattern and not NAME_RE.match(value):
        errors.add(loc, f"{what} {value!r} must be a name: a letter or _ then letters, digits, _")
        return False
    if pattern and value in MODELICA_KEYWORDS:
        errors.add(loc, f"{what} {value!r} is a reserved word of Modelica; choose another")
        return False
    return True


# --------------------------------------------------------------------------------------------
# Compilation: document -> Model
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ExperimentSetup:
    stop_time: float = 2.0
    tolerance: float = 1e-6
    interval: float = 1e-3

    @property
    def atol(self) -> float:
        return self.tolerance * ATOL_FRACTION

    def points(self) -> int:
        return int(math.floor(self.stop_time / self.interval + 1e-9)) + 1


@dataclass
class CompiledDocument:
    """A valid document as a solver :class:`Model`, its outputs and experiment."""

    model: Model
    experiment: ExperimentSetup
    outputs: list[tuple[str, str, Callable[[Result], np.ndarray]]]  # (name, unit, value of a Result)
    parameters_used: list[str]
    name: str
    body_of: dict[str, str | None] = field(default_factory=dict)  # "comp.flange" -> solver body (None: ground)

    def simulate(self) -> tuple[Result, np.ndarray, dict[str, np.ndarray]]:
        """Run the experiment: the solver's result, time and the recorded outputs by name."""
        e = self.experiment
        res = self.model.simulate(e.stop_time, dt_out=e.interval, rtol=e.tolerance, atol=e.atol)
        return res, res.t, {name: np.asarray(get(res), dtype=float) for name, _, get in self.outputs}


class _Nodes:
    """Union-find over flanges ``"component.flange"``."""

    def __init__(self) -> None:
        self.parent: dict[str, str] = {}

    def add(self, f: str) -> None:
        self.parent.setdefault(f, f)

    def find(self, f: str) -> str:
        root = f
        while self.parent[root] != root:
            root = self.parent[root]
        while self.parent[f] != root:
            self.parent[f], f = root, self.parent[f]
        return root

    def join(self, a: str, b: str) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[rb] = ra


def compile_document(document: Any, parameters: Mapping[str, float] | None = None) -> CompiledDocument:
    """Check a document and translate it to a Model; :class:`DocumentInvalid` lists every problem."""
    errors = _Errors()
    problem = _shape_problem(document)
    if problem:
        errors.add((), problem)
        errors.raise_if_any()
    if not isinstance(document, dict):
        errors.add((), "the document must be a JSON object")
        errors.raise_if_any()
    allowed = {"schema", "version", "name", "components", "connections", "outputs", "experiment", "description"}
    for key in document:
        if key not in allowed:
            errors.add((key,), "unknown field; valid: " + ", ".join(sorted(allowed)))
    if document.get("schema", SCHEMA_NAME) != SCHEMA_NAME:
        errors.add(("schema",), f"must be {SCHEMA_NAME!r}")
    if document.get("version", VERSION) != VERSION or isinstance(document.get("version"), bool):
        errors.add(("version",), f"unsupported version; this server reads version {VERSION}")
    name = document.get("name", "model")
    _check_text(errors, name, ("name",), "name")
    if "description" in document:
        _check_text(errors, document["description"], ("description",), "description")
    res = _Resolver(errors, dict(parameters or {}))
    comps = _components(document.get("components"), errors, res)
    nodes, flange_loc = _connections(document.get("connections", []), comps, errors)
    experiment = _experiment(document.get("experiment", {}), errors, res)
    errors.raise_if_any()
    model, bodies, parts = _assemble(comps, nodes, flange_loc, errors)
    errors.raise_if_any()
    outputs = _outputs(document.get("outputs"), comps, bodies, parts, errors)
    errors.raise_if_any()
    body_of = {f: (None if isinstance(b, Fixed) else b.name) for f, b in bodies.items()}
    return CompiledDocument(model, experiment, outputs, sorted(res.used), name, body_of)


@dataclass
class _Comp:
    index: int
    name: str
    spec: ComponentType
    values: dict[str, Any]


def _components(raw: Any, errors: _Errors, res: _Resolver) -> list[_Comp]:
    if not isinstance(raw, list) or not 1 <= len(raw) <= MAX_COMPONENTS:
        errors.add(("components",), f"must be a list of 1 to {MAX_COMPONENTS} components")
        return []
    comps, names = [], set()
    for i, c in enumerate(raw):
        loc = ("components", i)
        if not isinstance(c, dict):
            errors.add(loc, "a component must be an object {name, type, parameters}")
            continue
        for key in c:
            if key not in ("name", "type", "parameters", "layout"):
                errors.add((*loc, key), "unknown field; valid: name, type, parameters, layout")
        ok = _check_text(errors, c.get("name"), (*loc, "name"), "name", pattern=True)
        if ok and c["name"] in names:
            errors.add((*loc, "name"), f"another component is already called {c['name']!r}")
            ok = False
        if ok:
            names.add(c["name"])
        spec = TYPES.get(c.get("type")) if isinstance(c.get("type"), str) else None
        if spec is None:
            errors.add((*loc, "type"), f"unknown component type {str(c.get('type'))[:40]!r}; valid: " + ", ".join(TYPES))
            continue
        if "layout" in c and not isinstance(c["layout"], dict):
            errors.add((*loc, "layout"), "layout must be an object {x, y, ...}")
        given = c.get("parameters", {})
        if not isinstance(given, dict):
            errors.add((*loc, "parameters"), "parameters must be an object {name: value}")
            given = {}
        for key in given:
            if spec.param(key) is None:
                valid = ", ".join(p.name for p in spec.parameters) or "(none)"
                errors.add((*loc, "parameters", key), f"{spec.type} has no parameter {key[:40]!r}; valid: {valid}")
        values: dict[str, Any] = {}
        for p in spec.parameters:
            ploc = (*loc, "parameters", p.name)
            raw_v = given.get(p.name, p.default)
            if p.kind == "signal":
                values[p.name] = res.signal(raw_v, ploc)
            elif p.kind == "table" and isinstance(raw_v, list):
                values[p.name] = res.rows(raw_v, ploc, "w_rel, mu", lambda a, b: b > a, first=0.0)
                if values[p.name] is not None and any(r[1] < 0 for r in values[p.name]):
                    errors.add(ploc, "friction coefficients must be >= 0")
            elif p.kind == "boolean":
                if not isinstance(raw_v, bool):
                    errors.add(ploc, "must be true or false")
                values[p.name] = raw_v
            else:
                values[p.name] = res.number(raw_v, p, ploc)
        if ok:
            comps.append(_Comp(i, c["name"], spec, values))
    return comps


def _connections(raw: Any, comps: list[_Comp], errors: _Errors) -> tuple[_Nodes, dict[str, tuple]]:
    nodes = _Nodes()
    by_name = {c.name: c for c in comps}
    flange_loc: dict[str, tuple] = {}  # first place each flange is connected
    for c in comps:
        for f in c.spec.flanges:
            nodes.add(f"{c.name}.{f}")
        if c.spec.rigid:
            for f in c.spec.flanges[1:]:
                nodes.join(f"{c.name}.{c.spec.flanges[0]}", f"{c.name}.{f}")
    if not isinstance(raw, list) or len(raw) > MAX_CONNECTIONS:
        errors.add(("connections",), f"must be a list of at most {MAX_CONNECTIONS} pairs of flanges")
        return nodes, flange_loc
    for k, pair in enumerate(raw):
        loc = ("connections", k)
        if not isinstance(pair, list) or len(pair) != 2 or not all(isinstance(p, str) for p in pair):
            errors.add(loc, "a connection must be a pair [\"component.flange\", \"component.flange\"]")
            continue
        good = True
        for side, ref in enumerate(pair):
            comp_name, _, flange = ref.partition(".")
            comp = by_name.get(comp_name)
            if comp is None:
                errors.add((*loc, side), f"no component {comp_name[:40]!r}")
                good = False
            elif flange not in comp.spec.flanges:
                errors.add((*loc, side), f"{comp.spec.type} {comp_name!r} has no flange {flange[:40]!r}; "
                                         "valid: " + ", ".join(comp.spec.flanges))
                good = False
        if good and pair[0] == pair[1]:
            errors.add(loc, f"{pair[0]} is connected to itself")
            good = False
        if good:
            for ref in pair:
                flange_loc.setdefault(ref, loc)
            nodes.join(pair[0], pair[1])
    for c in comps:
        if c.spec.open_ok:
            continue
        for f in c.spec.flanges:
            if f"{c.name}.{f}" not in flange_loc:
                errors.add(("components", c.index), f"flange {c.name}.{f} is open: connect it")
    return nodes, flange_loc


def _experiment(raw: Any, errors: _Errors, res: _Resolver) -> ExperimentSetup:
    if not isinstance(raw, dict):
        errors.add(("experiment",), "experiment must be an object {stop_time, tolerance, interval}")
        return ExperimentSetup()
    specs = {"stop_time": Param("stop_time", "s", 2.0, "", min=0.0, min_exclusive=True, max=MAX_STOP_TIME),
             "tolerance": Param("tolerance", "1", 1e-6, "", min=1e-10, max=1e-2),
             "interval": Param("interval", "s", 1e-3, "", min=MIN_INTERVAL, max=MAX_STOP_TIME)}
    for key in raw:
        if key not in specs:
            errors.add(("experiment", key), "unknown field; valid: stop_time, tolerance, interval")
    v = {}
    for key, spec in specs.items():
        value = raw.get(key, spec.default)
        v[key] = None if isinstance(value, str) else res.number(value, spec, ("experiment", key))
        if isinstance(value, str):
            errors.add(("experiment", key), "must be a number")
    if None in v.values():
        return ExperimentSetup()
    setup = ExperimentSetup(**v)
    if setup.points() > MAX_OUTPUT_POINTS:
        errors.add(("experiment", "interval"), f"stop_time/interval gives {setup.points()} points per output; "
                                               f"at most {MAX_OUTPUT_POINTS}")
    return setup


def _assemble(comps: list[_Comp], nodes: _Nodes, flange_loc: dict[str, tuple], errors: _Errors):
    members: dict[str, list[tuple[_Comp, str]]] = {}
    for c in comps:
        for f in c.spec.flanges:
            members.setdefault(nodes.find(f"{c.name}.{f}"), []).append((c, f))
    of_root: dict[str, Inertia | Fixed] = {}
    for k, (root, flanges) in enumerate(members.items()):
        seen_here = {c.name: c for c, _ in flanges}
        fixed = [c for c in seen_here.values() if c.spec.type == "Fixed"]
        inertias = [c for c in seen_here.values() if c.spec.type == "Inertia"]
        if fixed:
            phis = {c.values["phi0"] for c in fixed}
            if len(phis) > 1:
                errors.add(("components", fixed[1].index, "parameters", "phi0"),
                           f"{fixed[0].name} and {fixed[1].name} are connected but fixed at different angles")
            if inertias:
                errors.add(("components", inertias[0].index),
                           f"{inertias[0].name} is connected to the fixed flange {fixed[0].name}: it cannot move")
            of_root[root] = Fixed(fixed[0].name, fixed[0].values["phi0"])
            continue
        J = sum(c.values["J"] for c in inertias)
        start = {}
        for key in ("phi", "w"):
            vals = [(c, c.values[key]) for c in inertias]
            if len({v for _, v in vals}) > 1:
                c2 = vals[1][0]
                errors.add(("components", c2.index, "parameters", key),
                           f"{vals[0][0].name} and {c2.name} are rigidly connected but start with different {key}")
            start[key] = vals[0][1] if vals else 0.0
        # the body is named after its (first) Inertia, so a Result reads like the document: res.w("engine")
        of_root[root] = Inertia(inertias[0].name if inertias else f"node:{k}", J, phi=start["phi"], w=start["w"])
    if errors.items:
        return None, None, None
    body = {f"{c.name}.{f}": of_root[nodes.find(f"{c.name}.{f}")] for c in comps for f in c.spec.flanges}
    parts: dict[str, Any] = {}
    solver: list[Any] = [b for b in of_root.values() if isinstance(b, Inertia)]
    for c in comps:
        v, t = c.values, c.spec.type
        fl = [body[f"{c.name}.{f}"] for f in c.spec.flanges]
        if len(fl) == 2 and not c.spec.rigid and fl[0] is fl[1]:
            errors.add(("components", c.index), f"both flanges of {c.name} are connected to the same node "
                                                "(it is short-circuited)")
            continue
        if t in ("ConstantTorque", "Torque", "QuadraticSpeedDependentTorque") and isinstance(fl[0], Fixed):
            errors.add(("components", c.index), f"the source {c.name} drives a fixed flange")
            continue
        if t == "IdealGear":
            part = IdealGear(c.name, fl[0], fl[1], ratio=v["ratio"])
        elif t == "TorqueSensor":  # a rigid cut whose torque is a gear's of ratio 1 (flange_a.tau = -flange_b.tau)
            part = IdealGear(c.name, fl[0], fl[1], ratio=1.0)
        elif t == "SpringDamper":
            part = SpringDamper(c.name, fl[0], fl[1], c=v["c"], d=v["d"], phi_rel0=v["phi_rel0"])
        elif t == "ElastoBacklash":
            part = ElastoBacklash(c.name, fl[0], fl[1], c=v["c"], d=v["d"], backlash=v["b"], phi_rel0=v["phi_rel0"])
        elif t in ("Clutch", "Brake"):
            # a Brake is a clutch from its flange to the ground (its support); tau and w_rel change sign (outputs)
            other = fl[1] if t == "Clutch" else Fixed(f"{c.name}:support")
            if t == "Brake" and isinstance(fl[0], Fixed):
                errors.add(("components", c.index), f"the brake {c.name} acts on a fixed flange")
                continue
            part = Clutch(c.name, fl[0], other, fn_max=v["fn_max"], mu=v["mu_pos"], cgeo=v["cgeo"], peak=v["peak"],
                          f_normalized=v["normal_force"])
        elif t == "Differential":
            if len({id(b) for b in fl}) < 3:
                errors.add(("components", c.index), f"the flanges of the differential {c.name} must be on three "
                                                    "different nodes")
                continue
            part = Differential(c.name, fl[0], fl[1], fl[2])
        elif t == "ConstantTorque":
            part = Torque(c.name, fl[0], Constant(v["tau_constant"]))
        elif t == "Torque":
            part = Torque(c.name, fl[0], v["tau"])
        elif t == "QuadraticSpeedDependentTorque":
            part = QuadraticSpeedDependentTorque(c.name, fl[0], v["tau_nominal"], v["w_nominal"], v["TorqueDirection"])
        else:  # Inertia, Fixed, SpeedSensor: nodes, no part
            continue
        parts[c.name] = part
        solver.append(part)
    _massless_nodes(comps, body, parts, errors)
    if errors.items:
        return None, None, None
    try:
        model = Model(solver)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            mode = model._compile(tuple(FORWARD for _ in model.clutches))  # gear loops, massless groups
    except (ModelError, ValueError) as err:
        errors.add(("connections",), f"the network cannot be simulated: {err}")
        return None, None, None
    r = np.abs(mode.ratios)
    if not (np.all(np.isfinite(mode.M)) and np.all(r[r > 0] <= MAX_RATIO) and np.all(r[r > 0] >= 1 / MAX_RATIO)):
        errors.add(("connections",), f"the gears in series multiply to a ratio beyond {MAX_RATIO:g} (or below its "
                                     "inverse): the speeds would differ by more than the numbers can hold")
        return None, None, None
    return model, body, parts


def _massless_nodes(comps: list[_Comp], body: dict[str, Any], parts: dict[str, Any], errors: _Errors) -> None:
    """Each body without inertia must be tied rigidly (gears, torque sensors) to one with inertia or to the
    ground: a sliding clutch, a spring or a source on a massless node would need an infinite acceleration."""
    group = _Nodes()
    for b in body.values():
        group.add(str(id(b)))
    for c in comps:
        if c.spec.type in ("IdealGear", "TorqueSensor", "Differential") and c.name in parts:
            first = c.spec.flanges[0]  # (a differential: the solver checks the inertia of each motion)
            for f in c.spec.flanges[1:]:
                group.join(str(id(body[f"{c.name}.{first}"])), str(id(body[f"{c.name}.{f}"])))
    heavy = {group.find(str(id(b))) for b in body.values() if isinstance(b, Fixed) or b.J > 0}
    reported = set()
    for c in comps:
        for f in c.spec.flanges:
            root = group.find(str(id(body[f"{c.name}.{f}"])))
            if root in heavy or root in reported:
                continue
            reported.add(root)
            here = [f"{c2.name}.{f2}" for c2 in comps for f2 in c2.spec.flanges
                    if group.find(str(id(body[f"{c2.name}.{f2}"]))) == root]
            sources = sorted({r.split(".")[0] for r in here if _comp(comps, r).spec.type in
                              ("ConstantTorque", "Torque", "QuadraticSpeedDependentTorque")})
            if len(sources) >= 2:
                why = f"two sources ({', '.join(sources)}) drive one massless node"
            else:
                why = "a node without inertia"
            errors.add(("components", c.index), f"{why}: the flanges {', '.join(here[:8])} have no Inertia and are "
                                                 "not tied rigidly to one: connect an Inertia there")


def _comp(comps: list[_Comp], ref: str) -> _Comp:
    name = ref.split(".")[0]
    return next(c for c in comps if c.name == name)


def _outputs(raw: Any, comps: list[_Comp], body: dict[str, Any], parts: dict[str, Any], errors: _Errors):
    by_name = {c.name: c for c in comps}
    if raw is None:  # default: every inertia's speed and every part's torque
        raw = [f"{c.name}.w" for c in comps if c.spec.type == "Inertia"] + \
              [f"{c.name}.tau" for c in comps if c.name in parts]
    if not isinstance(raw, list) or len(raw) > MAX_OUTPUTS:
        errors.add(("outputs",), f"must be a list of at most {MAX_OUTPUTS} names \"component.variable\"")
        return []
    out, seen = [], set()
    for k, ref in enumerate(raw):
        if not isinstance(ref, str) or ref.count(".") != 1:
            errors.add(("outputs", k), "an output is \"component.variable\", e.g. \"engine.w\"")
            continue
        cname, var = ref.split(".")
        c = by_name.get(cname)
        if c is None:
            errors.add(("outputs", k), f"no component {cname[:40]!r}")
            continue
        spec = next((o for o in c.spec.outputs if o.name == var), None)
        if spec is None:
            valid = ", ".join(o.name for o in c.spec.outputs) or "(none)"
            errors.add(("outputs", k), f"{c.spec.type} {cname!r} has no output {var[:40]!r}; valid: {valid}")
            continue
        if ref in seen:
            continue
        seen.add(ref)
        out.append((ref, spec.unit, _getter(c, var, body, parts)))
    return out


def _getter(c: _Comp, var: str, body: dict[str, Any], parts: dict[str, Any]) -> Callable[[Result], np.ndarray]:
    t = c.spec.type
    node = body[f"{c.name}.{c.spec.flanges[0]}"]
    if var in ("w", "phi", "a") and t != "Brake" or (t == "Brake" and var == "w"):
        if isinstance(node, Fixed):
            still = node.phi0 if var == "phi" else 0.0
            return lambda r: np.full(r.t.shape, still)
        return lambda r, n=node.name, v=var: getattr(r, v)(n)
    if t == "Brake":  # a clutch from the body (a) to the ground (b): MSL's tau, w and mode are the mirror image
        if var == "tau":
            return lambda r, n=c.name: -r.tau(n)
        if var == "mode":
            return lambda r, n=c.name: np.where(np.abs(r.mode(n)) == 1, -r.mode(n), r.mode(n))
    if t == "TorqueSensor":
        return lambda r, n=c.name: -r.tau(n)
    return lambda r, n=c.name, v=var: getattr(r, v)(n)


# --------------------------------------------------------------------------------------------
# Canonical form, palette, schema
# --------------------------------------------------------------------------------------------


def canonical(document: Mapping[str, Any]) -> str:
    """Sorted-key JSON of the document without the editor's layout (what the physics depends on)."""
    stripped = dict(document)
    if isinstance(stripped.get("components"), list):
        stripped["components"] = [{k: v for k, v in c.items() if k != "layout"} if isinstance(c, dict) else c
                                  for c in stripped["components"]]
    return json.dumps(stripped, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _docstring(obj: Any, type_name: str) -> tuple[str, str]:
    """(first line, the rest as markdown) of the docstring holding the component's equations."""
    text = SENSOR_DOCS.get(type_name) if obj is None else (obj.__doc__ or "")
    lines = [ln.strip() if not ln.startswith("    ") else ln[4:] for ln in text.strip().splitlines()]
    markdown = "\n".join(lines).replace("``", "`")
    first, _, rest = markdown.partition("\n")
    return first.strip(), (rest.strip() or first.strip())


def _param_json(p: Param) -> dict[str, Any]:
    d = {"name": p.name, "unit": p.unit, "default": p.default, "description": p.description, "kind": p.kind,
         "min": p.min, "max": p.max, "min_exclusive": p.min_exclusive, "min_abs": p.min_abs}
    if p.kind == "signal":
        d["signals"] = [{"signal": s.kind, "msl": s.msl, "doc": _docstring(s.doc_of, s.kind)[0],
                         "fields": [_param_json(f) for f in s.fields]} for s in SIGNALS.values()]
    return d


def palette() -> list[dict[str, Any]]:
    """Per component type: flanges, parameters (units, defaults, ranges), outputs, equations (docstring)."""
    out = []
    for t in TYPES.values():
        doc, equations = _docstring(t.doc_of, t.type)
        if t.equations_of is not None:
            equations = _docstring(t.equations_of, t.type)[1]
        out.append({"type": t.type, "title": t.title, "icon": t.icon, "msl": t.msl, "flanges": list(t.flanges),
                    "parameters": [_param_json(p) for p in t.parameters],
                    "outputs": [{"name": o.name, "unit": o.unit, "description": o.description} for o in t.outputs],
                    "equations": equations, "doc": doc})
    return out


def _number_schema(p: Param) -> dict[str, Any]:
    num: dict[str, Any] = {"type": "number"}
    if p.min is not None:
        num["exclusiveMinimum" if p.min_exclusive else "minimum"] = p.min
    if p.max is not None:
        num["maximum"] = p.max
    return {"anyOf": [num, {"type": "string", "pattern": REF_RE.pattern}], "description": f"{p.description} ({p.unit})"}


def _param_schema(p: Param) -> dict[str, Any]:
    if p.kind == "boolean":
        return {"type": "boolean", "description": p.description}
    if p.kind == "table":
        row = {"type": "array", "minItems": 2, "maxItems": 2, "items": {"type": "number"}}
        return {"anyOf": [_number_schema(p), {"type": "array", "items": row, "minItems": 1,
                                              "maxItems": MAX_TABLE_ROWS}], "description": p.description}
    if p.kind == "signal":
        variants = [_number_schema(p)]
        for s in SIGNALS.values():
            props: dict[str, Any] = {"signal": {"const": s.kind}}
            for f in s.fields:
                props[f.name] = ({"type": "array", "maxItems": MAX_TABLE_ROWS, "items": {"type": "array"}}
                                 if f.kind == "rows" else _number_schema(f))
            variants.append({"type": "object", "properties": props, "required": ["signal"],
                             "additionalProperties": False})
        return {"anyOf": variants, "description": p.description}
    return _number_schema(p)


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a version-1 document, from the same declarations."""
    comp_variants = []
    for t in TYPES.values():
        comp_variants.append({
            "type": "object", "title": t.title,
            "properties": {"name": {"type": "string", "pattern": NAME_RE.pattern, "maxLength": MAX_NAME},
                           "type": {"const": t.type},
                           "parameters": {"type": "object", "additionalProperties": False,
                                          "properties": {p.name: _param_schema(p) for p in t.parameters}},
                           "layout": {"type": "object"}},
            "required": ["name", "type"], "additionalProperties": False})
    flange = {"type": "string", "pattern": r"^[A-Za-z_][A-Za-z0-9_]*\.[A-Za-z_]+$"}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://vdlab/schemas/rotational-model-1.json",
        "title": "vdlab rotational model document, version 1",
        "type": "object", "additionalProperties": False,
        "required": ["components"],
        "properties": {
            "schema": {"const": SCHEMA_NAME}, "version": {"const": VERSION},
            "name": {"type": "string", "maxLength": MAX_TEXT}, "description": {"type": "string", "maxLength": MAX_TEXT},
            "components": {"type": "array", "minItems": 1, "maxItems": MAX_COMPONENTS, "items": {"oneOf": comp_variants}},
            "connections": {"type": "array", "maxItems": MAX_CONNECTIONS,
                            "items": {"type": "array", "minItems": 2, "maxItems": 2, "items": flange}},
            "outputs": {"type": "array", "maxItems": MAX_OUTPUTS,
                        "items": {"type": "string", "pattern": r"^[A-Za-z_][A-Za-z0-9_]*\.[A-Za-z_]+$"}},
            "experiment": {"type": "object", "additionalProperties": False, "properties": {
                "stop_time": {"type": "number", "exclusiveMinimum": 0, "maximum": MAX_STOP_TIME},
                "tolerance": {"type": "number", "minimum": 1e-10, "maximum": 1e-2},
                "interval": {"type": "number", "minimum": MIN_INTERVAL, "maximum": MAX_STOP_TIME}}},
        },
    }


__all__ = ["SCHEMA_NAME", "VERSION", "TYPES", "SIGNALS", "ValidationError", "DocumentInvalid", "CompiledDocument",
           "ExperimentSetup", "compile_document", "canonical", "palette", "json_schema"]
