"""A class working while a few clients are slow or greedy (issue 20), against a real ``vdlab serve``.

Run: .venv/bin/python benchmarks/bench_attacks.py [--students 20] [--seconds 8]

One server, one run: first the class alone (the baseline), then the class beside each attack in
turn. The class: every student in a loop of ``GET /auth/me`` and ``GET /assignments/{id}/me`` (their
parameter set exists), one request at a time, each on its own connection. The attacks:

- ``slow-bodies``: 16 connections send ``POST /auth/token`` with ``Content-Length: 1000`` and then
  one byte a second (each ends at the body timeout, 408, or after the phase);
- ``slow-heads``: 16 connections send a request head one byte a second;
- ``greedy-runs``: one student posts 100 runs (clutch vehicle starts with different ramp times,
  ``?wait=60``); a classmate's one run is timed (queued -> done) beside the class's latency;
- ``first-draws``: one student without a parameter set sends 16 ``POST /runs`` of a truck-braking
  assignment at once, another 12 first opens ``GET /assignments/{id}/me`` at once; a third student's
  first open is timed, beside a fourth's first open alone just before;
- ``unknown-signals``: ``GET /runs/{id}/data?signals=`` with 3,000 unknown names, in a loop.

It prints, per phase, the class's request count, status codes, p50 / p95 / max latency, the p95's
ratio to the baseline, and the phase's own figure. Bounded: a few hundred connections at most, each
with a client timeout. tests/api/test_slow_clients.py uses :func:`trickle_bodies` and
:func:`class_works` from here.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import json
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.load_class import RawHTTP, Server, seed  # noqa: E402

CLIENT_TIMEOUT_S = 30.0


@dataclass
class Latencies:
    codes: collections.Counter = field(default_factory=collections.Counter)
    seconds: list[float] = field(default_factory=list)

    def add(self, status: int | None, seconds: float) -> None:
        self.codes[status] += 1
        self.seconds.append(seconds)

    def q(self, p: float) -> float:
        s = sorted(self.seconds)
        return s[min(len(s) - 1, int(p * len(s)))] if s else float("nan")


@dataclass
class Classroom:
    url: str
    tokens: list[str]  # the students who work (their parameter sets exist)
    assignment_id: int  # their clutch-start assignment
    spare_tokens: list[str]  # students of the course without any parameter set yet
    truck_assignment_id: int
    run_id: int  # a finished run of tokens[0], for the data attack


def _host_port(url: str) -> tuple[str, int]:
    host, port = url.removeprefix("http://").split(":")
    return host, int(port)


async def request(url: str, method: str, path: str, token: str | None = None, body: dict | None = None,
                  timeout: float = CLIENT_TIMEOUT_S) -> tuple[int | None, dict, bytes, float]:
    """One request on its own connection: (status or None, headers, body, seconds)."""
    conn = RawHTTP(*_host_port(url))
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    t0 = time.perf_counter()
    try:
        async with asyncio.timeout(timeout):
            status, got, data = await conn.request(method, path, headers,
                                                   json.dumps(body).encode() if body is not None else b"")
        return status, got, data, time.perf_counter() - t0
    except (TimeoutError, OSError, ConnectionError, asyncio.IncompleteReadError, ValueError):
        return None, {}, b"", time.perf_counter() - t0
    finally:
        await conn.close()


async def class_works(room: Classroom, seconds: float) -> Latencies:
    """Every student in a loop of GET /auth/me and GET /assignments/{id}/me for ``seconds``."""
    out = Latencies()
    end = time.monotonic() + seconds

    async def student(token: str) -> None:
        paths = ["/api/v1/auth/me", f"/api/v1/assignments/{room.assignment_id}/me"]
        k = 0
        while time.monotonic() < end:
            status, _, _, s = await request(room.url, "GET", paths[k % 2], token)
            out.add(status, s)
            k += 1
            await asyncio.sleep(0.05)  # a person clicking, not a loop

    await asyncio.gather(*(student(t) for t in room.tokens))
    return out


async def trickle_bodies(url: str, n: int, seconds: float) -> collections.Counter:
    """``n`` connections that send a 1000-byte body one byte a second; the status each ends with
    (None: still sending when ``seconds`` ran out)."""
    host, port = _host_port(url)

    async def one() -> int | None:
        reader, writer = await asyncio.open_connection(host, port)
        try:
            writer.write(f"POST /api/v1/auth/token HTTP/1.1\r\nHost: {host}\r\nContent-Type: "
                         f"application/x-www-form-urlencoded\r\nContent-Length: 1000\r\n\r\n".encode())
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                writer.write(b"a")
                try:
                    line = await asyncio.wait_for(reader.readline(), 1.0)
                except asyncio.TimeoutError:
                    continue
                return int(line.split()[1]) if line else None
            return None
        except (OSError, ConnectionError):
            return None
        finally:
            writer.close()

    return collections.Counter(await asyncio.gather(*(one() for _ in range(n))))


async def trickle_heads(url: str, n: int, seconds: float) -> collections.Counter:
    """``n`` connections that send a request head one byte a second; how each ended ("closed" by the
    server, a status, or None: still sending)."""
    host, port = _host_port(url)
    head = f"GET /api/v1/auth/me HTTP/1.1\r\nHost: {host}\r\nX-Pad: {'p' * 200}\r\n\r\n".encode()

    async def one() -> int | str | None:
        reader, writer = await asyncio.open_connection(host, port)
        try:
            end = time.monotonic() + seconds
            for k in range(len(head)):
                if time.monotonic() >= end:
                    return None
                writer.write(head[k:k + 1])
                try:
                    line = await asyncio.wait_for(reader.readline(), 1.0)
                except asyncio.TimeoutError:
                    continue
                return int(line.split()[1]) if line else "closed"
            return None
        except (OSError, ConnectionError):
            return "closed"
        finally:
            writer.close()

    return collections.Counter(await asyncio.gather(*(one() for _ in range(n))))


async def greedy_runs(room: Classroom, runs: int = 100) -> str:
    """One student posts ``runs`` runs; a classmate's single run is timed while they queue."""
    greedy, classmate = room.tokens[-1], room.tokens[-2]

    async def one(k: int) -> int | None:
        body = {"lab": "clutch-start", "experiment": "vehicle-start",
                "inputs": {"clutch_ramp_time": round(0.5 + 0.01 * k, 3), "duration": 3.0}}
        return (await request(room.url, "POST", "/api/v1/runs?wait=60", greedy, body, timeout=70))[0]

    flood = [asyncio.create_task(one(k)) for k in range(runs)]
    await asyncio.sleep(2.0)  # all of them queued
    body = {"lab": "clutch-start", "experiment": "vehicle-start", "inputs": {"clutch_ramp_time": 0.123}}
    status, _, data, s = await request(room.url, "POST", "/api/v1/runs?wait=60", classmate, body, timeout=70)
    done = json.loads(data).get("status") if status in (201, 202) else status
    finished = sum(t.done() for t in flood)
    for t in flood:  # the rest end with the server (the last phase)
        t.cancel()
    await asyncio.gather(*flood, return_exceptions=True)
    return f"classmate's run {done} in {s:.2f} s, while {runs - finished} of the {runs} were still waiting"


