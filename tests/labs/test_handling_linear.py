"""The handling lab as a student uses it: identify the bicycle from the lab's own experiments and
compare it with the linearised complex model; the course's observations; the driver loop; the
dslin.mat export; bad inputs; per-student parameter sets."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from pydantic import ValidationError

from backend.results import data_mat, pack, summarize, unpack
from labs import get_lab
from labs.handling_linear import WHEELS, HandlingParameters, axle_distances, cornering
from models.linear import read_dslin

LAB = get_lab("handling-linear")
G = 9.81
SPEED = 30.0


def _run(experiment, inputs=None, params=None):
    return LAB.run(experiment, {**LAB.default_parameters(), **(params or {})}, inputs or {})


@pytest.fixture(scope="module")
def identified():
    """Bicycle parameters found the student's way, from the lab's experiments only."""
    p = HandlingParameters()
    r = _run("straight-ahead", {"speed": SPEED})
    Fz = [r.metric(f"normal_force_{w}") for w in WHEELS]
    m = sum(Fz) / G
    L = p.wheelbase
    f = L * (Fz[2] + Fz[3]) / (m * G)
    b = L - f
    r = _run("sine-steer")
    i_s = r.metric("steering_wheel_amplitude") / r.metric("road_wheel_amplitude")
    sw = p.task_steering_angle
    r = _run("steady-cornering", {"speed": SPEED, "steering_wheel_angle": sw})
    ay, yr = r.metric("lateral_acceleration"), r.metric("yaw_rate")
    assert r.metrics["body_slip_angle"].unit == "rad"  # as the formulas take it, beside r in rad/s
    beta = r.metric("body_slip_angle")
    delta = math.radians(sw) / i_s
    C12 = m * ay * b / L / (delta - beta - f * yr / SPEED)
    C34 = m * ay * f / L / (-beta + b * yr / SPEED)
    J_unsprung = (2 * p.unsprung_mass_front * (f**2 + (p.track_front / 2) ** 2)
                  + 2 * p.unsprung_mass_rear * (b**2 + (p.track_rear / 2) ** 2))
    return {"mass": m, "yaw_inertia": p.sprung_yaw_inertia + J_unsprung, "front_distance": f, "rear_distance": b,
            "front_stiffness": C12, "rear_stiffness": C34, "steering_ratio": i_s, "_unsprung": J_unsprung}


def test_identified_answers_are_graded_correct(identified):
    ref = LAB.reference_answers(LAB.default_parameters())
    mine = {"front_distance": identified["front_distance"], "rear_distance": identified["rear_distance"],
            "front_cornering_stiffness": identified["front_stiffness"],
            "rear_cornering_stiffness": identified["rear_stiffness"], "steering_ratio": identified["steering_ratio"],
            "unsprung_yaw_inertia": identified["_unsprung"]}
    for task_id, value in mine.items():
        t = LAB.task(task_id)
        assert abs(value - ref[task_id]) <= max(t.atol, t.rtol * abs(ref[task_id])), task_id
    # the hidden truth they approximate: the lever rule and the kinematic steering ratio
    p = HandlingParameters()
    m = p.sprung_mass + 2 * (p.unsprung_mass_front + p.unsprung_mass_rear)
    f_true = (p.sprung_mass * p.sprung_cg_to_front + 2 * p.unsprung_mass_rear * p.wheelbase) / m
    assert identified["front_distance"] == pytest.approx(f_true, abs=1e-6)
    assert identified["steering_ratio"] == pytest.approx(p.steering_ratio, rel=0.015)


def test_identified_bicycle_matches_the_complex_model_within_1_dB_below_1_rad_s(identified):
    """Quality bar: parameters identified as a student would give a bicycle within 1 dB below 1 rad/s."""
    inputs = {k: v for k, v in identified.items() if not k.startswith("_")}
    r = _run("bicycle", {**inputs, "speeds": [10.0, 20.0, 30.0, 40.0], "omega_min": 0.1, "omega_max": 300.0,
                         "points": 400})
    for v in ("10", "20", "30", "40"):
        assert r.metric(f"max_magnitude_difference_below_1_{v}") <= 1.0
        assert r.metric(f"bicycle_yaw_rate_gain_{v}") == pytest.approx(r.metric(f"complex_yaw_rate_gain_{v}"), rel=0.03)
    # the bicycle's overlay datasets: one complex and one bicycle per speed
    labels = [d.label for d in r.datasets if d.name == "bode"]
    assert labels == [f"{m} {v} m/s" for v in (10, 20, 30, 40) for m in ("complex", "bicycle")]


@pytest.mark.parametrize("speed", [15.0, 20.0])
def test_course_observations_phase_departs_first_shape_holds_long(identified, speed):
    """Paper 5.3: the bicycle departs from the complex model in phase already at about 1 rad/s, in
    magnitude at about 4 rad/s, and keeps the shape up to about 70 rad/s.

    "Departs" is measured (labs.handling_linear): the first frequency where the yaw-rate responses
    differ by 1.75 % in phase (1 deg) or in magnitude (0.15 dB). Asserted within a factor 1.5 of the
    paper's values, in its order. At 15-20 m/s; at 30 m/s and above the body's roll (camber and roll
    steer, a phase lead) holds the phases together to about 4 rad/s (see the next test)."""
    inputs = {k: v for k, v in identified.items() if not k.startswith("_")}
    r = _run("bicycle", {**inputs, "speeds": [speed], "omega_min": 0.1, "omega_max": 300.0, "points": 800})
    tag = f"{speed:g}"
    phase_dep = r.metric(f"phase_departure_frequency_{tag}")
    mag_dep = r.metric(f"magnitude_departure_frequency_{tag}")
    assert 1.0 / 1.5 <= phase_dep <= 1.0 * 1.5
    assert 4.0 / 1.5 <= mag_dep <= 4.0 * 1.5
    assert phase_dep < mag_dep / 2  # phase first, clearly
    complex_, bike = [d for d in r.datasets if d.name == "bode"]
    w = complex_.x.values
    dmag = np.abs(complex_.get("yaw_rate_magnitude").values - bike.get("yaw_rate_magnitude").values)
    # the shape holds to about 70 rad/s (3.4 dB there at 15 m/s: within 3 dB to 50 rad/s)
    assert np.max(dmag[w <= {15.0: 50.0, 20.0: 70.0}[speed]]) < 3.0
    assert np.max(dmag) > 3.0  # ... and is lost above it


def test_at_the_task_speed_the_phases_part_later_and_the_task_answer_matches(identified):
    """At 30 m/s (the teacher's default speed) the phases part by 1 deg only near 4 rad/s and by
    10 deg near 7 rad/s (the task's parting frequency): said in the student text, not hidden."""
    inputs = {k: v for k, v in identified.items() if not k.startswith("_")}
    r = _run("bicycle", {**inputs, "speeds": [SPEED], "omega_min": 0.1, "omega_max": 300.0, "points": 600})
    assert 2.5 < r.metric("phase_departure_frequency_30") < 6.0
    assert 2.0 < r.metric("magnitude_departure_frequency_30") < 6.0
    part = r.metric("phase_parting_frequency_30")
    assert 5.0 < part < 10.0
    assert part == pytest.approx(LAB.reference_answers(LAB.default_parameters())["phase_parting_frequency"], rel=0.15)


def test_driver_loop_resonance_grows_as_preview_time_falls():
    """Paper 5.6 at 30 m/s with steering ratio 19: the peak grows from T_p 0.8 to 0.4 to 0.2 s, and
    the closed-loop poles are reported with their damping."""
    r = _run("driver-loop", {"speed": 30.0, "driver_steering_ratio": 19.0, "preview_times": [0.8, 0.4, 0.2]})
    peaks = [r.metric(f"peak_magnitude_{t}") for t in ("0_8", "0_4", "0_2")]
    assert peaks[0] < peaks[1] < peaks[2]
    damping = [r.metric(f"damping_{t}") for t in ("0_8", "0_4", "0_2")]
    assert damping[0] > damping[1] > damping[2]
    assert all(r.metric(f"stable_{t}") for t in ("0_8", "0_4", "0_2"))  # with the default 0.05 s lag
    poles = next(t for t in r.tables if t.name == "closed_loop_poles")
    assert {row[0] for row in poles.rows} == {0.8, 0.4, 0.2}
    # each loop follows a constant path offset: |y/y_ref| -> 0 dB at low frequency
    for d in (d for d in r.datasets if d.name == "bode"):
        assert d.get("magnitude").values[0] == pytest.approx(0.0, abs=0.05)


def test_driver_loop_instability_is_reported_not_hidden():
    r = _run("driver-loop", {"speed": 30.0, "driver_steering_ratio": 19.0, "preview_times": [0.8, 0.2],
                             "driver_lag": 0.15})
    assert r.metric("stable_0_8") is True
    assert r.metric("stable_0_2") is False
    assert r.metric("least_damping_0_2") < 0
    assert any("UNSTABLE" in m and "0.2" in m for m in r.messages)
    assert r.metrics["peak_magnitude_0_2"].note


def test_linearise_exports_dslin_that_reads_back_into_the_same_system():
    r = _run("linearise", {"speed": 25.0, "points": 40})
    assert r.metric("trim_residual") <= 1e-8
    assert r.metric("states") >= 30
    stored = unpack(summarize(r), pack(r))  # through storage, as the API serves it
    blob, stem = data_mat(stored)
    assert stem == "dslin"
    sys = read_dslin(io.BytesIO(blob))
    mats = {m.name: m for m in r.matrices}
    for k in "ABCD":
        np.testing.assert_array_equal(getattr(sys, k), mats[k].values)
    assert list(sys.state_labels) == mats["A"].rows
    assert list(sys.output_labels) == ["yaw_rate", "lateral_acceleration"]
    gain = r.metric("yaw_rate_gain")
    sc = _run("steady-cornering", {"speed": 25.0, "steering_wheel_angle": 2.0})
    assert sc.metric("yaw_rate") / math.radians(2.0) == pytest.approx(gain, rel=0.02)


def test_steady_cornering_gives_its_angles_in_one_unit_with_the_yaw_rate():
    """Body slip in rad beside the yaw rate in rad/s (it was degrees): every angle of the experiment in
    rad, declared as returned, and the same physical quantity as before (the trim's atan2(v_y, v_x))."""
    p = HandlingParameters()
    r = _run("steady-cornering", {"speed": 25.0, "steering_wheel_angle": 10.0})
    angles = {n: m.unit for n, m in r.metrics.items() if "angle" in n}
    assert set(angles) >= {"body_slip_angle", "roll_angle"} | {f"road_wheel_angle_{w}" for w in WHEELS}
    assert set(angles.values()) == {"rad"}, angles
    assert r.metrics["yaw_rate"].unit == "rad/s"
    (wheels,) = r.tables
    assert wheels.units[wheels.columns.index("road_wheel_angle")] == "rad"
    declared = {m.name: m.unit for m in LAB.experiment("steady-cornering").metrics}
    assert all(r.metrics[n].unit == u for n, u in declared.items()), declared
    op = cornering(p, 25.0, 10.0)
    assert r.metric("body_slip_angle") == pytest.approx(math.atan2(op.x[1], op.x[0]), rel=1e-12)
    # the road wheels turn by delta_H / i_s less the steering compliance's give (in rad, as beta): a
    # degree-valued angle would be 57 times this
    mean_front = 0.5 * (r.metric("road_wheel_angle_fl") + r.metric("road_wheel_angle_fr"))
    assert 0.5 < mean_front / (math.radians(10.0) / p.steering_ratio) < 1.0
    # the rear axle's slip angle -beta + b r / v is small and positive in a left turn, as the formulas say
    _f, b = axle_distances(p)
    alpha_r = -r.metric("body_slip_angle") + b * r.metric("yaw_rate") / 25.0
    assert 0 < alpha_r < math.radians(2)


def test_step_steer_returns_the_animation_signals():
    r = _run("step-steer", {"duration": 3.0})
    exp = LAB.experiment("step-steer")
    d = r.dataset("time")
    for name in exp.animation.signals.values():
        d.get(name)
    assert r.metric("final_yaw_rate") > 0
    assert np.max(np.abs(d.get("roll_angle").values)) > 0.1
    # the body's heave for the 3D view: the model's heave state, m from static, z up; 0 before the step,
    # then a fraction of a millimetre (no jacking in this model: the car pitches as it slows)
    heave = d.get("heave")
    assert heave.unit == "m"
    h = np.asarray(heave.values)
    t = np.asarray(d.x.values)
    assert np.max(np.abs(h[t <= 0.5])) < 1e-6
    assert 1e-6 < np.max(np.abs(h)) < 1e-3


@pytest.mark.parametrize("experiment,inputs,field", [
    ("driver-loop", {"preview_times": []}, "preview_times"),
    ("driver-loop", {"preview_times": [0.01]}, "preview_times"),
    ("bicycle", {"speeds": [0.0]}, "speeds"),
    ("linearise", {"omega_min": 10.0, "omega_max": 5.0}, "omega"),
    ("steady-cornering", {"speed": 1e9}, "speed"),
    ("sine-steer", {"road_mu": 0.0}, "road_mu"),
])
def test_bad_inputs_name_the_field(experiment, inputs, field):
    with pytest.raises(ValidationError) as err:
        _run(experiment, inputs)
    assert field in str(err.value)


def test_parameter_sets_vary_and_give_finite_answers():
    rng = np.random.default_rng(7)
    sets = [LAB.generate_parameters(rng) for _ in range(2)]
    assert sets[0] != sets[1]
    for values in sets:
        answers = LAB.reference_answers(values)
        assert all(v is not None and math.isfinite(v) for v in answers.values()), answers
        assert answers["steering_ratio"] == pytest.approx(values["steering_ratio"], rel=0.015)
    with pytest.raises(ValidationError):
        LAB.validate_parameters({"sprung_cg_to_front": 0.1})


def test_the_papers_printed_21_element_would_not_match_the_car(identified):
    """Equation 1 as printed, -(f C12 + b C34)/(J_z v), with the same identified parameters: the
    bicycle is unstable and misses the complex model by far; the corrected element matches it."""
    import control

    from labs.handling_linear import _vehicle_outputs, linear_car
    from models.linear import bode
    from models.vehicles.bicycle import Bicycle

    inputs = {k: v for k, v in identified.items() if not k.startswith("_")}
    bike = Bicycle(**inputs)
    A, B, C, D = bike.matrices(SPEED)
    A[1, 0] = -(bike.front_distance * bike.front_stiffness + bike.rear_distance * bike.rear_stiffness) / (
        bike.yaw_inertia * SPEED)
    C[1] = A[0] + np.array([0.0, SPEED])
    printed = control.ss(A, B, C, D)
    assert np.max(np.linalg.eigvals(A).real) > 0
    lin = _vehicle_outputs(linear_car(HandlingParameters(), SPEED).sys)
    w = np.logspace(-1, 0, 30)
    ref = bode(lin, w, 0, "yaw_rate").magnitude_db
    assert np.max(np.abs(ref - bode(printed, w, 0, 0).magnitude_db)) > 10.0
    assert np.max(np.abs(ref - bode(bike.state_space(SPEED), w, 0, "yaw_rate").magnitude_db)) < 1.0


@pytest.mark.parametrize("experiment, inputs", [
    ("linearise", {}),
    ("linearise", {"points": 1200, "omega_min": 0.05, "omega_max": 1500.0}),
    ("bicycle", {}),
    ("bicycle", {"points": 500, "speeds": [10.0, 20.0, 30.0, 40.0, 50.0]}),
    ("driver-loop", {}),
    ("driver-loop", {"points": 800, "preview_times": [0.2, 0.5, 1.0, 1.5, 2.0, 0.3], "driver_lag": 0.0}),
    ("straight-ahead", {}),
    ("steady-cornering", {}),
    ("sine-steer", {"duration": 1.0}),  # 201 samples: the floor of the sample count
    ("sine-steer", {"duration": 10.0, "frequency": 3.0}),  # 2001: its ceiling
    ("sine-steer", {"duration": 6.0, "frequency": 1.1}),  # 661: in between
    ("step-steer", {"duration": 1.0}),
    ("step-steer", {"duration": 2.5, "ramp_time": 0.0}),
])
def test_declared_output_size_is_the_size_of_the_result(experiment, inputs):
    """The up-front output check (issue 8.3): every experiment of this lab declares its size exactly,
    counted against the arrays a real run returns (state counts and sample counts included)."""
    exp = LAB.experiment(experiment)
    declared = exp.expected_points(LAB.validate_parameters({}), exp.inputs.model_validate(inputs))
    assert declared == _run(experiment, inputs).n_points()


def test_model_variants_answer_what_adds_the_phase_lag(identified):
    """The lab's question "what adds the extra phase lag?" answered by experiment (model variants), with the
    figures the lab text gives: against the identified bicycle the complex model lags by ~12 ms at low
    frequency at 30 m/s; without tyre relaxation ~8 ms less, at exactly the same steady-state gain."""
    bike = {k: v for k, v in identified.items() if not k.startswith("_")}
    full = _run("bicycle", {**bike, "speeds": [SPEED]})
    no_relax = _run("bicycle", {**bike, "speeds": [SPEED], "tyre_relaxation": False})
    assert 10.0 < full.metric("extra_yaw_rate_delay_30") < 15.0
    drop = full.metric("extra_yaw_rate_delay_30") - no_relax.metric("extra_yaw_rate_delay_30")
    assert 6.0 < drop < 10.0
    assert no_relax.metric("complex_yaw_rate_gain_30") == pytest.approx(full.metric("complex_yaw_rate_gain_30"), rel=1e-8)
    assert any("without tyre relaxation" in (d.label or "") for d in no_relax.datasets)
    lin = _run("linearise", {"speed": SPEED, "points": 20})
    lin_off = _run("linearise", {"speed": SPEED, "points": 20, "tyre_relaxation": False})
    assert lin.metric("yaw_rate_delay") - lin_off.metric("yaw_rate_delay") == pytest.approx(drop, rel=1e-6)
    steer = _run("step-steer", {"duration": 1.0, "steering_compliance": False})
    assert steer.metric("final_yaw_rate") > _run("step-steer", {"duration": 1.0}).metric("final_yaw_rate")


def test_model_variant_inputs_are_booleans():
    with pytest.raises(ValidationError) as err:
        _run("linearise", {"tyre_relaxation": "maybe"})
    assert "tyre_relaxation" in str(err.value)
