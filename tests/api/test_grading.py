"""Answer parsing and grading (backend.grading): tolerance edges, units, decimal comma, hints.

Also defines FAKE_LAB, the small lab the parameter-set, assignment and export tests use (the real
labs change under us while they are being written): three parameters (one hidden), two numeric
tasks (one whose answer may not exist) and a design task with partial credit.
"""

from __future__ import annotations

import math
import re

import pytest
from pydantic import BaseModel, ConfigDict, Field

from backend.grading import (
    AnswersInvalid,
    ParseError,
    grade_numeric,
    grade_submission,
    parse_answer,
    parse_number,
    tolerance_for,
    within,
)
from labs.base import DesignGrade, Lab, ParameterSet, Task, param

# --------------------------------------------------------------------------------------------
# the fake lab (imported by the other test modules of this package)
# --------------------------------------------------------------------------------------------

G = 9.81


class FakeParams(ParameterSet):
    mass: float = param(1500.0, unit="kg", description="vehicle mass", gt=0, le=50_000, gen=(1000, 2000, 10))
    speed: float = param(20.0, unit="m/s", description="initial speed", ge=0, le=60, gen=(10, 24, 0.5))
    friction: float = param(0.7, unit="-", description="tyre-road friction", gt=0, le=1.5, gen=(0.5, 0.9, 0.01),
                            hidden=True)


class FakeDesign(BaseModel):
    model_config = ConfigDict(extra="forbid")
    gain: float = Field(gt=0, allow_inf_nan=False)
    margin: float = Field(ge=0, allow_inf_nan=False)


def brake_force(p: FakeParams) -> float:
    return p.mass * p.friction * G


def stop_time(p: FakeParams) -> float | None:
    # "the vehicle never stops in the test" above 25 m/s: the answer does not exist
    return None if p.speed > 25 else p.speed / (p.friction * G)


def grade_fake_design(p: FakeParams, d: FakeDesign) -> DesignGrade:
    target = p.mass / 100
    gain_ok = abs(d.gain - target) <= 0.1 * target
    margin_ok = d.margin >= 0.5
    checks = [
        {"name": "gain", "passed": gain_ok, "weight": 2, "detail": f"gain within 10 % of {target:g}"},
        {"name": "margin", "passed": margin_ok, "weight": 1, "detail": "margin at least 0.5"},
    ]
    return DesignGrade(score=(2 * gain_ok + margin_ok) / 3, checks=checks)


FAKE_LAB = Lab(
    id="fake-lab",
    title="Fake braking lab",
    summary="A tiny lab for the platform tests",
    version="7",
    parameters=FakeParams,
    experiments=[],
    tasks=[
        Task(id="brake_force", prompt="Maximum braking force?", unit="N", rtol=0.01, atol=0.0, reference=brake_force),
        Task(id="stop_time", prompt="Time to stop?", unit="s", rtol=0.02, atol=0.05, reference=stop_time),
        Task(id="design", prompt="Choose gain and margin", kind="design", design_inputs=FakeDesign,
             grade_design=grade_fake_design, weight=2.0),
    ],
)

PARAMS = {"mass": 1500.0, "speed": 20.0, "friction": 0.7}
REFS = FAKE_LAB.reference_answers(PARAMS)


@pytest.fixture
def fake_lab(monkeypatch):
    monkeypatch.setattr("labs.registry", lambda: {FAKE_LAB.id: FAKE_LAB})
    return FAKE_LAB


# --------------------------------------------------------------------------------------------
# the tolerance rule
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("s, correct", [
    (100.99, True),   # just inside
    (101.0, True),    # exactly at the edge
    (99.0, True),     # the edge below
    (101.01, False),  # just outside
    (98.99, False),
])
def test_rtol_edges(s, correct):
    assert grade_numeric(s, 100.0, rtol=0.01, atol=0.0)["correct"] is correct


