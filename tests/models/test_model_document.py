"""Model documents (issue 23): the JSON document -> rotational Model, its checks and what it reproduces."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from labs.clutch_start import ClutchStartParameters, VehicleStartInputs, model_parameters, simulate_vehicle_start
from labs.driveline_builder import baseline_document
from models.rotational import STUCK, Clutch, Inertia
from models.rotational.analytic import clutch_start
from models.rotational.catalog import MAX_COMPONENTS, TYPES, json_schema, palette
from models.rotational.document import DocumentInvalid, canonical, compile_document
from tests.models.test_rotational import coupled_clutches

GOLDEN = Path(__file__).parents[1] / "labs" / "golden" / "clutch_start_before_documents.json"


def errors_of(document, parameters=None):
    with pytest.raises(DocumentInvalid) as info:
        compile_document(document, parameters or {})
    return info.value.errors


# ---------------------------------------------------------------------------------------------
# what documents reproduce
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("values", [{}, {"engine_inertia": 0.22, "vehicle_mass": 1800, "clutch_torque": 140,
                                         "engine_torque": 120, "engine_speed_initial": 230}])
def test_baseline_document_reproduces_the_closed_form(values):
    p = ClutchStartParameters(**values)
    built = compile_document(baseline_document(), model_parameters(p))
    res, t, out = built.simulate()
    ref = clutch_start(p.engine_inertia, model_parameters(p)["vehicle_inertia"], p.engine_torque, p.clutch_torque,
                       p.engine_speed_initial)
    (t_lock, what), = res.events
    assert what == "clutch: w_rel = 0 -> stuck"
    assert t_lock == pytest.approx(ref.lockup_time, rel=1e-6)
    k = int(np.searchsorted(t, t_lock))
    assert out["engine.w"][k] == pytest.approx(ref.lockup_speed, rel=1e-6)
    assert out["vehicle.w"][k] == pytest.approx(ref.lockup_speed, rel=1e-6)
    assert out["clutch.mode"][-1] == STUCK
    assert built.parameters_used == sorted(["engine_torque", "engine_inertia", "engine_speed_initial", "clutch_torque",
                                            "vehicle_inertia"])


def test_clutch_start_runs_from_documents_equal_the_runs_before_documents():
    """clutch-start now builds every vehicle start from a document; the runs of the hand-built models
    (recorded before the change, tests/labs/golden) are reproduced to 1e-6: elastic shaft, backlash on
    either flank, ramp, road load."""
    golden = json.loads(GOLDEN.read_text())
    p = ClutchStartParameters()
    assert {"shaft", "backlash_coast_ramp", "backlash_centre_road"} <= set(golden)
    for case in golden.values():
        r = simulate_vehicle_start(p, VehicleStartInputs(**case["inputs"]))
        ds = r.datasets[0]
        assert ds.x.values.size == case["n"]
        for name, value in case["metrics"].items():
            if value is None:
                assert r.metrics[name].value is None
            else:
                assert r.metrics[name].value == pytest.approx(value, rel=1e-6), name
        for name, values in case["samples"].items():
            assert ds.get(name).values[case["idx"]] == pytest.approx(values, rel=1e-6, abs=1e-6), name


def coupled_clutches_document():
    """Modelica.Mechanics.Rotational.Examples.CoupledClutches as a document (the chain of test_rotational)."""
    def clutch(name, fn_max, peak, command):
        return {"name": name, "type": "Clutch",
                "parameters": {"fn_max": fn_max, "mu_pos": 0.5, "peak": peak, "normal_force": command}}
    comps = [{"name": f"J{k + 1}", "type": "Inertia", "parameters": {"J": 1.0, "w": w}}
             for k, w in enumerate([10.0, 0.0, -5.0, 0.0])]
    comps += [{"name": "drive", "type": "Torque", "parameters": {"tau": {"signal": "sine", "amplitude": 10, "f": 5}}},
              clutch("clutch1", 20, 1.1, {"signal": "table", "table": [[0, 0], [0.1, 0], [0.15, 1], [1.0, 1],
                                                                       [1.05, 0], [2, 0]]}),
              clutch("clutch2", 20, 1.1, {"signal": "step", "start_time": 0.2}),
              clutch("clutch3", 4, 1.2, {"signal": "step", "start_time": 0.3})]
    conns = [["drive.flange", "J1.flange_a"], ["J1.flange_b", "clutch1.flange_a"], ["clutch1.flange_b", "J2.flange_a"],
             ["J2.flange_b", "clutch2.flange_a"], ["clutch2.flange_b", "J3.flange_a"],
             ["J3.flange_b", "clutch3.flange_a"], ["clutch3.flange_b", "J4.flange_a"]]
    return {"schema": "vdlab.rotational-model", "version": 1, "name": "CoupledClutches", "components": comps,
            "connections": conns, "outputs": ["J1.w", "J2.w", "J3.w", "J4.w", "clutch1.mode", "clutch3.tau"],
            "experiment": {"stop_time": 1.5, "tolerance": 1e-9, "interval": 1e-4}}


def test_coupled_clutches_as_a_document_equals_the_reference_chain():
    built = compile_document(coupled_clutches_document())
    res, t, out = built.simulate()
    ref_model, _J, _c = coupled_clutches()
    ref = ref_model.simulate(1.5, dt_out=1e-4, rtol=1e-9, atol=1e-10)
    assert [w for _, w in res.events] == [w for _, w in ref.events]
    assert np.allclose([te for te, _ in res.events], [te for te, _ in ref.events], rtol=0, atol=1e-9)
    for k in range(4):
        assert np.allclose(np.interp(ref.t, t, out[f"J{k + 1}.w"]), ref.w(f"J{k + 1}"), atol=1e-6)
    assert res.energy_balance()["relative_error"] < 1e-6


def test_branched_driveline_with_two_clutches_and_two_brakes():
    """A sensible student model the chain-shaped labs never build: one engine driving two loads through
    their own clutches, one load held by two brakes at once (parallel stuck friction is redundant)."""
    doc = {"components": [
        {"name": "engine", "type": "Inertia", "parameters": {"J": 0.3, "w": 100}},
        {"name": "Me", "type": "ConstantTorque", "parameters": {"tau_constant": 20}},
        {"name": "c1", "type": "Clutch", "parameters": {"fn_max": 40, "mu_pos": [[0, 0.5], [50, 0.4]]}},
        {"name": "c2", "type": "Clutch", "parameters": {"fn_max": 30, "normal_force": {"signal": "ramp", "duration": 0.2}}},
        {"name": "left", "type": "Inertia", "parameters": {"J": 1.0}},
        {"name": "right", "type": "Inertia", "parameters": {"J": 2.0}},
        {"name": "b1", "type": "Brake", "parameters": {"fn_max": 5}},
        {"name": "b2", "type": "Brake", "parameters": {"fn_max": 5}},
        {"name": "speed", "type": "SpeedSensor"},
        {"name": "ts", "type": "TorqueSensor"}],
        "connections": [["Me.flange", "engine.flange_a"], ["engine.flange_b", "ts.flange_a"], ["ts.flange_b", "c1.flange_a"],
                        ["engine.flange_b", "c2.flange_a"], ["c1.flange_b", "left.flange_a"],
                        ["c2.flange_b", "right.flange_a"], ["right.flange_b", "b1.flange_a"],
                        ["right.flange_b", "b2.flange_a"], ["speed.flange", "left.flange_b"]],
        "outputs": ["engine.w", "left.w", "right.w", "speed.w", "ts.tau", "c1.tau", "b1.tau", "b2.tau", "b1.mode"],
        "experiment": {"stop_time": 3.0, "tolerance": 1e-8, "interval": 1e-3}}
    res, t, out = compile_document(doc).simulate()
    assert np.array_equal(out["speed.w"], out["left.w"])
    # the sensor cuts the path into c1 only: what flows in at its flange_a is c1's flange_a.tau = -tau
    assert np.allclose(out["ts.tau"], -out["c1.tau"], atol=1e-9) and out["ts.tau"][0] > 0
    # right is at rest at first: both brakes stuck, one carries the clutch torque (up to its 5 N*m)
    assert out["b1.mode"][1] == STUCK
    assert res.energy_balance()["relative_error"] < 1e-6
    # c2's torque on `right` rises as 75 t (30 N * 0.5 * t/0.2 s): one brake (2.5 N*m each) slides at
    # 2.5 N*m, the other holds the rest; both slide once it exceeds the two brakes' 5 N*m together
    breakaways = [(te, w) for te, w in res.events if "breakaway" in w]
    assert [w.split(":")[0] for _, w in breakaways] == ["b1", "b2"]
    assert [te for te, _ in breakaways] == pytest.approx([2.5 / 75, 5.0 / 75], rel=1e-6)
    k = int(np.searchsorted(t, 0.05))
    assert out["b1.tau"][k] + out["b2.tau"][k] == pytest.approx(75 * 0.05, rel=1e-6) and out["right.w"][k] == 0


def test_canonical_form_ignores_the_layout_only():
    a = baseline_document()
    b = copy.deepcopy(a)
    b["components"][0]["layout"] = {"x": 10, "y": 20}
    assert canonical(a) == canonical(b)
    b["components"][0]["parameters"]["tau_constant"] = 1.0
    assert canonical(a) != canonical(b)


# ---------------------------------------------------------------------------------------------
# malformed documents: every problem named by its place
# ---------------------------------------------------------------------------------------------


def _doc(**change):
    d = {"components": [{"name": "J1", "type": "Inertia", "parameters": {"J": 1, "w": 10}},
                        {"name": "clutch", "type": "Clutch", "parameters": {"fn_max": 10}},
                        {"name": "J2", "type": "Inertia", "parameters": {"J": 1}}],
         "connections": [["J1.flange_b", "clutch.flange_a"], ["clutch.flange_b", "J2.flange_a"]]}
    d.update(change)
    return d


def _nested(depth):
    v: object = 1.0
    for _ in range(depth):
        v = [v]
    return v


MALFORMED = {
    "unknown type": (_doc(components=[{"name": "x", "type": "Flywheel"}]), ("components", 0, "type"), "unknown component type"),
    "unknown parameter": (_doc(components=[{"name": "J1", "type": "Inertia", "parameters": {"m": 1}}]),
                          ("components", 0, "parameters", "m"), "no parameter"),
    "out of range": (_doc(components=[{"name": "J1", "type": "Inertia", "parameters": {"J": -1}}]),
                     ("components", 0, "parameters", "J"), "out of range"),
    "NaN": (_doc(components=[{"name": "J1", "type": "Inertia", "parameters": {"J": math.nan}}]),
            ("components", 0, "parameters", "J"), "finite"),
    "infinity": (_doc(experiment={"stop_time": math.inf}), ("experiment", "stop_time"), "finite"),
    "wrong type": (_doc(components=[{"name": "J1", "type": "Inertia", "parameters": {"J": [1]}}]),
                   ("components", 0, "parameters", "J"), "must be a number"),
    "boolean as number": (_doc(components=[{"name": "J1", "type": "Inertia", "parameters": {"J": True}}]),
                          ("components", 0, "parameters", "J"), "must be a number"),
    "unknown reference": (_doc(components=[{"name": "J1", "type": "Inertia", "parameters": {"J": "$nope"}}]),
                          ("components", 0, "parameters", "J"), "unknown parameter '$nope'"),
    "open flange": (_doc(connections=[["J1.flange_b", "clutch.flange_a"]]), ("components", 1), "clutch.flange_b is open"),
    "unknown flange": (_doc(connections=[["J1.flange_c", "clutch.flange_a"], ["clutch.flange_b", "J2.flange_a"]]),
                       ("connections", 0, 0), "no flange"),
    "two sources on a massless node": (
        {"components": [{"name": "J1", "type": "Inertia"}, {"name": "s", "type": "SpringDamper"},
                        {"name": "T1", "type": "ConstantTorque"}, {"name": "T2", "type": "ConstantTorque"}],
         "connections": [["J1.flange_b", "s.flange_a"], ["s.flange_b", "T1.flange"], ["T2.flange", "T1.flange"]]},
        ("components", 1), "two sources (T1, T2) drive one massless node"),
    "massless between spring and clutch": (
        {"components": [{"name": "J1", "type": "Inertia"}, {"name": "s", "type": "SpringDamper"},
                        {"name": "c", "type": "Clutch"}, {"name": "J2", "type": "Inertia"}],
         "connections": [["J1.flange_b", "s.flange_a"], ["s.flange_b", "c.flange_a"], ["c.flange_b", "J2.flange_a"]]},
        ("components", 1), "node without inertia"),
    "gears in a loop": (
        {"components": [{"name": "J1", "type": "Inertia"}, {"name": "g1", "type": "IdealGear", "parameters": {"ratio": 2}},
                        {"name": "g2", "type": "IdealGear", "parameters": {"ratio": 3}}, {"name": "J2", "type": "Inertia"}],
         "connections": [["J1.flange_b", "g1.flange_a"], ["g1.flange_b", "J2.flange_a"], ["J1.flange_a", "g2.flange_a"],
                         ["g2.flange_b", "J2.flange_b"]]},
        ("connections",), "rigid loop"),
    "duplicate name": (_doc(components=[{"name": "J1", "type": "Inertia"}, {"name": "J1", "type": "Inertia"}],
                            connections=[]), ("components", 1, "name"), "already called"),
    "bad name": (_doc(components=[{"name": "J 1", "type": "Inertia"}], connections=[]), ("components", 0, "name"), "must be a name"),
    "too many components": (_doc(components=[{"name": f"J{k}", "type": "Inertia"} for k in range(MAX_COMPONENTS + 1)]),
                            ("components",), "1 to 100"),
    "huge stop time": (_doc(experiment={"stop_time": 1e6}), ("experiment", "stop_time"), "out of range"),
    "too many points": (_doc(experiment={"stop_time": 60, "interval": 1e-5}), ("experiment", "interval"), "points"),
    "deeply nested": (_doc(components=[{"name": "J1", "type": "Inertia", "parameters": {"J": _nested(20)}}]), (), "nested"),
    "long string": (_doc(name="x" * 5000), (), "longer than"),
    "unknown output": (_doc(outputs=["J1.tau"]), ("outputs", 0), "no output 'tau'"),
    "bad signal": (_doc(components=[{"name": "c", "type": "Clutch", "parameters": {"normal_force": {"signal": "pulse"}}}]),
                   ("components", 0, "parameters", "normal_force", "signal"), "unknown signal"),
    "unsorted mu table": (_doc(components=[{"name": "c", "type": "Clutch", "parameters": {"mu_pos": [[0, 0.5], [0, 0.4]]}}]),
                          ("components", 0, "parameters", "mu_pos", 1), "rise"),
    "not an object": ([1, 2], (), "JSON object"),
    "signal kind not a name": (_doc(components=[{"name": "c", "type": "Clutch", "parameters": {"normal_force": {"signal": [1]}}}]),
                               ("components", 0, "parameters", "normal_force", "signal"), "unknown signal"),
    "vanishing gear ratio": (_doc(components=[{"name": "g", "type": "IdealGear", "parameters": {"ratio": 1e-300}}]),
                             ("components", 0, "parameters", "ratio"), "out of range"),
}


@pytest.mark.parametrize("case", list(MALFORMED), ids=list(MALFORMED))
def test_malformed_document_names_the_place(case):
    document, loc, words = MALFORMED[case]
    errors = errors_of(document)
    assert any(e.loc == loc and words in e.message for e in errors), errors


def test_every_problem_is_reported_not_just_the_first():
    doc = _doc(components=[{"name": "J1", "type": "Inertia", "parameters": {"J": math.nan, "phi": "x"}},
                           {"name": "k", "type": "Spring"}], outputs=["nobody.w"])
    locs = {e.loc for e in errors_of(doc)}
    assert {("components", 0, "parameters", "J"), ("components", 0, "parameters", "phi"), ("components", 1, "type")} <= locs


# ---------------------------------------------------------------------------------------------
# the palette and the schema come from the same declarations
# ---------------------------------------------------------------------------------------------


def test_palette_is_the_declarations_and_the_docstrings():
    entries = {e["type"]: e for e in palette()}
    assert set(entries) == set(TYPES) >= {"Inertia", "Fixed", "IdealGear", "SpringDamper", "ElastoBacklash", "Clutch",
                                          "Brake", "ConstantTorque", "Torque", "QuadraticSpeedDependentTorque",
                                          "SpeedSensor", "TorqueSensor"}
    assert "J\\,\\dot\\omega" in entries["Inertia"]["equations"]  # Inertia's own docstring
    assert Clutch.__doc__.split("\n")[0].replace("``", "`") == entries["Clutch"]["doc"]
    assert [p["name"] for p in entries["ElastoBacklash"]["parameters"]] == ["c", "d", "b", "phi_rel0"]
    clutch = {p["name"]: p for p in entries["Clutch"]["parameters"]}
    assert clutch["normal_force"]["kind"] == "signal" and {"ramp", "table"} <= {s["signal"] for s in clutch["normal_force"]["signals"]}
    assert entries["Inertia"]["flanges"] == ["flange_a", "flange_b"] and Inertia.__name__ in entries["Inertia"]["msl"]


def test_schema_lists_every_type_and_parameter():
    schema = json_schema()
    variants = schema["properties"]["components"]["items"]["oneOf"]
    by_type = {v["properties"]["type"]["const"]: v for v in variants}
    assert set(by_type) == set(TYPES)
    for name, t in TYPES.items():
        assert set(by_type[name]["properties"]["parameters"]["properties"]) == {p.name for p in t.parameters}
    json.dumps(schema)


def test_gears_in_series_beyond_the_numbers_are_refused():
    comps = [{"name": "J1", "type": "Inertia"}] + [
        {"name": f"g{k}", "type": "IdealGear", "parameters": {"ratio": 1e4}} for k in range(3)] + [
        {"name": "J2", "type": "Inertia"}]
    conns = [["J1.flange_b", "g0.flange_a"], ["g0.flange_b", "g1.flange_a"], ["g1.flange_b", "g2.flange_a"],
             ["g2.flange_b", "J2.flange_a"]]
    (err,) = errors_of({"components": comps, "connections": conns})
    assert err.loc == ("connections",) and "multiply" in err.message


def test_gear_ratios_are_compared_body_with_body_and_in_every_clutch_mode():
    """Ratios measured from a group's root passed a train whose root sits in its middle (1e-8 .. 1e8
    from the root, 1e16 end to end); and two chains of 1e8 each, joined by a clutch, are 1e16 apart
    once it sticks."""
    gear = lambda name: {"name": name, "type": "IdealGear", "parameters": {"ratio": 1e4}}  # noqa: E731
    middle = [{"name": "J0", "type": "Inertia"}, gear("a1"), gear("a2"), {"name": "Ja", "type": "Inertia"},
              gear("b1"), gear("b2"), {"name": "Jb", "type": "Inertia"}]
    # J0 in the middle: Ja turns 1e8 times slower than J0, Jb 1e8 times faster
    conns = [["Ja.flange_b", "a1.flange_a"], ["a1.flange_b", "a2.flange_a"], ["a2.flange_b", "J0.flange_a"],
             ["J0.flange_b", "b1.flange_a"], ["b1.flange_b", "b2.flange_a"], ["b2.flange_b", "Jb.flange_a"]]
    (err,) = errors_of({"components": middle, "connections": conns})
    assert "multiply" in err.message
    clutched = [{"name": "J1", "type": "Inertia"}, gear("c1"), gear("c2"), {"name": "J2", "type": "Inertia"},
                {"name": "clutch", "type": "Clutch", "parameters": {"fn_max": 100.0, "normal_force": 1.0}},
                {"name": "J3", "type": "Inertia"}, gear("d1"), gear("d2"), {"name": "J4", "type": "Inertia"}]
    conns = [["J1.flange_b", "c1.flange_a"], ["c1.flange_b", "c2.flange_a"], ["c2.flange_b", "J2.flange_a"],
             ["J2.flange_b", "clutch.flange_a"], ["clutch.flange_b", "J3.flange_a"],
             ["J3.flange_b", "d1.flange_a"], ["d1.flange_b", "d2.flange_a"], ["d2.flange_b", "J4.flange_a"]]
    (err,) = errors_of({"components": clutched, "connections": conns})
    assert "multiply" in err.message


def test_random_damage_to_valid_documents_is_always_a_named_problem_never_a_crash():
    """Seeded mutations (wrong types, NaN, huge and tiny numbers, deleted keys) of two valid documents:
    each compiles or raises DocumentInvalid; none raises anything else (that would be a 500)."""
    import random

    from labs.clutch_start import reference_startup_document

    rng = random.Random(23)
    bases = [baseline_document(), reference_startup_document(ClutchStartParameters())]
    weird = [None, True, 0, -1, 1e308, -1e308, math.nan, "x", "$", "$engine_inertia", [], {}, [[0, 1]], [[1, 0]],
             {"signal": "ramp"}, {"signal": [1]}, {"signal": "table", "table": []}, "a.b", ["a.b", "c.d"], 1e-300, {"x": 1}]

    def paths(v, p=()):
        yield p
        items = v.items() if isinstance(v, dict) else enumerate(v) if isinstance(v, list) else ()
        for k, x in items:
            yield from paths(x, (*p, k))

    values = model_parameters(ClutchStartParameters())
    for _ in range(300):
        d = copy.deepcopy(rng.choice(bases))
        for _ in range(rng.randint(1, 3)):
            where = rng.choice(list(paths(d))[1:])
            target = d
            for k in where[:-1]:
                target = target[k] if isinstance(target, (dict, list)) else None
            if isinstance(target, (dict, list)):
                try:
                    target[where[-1]] = copy.deepcopy(rng.choice(weird))
                except (IndexError, KeyError, TypeError):
                    pass
        try:
            compile_document(d, values)
        except DocumentInvalid as err:
            assert err.errors and all(isinstance(e.message, str) for e in err.errors)


def differential_document():
    """A driven axle: engine -> final drive -> open differential -> two wheels, the right one on ice
    (a weak brake: rolling resistance) and the left one held by a strong brake at first."""
    return {"name": "axle", "components": [
        {"name": "engine", "type": "Inertia", "parameters": {"J": 0.2}},
        {"name": "Me", "type": "ConstantTorque", "parameters": {"tau_constant": 50}},
        {"name": "final_drive", "type": "IdealGear", "parameters": {"ratio": 4}},
        {"name": "case", "type": "Inertia", "parameters": {"J": 0.0}},
        {"name": "diff", "type": "Differential"},
        {"name": "left", "type": "Inertia", "parameters": {"J": 10.0}},
        {"name": "right", "type": "Inertia", "parameters": {"J": 10.0}},
        {"name": "hold", "type": "Brake", "parameters": {"fn_max": 500, "mu_pos": 1}}],
        "connections": [["Me.flange", "engine.flange_a"], ["engine.flange_b", "final_drive.flange_a"],
                        ["final_drive.flange_b", "case.flange_a"], ["case.flange_b", "diff.carrier"],
                        ["diff.left", "left.flange_a"], ["diff.right", "right.flange_a"],
                        ["left.flange_b", "hold.flange_a"]],
        "outputs": ["engine.w", "case.w", "left.w", "right.w", "hold.tau", "hold.mode"],
        "experiment": {"stop_time": 1.0, "tolerance": 1e-8, "interval": 1e-3}}


def test_open_differential_splits_the_torque_equally():
    """Left wheel held: the right turns at twice the case speed and both get half the case torque (the
    brake holds the left's half); the energy balance closes."""
    res, t, out = compile_document(differential_document()).simulate()
    assert np.all(out["left.w"] == 0.0) and out["hold.mode"][-1] == STUCK
    assert np.allclose(out["right.w"], 2 * out["case.w"], atol=1e-9)
    assert np.allclose(out["engine.w"], 4 * out["case.w"], atol=1e-9)
    # case torque 4*Me minus what accelerates the engine; each output gets half: tau = J_r a_r on the right
    a_r = out["right.w"][-1] / t[-1]
    J_eff_engine = 0.2 * (4 / 2) ** 2  # engine seen at the right wheel (w_e = 4 w_case = 2 w_r)
    assert a_r == pytest.approx(50 * 2 / (10.0 + J_eff_engine), rel=1e-6)
    assert out["hold.tau"][-1] == pytest.approx(10.0 * a_r, rel=1e-6)  # the held side's half, MSL sign
    assert res.energy_balance()["relative_error"] < 1e-6
