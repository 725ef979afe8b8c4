"""The truck-braking lab: parameters, experiments, tasks, texts."""

import numpy as np
import pytest
from pydantic import ValidationError

from labs import get_lab
from labs.base import parameter_specs

LAB = get_lab("truck-braking")
P = LAB.default_parameters()
G = 9.81


def test_lab_registered_with_text_sections():
    texts = LAB.texts()
    assert {"explore", "execute", "evaluate"} <= set(texts)
    assert "$$" in texts["explore"]


def test_hidden_parameters_are_masses_and_cog():
    assert LAB.hidden_parameters() == {f"{q}_{s}" for q in ("mass", "cg_x", "cg_height") for s in ("laden", "unladen")}
    specs = {s["name"]: s for s in parameter_specs(LAB.parameters)}
    assert specs["scale_resolution"]["teacher_set"] and specs["scale_noise"]["teacher_set"]


def test_generated_parameters_keep_axle_loads_within_eu_limits():
    rng = np.random.default_rng(0)
    for _ in range(200):
        p = LAB.generate_parameters(rng)
        for s in ("laden", "unladen"):
            m, l1, L = p[f"mass_{s}"], p[f"cg_x_{s}"], p["wheelbase"]
            assert m <= 18000 and m * (L - l1) / L <= 10000 and m * l1 / L <= 11500


@pytest.mark.parametrize("field,value", [("wheelbase", -1.0), ("road_mu_peak", 0.0), ("mass_laden", 1e6)])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValidationError) as e:
        LAB.validate_parameters({field: value})
    assert field in str(e.value)


@pytest.mark.parametrize("exp,inputs,field", [
    ("axle-scales", {"acceleration": 5.0}, "acceleration"),
    ("brake-design", {"front_brake_gain": -3}, "front_brake_gain"),
    ("brake-design", {"valve": "magic"}, "valve"),
    ("straight-braking", {"initial_speed": 500}, "initial_speed"),
])
def test_bad_inputs_name_the_field(exp, inputs, field):
    with pytest.raises(ValidationError) as e:
        LAB.run(exp, P, inputs)
    assert field in str(e.value)


def readings(params, state, a):
    r = LAB.run("axle-scales", params, {"load_state": state, "acceleration": a})
    return r.metric("axle_load_front"), r.metric("axle_load_rear"), r.metric("measured_acceleration")


def test_scales_are_deterministic_and_resolution_applies():
    a = readings(P, "laden", 1.5)
    assert a == readings(P, "laden", 1.5)
    assert (a[0] / G) % 10 == pytest.approx(0, abs=1e-6) or (a[0] / G) % 10 == pytest.approx(10, abs=1e-6)


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("state", ["laden", "unladen"])
def test_tasks_answerable_from_scale_readings_within_tolerance(seed, state):
    params = LAB.generate_parameters(np.random.default_rng(seed))
    ref = LAB.reference_answers(params)
    L = params["wheelbase"]
    W10, W20, _ = readings(params, state, 0.0)
    m = (W10 + W20) / G
    l1 = L * W20 / (W10 + W20)
    hs = []
    for acc in (1.5, -1.5):
        _, W2, a_meas = readings(params, state, acc)
        hs.append(L * (W2 - W20) / (m * a_meas))
    h = float(np.mean(hs))
    for task, value in ((f"mass_{state}", m), (f"cg_x_{state}", l1), (f"cg_height_{state}", h)):
        t = LAB.task(task)
        target = ref[task]
        assert abs(value - target) <= max(t.atol, t.rtol * abs(target)), (task, value, target)


def test_brake_design_result_shape_and_worked_example():
    params = {**P, "wheelbase": 4.5, "tyre_radius": 0.5}
    r = LAB.run("brake-design", params, {})
    assert r.metric("laden_braking_rate_pass") is True
    assert r.metric("unladen_braking_rate_pass") is False and r.metric("unladen_lock_sequence_pass") is False
    assert r.metric("unladen_braking_rate_failing_z") != "none"
    d = r.dataset("adhesion_unladen")
    assert d.x.name == "z" and d.label == "unladen"
    for name in ("f1", "f2", "ideal", "limit_braking_rate", "band_upper", "band_lower", "limit_rear"):
        d.get(name)
    ok = LAB.run("brake-design", params, {"valve": "proportional", "rear_ratio_unladen": 0.5})
    assert ok.metric("unladen_braking_rate_pass") and ok.metric("unladen_lock_sequence_pass")
    exp = LAB.experiment("brake-design")
    assert {p.dataset for p in exp.plots} == {"adhesion_laden", "adhesion_unladen"}