def test_edge_survives_float_rounding():
    # |0.303 - 0.3| is 0.0030000000000000027 in binary floating point: still on the edge
    assert grade_numeric(0.303, 0.3, 0.01, 0.0)["correct"]
    assert grade_numeric(0.297, 0.3, 0.01, 0.0)["correct"]
    assert not grade_numeric(0.30301, 0.3, 0.01, 0.0)["correct"]


@pytest.mark.parametrize("s, correct", [(0.05, True), (-0.05, True), (0.0499, True), (0.0501, False)])
def test_atol_branch_when_reference_is_zero(s, correct):
    assert grade_numeric(s, 0.0, rtol=0.01, atol=0.05, unit="s")["correct"] is correct


def test_atol_wins_when_larger_than_rtol_times_t():
    # max(atol, rtol*|t|): rtol*|t| = 0.01, atol = 0.5
    assert grade_numeric(1.5, 1.0, 0.01, 0.5)["correct"]
    assert not grade_numeric(1.51, 1.0, 0.01, 0.5)["correct"]
    # and rtol when it is the larger one
    assert grade_numeric(1010.0, 1000.0, 0.01, 0.5)["correct"]
    assert not grade_numeric(1010.6, 1000.0, 0.01, 0.5)["correct"]


def test_tolerance_is_relative_to_the_true_value():
    # asymmetric like PrairieLearn: s=90.9 vs t=100 is within 10 % of t (9.1 <= 10), while
    # s=100 vs t=90.9 is not (9.1 > 9.09)
    assert within(90.9, 100.0, 0.1, 0.0)
    assert not within(100.0, 90.9, 0.1, 0.0)


def test_feedback_percent_and_direction():
    assert grade_numeric(101.0, 100.0, 0.01, 0.0)["feedback"] == "correct"
    g = grade_numeric(112.0, 100.0, 0.01, 0.0)
    assert g["feedback"] == "off by 12 % (too high)" and g["score"] == 0.0
    assert grade_numeric(-88.0, -100.0, 0.01, 0.0)["feedback"] == "off by 12 % (too high)"
    assert grade_numeric(50.0, 100.0, 0.01, 0.0)["feedback"] == "off by 50 % (too low)"


def test_feedback_absolute_for_zero_reference():
    g = grade_numeric(0.5, 0.0, 0.01, 0.1, unit="N")
    assert not g["correct"]
    assert g["feedback"].startswith("off by 0.5 N")


# --------------------------------------------------------------------------------------------
# hints for typical slips
# --------------------------------------------------------------------------------------------


def _hints(s, t, unit="", rtol=0.01):
    return " | ".join(grade_numeric(s, t, rtol, 0.0, unit)["hints"])


def test_hint_wrong_sign():
    assert "sign" in _hints(-100.0, 100.0)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6, -1, -2, -3, -4, -5, -6])
def test_hint_powers_of_ten(n):
    assert f"10^{n}" in _hints(123.4 * 10.0**n, 123.4, unit="m")


def test_hint_n_vs_kn():
    assert "N vs kN" in _hints(15.0, 15000.0, unit="N")
    assert "N vs kN" in _hints(15000.0, 15.0, unit="kN")
    assert "N vs kN" not in _hints(15.0, 15000.0, unit="m")


def test_hint_rpm_vs_rad_s():
    assert "rpm vs rad/s" in _hints(150.0 * 60 / (2 * math.pi), 150.0, unit="rad/s")
    assert "rpm vs rad/s" in _hints(1500.0 * 2 * math.pi / 60, 1500.0, unit="rpm")


def test_hint_kmh_vs_ms():
    assert "km/h vs m/s" in _hints(20.0 * 3.6, 20.0, unit="m/s")
    assert "km/h vs m/s" in _hints(72.0 / 3.6, 72.0, unit="km/h")


def test_hint_degrees_vs_radians():
    assert "degrees vs radians" in _hints(30.0, math.radians(30.0), unit="rad")
    assert "degrees vs radians" in _hints(math.radians(30.0), 30.0, unit="deg")


