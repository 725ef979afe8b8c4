"""What each lab experiment costs a worker, and what a run and a submission write to the database.

Run: .venv/bin/python benchmarks/bench_experiments.py [--repeats 3] [--only LAB/EXPERIMENT ...]
                                                     [--db-runs 5] [--db-submissions 40] [--no-db | --db-only]

Part 1, per experiment (every experiment of ``labs.registry()`` with default parameters and inputs,
then the other runs the awd-coupling and clutch-start tasks ask for, ``TASK_RUNS``),
each in a fresh Python process of its own, so one experiment's imports, compiled kernels and memory
do not count for another:

- first run: CPU seconds (``time.process_time``) of the first run in that process, which includes
  loading the numba kernels from their disk cache (or compiling them, on a cold cache);
- run CPU: the median of ``--repeats`` runs after it (model only: ``lab.run``), and the worker's own
  work around it (``summarize`` + ``pack``, what a worker does before it stores the result);
- peak RSS: ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` after the imports and after the runs: the
  second is what one worker process needs at least; their difference is the run's own peak;
- result size: numbers in the result, packed bytes (the Run row's ``data``) and summary JSON bytes;
- and a split-mu-corner run in a forked child (as RQ's work horse per job), from a parent that never
  ran the AWD model and from one that did: what warming the kernels in the worker would save.

Part 2, the database, measured on a throw-away PostgreSQL cluster (tests/servers.py; skipped with a
reason when PostgreSQL is not installed): a real app (create_app + TestClient) stores
``--db-runs`` distinct runs of awd-coupling urban-cycle and of clutch-start vehicle-start, and
``--db-submissions`` graded submissions. Per run and per submission: the stored row (``pg_column_size``),
the growth of the tables with their indexes, the WAL bytes written (``pg_current_wal_lsn``
difference), and the INSERT/UPDATE/DELETE statements and commits the app sent (SQLAlchemy events).
Also the web process's CPU (``time.process_time`` of this process, which holds the app; the runs
execute in the embedded pool's worker processes) per ``POST /runs?wait=60``, per graded submission,
and per ``GET /runs/{id}/data?max_points=6000``, the request the lab page makes to draw a run (an
upper bound: the test client's own work counts too).
The cluster runs with fsync and full_page_writes off (a test cluster): the WAL figure leaves out the
full-page images a production server writes after each checkpoint, so it is a lower bound.

docs/deadline-cost.md extrapolates a deadline from these numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


# --------------------------------------------------------------------------------------------
# part 1: one experiment in this (fresh) process
# --------------------------------------------------------------------------------------------


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kilobytes


def distinct_parameters(lab, k: int) -> dict:
    """Default parameters with one float nudged by a relative 1e-9 * k: a distinct run (no cache hit)
    whose cost is the default run's."""
    values = lab.default_parameters()
    name = next(n for n, v in values.items() if isinstance(v, float) and v != 0.0)
    return {name: values[name] * (1 + 1e-9 * (k + 1))}


def measure_one(lab_id: str, experiment_id: str, repeats: int, inputs: dict | None = None) -> dict:
    import labs
    from backend.results import pack, summarize

    lab = labs.get_lab(lab_id)
    rss_imported = rss_mb()
    calls = iter(range(1_000_000))

    def once() -> tuple[float, float, object]:
        # Distinct parameters each time: labs keep recent results in process (awd-coupling reuses a
        # student's cycle for the task answers), and a repeat served from there would cost nothing.
        params = {**lab.default_parameters(), **distinct_parameters(lab, next(calls))}
        c0 = time.process_time()
        result = lab.run(experiment_id, params, inputs or {})
        c1 = time.process_time()
        summary, blob = summarize(result), pack(result)
        c2 = time.process_time()
        return c1 - c0, c2 - c1, (result, summary, blob)

    w0 = time.perf_counter()
    first_cpu, _, _ = once()
    first_wall = time.perf_counter() - w0
    model, store, walls = [], [], []
    for _ in range(repeats):
        w0 = time.perf_counter()
        m, s, out = once()
        walls.append(time.perf_counter() - w0)
        model.append(m)
        store.append(s)
    result, summary, blob = out
    return {"lab": lab_id, "experiment": experiment_id, "inputs": inputs or {}, "repeats": repeats,
            "first_cpu_s": first_cpu, "first_wall_s": first_wall,
            "model_cpu_s": statistics.median(model), "store_cpu_s": statistics.median(store),
            "wall_s": statistics.median(walls), "rss_imported_mb": rss_imported, "rss_peak_mb": rss_mb(),
            "points": result.n_points(), "data_bytes": len(blob),
            "summary_bytes": len(json.dumps(summary, separators=(",", ":")))}


