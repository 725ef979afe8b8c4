"""Queue mode against the embedded pool, the issue 24 table: throughput, latency, server CPU and Redis per run.

Run: .venv/bin/python benchmarks/bench_queue.py [--runs 200] [--clients 16] [--sequential 50] [--rounds 2]
                                                [--other-runs 90]

Three modes, alternated ``--rounds`` times in one run (the machine is shared: compare the ratios of one
run, and read the load printed with each round):

- queue: PostgreSQL + redis-server + 2 x ``vdlab serve`` + 2 x ``vdlab worker -n 1`` (clients spread
  over both web processes);
- embedded, SQLite: one ``vdlab serve --workers 2`` without a queue;
- embedded, PostgreSQL: the same on the same PostgreSQL cluster (a database of its own).

Per mode: the rigid clutch run (clutch-start vehicle-start, 3 s simulated; every run distinct, so
none is served from the cache): ``--runs`` runs from ``--clients`` clients back to back
(``POST /runs?wait=30`` each): runs per second, latency p50 / p95; ``--sequential`` runs one at a
time: latency p50; the CPU every server process spent per run during the clients' runs (web
processes, workers with their simulation processes, PostgreSQL with its backends, redis-server:
user + system time, reaped children included); Redis commands per run (INFO commandstats) and
Redis round trips per run (INFO stats ``total_reads_processed``: one read event per request or
pipeline a client sends). Then a handling step steer (``--other-runs``) and the AWD urban cycle (a
third as many) from 4 clients: runs per second and CPU per run.

Targets (issue 24): queue CPU per clutch run <= 1.5 x embedded (PostgreSQL), runs per second per
simulation process >= 0.7 x embedded, one-client p50 <= 20 ms, <= ~10 Redis round trips per run.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.bench_runs import pct, seed_user  # noqa: E402
from benchmarks.bench_runs import tree_cpu_s  # noqa: E402
from benchmarks.load_class import RawHTTP, Server  # noqa: E402

READY = b"listening on queue"
PROCESSES = 2  # simulation processes in every mode: 2 workers of 1, or one pool of 2


def cpu_s(pid: int) -> float:
    """CPU seconds of ``pid`` and its live descendants, with the children each of them reaped
    (PostgreSQL backends and replaced pool processes that ended during the measurement count)."""
    return tree_cpu_s(pid, with_reaped=True)


class Worker:
    """``vdlab worker -n 1`` in a subprocess; ready once its log says it listens."""

    def __init__(self, database_url: str, queue_url: str, log_path: Path):
        self.args = [sys.executable, "-m", "backend.cli", "worker", "--database-url", database_url,
                     "--queue-url", queue_url, "-n", "1"]
        self.log_path = log_path
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> "Worker":
        self.log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(self.args, cwd=ROOT, env={**os.environ, "VDLAB_SECRET_KEY": "load-test"},
                                     stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 180
        while READY not in self.log_path.read_bytes():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"vdlab worker did not start: {self.log_path.read_text()[-2000:]}")
            time.sleep(0.1)
        return self

    def __exit__(self, *exc) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()  # warm shutdown
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self.log.close()


class Kind:
    """One kind of run, made distinct by a tiny change of one value (never served from the cache)."""

    def __init__(self, name: str, lab: str, experiment: str, section: str, field: str, base: float,
                 share: float = 1.0):
        self.name, self.lab, self.experiment, self.section, self.field, self.base = (
            name, lab, experiment, section, field, base)
        self.share = share  # of --other-runs (an AWD cycle costs ~1 s of CPU: fewer of them)

    def body(self, k: int) -> bytes:
        return json.dumps({"lab": self.lab, "experiment": self.experiment,
                           self.section: {self.field: self.base + 1e-9 * k}}).encode()


CLUTCH = Kind("clutch vehicle-start", "clutch-start", "vehicle-start", "inputs", "duration", 3.0)
OTHERS = [Kind("AWD urban cycle", "awd-coupling", "urban-cycle", "parameters", "mass", 1600.0, share=1 / 3),
          Kind("handling step steer", "handling-linear", "step-steer", "inputs", "speed", 30.0)]


async def one_run(conn: RawHTTP, headers: dict[str, str], kind: Kind, k: int) -> float:
    t0 = time.perf_counter()
    status, _, data = await conn.request("POST", "/api/v1/runs?wait=30", headers, kind.body(k))
    dt = time.perf_counter() - t0
    run = json.loads(data)
    if status != 201 or run.get("status") != "done" or run.get("cached"):
        raise RuntimeError(f"{kind.name} run {k}: {status} {data[:300]!r}")
    return dt


async def clients_run(urls: list[str], token: str, kind: Kind, runs: int, clients: int, first: int):
    headers = {"Authorization": f"Bearer {token}"}
    counter = iter(range(first, first + runs))
    latencies: list[float] = []

    async def loop(i: int) -> None:
        host, port = urls[i % len(urls)].removeprefix("http://").split(":")
        conn = RawHTTP(host, int(port))
        try:
            for k in counter:
                latencies.append(await one_run(conn, headers, kind, k))
        finally:
            await conn.close()

    t0 = time.perf_counter()
    await asyncio.gather(*[loop(i) for i in range(clients)])
    return runs / (time.perf_counter() - t0), latencies


class Meter:
    """CPU of named process trees, and Redis's commands and read events, between start() and stop()."""

    def __init__(self, trees: dict[str, list[int]], redis_client=None):
        self.trees, self.redis = trees, redis_client

    def _read(self) -> dict[str, float]:
        out = {name: sum(cpu_s(p) for p in pids) for name, pids in self.trees.items()}
        if self.redis is not None:
            out["commands"] = sum(v["calls"] for v in self.redis.info("commandstats").values())
            out["reads"] = self.redis.info("stats")["total_reads_processed"]
        return out

    def start(self) -> None:
        self.t0 = self._read()

    def stop(self, runs: int) -> dict[str, float]:
        t1 = self._read()
        out = {f"{k}_ms" if k not in ("commands", "reads") else k: (t1[k] - self.t0[k]) / runs * (
            1e3 if k not in ("commands", "reads") else 1) for k in t1}
        if self.redis is not None:  # our own two INFO calls per reading
            out["commands"] -= 2 / runs
            out["reads"] -= 2 / runs
        out["cpu_ms"] = sum(v for k, v in out.items() if k.endswith("_ms"))
        return out


