"""Model answers: a task whose answer is a model document, graded by what the model does.

The grader simulates the student's document with the student's own parameters (its ``"$name"``
values) over the reference model's experiment, measures the declared outputs (lock-up time, speed at
lock-up, shuffle frequency, shunt...) on both, and compares them within each output's tolerance. The
feedback says which output is off and by how much and, when something is off, how the model differs
from the reference (components missing or extra, connections between other kinds of parts).

The measurement of a document with given parameters is cached (its canonical form and the parameter
values are the key), so a re-submitted model, and the reference model of every submission of one
student, cost no second simulation.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Callable, Mapping

from labs.base import DesignGrade
from models.rotational import ModelError, Result
from models.rotational.document import CompiledDocument, DocumentInvalid, canonical, compile_document

Measure = Callable[[CompiledDocument, Result], dict[str, float | None]]


@dataclass(frozen=True)
class OutputCheck:
    """One output compared with the reference's: correct iff ``|s - r| <= max(atol, rtol*|r|)``."""

    name: str
    label: str
    unit: str
    rtol: float
    atol: float = 0.0


@dataclass(frozen=True)
class ModelTask:
    """What a model task needs: the ``"$name"`` values of a parameter set, the reference document of a
    parameter set, how to measure a simulated model, and the outputs to compare."""

    parameters: Callable[[Any], dict[str, float]]
    reference: Callable[[Any], dict[str, Any]]
    measure: Measure
    checks: tuple[OutputCheck, ...]
    default_parameters: Mapping[str, float]

    def parse(self, document: Any) -> dict[str, Any]:
        """The document as stored with the submission (raises DocumentInvalid naming every problem)."""
        compile_document(document, self.default_parameters)
        return json.loads(canonical(document))

    def grade(self, p: Any, document: dict[str, Any], reference_document: dict[str, Any] | None = None) -> DesignGrade:
        values = self.parameters(p)
        reference = reference_document or self.reference(p)
        experiment = reference.get("experiment", {})
        # measured on the solver's result, so the recorded outputs do not matter (and are not asked for)
        key = json.dumps(values, sort_keys=True)
        ref = measured(canonical({**reference, "outputs": []}), key, self.measure)
        mine = measured(canonical({**document, "experiment": experiment, "outputs": []}), key, self.measure)
        checks: list[dict[str, Any]] = []
        if "error" in mine:
            checks.append({"name": "simulation", "passed": False, "weight": 1.0,
                           "detail": f"your model could not be simulated with your parameters: {mine['error']}"})
        else:
            for c in self.checks:
                if ref.get(c.name) is None:
                    continue  # the reference has no such output (e.g. no shunt without backlash)
                checks.append(_compare(c, mine.get(c.name), ref[c.name]))
        score = sum(c["weight"] for c in checks if c["passed"]) / max(sum(c["weight"] for c in checks), 1e-12)
        if score < 1.0 - 1e-9:
            checks += [{"name": "structure", "passed": False, "weight": 0.0, "detail": line}
                       for line in structure_differences(document, reference)]
        return DesignGrade(score=score, checks=checks)


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _compare(c: OutputCheck, value: float | None, reference: float) -> dict[str, Any]:
    tol = max(c.atol, c.rtol * abs(reference))
    if value is None:
        return {"name": c.name, "passed": False, "weight": 1.0,
                "detail": f"{c.label}: your model has none (the reference model's is {_fmt(reference)} {c.unit})"}
    ok = abs(value - reference) <= tol
    off = (value - reference) / abs(reference) * 100 if reference else float("inf")
    detail = (f"{c.label}: {_fmt(value)} {c.unit}, as the reference model" if ok else
              f"{c.label}: yours {_fmt(value)} {c.unit}, the reference model's {_fmt(reference)} {c.unit} "
              f"(off by {off:+.1f} %; tolerance {c.rtol * 100:g} %)")
    return {"name": c.name, "passed": ok, "weight": 1.0, "detail": detail}


_SIMULATIONS = [0]  # simulations run by measured() (what the cache saves; read by tests)


@lru_cache(maxsize=256)
def measured(document_json: str, parameters_json: str, measure: Measure) -> dict[str, Any]:
    """The outputs of one document with one parameter set (or {"error": why})."""
    _SIMULATIONS[0] += 1
    try:
        built = compile_document(json.loads(document_json), json.loads(parameters_json))
        e = built.experiment
        res = built.model.simulate(e.stop_time, dt_out=e.interval, rtol=e.tolerance, atol=e.atol)
    except (DocumentInvalid, ModelError) as err:
        return {"error": str(err)[:300]}
    return measure(built, res)


def simulations_run() -> int:
    return _SIMULATIONS[0]


_NOT_STRUCTURE = {"SpeedSensor", "TorqueSensor"}


def _kinds(document: Mapping[str, Any]) -> dict[str, str]:
    return {c.get("name"): c.get("type") for c in document.get("components", []) if isinstance(c, Mapping)}


def _a(kind: str) -> str:
    return ("an " if kind[:1] in "AEIOU" else "a ") + kind


def structure_differences(document: Mapping[str, Any], reference: Mapping[str, Any]) -> list[str]:
    """How the student's model differs from the reference: components by type, connections by the types
    they join (names are the student's own, so only kinds are compared)."""
    lines = []
    mine, ref = _kinds(document), _kinds(reference)
    have = Counter(t for t in mine.values() if t not in _NOT_STRUCTURE)
    want = Counter(t for t in ref.values() if t not in _NOT_STRUCTURE)
    for t in sorted(set(have) | set(want)):
        if have[t] < want[t]:
            lines.append(f"missing component: the reference model has {want[t]} {t}, yours {have[t]}")
        elif have[t] > want[t]:
            lines.append(f"extra component: yours has {have[t]} {t}, the reference model {want[t]}")

    def pairs(doc, kinds):
        out = Counter()
        for pair in doc.get("connections", []):
            if isinstance(pair, list) and len(pair) == 2 and all(isinstance(x, str) for x in pair):
                a, b = (kinds.get(x.split(".")[0], "?") for x in pair)
                out[tuple(sorted((a, b)))] += 1
        return out

    p_mine, p_ref = pairs(document, mine), pairs(reference, ref)
    for pair in sorted(set(p_ref) - set(p_mine)):
        lines.append(f"connection: the reference model connects {_a(pair[0])} to {_a(pair[1])}; yours does not")
    for pair in sorted(set(p_mine) - set(p_ref)):
        lines.append(f"connection: yours connects {_a(pair[0])} to {_a(pair[1])}; the reference model does not")
    return lines[:8]
