"""The component catalogue of model documents: types, parameters, signals, bounds -- declared once.

Each :class:`ComponentType` names its ``Modelica.Mechanics.Rotational`` class, flanges, parameters (unit,
default, range), outputs and the solver class whose docstring holds its equations. The validation
(:mod:`models.rotational.document`), the palette and the JSON Schema (here) and the Modelica export
(:mod:`models.rotational.modelica`) all read these declarations; nothing else lists them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Callable, Mapping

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
# The palette and the JSON Schema, from the declarations
# --------------------------------------------------------------------------------------------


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