def test_hint_g_vs_ms2():
    assert "g vs m/s²" in _hints(0.8, 0.8 * 9.81, unit="m/s^2")
    assert "g vs m/s²" in _hints(0.8 * 9.81, 0.8, unit="m/s²")
    # only where the unit is an acceleration (issue 19): a plain number, a speed or a force has no g slip
    for unit in ("-", "m/s", "N"):
        assert "g vs m/s²" not in _hints(0.8 * 9.81, 0.8, unit=unit)


def test_hint_sign_and_factor_together():
    h = _hints(-20.0 * 3.6, 20.0, unit="m/s")
    assert "km/h vs m/s" in h and "opposite" in h


def test_no_hints_for_a_plain_miss_or_a_correct_answer():
    assert _hints(112.0, 100.0) == ""
    assert _hints(100.0, 100.0) == ""


# --------------------------------------------------------------------------------------------
# parsing numbers as people type them
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("raw, value", [
    ("12.5", 12.5), ("12,5", 12.5), ("  12.5  ", 12.5), ("+4", 4.0), (".5", 0.5), (",5", 0.5),
    ("1.2e3", 1200.0), ("1,2E-3", 0.0012), ("1.2 e 3", 1200.0), ("1.5×10^3", 1500.0), ("2*10^-2", 0.02),
    ("−3", -3.0), ("\u22123,5", -3.5), ("–3", -3.0),
    ("12 500", 12500.0), ("12\u00a0500", 12500.0), ("12\u202f500,25", 12500.25), ("1 234 567", 1234567.0),
    ("1,234.5", 1234.5), ("1.234,5", 1234.5), ("1,234,567", 1234567.0),
    (12.5, 12.5), (3, 3.0), (-0.0, 0.0),
])
def test_numbers(raw, value):
    assert parse_answer(raw, "N") == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize("raw, unit, value", [
    ("45 km/h", "m/s", 12.5),
    ("45km/h", "m/s", 12.5),
    ("1500 rpm", "rad/s", 1500 * 2 * math.pi / 60),
    ("12 kN", "N", 12000.0),
    ("12,5 kN", "N", 12500.0),
    ("3 N", "kN", 0.003),
    ("30 deg", "rad", math.radians(30)),
    ("30°", "rad", math.radians(30)),
    ("2,5 t", "kg", 2500.0),
    ("1 500 g", "kg", 1.5),       # gram when a mass is wanted
    ("0,8 g", "m/s^2", 0.8 * 9.80665),  # standard gravity when an acceleration is wanted
    ("250 ms", "s", 0.25),
    ("1.2 kNm", "Nm", 1200.0),
    ("5 m/s²", "m/s^2", 5.0),
    ("12 N", "N", 12.0),
    ("40 %", "-", 0.4),
])
def test_units_are_converted_to_the_task_unit(raw, unit, value):
    assert parse_answer(raw, unit) == pytest.approx(value, rel=1e-9)


@pytest.mark.parametrize("raw, unit, value", [
    # pint alone takes 1 rad/s = 1 Hz; an angular speed is 2*pi rad per cycle
    ("38.65 rad/s", "Hz", 38.65 / (2 * math.pi)),
    ("6 Hz", "rad/s", 12 * math.pi),
    ("1500 rpm", "Hz", 25.0),
    ("25 Hz", "rpm", 1500.0),
    ("5 1/s", "1/s", 5.0),
])
def test_angular_speed_and_frequency(raw, unit, value):
    assert parse_answer(raw, unit) == pytest.approx(value, rel=1e-9)


def test_plain_per_minute_is_ambiguous_for_an_angular_speed():
    with pytest.raises(ParseError, match="ambiguous.*rpm or rad/s"):
        parse_answer("1500 1/min", "rad/s")


