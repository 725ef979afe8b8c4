"""A class at the deadline, against a real ``vdlab serve`` on loopback.

Run: .venv/bin/python benchmarks/load_class.py [--students 20] [--submissions 10] [--max-attempts 7]
                                               [--me 0] [--polls 0] [--timeout 120]

It seeds a temporary SQLite database (a course, N students with bearer tokens, a clutch-start
assignment with an attempt limit, one finished run per student for polling), starts
``vdlab serve`` on 127.0.0.1 in a subprocess, and releases every request at once from one asyncio
client: per student ``--submissions`` answer submissions, ``--me`` ``GET /auth/me`` and ``--polls``
``GET /runs/{id}``. It prints the status codes, requests without an answer within ``--timeout``,
latency percentiles, and checks the stored attempts against the answers the clients got:

- every student has exactly min(submissions, max attempts) attempts stored when no request was
  refused; otherwise exactly as many as 201s were answered (a 503 stores nothing);
- no attempt is stored for a request that got no 201 (a client that gave up, a 500, a 503).

Bounded: every request has a client timeout and the server is stopped at the end. The test suite
(tests/api/test_concurrency.py) uses :func:`run_class` from this module.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


ROOT = Path(__file__).resolve().parent.parent
LAB = "clutch-start"


@dataclass
class Seeded:
    database_url: str
    assignment_id: int
    max_attempts: int
    tokens: list[str]  # one per student
    user_ids: list[int]
    run_ids: list[int]  # one finished run per student, for polling


def create_class(db, lab_id: str, students: int, max_attempts: int | None, code: str):
    """A teacher, a course ``code``, an assignment of ``lab_id`` and ``students`` students with
    bearer tokens (flushed, not committed): ``(assignment, [(student, token), ...])``. Shared by the
    load scripts and the scale-out tests, which add what their scenario needs on top."""
    from backend.db.tables import Assignment, Course, Membership, User
    from backend.security import issue_token

    teacher = User(username="teacher", name="T", email="", role="teacher", password_hash="!")
    db.add(teacher)
    db.flush()
    course = Course(code=code, title=code.lower(), created_by=teacher.id)
    db.add(course)
    db.flush()
    db.add(Membership(course_id=course.id, user_id=teacher.id, role="teacher"))
    a = Assignment(course_id=course.id, lab_id=lab_id, title="deadline", max_attempts=max_attempts)
    db.add(a)
    db.flush()
    people = []
    for k in range(students):
        # "!" is no Argon2 hash: nobody can sign in with a password, the tokens are the way in
        u = User(username=f"s{k:04d}", name=f"S {k}", email="", role="student", password_hash="!")
        db.add(u)
        db.flush()
        db.add(Membership(course_id=course.id, user_id=u.id, role="student"))
        people.append((u, issue_token(db, u, "bearer", 4.0)[0]))
    return a, people


def seed(database_url: str, students: int, max_attempts: int) -> Seeded:
    """A course with ``students`` students, their tokens, an assignment and one finished run each."""
    from backend.db.session import init_database
    from backend.db.tables import ParameterSetRow, Run
    from labs import get_lab

    sessionmaker = init_database(database_url)
    with sessionmaker() as db:
        a, people = create_class(db, LAB, students, max_attempts, "LOAD")
        # At a deadline every student has opened the assignment before: their parameter sets exist.
        # One draw (with its reference answers, ~0.1 s of model time) serves every student here.
        lab = get_lab(LAB)
        values = lab.validate_parameters({}).model_dump(mode="json")
        answers = reference_answers_that_work(lab, values)
        tokens, ids, runs = [], [], []
        for k, (u, token) in enumerate(people):
            db.add(ParameterSetRow(assignment_id=a.id, student_id=u.id, roll=0, seed="load", source="manual",
                                   values=values, reference_answers=answers, model_version=lab.version))
            run = Run(user_id=u.id, lab_id=LAB, experiment_id="vehicle-start", parameters={}, inputs={},
                      status="done", progress=1.0, model_version="load", cache_key=f"load-{k}",
                      summary={"metrics": {}, "datasets": [], "matrices": [], "tables": [], "messages": []})
            db.add(run)
            db.flush()
            tokens.append(token)
            ids.append(u.id)
            runs.append(run.id)
        db.commit()
        return Seeded(database_url, a.id, max_attempts, tokens, ids, runs)


def reference_answers_that_work(lab, values: dict) -> dict:
    """Reference answers of the tasks whose reference the lab can compute for ``values`` (a load
    test needs stored answers to grade against, not all of them)."""
    p = lab.validate_parameters(values)
    answers = {}
    for task in lab.tasks:
        if task.kind != "numeric" or task.reference is None:
            continue
        try:
            answers[task.id] = float(task.reference(p))
        except Exception:  # noqa: BLE001 - a task the model cannot answer now is left out
            continue
    return answers


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``vdlab serve`` in a subprocess on 127.0.0.1; stopped (SIGINT, then kill) on exit."""

    def __init__(self, database_url: str, env: dict[str, str] | None = None, workers: int = 1,
                 log_path: Path | None = None):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.database_url, self.workers = database_url, workers
        self.env = {**os.environ, "VDLAB_SECRET_KEY": "load-test", **(env or {})}
        self.log_path = log_path
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> "Server":
        log = open(self.log_path, "wb") if self.log_path else subprocess.DEVNULL
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "backend.cli", "serve", "--host", "127.0.0.1", "--port", str(self.port),
             "--database", self.database_url, "--workers", str(self.workers)],
            cwd=ROOT, env=self.env, stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"vdlab serve exited with {self.proc.returncode}")
            try:
                with urllib.request.urlopen(self.url + "/api/v1/health", timeout=1) as r:
                    if r.status == 200:
                        return self
            except OSError:
                pass
            time.sleep(0.1)
        self.__exit__()
        raise RuntimeError("vdlab serve did not answer /health within 60 s")

    def __exit__(self, *exc: Any) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


