"""Answer parsing and grading: numbers as people type them, units, tolerances, feedback, hints.

Pure functions, no web and no database: the submissions route parses first (a malformed answer is a
422 and costs no attempt), then grades, and stores raw answers, parsed values, per-task results
and the tolerance used.

Parsing (:func:`parse_answer`)
    ``12.5``, ``12,5`` (decimal comma), ``1.2e3``, ``1,2E-3``, ``−3`` (unicode minus),
    ``12 500`` (thin/normal spaces or ``'`` between groups of three digits), ``1.5×10^3``,
    and an optional unit after the number, converted with pint to the task's unit:
    ``45 km/h`` for a m/s task, ``1500 rpm`` for rad/s, ``12 kN`` for N, ``30 deg`` for rad,
    ``2,5 t`` for kg, ``0.8 g`` for m/s² (``g`` means standard gravity when the task wants an
    acceleration, else gram); ``kg m2``, ``kgm^2``, ``Nm``, ``N/rad``, ``m/s2`` as people write them,
    ``17.18 -`` or ``17.18 1`` for a plain number. A unit of another dimension is a ParseError saying
    the task's unit; the radian counts as a dimension there (``63458 N`` for an N/rad task). A comma is a decimal comma, except with a dot in the same number
    (``1,234.5`` and ``1.234,5`` both read as 1234.5) or in several places (``1,234,567``).
    JSON numbers are taken as they are (in the task's unit).

"No such value"
    Some reference answers do not exist for some parameter sets (the clutch never locks, the
    vehicle never stops): the reference is then ``None``. An answer that says so -- ``none``,
    ``no``, ``-``, ``never``, ``n/a``, ``no lock``, ``does not lock``, ``inf``... (see
    :data:`NONE_WORDS`) -- parses to ``None`` and is correct exactly when the reference is ``None``.

Grading (:func:`grade_numeric`)
    correct iff ``|s - t| <= max(atol, rtol*|t|)`` (tolerance relative to the true value, as
    PrairieLearn and MATLAB Grader do; exactly at the edge is correct -- a few ulps of float
    rounding are forgiven so that ``0.303`` vs ``0.3`` at 1 % is on the edge, not outside it). The
    allowed distance comes from the reference alone (:func:`tolerance`); an answer that is not finite
    in the task's unit (``1e308 km`` for metres overflows) is a ParseError, never graded.
    Feedback, as the assignment's policy says (:data:`FEEDBACK_POLICIES`): ``correct`` or
    ``incorrect``; with "direction" (the default) ``incorrect (too high)``; with "distance" ``off by
    12 % (too high)`` (for t = 0: ``off by 0.5 N``). In every mode, hints
    for typical slips (:func:`slip_hints`): wrong sign, a factor 10^n (n = ±1..±6; "N vs kN" for
    forces) for any unit, and where the task's unit allows it rpm vs rad/s (60/2π), Hz vs rad/s (2π),
    km/h vs m/s (3.6), degrees vs radians (180/π), g vs m/s² (9.81), % vs fraction (100).
    Angular speed vs frequency is converted with 2π rad per cycle (pint alone would take
    1 rad/s = 1 Hz); a plain 1/s or 1/min for an angular speed is refused as ambiguous. A unit whose
    angles cancel, a yaw-rate gain in ``(rad/s)/rad`` (:func:`is_angle_ratio`), takes ``(deg/s)/deg``,
    ``rad/s/rad`` and ``1/s`` as the same number, ``(deg/s)/rad`` times pi/180, and refuses ``deg/s``
    (an angle left over) and ``Hz``; its slip hint is degrees vs radians.

Several attempts (:func:`credited`)
    The assignment's scoring policy (:data:`SCORING_POLICIES`): each task's best result over all
    attempts (default, as PrairieLearn keeps the best per question), or the best single attempt.
"""

from __future__ import annotations

import json
import math
import re
from functools import lru_cache
from typing import Any, Mapping

from pydantic import ValidationError

from backend import grading_models
from labs.base import DesignGrade, Lab, Task

# --------------------------------------------------------------------------------------------
# numbers
# --------------------------------------------------------------------------------------------


class ParseError(ValueError):
    """An answer that cannot be read; the message tells the person what to type instead."""


NONE_WORDS = {
    "none", "no", "-", "--", "—", "–", "never", "n/a", "na", "nan", "null", "nil", "inf", "infinity", "∞",
    "no lock", "no lockup", "no lock-up", "does not lock", "doesn't lock", "never locks", "no value",
    "does not exist", "doesn't exist", "not possible", "no stop", "never stops", "ingen", "nej", "aldrig",
}

_SPACES = "\u00a0\u202f\u2009\u2007\u200a"
_MINUS = "\u2212\u2013\u2012\ufe63\uff0d"  # unicode minus, en dash, figure dash, small and full-width hyphen-minus