def test_hint_hz_vs_rad_s():
    assert "Hz vs rad/s" in _hints(6.15 * 2 * math.pi, 6.15, unit="Hz")
    assert "Hz vs rad/s" in _hints(38.6 / (2 * math.pi), 38.6, unit="rad/s")


def test_incompatible_unit_says_what_it_is_and_what_is_wanted():
    with pytest.raises(ParseError) as e:
        parse_answer("12 kg", "N")
    assert str(e.value) == "'12 kg' is a mass; this task wants N (force)"
    with pytest.raises(ParseError, match="is a length; this task wants a plain number"):
        parse_answer("3 m", "-")
    with pytest.raises(ParseError, match="is a speed; this task wants rad/s"):
        parse_answer("3 m/s", "rad/s")


@pytest.mark.parametrize("raw", ["abc", "", "   ", "12 5", "1.2.3", "12 foo", "12 )", "e5", "--5", "1e999",
                                 float("nan"), float("inf"), True, None, [1], {"a": 1}, "x" * 200])
def test_garbage_is_a_parse_error_with_a_message(raw):
    with pytest.raises(ParseError) as e:
        parse_answer(raw, "N")
    assert len(str(e.value)) > 10


def test_unknown_unit_suggests_units():
    with pytest.raises(ParseError, match=r"unknown unit 'foo'.*N, kN"):
        parse_answer("12 foo", "N")


@pytest.mark.parametrize("raw", ["none", "None", "-", "no lock", "No lock.", "never", "n/a", "does not exist", "—"])
def test_answers_that_say_the_value_does_not_exist(raw):
    assert parse_answer(raw, "s") is None


def test_parse_number_for_csv_cells():
    assert parse_number("12,5") == 12.5
    with pytest.raises(ValueError):
        parse_number("12 kN")


# --------------------------------------------------------------------------------------------
# "does not exist" answers
# --------------------------------------------------------------------------------------------


def test_none_reference_is_correct_only_for_a_none_answer():
    assert grade_numeric(None, None, 0.01, 0.0)["correct"]
    g = grade_numeric(3.2, None, 0.01, 0.0)
    assert not g["correct"] and any("none" in h for h in g["hints"])
    g = grade_numeric(None, 3.2, 0.01, 0.0)
    assert not g["correct"] and "does exist" in g["feedback"]


# --------------------------------------------------------------------------------------------
# whole submissions
# --------------------------------------------------------------------------------------------


def test_grade_submission_all_correct():
    force = REFS["brake_force"]
    answers = {"brake_force": f"{force / 1000:.4f}".replace(".", ",") + " kN",
               "stop_time": REFS["stop_time"], "design": {"gain": 15.0, "margin": 1.0}}
    out = grade_submission(FAKE_LAB, PARAMS, REFS, answers)
    assert out["score"] == pytest.approx(1.0)
    assert all(r["correct"] for r in out["results"].values())
    r = out["results"]["brake_force"]
    assert r["value"] == pytest.approx(force, rel=1e-4) and r["unit"] == "N"
    assert r["submitted"] == answers["brake_force"]
    assert r["tolerance"] == {"rtol": 0.01, "atol": 0.0}
    assert out["parsed"]["brake_force"] == pytest.approx(force, rel=1e-4)


def test_grade_submission_weights_partial_design_and_unanswered():
    answers = {"brake_force": REFS["brake_force"] * 1.5, "design": {"gain": 15.0, "margin": 0.1}}
    out = grade_submission(FAKE_LAB, PARAMS, REFS, answers)
    res = out["results"]
    assert not res["brake_force"]["correct"] and res["brake_force"]["feedback"] == "off by 50 % (too high)"
    assert res["stop_time"]["feedback"] == "not answered" and res["stop_time"]["score"] == 0.0
    d = res["design"]
    assert d["score"] == pytest.approx(2 / 3) and not d["correct"]
    assert [c["passed"] for c in d["checks"]] == [True, False]
    assert d["feedback"] == "1 of 2 checks passed (67 %)"
    # weights 1, 1, 2
    assert out["score"] == pytest.approx((0 + 0 + 2 * 2 / 3) / 4)