class RawHTTP:
    """A minimal HTTP/1.1 client on asyncio streams: one keep-alive connection, one request at a time.

    Why not httpx here: the load generator shares the two cores with the server it measures, and
    httpx spends about a millisecond of CPU per request; this spends a few tens of microseconds.
    Only what the load scripts need: a request with a JSON body, status, headers and body back.
    """

    def __init__(self, host: str, port: int):
        self.host, self.port = host, port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def request(self, method: str, path: str, headers: dict[str, str] | None = None,
                      body: bytes = b"") -> tuple[int, dict[str, str], bytes]:
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        head = [f"{method} {path} HTTP/1.1", f"Host: {self.host}:{self.port}", f"Content-Length: {len(body)}"]
        if body:
            head.append("Content-Type: application/json")
        head += [f"{k}: {v}" for k, v in (headers or {}).items()]
        self.writer.write(("\r\n".join(head) + "\r\n\r\n").encode() + body)
        try:
            status_line = await self.reader.readline()
            if not status_line:
                raise ConnectionError("the server closed the connection")
            status = int(status_line.split()[1])
            got: dict[str, str] = {}
            while True:
                line = await self.reader.readline()
                if line in (b"\r\n", b"\n", b""):
                    break
                name, _, value = line.decode("latin-1").partition(":")
                got[name.strip().lower()] = value.strip()
            data = await self.reader.readexactly(int(got.get("content-length", "0")))
            if got.get("connection", "").lower() == "close":
                await self.close()
            return status, got, data
        except BaseException:
            await self.close()
            raise

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            try:
                await self.writer.wait_closed()
            except (ConnectionError, OSError):
                pass
        self.reader = self.writer = None


@dataclass
class Outcome:
    kind: str  # submit | me | poll
    student: int
    status: int | None  # None: no answer within the client timeout (or a broken connection)
    seconds: float
    retry_after: str | None = None
    error: str = ""


@dataclass
class ClassReport:
    outcomes: list[Outcome]
    stored_attempts: dict[int, int]  # user id -> attempts stored
    attempt_numbers_ok: bool  # every student's attempts are 1..n without gaps or repeats
    wall_s: float
    notes: list[str] = field(default_factory=list)

    def codes(self, kind: str | None = None) -> collections.Counter:
        return collections.Counter(o.status for o in self.outcomes if kind is None or o.kind == kind)

    def latencies(self, kind: str | None = None) -> list[float]:
        return sorted(o.seconds for o in self.outcomes if o.status is not None and (kind is None or o.kind == kind))


async def _release(url: str, s: Seeded, submissions: int, me: int, polls: int, timeout: float) -> list[Outcome]:
    """Every request on its own connection (students on their own machines), all sent at once."""
    host, port = url.removeprefix("http://").split(":")
    start = asyncio.Event()
    answer = json.dumps({"answers": {"vehicle_inertia": "1.5"}}).encode()

    async def one(kind: str, k: int) -> Outcome:
        headers = {"Authorization": f"Bearer {s.tokens[k]}"}
        conn = RawHTTP(host, int(port))
        await start.wait()
        t0 = time.perf_counter()
        try:
            async with asyncio.timeout(timeout):
                if kind == "submit":
                    status, got, data = await conn.request(
                        "POST", f"/api/v1/assignments/{s.assignment_id}/submissions", headers, answer)
                elif kind == "me":
                    status, got, data = await conn.request("GET", "/api/v1/auth/me", headers)
                else:
                    status, got, data = await conn.request("GET", f"/api/v1/runs/{s.run_ids[k]}", headers)
            return Outcome(kind, k, status, time.perf_counter() - t0, got.get("retry-after"),
                           "" if status < 500 else data[:200].decode(errors="replace"))
        except (TimeoutError, OSError, ConnectionError, asyncio.IncompleteReadError, ValueError) as exc:
            return Outcome(kind, k, None, time.perf_counter() - t0, error=type(exc).__name__)
        finally:
            await conn.close()

    tasks = []
    for k in range(len(s.tokens)):
        tasks += [asyncio.create_task(one("submit", k)) for _ in range(submissions)]
        tasks += [asyncio.create_task(one("me", k)) for _ in range(me)]
        tasks += [asyncio.create_task(one("poll", k)) for _ in range(polls)]
    await asyncio.sleep(0.05)  # every task is built and waiting
    start.set()
    return list(await asyncio.gather(*tasks))


