"""What a run costs the service around the model: against a real ``vdlab serve`` on loopback.

Run: .venv/bin/python benchmarks/bench_runs.py [--runs 400] [--clients 16] [--rate 25] [--workers 2]

The rigid clutch run (clutch-start vehicle-start, default inputs, 3 s simulated), every run
distinct so none is served from the cache (the duration differs by microseconds):

- model: the experiment alone in this process (``lab.run``), CPU time per run, median;
- saturation: ``--clients`` clients each sending ``POST /runs?wait=30`` back to back, ``--runs`` in
  all: runs per second, and the CPU the server's processes (web process, fork server, workers)
  spent per run; the service's share is that minus the model's own time;
- arrivals at ``--rate`` per second (open loop, 10 s): latency p50 / p95 of the answered run.

Every run must come back ``201 done`` (a run reported done is stored: the benchmark reads one
back by id). The client is a few-microsecond raw HTTP client, so it takes little of the two cores
it shares with the server. Prints one table with the machine's core count and load.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.load_class import RawHTTP, Server  # noqa: E402

LAB, EXPERIMENT = "clutch-start", "vehicle-start"


def model_cpu_ms(repeats: int = 30) -> float:
    import labs

    lab = labs.get_lab(LAB)
    p = lab.default_parameters()
    lab.run(EXPERIMENT, p, {"duration": 3.0})
    times = []
    for k in range(repeats):
        t0 = time.process_time()
        lab.run(EXPERIMENT, p, {"duration": 3.0 + 1e-6 * k})
        times.append(time.process_time() - t0)
    return statistics.median(times) * 1e3


def seed_user(database_url: str) -> str:
    from backend.db.session import init_database
    from backend.db.tables import User
    from backend.security import issue_token

    with init_database(database_url)() as db:
        user = User(username="bench", name="Bench", email="", role="student", password_hash="!")
        db.add(user)
        db.flush()
        token, _, _ = issue_token(db, user, "bearer", 4.0)
        db.commit()
    return token


def proc_cpu_s(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def tree_cpu_s(pid: int, with_reaped: bool = False) -> float:
    """CPU seconds (user + system) of ``pid`` and every live descendant (the workers); ``with_reaped``
    adds the children each of them reaped (processes that ended during the measurement)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            children.setdefault(int(stat[1]), []).append(int(entry))
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            f = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += sum(int(x) for x in f[11:15 if with_reaped else 13]) / os.sysconf("SC_CLK_TCK")
        todo += children.get(p, [])
    return total


class Client:
    def __init__(self, url: str, token: str):
        host, port = url.removeprefix("http://").split(":")
        self.conn = RawHTTP(host, int(port))
        self.headers = {"Authorization": f"Bearer {token}"}

    async def run(self, k: int) -> tuple[float, dict]:
        body = json.dumps({"lab": LAB, "experiment": EXPERIMENT, "inputs": {"duration": 3.0 + 1e-6 * k}}).encode()
        t0 = time.perf_counter()
        status, _, data = await self.conn.request("POST", "/api/v1/runs?wait=30", self.headers, body)
        dt = time.perf_counter() - t0
        run = json.loads(data)
        if status != 201 or run.get("status") != "done" or run.get("cached"):
            raise RuntimeError(f"run {k}: {status} {data[:300]!r}")
        return dt, run


async def saturation(url: str, token: str, runs: int, clients: int, first: int) -> tuple[float, list[float], int]:
    counter = iter(range(first, first + runs))
    latencies: list[float] = []
    last_id = 0

    async def loop() -> None:
        nonlocal last_id
        c = Client(url, token)
        try:
            for k in counter:
                dt, run = await c.run(k)
                latencies.append(dt)
                last_id = max(last_id, run["id"])
        finally:
            await c.conn.close()

    t0 = time.perf_counter()
    await asyncio.gather(*[loop() for _ in range(clients)])
    return runs / (time.perf_counter() - t0), latencies, last_id


