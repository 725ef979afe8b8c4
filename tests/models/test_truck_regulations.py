"""R13 adhesion check: closed forms, the reference file's worked example, the data file."""

import json
import math

import numpy as np
import pytest

from models.brakes import BrakeSystem, KneePointValve, NoValve, ProportionalValve, kth_brake_gain
from models.regulations import DATA_FILE, adhesion_curves, adhesion_fixed_split, check_compliance, load_rules, mfdd

G = 9.81
L = 4.5
LADEN = (18000.0, 4.5 * 11000 / 18000, 1.40)
UNLADEN = (8500.0, 4.5 * 3200 / 8500, 0.95)
GAIN24 = kth_brake_gain(8200.0, 0.5)  # type-24 chambers, r_dyn = 0.5 m
P2U, P2L = UNLADEN[0] * G * UNLADEN[1] / L, LADEN[0] * G * LADEN[1] / L


def by_name(results):
    return {r.name: r for r in results}


@pytest.mark.parametrize("state", [LADEN, UNLADEN])
@pytest.mark.parametrize("g1,g2", [(1e4, 1e4), (1.5e4, 0.8e4), (0.7e4, 1.2e4)])
def test_f1_f2_equal_closed_forms(state, g1, g2):
    m, l1, h = state
    b = BrakeSystem(g1, g2, threshold=0.0, max_pressure=10.0)  # no threshold, no valve: beta constant
    z = np.linspace(0.01, 0.6, 200)
    c = adhesion_curves(b, m, l1, h, L, G, z)
    f1, f2 = adhesion_fixed_split(z, g1 / (g1 + g2), l1, h, L)
    np.testing.assert_allclose(c.f1, f1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c.f2, f2, rtol=0, atol=1e-9)
    # and the closed form itself against T_i / N_i written out
    beta = g1 / (g1 + g2)
    N1 = m * G * (L - l1 + z * h) / L
    np.testing.assert_allclose(f1, beta * z * m * G / N1, rtol=1e-12)


def test_curves_with_valve_are_force_over_load():
    m, l1, h = UNLADEN
    b = BrakeSystem(GAIN24, GAIN24, 0.3, 7.0, ProportionalValve(0.5, 1.0, P2U, P2L))
    z = np.linspace(0.05, 0.6, 50)
    c = adhesion_curves(b, m, l1, h, L, G, z)
    T1 = GAIN24 * (c.p_front - 0.3)
    T2 = GAIN24 * (0.5 * c.p_front - 0.3)
    np.testing.assert_allclose((T1 + T2) / (m * G), z, atol=1e-9)
    np.testing.assert_allclose(c.f2, T2 / (m * G * (l1 - z * h) / L), atol=1e-9)


def test_worked_example_laden_passes_without_valve():
    res = by_name(check_compliance(BrakeSystem(GAIN24, GAIN24, 0.3, 7.0, NoValve()), *LADEN, L, 0.8))
    assert res["braking_rate"].passed and res["lock_sequence"].passed
    assert res["lock_sequence"].extra["route"] == "B"


def test_worked_example_unladen_fails_without_valve():
    res = by_name(check_compliance(BrakeSystem(GAIN24, GAIN24, 0.3, 7.0, NoValve()), *UNLADEN, L, 0.8))
    assert not res["braking_rate"].passed
    assert not res["lock_sequence"].passed
    assert res["braking_rate"].failing_ranges  # the z ranges are reported
    a, b = res["lock_sequence"].failing_ranges[0]
    assert a == pytest.approx(0.15) and b >= 0.30  # rear locks first over the whole (B) range


def test_worked_example_unladen_passes_with_rear_ratio_half():
    b = BrakeSystem(GAIN24, GAIN24, 0.3, 7.0, ProportionalValve(0.5, 1.0, P2U, P2L))
    res = by_name(check_compliance(b, *UNLADEN, L, 0.8))
    assert res["braking_rate"].passed and res["lock_sequence"].passed
    assert res["braking_rate"].margin > 0
    laden = by_name(check_compliance(b, *LADEN, L, 0.8))  # the valve is 1:1 laden
    assert laden["braking_rate"].passed and laden["lock_sequence"].passed