# number (with optional digit grouping and either decimal mark), optional exponent, then the rest
_NUMBER = re.compile(
    r"""^\s*
    (?P<sign>[+-])?\s*
    (?P<mant>
        (?:\d{1,3}(?:[ '](?=\d{3}(?!\d))\d{3})+      # 12 500, 1 234 567, 12'500
         |\d+)
        (?:[.,]\d*)?(?:[.,]\d+)*                    # decimal part, or ,/. grouping
      |[.,]\d+                                      # .5  ,5
    )
    (?:
        \s*[eE]\s*(?P<exp>[+-]?\d+)                 # 1.2e3, 1,2E-3
      | \s*(?:[x×*·]\s*10\s*(?:\^|\*\*)\s*(?P<exp10>[+-]?\d+))   # 1.5×10^3
    )?
    (?P<rest>.*)$""",
    re.VERBOSE,
)


def _normalise(text: str) -> str:
    for ch in _SPACES:
        text = text.replace(ch, " ")
    for ch in _MINUS:
        text = text.replace(ch, "-")
    return text.strip()


def _mantissa(mant: str, original: str) -> str:
    """The digits with one '.' as the decimal mark (grouping and decimal comma resolved)."""
    mant = mant.replace(" ", "").replace("'", "")
    n_comma, n_dot = mant.count(","), mant.count(".")
    if n_comma and n_dot:
        # the later mark is the decimal one: 1,234.5 and 1.234,5
        dec = "," if mant.rfind(",") > mant.rfind(".") else "."
        group = "." if dec == "," else ","
        if mant.count(dec) > 1:
            raise ParseError(f"cannot read {original!r}: both ',' and '.' appear more than once")
        mant = mant.replace(group, "").replace(dec, ".")
    elif n_comma > 1 or n_dot > 1:
        mark = "," if n_comma > 1 else "."
        groups = mant.split(mark)
        if not all(len(g) == 3 for g in groups[1:]):
            raise ParseError(f"cannot read {original!r}: write one decimal mark, e.g. 12.5 or 12,5")
        mant = "".join(groups)
    else:
        mant = mant.replace(",", ".")
    return mant


def split_number(raw: str) -> tuple[float, str]:
    """(number, unit text) from what a person typed; ParseError when no number starts it."""
    text = _normalise(raw)
    m = _NUMBER.match(text)
    if not m or not any(c.isdigit() for c in m.group("mant")):
        raise ParseError(f"cannot read {raw.strip()!r} as a number; type e.g. 12.5, 12,5 or 1.2e3, optionally with a unit")
    exp = m.group("exp") or m.group("exp10")
    # one float() of the whole number: correctly rounded (a mantissa times 10.0**exp was off by ulps,
    # so repr(x) did not read back as x), and an overflow is inf, refused below
    value = float(_mantissa(m.group("mant"), raw.strip()) + (f"e{exp}" if exp is not None else ""))
    if m.group("sign") == "-":
        value = -value
    if not math.isfinite(value):
        raise ParseError(f"{raw.strip()!r} is not a finite number")
    return value, m.group("rest").strip()


def parse_number(text: str) -> float:
    """A plain number as people type it (no unit); ValueError (ParseError) otherwise."""
    value, rest = split_number(str(text))
    if rest:
        raise ParseError(f"unexpected {rest!r} after the number in {text!r}")
    return value


# --------------------------------------------------------------------------------------------
# units
# --------------------------------------------------------------------------------------------


@lru_cache(maxsize=1)
def ureg():
    """The pint registry (built once: it takes about a second)."""
    import pint

    reg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    return reg


# names for dimensionalities, so messages say "a mass" rather than "[mass]"
_DIMENSION_NAMES = [
    ("kg", "a mass"), ("m", "a length"), ("s", "a time"), ("m/s", "a speed"), ("m/s^2", "an acceleration"),
    ("N", "a force"), ("N*m", "a torque or energy"), ("W", "a power"), ("Pa", "a pressure"),
    ("rad/s", "an angular speed or frequency"), ("rad/s^2", "an angular acceleration"),
    ("kg*m^2", "a moment of inertia"), ("N/m", "a stiffness"), ("N*s/m", "a damping coefficient"),
    ("N*m*s/rad", "a rotational damping"), ("m^2", "an area"), ("m^3", "a volume"), ("kg/m^3", "a density"),
    ("K", "a temperature"), ("A", "a current"), ("V", "a voltage"),
]


def _dimension_name(dimensionality) -> str:
    reg = ureg()
    if not dimensionality:
        return "a plain number (or an angle)"
    for unit, name in _DIMENSION_NAMES:
        if reg.parse_units(unit).dimensionality == dimensionality:
            return name
    return f"a quantity of dimension {dimensionality}"


NO_UNIT = ("", "-", "1")  # an explicit "plain number": "17.18 -", "17.18 1"