# The runs the two deadline labs' tasks ask for, beyond the defaults (labs/awd_coupling.py and
# labs/clutch_start.py task texts; the assigned ramp time is the parameter's default, 0.5 s):
# docs/deadline-cost.md counts a student's runs from these.
TASK_RUNS = [
    ("awd-coupling", "urban-cycle", {"coupling_mode": "off"}),
    ("awd-coupling", "urban-cycle", {"coupling_mode": "locked"}),
    ("awd-coupling", "split-mu-corner", {"coupling_mode": "off"}),
    ("clutch-start", "vehicle-start", {"clutch_ramp_time": 0.5, "duration": 3.5}),
    ("clutch-start", "vehicle-start", {"flexible_shaft": True, "duration": 4.0}),
    ("clutch-start", "vehicle-start", {"flexible_shaft": True, "with_backlash": True, "clutch_ramp_time": 0.5,
                                       "duration": 3.5}),
    ("clutch-start", "sweep", {"variable": "clutch_ramp_time", "values": [0.2, 0.4, 0.6, 0.8, 1.0]}),
]


def experiments(only: list[str]) -> list[tuple[str, str, dict]]:
    import labs

    out = [(lab.id, e.id, {}) for lab in labs.registry().values() for e in lab.experiments]
    out += TASK_RUNS
    return [x for x in out if not only or f"{x[0]}/{x[1]}" in only]


def part1(repeats: int, only: list[str]) -> list[dict]:
    rows = []
    for lab_id, exp_id, inputs in experiments(only):
        proc = subprocess.run([sys.executable, __file__, "--one", lab_id, exp_id, "--repeats", str(repeats),
                               "--inputs", json.dumps(inputs)],
                              cwd=ROOT, capture_output=True, text=True, timeout=1800)
        if proc.returncode != 0:
            rows.append({"lab": lab_id, "experiment": exp_id, "inputs": inputs,
                         "error": proc.stderr.strip().splitlines()[-1]})
        else:
            rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        print(f"  measured {lab_id}/{exp_id}", file=sys.stderr, flush=True)
    return rows


def _short(inputs: dict) -> str:
    abbreviations = {"coupling_mode": "", "clutch_ramp_time": "ramp", "flexible_shaft": "flex",
                     "with_backlash": "lash", "duration": "T", "variable": "", "values": "n"}
    parts = []
    for k, v in inputs.items():
        v = len(v) if isinstance(v, list) else v
        name = abbreviations.get(k, k)
        parts.append(name if v is True else f"{name}={v}" if name else str(v))
    return ",".join(parts)


def print_part1(rows: list[dict], repeats: int) -> None:
    print(f"\nPer-run cost of each experiment (default inputs; fresh process each; median of {repeats} after a "
          f"first run)\nmachine: {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    head = (f"{'lab/experiment (inputs: default unless given)':50s} {'first CPU':>9s} {'run CPU':>9s} {'pack CPU':>8s} {'wall':>7s} "
            f"{'RSS imp.':>8s} {'RSS peak':>8s} {'numbers':>9s} {'data':>9s} {'summary':>8s}")
    print(head)
    for r in rows:
        name = f"{r['lab']}/{r['experiment']}" + (" " + _short(r["inputs"]) if r.get("inputs") else "")
        if "error" in r:
            print(f"{name:50s} failed: {r['error']}")
            continue
        print(f"{name:50s} {r['first_cpu_s']:8.3f}s {r['model_cpu_s']:8.3f}s {r['store_cpu_s']:7.3f}s "
              f"{r['wall_s']:6.3f}s {r['rss_imported_mb']:6.0f}MB {r['rss_peak_mb']:6.0f}MB {r['points']:9d} "
              f"{r['data_bytes'] / 1024:7.1f}kB {r['summary_bytes'] / 1024:6.1f}kB")