def measure(urls: list[str], token: str, meter: Meter, args, first: int) -> dict[str, float]:
    async def scenario() -> dict[str, float]:
        headers = {"Authorization": f"Bearer {token}"}
        host, port = urls[0].removeprefix("http://").split(":")
        conn = RawHTTP(host, int(port))
        try:
            # warm: the processes, the connections, the database's caches (a server in use has run many
            # runs; with 6 the first sequential runs still paid for the warm-up)
            for k in range(20):
                await one_run(conn, headers, CLUTCH, first + k)
            single = [await one_run(conn, headers, CLUTCH, first + 20 + k) for k in range(args.sequential)]
        finally:
            await conn.close()
        meter.start()
        rate, lat = await clients_run(urls, token, CLUTCH, args.runs, args.clients, first + 1000)
        out = {"rate": rate, "p50": pct(lat, 0.5) * 1e3, "p95": pct(lat, 0.95) * 1e3,
               "single": statistics.median(single) * 1e3, **meter.stop(args.runs)}
        for n, kind in enumerate(OTHERS):
            await clients_run(urls, token, kind, 2, 2, first + 50_000 * (n + 1))  # warm
            runs = max(4, round(args.other_runs * kind.share))
            meter.start()
            rate, _ = await clients_run(urls, token, kind, runs, 4, first + 50_000 * (n + 1) + 100)
            other = meter.stop(runs)
            out[f"{kind.name}:rate"], out[f"{kind.name}:cpu_ms"] = rate, other["cpu_ms"]
        return out

    return asyncio.run(scenario())