def _unit_text(unit: str) -> str:
    """Unit text -> something pint reads: Nm -> N*m, kgm^2 and kg m2 -> kg*m^2, ², ³, ·, '-' for none."""
    u = unit.strip()
    if u in NO_UNIT:
        return ""
    u = u.replace("²", "^2").replace("³", "^3").replace("·", "*").replace("⋅", "*").replace("µ", "u").replace("μ", "u")
    u = re.sub(r"(?<![A-Za-z])(k|M)?Nm(s?)(?![A-Za-z])", lambda m: f"{m.group(1) or ''}N*m" + ("*s" if m.group(2) else ""), u)
    u = re.sub(r"(?<![A-Za-z])kgm(?![A-Za-z])", "kg*m", u)  # kgm^2, kgm2: kilogram metre, never a unit of its own
    u = re.sub(r"(?<=[A-Za-z])(-?\d+)(?![\d.])", r"^\1", u)  # m2, s-2: an exponent written without ^
    u = re.sub(r"(?<![A-Za-z])°(?![A-Za-z])", "deg", u)
    u = u.replace("%", "percent")
    return u


def _parse_units(text: str, want_acceleration: bool):
    reg = ureg()
    if want_acceleration and text.strip() in ("g", "G", "g0", "gn"):
        return reg.parse_units("standard_gravity")
    text = _unit_text(text)
    return reg.parse_units(text) if text else reg.dimensionless


def describe_unit(unit: str) -> str:
    """'N (a force)' -- the task's unit with what it measures."""
    if unit.strip() in NO_UNIT:
        return "a plain number"
    try:
        dim = _parse_units(unit, False).dimensionality
    except Exception:  # noqa: BLE001 - a lab's own unit text that pint does not know
        return unit
    what = _dimension_name(dim).split(" ", 1)[1]
    if is_angle_ratio(unit):
        what = "angular speed per angle" if dim == _PER_TIME() else f"{what} per angle"
    return f"{unit} ({what})"


def convert(value: float, from_unit: str, to_unit: str, original: str = "") -> float:
    """``value`` in ``from_unit`` expressed in ``to_unit``; ParseError with a readable message."""
    original = original or f"{value:g} {from_unit}"
    try:
        target = _parse_units(to_unit, False)
    except Exception:  # noqa: BLE001 - task unit pint cannot read: accept only the same text
        if from_unit.strip() == to_unit.strip():
            return value
        raise ParseError(f"{original!r}: give the number in {to_unit}") from None
    want_acc = target.dimensionality == ureg().parse_units("m/s^2").dimensionality
    try:
        source = _parse_units(from_unit, want_acc)
    except Exception as exc:  # noqa: BLE001 - pint raises many kinds for text it cannot read
        raise ParseError(f"unknown unit {from_unit!r} in {original!r}; give the number in {to_unit} "
                         f"or with a unit such as {_example_units(to_unit)}") from exc
    if source.dimensionality != target.dimensionality:
        raise ParseError(f"{original!r} is {_dimension_name(source.dimensionality)}; "
                         f"this task wants {describe_unit(to_unit)}")
    per_angle = is_angle_ratio(to_unit)
    if source.dimensionality == _PER_TIME() and not per_angle and _is_angular(source) != _is_angular(target):
        return _convert_angular(value, source, target, original, to_unit)
    if _angle_power(source) != _angle_power(target):
        wanted = "a plain number" if to_unit.strip() in NO_UNIT else to_unit.strip()
        what = "an angle over an angle: give both, e.g. (deg/s)/deg" if per_angle else \
            _ANGLE_TEXT.get(_angle_power(target), "with an angle")
        raise ParseError(f"{original!r}: this task wants {wanted} ({what}), not {from_unit.strip()}")
    if per_angle and _is_hertz(source):
        raise ParseError(f"{original!r} is ambiguous: Hz counts cycles, not radians; this task wants {to_unit.strip()}")
    try:
        out = ureg().Quantity(value, source).to(target).magnitude
    except Exception as exc:  # noqa: BLE001  # pragma: no cover - guarded by the dimension check above
        raise ParseError(f"{original!r} cannot be converted to {to_unit}") from exc
    return _finite(float(out), original, to_unit)


def _finite(value: float, original: str, to_unit: str) -> float:
    """``value`` when it is a finite number; a conversion that overflowed ("1e308 km" in m) is refused,
    never graded: infinity would be "within tolerance" of anything whose slack grows with it."""
    if not math.isfinite(value):
        raise ParseError(f"{original!r} is too large: it is not a finite number in {to_unit}")
    return value


# pint counts the radian as 1, so it would convert 1 rad/s to 1 Hz and 1500 rpm to 157 Hz. An angular
# speed and a frequency differ by 2*pi rad per cycle: do that conversion here, and refuse the
# ambiguous plain 1/s or 1/min for an angular quantity.
_ANGLE_NAMES = {"radian", "degree", "revolution", "turn", "cycle", "revolutions_per_minute",
                "revolutions_per_second", "arcminute", "arcsecond", "gradian", "milliradian"}


@lru_cache(maxsize=1)
def _PER_TIME():  # noqa: N802 - a constant, built lazily with the registry
    return ureg().parse_units("1/s").dimensionality


def _is_angular(units) -> bool:
    """An angle is left in the unit (rad/s, rpm, N/rad; not (rad/s)/rad, where the angles cancel)."""
    return _angle_power(units) != 0