def test_grade_submission_uses_assignment_tolerances():
    t = REFS["brake_force"]
    answers = {"brake_force": t * 1.04}
    assert not grade_submission(FAKE_LAB, PARAMS, REFS, answers)["results"]["brake_force"]["correct"]
    out = grade_submission(FAKE_LAB, PARAMS, REFS, answers, {"brake_force": {"rtol": 0.05}})
    assert out["results"]["brake_force"]["correct"]
    assert out["results"]["brake_force"]["tolerance"] == {"rtol": 0.05, "atol": 0.0}
    assert tolerance_for(FAKE_LAB.task("stop_time"), {"stop_time": {"atol": 0.2}}) == {"rtol": 0.02, "atol": 0.2}


def test_grade_submission_none_reference():
    fast = {**PARAMS, "speed": 30.0}
    refs = FAKE_LAB.reference_answers(fast)
    assert refs["stop_time"] is None
    assert grade_submission(FAKE_LAB, fast, refs, {"stop_time": "never"})["results"]["stop_time"]["correct"]
    assert not grade_submission(FAKE_LAB, fast, refs, {"stop_time": "3.2 s"})["results"]["stop_time"]["correct"]


def test_grade_submission_lists_every_bad_field():
    with pytest.raises(AnswersInvalid) as e:
        grade_submission(FAKE_LAB, PARAMS, REFS, {"brake_force": "12 kg", "stop_time": "soon", "nope": 1,
                                                  "design": {"gain": -1, "margin": 1, "extra": 2}})
    fields = {f["field"]: f["message"] for f in e.value.fields}
    assert fields["answers.brake_force"] == "'12 kg' is a mass; this task wants N (force)"
    assert "cannot read 'soon'" in fields["answers.stop_time"]
    assert "unknown task 'nope'" in fields["answers.nope"] and "brake_force" in fields["answers.nope"]
    assert "answers.design.gain" in fields and fields["answers.design.extra"] == "unknown field"


def test_design_answer_must_be_an_object():
    with pytest.raises(AnswersInvalid) as e:
        grade_submission(FAKE_LAB, PARAMS, REFS, {"design": "fast please"})
    assert e.value.fields[0]["field"] == "answers.design"
    # a JSON text of an object is fine
    out = grade_submission(FAKE_LAB, PARAMS, REFS, {"design": '{"gain": 15, "margin": 1}'})
    assert out["results"]["design"]["correct"]


# --------------------------------------------------------------------------------------------
# non-finite answers (issue 19, finding 1)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("raw, unit", [("1e308 km", "m"), ("1e308 km/m", "-"), ("1e308 MJ", "kJ"), ("1.7e308 kN", "N"),
                                       ("1e308 MN", "N"), ("1e308 km/h", "mm/s"), (10**400, "N")])
def test_an_answer_that_overflows_in_the_task_unit_is_a_parse_error(raw, unit):
    with pytest.raises(ParseError, match="finite"):
        parse_answer(raw, unit)


def test_infinity_is_never_within_any_tolerance():
    # the slack once grew with the answer: inf <= inf made "1e308 km" correct for every task
    for reference in (0.0, 1.0, -3.5, 1e300):
        for rtol, atol in ((0.01, 0.0), (1.0, 0.0), (0.0, 1e300)):
            assert not within(math.inf, reference, rtol, atol)
            assert not within(-math.inf, reference, rtol, atol)
            assert not within(math.nan, reference, rtol, atol)
            assert not grade_numeric(math.inf, reference, rtol, atol)["correct"]


