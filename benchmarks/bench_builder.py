"""Model builder timings (issue 23.6): a student's full start-up model beside the prepared lab's run.

Run: .venv/bin/python benchmarks/bench_builder.py [repeats]

The full start-up model (ramped clutch, elastic shaft, backlash on the coast flank; 3.5 s simulated) as
a model document (:func:`labs.clutch_start.reference_startup_document`):

- "model": validation of the document + its simulation (compile_document + Model.simulate), in this
  process -- bar <= 20 ms;
- "lab": the same model through the driveline-builder lab (input validation, simulation, datasets);
- "API": ``POST /runs?wait=30`` of the document through the ordinary run pipeline (in-process app on
  SQLite, one pool worker), every run distinct so none comes from the cache -- bar <= 50 ms;
- the prepared clutch-start ``vehicle-start`` run of the same configuration, model alone and lab, as
  the baseline of the ratios.

Medians over ``repeats``; "cpu ms" is this process's CPU time (steadier on a loaded machine; for the
API row it misses the worker's share). The load average is printed.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from labs.clutch_start import (  # noqa: E402
    ATOL,
    DT_OUT,
    LAB,
    RTOL,
    VehicleStartInputs,
    build_model,
    model_parameters,
    reference_startup_document,
)
from models.rotational.document import compile_document  # noqa: E402


def median_time(fn, repeats: int) -> tuple[float, float]:
    fn()  # warm up
    times, cpu = [], []
    for k in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn(k)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(times), statistics.median(cpu)


def main(repeats: int = 21) -> None:
    p = LAB.validate_parameters(LAB.default_parameters())
    values = model_parameters(p)
    doc = reference_startup_document(p)
    inputs = dict(flexible_shaft=True, with_backlash=True, lash_at_start="coast",
                  clutch_ramp_time=p.assigned_ramp_time, duration=max(3.0, p.assigned_ramp_time + 3.0))
    i = VehicleStartInputs(**inputs)

    def prepared_model(k=0):
        model, _ = build_model(p, i)
        model.simulate(i.duration, dt_out=DT_OUT, rtol=RTOL, atol=ATOL)

    def document_model(k=0):
        built = compile_document(doc, values)
        e = built.experiment
        built.model.simulate(e.stop_time, dt_out=e.interval, rtol=e.tolerance, atol=e.atol)

    import labs

    builder = labs.get_lab("driveline-builder")

    def builder_lab(k=0):
        builder.run("simulate", LAB.default_parameters(), {"model": doc})

    rows = [("prepared lab, model: clutch-start vehicle-start (baseline)", *median_time(prepared_model, repeats)),
            ("prepared lab: clutch-start vehicle-start run", *median_time(
                lambda k=0: LAB.run("vehicle-start", LAB.default_parameters(), inputs), repeats)),
            ("model: validate + simulate the document", *median_time(document_model, repeats)),
            ("lab: driveline-builder simulate", *median_time(builder_lab, repeats))]
    rows.append(("API: POST /runs?wait=30 driveline-builder", *api_time(doc, repeats)))
    base = rows[0][1]
    width = max(len(r[0]) for r in rows)
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"{'case':<{width}}  {'median ms':>10}  {'x baseline':>10}  {'cpu ms':>8}   (repeats={repeats}, "
          f"cores {os.cpu_count()}, load {load})")
    for name, med, cpu in rows:
        print(f"{name:<{width}}  {med * 1e3:10.2f}  {med / base:10.2f}  {cpu * 1e3:8.2f}")
    print("bars: model <= 20 ms, API <= 50 ms")


def api_time(doc: dict, repeats: int) -> tuple[float, float]:
    from fastapi.testclient import TestClient

    from backend.app import create_app
    from backend.config import Settings
    from backend.db.tables import User
    from backend.security import issue_token

    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(database_url=f"sqlite:///{Path(tmp) / 'bench.db'}", workers=1, secret_key="bench-secret")
        app = create_app(settings)
        with app.state.sessionmaker() as db:
            user = User(username="bench", name="Bench", email="", role="student", password_hash="!")
            db.add(user)
            db.commit()
            token = issue_token(db, user, "bearer", 1.0)[0]
            db.commit()
        with TestClient(app) as client:
            headers = {"Authorization": f"Bearer {token}"}

            def run(k=0):
                distinct = {**doc, "name": f"bench {k} {time.perf_counter_ns()}"}  # never a cache hit
                r = client.post("/api/v1/runs?wait=30", headers=headers,
                                json={"lab": "driveline-builder", "experiment": "simulate", "inputs": {"model": distinct}})
                assert r.status_code == 201 and r.json()["status"] == "done", r.text[:300]

            return median_time(run, repeats)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 21)