def fork_check(repeats: int = 3) -> dict:
    """CPU of one split-mu-corner run in a process forked from this one, as RQ forks a work horse per
    job: first from a parent that imported the labs but never ran the AWD model (each child loads
    the numba kernels itself), then from a parent that ran it once (the children inherit them)."""
    import labs

    lab = labs.get_lab("awd-coupling")

    def in_child(k: int) -> float:
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:
            params = {**lab.default_parameters(), **distinct_parameters(lab, k)}
            c0 = time.process_time()
            lab.run("split-mu-corner", params, {})
            os.write(write, repr(time.process_time() - c0).encode())
            os._exit(0)
        os.close(write)
        os.waitpid(pid, 0)
        with os.fdopen(read) as f:
            return float(f.read())

    labs.registry()
    cold = [in_child(k) for k in range(repeats)]
    lab.run("split-mu-corner", {**lab.default_parameters(), **distinct_parameters(lab, 999)}, {})
    warm = [in_child(100 + k) for k in range(repeats)]
    return {"cold_parent_s": statistics.median(cold), "warm_parent_s": statistics.median(warm)}


# --------------------------------------------------------------------------------------------
# part 2: what runs and submissions write to PostgreSQL
# --------------------------------------------------------------------------------------------

DB_EXPERIMENTS = [("awd-coupling", "urban-cycle"), ("awd-coupling", "split-mu-corner"), ("clutch-start", "vehicle-start")]
PLOT_POINTS = 6000  # frontend/js/views/lab.js: samples per dataset the lab page draws


class StatementCounter:
    """INSERT / UPDATE / DELETE statements and commits this process sends to the database.

    Counted at the client (SQLAlchemy engine events) rather than from pg_stat_database, whose counters
    other sessions flush only when they go idle, seconds later. The embedded executor stores a run's
    progress and outcome from the web process (its workers send them back), so every write of a run
    passes through this process's engines."""

    def __init__(self):
        from sqlalchemy import event
        from sqlalchemy.engine import Engine

        self.writes = self.commits = 0
        event.listen(Engine, "before_cursor_execute", self._statement)
        event.listen(Engine, "commit", self._commit)

    def _statement(self, _conn, _cursor, statement, _params, _context, executemany) -> None:
        if statement.lstrip()[:6].upper() in ("INSERT", "UPDATE", "DELETE"):
            self.writes += 1

    def _commit(self, _conn) -> None:
        self.commits += 1


def _pg_counters(conn, counter: StatementCounter, tables: list[str]) -> dict:
    lsn = conn.execute("SELECT pg_current_wal_lsn()").fetchone()[0]
    sizes = {t: conn.execute("SELECT pg_total_relation_size(%s)", (t,)).fetchone()[0] for t in tables}
    return {"lsn": lsn, "commits": counter.commits, "writes": counter.writes, **sizes}


def _wal_bytes(conn, a: str, b: str) -> int:
    return int(conn.execute("SELECT pg_wal_lsn_diff(%s, %s)", (b, a)).fetchone()[0])