async def first_draws(room: Classroom) -> str:
    """16 POST /runs of a student without a set, 12 first opens of another; a third's first open timed."""
    a, b, c, alone = room.spare_tokens[:4]
    run = {"lab": "truck-braking", "experiment": "axle-scales", "assignment": room.truck_assignment_id,
           "inputs": {"acceleration": 0.0}}
    me = f"/api/v1/assignments/{room.truck_assignment_id}/me"
    _, _, _, alone_s = await request(room.url, "GET", me, alone, timeout=120)
    burst = [asyncio.create_task(request(room.url, "POST", "/api/v1/runs", a, run)) for _ in range(16)]
    burst += [asyncio.create_task(request(room.url, "GET", me, b)) for _ in range(12)]
    await asyncio.sleep(0.2)
    status, _, _, s = await request(room.url, "GET", me, c)
    got = await asyncio.gather(*burst)
    return (f"classmate's first open {status} in {s:.2f} s (alone {alone_s:.2f} s); burst "
            f"{dict(collections.Counter(g[0] for g in got))}, slowest {max(g[3] for g in got):.2f} s")


async def unknown_signals(room: Classroom, seconds: float) -> str:
    names = ",".join(f"nosuch{k}" for k in range(3000))  # ~30 KB: within the request-line limit (64 KB)
    path = f"/api/v1/runs/{room.run_id}/data?signals={names}"
    end, sizes, codes = time.monotonic() + seconds, [], collections.Counter()
    while time.monotonic() < end:
        status, _, data, _ = await request(room.url, "GET", path, room.tokens[0])
        codes[status] += 1
        sizes.append(len(data))
    return f"{dict(codes)}, answer {max(sizes, default=0)} bytes"