def stored_attempts(s: Seeded) -> tuple[dict[int, int], bool]:
    from sqlalchemy import create_engine, text

    engine = create_engine(s.database_url)
    with engine.connect() as c:
        rows = c.execute(text("SELECT student_id, attempt FROM submissions WHERE assignment_id = :a"),
                         {"a": s.assignment_id}).all()
    engine.dispose()
    per: dict[int, list[int]] = collections.defaultdict(list)
    for student, attempt in rows:
        per[student].append(attempt)
    ok = all(sorted(v) == list(range(1, len(v) + 1)) for v in per.values())
    return {u: len(per.get(u, [])) for u in s.user_ids}, ok


def run_class(students: int, submissions: int, max_attempts: int, me: int = 0, polls: int = 0,
              timeout: float = 120.0, env: dict[str, str] | None = None, tmp: Path | None = None,
              log_path: Path | None = None) -> ClassReport:
    """Seed, serve, release every request at once, stop the server, read back what was stored."""
    with tempfile.TemporaryDirectory() as own_tmp:
        folder = Path(tmp or own_tmp)
        s = seed(f"sqlite:///{folder / 'class.db'}", students, max_attempts)
        with Server(s.database_url, env=env, log_path=log_path) as server:
            t0 = time.perf_counter()
            outcomes = asyncio.run(_release(server.url, s, submissions, me, polls, timeout))
            wall = time.perf_counter() - t0
        stored, ok = stored_attempts(s)
    return ClassReport(outcomes, stored, ok, wall)


def check(report: ClassReport, students: int, submissions: int, max_attempts: int) -> list[str]:
    """What is wrong with a class run (empty: nothing)."""
    problems = []
    by_student: dict[int, collections.Counter] = collections.defaultdict(collections.Counter)
    for o in report.outcomes:
        if o.kind == "submit":
            by_student[o.student][o.status] += 1
    bad = {code: n for code, n in report.codes().items() if code is None or code >= 500 and code != 503}
    if bad:
        problems.append(f"answers that are errors or missing: {bad}")
    if not report.attempt_numbers_ok:
        problems.append("attempt numbers are not 1..n for every student")
    wrong = 0
    for k, user_id in enumerate(sorted(report.stored_attempts)):
        got_201 = by_student[k][201]
        refused = by_student[k][503]
        stored = report.stored_attempts[user_id]
        expected = min(submissions, max_attempts) if not refused else got_201
        if stored != got_201 or stored != expected or stored > max_attempts:
            wrong += 1
    if wrong:
        problems.append(f"{wrong} students whose stored attempts differ from the 201s they got or the limit")
    return problems


def print_report(report: ClassReport, students: int, submissions: int, max_attempts: int) -> None:
    print(f"\n{students} students x {submissions} submissions (max attempts {max_attempts}), "
          f"{len(report.outcomes)} requests at once; {os.cpu_count()} CPUs; load {os.getloadavg()[0]:.2f}")
    print(f"{'requests':10s} {'n':>5s}  {'status codes':40s} {'p50':>8s} {'p95':>8s} {'max':>8s}")
    for kind in ("submit", "me", "poll"):
        codes = report.codes(kind)
        if not codes:
            continue
        lat = report.latencies(kind)
        q = (lambda p: lat[min(len(lat) - 1, int(p * len(lat)))] if lat else float("nan"))  # noqa: E731
        text = ", ".join(f"{'no answer' if c is None else c}: {n}" for c, n in sorted(codes.items(), key=str))
        print(f"{kind:10s} {sum(codes.values()):5d}  {text:40s} {q(0.5):7.2f}s {q(0.95):7.2f}s "
              f"{(lat[-1] if lat else float('nan')):7.2f}s")
    stored = sum(report.stored_attempts.values())
    answered = report.codes("submit")[201]
    print(f"attempts stored {stored}, answered 201: {answered}, expected without refusals "
          f"{students * min(submissions, max_attempts)}; wall {report.wall_s:.1f} s")
    problems = check(report, students, submissions, max_attempts)
    print("problems: " + ("; ".join(problems) if problems else "none"))
    errors = collections.Counter(o.error for o in report.outcomes if o.error)
    for text, n in errors.most_common(3):
        print(f"  {n} x {text}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--students", type=int, default=20)
    ap.add_argument("--submissions", type=int, default=10)
    ap.add_argument("--max-attempts", type=int, default=7)
    ap.add_argument("--me", type=int, default=0, help="GET /auth/me per student")
    ap.add_argument("--polls", type=int, default=0, help="GET /runs/{id} per student")
    ap.add_argument("--timeout", type=float, default=120.0, help="client timeout per request, s")
    ap.add_argument("--log", type=Path, default=None, help="server log file")
    args = ap.parse_args()
    report = run_class(args.students, args.submissions, args.max_attempts, args.me, args.polls, args.timeout,
                       log_path=args.log)
    print_report(report, args.students, args.submissions, args.max_attempts)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()