def test_the_tolerance_comes_from_the_reference_alone():
    from backend.grading import tolerance

    assert tolerance(100.0, 0.01, 0.0) == pytest.approx(1.0, rel=1e-12)
    # the same reference and settings give the same allowed distance whatever the answer
    assert within(101.0, 100.0, 0.01, 0.0) and not within(101.0 + 1e-9, 100.0, 0.01, 0.0)
    assert not within(1e300, 1.0, 0.01, 0.0) and not within(-1e308, 1e308, 1.0, 0.0)


@pytest.mark.parametrize("lab_id, answers", [
    ("handling-linear", {"front_distance": "1e308 km", "steering_ratio": "1e308 km/m",
                         "front_cornering_stiffness": "1e308 MN/rad"}),
    ("awd-coupling", {"coupling_loss_cycle": "1e308 MJ"}),
    ("clutch-start", {"clutch_energy_analytic": "1e308 MJ", "lockup_speed": "1e308 rad/ms"}),
    ("truck-braking", {"mass_laden": "1e308 Mt", "cg_x_laden": "1e308 km"}),
])
def test_every_real_lab_refuses_overflowing_answers_naming_each_task(lab_id, answers):
    from backend.grading import parse_submission
    from labs import get_lab

    with pytest.raises(AnswersInvalid) as e:
        parse_submission(get_lab(lab_id), answers)
    assert {f["field"] for f in e.value.fields} == {f"answers.{t}" for t in answers}
    assert all("finite" in f["message"] for f in e.value.fields)


def test_a_design_answer_with_an_infinite_field_is_refused_whatever_its_model_allows():
    class Loose(BaseModel):
        gain: float
        margin: float

    import dataclasses

    task = dataclasses.replace(FAKE_LAB.task("design"), design_inputs=Loose, grade_design=lambda p, d: DesignGrade(
        score=1.0, checks=[]))
    lab = dataclasses.replace(FAKE_LAB, tasks=[task])
    from backend.grading import parse_submission

    with pytest.raises(AnswersInvalid) as e:
        parse_submission(lab, {"design": {"gain": math.inf, "margin": 1.0}})
    assert e.value.fields == [{"field": "answers.design.gain", "message": "must be a finite number"}]


def test_a_design_grader_that_returns_nan_gives_no_credit():
    import dataclasses

    task = dataclasses.replace(FAKE_LAB.task("design"), grade_design=lambda p, d: DesignGrade(score=math.nan, checks=[]))
    lab = dataclasses.replace(FAKE_LAB, tasks=[task])
    out = grade_submission(lab, PARAMS, REFS, {"design": {"gain": 15.0, "margin": 1.0}})
    assert out["results"]["design"]["score"] == 0.0 and out["score"] == 0.0


# --------------------------------------------------------------------------------------------
# slip hints name the right slip (issue 19, finding 4)
# --------------------------------------------------------------------------------------------

# the named slips: (hint prefix, factor, the task units where it can happen)
NAMED_SLIPS = [
    ("rpm vs rad/s", 60 / (2 * math.pi), {"rad/s", "rpm"}),
    ("Hz vs rad/s", 2 * math.pi, {"rad/s", "rpm", "Hz"}),
    ("km/h vs m/s", 3.6, {"m/s", "km/h"}),
    ("degrees vs radians", 180 / math.pi, {"rad", "deg", "(rad/s)/rad"}),  # a gain per degree, not per radian
    ("g vs m/s²", 9.81, {"m/s^2"}),
    ("% vs fraction", 100.0, {"-", "%"}),
]
SLIP_UNITS = ["rad/s", "rpm", "Hz", "m/s", "km/h", "rad", "deg", "m/s^2", "-", "%", "N", "kg", "1/s", "J", "(rad/s)/rad"]


@pytest.mark.parametrize("prefix, factor, units", NAMED_SLIPS)
def test_a_factor_is_offered_only_where_the_task_unit_makes_the_slip_possible(prefix, factor, units):
    for unit in SLIP_UNITS:
        for f in (factor, 1 / factor):
            hints = grading_hints(123.4 * f, 123.4, unit, rtol=0.01)
            assert (any(h.startswith(prefix) for h in hints)) is (unit in units), (unit, f, hints)