def test_design_task_partial_credit_and_reference_passes():
    task = LAB.task("brake_design")
    p = LAB.validate_parameters(P)
    bad = task.grade_design(p, task.design_inputs())
    assert 0 < bad.score < 1 and len(bad.checks) == 6
    assert {c["name"] for c in bad.checks if not c["passed"]} >= {"unladen: braking_rate", "unladen: lock_sequence"}
    rng = np.random.default_rng(7)
    for _ in range(3):
        params = LAB.validate_parameters(LAB.generate_parameters(rng))
        ref = task.reference(params)
        assert task.grade_design(params, ref).score == pytest.approx(1.0)


def test_straight_braking_result_animation_and_metrics():
    r = LAB.run("straight-braking", P, {"load_state": "unladen"})
    d = r.dataset("time")
    exp = LAB.experiment("straight-braking")
    for role, name in exp.animation.signals.items():
        d.get(name)
    lk = d.get("locked_rear").values
    assert set(np.unique(lk)) <= {0.0, 1.0}
    assert r.metric("first_locked_axle") == "rear"  # no valve, unladen
    assert r.metric("stopping_distance") > 0 and r.metric("mfdd") > 0
    good = LAB.run("straight-braking", P, {"load_state": "unladen", "valve": "proportional", "rear_ratio_unladen": 0.5,
                                           "demand_pressure": 3.0})
    assert good.metric("first_locked_axle") == "none"


def test_stopping_distance_task_regrades_the_students_own_design():
    """The answer is {design fields..., stopping_distance}; the grader re-runs that design in the task's case
    (laden, 60 km/h, step to the design's max_pressure, no disturbance) -- the same run a student makes."""
    task = LAB.task("stopping_distance")
    assert task.kind == "design" and task.grade_design is not None
    params = LAB.validate_parameters(P)
    own = {"front_brake_gain": 14000.0, "rear_brake_gain": 9000.0, "valve": "proportional", "rear_ratio_unladen": 0.45,
           "max_pressure": 6.5}
    r = LAB.run("straight-braking", P, {**own, "load_state": "laden", "initial_speed": 60.0, "demand_kind": "step",
                                         "demand_pressure": 6.5, "initial_yaw_rate": 0.0})
    s = r.metric("stopping_distance")
    assert 15 < s < 36.7  # within the R13 limit 0.15 v + v^2/130
    grade = lambda dist: task.grade_design(params, task.design_inputs(**own, stopping_distance=dist))  # noqa: E731
    ok = grade(s)
    assert ok.score == 1.0 and ok.checks[0]["passed"] and "within the R13 Type-0 limit 36.7 m" in ok.checks[0]["detail"]
    assert grade(s * 1.04).score == 1.0 and grade(s * 1.06).score == 0.0
    # another design gives another distance: the answer belongs to the design it names
    other = task.grade_design(params, task.design_inputs(**{**own, "max_pressure": 4.0}, stopping_distance=s))
    assert other.score == 0.0 and f"you gave {s:.2f} m" in other.checks[0]["detail"]
    weak = task.grade_design(params, task.design_inputs(front_brake_gain=500.0, rear_brake_gain=500.0, stopping_distance=30.0))
    assert weak.score == 0.0 and "does not stop" in weak.checks[0]["detail"]
    # the example answer for teachers (reference design + its distance) grades full marks
    ref = LAB.reference_answers(P)["stopping_distance"]
    assert set(ref) == set(task.design_inputs.model_fields) and 15 < ref["stopping_distance"] < 36.7
    assert task.grade_design(params, task.design_inputs(**ref)).score == 1.0


# --------------------------------------------------------------------------------------------
# brake-design: the check computes with the student's estimates (issue 11.1)
# --------------------------------------------------------------------------------------------

TRUE_TRUCK = {n: P[n] for n in LAB.hidden_parameters()}


def _estimates(values):
    return {f"{n}_estimate": v for n, v in values.items()}


def _outputs(r):
    """Everything a brake-design result shows, comparable with == (NaN, the curves' gaps, as None)."""
    def values(series):
        return [None if np.isnan(v) else float(v) for v in series.values]
    return ({k: m.value for k, m in r.metrics.items()},
            [(d.name, [values(s) for s in [d.x, *d.series]]) for d in r.datasets], r.tables[0].rows)


def test_brake_design_declares_one_estimate_per_hidden_parameter():
    exp = LAB.experiment("brake-design")
    assert set(exp.estimates.values()) == LAB.hidden_parameters()
    specs = {s["name"]: s for s in parameter_specs(exp.inputs)}
    for name, param_name in exp.estimates.items():
        spec = specs[name]  # the Execute form's field: a number with the parameter's unit and bounds
        meta = {s["name"]: s for s in parameter_specs(LAB.parameters)}[param_name]
        assert spec["type"] == "number" and spec["unit"] == meta["unit"] and spec["default"] is None
        assert spec["maximum"] == meta["maximum"] and spec["exclusive_minimum"] == meta["exclusive_minimum"]
        assert "measured" in spec["description"] and "axle scales" in spec["description"]


