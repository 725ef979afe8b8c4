"""What a student reads in a lab: no pointers they cannot follow (the course paper's figures,
repository paths, test files), maths written as maths ($...$, rendered like the equations), and
one name per signal, metric, input and experiment: the name the page shows, never the id."""

from __future__ import annotations

import re

import pytest

import labs

STUDENT_LABS = ["clutch-start", "truck-braking", "handling-linear", "driveline-builder"]
POINTERS = re.compile(r"\bpaper\b|\bfig(ure)?s?\b\.? ?\d|\bKTH\b|models/|tests/|\.json\b|\.py\b", re.I)
# ASCII maths outside $...$: powers, arrows, |abs|, underscored symbols like J_2, w10, sqrt(
ASCII_MATHS = re.compile(r"\^\d|->|\|[A-Za-z_]+\||\b[A-Za-z]+_[A-Za-z0-9]+\b|\bsqrt\(|\bw\d\d\b")


def outside_maths(text: str) -> str:
    return re.sub(r"\$\$.*?\$\$|\$[^$]*\$|`[^`]*`", " ", text, flags=re.S)


def student_strings(lab) -> list[tuple[str, str]]:
    out = []
    for name, text in lab.texts().items():
        if name != "teachers":
            out.append((f"text:{name}", text))
    for t in lab.tasks:
        out.append((f"task:{t.id}", t.prompt))
        if t.hint:
            out.append((f"task:{t.id}:hint", t.hint))
    for d in lab.diagram:
        out.append((f"diagram:{d['id']}", d["label"]))
    for e in lab.experiments:
        out += [(f"plot:{p.id}", p.title) for p in e.plots]
        out += [(f"signal:{s.name}", s.label) for s in e.signals]
        out += [(f"metric:{m.name}", m.label) for m in e.metrics]
    return out


@pytest.mark.parametrize("lab_id", STUDENT_LABS)
def test_no_pointers_a_student_cannot_follow(lab_id):
    bad = [(where, m.group(0)) for where, text in student_strings(labs.registry()[lab_id])
           for m in [POINTERS.search(outside_maths(text))] if m]
    assert not bad, bad


@pytest.mark.parametrize("lab_id", STUDENT_LABS)
def test_prompts_and_labels_write_maths_as_maths(lab_id):
    lab = labs.registry()[lab_id]
    strings = [(w, s) for w, s in student_strings(lab) if w.split(":")[0] in ("task", "diagram", "plot")]
    bad = [(where, m.group(0)) for where, text in strings for m in [ASCII_MATHS.search(outside_maths(text))] if m]
    assert not bad, bad


@pytest.mark.parametrize("lab_id", STUDENT_LABS)
def test_texts_name_things_as_the_page_shows_them(lab_id):
    """A `code` span in the text may not be an id the page never shows (signals, metrics, inputs,
    parameters and experiments appear by label or title)."""
    lab = labs.registry()[lab_id]
    ids = {e.id for e in lab.experiments} | set(lab.parameters.model_fields)
    for e in lab.experiments:
        ids |= {s.name for s in e.signals} | {m.name for m in e.metrics} | set(e.inputs.model_fields)
    texts = {k: v for k, v in lab.texts().items() if k != "teachers"}
    used = sorted({c for text in texts.values() for c in re.findall(r"`([^`]+)`", text) if c in ids})
    assert not used, used


def test_clutch_series_labels_are_the_declared_labels():
    lab = labs.registry()["clutch-start"]
    exp = lab.experiment("vehicle-start")
    declared = {s.name: s.label for s in exp.signals}
    res = lab.run("vehicle-start", {}, {"duration": 0.5})
    shown = {s.name: s.label for d in res.datasets for s in d.series}
    assert {k: v for k, v in shown.items() if k in declared and v != declared[k]} == {}


def test_clutch_messages_and_notes_write_maths_as_maths():
    lab = labs.registry()["clutch-start"]
    res = lab.run("vehicle-start", {}, {"with_backlash": True, "clutch_ramp_time": 0.3, "duration": 1.5})
    strings = list(res.messages) + [m.note for m in res.metrics.values() if m.note]
    bad = [(s, m.group(0)) for s in strings for m in [ASCII_MATHS.search(outside_maths(s))] if m]
    assert not bad, bad