def seed_classroom(database_url: str, students: int, spare: int = 4) -> tuple[list[str], int, list[str], int, int]:
    """The load class (clutch-start, sets drawn) plus ``spare`` students without sets and a truck-braking
    assignment of the same course."""
    from backend.db.session import init_database
    from backend.db.tables import Assignment, Membership, User
    from backend.security import issue_token

    s = seed(database_url, students, max_attempts=1000)
    sessionmaker = init_database(database_url)
    with sessionmaker() as db:
        course_id = db.get(Assignment, s.assignment_id).course_id
        truck = Assignment(course_id=course_id, lab_id="truck-braking", title="truck", max_attempts=None)
        db.add(truck)
        tokens = []
        for k in range(spare):
            u = User(username=f"spare{k}", name=f"Spare {k}", email="", role="student", password_hash="!")
            db.add(u)
            db.flush()
            db.add(Membership(course_id=course_id, user_id=u.id, role="student"))
            tokens.append(issue_token(db, u, "bearer", 4.0)[0])
        db.commit()
        return s.tokens, s.assignment_id, tokens, truck.id, s.run_ids[0]


def finished_run(url: str, token: str) -> int:
    """A finished clutch-start run of this student (for the data attack)."""
    body = {"lab": "clutch-start", "experiment": "vehicle-start", "inputs": {}}
    status, _, data, _ = asyncio.run(request(url, "POST", "/api/v1/runs?wait=60", token, body, timeout=70))
    return json.loads(data)["id"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--students", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=8.0, help="length of each phase")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{Path(tmp) / 'attacks.db'}"
        tokens, aid, spare, truck, _ = seed_classroom(url, args.students + 2)
        env = {"VDLAB_REQUEST_BODY_TIMEOUT_S": "5", "VDLAB_HTTP_HEADER_TIMEOUT_S": "5",
               "VDLAB_MAX_QUEUED_RUNS_PER_USER": "200"}
        with Server(url, env=env, workers=2) as server:
            room = Classroom(server.url, tokens[:args.students], aid, spare, truck, 0)
            room.run_id = finished_run(server.url, tokens[0])
            room.tokens = tokens  # the last two are the greedy student and the classmate
            working = Classroom(server.url, tokens[:args.students], aid, spare, truck, room.run_id)

            async def phase(attack):
                work = asyncio.create_task(class_works(working, args.seconds))
                note = await attack if attack is not None else ""
                return await work, note

            phases = [("no attacker", None),
                      ("slow-bodies", lambda: trickle_bodies(server.url, 16, args.seconds)),
                      ("slow-heads", lambda: trickle_heads(server.url, 16, args.seconds)),
                      ("unknown-signals", lambda: unknown_signals(working, args.seconds)),
                      ("first-draws", lambda: first_draws(room)),
                      ("greedy-runs", lambda: greedy_runs(room))]  # last: its leftover runs end with the server
            rows = []
            for name, attack in phases:
                lat, note = asyncio.run(phase(attack() if attack else None))
                rows.append((name, lat, note))
    base = rows[0][1].q(0.95)
    print(f"\n{args.students} students, {args.seconds:g} s per phase; {os.cpu_count()} CPUs, "
          f"load {os.getloadavg()[0]:.2f}")
    print(f"{'phase':16s} {'requests':>8s}  {'codes':24s} {'p50':>7s} {'p95':>7s} {'max':>7s} {'p95/base':>8s}  attack")
    for name, lat, note in rows:
        codes = ", ".join(f"{c}: {n}" for c, n in sorted(lat.codes.items(), key=str))
        print(f"{name:16s} {len(lat.seconds):8d}  {codes:24s} {lat.q(0.5):6.3f}s {lat.q(0.95):6.3f}s "
              f"{lat.q(1.0):6.3f}s {lat.q(0.95) / base:8.2f}  {note if not isinstance(note, collections.Counter) else dict(note)}")


if __name__ == "__main__":
    main()
