"""What the request-head limit costs: `vdlab serve` runs uvicorn with http="h11" and
h11_max_incomplete_event_size (httptools, uvicorn's default when installed, has no limit on the
request head: a 10 MB header was read and answered 200).

Both servers run at once; requests alternate between them (one keep-alive connection each), so a
change of the machine's load hits both alike. Prints the median latency of GET /api/v1/health per
implementation, the ratio h11 / httptools (the baseline), and the load.

Run: .venv/bin/python benchmarks/bench_http.py [--requests 2000]
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx2 as httpx  # the test extra (Starlette's TestClient uses it too); plain httpx is not installed

ROOT = Path(__file__).resolve().parents[1]
SERVER = r'''
import sys, uvicorn
from backend.app import create_app
from backend.config import Settings
app = create_app(Settings(database_url="sqlite:///" + sys.argv[3], workers=1, secret_key="bench"))
extra = {"h11_max_incomplete_event_size": 65536} if sys.argv[2] == "h11" else {}
uvicorn.run(app, host="127.0.0.1", port=int(sys.argv[1]), http=sys.argv[2], log_level="warning", **extra)
'''
IMPLS = ("httptools", "h11")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--requests", type=int, default=2000, help="requests per implementation")
    args = ap.parse_args()
    tmp = tempfile.mkdtemp()
    ports = {impl: free_port() for impl in IMPLS}
    procs = [subprocess.Popen([sys.executable, "-c", SERVER, str(ports[i]), i, f"{tmp}/{i}.db"], cwd=str(ROOT))
             for i in IMPLS]
    try:
        clients = {i: httpx.Client(base_url=f"http://127.0.0.1:{ports[i]}") for i in IMPLS}
        for i, c in clients.items():
            for _ in range(300):
                try:
                    if c.get("/api/v1/health").status_code == 200:
                        break
                except httpx.HTTPError:
                    time.sleep(0.2)
            for _ in range(100):  # warm-up
                c.get("/api/v1/health")
        times: dict[str, list[float]] = {i: [] for i in IMPLS}
        for _ in range(args.requests):
            for i, c in clients.items():
                t0 = time.perf_counter()
                assert c.get("/api/v1/health").status_code == 200
                times[i].append(time.perf_counter() - t0)
        for c in clients.values():
            c.close()
    finally:
        for p in procs:
            p.terminate()
            p.wait()
    med = {i: statistics.median(t) * 1e3 for i, t in times.items()}
    print(f"GET /api/v1/health, {args.requests} requests each, alternating; cores {os.cpu_count()}, "
          f"load {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for i in IMPLS:
        print(f"  {i:9s} median {med[i]:.3f} ms")
    print(f"  ratio h11 / httptools: {med['h11'] / med['httptools']:.2f}")


if __name__ == "__main__":
    main()