def postmaster_pid(pg) -> int:
    return int((pg.root / "data" / "postmaster.pid").read_text().split()[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--clients", type=int, default=16)
    ap.add_argument("--sequential", type=int, default=50)
    # enough that the CPU per run is not the clock-tick quantisation of ~8 processes (10 ms each)
    ap.add_argument("--other-runs", type=int, default=90)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()

    import redis

    from tests.servers import postgres_missing, redis_missing, start_postgres, start_redis

    missing = redis_missing() or postgres_missing()
    if missing:
        sys.exit(f"bench_queue needs redis-server and PostgreSQL: {missing}")
    modes = ["queue", "embedded, SQLite", "embedded, PostgreSQL"]
    results: dict[str, list[dict[str, float]]] = {m: [] for m in modes}
    loads: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        pg = start_postgres(tmp)
        rq = start_redis(tmp)
        try:
            pg_pid = postmaster_pid(pg)
            urls = {"queue": pg.create_database(), "embedded, PostgreSQL": pg.create_database(),
                    "embedded, SQLite": f"sqlite:///{Path(tmp) / 'bench.db'}"}
            tokens = {m: seed_user(u) for m, u in urls.items()}
            client = redis.Redis.from_url(rq.url)
            for r in range(args.rounds):
                for n, mode in enumerate(modes):
                    first = 10_000_000 * (1 + r * len(modes) + n)
                    loads.append(f"round {r + 1} {mode}: uptime load {os.getloadavg()[0]:.2f}")
                    db = urls[mode]
                    if mode == "queue":
                        env = {"VDLAB_QUEUE_URL": rq.url}
                        with Worker(db, rq.url, Path(tmp) / f"w1-{r}.log") as w1, \
                                Worker(db, rq.url, Path(tmp) / f"w2-{r}.log") as w2, \
                                Server(db, env=env) as a, Server(db, env=env) as b:
                            meter = Meter({"web": [a.proc.pid, b.proc.pid], "workers": [w1.proc.pid, w2.proc.pid],
                                           "postgresql": [pg_pid], "redis": [rq.process.pid]}, client)
                            results[mode].append(measure([a.url, b.url], tokens[mode], meter, args, first))
                    else:
                        with Server(db, workers=PROCESSES) as s:
                            trees = {"web": [s.proc.pid]}
                            if db.startswith("postgresql"):
                                trees["postgresql"] = [pg_pid]
                            results[mode].append(measure([s.url], tokens[mode], Meter(trees), args, first))
                    print(f"{loads[-1]}: {json.dumps({k: round(v, 2) for k, v in results[mode][-1].items()})}",
                          flush=True)
        finally:
            rq.stop()
            from backend.db.session import dispose_engines

            dispose_engines()
            pg.stop()
    print_table(results, modes, args, loads)


def print_table(results, modes, args, loads) -> None:
    def med(mode: str, key: str) -> float | None:
        values = [x[key] for x in results[mode] if key in x]
        return statistics.median(values) if values else None

    def cell(v: float | None, fmt: str = "{:.1f}") -> str:
        return "-" if v is None else fmt.format(v)

    print(f"\nQueue mode vs the embedded pool: medians of {args.rounds} alternating rounds; {os.cpu_count()} CPUs; "
          f"{PROCESSES} simulation processes in each mode; clutch: {args.runs} runs from {args.clients} clients, "
          f"{args.sequential} one at a time")
    for line in loads:
        print(f"  {line}")
    print(f"{'':44s}" + "".join(f"{m:>22s}" for m in modes) + f"{'queue / emb. PG':>17s}")
    rows = [("clutch: throughput [runs/s]", "rate"), ("clutch: latency p50 [ms]", "p50"),
            ("clutch: latency p95 [ms]", "p95"), ("clutch: latency p50, one client [ms]", "single"),
            ("clutch: server CPU per run [ms]", "cpu_ms"), ("  web processes", "web_ms"),
            ("  workers (+ simulation processes)", "workers_ms"), ("  PostgreSQL", "postgresql_ms"),
            ("  redis-server", "redis_ms"), ("clutch: Redis commands per run", "commands"),
            ("clutch: Redis round trips per run", "reads")]
    rows += [(f"{k.name}: {what}", f"{k.name}:{key}") for k in OTHERS
             for what, key in (("throughput [runs/s]", "rate"), ("server CPU per run [ms]", "cpu_ms"))]
    for label, key in rows:
        values = [med(m, key) for m in modes]
        q, e = values[0], values[2]
        ratio = f"{q / e:17.2f}" if q is not None and e else f"{'':17s}"
        print(f"{label:44s}" + "".join(f"{cell(v):>22s}" for v in values) + ratio)


if __name__ == "__main__":
    main()