def test_worked_example_ratio_03_passes_a_and_b_but_not_the_band():
    b = BrakeSystem(GAIN24, GAIN24, 0.3, 7.0, ProportionalValve(0.3, 1.0, P2U, P2L))
    res = by_name(check_compliance(b, *UNLADEN, L, 0.8))
    assert res["braking_rate"].passed and res["lock_sequence"].passed
    assert res["lock_sequence"].extra["front_first_passed"]
    assert not res["lock_sequence"].extra["alternative_passed"]


def test_type0_fails_for_weak_brakes():
    b = BrakeSystem(3000.0, 3000.0, 0.3, 7.0)
    res = by_name(check_compliance(b, *LADEN, L, 0.8))
    assert not res["type0"].passed and res["type0"].margin < 0


def test_data_file_has_source_and_flag_for_every_number_and_the_check_reads_it(tmp_path):
    raw = json.loads(DATA_FILE.read_text())
    for group, body in raw.items():
        if group.startswith("_") or group == "sources":
            continue
        items = [body] if "value" in body else [v for v in body.values() if isinstance(v, dict)]
        for item in items:
            assert "source" in item and isinstance(item["confirmed"], bool), (group, item)
    assert "braking_rate.slope" in load_rules().unconfirmed()
    # change a number in a copy of the file: the check follows it
    raw["braking_rate"]["slope"]["value"] = 0.5
    f = tmp_path / "r13.json"
    f.write_text(json.dumps(raw))
    b = BrakeSystem(GAIN24, GAIN24, 0.3, 7.0, ProportionalValve(0.5, 1.0, P2U, P2L))
    strict = load_rules(str(f))
    assert strict.a_slope == 0.5
    assert by_name(check_compliance(b, *UNLADEN, L, 0.8, strict))["braking_rate"].margin != pytest.approx(
        by_name(check_compliance(b, *UNLADEN, L, 0.8))["braking_rate"].margin)


def test_mfdd_of_constant_deceleration():
    a, v0 = 5.0, 60.0
    t = np.linspace(0, v0 / 3.6 / a, 2001)
    v = v0 / 3.6 - a * t
    s = v0 / 3.6 * t - a * t**2 / 2
    assert mfdd(v * 3.6, s, v0) == pytest.approx(a, rel=1e-4)


# ---------------------------------------------------------------------------------------------
# Issue 14 item 10: the check is exact at z_max, at the kinks and between samples
# ---------------------------------------------------------------------------------------------

LINE_A = lambda z: 0.2 + (z - 0.1) / 0.85  # noqa: E731 - line (A) as the data file states it


def test_violation_only_at_full_pressure_fails_with_the_closed_form_margin():
    """The issue's design (default truck, laden): no valve and one threshold, so the split is fixed,
    beta = G1/(G1 + G2); z_max = (G1 + G2)(p_max - p0)/(m g) and f2 = (1 - beta) z L/(l1 - z h) is
    convex, so line (A) minus f2 is smallest at an end: at z_max, f2 lies above line (A)."""
    m, l1, h = LADEN
    g1, g2, p0, pmax = 3369.0, 6000.0, 0.3, 8.792388
    res = by_name(check_compliance(BrakeSystem(g1, g2, p0, pmax, NoValve()), m, l1, h, L, 0.8))
    beta = g1 / (g1 + g2)
    z_max = (g1 + g2) * (pmax - p0) / (m * G)
    f1, f2 = adhesion_fixed_split(z_max, beta, l1, h, L)
    expected = LINE_A(z_max) - max(f1, f2)
    assert expected == pytest.approx(0.612459 - 0.612753, abs=2e-6)  # the numbers
    assert not res["braking_rate"].passed
    assert res["braking_rate"].margin == pytest.approx(expected, abs=1e-12)
    a, b = res["braking_rate"].failing_ranges[-1]
    assert b == pytest.approx(z_max, abs=1e-4)