@lru_cache(maxsize=256)
def is_angle_ratio(unit: str) -> bool:
    """The unit names angles that cancel: a yaw-rate gain in (rad/s)/rad, (deg/s)/deg.

    pint cancels rad/rad at once ((rad/s)/rad reads as 1/s), so the unit's own words are looked at:
    such a task takes (deg/s)/deg, rad/s/rad or 1/s alike, (deg/s)/rad with its factor pi/180, but
    not deg/s (an angular speed) and not Hz (cycles are no radians)."""
    try:
        units = _parse_units(unit, False)
    except Exception:  # noqa: BLE001 - a lab's own unit text pint does not know
        return False
    if _angle_power(units) != 0:
        return False
    reg = ureg()
    for word in set(re.findall(r"[A-Za-z_]+|°", _unit_text(unit))):
        try:
            if any(name in _ANGLE_NAMES for name in reg.parse_units(word)._units):
                return True
        except Exception:  # noqa: BLE001 - a part pint does not read on its own
            continue
    return False


def _angle_power(units) -> int:
    """The power of the angle in a unit: 1 for rad or deg, -1 for N/rad, 0 for N. The radian counts as
    a dimension here (pint counts it as 1, and would take 63458 N for an N/rad task)."""
    return round(sum(power for name, power in getattr(units, "_units", {}).items() if name in _ANGLE_NAMES))


_ANGLE_TEXT = {0: "without an angle", 1: "an angle", -1: "per radian or degree"}


def _is_hertz(units) -> bool:
    return any("hertz" in name for name in getattr(units, "_units", {}))


def _convert_angular(value: float, source, target, original: str, to_unit: str) -> float:
    q = ureg().Quantity
    plain = target if _is_angular(source) else source
    if not _is_hertz(plain):
        raise ParseError(f"{original!r} is ambiguous for an angular speed: write rpm or rad/s "
                         f"(or Hz for revolutions per second); this task wants {to_unit}")
    if _is_angular(source):  # rad/s, rpm -> Hz
        out = q(q(value, source).to("rad/s").magnitude / (2 * math.pi), "Hz").to(target).magnitude
    else:
        out = q(q(value, source).to("Hz").magnitude * 2 * math.pi, "rad/s").to(target).magnitude
    return _finite(float(out), original, to_unit)


def _example_units(unit: str) -> str:
    examples = {"N": "N, kN", "m/s": "m/s, km/h", "rad/s": "rad/s, rpm", "rad": "rad, deg", "kg": "kg, t",
                "m": "m, mm, km", "s": "s, ms", "N*m": "Nm, kNm", "Nm": "Nm, kNm", "m/s^2": "m/s^2, g",
                "(rad/s)/rad": "(rad/s)/rad, (deg/s)/deg, 1/s"}
    return examples.get(unit.strip(), unit)


# --------------------------------------------------------------------------------------------
# parse one answer
# --------------------------------------------------------------------------------------------


def parse_answer(raw: Any, unit: str) -> float | None:
    """The value of one numeric answer in the task's ``unit``.

    Returns ``None`` when the answer says the value does not exist (see :data:`NONE_WORDS`).
    Raises :class:`ParseError` for anything else that is not a number with an optional unit.
    """
    if isinstance(raw, bool) or raw is None:
        raise ParseError("expected a number (optionally with a unit), e.g. 12.5 or '12,5 kN'")
    if isinstance(raw, (int, float)):
        try:
            value = float(raw)
        except OverflowError:  # a JSON integer of 400 digits
            value = math.inf
        if not math.isfinite(value):
            raise ParseError("the number must be finite")
        return value
    if not isinstance(raw, str):
        raise ParseError(f"expected a number (optionally with a unit), got {type(raw).__name__}")
    text = _normalise(raw)
    if not text:
        raise ParseError("the answer is empty")
    if len(text) > 100:
        raise ParseError("the answer is too long: type a number with an optional unit")
    if re.sub(r"\s+", " ", text.lower().rstrip(".!")) in NONE_WORDS:
        return None
    value, rest = split_number(raw)
    if not rest:
        return value
    if rest in NO_UNIT:  # "17.18 -": said to be a plain number, so it must be one
        return convert(value, "", unit, raw.strip())
    if (rest[0].isdigit() and not re.match(r"1\s*/", rest)) or rest[0] in "+-.,":
        raise ParseError(f"cannot read {raw.strip()!r}: unexpected {rest!r} after the number "
                         "(group thousands in threes: 12 500)")
    return convert(value, rest, unit, raw.strip())


# --------------------------------------------------------------------------------------------
# grade one numeric answer
# --------------------------------------------------------------------------------------------

_FORCE_LIKE = re.compile(r"^(k|M)?N(\s*\*?\s*m)?$|^(k|M)?Nm$")


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def tolerance(reference: float, rtol: float, atol: float) -> float:
    """The allowed |s - t|: max(atol, rtol*|t|), plus a few ulps of float rounding at the edge.

    From the reference and the tolerance settings alone, never from the answer: a slack that grew with
    the answer let an infinite (or merely huge) answer be "within" it."""
    tol = max(atol, rtol * abs(reference))
    return tol + 8 * 2.220446049250313e-16 * max(abs(reference), tol)


