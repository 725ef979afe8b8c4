"""The run queue's cost: the RQ path (vdlab serve + vdlab worker + redis-server) against the embedded pool.

Run: .venv/bin/python benchmarks/bench_queue.py [--runs 200] [--clients 4] [--sequential 40] [--rounds 3]

The rigid clutch run (clutch-start vehicle-start, default inputs, 3 s simulated), every run distinct
so none is served from the cache, on one SQLite (or ``--database postgresql``) database, one simulation worker in each mode
(``--workers 1`` in the embedded pool, ``vdlab worker -n 1`` on the queue). Both modes are measured
in the same process, alternately, ``--rounds`` times; the table shows medians over the rounds:

- latency: ``--sequential`` runs one after another, ``POST /runs?wait=30`` each: median per run;
- saturation: ``--clients`` clients back to back, ``--runs`` in all: runs per second, and the CPU
  every process of the mode spent per run (web process and its pool; or web process, the worker
  with its forked work horses, and redis-server); the service's share is that minus the model's own
  CPU time (measured here, median of 30).

The redis-server is a throw-away one from tests/servers.py (Debian's redis-server package).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.bench_runs import Client, model_cpu_ms, read_back, saturation, seed_user, tree_cpu_s  # noqa: E402
from benchmarks.load_class import Server  # noqa: E402


class Worker:
    """``vdlab worker -n 1`` in a subprocess; ready once its log says it listens."""

    def __init__(self, database_url: str, queue_url: str, log_path: Path):
        self.args = [sys.executable, "-m", "backend.cli", "worker", "--database-url", database_url,
                     "--queue-url", queue_url]
        self.log_path = log_path
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> "Worker":
        self.log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(self.args, cwd=ROOT, env={**os.environ, "VDLAB_SECRET_KEY": "load-test"},
                                     stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 90
        while b"Listening on" not in self.log_path.read_bytes():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"vdlab worker did not start: {self.log_path.read_text()[-2000:]}")
            time.sleep(0.1)
        return self

    def __exit__(self, *exc) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()  # warm shutdown
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self.log.close()


async def sequential(url: str, token: str, n: int, first: int) -> list[float]:
    c = Client(url, token)
    try:
        return [(await c.run(first + k))[0] for k in range(n)]
    finally:
        await c.conn.close()


def measure(url: str, token: str, pids, args, first: int) -> dict[str, float]:
    async def scenario():
        await sequential(url, token, 4, first)  # warm: the pool / the worker, connections
        lat = await sequential(url, token, args.sequential, first + 10)
        cpu0 = sum(tree_cpu_s(p) for p in pids())
        rate, _latencies, last_id = await saturation(url, token, args.runs, args.clients, first + 1000)
        cpu = (sum(tree_cpu_s(p) for p in pids()) - cpu0) / args.runs * 1e3
        await read_back(url, token, last_id)
        return {"latency_ms": statistics.median(lat) * 1e3, "rate": rate, "cpu_ms": cpu}

    return asyncio.run(scenario())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--sequential", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--database", choices=["sqlite", "postgresql"], default="sqlite",
                    help="postgresql: a throw-away cluster from tests/servers.py (Debian's postgresql)")
    args = ap.parse_args()

    from tests.servers import redis_missing, start_redis

    if redis_missing():
        sys.exit(f"bench_queue needs redis-server: {redis_missing()}")
    model_ms = model_cpu_ms()
    results: dict[str, list[dict[str, float]]] = {"embedded": [], "queue": []}
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        pg = None
        if args.database == "postgresql":
            from tests.servers import start_postgres

            pg = start_postgres(tmp)
            db_url = pg.create_database()
        else:
            db_url = f"sqlite:///{Path(tmp) / 'bench.db'}"
        token = seed_user(db_url)
        redis = start_redis(tmp)
        try:
            for r in range(args.rounds):
                first = 1_000_000 * (2 * r + 1)
                with Server(db_url, workers=1) as server:
                    results["embedded"].append(measure(server.url, token, lambda: [server.proc.pid], args, first))
                env = {"VDLAB_QUEUE_URL": redis.url}
                with Worker(db_url, redis.url, Path(tmp) / f"worker{r}.log") as worker, \
                        Server(db_url, env=env, workers=1) as server:
                    pids = lambda: [server.proc.pid, worker.proc.pid, redis.process.pid]  # noqa: E731
                    results["queue"].append(measure(server.url, token, pids, args, first + 1_000_000))
        finally:
            redis.stop()
            if pg is not None:
                from backend.db.session import dispose_engines

                dispose_engines()
                pg.stop()

    def med(mode: str, key: str) -> float:
        return statistics.median(x[key] for x in results[mode])

    print(f"\nRun queue cost (clutch-start vehicle-start, rigid, 3 s; never cached; 1 simulation worker; "
          f"{args.database}; medians of {args.rounds} alternating rounds)")
    print(f"machine: {os.cpu_count()} CPUs, load {load_before:.2f} before, {os.getloadavg()[0]:.2f} after")
    print(f"model alone, CPU per run (median of 30): {model_ms:.2f} ms")
    print(f"{'figure':50s} {'embedded':>10s} {'RQ queue':>10s} {'ratio':>7s}")
    for label, key, unit in (("latency, one run at a time (median)", "latency_ms", "ms"),
                             (f"saturation, {args.clients} clients", "rate", "runs/s"),
                             ("CPU per run, every process of the mode", "cpu_ms", "ms")):
        e, q = med("embedded", key), med("queue", key)
        print(f"{label + ' [' + unit + ']':50s} {e:10.1f} {q:10.1f} {q / e:7.2f}")
    e, q = med("embedded", "cpu_ms") - model_ms, med("queue", "cpu_ms") - model_ms
    print(f"{'service share per run (CPU - model) [ms]':50s} {e:10.1f} {q:10.1f} {q / e:7.2f}")


if __name__ == "__main__":
    main()
