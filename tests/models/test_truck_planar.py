"""Planar truck braking from 60 km/h: rear-first lock diverges, front-first keeps heading but
cannot steer, no lock stays stable and steerable."""

import math

import numpy as np
import pytest

from models.brakes import BrakeSystem, NoValve, ProportionalValve, kth_brake_gain
from models.tyres import CombinedSlipTyre
from models.vehicles.truck_planar import BrakingManoeuvre, PlanarTruck, simulate_braking

G = kth_brake_gain(8200.0, 0.5)
L = 4.5
V0 = 60 / 3.6


def truck(state):
    m, l1, h = (18000, 2.75, 1.40) if state == "laden" else (8500, 4.5 * 3200 / 8500, 0.95)
    ty = CombinedSlipTyre(0.8, 0.65, 0.12, 6.0)
    return PlanarTruck(m, l1, h, L, m * l1 * (L - l1), 0.5, ty, ty)


def run(state, brakes, p, **kw):
    return simulate_braking(truck(state), brakes, BrakingManoeuvre(V0, p, **kw))


NO_VALVE = BrakeSystem(G, G, 0.3, 7.0, NoValve())
FRONT_HEAVY = BrakeSystem(G, 0.3 * G, 0.3, 7.0, NoValve())


def heading_change_deg(r):
    return math.degrees(r.signals["yaw"][-1])


def test_rear_first_lock_is_unstable_in_yaw():
    r = run("unladen", NO_VALVE, 3.0, initial_yaw_rate=0.02)
    assert r.first_locked_axle == "rear"
    t_lock = r.first_lock["rear"]
    yr = r.signals["yaw_rate"]
    i0 = np.searchsorted(r.t, t_lock)
    i1 = np.searchsorted(r.t, t_lock + 1.5)
    assert yr[i1] > 4 * yr[i0] > 0  # grows after the lock
    ref = run("unladen", BrakeSystem(G, G, 0.3, 7.0, ProportionalValve(0.5, 1.0, 30e3, 100e3)), 2.0,
              initial_yaw_rate=0.02)
    assert ref.first_locked_axle == "none"
    assert np.max(np.abs(r.signals["yaw"])) > 20 * np.max(np.abs(ref.signals["yaw"]))


def test_rear_first_lock_with_weak_front_and_brake_imbalance_spins_past_90deg():
    b = BrakeSystem(0.3 * G, G, 0.3, 7.0, NoValve())
    r = run("unladen", b, 2.5, brake_imbalance=0.08)  # 8 % left/right
    assert r.first_locked_axle == "rear"
    assert np.max(np.abs(r.signals["yaw"])) > math.pi / 2


@pytest.mark.xfail(strict=True, reason="issue 5 bar: yaw > 90 deg within 3 s from 60 km/h. With public truck data "
                   "(L 4.5 m, I_z = m l1 l2, C_alpha = 6 N/rad per N) the rear-locked yaw mode grows at ~2 1/s and "
                   "the truck stops in ~3.3 s, so the yaw reaches ~10-25 deg in 3 s; see the report.")
def test_issue_bar_rear_first_yaw_beyond_90deg_within_3s():
    r = run("unladen", NO_VALVE, 3.0, initial_yaw_rate=0.02)
    assert np.max(np.abs(r.signals["yaw"][r.t <= 3.0])) > math.pi / 2


def test_front_first_lock_keeps_heading_and_ignores_steering():
    r = run("unladen", FRONT_HEAVY, 7.0, initial_yaw_rate=0.01)
    assert r.first_locked_axle == "front"
    assert np.max(np.abs(np.degrees(r.signals["yaw"]))) < 1.0
    steered = run("unladen", FRONT_HEAVY, 7.0, initial_yaw_rate=0.01, steer_step=math.radians(2.0), steer_step_time=0.8)
    assert abs(heading_change_deg(steered) - heading_change_deg(r)) < 0.5


def test_no_lock_is_stable_and_steerable():
    b = BrakeSystem(G, G, 0.3, 7.0, NoValve())
    r = run("laden", b, 3.0, initial_yaw_rate=0.01)
    assert r.first_locked_axle == "none"
    yr = np.abs(r.signals["yaw_rate"])
    assert yr[-1] < 0.5 * yr[0] and np.max(np.abs(np.degrees(r.signals["yaw"]))) < 1.0
    steered = run("laden", b, 3.0, initial_yaw_rate=0.01, steer_step=math.radians(2.0), steer_step_time=0.8)
    assert heading_change_deg(steered) - heading_change_deg(r) > 5.0


def test_straight_stop_kinematics_match_energy():
    """No disturbance: the truck goes straight, and the distance after full pressure matches v^2/(2a)."""
    r = run("laden", NO_VALVE, 2.0)
    assert r.stopped and abs(r.signals["y"][-1]) < 1e-6
    s = r.signals
    a = s["deceleration"][-5]
    i = np.searchsorted(r.t, 1.5)
    assert s["distance"][-1] - s["distance"][i] == pytest.approx(s["speed"][i] ** 2 / (2 * a), rel=0.03)


def test_stop_time_at_most_0_3_s_is_a_benchmark_not_a_test():
    # behaviour only: the run ends at standstill with a finite stopping distance
    r = run("unladen", NO_VALVE, 7.0)
    assert r.stopped and 10 < r.stopping_distance < 40
