"""Modelica source out and back (issue 23.5): golden .mo files, the Modelica grammar, the round trip."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
from antlr4 import CommonTokenStream, InputStream
from antlr4.error.ErrorListener import ErrorListener
from modelica_builder.modelica_parser.modelicaLexer import modelicaLexer
from modelica_builder.modelica_parser.modelicaParser import modelicaParser

from labs.clutch_start import ClutchStartParameters, model_parameters, reference_startup_document
from labs.driveline_builder import baseline_document
from models.rotational.document import DocumentInvalid, compile_document
from models.rotational.modelica import explicit, from_modelica, to_modelica
from tests.models.test_model_document import coupled_clutches_document

GOLDEN = Path(__file__).with_name("golden")
VALUES = model_parameters(ClutchStartParameters())


class _Strict(ErrorListener):
    def syntaxError(self, recognizer, offending, line, column, msg, e):  # noqa: N802 - ANTLR's name
        raise SyntaxError(f"line {line}:{column}: {msg}")


def parse_modelica(text: str):
    """Parse with the Modelica 3 grammar of modelica-builder (ANTLR); any syntax error raises."""
    lexer = modelicaLexer(InputStream(text))
    lexer.removeErrorListeners()
    lexer.addErrorListener(_Strict())
    parser = modelicaParser(CommonTokenStream(lexer))
    parser.removeErrorListeners()
    parser.addErrorListener(_Strict())
    return parser.stored_definition()


def laid_out(document):
    doc = copy.deepcopy(document)
    for k, c in enumerate(doc["components"]):
        c["layout"] = {"x": 60.0 * k, "y": 40.0}
    return doc


CASES = {
    "baseline": lambda: laid_out(baseline_document()),
    "startup": lambda: laid_out(reference_startup_document(ClutchStartParameters())),
}


@pytest.mark.parametrize("name", list(CASES))
def test_export_equals_the_reviewed_golden_file(name):
    text = to_modelica(CASES[name](), VALUES)
    golden = (GOLDEN / f"{name}.mo").read_text()
    assert text == golden, f"regenerate and review tests/models/golden/{name}.mo"


@pytest.mark.parametrize("name", list(CASES))
def test_golden_files_parse_with_the_modelica_grammar(name):
    tree = parse_modelica((GOLDEN / f"{name}.mo").read_text())
    assert tree.getText().startswith("model")


def test_the_grammar_rejects_what_is_not_modelica():
    with pytest.raises(SyntaxError):
        parse_modelica("model X Real x end X;")


@pytest.mark.parametrize("make", [*CASES.values(), coupled_clutches_document], ids=[*CASES, "coupled_clutches"])
def test_round_trip_document_modelica_document(make):
    doc = make()
    text = to_modelica(doc, VALUES)
    parse_modelica(text)
    back = from_modelica(text)
    assert back == explicit(doc)
    assert to_modelica(back, VALUES) == text
    compile_document(back, VALUES)  # and it still runs


def test_import_of_something_else_names_the_line():
    with pytest.raises(DocumentInvalid) as err:
        from_modelica("model X\n  Modelica.Mechanics.Translational.Components.Mass m(m = 1);\nequation\nend X;\n")
    assert err.value.errors[0].loc == ("line 2",) and "not a class this importer reads" in err.value.errors[0].message


def test_a_differential_is_an_ideal_planetary_and_comes_back():
    from tests.models.test_model_document import differential_document

    doc = differential_document()
    text = to_modelica(doc)
    parse_modelica(text)
    assert "Modelica.Mechanics.Rotational.Components.IdealPlanetary diff(ratio = -2.0)" in text
    assert "connect(case.flange_b, diff.ring);" in text and "connect(diff.sun, left.flange_a);" in text
    assert from_modelica(text) == explicit(doc)
