"""Brake gains, threshold, pressure lag and the valve curves."""

import math

import numpy as np
import pytest

from models.brakes import BrakeSystem, KneePointValve, NoValve, ProportionalValve, kth_brake_gain, lag_step

PU, PL = 30e3, 100e3  # calibration rear loads, N


def test_kth_gain_matches_course_formula():
    # T = F_ch(6.1) (p - 0.3)/(6.1 - 0.3) * 3.95/r  -> at 6.1 bar exactly F_ch * 3.95/r
    g = kth_brake_gain(8200.0, 0.5)
    assert g * (6.1 - 0.3) == pytest.approx(8200.0 * 3.95 / 0.5, rel=1e-12)


def test_threshold_and_gain():
    b = BrakeSystem(10000.0, 8000.0, threshold=0.3, max_pressure=7.0)
    assert b.axle_forces(0.2, PU) == (0.0, 0.0)
    t1, t2 = b.axle_forces(5.3, PU)
    assert t1 == pytest.approx(50000.0) and t2 == pytest.approx(40000.0)


def test_proportional_valve_ratio_is_linear_in_load_and_clipped():
    v = ProportionalValve(0.4, 1.0, PU, PL)
    assert v.ratio(PU) == pytest.approx(0.4)
    assert v.ratio(PL) == pytest.approx(1.0)
    assert v.ratio((PU + PL) / 2) == pytest.approx(0.7)
    assert v.ratio(0.5 * PU) == pytest.approx(0.4)  # clipped
    assert v.ratio(2 * PL) == pytest.approx(1.0)
    p = np.linspace(0, 8, 17)
    np.testing.assert_allclose(v.output(p, PU), 0.4 * p)


def test_knee_valve_curve():
    v = KneePointValve(knee_unladen=1.5, knee_laden=6.0, ratio=0.3, load_unladen=PU, load_laden=PL)
    assert v.knee(PU) == pytest.approx(1.5) and v.knee(PL) == pytest.approx(6.0)
    p = np.array([0.0, 1.0, 1.5, 2.5, 7.0])
    np.testing.assert_allclose(v.output(p, PU), [0.0, 1.0, 1.5, 1.8, 3.15])
    np.testing.assert_allclose(v.output(p, PL), [0.0, 1.0, 1.5, 2.5, 6.3])
    assert v.output(2.5, PU) == pytest.approx(1.8)  # scalar path equals array path


def test_no_valve_passes_pressure():
    assert NoValve().output(3.3, PU) == 3.3


def test_pressure_grid_contains_kinks():
    b = BrakeSystem(1e4, 1e4, 0.3, 7.0, ProportionalValve(0.5, 1.0, PU, PL))
    grid = b.pressure_grid(PU, n=11)
    assert np.any(np.isclose(grid, 0.3)) and np.any(np.isclose(grid, 0.6))


def test_lag_step_is_exact_first_order():
    p, tau, dt = 0.0, 0.25, 1e-3
    for _ in range(250):
        p = lag_step(p, 7.0, dt, tau)
    assert p == pytest.approx(7.0 * (1 - math.exp(-1.0)), rel=1e-12)


@pytest.mark.parametrize("kw,field", [(dict(front_gain=0.0), "front_gain"), (dict(rear_gain=-1.0), "rear_gain"),
                                      (dict(threshold=8.0), "threshold"), (dict(time_constant=0.0), "time_constant")])
def test_bad_brake_values_raise_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        BrakeSystem(**{**dict(front_gain=1e4, rear_gain=1e4), **kw})


def test_bad_valve_values_raise():
    with pytest.raises(ValueError, match="ratio_unladen"):
        ProportionalValve(0.0, 1.0, PU, PL)
    with pytest.raises(ValueError, match="load_laden"):
        ProportionalValve(0.5, 1.0, PL, PU)
    with pytest.raises(ValueError, match="ratio"):
        KneePointValve(1.0, 2.0, 1.5, PU, PL)
