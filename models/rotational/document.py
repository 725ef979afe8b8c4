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

The component types are declared once, in :data:`models.rotational.catalog.TYPES` (parameters with
units, defaults and ranges, flanges, outputs, and the solver class whose docstring holds the
equations); the palette, the JSON Schema and the validation all read that declaration.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from models.rotational.catalog import (
    ATOL_FRACTION,
    MAX_COMPONENTS,
    MAX_CONNECTIONS,
    MAX_DEPTH,
    MAX_NAME,
    MAX_NODES,
    MAX_OUTPUT_POINTS,
    MAX_OUTPUTS,
    MAX_RATIO,
    MAX_ABS,
    MAX_STOP_TIME,
    MAX_TABLE_ROWS,
    MAX_TEXT,
    MIN_INTERVAL,
    MODELICA_KEYWORDS,
    NAME_RE,
    REF_RE,
    SCHEMA_NAME,
    SIGNALS,
    TYPES,
    VERSION,
    ComponentType,
    Param,
)
from models.rotational.components import (
    Clutch,
    Constant,
    Differential,
    ElastoBacklash,
    Fixed,
    IdealGear,
    Inertia,
    QuadraticSpeedDependentTorque,
    Signal,
    SpringDamper,
    Torque,
)
from models.rotational.solver import FORWARD, STUCK, Model, ModelError, Result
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
    modes = [mode]
    if model.clutches:  # every clutch stuck joins the groups the gears make: their ratios multiply too
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                modes.append(model._compile(tuple(STUCK for _ in model.clutches)))
        except (ModelError, ValueError):
            pass  # a clutch that can never stick (it would lock gears of other ratios): that mode never comes
    if not all(_ratios_hold(m) for m in modes):
        errors.add(("connections",), f"the gears in series multiply to a ratio beyond {MAX_RATIO:g} (or below its "
                                     "inverse): the speeds would differ by more than the numbers can hold")
        return None, None, None
    return model, body, parts


def _ratios_hold(mode) -> bool:
    """The speed ratio between any two bodies a mode ties together stays within MAX_RATIO (compared with
    each other, not with the group's root: a root in the middle of a gear train halves the exponent)."""
    if not np.all(np.isfinite(mode.M)):
        return False
    for members in mode.groups:
        r = np.abs(mode.ratios[members])
        r = r[r > 0]
        if r.size and not (np.all(np.isfinite(r)) and r.max() / r.min() <= MAX_RATIO):
            return False
    return True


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
# Canonical form
# --------------------------------------------------------------------------------------------


def canonical(document: Mapping[str, Any]) -> str:
    """Sorted-key JSON of the document without the editor's layout (what the physics depends on)."""
    stripped = dict(document)
    if isinstance(stripped.get("components"), list):
        stripped["components"] = [{k: v for k, v in c.items() if k != "layout"} if isinstance(c, dict) else c
                                  for c in stripped["components"]]
    return json.dumps(stripped, sort_keys=True, separators=(",", ":"), allow_nan=False)


__all__ = ["ValidationError", "DocumentInvalid", "CompiledDocument", "ExperimentSetup", "compile_document", "canonical"]