def _knee_design_by_hand(g1, g2, p0, pk, ratio, m, l1, h):
    """Line (A) minus max(f1, f2) at the knee p = pk of a knee-point valve (both loads the same knee):
    T_i = G_i (p - p0), z = (T1 + T2)/(m g), N_1 = m g (l2 + z h)/L, N_2 = m g (l1 - z h)/L."""
    def at(p):
        p2 = p if p <= pk else pk + ratio * (p - pk)
        t1, t2 = g1 * (p - p0), g2 * (p2 - p0)
        z = (t1 + t2) / (m * G)
        f1 = t1 / (m * G * (L - l1 + z * h) / L)
        f2 = t2 / (m * G * (l1 - z * h) / L)
        return z, LINE_A(z) - max(f1, f2)

    def p_of(z):  # invert z(p), linear on each side of the knee
        p = p0 + z * m * G / (g1 + g2)
        return p if p <= pk else (z * m * G + g1 * p0 + g2 * (p0 - pk + ratio * pk)) / (g1 + g2 * ratio)

    return at, p_of


def test_violation_only_at_the_valve_knee_is_found_with_its_margin():
    m, l1, h = LADEN
    g1, g2, p0, pk, ratio = 3369.0, 10584.0, 0.3, 4.0, 0.2
    at, p_of = _knee_design_by_hand(g1, g2, p0, pk, ratio, m, l1, h)
    z_knee, slack_knee = at(pk)
    assert slack_knee < 0  # the rear curve pokes above line (A) at the knee...
    for z in (math.floor(z_knee * 1000) / 1000, math.ceil(z_knee * 1000) / 1000):
        assert at(p_of(z))[1] > 0  # ...but not at the grid points either side of it
    b = BrakeSystem(g1, g2, p0, 8.0, KneePointValve(pk, pk, ratio, P2U, P2L))
    res = by_name(check_compliance(b, m, l1, h, L, 0.8))
    assert not res["braking_rate"].passed
    assert res["braking_rate"].margin == pytest.approx(slack_knee, abs=1e-12)
    assert res["braking_rate"].failing_ranges == [[round(z_knee, 4), round(z_knee, 4)]]


def test_margin_at_an_interior_minimum_equals_the_stationary_point():
    """Front-dominant fixed split: line (A) minus f1 = beta z L/(l2 + z h) is convex; its minimum is
    where d/dz = 0: 1/0.85 = beta L l2/(l2 + z h)^2, z* = (sqrt(0.85 beta L l2) - l2)/h."""
    m, l1, h = LADEN
    g1, g2 = 10000.0, 4000.0
    beta, l2 = g1 / (g1 + g2), L - l1
    z_star = (math.sqrt(0.85 * beta * L * l2) - l2) / h
    f1, f2 = adhesion_fixed_split(z_star, beta, l1, h, L)
    assert f1 > f2 and 0.1 < z_star < 0.61
    res = by_name(check_compliance(BrakeSystem(g1, g2, 0.3, 8.0), m, l1, h, L, 0.8))
    assert res["braking_rate"].margin == pytest.approx(LINE_A(z_star) - f1, abs=1e-12)
    assert res["braking_rate"].extra["z_worst"] == pytest.approx(z_star, abs=1e-6)


def test_first_lock_rate_equals_the_closed_form():
    """Fixed split: the front reaches mu at z = mu l2/(beta L - mu h), the rear at
    z = mu l1/((1 - beta) L + mu h); the first of the two is the first lock."""
    from models.regulations import first_lock_rate

    m, l1, h = LADEN
    g1, g2, mu = 10000.0, 4000.0, 0.5
    beta, l2 = g1 / (g1 + g2), L - l1
    expected = min(mu * l2 / (beta * L - mu * h), mu * l1 / ((1 - beta) * L + mu * h))
    assert first_lock_rate(BrakeSystem(g1, g2, 0.3, 8.0), m, l1, h, L, G, mu) == pytest.approx(expected, abs=1e-12)
