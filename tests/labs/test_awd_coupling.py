"""The awd-coupling lab: the quality bars of issue 9 on the student's car (default parameters),
each against something the model did not produce (the energy balance, the route's geometry, the
ordering that wind-up implies)."""

import numpy as np
import pydantic
import pytest

from labs import registry

LAB = registry()["awd-coupling"]
P = LAB.default_parameters()
MODES = ("off", "on-demand", "locked")


@pytest.fixture(scope="module")
def cycles():
    return {m: LAB.run("urban-cycle", P, {"coupling_mode": m}) for m in MODES}


@pytest.fixture(scope="module")
def corners():
    return {m: LAB.run("split-mu-corner", P, {"coupling_mode": m}) for m in MODES}


def metric(result, name):
    return result.metrics[name].value


def test_energy_balance_closes_over_the_whole_cycle_in_every_mode(cycles):
    for m, r in cycles.items():
        assert metric(r, "energy_balance_error") < 1e-3, m  # bar 0.5 %, aim 0.1 %
        t = r.dataset("time").x.values
        assert t[0] == 0 and t[-1] == pytest.approx(1080.0)


def test_speed_tracking_and_route_following(cycles):
    for m, r in cycles.items():
        assert metric(r, "speed_rms_error") < 2.0, m  # km/h
        assert metric(r, "patch_arrival_error") < 1.0, m  # m: at the patch when the cycle is
        assert metric(r, "max_lateral_deviation") < 2.0, m


def test_front_wheel_drive_needs_least_energy_and_locked_most(cycles):
    work = {m: metric(r, "engine_work") for m, r in cycles.items()}
    assert work["off"] < work["on-demand"] < work["locked"], work
    assert metric(cycles["off"], "loss_coupling") == 0.0
    assert metric(cycles["off"], "loss_rear_diff") == 0.0
    # locked: the rear drive carries torque also when it is not needed (wind-up), so it loses more there
    assert metric(cycles["locked"], "loss_rear_diff") > metric(cycles["on-demand"], "loss_rear_diff") > 0


def test_losses_add_up_to_the_engine_work(cycles):
    r = cycles["on-demand"]
    losses = sum(v.value for k, v in r.metrics.items() if k.startswith("loss_"))
    assert metric(r, "engine_work") == pytest.approx(losses + metric(r, "kinetic_energy_change"), rel=1e-3)
    share = metric(r, "driveline_loss") / metric(r, "engine_work")
    assert metric(r, "driveline_loss_share") == pytest.approx(share)


def test_on_demand_coupling_limits_the_propshaft_speed_difference_on_split_friction(corners):
    off = metric(corners["off"], "max_prop_speed_difference_split")
    on = metric(corners["on-demand"], "max_prop_speed_difference_split")
    locked = metric(corners["locked"], "max_prop_speed_difference_split")
    assert on < 0.5 * off, (off, on)
    assert locked < on
    t = corners["off"].dataset("time").x.values
    assert 20.0 <= t[-1] - t[0] <= 40.0
    for m, r in corners.items():
        assert metric(r, "energy_balance_error") < 1e-3, m


def test_coupling_map_follows_the_law():
    r = LAB.run("coupling-map", P, {"coupling_mode": "on-demand", "max_slip_speed": 10.0})
    d = r.dataset("map")
    dw = d.x.values
    expected = np.sign(dw) * np.minimum(P["coupling_capacity"], P["coupling_preload"] + P["coupling_gain"] * np.abs(dw))
    assert np.allclose(d.get("coupling_torque").values, expected)
    assert np.all(d.get("torque_off").values == 0)


@pytest.mark.parametrize("inputs, field", [
    ({"cycle": "custom", "custom_time": [0, 10, 5], "custom_speed": [0, 5, 0]}, "time must increase"),
    ({"cycle": "custom", "custom_time": [0, 10, 20], "custom_speed": [0, -1, 0]}, "speeds must be >= 0"),
    ({"cycle": "custom", "custom_time": [0, 10], "custom_speed": [0, 5, 0]}, "same length"),
    ({"cycle": "custom"}, "needs custom_time"),
    ({"cycle": "urban-1080", "custom_time": [0, 1]}, "only used with cycle 'custom'"),
    ({"cycle": "custom", "custom_time": list(range(4001)), "custom_speed": [1.0] * 4001}, "custom_time"),
])
def test_bad_custom_cycles_are_refused_with_a_clear_message(inputs, field):
    with pytest.raises(pydantic.ValidationError) as err:
        LAB.experiment("urban-cycle").inputs.model_validate(inputs)
    assert field in str(err.value)


def test_a_custom_cycle_runs():
    t = [0, 5, 15, 25, 35, 45, 50]
    v = [0, 0, 8, 8, 3, 0, 0]
    r = LAB.run("urban-cycle", P, {"cycle": "custom", "custom_time": t, "custom_speed": v, "coupling_mode": "on-demand"})
    assert metric(r, "energy_balance_error") < 1e-3
    assert metric(r, "speed_rms_error") < 2.0


def test_generated_parameter_sets_are_valid_and_differ():
    sets = [LAB.generate_parameters(np.random.default_rng(k)) for k in range(5)]
    assert len({s["mass"] for s in sets}) > 1
    for s in sets:
        LAB.validate_parameters(s)


def test_reference_answers_are_the_students_own_cycle_results(cycles, corners):
    answers = LAB.reference_answers(P)
    off, od, lk = (metric(cycles[m], "engine_work") for m in MODES)
    assert answers["coupling_loss_cycle"] == pytest.approx(metric(cycles["on-demand"], "loss_coupling"))
    assert answers["extra_energy_on_demand"] == pytest.approx(100 * (od - off) / off)
    assert answers["extra_energy_locked"] == pytest.approx(100 * (lk - off) / off)
    assert answers["max_prop_speed_difference_off"] == pytest.approx(
        metric(corners["off"], "max_prop_speed_difference_split"))


def _declared(experiment, inputs):
    exp = LAB.experiment(experiment)
    return exp.expected_points(LAB.validate_parameters(P), exp.inputs.model_validate(inputs))


@pytest.mark.parametrize("experiment, inputs", [
    ("coupling-map", {}),
    ("coupling-map", {"coupling_mode": "locked", "max_slip_speed": 200.0}),
    ("urban-cycle", {"cycle": "ece15x4", "coupling_mode": "off"}),  # route with a corner and the patch
    # a custom cycle: no corner, no patch, and a duration off the 0.1 s output grid
    ("urban-cycle", {"cycle": "custom", "custom_time": [0, 5, 15, 25, 35, 45, 47.33],
                     "custom_speed": [0, 0, 8, 8, 3, 0, 0]}),
    ("split-mu-corner", {}),
    ("split-mu-corner", {"cycle": "ece15x4", "coupling_mode": "locked"}),
])
def test_declared_output_size_is_the_size_of_the_result(experiment, inputs):
    """The up-front output check (issue 8.3): the declared size is exact (time grid, route, patch)."""
    assert _declared(experiment, inputs) == LAB.run(experiment, P, inputs).n_points()


def test_declared_output_size_of_the_whole_urban_cycle_is_exact(cycles):
    # the 1080 s cycle with its 10 801 samples, from the module's runs (no extra simulation)
    assert _declared("urban-cycle", {"coupling_mode": "on-demand"}) == cycles["on-demand"].n_points()