def within(value: float, reference: float, rtol: float, atol: float) -> bool:
    """|s - t| <= :func:`tolerance` (t); a non-finite value or reference is never within."""
    if not all(math.isfinite(x) for x in (value, reference, rtol, atol)):
        return False
    return abs(value - reference) <= tolerance(reference, rtol, atol)


# Typical unit slips: (the kinds of task unit where the slip can happen, factor, hint when the answer
# is factor times the expected value, hint when it is 1/factor of it). A factor is offered only where
# the task's unit makes the slip possible (:func:`_unit_kind`): 2π for a percentage was a wrong hint.
_NAMED_SLIPS = [
    ({"angular_speed"}, 60 / (2 * math.pi),
     "rpm vs rad/s: your answer is 60/2π ≈ 9.55 times the expected value (1 rad/s = 9.55 rpm)",
     "rpm vs rad/s: your answer is 2π/60 ≈ 0.105 times the expected value (1 rpm = 0.105 rad/s)"),
    ({"angular_speed", "frequency"}, 2 * math.pi,
     "Hz vs rad/s: your answer is 2π ≈ 6.28 times the expected value (ω = 2π f)",
     "Hz vs rad/s: your answer is 1/(2π) ≈ 0.159 of the expected value (ω = 2π f)"),
    ({"speed"}, 3.6,
     "km/h vs m/s: your answer is 3.6 times the expected value (1 m/s = 3.6 km/h)",
     "km/h vs m/s: your answer is 1/3.6 of the expected value (1 km/h = 1/3.6 m/s)"),
    ({"angle", "angle_ratio"}, 180 / math.pi,
     "degrees vs radians: your answer is 180/π ≈ 57.3 times the expected value",
     "degrees vs radians: your answer is π/180 ≈ 0.0175 times the expected value"),
    ({"acceleration"}, 9.81,
     "g vs m/s²: your answer is 9.81 times the expected value (1 g = 9.81 m/s²)",
     "g vs m/s²: your answer is 1/9.81 of the expected value (1 g = 9.81 m/s²)"),
    ({"ratio"}, 100.0,
     "% vs fraction: your answer is 100 times the expected value (5 % is 0.05 as a fraction)",
     "% vs fraction: your answer is 1/100 of the expected value (0.05 as a fraction is 5 %)"),
]
_POWERS_OF_TEN = (1, 2, 3, 4, 5, 6, -1, -2, -3, -4, -5, -6)


def _unit_kind(unit: str) -> str | None:
    """What the task's unit measures, for the slips it allows: angular_speed (rad/s, rpm), frequency
    (Hz), speed, angle (rad, deg), angle_ratio ((rad/s)/rad), acceleration, ratio (-, %), force (N, kN,
    Nm); None otherwise."""
    if unit.strip() in NO_UNIT:
        return "ratio"
    try:
        units = _parse_units(unit, False)
    except Exception:  # noqa: BLE001 - a lab's own unit text pint does not know: powers of ten only
        return None
    reg, dim = ureg(), units.dimensionality
    if is_angle_ratio(unit):  # (rad/s)/rad: the gain given per degree instead of per radian
        return "angle_ratio"
    if dim == _PER_TIME():
        return "angular_speed" if _is_angular(units) else "frequency" if _is_hertz(units) else None
    if not dim:
        return "angle" if _is_angular(units) else "ratio"
    for kind, example in (("speed", "m/s"), ("acceleration", "m/s^2"), ("force", "N"), ("force", "N*m")):
        if dim == reg.parse_units(example).dimensionality:
            return kind
    return None


_SLIP_RANK = {"none": 0, "named": 1, "10^n": 2, "combined": 3}


def _slip_candidates(kind: str | None) -> list[tuple[float, str | None, str]]:
    """(factor, hint text or None for a power of ten, the slip's category) of every slip to compare an
    answer with: 1 (no unit slip), the named factors the unit allows, powers of ten, and a named factor
    times a power of ten -- which, when it explains the answer best, is no single slip and gets no hint."""
    out: list[tuple[float, str | None, str]] = [(1.0, None, "none")]
    for n in _POWERS_OF_TEN:
        out.append((10.0**n, None, "10^n"))
    for kinds, factor, too_big, too_small in _NAMED_SLIPS:
        if kind not in kinds:
            continue
        out += [(factor, too_big, "named"), (1 / factor, too_small, "named")]
        for n in _POWERS_OF_TEN:
            out += [(factor * 10.0**n, None, "combined"), (10.0**n / factor, None, "combined")]
    return out