def part2(n: int, n_submissions: int) -> dict:
    from tests import servers

    reason = servers.postgres_missing()
    if reason:
        return {"skipped": reason}
    import psycopg
    from fastapi.testclient import TestClient

    import labs
    from backend.app import create_app
    from backend.config import Settings
    from backend.db.session import dispose_engines
    from backend.db.tables import Assignment, Course, Membership, User
    from backend.security import issue_token

    server = servers.start_postgres(tempfile.mkdtemp(prefix="vdlab-bench-pg-"))
    try:
        url = server.create_database(name="bench")
        app = create_app(Settings(database_url=url, workers=1, secret_key="bench", run_wall_time_s=300.0))
        with app.state.sessionmaker() as db:
            t = User(username="t", name="T", email="", role="teacher", password_hash="!")
            s = User(username="s", name="S", email="", role="student", password_hash="!")
            db.add_all([t, s])
            db.flush()
            course = Course(code="B", title="bench", created_by=t.id)
            db.add(course)
            db.flush()
            db.add(Membership(course_id=course.id, user_id=s.id, role="student"))
            assignment = Assignment(course_id=course.id, lab_id="clutch-start", title="a", max_attempts=None)
            db.add(assignment)
            db.flush()
            token = issue_token(db, s, "bearer", 4.0)[0]
            db.commit()
            assignment_id = assignment.id
        headers = {"Authorization": f"Bearer {token}"}
        counter = StatementCounter()
        out: dict = {"postgres": server.port}
        pg = psycopg.connect(host="127.0.0.1", port=server.port, user=servers.PG_SUPERUSER, dbname="bench",
                             autocommit=True)
        with TestClient(app) as client, pg:
            for lab_id, exp_id in DB_EXPERIMENTS:
                lab = labs.get_lab(lab_id)
                body = {"lab": lab_id, "experiment": exp_id, "parameters": distinct_parameters(lab, 10_000)}
                r = client.post("/api/v1/runs?wait=60", json=body, headers=headers)  # warm the worker
                assert r.status_code == 201 and r.json()["status"] == "done", r.text
                before = _pg_counters(pg, counter, ["runs"])
                ids = []
                web_cpu = 0.0
                for k in range(n):
                    body["parameters"] = distinct_parameters(lab, k)
                    c0 = time.process_time()
                    r = client.post("/api/v1/runs?wait=60", json=body, headers=headers)
                    web_cpu += time.process_time() - c0  # this process: the app (and the test client), not the workers
                    assert r.status_code == 201 and r.json()["status"] == "done" and not r.json().get("cached"), r.text
                    ids.append(r.json()["id"])
                after = _pg_counters(pg, counter, ["runs"])
                row_bytes = [pg.execute("SELECT pg_column_size(r.*), octet_length(data) FROM runs r WHERE id = %s",
                                        (i,)).fetchone() for i in ids]
                view_cpu = []
                for i in ids:  # what the lab page fetches to draw a run (frontend/js/views/lab.js PLOT_POINTS)
                    c0 = time.process_time()
                    r = client.get(f"/api/v1/runs/{i}/data?max_points={PLOT_POINTS}", headers=headers)
                    view_cpu.append(time.process_time() - c0)
                    assert r.status_code == 200, r.text
                view_bytes = len(r.content)
                out[f"{lab_id}/{exp_id}"] = {
                    "runs": n, "row_bytes": statistics.median(b for b, _ in row_bytes),
                    "data_bytes": statistics.median(d for _, d in row_bytes),
                    "table_growth_bytes": (after["runs"] - before["runs"]) / n,
                    "wal_bytes": _wal_bytes(pg, before["lsn"], after["lsn"]) / n,
                    "commits": (after["commits"] - before["commits"]) / n,
                    "writes": (after["writes"] - before["writes"]) / n,
                    "web_cpu_s": web_cpu / n, "view_cpu_s": statistics.median(view_cpu), "view_bytes": view_bytes}
                # The same runs again: served from the cache (no worker); each answer is a new Run row
                # that points at its source's arrays (cached_from) instead of holding a copy
                again = _pg_counters(pg, counter, ["runs"])
                c0 = time.process_time()
                cached_ids = []
                for k in range(n):
                    body["parameters"] = distinct_parameters(lab, k)
                    r = client.post("/api/v1/runs?wait=60", json=body, headers=headers)
                    assert r.status_code == 201 and r.json().get("cached"), r.text
                    cached_ids.append(r.json()["id"])
                cached_cpu = (time.process_time() - c0) / n
                again_after = _pg_counters(pg, counter, ["runs"])
                cached_rows = [pg.execute("SELECT pg_column_size(r.*) FROM runs r WHERE id = %s", (i,)).fetchone()[0]
                               for i in cached_ids]
                out[f"{lab_id}/{exp_id} cached"] = {
                    "runs": n, "row_bytes": statistics.median(cached_rows),
                    "table_growth_bytes": (again_after["runs"] - again["runs"]) / n,
                    "wal_bytes": _wal_bytes(pg, again["lsn"], again_after["lsn"]) / n,
                    "commits": (again_after["commits"] - again["commits"]) / n,
                    "writes": (again_after["writes"] - again["writes"]) / n, "web_cpu_s": cached_cpu}
            answer = {"answers": {"vehicle_inertia": "1.5"}}
            r = client.post(f"/api/v1/assignments/{assignment_id}/submissions", json=answer, headers=headers)
            assert r.status_code == 201, r.text  # the first also draws the parameter set: not counted
            before = _pg_counters(pg, counter, ["submissions"])
            c0 = time.process_time()
            for _ in range(n_submissions):
                r = client.post(f"/api/v1/assignments/{assignment_id}/submissions", json=answer, headers=headers)
                assert r.status_code == 201, r.text
            sub_cpu = (time.process_time() - c0) / n_submissions
            after = _pg_counters(pg, counter, ["submissions"])
            sub_bytes = pg.execute("SELECT percentile_cont(0.5) WITHIN GROUP (ORDER BY pg_column_size(s.*)) "
                                   "FROM submissions s").fetchone()[0]
            out["submission"] = {
                "submissions": n_submissions, "row_bytes": float(sub_bytes),
                "table_growth_bytes": (after["submissions"] - before["submissions"]) / n_submissions,
                "wal_bytes": _wal_bytes(pg, before["lsn"], after["lsn"]) / n_submissions,
                "commits": (after["commits"] - before["commits"]) / n_submissions,
                "writes": (after["writes"] - before["writes"]) / n_submissions, "web_cpu_s": sub_cpu}
        dispose_engines(url)
        return out
    finally:
        server.stop()


