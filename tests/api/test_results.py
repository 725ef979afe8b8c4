"""backend.results: the result shape to storage (summary + npz) and to JSON / CSV, and back."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest

from backend.results import (
    DataSelectionError,
    data_csv,
    data_json,
    pack,
    summarize,
    unpack,
    visible_parameters,
)
from labs.base import Dataset, Lab, Matrix, Metric, ParameterSet, Result, Series, Table, param


def sample() -> Result:
    t = np.linspace(0.0, 1.0, 5)
    return Result(
        metrics={
            "lockup_time": Metric(np.float64(0.42), "s", "lock-up time"),
            "locked": Metric(np.bool_(True), "-"),
            "verdict": Metric("pass", "-"),
            "missing": Metric(None, "s", note="never locked"),
            "blowup": Metric(float("inf"), "J"),
        },
        datasets=[
            Dataset("time", Series("time", "s", t, "time"),
                    [Series("omega_1", "rad/s", 100 - 10 * t, "engine speed"),
                     Series("ratio", "-", np.array([np.nan, 1.0, -np.inf, 0.1 + 0.2, 1e-300]))]),
            Dataset("time", Series("time", "s", t[:3]), [Series("omega_1", "rad/s", [1.0, 2.0, 3.0])],
                    label="second", meta={"sweep_value": np.float64(0.5), "n": np.int64(3)}),
            Dataset("frequency", Series("f", "Hz", [1.0, 10.0]), [Series("gain", "dB", [0.0, -20.0])]),
        ],
        matrices=[Matrix("A", np.array([[0.0, 1.0], [-4.0, -0.4]]), ["x", "v"], ["x", "v"])],
        tables=[Table("sweep", ["ramp", "energy"], ["s", "J"], [[0.5, np.float64(1.5)], [1.0, float("nan")]])],
        messages=["the clutch locked"],
    )


def test_summary_is_plain_json_without_arrays():
    s = summarize(sample())
    json.dumps(s, allow_nan=False)  # no numpy types, no NaN
    assert s["metrics"]["lockup_time"] == {"value": 0.42, "unit": "s", "label": "lock-up time", "note": ""}
    assert s["metrics"]["locked"]["value"] is True and s["metrics"]["verdict"]["value"] == "pass"
    assert s["metrics"]["missing"] == {"value": None, "unit": "s", "label": "", "note": "never locked"}
    assert s["metrics"]["blowup"]["value"] is None
    assert s["datasets"][0]["series"] == [{"name": "omega_1", "unit": "rad/s", "label": "engine speed"},
                                          {"name": "ratio", "unit": "-", "label": ""}]
    assert s["datasets"][0]["x"]["name"] == "time" and "values" not in json.dumps(s)
    assert s["datasets"][1]["meta"] == {"sweep_value": 0.5, "n": 3}
    assert s["matrices"] == [{"name": "A", "rows": ["x", "v"], "cols": ["x", "v"]}]
    assert s["tables"][0]["rows"] == [[0.5, 1.5], [1.0, None]]
    assert s["messages"] == ["the clutch locked"]


def test_pack_unpack_round_trip_is_exact():
    original = sample()
    back = unpack(summarize(original), pack(original))
    assert len(back.datasets) == 3
    for a, b in zip(original.datasets, back.datasets):
        assert (a.name, a.label, a.x.name, a.x.unit) == (b.name, b.label, b.x.name, b.x.unit)
        np.testing.assert_array_equal(a.x.values, b.x.values)
        for sa, sb in zip(a.series, b.series):
            assert (sa.name, sa.unit, sa.label) == (sb.name, sb.unit, sb.label)
            np.testing.assert_array_equal(sa.values, sb.values)  # NaN and inf survive in storage
    np.testing.assert_array_equal(back.matrices[0].values, original.matrices[0].values)
    assert back.matrices[0].rows == ["x", "v"]
    assert back.metric("lockup_time") == 0.42 and back.metrics["lockup_time"].unit == "s"
    assert back.tables[0].columns == ["ramp", "energy"] and back.messages == ["the clutch locked"]
    assert back.n_points() == original.n_points()


def test_pack_compresses():
    t = np.linspace(0, 10, 100_001)
    r = Result(datasets=[Dataset("time", Series("time", "s", t), [Series("zero", "-", np.zeros_like(t))])])
    assert len(pack(r)) < 0.5 * 2 * t.nbytes


def test_data_json_nulls_non_finite_and_keeps_values_exact():
    js = data_json(sample())
    text = json.dumps(js, allow_nan=False)
    back = json.loads(text)
    ratio = back["datasets"][0]["series"][1]["values"]
    assert ratio == [None, 1.0, None, 0.1 + 0.2, 1e-300]
    assert back["datasets"][0]["x"] == {"name": "time", "unit": "s", "values": [0.0, 0.25, 0.5, 0.75, 1.0]}
    assert back["datasets"][1]["label"] == "second" and back["datasets"][1]["meta"]["sweep_value"] == 0.5
    eigen = back["matrices"][0].pop("eigen")
    assert back["matrices"] == [{"name": "A", "rows": ["x", "v"], "cols": ["x", "v"],
                                 "values": [[0.0, 1.0], [-4.0, -0.4]]}]
    # x'' + 0.4 x' + 4 x = 0: omega_n = 2, zeta = 0.4 / (2 omega_n) = 0.1, lambda = -0.2 +- j sqrt(3.96),
    # the conjugate pair listed once
    assert [e["imag"] for e in eigen] == pytest.approx([3.96 ** 0.5])
    assert all(e["real"] == pytest.approx(-0.2) and e["damping"] == pytest.approx(0.1)
               and e["natural_frequency"] == pytest.approx(2.0) for e in eigen)


def test_data_json_signals_pick_series():
    js = data_json(sample(), ["omega_1"])
    assert [d["name"] for d in js["datasets"]] == ["time", "time"]  # the frequency dataset has none
    assert all([s["name"] for s in d["series"]] == ["omega_1"] for d in js["datasets"])
    assert js["matrices"] == []
    assert [m["name"] for m in data_json(sample(), ["A"])["matrices"]] == ["A"]
    with pytest.raises(DataSelectionError) as err:
        data_json(sample(), ["omega_1", "speed"])
    assert err.value.field == "signals" and "'speed'" in err.value.message and "omega_1" in err.value.message


def test_csv_header_has_units_and_values_read_back_exactly():
    r = sample()
    text = data_csv(r, "0")
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == ["time [s]", "omega_1 [rad/s]", "ratio [-]"]
    js = data_json(r)["datasets"][0]
    cols = [js["x"]["values"]] + [s["values"] for s in js["series"]]
    for k, row in enumerate(rows[1:]):
        assert [None if c == "" else float(c) for c in row] == [col[k] for col in cols]
    assert len(rows) == 6


def test_csv_dataset_choice_and_signals():
    r = sample()
    rows = list(csv.reader(io.StringIO(data_csv(r, "frequency"))))
    assert rows == [["f [Hz]", "gain [dB]"], ["1.0", "0.0"], ["10.0", "-20.0"]]
    assert data_csv(r, None).splitlines()[0] == "time [s],omega_1 [rad/s],ratio [-]"  # default: the first
    assert data_csv(r, "1", ["omega_1"]).splitlines() == ["time [s],omega_1 [rad/s]", "0.0,1.0", "0.25,2.0",
                                                          "0.5,3.0"]
    with pytest.raises(DataSelectionError, match="2 datasets are named 'time'"):
        data_csv(r, "time")
    with pytest.raises(DataSelectionError, match="unknown dataset 'speed'") as err:
        data_csv(r, "speed")
    assert err.value.field == "dataset" and "frequency" in err.value.message
    with pytest.raises(DataSelectionError) as err:
        data_csv(r, "frequency", ["omega_1"])
    assert err.value.field == "signals" and "gain" in err.value.message
    with pytest.raises(DataSelectionError):
        data_csv(Result(), None)


def test_unpack_without_blob_gives_empty_arrays():
    back = unpack(summarize(Result(metrics={"a": Metric(1.0)})), None)
    assert back.metric("a") == 1.0 and back.datasets == []


class P(ParameterSet):
    mass: float = param(1.0, unit="kg", description="m")
    secret_friction: float = param(0.3, unit="-", description="mu", hidden=True)


def test_visible_parameters_drop_hidden_ones():
    lab = Lab("p", "P", "", "1", P, [], [])
    assert visible_parameters(lab, {"mass": 2.0, "secret_friction": 0.4}) == {"mass": 2.0}
    assert visible_parameters(None, {"mass": 2.0}) == {}  # unknown lab: show nothing rather than leak


def test_metric_values_keep_their_types_through_json():
    s = summarize(Result(metrics={"n": Metric(np.int64(3)), "x": Metric(math.pi)}))
    assert s["metrics"]["n"]["value"] == 3 and isinstance(s["metrics"]["n"]["value"], int)
    assert s["metrics"]["x"]["value"] == math.pi