def slip_hints(value: float, reference: float, rtol: float, atol: float, unit: str = "") -> list[str]:
    """Hints for a wrong answer that one typical slip explains (sign, a unit factor, 10^n).

    None for an answer within the tolerance. Of the slips the task's unit allows (and the powers of
    ten, always), the one whose factor explains the answer best is named; a combination of two (10 ×
    9.55) is not named as either."""
    if value == 0 or reference == 0 or not (math.isfinite(value) and math.isfinite(reference)):
        return []
    if within(value, reference, rtol, atol):
        return []
    r_tol = max(rtol, 0.01)  # hints are about the factor, not about the last digit
    wrong_sign = value * reference < 0
    s, t = abs(value), abs(reference)
    best = None
    for factor, text, what in _slip_candidates(_unit_kind(unit)):
        if within(s / factor, t, r_tol, atol):
            # the closest factor; of equal ones (100 is a power of ten and "% vs fraction") the more telling
            key = (round(abs(s / (factor * t) - 1.0), 9), _SLIP_RANK[what])
            if best is None or key < best[0]:
                best = (key, factor, text, what)
    if best is None:
        return []
    _key, factor, text, what = best
    sign_note = " (and the sign is opposite)" if wrong_sign else ""
    if what == "none":
        return ["check the sign: your answer has the right size but the opposite sign"] if wrong_sign else []
    if what == "named":
        return [text + sign_note]
    if what == "combined":
        return []
    n = round(math.log10(factor))
    tip = "check the unit prefix"
    if abs(n) == 3 and _FORCE_LIKE.match(unit.strip() or "x"):
        tip = "N vs kN? the answer is wanted in " + unit.strip()
    elif abs(n) == 3:
        tip = "check the unit prefix (k, m: a factor of 1000)"
    return [f"your answer is a factor of 10^{n} off the expected value{sign_note}: {tip}"]


# What a wrong numeric answer's feedback says, chosen by the teacher per assignment. "How far off"
# gives the reference to better than the tolerance (two attempts solve any task: s / (1 + off)), so
# the default says only the direction; "correct" says only correct or not (as an exam would). The
# slip hints (sign, rpm vs rad/s, 10^n...) stay in every mode: they fire only when the answer is
# right up to that slip, so they tell no more than "correct" would.
FEEDBACK_POLICIES = ("correct", "direction", "distance")
DEFAULT_FEEDBACK = "direction"


def grade_numeric(value: float | None, reference: float | None, rtol: float, atol: float, unit: str = "",
                  feedback: str = "distance") -> dict[str, Any]:
    """Grade one parsed value against the reference -> {correct, score, feedback, hints}.

    ``None`` on either side means "does not exist": correct only when both are None. ``feedback``
    (see :data:`FEEDBACK_POLICIES`) says how much a wrong answer's feedback tells.
    """
    if feedback not in FEEDBACK_POLICIES:
        raise ValueError(f"feedback must be one of {', '.join(FEEDBACK_POLICIES)}, not {feedback!r}")
    if reference is None or (isinstance(reference, float) and not math.isfinite(reference)):
        if value is None:
            return {"correct": True, "score": 1.0, "feedback": "correct", "hints": []}
        return {"correct": False, "score": 0.0, "feedback": "incorrect",
                "hints": ["check whether this value exists at all for your parameter set "
                          "(if it does not, answer 'none')"]}
    if value is None:
        return {"correct": False, "score": 0.0,
                "feedback": "incorrect: the value does exist for your parameter set", "hints": []}
    t, s = float(reference), float(value)
    if within(s, t, rtol, atol):
        return {"correct": True, "score": 1.0, "feedback": "correct", "hints": []}
    hints = slip_hints(s, t, rtol, atol, unit)
    if feedback == "correct":
        text = "incorrect"
    elif feedback == "direction":
        text = f"incorrect ({'too high' if s > t else 'too low'})"
    elif t != 0:
        pct = (s - t) / abs(t) * 100
        size = f"{abs(pct):.3g}" if abs(pct) < 1000 else f"{abs(pct):.0f}"
        text = f"off by {size} % ({'too high' if s > t else 'too low'})"
    else:
        u = "" if unit.strip() in ("", "-") else f" {unit.strip()}"
        text = f"off by {_fmt(abs(s - t))}{u} (the expected value is 0)"
    return {"correct": False, "score": 0.0, "feedback": text, "hints": hints}


# --------------------------------------------------------------------------------------------
# a whole submission
# --------------------------------------------------------------------------------------------


class AnswersInvalid(ValueError):
    """Malformed or unknown answers: ``fields`` = [{"field": "answers.<task>", "message"}]."""

    def __init__(self, fields: list[dict[str, str]]):
        self.fields = fields
        # the message names the first few; the fields list has them all (and is bounded itself)
        more = f"; and {len(fields) - 5} more" if len(fields) > 5 else ""
        super().__init__("; ".join(f"{f['field']}: {f['message']}" for f in fields[:5]) + more)


def tolerance_for(task: Task, tolerances: Mapping[str, Any] | None) -> dict[str, float]:
    """The task's tolerance with the assignment's override for it (if any)."""
    over = dict((tolerances or {}).get(task.id) or {})
    return {"rtol": float(over.get("rtol", task.rtol)), "atol": float(over.get("atol", task.atol))}


def _design_fields(task: Task, exc: ValidationError) -> list[dict[str, str]]:
    out = []
    for e in exc.errors():
        loc = ".".join(str(p) for p in e.get("loc", ()))
        msg = "unknown field" if e.get("type") == "extra_forbidden" else e.get("msg", "invalid")
        out.append({"field": f"answers.{task.id}" + (f".{loc}" if loc else ""), "message": msg})
    return out


