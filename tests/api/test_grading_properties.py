"""Property-based tests of the answer parser and grader (issue 19).

For any finite reference and tolerance, a parsed answer grades correct exactly when
|value - reference| <= tolerance(reference) -- an allowed distance that comes from the reference and
the tolerance settings alone -- and nothing non-finite ever grades correct: an answer that would be
infinite after parsing or unit conversion is a ParseError instead.
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from backend.grading import ParseError, grade_numeric, parse_answer, tolerance, within

# no example database: nothing written into the work tree, every run the same bounded work
PROPERTY = settings(max_examples=200, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])

finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)
references = st.one_of(finite, st.floats(min_value=-1e6, max_value=1e6, allow_nan=False), st.just(0.0))
rtols = st.one_of(st.floats(min_value=0.0, max_value=1.0), st.sampled_from([0.0, 0.01, 0.02, 0.05]))
atols = st.one_of(st.floats(min_value=0.0, max_value=1e6), st.just(0.0))


def _texts(value: float):
    """Ways a person (or a JSON client) sends ``value`` for a task in N."""
    return st.sampled_from([
        value, repr(value), f"{value!r} N", repr(value).replace(".", ","), f"{value / 1000!r} kN",
        f"{value * 1000!r} mN", f"{value:.6g}", f"{value:.3e}".replace("e", "E"),
    ])


@st.composite
def graded_cases(draw):
    t, rtol, atol = draw(references), draw(rtols), draw(atols)
    tol = max(atol, rtol * abs(t))
    # around the edge of the tolerance most of the time, anything finite otherwise
    near = t + draw(st.floats(min_value=-3.0, max_value=3.0)) * (tol if tol > 0 else 1.0)
    value = draw(st.one_of(st.just(near), finite))
    return t, rtol, atol, draw(_texts(value))


@PROPERTY
@given(graded_cases())
def test_correct_iff_within_the_tolerance_of_the_reference(case):
    t, rtol, atol, text = case
    try:
        value = parse_answer(text, "N")
    except ParseError:
        return  # an unreadable or overflowing answer is refused (a 422), never graded
    assert value is not None and math.isfinite(value)
    correct = grade_numeric(value, t, rtol, atol, "N")["correct"]
    assert correct is (abs(value - t) <= tolerance(t, rtol, atol))
    # the allowed distance is the textbook one, up to a few ulps of rounding at the edge
    textbook = max(atol, rtol * abs(t))
    if abs(value - t) <= textbook:
        assert correct
    if abs(value - t) > textbook + 16 * 2.220446049250313e-16 * max(abs(t), textbook):
        assert not correct
    # a number sent as its own repr reads back exactly: the reference itself is always correct
    assert grade_numeric(parse_answer(repr(t), "N"), t, rtol, atol, "N")["correct"]


@PROPERTY
@given(references, rtols, atols, st.floats(min_value=-1e300, max_value=1e300))
def test_the_allowed_distance_does_not_depend_on_the_answer(t, rtol, atol, s):
    # the same reference and settings: one distance, however far off (or huge) the answer is
    assert within(s, t, rtol, atol) is (abs(s - t) <= tolerance(t, rtol, atol))


@PROPERTY
@given(references, rtols, atols, st.sampled_from([math.inf, -math.inf, math.nan]))
def test_non_finite_never_grades_correct(t, rtol, atol, s):
    # every example non-finite (drawn from floats, most were finite and skipped)
    assert not grade_numeric(s, t, rtol, atol, "N")["correct"]
    assert not within(s, t, rtol, atol)


@PROPERTY
@given(st.floats(min_value=1.0, max_value=1e308), st.sampled_from(["km", "Mm", "Gm", "mile"]))
def test_an_answer_is_finite_or_refused(mantissa, unit):
    try:
        value = parse_answer(f"{mantissa!r} {unit}", "mm")
    except ParseError as exc:
        assert "finite" in str(exc)
    else:
        assert math.isfinite(value)
