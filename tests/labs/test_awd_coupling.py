"""The awd-coupling lab: the quality bars of issue 9 on the student's car (default parameters),
each against something the model did not produce (the energy balance, the route's geometry, the
ordering that wind-up implies)."""

import numpy as np
import pydantic
import pytest

import labs.awd_coupling as LAB_MODULE
from labs import registry

LAB = registry()["awd-coupling"]
P = LAB.default_parameters()
MODES = ("off", "on-demand", "locked")  # the tasks' modes (active: its own test)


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
        assert metric(r, "speed_rms_error_equal_tracking") < 0.5, m  # km/h, outside the split-friction stretch
        assert metric(r, "distance_error_at_rejoin") < 0.5, m  # m: every mode back on the cycle
        assert metric(r, "patch_arrival_error") < 1.0, m  # m: at the patch when the cycle is
        assert metric(r, "max_lateral_deviation") <= 0.5, m  # m, in 6 m junction turns too
        d = r.dataset("time")
        standing = d.get("speed_ref").values <= 1e-3
        assert np.abs(d.get("lateral_deviation").values[standing]).max() <= 0.3, m  # on the line at stops


def test_front_wheel_drive_needs_least_energy_and_locked_most(cycles):
    # at equal tracking (the front-wheel drive falls behind on the patch and catches up after it)
    work = {m: metric(r, "engine_work_equal_tracking") for m, r in cycles.items()}
    assert work["off"] < work["on-demand"] < work["locked"], work
    assert abs(metric(cycles["off"], "loss_coupling")) < 1e-9  # kJ: the open plates carry nothing
    assert metric(cycles["off"], "loss_rear_diff") == 0.0
    # locked: the rear drive carries torque also when it is not needed (wind-up), so it loses more there
    assert metric(cycles["locked"], "loss_rear_diff") > metric(cycles["on-demand"], "loss_rear_diff") > 0


def test_on_demand_acts_on_demand(cycles, corners):
    """Issue 22: away from slip events the rear carries <= 15 % of the drive torque; the on-demand extra
    energy against front-wheel drive is at most half the locked coupling's (at equal tracking); on the
    patch the coupling torque reaches half its peak within 0.2 s of the slip speed passing 1 rad/s."""
    r = cycles["on-demand"]
    d = r.dataset("time")
    t = d.x.values
    drive = np.stack([d.get(f"drive_torque_{w}").values for w in ("fl", "fr", "rl", "rr")])
    slips = np.stack([d.get(f"slip_{w}").values for w in ("fl", "fr", "rl", "rr")])
    t0, t1 = corners["on-demand"].dataset("time").x.values[[0, -1]]  # the corner window
    away = (drive.sum(axis=0) > 50.0) & ((t < t0) | (t > t1)) & (np.abs(slips).max(axis=0) < 0.05)
    assert away.mean() > 0.3  # most of the driving
    share = (drive[2] + drive[3])[away].sum() / drive.sum(axis=0)[away].sum()
    assert share <= 0.15, share
    off, od, lk = (metric(cycles[m], "engine_work_equal_tracking") for m in MODES)
    assert 0 < od - off <= 0.5 * (lk - off), (off, od, lk)
    assert metric(corners["on-demand"], "coupling_response_time") <= 0.2
    assert metric(corners["on-demand"], "coupling_response_time") == metric(r, "coupling_response_time")
    for m, run in cycles.items():  # the friction element never returns power
        assert run.dataset("time").get("P_coupling").values.min() >= 0.0, m