async def arrivals(url: str, token: str, rate: float, seconds: float, first: int) -> list[float]:
    n = int(rate * seconds)
    latencies: list[float] = []

    async def one(k: int) -> None:
        c = Client(url, token)
        try:
            latencies.append((await c.run(first + k))[0])
        finally:
            await c.conn.close()

    t0 = time.perf_counter()
    tasks = []
    for k in range(n):
        await asyncio.sleep(max(0.0, t0 + k / rate - time.perf_counter()))
        tasks.append(asyncio.create_task(one(k)))
    await asyncio.gather(*tasks)
    return latencies


async def read_back(url: str, token: str, run_id: int) -> None:
    """Durability: a run answered done is in the database with its data."""
    host, port = url.removeprefix("http://").split(":")
    conn = RawHTTP(host, int(port))
    try:
        status, _, data = await conn.request("GET", f"/api/v1/runs/{run_id}/data", {"Authorization": f"Bearer {token}"})
        assert status == 200 and json.loads(data)["datasets"], (status, data[:200])
    finally:
        await conn.close()


def pct(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=400)
    ap.add_argument("--clients", type=int, default=16)
    ap.add_argument("--rate", type=float, default=25.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--log", type=Path, default=None, help="server log file")
    args = ap.parse_args()

    model_ms = model_cpu_ms()
    with tempfile.TemporaryDirectory() as tmp:
        url_db = f"sqlite:///{Path(tmp) / 'bench.db'}"
        token = seed_user(url_db)
        with Server(url_db, workers=args.workers, log_path=args.log) as server:
            async def scenario():
                await saturation(server.url, token, 4 * args.workers, args.workers, 100_000)  # warm the workers
                cpu0, web0 = tree_cpu_s(server.proc.pid), proc_cpu_s(server.proc.pid)
                rate, sat_lat, last_id = await saturation(server.url, token, args.runs, args.clients, 0)
                cpu_per_run = (tree_cpu_s(server.proc.pid) - cpu0) / args.runs * 1e3
                web_per_run = (proc_cpu_s(server.proc.pid) - web0) / args.runs * 1e3
                await read_back(server.url, token, last_id)
                arr = await arrivals(server.url, token, args.rate, 10.0, 200_000)
                return rate, sat_lat, cpu_per_run, web_per_run, arr

            load_before = os.getloadavg()[0]
            rate, sat_lat, cpu_per_run, web_per_run, arr = asyncio.run(scenario())

    service_ms = cpu_per_run - model_ms
    print(f"\nRun cost against vdlab serve ({LAB} {EXPERIMENT}, rigid, 3 s; never cached; {args.workers} workers)")
    print(f"machine: {os.cpu_count()} CPUs, load {load_before:.2f} before, {os.getloadavg()[0]:.2f} after")
    print(f"{'figure':52s} {'value':>12s}")
    rows = [
        ("model alone, CPU per run (median of 30)", f"{model_ms:9.2f} ms"),
        (f"saturation, {args.clients} clients x POST /runs?wait=30, {args.runs} runs", f"{rate:7.1f} runs/s"),
        ("  latency p50 / p95 at saturation", f"{pct(sat_lat, .5) * 1e3:.0f} / {pct(sat_lat, .95) * 1e3:.0f} ms"),
        ("  server CPU per run (web + workers)", f"{cpu_per_run:9.2f} ms"),
        ("    of which the web process (HTTP, validation, storage)", f"{web_per_run:9.2f} ms"),
        ("    of which the workers (model, result packing)", f"{cpu_per_run - web_per_run:9.2f} ms"),
        ("  service share (server CPU - model)", f"{service_ms:9.2f} ms"),
        ("  service / model", f"{service_ms / model_ms:9.2f} x"),
        # What the CPU per run allows on this machine when nothing else runs: every core busy with
        # runs, and the web process (one core: the GIL) not past its own limit. A bound, not a
        # measurement: on a shared machine the measured saturation above is lower.
        (f"  capacity bound on {os.cpu_count()} idle cores",
         f"{min(os.cpu_count() * 1e3 / cpu_per_run, 1e3 / web_per_run):7.1f} runs/s"),
        (f"arrivals at {args.rate:g} runs/s for 10 s: p50 / p95",
         f"{pct(arr, .5) * 1e3:.0f} / {pct(arr, .95) * 1e3:.0f} ms"),
    ]
    for name, value in rows:
        print(f"{name:52s} {value:>12s}")


if __name__ == "__main__":
    main()