def print_part2(out: dict) -> None:
    print("\nDatabase writes per run and per submission (PostgreSQL, real app; medians / means over the runs)")
    if "skipped" in out:
        print(f"  skipped: {out['skipped']}")
        return
    print(f"{'what':36s} {'row':>9s} {'data':>9s} {'table+idx':>10s} {'WAL':>9s} {'commits':>8s} {'writes':>7s} "
          f"{'web CPU':>8s} {'view CPU':>8s} {'view':>8s}")
    for name, r in out.items():
        if not isinstance(r, dict):
            continue
        data = f"{r['data_bytes'] / 1024:7.1f}kB" if "data_bytes" in r else f"{'-':>9s}"
        print(f"{name:36s} {r['row_bytes'] / 1024:7.1f}kB {data} {r['table_growth_bytes'] / 1024:8.1f}kB "
              f"{r['wal_bytes'] / 1024:7.1f}kB {r['commits']:8.1f} {r['writes']:7.1f} {r['web_cpu_s'] * 1e3:6.1f}ms "
              + (f"{r['view_cpu_s'] * 1e3:6.1f}ms {r['view_bytes'] / 1024:6.0f}kB" if "view_cpu_s" in r else ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="runs per experiment after the first")
    ap.add_argument("--only", nargs="*", default=[], metavar="LAB/EXPERIMENT")
    ap.add_argument("--db-runs", type=int, default=5, help="runs of each experiment stored in part 2")
    ap.add_argument("--db-submissions", type=int, default=40, help="submissions stored in part 2")
    ap.add_argument("--no-db", action="store_true", help="skip part 2")
    ap.add_argument("--db-only", action="store_true", help="skip part 1")
    ap.add_argument("--json", type=Path, help="also write every figure to this file")
    ap.add_argument("--one", nargs=2, metavar=("LAB", "EXPERIMENT"), help=argparse.SUPPRESS)
    ap.add_argument("--inputs", default="{}", help=argparse.SUPPRESS)
    ap.add_argument("--fork-check", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.fork_check:
        print(json.dumps(fork_check()))
        return
    if args.one:
        print(json.dumps(measure_one(args.one[0], args.one[1], args.repeats, json.loads(args.inputs))))
        return
    rows = [] if args.db_only else part1(args.repeats, args.only)
    fork = {}
    if rows:
        print_part1(rows, args.repeats)
        if not args.only or "awd-coupling/split-mu-corner" in args.only:
            fork = json.loads(subprocess.run([sys.executable, __file__, "--fork-check"], cwd=ROOT, capture_output=True,
                                             text=True, timeout=600, check=True).stdout.strip().splitlines()[-1])
            print(f"\nsplit-mu-corner in a forked child (an RQ work horse), CPU, median of 3: "
                  f"{fork['cold_parent_s']:.3f} s when the parent never ran the model, "
                  f"{fork['warm_parent_s']:.3f} s when it did")
    db = {} if args.no_db else part2(args.db_runs, args.db_submissions)
    if db:
        print_part2(db)
    if args.json:
        args.json.write_text(json.dumps({"experiments": rows, "fork": fork, "database": db}, indent=1))


if __name__ == "__main__":
    main()
