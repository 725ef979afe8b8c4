"""Run pipeline timings through the HTTP API (TestClient, temporary SQLite file).

Run: .venv/bin/python benchmarks/bench_runs.py [repeats]

- latency: median of POST /runs?wait=10 for a cheap run (an analytical first-order step, ~1 ms of
  model time), cold (never run before: queue, worker process, storage) vs cached (an identical
  finished run exists: no simulation), and their ratio;
- the same for clutch-start vehicle-start when that lab is registered;
- throughput: n distinct runs submitted at once (?wait=0), runs per second until all are done,
  with 1 and 2 worker processes, for a model that burns 0 ms and 100 ms of CPU per run.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient

import labs
from backend.app import create_app
from backend.config import Settings
from labs.base import Dataset, Experiment, ExperimentInputs, Lab, Metric, ParameterSet, Result, Series, param


class Params(ParameterSet):
    time_constant: float = param(0.5, unit="s", description="time constant", gt=0)


class Inputs(ExperimentInputs):
    amplitude: float = param(1.0, unit="-", description="step height")
    duration: float = param(2.0, unit="s", description="simulated time", gt=0)


def step(p: Params, i: Inputs, progress) -> Result:
    t = np.linspace(0.0, i.duration, 201)
    y = i.amplitude * (1 - np.exp(-t / p.time_constant))
    return Result(metrics={"final": Metric(float(y[-1]))},
                  datasets=[Dataset("time", Series("time", "s", t), [Series("y", "-", y)])])


class BusyInputs(ExperimentInputs):
    work_s: float = param(0.05, unit="s", description="CPU time the model burns", ge=0)
    tag: int = param(0, unit="-", description="makes runs distinct")


def busy(p: Params, i: BusyInputs, progress) -> Result:
    t0 = time.process_time()
    x = 0.0
    while time.process_time() - t0 < i.work_s:
        x += float(np.sum(np.sqrt(np.arange(1000.0))))
    return Result(metrics={"x": Metric(x)})


BENCH_LAB = Lab("bench-first-order", "Bench", "first-order step", "1", Params,
                [Experiment("step", "Step", "", Inputs, step), Experiment("busy", "Busy", "", BusyInputs, busy)], [])


def signed_in_headers(app) -> dict[str, str]:
    from backend.db.tables import User
    from backend.security import hash_password, issue_token

    with app.state.sessionmaker() as db:
        user = User(username="bench", name="Bench", email="", role="student", password_hash=hash_password("x" * 12))
        db.add(user)
        db.flush()
        token, _, _ = issue_token(db, user, "bearer", 1.0)
        db.commit()
    return {"Authorization": f"Bearer {token}"}


def post(client, headers, body, wait=10.0) -> tuple[float, dict]:
    t0 = time.perf_counter()
    r = client.post("/api/v1/runs", params={"wait": wait}, json=body, headers=headers)
    dt = time.perf_counter() - t0
    assert r.status_code in (201, 202), r.text
    return dt, r.json()


def latency(client, headers, lab: str, experiment: str, vary: str, base: float, repeats: int) -> dict:
    body = lambda k: {"lab": lab, "experiment": experiment, "inputs": {vary: base + 1e-3 * k}}  # noqa: E731
    post(client, headers, body(10_000))  # warm: the worker process exists and has imported everything
    cold, cached = [], []
    for k in range(repeats):
        dt, run = post(client, headers, body(k))
        assert run["status"] == "done" and not run["cached"], run
        cold.append(dt)
        dt, run = post(client, headers, body(k))
        assert run["status"] == "done" and run["cached"], run
        cached.append(dt)
    return {"cold": statistics.median(cold), "cached": statistics.median(cached)}


def throughput(workers: int, n: int, work_s: float) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as tmp:
        app = create_app(Settings(database_url=f"sqlite:///{Path(tmp) / 'bench.db'}", workers=workers,
                                  secret_key="bench"))
        with TestClient(app) as client:
            headers = signed_in_headers(app)
            # warm every worker: as many slow-ish runs at once as there are workers
            ids = [post(client, headers, {"lab": BENCH_LAB.id, "experiment": "step",
                                          "inputs": {"amplitude": -1 - k}}, wait=0)[1]["id"] for k in range(workers)]
            for i in ids:
                app.state.runner.wait(i, 30)
            t0 = time.perf_counter()
            ids = [post(client, headers, {"lab": BENCH_LAB.id, "experiment": "busy",
                                          "inputs": {"work_s": work_s, "tag": k}}, wait=0)[1]["id"] for k in range(n)]
            submitted = time.perf_counter() - t0
            for i in ids:
                assert app.state.runner.wait(i, 60)
            total = time.perf_counter() - t0
            statuses = {client.get(f"/api/v1/runs/{i}", headers=headers).json()["status"] for i in ids}
            assert statuses == {"done"}, statuses
    return n / total, submitted / n


def main(repeats: int = 21) -> None:
    labs.registry()[BENCH_LAB.id] = BENCH_LAB
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        app = create_app(Settings(database_url=f"sqlite:///{Path(tmp) / 'bench.db'}", workers=1,
                                  secret_key="bench"))
        with TestClient(app) as client:
            headers = signed_in_headers(app)
            t0 = time.perf_counter()
            post(client, headers, {"lab": BENCH_LAB.id, "experiment": "step", "inputs": {"amplitude": -99}})
            first = time.perf_counter() - t0
            rows.append(("first run of a new server (worker start)", first, None))
            lat = latency(client, headers, BENCH_LAB.id, "step", "amplitude", 1.0, repeats)
            rows.append(("cheap run, cold (POST ?wait=10)", lat["cold"], None))
            rows.append(("cheap run, cached", lat["cached"], lat["cold"] / lat["cached"]))
            if "clutch-start" in labs.registry():
                lat = latency(client, headers, "clutch-start", "vehicle-start", "duration", 3.0, max(5, repeats // 3))
                rows.append(("clutch-start vehicle-start, cold", lat["cold"], None))
                rows.append(("clutch-start vehicle-start, cached", lat["cached"], lat["cold"] / lat["cached"]))

    print(f"\nRun pipeline latency (median of {repeats}; ratio = cold / cached)")
    print(f"{'case':44s} {'median':>10s} {'ratio':>7s}")
    for name, value, ratio in rows:
        print(f"{name:44s} {value * 1e3:8.1f} ms {'' if ratio is None else f'{ratio:6.1f}x':>7s}")

    print(f"\nThroughput: n distinct runs submitted at once (?wait=0), until all are done ({os.cpu_count()} CPUs)")
    print(f"{'model CPU/run':>14s} {'n':>4s} {'workers':>8s} {'runs/s':>8s} {'submit/run':>11s} {'vs 1 worker':>12s}")
    for work_s, n in ((0.0, 60), (0.1, 30)):
        base = None
        for workers in (1, 2):
            rate, submit = throughput(workers, n, work_s)
            base = base or rate
            print(f"{work_s * 1e3:11.0f} ms {n:4d} {workers:8d} {rate:8.1f} {submit * 1e3:8.1f} ms {rate / base:11.2f}x")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 21)
