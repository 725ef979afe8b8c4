"""Custom driving cycles of the awd-coupling lab through the API (issue 20): the documented 4000 points
(the sweep limit is for sweeps only: ``Experiment.data_inputs``), time steps of 1 ms to 100 s, finite
numbers, a 422 naming ``inputs.custom_time`` otherwise; the experiment's own 120 s wall-time limit.

Before: ``inputs.custom_time: 26 values; at most 25 in one run``, and steps of 1e-300 s passed validation
and failed in the worker with an IndexError.
"""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.config import Settings
from tests.api.test_runs import poll, signed_in

pytestmark = pytest.mark.timeout(300)


@pytest.fixture
def awd(tmp_path):
    # A server wall-time limit far below a cycle's: the urban-cycle experiment's own 120 s must apply.
    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'cycles.db'}", workers=1, secret_key="t",
                              run_wall_time_s=0.5))
    with TestClient(app) as client:
        yield app, client, signed_in(app)


def _post(client, who, inputs: dict | None = None, raw: str | None = None):
    if raw is not None:
        return client.post("/api/v1/runs", headers={**who.headers, "Content-Type": "application/json"},
                           content=raw)
    return client.post("/api/v1/runs", headers=who.headers,
                       json={"lab": "awd-coupling", "experiment": "urban-cycle", "inputs": inputs})


@pytest.mark.parametrize("time, words", [
    ([0.0, 1e-300, 2e-300], "time steps must be 0.001 s to 100 s"),  # subnormal steps (an IndexError before)
    ([0.0, 0.0005, 1.0], "time steps must be 0.001 s"),
    ([0.0, 10.0, 300.0], "to 100 s"),
    ([0.0, 5.0, 3.0], "increase strictly"),
])
def test_bad_custom_times_are_a_422_naming_inputs_custom_time(awd, time, words):
    app, client, alice = awd
    r = _post(client, alice, {"cycle": "custom", "custom_time": time, "custom_speed": [0.0] * len(time)})
    assert r.status_code == 422, r.text
    assert "inputs.custom_time" in [f["field"] for f in r.json()["error"]["fields"]] and words in r.text, r.text


def test_non_finite_custom_times_and_speeds_are_a_422(awd):
    app, client, alice = awd
    body = '{"lab": "awd-coupling", "experiment": "urban-cycle", "inputs": {"cycle": "custom", ' \
           '"custom_time": [0, NaN, 2], "custom_speed": [0, 1, 0]}}'
    r = _post(client, alice, raw=body)
    assert r.status_code == 422 and "inputs.custom_time" in r.text, r.text
    body = body.replace("[0, NaN, 2]", "[0, 1, 2]").replace('"custom_speed": [0, 1, 0]', '"custom_speed": [0, Infinity, 0]')
    r = _post(client, alice, raw=body)
    assert r.status_code == 422 and "inputs.custom_speed" in r.text and "finite" in r.text, r.text


def test_a_4000_point_custom_cycle_runs_under_the_experiments_own_wall_time_limit(awd, monkeypatch):
    app, client, alice = awd
    executor = app.state.runner.executor
    limits = []
    start = executor.start
    monkeypatch.setattr(executor, "start", lambda run_id, payload, wall: (limits.append(wall), start(run_id, payload, wall)))
    n = 4000
    t = [round(0.01 * k, 2) for k in range(n)]  # 40 s
    v = [min(8.0, 0.5 * x) if x < 30 else max(0.0, 8.0 - (x - 30)) for x in t]
    r = _post(client, alice, {"cycle": "custom", "custom_time": t, "custom_speed": v, "coupling_mode": "on-demand"})
    assert r.status_code in (201, 202), r.text[:500]
    assert limits == [120.0]  # the urban-cycle experiment's limit, above this server's 0.5 s
    run = poll(client, alice, r.json()["id"], timeout=240)
    assert run["status"] == "done", run["error"]
    assert run["inputs"]["custom_time"][-1] == 39.99 and len(run["inputs"]["custom_time"]) == n
    one_more = _post(client, alice, {"cycle": "custom", "custom_time": t + [40.0], "custom_speed": v + [0.0]})
    assert one_more.status_code == 422 and "inputs.custom_time" in one_more.text and "4000" in one_more.text, \
        json.dumps(one_more.json())[:300]