def grading_hints(s, t, unit, rtol=0.01, atol=0.0):
    from backend.grading import slip_hints

    return slip_hints(s, t, rtol, atol, unit)


def test_a_wrong_percentage_is_not_an_hz_slip():
    assert not any("Hz" in h for h in grading_hints(12.0 * 2 * math.pi, 12.0, "%", rtol=0.02))
    assert grading_hints(0.05, 5.0, "%")[0].startswith("% vs fraction")
    assert grading_hints(5.0, 0.05, "-")[0].startswith("% vs fraction")


def test_ten_times_too_large_in_rad_s_is_a_power_of_ten_and_nothing_else():
    # before: "rpm vs rad/s (9.55x)" and "g vs m/s² (9.81x)", never the power of ten (at 5 %)
    hints = grading_hints(38.6 * 10, 38.6, "rad/s", rtol=0.05)
    assert len(hints) == 1 and hints[0].startswith("your answer is a factor of 10^1 off")
    from backend import analytics

    assert analytics.slip_of(38.6 * 10, 38.6, {"rtol": 0.05, "atol": 0.0}, "rad/s") == "power_of_ten"


@pytest.mark.parametrize("rtol", [0.01, 0.05])
def test_a_combined_slip_is_not_named_as_one(rtol):
    # rad/s given as rpm and a factor 10 off too: neither "rpm vs rad/s" nor 10^2 alone explains it
    for factor in (10 * 60 / (2 * math.pi), 0.1 * 2 * math.pi / 60, 100 * 3.6):
        hints = grading_hints(38.6 * factor, 38.6, "rad/s" if factor != 360 else "m/s", rtol=rtol)
        assert hints == [], (factor, hints)


def test_no_hint_when_the_answer_is_within_tolerance():
    assert grading_hints(100.5, 100.0, "N") == []
    # within the absolute tolerance but with the opposite sign: before, "check the sign"
    assert grading_hints(-0.001, 0.001, "m", rtol=0.0, atol=0.01) == []
    # a generous tolerance: twice the value is within 100 %, no "factor" hint
    assert grading_hints(2.0, 1.0, "rad/s", rtol=1.0) == []


def test_every_hint_is_counted_by_analytics_in_its_own_category():
    from backend import analytics

    expected = {"rpm vs rad/s": "rpm_vs_rad_s", "Hz vs rad/s": "hz_vs_rad_s", "km/h vs m/s": "kmh_vs_ms",
                "degrees vs radians": "deg_vs_rad", "g vs m/s²": "g_vs_ms2", "% vs fraction": "percent_vs_fraction"}
    for prefix, factor, units in NAMED_SLIPS:
        unit = sorted(units)[0]
        assert analytics.slip_of(123.4 * factor, 123.4, {"rtol": 0.01}, unit) == expected[prefix]
        assert expected[prefix] in analytics.SLIP_LABELS
    assert analytics.slip_of(-123.4, 123.4, {"rtol": 0.01}, "N") == "sign"
    assert analytics.slip_of(123.4e3, 123.4, {"rtol": 0.01}, "N") == "power_of_ten"
    assert analytics.slip_of(200.0, 123.4, {"rtol": 0.01}, "N") is None