def test_omitted_estimates_are_the_true_truck_and_match_the_textbook():
    """Sandbox: no estimate given = the parameters' values (results as before the estimates existed).
    Without a valve, at full pressure m z g = (gain_f + gain_r)(p_full - p_0)."""
    design = {"valve": "none", "front_brake_gain": 11169.0, "rear_brake_gain": 11169.0}
    omitted = LAB.run("brake-design", P, design)
    explicit = LAB.run("brake-design", P, {**design, **_estimates(TRUE_TRUCK)})
    assert _outputs(omitted) == _outputs(explicit)
    for s in ("laden", "unladen"):
        z = (2 * 11169.0) * (7.0 - 0.3) / (P[f"mass_{s}"] * G)
        assert omitted.metric(f"{s}_z_full_pressure") == pytest.approx(z, rel=1e-12)


def test_brake_design_output_follows_the_estimates_not_the_hidden_truck():
    design = {"valve": "proportional", "rear_ratio_unladen": 0.5, "rear_ratio_laden": 0.9}
    est = _estimates({"mass_unladen": 8000.0, "mass_laden": 17000.0, "cg_x_unladen": 1.7, "cg_x_laden": 2.5,
                      "cg_height_unladen": 1.0, "cg_height_laden": 1.3})
    other = {**P, "mass_unladen": 7200.0, "mass_laden": 16100.0, "cg_x_unladen": 1.55, "cg_x_laden": 2.3,
             "cg_height_unladen": 0.9, "cg_height_laden": 1.45}
    a = LAB.run("brake-design", P, {**design, **est})
    b = LAB.run("brake-design", other, {**design, **est})
    assert _outputs(a) == _outputs(b)
    assert _outputs(a) != _outputs(LAB.run("brake-design", P, design))  # the estimates are used
    assert a.metric("laden_z_full_pressure") == pytest.approx(
        LAB.run("brake-design", {**P, "mass_laden": 17000.0, "mass_unladen": 8000.0, "cg_x_unladen": 1.7,
                                 "cg_x_laden": 2.5, "cg_height_unladen": 1.0, "cg_height_laden": 1.3},
                design).metric("laden_z_full_pressure"), rel=1e-12)


def test_the_grade_still_uses_the_real_truck():
    """The graded design task takes the design only (no estimates) and re-checks it on the true truck."""
    task = LAB.task("brake_design")
    assert not set(LAB.experiment("brake-design").estimates) & set(task.design_inputs.model_fields)
    design = task.design_inputs(valve="proportional", rear_ratio_unladen=0.5)
    p = LAB.validate_parameters(P)
    truth = LAB.run("brake-design", P, design.model_dump())
    assert task.grade_design(p, design).score == pytest.approx(
        sum(bool(truth.metric(f"{s}_{c}_pass")) for s in ("laden", "unladen")
            for c in ("braking_rate", "lock_sequence", "type0")) / 6)


def test_hidden_parameters_need_estimates_and_bad_estimates_name_the_field():
    from labs.base import MissingEstimates, with_estimates

    exp = LAB.experiment("brake-design")
    with pytest.raises(MissingEstimates) as e:
        exp.require_estimates({"mass_laden_estimate": 17000.0, "cg_x_laden_estimate": None}, LAB.hidden_parameters())
    assert {f["field"] for f in e.value.fields} == {f"inputs.{n}" for n in exp.estimates} - {"inputs.mass_laden_estimate"}
    exp.require_estimates({}, {"wheelbase"})  # nothing estimated is hidden (sandbox, teachers): no estimate needed
    with pytest.raises(ValidationError) as e:
        LAB.run("brake-design", P, {"mass_laden_estimate": 500.0})
    assert "mass_laden_estimate" in str(e.value)
    swapped = exp.inputs(**_estimates({**TRUE_TRUCK, "mass_laden": 8000.0, "mass_unladen": 17000.0}))
    with pytest.raises(ValidationError, match="mass_laden must be greater than mass_unladen"):
        with_estimates(LAB.validate_parameters(P), swapped, exp.estimates)


def _sizes(experiment, inputs, params=None):
    """(declared, real) output size of one run (issue 8.3's up-front check)."""
    params = {**P, **(params or {})}
    exp = LAB.experiment(experiment)
    declared = exp.expected_points(LAB.validate_parameters(params), exp.inputs.model_validate(inputs))
    return declared, LAB.run(experiment, params, inputs).n_points()