def test_route_spans_urban_radii_and_locked_winds_up_in_the_junction_turns(cycles):
    from models.cycles import Reference, builtin_cycle

    _, route, _ = LAB_MODULE.make_route(builtin_cycle("urban-1080"), LAB.validate_parameters(P))
    radii = np.array([c.radius for c in route.corners])
    junctions, bends = radii[radii <= 12.0], radii[radii > 12.0]
    assert set(junctions) == {6.0, 8.0, 10.0, 12.0} and bends.min() >= 30.0 and bends.max() <= 100.0
    assert bends.max() - bends.min() > 40.0  # bends of many radii, not one
    stops = Reference.from_cycle(builtin_cycle("urban-1080")).stops()
    assert stops == 11 and junctions.size == stops  # a junction turn at every stop
    assert all(metric(r, "stops") == 11 for r in cycles.values())
    # wind-up: locked loses more in the tight turns than on demand, which loses little there
    in_turns = {m: sum(metric(r, f"junction_loss_{n}") for n in LAB_MODULE.JUNCTION_LOSSES) for m, r in cycles.items()}
    assert in_turns["locked"] > in_turns["on-demand"] > 0, in_turns
    # the run's message states its own numbers (the lab text quotes none)
    r = cycles["locked"]
    message = " ".join(r.messages)
    assert f"rear drive {metric(r, 'loss_rear_diff'):.1f} kJ" in message and "stops 11 times" in message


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
    assert 20.0 <= t[-1] - t[0] <= LAB_MODULE.CORNER_MAX_DURATION
    for m, r in corners.items():
        assert metric(r, "energy_balance_error") < 1e-3, m


def test_active_coupling_pre_loads_before_the_front_wheels_slip(corners):
    """The active mode (on demand plus a pre-load on throttle at pull-away and on understeer) carries
    torque on the patch before the slip speed reaches 1 rad/s, so it engages at once; the plain
    on-demand coupling carries none there."""
    active = LAB.run("split-mu-corner", P, {"coupling_mode": "active"})
    assert metric(active, "coupling_response_time") <= metric(corners["on-demand"], "coupling_response_time")
    for r, carries in ((active, True), (corners["on-demand"], False)):
        d = r.dataset("time")
        on = d.get("mu_fl").values < 0.5 * P["split_mu_high"]  # the slippery side under the front-left wheel
        slipping = on & (np.abs(d.get("prop_speed_difference").values) >= 1.0)
        first = int(np.argmax(slipping))  # the first sample on the patch with 1 rad/s of slip
        # pulling away, before it, the slip still within the slip band (where the slip law gives nothing)
        within = np.abs(d.get("prop_speed_difference").values) < P["coupling_threshold"]
        before = on & (np.arange(on.size) < first) & (d.get("speed").values > 1.0) & within
        assert slipping.any() and before.any()
        assert (np.abs(d.get("coupling_torque").values[before]).max() > 20.0) == carries


def test_coupling_map_follows_the_law():
    r = LAB.run("coupling-map", P, {"coupling_mode": "on-demand", "max_slip_speed": 10.0})
    d = r.dataset("map")
    dw = d.x.values
    excess = np.maximum(np.abs(dw) - P["coupling_threshold"], 0.0) ** P["coupling_exponent"]
    expected = np.sign(dw) * np.minimum(P["coupling_capacity"], P["coupling_preload"] + P["coupling_gain"] * excess)
    assert np.allclose(d.get("coupling_torque").values, expected, atol=0.2)  # N*m: the law's 1e-3 rad/s rounding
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
    off, od, lk = (metric(cycles[m], "engine_work_equal_tracking") for m in MODES)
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


def test_graded_extrema_are_the_same_in_both_experiments_and_on_any_grid():
    """A non-default car in every mode: the split-friction extrema from urban-cycle (output every
    0.1 s) and split-mu-corner (every 0.02 s, started from the cycle's state) agree (the brief: within
    1 %; they are the same dense output). One corner runs first, integrating the cycle up to its
    window itself; the others start from the kept cycle run's state."""
    q = dict(P, mass=1700.0, coupling_preload=5.0, coupling_gain=90.0, split_mu_low=0.13)
    # (last in the file: its runs push the default car's runs out of the lab's small run cache)
    first = LAB.run("split-mu-corner", q, {"coupling_mode": "on-demand"})
    for m in MODES:
        cycle = LAB.run("urban-cycle", q, {"coupling_mode": m})
        corner = first if m == "on-demand" else LAB.run("split-mu-corner", q, {"coupling_mode": m})
        for name in ("max_prop_speed_difference_split", "coupling_response_time", "max_speed_deficit_split"):
            a, b = metric(cycle, name), metric(corner, name)
            assert (a is None and b is None) or a == pytest.approx(b, rel=0.01), (m, name, a, b)