# --------------------------------------------------------------------------------------------
# units as people write them (issue 19, finding 6)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("raw, unit, value", [
    ("17.18 -", "-", 17.18), ("17.18 1", "-", 17.18), ("17,18 -", "", 17.18),
    ("0.86 kg m2", "kg m^2", 0.86), ("0.86 kgm^2", "kg m^2", 0.86), ("0.86 kg*m^2", "kg*m^2", 0.86),
    ("0.86 kgm2", "kg*m^2", 0.86), ("0.86 kg·m²", "kg m^2", 0.86), ("860 kg dm2", "kg*m^2", 8.6),
    ("12 Nm", "N*m", 12.0), ("1.2 kNm", "N*m", 1200.0), ("12 N m", "N*m", 12.0),
    ("63458 N/rad", "N/rad", 63458.0), ("63.458 kN/rad", "N/rad", 63458.0),
    ("1.1 kN/deg", "N/rad", 1100 * 180 / math.pi), ("5 m/s2", "m/s^2", 5.0), ("5 m s-2", "m/s^2", 5.0),
    ("2 Nms/rad", "N*m*s/rad", 2.0),
])
def test_common_ways_of_writing_units(raw, unit, value):
    assert parse_answer(raw, unit) == pytest.approx(value, rel=1e-9)


@pytest.mark.parametrize("raw, unit, expected", [
    ("63458 N", "N/rad", "this task wants N/rad"),       # radians count as a dimension here
    ("12 N/rad", "N", "this task wants N"),
    ("30 deg", "-", "this task wants a plain number"),
    ("0.5 rad", "", "this task wants a plain number"),
    ("17.18 -", "N", "this task wants N"),
    ("3 1/s^2", "rad/s^2", "this task wants rad/s^2"),
])
def test_a_unit_of_another_dimension_or_angle_says_which_unit_is_wanted(raw, unit, expected):
    with pytest.raises(ParseError, match=re.escape(expected)):
        parse_answer(raw, unit)


GAIN = "(rad/s)/rad"  # a yaw-rate gain (handling-linear's bicycle_yaw_rate_gain)


@pytest.mark.parametrize("raw, value", [
    ("0.87 (rad/s)/rad", 0.87), ("0.87 rad/s/rad", 0.87), ("0.87 (deg/s)/deg", 0.87), ("0,87 1/s", 0.87),
    ("0.87 (°/s)/°", 0.87), ("0.87", 0.87), ("0.87 (rad/s) / rad", 0.87),
    ("49.85 (deg/s)/rad", 49.85 * math.pi / 180), ("0.01518 (rad/s)/deg", 0.01518 * 180 / math.pi),
])
def test_a_gain_per_angle_takes_its_angles_in_any_unit_that_cancels(raw, value):
    # before: (deg/s)/rad and (rad/s)/deg were "ambiguous for an angular speed"
    assert parse_answer(raw, GAIN) == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize("raw, expected", [
    ("50 deg/s", "this task wants (rad/s)/rad (an angle over an angle"),  # an angle is left over
    ("0.87 rad/s", "this task wants (rad/s)/rad (an angle over an angle"),
    ("0.87 rad", "is a plain number (or an angle); this task wants (rad/s)/rad"),
    ("0.87 Hz", "ambiguous: Hz counts cycles"),
    ("3 m/s", "this task wants (rad/s)/rad (angular speed per angle)"),
])
def test_a_gain_per_angle_refuses_what_is_not_one_naming_the_unit(raw, expected):
    with pytest.raises(ParseError, match=re.escape(expected)):
        parse_answer(raw, GAIN)


def test_angle_ratios_are_told_from_units_with_an_angle():
    from backend.grading import is_angle_ratio

    assert all(is_angle_ratio(u) for u in (GAIN, "rad/s/rad", "(deg/s)/deg", "(deg/s)/rad", "rad/rad"))
    assert not any(is_angle_ratio(u) for u in ("1/s", "rad/s", "Hz", "N/rad", "m/s^2/rad", "-", "N", "foo bar"))


def test_every_real_task_unit_accepts_its_own_unit_text_and_refuses_another_angle():
    from labs import registry

    for lab in registry().values():
        for task in lab.tasks:
            if task.kind != "numeric":
                continue
            assert parse_answer(f"2.5 {task.unit}", task.unit) == pytest.approx(2.5), (lab.id, task.id)
    with pytest.raises(ParseError):
        parse_answer("63458 N", registry()["handling-linear"].task("front_cornering_stiffness").unit)