MAX_NAMED_UNKNOWN = 10  # unknown answer keys named in a 422
NOT_ANSWERED = "not answered"  # the feedback of a task left empty


def _short(key: str, limit: int = 64) -> str:
    return key if len(key) <= limit else key[:limit] + "…"


def parse_submission(lab: Lab, answers: Mapping[str, Any]) -> dict[str, Any]:
    """Parse every answer; AnswersInvalid listing every bad field (nothing is graded then).

    Numeric answers -> float or None ("does not exist"); design answers -> the validated model as a
    dict. An answer of JSON ``null`` or an empty string means "not answered".
    """
    if not isinstance(answers, Mapping):
        raise AnswersInvalid([{"field": "answers", "message": "expected an object {task_id: answer}"}])
    tasks = {t.id: t for t in lab.tasks}
    fields: list[dict[str, str]] = []
    parsed: dict[str, Any] = {}
    unknown = [k for k in answers if k not in tasks]
    if unknown:
        # one bounded answer however many unknown keys came (60,000 of them made a 422 29 times the
        # request's size): the first few named, shortened, and the valid ids said once
        for task_id in unknown[:MAX_NAMED_UNKNOWN]:
            fields.append({"field": f"answers.{_short(task_id)}", "message": f"unknown task {_short(task_id)!r}"})
        rest = len(unknown) - MAX_NAMED_UNKNOWN
        fields[0]["message"] += f"; valid: {', '.join(tasks)}" + (f" ({rest} more unknown keys not listed)" if rest > 0 else "")
    for task_id, raw in answers.items():
        task = tasks.get(task_id)
        if task is None:
            continue
        if raw is None or (isinstance(raw, str) and not raw.strip()):
            continue  # not answered
        if task.kind == "model":  # a model document (backend/grading_models.py)
            value = grading_models.parse(task, raw, fields)
            if value is not None:
                parsed[task_id] = value
            continue
        if task.kind == "design":
            if isinstance(raw, str):
                try:
                    raw = json.loads(raw)
                except ValueError:
                    fields.append({"field": f"answers.{task_id}", "message": "a design answer is a JSON object"})
                    continue
            if not isinstance(raw, Mapping) or task.design_inputs is None:
                fields.append({"field": f"answers.{task_id}", "message": "a design answer is a JSON object"
                               + (f" with the fields {', '.join(task.design_inputs.model_fields)}" if task.design_inputs else "")})
                continue
            try:
                design = task.design_inputs.model_validate(dict(raw))
            except ValidationError as exc:
                fields.extend(_design_fields(task, exc))
                continue
            infinite = _non_finite_fields(design.model_dump(), f"answers.{task_id}")
            if infinite:
                fields.extend({"field": f, "message": "must be a finite number"} for f in infinite)
                continue
            parsed[task_id] = design.model_dump(mode="json")
            continue
        try:
            parsed[task_id] = parse_answer(raw, task.unit)
        except ParseError as exc:
            fields.append({"field": f"answers.{task_id}", "message": str(exc)})
    if fields:
        raise AnswersInvalid(fields)
    return parsed


def _non_finite_fields(value: Any, where: str) -> list[str]:
    """The fields of a validated design answer that hold inf or NaN (a design model that did not
    forbid them itself): refused like an unreadable number, never handed to the design grader."""
    if isinstance(value, float):
        return [] if math.isfinite(value) else [where]
    if isinstance(value, Mapping):
        return [f for k, v in value.items() for f in _non_finite_fields(v, f"{where}.{k}")]
    if isinstance(value, (list, tuple)):
        return [f for k, v in enumerate(value) for f in _non_finite_fields(v, f"{where}.{k}")]
    return []


def _submitted_text(raw: Any) -> Any:
    if raw is None or isinstance(raw, (dict, list)):
        return raw
    return raw if isinstance(raw, str) else json.dumps(raw)


