"""The run pipeline end to end through the HTTP API, with a small analytical test lab.

The test lab (``FIRST_ORDER``) is defined in this module and registered in the main process by
patching the registry; worker processes find it because the service hands them the module of the
experiment's run function (this module) and they import it from the same ``sys.path``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from datetime import datetime, timezone

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

import labs
from backend.app import create_app
from backend.config import Settings
from backend.db.tables import Assignment, Course, Membership, Run
from labs.base import (
    Dataset,
    Experiment,
    ExperimentInputs,
    Lab,
    Metric,
    MetricSpec,
    ParameterSet,
    Plot,
    Result,
    Series,
    SignalSpec,
    Table,
    Task,
    grid_points,
    param,
)
from tests.conftest import Person, make_user

API = "/api/v1"

# --------------------------------------------------------------------------------------------
# The test lab: y' = (K u - y) / tau, step u = amplitude from y(0) = 0: y = K A (1 - exp(-t/tau))
# --------------------------------------------------------------------------------------------


class FirstOrderParams(ParameterSet):
    time_constant: float = param(0.5, unit="s", description="time constant", gt=0, le=100, gen=(0.2, 2.0, 0.1))
    gain: float = param(2.0, unit="-", description="static gain", gt=0, le=50, gen=(1.0, 5.0, 0.5), hidden=True)


class StepInputs(ExperimentInputs):
    amplitude: float = param(1.0, unit="-", description="step height", ge=-10, le=10)
    duration: float = param(2.0, unit="s", description="simulated time", gt=0, le=1e6)
    dt: float = param(0.01, unit="s", description="output step", gt=0, le=1)


def step_run(p: FirstOrderParams, i: StepInputs, progress) -> Result:
    t = np.arange(0.0, i.duration + 0.5 * i.dt, i.dt)
    y = p.gain * i.amplitude * (1.0 - np.exp(-t / p.time_constant))
    with np.errstate(divide="ignore"):
        log_y = np.log(np.abs(y))  # -inf at t = 0: exercises non-finite -> null
    progress(0.5)
    return Result(
        metrics={
            "final_value": Metric(float(y[-1]), "-", "final output"),
            "time_constant": Metric(p.time_constant, "s", "63 % time"),
            "settled": Metric(bool(abs(y[-1] - p.gain * i.amplitude) < 0.02 * abs(p.gain * i.amplitude)), "-"),
            "overshoot": Metric(None, "-", "overshoot", note="a first-order step has none"),
        },
        datasets=[Dataset("time", Series("time", "s", t, "time"),
                          [Series("y", "-", y, "output"), Series("log_y", "-", log_y, "log of output")])],
        tables=[Table("summary", ["tau", "K"], ["s", "-"], [[p.time_constant, p.gain]])],
        messages=["analytical solution"],
    )


class SleepInputs(ExperimentInputs):
    seconds: float = param(0.5, unit="s", description="wall time to sleep", ge=0, le=600)
    steps: int = param(5, unit="-", description="progress steps", ge=1, le=1000)


def sleep_run(p: FirstOrderParams, i: SleepInputs, progress) -> Result:
    for k in range(i.steps):
        time.sleep(i.seconds / i.steps)
        progress((k + 1) / i.steps)
    return Result(metrics={"slept": Metric(i.seconds, "s")})


class BigInputs(ExperimentInputs):
    points: int = param(10, unit="-", description="output points", ge=1, le=10_000_000)


def big_run(p: FirstOrderParams, i: BigInputs, progress) -> Result:
    x = np.arange(i.points, dtype=float)
    return Result(datasets=[Dataset("n", Series("n", "-", x), [Series("twice", "-", 2 * x)])])


def step_points(p: FirstOrderParams, i: StepInputs) -> int:
    return 3 * grid_points(i.duration, i.dt)  # time, y, log_y on the output grid


class NoInputs(ExperimentInputs):
    pass


def boom_run(p, i, progress) -> Result:
    raise ZeroDivisionError("the model divided by zero")


def crash_run(p, i, progress) -> Result:
    import os

    os._exit(3)  # a segfault or the OOM killer looks like this to the service


class SweepInputs(ExperimentInputs):
    time_constants: list[float] = [0.5, 1.0]
    duration: float = param(1.0, unit="s", description="simulated time", gt=0, le=1e6)


def sweep_run(p: FirstOrderParams, i: SweepInputs, progress) -> Result:
    t = np.linspace(0.0, i.duration, 11)
    return Result(datasets=[
        Dataset("time", Series("time", "s", t), [Series("y", "-", p.gain * (1 - np.exp(-t / tau)))],
                label=f"tau = {tau} s", meta={"sweep_value": tau})
        for tau in i.time_constants
    ])


def matrix_run(p: FirstOrderParams, i: NoInputs, progress) -> Result:
    from labs.base import Matrix

    return Result(matrices=[Matrix("A", np.array([[-1.0 / p.time_constant]]), ["y"], ["y"])])


FIRST_ORDER = Lab(
    id="test-first-order",
    title="First-order system (test lab)",
    summary="y' = (K u - y) / tau",
    version="7",
    parameters=FirstOrderParams,
    experiments=[
        Experiment("step", "Step response", "a step of the input", StepInputs, step_run,
                   signals=[SignalSpec("y", "-", "output")], metrics=[MetricSpec("final_value", "-")],
                   plots=[Plot("y", "Output", "time", ["y"])], output_points=step_points),
        Experiment("sleep", "Sleep", "sleeps (wall time and progress tests)", SleepInputs, sleep_run),
        Experiment("big", "Big output", "returns many points", BigInputs, big_run),
        Experiment("big-declared", "Big output, declared", "says how many points it returns", BigInputs, big_run,
                   output_points=lambda p, i: 2 * i.points),
        Experiment("boom", "Failing model", "raises", NoInputs, boom_run),
        Experiment("crash", "Crashing model", "kills its process", NoInputs, crash_run),
        Experiment("sweep", "Sweep", "one dataset per time constant", SweepInputs, sweep_run),
        Experiment("linear", "Linear model", "A matrix", NoInputs, matrix_run),
    ],
    tasks=[Task("tau", "What is the time constant?", "s", reference=lambda p: p.time_constant)],
)

WALL_LIMIT_S = 3.0


@pytest.fixture
def settings(database_url) -> Settings:
    return Settings(database_url=database_url, workers=1, secret_key="test-secret",
                    run_wall_time_s=WALL_LIMIT_S, max_sim_duration_s=120.0, max_output_points=50_000,
                    max_sweep_values=5)


@pytest.fixture(autouse=True)
def test_lab(monkeypatch):
    monkeypatch.setitem(labs.registry(), FIRST_ORDER.id, FIRST_ORDER)
    return FIRST_ORDER


def signed_in(app, role: str = "student", username: str | None = None) -> Person:
    """A user with a bearer token made directly (no dependence on the login route)."""
    from backend.security import issue_token
    from backend.db.tables import User

    person = make_user(app, role, username)
    with app.state.sessionmaker() as db:
        token, _, _ = issue_token(db, db.get(User, person.id), "bearer", 1.0)
        db.commit()
    person.token = token
    return person


ROLES = {"alice": "student", "bob": "student", "teacher": "teacher", "teacher_b": "teacher", "admin": "admin"}


class _Users(dict):
    """Users made on first use (password hashing is slow; most tests need one or two people)."""

    def __init__(self, app):
        super().__init__()
        self.app = app

    def __missing__(self, name: str) -> Person:
        self[name] = signed_in(self.app, ROLES[name], name)
        return self[name]


@pytest.fixture
def users(app, client):
    return _Users(app)


def post_run(client, who: Person, wait: float = 10, **body):
    body.setdefault("lab", FIRST_ORDER.id)
    body.setdefault("experiment", "step")
    return client.post(f"{API}/runs", params={"wait": wait}, json=body, headers=who.headers)


def poll(client, who: Person, run_id: int, until=("done", "failed"), timeout: float = 30.0) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        r = client.get(f"{API}/runs/{run_id}", headers=who.headers)
        assert r.status_code == 200, r.text
        if r.json()["status"] in until or time.monotonic() > deadline:
            return r.json()
        time.sleep(0.05)


def field_names(r) -> list[str]:
    return [f["field"] for f in r.json()["error"]["fields"]]


# --------------------------------------------------------------------------------------------
# A run end to end
# --------------------------------------------------------------------------------------------


def test_step_run_end_to_end_matches_the_analytical_solution(client, users):
    alice = users["alice"]
    r = post_run(client, alice, parameters={"time_constant": 0.4, "gain": 3.0},
                 inputs={"amplitude": 2.0, "duration": 3.0, "dt": 0.01})
    assert r.status_code == 201, r.text
    run = r.json()
    assert run["status"] == "done" and run["error"] is None and run["progress"] == 1.0
    assert run["lab"] == FIRST_ORDER.id and run["experiment"] == "step" and run["assignment"] is None
    assert run["model_version"] == "7" and run["cached"] is False
    assert run["parameters"] == {"time_constant": 0.4, "gain": 3.0}  # sandbox: they chose them, all shown
    assert run["inputs"] == {"amplitude": 2.0, "duration": 3.0, "dt": 0.01}
    for key in ("created_at", "started_at", "finished_at"):
        assert datetime.fromisoformat(run[key].replace("Z", "+00:00")).tzinfo is not None
    assert run["wall_time_s"] >= 0
    expected_final = 3.0 * 2.0 * (1 - math.exp(-3.0 / 0.4))
    assert run["metrics"]["final_value"] == {"value": pytest.approx(expected_final, rel=1e-12), "unit": "-",
                                             "label": "final output", "note": ""}
    assert run["metrics"]["settled"]["value"] is True
    assert run["metrics"]["overshoot"] == {"value": None, "unit": "-", "label": "overshoot",
                                           "note": "a first-order step has none"}
    assert run["datasets"] == [{"name": "time", "label": "", "x": {"name": "time", "unit": "s"}, "meta": {},
                                "series": [{"name": "y", "unit": "-", "label": "output"},
                                           {"name": "log_y", "unit": "-", "label": "log of output"}]}]
    assert run["tables"] == [{"name": "summary", "columns": ["tau", "K"], "units": ["s", "-"], "rows": [[0.4, 3.0]]}]
    assert run["messages"] == ["analytical solution"]

    data = client.get(f"{API}/runs/{run['id']}/data", headers=alice.headers)
    assert data.status_code == 200
    ds = data.json()["datasets"][0]
    t = np.array(ds["x"]["values"])
    y = np.array(ds["series"][0]["values"])
    np.testing.assert_allclose(y, 6.0 * (1 - np.exp(-t / 0.4)), rtol=1e-12, atol=1e-15)
    assert ds["series"][1]["values"][0] is None  # log(0) = -inf -> null
    assert data.json()["matrices"] == []

    # the row in the database carries what the pipeline promised
    with client.app.state.sessionmaker() as db:
        row = db.get(Run, run["id"])
        assert row.status == "done" and row.data and row.summary and row.metrics
        assert row.started_at <= row.finished_at and row.model_version == "7" and len(row.cache_key) == 64


def test_data_json_and_csv_agree(client, users):
    alice = users["alice"]
    run = post_run(client, alice, inputs={"duration": 0.5, "dt": 0.05}).json()
    js = client.get(f"{API}/runs/{run['id']}/data", headers=alice.headers).json()
    r = client.get(f"{API}/runs/{run['id']}/data", params={"format": "csv", "dataset": "time"}, headers=alice.headers)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0] == ["time [s]", "y [-]", "log_y [-]"]
    ds = js["datasets"][0]
    columns = [ds["x"]["values"]] + [s["values"] for s in ds["series"]]
    assert len(rows) - 1 == len(columns[0])
    for k, row in enumerate(rows[1:]):
        for cell, col in zip(row, columns):
            assert (None if cell == "" else float(cell)) == col[k]  # exact: repr round-trips

    picked = client.get(f"{API}/runs/{run['id']}/data", params={"format": "csv", "signals": "y"},
                        headers=alice.headers)
    assert next(csv.reader(io.StringIO(picked.text))) == ["time [s]", "y [-]"]
    js_picked = client.get(f"{API}/runs/{run['id']}/data", params={"signals": "log_y"}, headers=alice.headers).json()
    assert [s["name"] for s in js_picked["datasets"][0]["series"]] == ["log_y"]


def test_unknown_signal_and_dataset_are_422_naming_valid_ones(client, users):
    alice = users["alice"]
    run = post_run(client, alice).json()
    r = client.get(f"{API}/runs/{run['id']}/data", params={"signals": "y,speed"}, headers=alice.headers)
    assert r.status_code == 422
    assert field_names(r) == ["signals"] and "'speed'" in r.json()["error"]["message"]
    assert "y" in r.json()["error"]["message"] and "log_y" in r.json()["error"]["message"]
    r = client.get(f"{API}/runs/{run['id']}/data", params={"format": "csv", "dataset": "freq"}, headers=alice.headers)
    assert r.status_code == 422 and field_names(r) == ["dataset"] and "time" in r.json()["error"]["message"]
    r = client.get(f"{API}/runs/{run['id']}/data", params={"format": "xls"}, headers=alice.headers)
    assert r.status_code == 422


def test_sweep_datasets_and_csv_by_index(client, users):
    alice = users["alice"]
    run = post_run(client, alice, experiment="sweep", inputs={"time_constants": [0.5, 1.0, 2.0]}).json()
    assert run["status"] == "done", run
    assert [d["label"] for d in run["datasets"]] == ["tau = 0.5 s", "tau = 1.0 s", "tau = 2.0 s"]
    assert run["datasets"][2]["meta"] == {"sweep_value": 2.0}
    r = client.get(f"{API}/runs/{run['id']}/data", params={"format": "csv", "dataset": "time"}, headers=alice.headers)
    assert r.status_code == 422 and "index" in r.json()["error"]["message"]
    r = client.get(f"{API}/runs/{run['id']}/data", params={"format": "csv", "dataset": "2"}, headers=alice.headers)
    rows = list(csv.reader(io.StringIO(r.text)))
    assert float(rows[-1][1]) == pytest.approx(2.0 * (1 - math.exp(-1.0 / 2.0)), rel=1e-12)
    # too many sweep values: a 422 naming the input, before anything runs
    r = post_run(client, alice, experiment="sweep", inputs={"time_constants": [1.0] * 6})
    assert r.status_code == 422 and field_names(r) == ["inputs.time_constants"]


def test_matrices_in_run_and_data(client, users):
    alice = users["alice"]
    run = post_run(client, alice, experiment="linear", parameters={"time_constant": 0.25}).json()
    assert run["matrices"] == [{"name": "A", "rows": ["y"], "cols": ["y"]}]
    data = client.get(f"{API}/runs/{run['id']}/data", headers=alice.headers).json()
    assert data["matrices"] == [{"name": "A", "rows": ["y"], "cols": ["y"], "values": [[-4.0]],
                                 "eigen": [{"real": -4.0, "imag": 0.0, "damping": 1.0, "natural_frequency": 4.0,
                                            "dominant_states": ["y"]}]}]


def test_a_lab_exception_is_a_failed_run_not_a_500(client, users):
    alice = users["alice"]
    r = post_run(client, alice, experiment="boom")
    assert r.status_code == 201
    run = r.json()
    assert run["status"] == "failed" and "ZeroDivisionError" in run["error"] and "divided by zero" in run["error"]
    assert run["finished_at"] is not None
    r = client.get(f"{API}/runs/{run['id']}/data", headers=alice.headers)
    assert r.status_code == 409 and "failed" in r.json()["error"]["message"]
    assert post_run(client, alice).json()["status"] == "done"  # the worker survived


def test_concurrent_first_submissions_start_one_dispatcher(client, app, users):
    # Two dispatcher threads reading one worker's pipe split its messages: runs failed as "the
    # worker process died" while it was alive (issue 8, seen as the first runs of a new server).
    import threading

    runner = app.state.runner
    barrier = threading.Barrier(16, timeout=10)

    def start():
        barrier.wait()
        runner.executor._ensure_thread()

    threads = [threading.Thread(target=start) for _ in range(16)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sum(1 for t in threading.enumerate() if t.name == "vdlab-runs") == 1
    codes, alice = [], users["alice"]
    runs = [threading.Thread(target=lambda k=k: codes.append(
        post_run(client, alice, inputs={"amplitude": 0.1 * k}).json()["status"])) for k in range(8)]
    for t in runs:
        t.start()
    for t in runs:
        t.join()
    assert codes == ["done"] * 8


def test_a_worker_that_dies_fails_its_run_and_is_replaced(client, users):
    alice = users["alice"]
    run = post_run(client, alice, experiment="crash").json()
    assert run["status"] == "failed" and "worker process died (exit code 3)" in run["error"], run
    assert post_run(client, alice, parameters={"time_constant": 0.9}).json()["status"] == "done"


# --------------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------------


def test_unknown_lab_and_experiment_are_404_naming_valid_ones(client, users):
    alice = users["alice"]
    r = post_run(client, alice, lab="no-such-lab")
    assert r.status_code == 404 and FIRST_ORDER.id in r.json()["error"]["message"]
    r = post_run(client, alice, experiment="no-such-experiment")
    assert r.status_code == 404
    message = r.json()["error"]["message"]
    assert "no-such-experiment" in message and "step" in message and "sleep" in message


@pytest.mark.parametrize(
    "body, field",
    [
        ({"parameters": {"time_constant": "NaN"}}, "parameters.time_constant"),
        ({"parameters": {"time_constant": "inf"}}, "parameters.time_constant"),
        ({"parameters": {"time_constant": -1.0}}, "parameters.time_constant"),
        ({"parameters": {"time_constant": 1000.0}}, "parameters.time_constant"),
        ({"parameters": {"time_constant": "fast"}}, "parameters.time_constant"),
        ({"parameters": {"gain": [1, 2]}}, "parameters.gain"),
        ({"parameters": {"mass": 1200.0}}, "parameters.mass"),
        ({"inputs": {"amplitude": "-Infinity"}}, "inputs.amplitude"),
        ({"inputs": {"amplitude": 11.0}}, "inputs.amplitude"),
        ({"inputs": {"dt": 0}}, "inputs.dt"),
        ({"inputs": {"colour": "red"}}, "inputs.colour"),
    ],
)
def test_invalid_values_are_422_naming_the_field(client, users, body, field):
    r = post_run(client, users["alice"], **body)
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["code"] == "invalid" and field in [f["field"] for f in err["fields"]]
    assert field in err["message"]


def test_out_of_range_message_gives_the_range(client, users):
    r = post_run(client, users["alice"], parameters={"time_constant": 1000.0})
    assert "100" in r.json()["error"]["fields"][0]["message"]


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_raw_json_nan_numbers_are_422(client, users, literal):
    raw = '{"lab": "%s", "experiment": "step", "parameters": {"time_constant": %s}}' % (FIRST_ORDER.id, literal)
    r = client.post(f"{API}/runs", content=raw, headers={**users["alice"].headers, "Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    assert field_names(r) == ["parameters.time_constant"]


def test_malformed_bodies_are_422(client, users):
    h = users["alice"].headers
    assert client.post(f"{API}/runs", json={"experiment": "step"}, headers=h).status_code == 422
    assert client.post(f"{API}/runs", json={"lab": FIRST_ORDER.id, "experiment": "step", "parameters": [1]},
                       headers=h).status_code == 422
    assert client.post(f"{API}/runs", json={"lab": FIRST_ORDER.id, "experiment": "step", "extra": 1},
                       headers=h).status_code == 422
    assert client.post(f"{API}/runs", content="{not json", headers={**h, "Content-Type": "application/json"}
                       ).status_code == 422
    assert client.post(f"{API}/runs?wait=61", json={"lab": FIRST_ORDER.id, "experiment": "step"},
                       headers=h).status_code == 422
    assert client.post(f"{API}/runs?wait=-1", json={"lab": FIRST_ORDER.id, "experiment": "step"},
                       headers=h).status_code == 422


def test_runs_need_a_login(client):
    assert client.post(f"{API}/runs", json={"lab": FIRST_ORDER.id, "experiment": "step"}).status_code == 401
    assert client.get(f"{API}/runs").status_code == 401
    assert client.get(f"{API}/runs/1").status_code == 401


# --------------------------------------------------------------------------------------------
# Cache
# --------------------------------------------------------------------------------------------


def test_identical_run_is_served_from_the_cache(client, users):
    alice, bob = users["alice"], users["bob"]
    first = post_run(client, alice, parameters={"time_constant": 0.7}, inputs={"duration": 1.0}).json()
    assert first["status"] == "done" and first["cached"] is False
    # same values, spelled differently (int vs float, defaults written out): same validated request
    second = post_run(client, bob, parameters={"time_constant": 0.7, "gain": 2}, inputs={"duration": 1}).json()
    assert second["status"] == "done" and second["cached"] is True and second["id"] != first["id"]
    assert second["metrics"] == first["metrics"] and second["datasets"] == first["datasets"]
    d1 = client.get(f"{API}/runs/{first['id']}/data", headers=alice.headers).json()
    d2 = client.get(f"{API}/runs/{second['id']}/data", headers=bob.headers).json()
    assert d1 == d2
    with client.app.state.sessionmaker() as db:
        assert db.get(Run, second["id"]).cached_from == first["id"]
        assert db.get(Run, second["id"]).user_id == bob.id
        # the arrays are stored once: the cache hit is served from the original's row
        assert db.get(Run, second["id"]).data is None and db.get(Run, first["id"]).data is not None
    for fmt in ("csv", "mat"):
        a = client.get(f"{API}/runs/{first['id']}/data?format={fmt}", headers=alice.headers)
        b = client.get(f"{API}/runs/{second['id']}/data?format={fmt}", headers=bob.headers)
        assert (a.status_code, fmt) == (b.status_code, fmt) and (a.status_code != 200 or a.content == b.content)
    third = post_run(client, alice, parameters={"time_constant": 0.7}, inputs={"duration": 1.0}).json()
    assert third["cached"] is True
    with client.app.state.sessionmaker() as db:
        assert db.get(Run, third["id"]).cached_from == first["id"]  # always the original
    # different inputs or parameters are new runs
    assert post_run(client, alice, parameters={"time_constant": 0.7}, inputs={"duration": 1.1}).json()["cached"] is False
    assert post_run(client, alice, parameters={"time_constant": 0.8}, inputs={"duration": 1.0}).json()["cached"] is False
    # failed runs are never cached
    boom1 = post_run(client, alice, experiment="boom").json()
    boom2 = post_run(client, alice, experiment="boom").json()
    assert boom1["status"] == boom2["status"] == "failed" and boom2["cached"] is False


def test_a_new_model_version_is_not_served_from_the_old_cache(client, users, monkeypatch):
    alice = users["alice"]
    assert post_run(client, alice).json()["cached"] is False
    assert post_run(client, alice).json()["cached"] is True
    monkeypatch.setattr(FIRST_ORDER, "version", "8")
    run = post_run(client, alice).json()
    assert run["cached"] is False and run["model_version"] == "8"


# --------------------------------------------------------------------------------------------
# Limits, waiting, progress
# --------------------------------------------------------------------------------------------


def test_a_run_over_the_wall_time_fails_and_the_next_run_works(client, users):
    alice = users["alice"]
    t0 = time.monotonic()
    r = post_run(client, alice, wait=30, experiment="sleep", inputs={"seconds": 60, "steps": 600})
    elapsed = time.monotonic() - t0
    assert r.status_code == 201
    run = r.json()
    assert run["status"] == "failed"
    assert run["error"].startswith(f"stopped after {WALL_LIMIT_S:g} s: the wall-time limit"), run["error"]
    assert elapsed < 25  # it was stopped, not run to the end
    runner = client.app.state.runner
    assert runner.stats["killed_workers"] == 1
    nxt = post_run(client, alice, wait=30, parameters={"time_constant": 1.5})
    assert nxt.status_code == 201 and nxt.json()["status"] == "done"


def test_simulated_duration_over_the_limit_is_422(client, users):
    r = post_run(client, users["alice"], inputs={"duration": 121.0})
    assert r.status_code == 422
    assert field_names(r) == ["inputs.duration"] and "120" in r.json()["error"]["message"]
    assert post_run(client, users["alice"], inputs={"duration": 120.0, "dt": 1.0}).json()["status"] == "done"


def test_output_over_the_limit_fails_clearly(client, users):
    alice = users["alice"]
    run = post_run(client, alice, experiment="big", inputs={"points": 30_000}).json()  # 60 000 numbers > 50 000
    assert run["status"] == "failed"
    assert "60000 numbers" in run["error"] and "50000" in run["error"]
    assert post_run(client, alice, experiment="big", inputs={"points": 20_000}).json()["status"] == "done"


def test_declared_output_over_the_limit_is_422_before_running(client, app, users):
    alice = users["alice"]
    r = post_run(client, alice, experiment="big-declared", inputs={"points": 30_000})  # 60 000 > 50 000
    assert r.status_code == 422, r.text
    assert field_names(r) == ["inputs"]
    assert "60000 numbers" in r.json()["error"]["message"] and "VDLAB_MAX_OUTPUT_POINTS" in r.json()["error"]["message"]
    with app.state.sessionmaker() as db:
        assert db.scalar(select(func.count()).select_from(Run)) == 0  # refused: nothing stored, nothing run
    assert post_run(client, alice, experiment="big-declared", inputs={"points": 25_000}).json()["status"] == "done"
    # the step response's size follows from duration and output step: refused naming the duration
    r = post_run(client, alice, inputs={"duration": 100.0, "dt": 0.005})  # 3 x 20 001 numbers
    assert r.status_code == 422 and field_names(r) == ["inputs.duration"], r.text


@pytest.mark.parametrize("duration, dt", [(2.0, 0.01), (1.0, 0.3), (0.7, 0.1), (3.0, 0.001), (1e-3, 1e-3)])
def test_declared_output_size_is_the_size_of_the_result(duration, dt):
    # the declared count against the arrays the run really returns (no server needed)
    exp = FIRST_ORDER.experiment("step")
    p, i = FIRST_ORDER.validate_parameters({}), StepInputs(duration=duration, dt=dt)
    assert exp.expected_points(p, i) == exp.run(p, i, lambda f: None).n_points()


def test_a_failing_output_estimate_does_not_refuse_the_run(client, users, monkeypatch):
    exp = FIRST_ORDER.experiment("big-declared")
    monkeypatch.setattr(exp, "output_points", lambda p, i: 1 / 0)
    run = post_run(client, users["alice"], experiment="big-declared", inputs={"points": 10}).json()
    assert run["status"] == "done"  # the estimate is the lab's bug; the worker's own check still applies



def _refused_before_running(client, app, who, lab, experiment, inputs, *fields):
    """A real lab's run over the output limit: 422 naming ``fields`` (the inputs its size grows with),
    the size in the message, no Run row."""
    r = post_run(client, who, lab=lab, experiment=experiment, inputs=inputs)
    assert r.status_code == 422, r.text
    assert field_names(r) == list(fields)
    assert "VDLAB_MAX_OUTPUT_POINTS" in r.json()["error"]["message"]
    with app.state.sessionmaker() as db:
        assert db.scalar(select(func.count()).select_from(Run)) == 0  # nothing stored, nothing simulated


def test_truck_braking_over_the_output_limit_is_422_before_running(client, app, settings, users, monkeypatch):
    # 20 s without braking force, running straight: the truck cannot stop, 2001 samples x 24 columns
    monkeypatch.setattr(settings, "max_output_points", 20_000)
    assert app.state.runner.settings is settings
    alice = users["alice"]
    coast = {"initial_yaw_rate": 0.0, "demand_pressure": 0.0}
    _refused_before_running(client, app, alice, "truck-braking", "straight-braking", {**coast, "duration": 20.0},
                            "inputs.duration")
    run = post_run(client, alice, lab="truck-braking", experiment="straight-braking", inputs={**coast, "duration": 5.0})
    assert run.status_code == 201 and run.json()["status"] == "done", run.text  # 501 x 24 numbers fit


def test_handling_linear_over_the_output_limit_is_422_before_running(client, app, settings, users, monkeypatch):
    alice = users["alice"]
    # five speeds x two models x 2000 frequency points x 5 columns: 100 342 numbers > 50 000
    _refused_before_running(client, app, alice, "handling-linear", "bicycle",
                            {"points": 2000, "speeds": [10.0, 20.0, 30.0, 40.0, 50.0]}, "inputs.points",
                            "inputs.speeds")
    monkeypatch.setattr(settings, "max_output_points", 10_000)
    # 10 s of step steer: 501 samples x 23 columns = 11 523 numbers
    _refused_before_running(client, app, alice, "handling-linear", "step-steer", {"duration": 10.0}, "inputs.duration")


def test_awd_coupling_over_the_output_limit_is_422_before_running(client, app, users):
    # the whole urban cycle: 10 801 samples x 60 columns and its route, far over this server's 50 000
    _refused_before_running(client, app, users["alice"], "awd-coupling", "urban-cycle", {"coupling_mode": "locked"},
                            "inputs.cycle", "inputs.custom_time")
    _refused_before_running(client, app, users["alice"], "awd-coupling", "urban-cycle",
                            {"cycle": "custom", "custom_time": [0.0, 100.0], "custom_speed": [0.0, 5.0]},
                            "inputs.cycle", "inputs.custom_time")


def test_wait_zero_gives_202_then_poll_until_done_with_progress(client, users):
    alice = users["alice"]
    r = post_run(client, alice, wait=0, experiment="sleep", inputs={"seconds": 1.5, "steps": 3})
    assert r.status_code == 202, r.text
    assert r.json()["status"] in ("queued", "running")
    run_id = r.json()["id"]
    seen, stored = set(), set()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        run = client.get(f"{API}/runs/{run_id}", headers=alice.headers).json()
        seen.add((run["status"], round(run["progress"], 2)))
        with client.app.state.sessionmaker() as db:
            row = db.get(Run, run_id)
            stored.add((row.status, round(row.progress, 2)))
        if run["status"] == "done":
            break
        time.sleep(0.05)
    assert run["status"] == "done" and run["progress"] == 1.0
    partial = {p for s, p in seen if s == "running" and 0 < p < 1}
    assert partial, seen  # progress between 0 and 1 was visible while it ran
    assert {p for s, p in stored if s == "running" and 0 < p < 1}, stored  # and reached the Run row
    assert client.get(f"{API}/runs/{run_id}/data", headers=alice.headers).status_code == 200


def test_short_wait_that_runs_out_gives_202(client, users):
    r = post_run(client, users["alice"], wait=0.2, experiment="sleep", inputs={"seconds": 1.0})
    assert r.status_code == 202
    assert poll(client, users["alice"], r.json()["id"])["status"] == "done"


def test_data_of_an_unfinished_run_is_409(client, users):
    alice = users["alice"]
    r = post_run(client, alice, wait=0, experiment="sleep", inputs={"seconds": 1.0})
    assert client.get(f"{API}/runs/{r.json()['id']}/data", headers=alice.headers).status_code == 409
    poll(client, alice, r.json()["id"])


def test_runs_left_unfinished_by_a_previous_server_are_taken_over_on_start(settings):
    """A server that died left a queued and a running run behind (no live owner): the next one to start
    runs the queued run and runs the running one again (its lost execution counted), never fails them
    for nothing that was wrong with them (issue 20)."""
    app = create_app(settings)
    alice = make_user(app, "student")
    with app.state.sessionmaker() as db:
        for status in ("queued", "running", "done"):
            db.add(Run(user_id=alice.id, lab_id=FIRST_ORDER.id, experiment_id="step", parameters={}, inputs={},
                       status=status, model_version="7", cache_key="x" * 64))
        db.commit()
    with TestClient(app):
        deadline = time.monotonic() + 60
        while True:
            with app.state.sessionmaker() as db:
                rows = db.query(Run).order_by(Run.id).all()
            if all(r.status not in ("queued", "running") for r in rows) or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        assert [r.status for r in rows] == ["done", "done", "done"], [r.error for r in rows]
        assert rows[1].executions >= 1  # the running one's lost execution is counted


# --------------------------------------------------------------------------------------------
# Who may see which run
# --------------------------------------------------------------------------------------------


def test_another_students_run_is_404_and_listing_is_mine_only(client, users):
    alice, bob, admin = users["alice"], users["bob"], users["admin"]
    a = post_run(client, alice).json()
    post_run(client, alice, experiment="boom")
    b = post_run(client, bob, parameters={"time_constant": 3.0}).json()
    for path in (f"/runs/{a['id']}", f"/runs/{a['id']}/data"):
        r = client.get(API + path, headers=bob.headers)
        assert r.status_code == 404 and r.json()["error"]["code"] == "not_found"
    assert client.get(f"{API}/runs/999999", headers=bob.headers).status_code == 404
    assert client.get(f"{API}/runs/{a['id']}", headers=users["teacher"].headers).status_code == 404  # sandbox run
    assert client.get(f"{API}/runs/{a['id']}", headers=admin.headers).status_code == 200

    page = client.get(f"{API}/runs", headers=alice.headers).json()
    assert page["total"] == 2 and page["limit"] == 50 and page["offset"] == 0
    assert [r["experiment"] for r in page["items"]] == ["boom", "step"]  # newest first
    assert client.get(f"{API}/runs", headers=bob.headers).json()["items"][0]["id"] == b["id"]
    page = client.get(f"{API}/runs", params={"limit": 1, "offset": 1}, headers=alice.headers).json()
    assert page["total"] == 2 and [r["id"] for r in page["items"]] == [a["id"]]
    assert client.get(f"{API}/runs", params={"status": "failed"}, headers=alice.headers).json()["total"] == 1
    assert client.get(f"{API}/runs", params={"lab": "other"}, headers=alice.headers).json()["total"] == 0
    assert client.get(f"{API}/runs", params={"limit": 0}, headers=alice.headers).status_code == 422


# --------------------------------------------------------------------------------------------
# Assignment runs
# --------------------------------------------------------------------------------------------


@pytest.fixture
def course(app, users):
    """A course of ``teacher`` with students alice and bob and an assignment of the test lab."""
    teacher, alice, bob = users["teacher"], users["alice"], users["bob"]  # made before the session opens
    with app.state.sessionmaker() as db:
        c = Course(code="TEST101", title="Test course", created_by=teacher.id)
        db.add(c)
        db.flush()
        db.add_all([Membership(course_id=c.id, user_id=teacher.id, role="teacher"),
                    Membership(course_id=c.id, user_id=alice.id, role="student"),
                    Membership(course_id=c.id, user_id=bob.id, role="student")])
        a = Assignment(course_id=c.id, lab_id=FIRST_ORDER.id, title="Step", due_at=datetime(2100, 1, 1,
                       tzinfo=timezone.utc), parameter_overrides={})
        db.add(a)
        db.commit()
        return {"course": c.id, "assignment": a.id}


def _params_module():
    try:
        import backend.params as params
    except ImportError:
        pytest.skip("backend.params (per-student parameter sets) is not there yet")
    if not hasattr(params, "get_or_create_parameter_set"):
        pytest.skip("backend.params.get_or_create_parameter_set is not there yet")
    return params


def stored_values(app, course, person) -> dict:
    params = _params_module()
    with app.state.sessionmaker() as db:
        a = db.get(Assignment, course["assignment"])
        from backend.db.tables import User

        row = params.get_or_create_parameter_set(db, app.state.secret, a, db.get(User, person.id))
        db.commit()
        return dict(row.values)


def test_assignment_run_uses_the_stored_set_and_hides_hidden_values(client, app, users, course):
    alice, teacher = users["alice"], users["teacher"]
    values = stored_values(app, course, alice)
    run = post_run(client, alice, assignment=course["assignment"], inputs={"duration": 5.0}).json()
    assert run["status"] == "done", run
    assert run["assignment"] == course["assignment"]
    assert run["parameters"] == {"time_constant": values["time_constant"]}  # gain is hidden
    expected = values["gain"] * (1 - math.exp(-5.0 / values["time_constant"]))
    assert run["metrics"]["final_value"]["value"] == pytest.approx(expected, rel=1e-12)
    # the teacher of the course reads it, with every value
    r = client.get(f"{API}/runs/{run['id']}", headers=teacher.headers)
    assert r.status_code == 200 and r.json()["parameters"] == values
    assert client.get(f"{API}/runs/{run['id']}/data", headers=teacher.headers).status_code == 200
    # a teacher of another course and another student do not
    assert client.get(f"{API}/runs/{run['id']}", headers=users["teacher_b"].headers).status_code == 404
    assert client.get(f"{API}/runs/{run['id']}", headers=users["bob"].headers).status_code == 404
    # listing filtered by assignment; hidden values are hidden there too
    page = client.get(f"{API}/runs", params={"assignment": course["assignment"]}, headers=alice.headers).json()
    assert page["total"] == 1 and "gain" not in page["items"][0]["parameters"]


def test_sending_the_stored_value_is_fine_a_different_one_is_403(client, app, users, course):
    alice = users["alice"]
    values = stored_values(app, course, alice)
    same = post_run(client, alice, assignment=course["assignment"], parameters={"time_constant": values["time_constant"]})
    assert same.status_code == 201, same.text
    r = post_run(client, alice, assignment=course["assignment"],
                 parameters={"time_constant": values["time_constant"] + 0.1})
    assert r.status_code == 403
    assert "time_constant" in r.json()["error"]["message"] and field_names(r) == ["parameters.time_constant"]
    r = post_run(client, alice, assignment=course["assignment"], parameters={"gain": values["gain"] + 1})
    assert r.status_code == 403 and "gain" in r.json()["error"]["message"]
    assert str(values["gain"]) not in json.dumps(r.json())  # the hidden value does not leak
    # a hidden key is refused alike whatever its value, even an invalid one (issue 11.1)
    r = post_run(client, alice, assignment=course["assignment"], parameters={"gain": "NaN"})
    assert r.status_code == 403 and field_names(r) == ["parameters.gain"]


def test_assignment_runs_need_a_member_of_the_course(client, app, users, course):
    _params_module()
    outsider = signed_in(app, "student", "mallory")
    r = post_run(client, outsider, assignment=course["assignment"])
    assert r.status_code == 404
    assert post_run(client, users["alice"], assignment=999999).status_code == 404
    r = post_run(client, users["teacher_b"], assignment=course["assignment"])
    assert r.status_code == 404
    # staff of the course may run the assignment's lab with free parameters
    r = post_run(client, users["teacher"], assignment=course["assignment"], parameters={"gain": 4.0})
    assert r.status_code == 201 and r.json()["parameters"]["gain"] == 4.0


def test_assignment_of_another_lab_is_422(client, app, users, course):
    _params_module()
    with app.state.sessionmaker() as db:
        db.get(Assignment, course["assignment"]).lab_id = "some-other-lab"
        db.commit()
    r = post_run(client, users["alice"], assignment=course["assignment"])
    assert r.status_code == 422 and field_names(r) == ["lab"]


# --------------------------------------------------------------------------------------------
# The real first lab, once it exists
# --------------------------------------------------------------------------------------------


def test_clutch_start_vehicle_start_through_the_api(client, users):
    if "clutch-start" not in labs.registry():
        pytest.skip("labs/clutch_start.py is not registered yet")
    lab = labs.get_lab("clutch-start")
    alice = users["alice"]
    r = post_run(client, alice, lab="clutch-start", experiment="vehicle-start", wait=60)
    assert r.status_code == 201, r.text
    run = r.json()
    assert run["status"] == "done", run["error"]
    assert run["metrics"], "the run returned no metrics"
    declared = {m.name for m in lab.experiment("vehicle-start").metrics}
    assert declared <= set(run["metrics"]) or not declared
    data = client.get(f"{API}/runs/{run['id']}/data", headers=alice.headers)
    assert data.status_code == 200 and data.json()["datasets"]


def test_submitting_without_sign_in_is_401_before_the_body_is_looked_at(client, app, users):
    # POST /runs signs the request in inside its own thread hop; a request with no token at all must
    # still be refused as unauthenticated (not told what is wrong with its body), and store nothing.
    bad_body = {"lab": "clutch-start", "experiment": "vehicle-start", "inputs": {"duration": "long"}, "extra": 1}
    for headers in ({}, {"Authorization": "Bearer "}):
        r = client.post(f"{API}/runs", json=bad_body, headers=headers)
        assert r.status_code == 401, r.text
        assert r.headers["WWW-Authenticate"] == "Bearer"
    r = client.post(f"{API}/runs", json={"lab": "clutch-start", "experiment": "vehicle-start"},
                    headers={"Authorization": "Bearer not-a-token"})
    assert r.status_code == 401 and "expired or was signed out" in r.json()["error"]["message"]
    with app.state.sessionmaker() as db:
        assert db.scalar(select(func.count()).select_from(Run)) == 0
