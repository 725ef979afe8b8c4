"""R13 adhesion check: closed forms, the reference file's worked example, the data file."""

import json

import numpy as np
import pytest

from models.brakes import BrakeSystem, NoValve, ProportionalValve, kth_brake_gain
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