def grade_submission(lab: Lab, params: Mapping[str, Any], reference_answers: Mapping[str, Any],
                     answers: Mapping[str, Any], tolerances: Mapping[str, Any] | None = None,
                     feedback: str = "distance",
                     reference_models: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Parse and grade a whole submission.

    Returns ``{"score": 0..1, "parsed": {task: value}, "results": {task: {...}}}`` where each result
    has correct, score, submitted (raw), value, unit, feedback, hints, tolerance and, for design
    tasks, checks. The score is weighted by the tasks' weights; unanswered tasks score 0.
    Raises :class:`AnswersInvalid` (nothing graded) when an answer cannot be read.
    """
    parsed = parse_submission(lab, answers)
    param_model = None
    results: dict[str, Any] = {}
    total_w = earned = 0.0
    for task in lab.tasks:
        tol = tolerance_for(task, tolerances)
        raw = answers.get(task.id)
        base = {"submitted": _submitted_text(raw), "value": None, "unit": task.unit, "tolerance": tol, "hints": []}
        if task.id not in parsed:
            result = {**base, "correct": False, "score": 0.0, "feedback": NOT_ANSWERED}
        elif task.kind == "model":  # simulated and compared with the reference model (backend/grading_models.py)
            if param_model is None:
                param_model = lab.validate_parameters(params)
            result = grading_models.grade(task, param_model, parsed[task.id], base,
                                          (reference_models or {}).get(task.id))
        elif task.kind == "design":
            if task.grade_design is None:
                result = {**base, "correct": False, "score": 0.0, "feedback": "this task is graded by your teacher",
                          "checks": [], "value": parsed[task.id]}
            else:
                if param_model is None:
                    param_model = lab.validate_parameters(params)
                design = task.design_inputs.model_validate(parsed[task.id])
                grade: DesignGrade = task.grade_design(param_model, design)
                score = float(grade.score)
                score = min(1.0, max(0.0, score)) if math.isfinite(score) else 0.0  # a broken grader never gives credit
                passed = sum(1 for c in grade.checks if c.get("passed"))
                result = {**base, "value": parsed[task.id], "correct": score >= 1.0 - 1e-9, "score": score,
                          "feedback": "correct" if score >= 1.0 - 1e-9 else
                          f"{passed} of {len(grade.checks)} checks passed ({score * 100:.0f} %)",
                          "checks": list(grade.checks)}
        elif task.id not in reference_answers:
            result = {**base, "value": parsed[task.id], "correct": False, "score": 0.0,
                      "feedback": "this task has no reference answer; your teacher grades it"}
            results[task.id] = result
            continue  # not auto-graded: left out of the weighted score
        else:
            g = grade_numeric(parsed[task.id], reference_answers[task.id], tol["rtol"], tol["atol"], task.unit,
                              feedback)
            result = {**base, "value": parsed[task.id], **g}
        results[task.id] = result
        total_w += task.weight
        earned += task.weight * result["score"]
    score = earned / total_w if total_w > 0 else 0.0
    return {"score": score, "parsed": parsed, "results": results}


# --------------------------------------------------------------------------------------------
# several attempts: what counts
# --------------------------------------------------------------------------------------------

# How attempts make the assignment's score, chosen by the teacher per assignment:
# - "best_per_task": each task counts with its best result over all attempts (PrairieLearn keeps the
#   best score per question); a student who solves the numeric tasks in one attempt and the design
#   tasks in another has solved them all. The default.
# - "best_attempt": the best single submission counts, with its per-task results (an exam-like
#   "hand in one complete answer").
# Either way the score never goes down, and credit earned before a re-roll is kept.
SCORING_POLICIES = ("best_attempt", "best_per_task")
DEFAULT_SCORING = "best_per_task"


def counted_tasks(lab: Lab) -> list[Task]:
    """The tasks that make the weighted score (as :func:`grade_submission` counts them)."""
    return [t for t in lab.tasks if t.kind in ("design", "model") or t.reference is not None]


def _task_entry(result: Mapping[str, Any] | None, attempt: int | None) -> dict[str, Any]:
    result = result or {}
    return {"correct": result.get("correct"), "score": result.get("score"), "answer": result.get("submitted"),
            "attempt": attempt}


def credited(lab: Lab | None, submissions: list[Any], policy: str = DEFAULT_SCORING) -> dict[str, Any]:
    """The score and per-task results that count for one student under ``policy``.

    ``submissions`` (ordered oldest first) have ``score``, ``results`` {task: {correct, score,
    submitted}} and ``attempt``. Returns ``{"score": 0..1 or None, "tasks": {task: {correct, score,
    answer, attempt}}}``; ``attempt`` says which attempt a task's credit comes from. Without
    submissions every value is None. Ties go to the latest attempt.
    """
    if policy not in SCORING_POLICIES:
        raise ValueError(f"scoring must be one of {', '.join(SCORING_POLICIES)}, not {policy!r}")
    task_ids = [t.id for t in lab.tasks] if lab is not None else []
    if not submissions:
        return {"score": None, "tasks": {t: _task_entry(None, None) for t in task_ids}}
    if policy == "best_attempt" or lab is None:
        best = None
        for s in submissions:
            if best is None or s.score >= best.score:
                best = s
        return {"score": best.score,
                "tasks": {t: _task_entry(best.results.get(t), best.attempt) for t in task_ids}}
    tasks: dict[str, dict[str, Any]] = {}
    for t in task_ids:
        entry = _task_entry(None, None)
        for s in submissions:
            r = s.results.get(t)
            if r is None or r.get("feedback") == NOT_ANSWERED:  # an unanswered task is no attempt at it
                continue
            if entry["score"] is None or float(r.get("score") or 0.0) >= float(entry["score"] or 0.0):
                entry = _task_entry(r, s.attempt)
        if entry["score"] is None:  # never answered: as the latest submission shows it
            entry = _task_entry(submissions[-1].results.get(t), None)
        tasks[t] = entry
    counted = counted_tasks(lab)
    total = sum(t.weight for t in counted)
    earned = sum(t.weight * float(tasks[t.id]["score"] or 0.0) for t in counted)
    return {"score": earned / total if total > 0 else 0.0, "tasks": tasks}