@pytest.mark.parametrize("experiment, inputs", [
    ("axle-scales", {}),
    ("axle-scales", {"load_state": "unladen", "acceleration": -1.5}),
    ("brake-design", {}),
    ("brake-design", {"valve": "knee", "knee_pressure_unladen": 3.0, "knee_ratio": 0.5}),
    # running straight without braking force (none demanded, or no more than the threshold): the truck
    # cannot stop, so it runs the whole duration (exact)
    ("straight-braking", {"demand_pressure": 0.0, "duration": 3.0, "initial_yaw_rate": 0.0}),
    ("straight-braking", {"demand_pressure": 0.3, "threshold_pressure": 0.3, "duration": 7.5, "initial_yaw_rate": 0.0}),
])
def test_declared_output_size_is_exact_for_fixed_grids(experiment, inputs):
    declared, real = _sizes(experiment, inputs)
    assert declared == real


@pytest.mark.parametrize("inputs", [
    {"initial_yaw_rate": 0.0},
    {"initial_yaw_rate": 0.0, "load_state": "laden", "initial_speed": 120.0, "duration": 20.0},
    {"initial_yaw_rate": 0.0, "demand_kind": "ramp", "ramp_time": 3.0, "demand_pressure": 5.0},
    {"initial_yaw_rate": 0.0, "front_brake_gain": 3000.0, "rear_brake_gain": 3000.0, "duration": 20.0},  # brakes limit
    {"initial_yaw_rate": 0.0, "valve": "proportional", "rear_ratio_unladen": 0.4, "rear_ratio_laden": 0.9},
])
def test_straight_braking_declares_a_close_lower_bound_when_the_truck_runs_straight(inputs):
    """The run ends when the truck stops; running straight, the brakes' pressure build-up and the
    friction limit bound how soon: never above the real size, and within 25 % of it. Not 15 %: the
    bound must allow the peak friction (a truck whose wheels keep turning can use it), while a locked
    axle slides at mu_slide, 0.65/0.8 of it here (1.11-1.18 x measured for these inputs)."""
    declared, real = _sizes("straight-braking", inputs)
    assert declared <= real <= 1.25 * declared


@pytest.mark.parametrize("inputs", [
    {},  # the default 0.01 rad/s initial yaw rate
    {"steer_pulse": 5.0},
    {"initial_yaw_rate": 0.5, "brake_imbalance": 20.0},
])
def test_straight_braking_declares_a_lower_bound_when_the_truck_yaws(inputs):
    """A yawing truck can spin and stop on friction before its brakes would stop it: only the friction
    limit bounds the stop, which is looser (about 1.2-1.3 x below the real size here)."""
    declared, real = _sizes("straight-braking", inputs)
    assert declared <= real <= 1.4 * declared


def test_straight_braking_declared_size_never_exceeds_the_real_one_for_random_trucks_and_inputs():
    """Never refuse a run that fits: generated trucks with random designs, demands and disturbances
    (half of them straight, where the tighter brake bound is used), including spins and weak brakes."""
    rng = np.random.default_rng(7)
    for n in range(24):
        params = LAB.generate_parameters(rng)
        straight = n % 2 == 0
        inputs = {
            "load_state": str(rng.choice(["laden", "unladen"])), "initial_speed": float(rng.uniform(6.0, 120.0)),
            "demand_kind": str(rng.choice(["step", "ramp"])), "demand_pressure": float(rng.uniform(0.5, 10.0)),
            "ramp_time": float(rng.uniform(0.1, 4.0)), "duration": 20.0,
            "front_brake_gain": float(rng.uniform(3000.0, 30000.0)), "rear_brake_gain": float(rng.uniform(3000.0, 30000.0)),
            "threshold_pressure": float(rng.uniform(0.0, 1.0)), "valve": str(rng.choice(["none", "proportional", "knee"])),
            "rear_ratio_unladen": float(rng.uniform(0.2, 1.0)), "knee_pressure_unladen": float(rng.uniform(0.0, 7.0)),
            "knee_ratio": float(rng.uniform(0.0, 1.0)),
            "initial_yaw_rate": 0.0 if straight else float(rng.choice([-0.5, 0.5])),
            "brake_imbalance": 0.0 if straight else float(rng.uniform(-20.0, 20.0)),
        }
        if n % 4 == 1:
            inputs |= {"steer_pulse": float(rng.uniform(-10.0, 10.0)), "steer_step": float(rng.uniform(-10.0, 10.0))}
        declared, real = _sizes("straight-braking", inputs, params)
        assert declared <= real, (n, inputs)
