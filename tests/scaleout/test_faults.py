"""The queue's faults with real processes (issue 24): a lost machine on an idle queue found within the
README's bound (default settings), a worker killed alone taking its simulation process with it, a Redis
blip at ``-n 1``, and no password in the output of any command.

Real `vdlab worker` (and, for the secrets, `vdlab serve`) processes on a throw-away PostgreSQL and
redis-server; the runs that must take seconds come from the in-process app with the test lab
(tests/scaleout/queue_lab.py), as in test_queue.py.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import time
from pathlib import Path

import httpx2 as httpx
import pytest

from backend.config import Settings
from backend.db.tables import Run
from tests.scaleout.test_queue import (API, FAST_RECOVERY, FINISHED, bearer, clutch_bodies, holder_of, post,
                                       queue_app, queue_env, rows, signed_in, start_workers, wait_until)
from tests.servers import _redis_ping, free_port

pytestmark = pytest.mark.timeout(240)

SECRET = "Pa55-w0rd-SECRET-24"


def executions(database_url: str, run_id: int) -> int:
    return rows(database_url, Run.id == run_id)[0].executions


def finished_row(database_url: str, run_id: int):
    return next((r for r in rows(database_url, Run.id == run_id) if r.status in FINISHED), None)


def start_sleep_run(client, headers, database_url: str, seconds: float, logs) -> int:
    run_id = post(client, headers, inputs={"seconds": seconds, "steps": int(seconds * 10)}, wait=0).json()["id"]
    wait_until(lambda: rows(database_url, Run.id == run_id)[0].status == "running", 30, "the run started", logs)
    return run_id


def test_a_lost_machine_on_an_idle_queue_is_found_within_the_readme_bound(queue_app, postgres_url, redis_url,  # noqa: F811
                                                                         service_processes):
    # Default settings: the bound the README states, queue_lease_s + queue_maintenance_interval_s.
    defaults = Settings()
    bound_s = defaults.queue_lease_s + defaults.queue_maintenance_interval_s
    app, client = queue_app
    env = {k: v for k, v in queue_env(postgres_url, redis_url).items() if k not in FAST_RECOVERY}
    workers = start_workers(service_processes, env, 2)
    run_id = start_sleep_run(client, signed_in(app), postgres_url, 3.0, service_processes.logs)
    _, pid = holder_of(redis_url, run_id)
    killed_at = time.monotonic()
    next(p for p in workers if p.pid == pid).kill()  # worker, fork server and simulation process together
    # Nothing else is submitted: the other worker idles, and its maintenance timer must find the run.
    wait_until(lambda: executions(postgres_url, run_id) == 2, bound_s + 15, "the lost run was taken again",
               service_processes.logs)
    found_after = time.monotonic() - killed_at
    row = wait_until(lambda: finished_row(postgres_url, run_id), 30, "the retried run finished",
                     service_processes.logs)
    assert row.status == "done" and row.executions == 2, row.error
    assert found_after <= bound_s + 5, found_after  # 5 s for a loaded machine
    print(f"lost run taken again {found_after:.1f} s after the kill (bound {bound_s:g} s)")


def test_a_worker_killed_alone_takes_its_simulation_process_with_it(queue_app, postgres_url, redis_url,  # noqa: F811
                                                                    service_processes):
    app, client = queue_app
    workers = start_workers(service_processes, queue_env(postgres_url, redis_url), 2)
    run_id = start_sleep_run(client, signed_in(app), postgres_url, 3.0, service_processes.logs)
    _, pid = holder_of(redis_url, run_id)
    victim = next(p for p in workers if p.pid == pid)
    victim.popen.kill()  # SIGKILL to the worker alone, not to its process group
    victim.popen.wait(timeout=10)
    victim.wait_group_gone(timeout_s=15)  # its fork server and simulation process follow it
    assert not victim.group_alive(), "a simulation process outlived its worker"
    row = wait_until(lambda: finished_row(postgres_url, run_id), 40, "the run finished elsewhere",
                     service_processes.logs)
    assert row.status == "done" and row.executions == 2, row.error


class PasswordRedis:
    """A redis-server with ``requirepass`` on a fixed port, stopped and started again on that port."""

    def __init__(self, root: Path):
        self.root, self.port = root, free_port()
        self.url = f"redis://:{SECRET}@127.0.0.1:{self.port}/0"
        self.process: subprocess.Popen | None = None

    def start(self) -> "PasswordRedis":
        self.process = subprocess.Popen(
            ["redis-server", "--port", str(self.port), "--bind", "127.0.0.1", "--requirepass", SECRET, "--save", "",
             "--appendonly", "no", "--dir", str(self.root)],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 20
        while not _answers(self.port):
            assert time.monotonic() < deadline and self.process.poll() is None, "redis-server did not start"
            time.sleep(0.05)
        return self

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)


def _answers(port: int) -> bool:
    return _redis_ping(port) or _noauth(port)


def _noauth(port: int) -> bool:
    import socket

    try:
        with socket.create_connection(("127.0.0.1", port), timeout=1) as s:
            s.sendall(b"*1\r\n$4\r\nPING\r\n")
            return s.recv(64).startswith(b"-NOAUTH")
    except OSError:
        return False


@pytest.fixture
def password_redis(tmp_path):
    if shutil.which("redis-server") is None:
        pytest.skip("redis-server is not installed")
    server = PasswordRedis(tmp_path).start()
    yield server
    server.stop()


def test_a_redis_blip_mid_run_at_n_1_and_no_password_in_any_output(postgres_url, password_redis, service_processes,
                                                                   monkeypatch, capfd):
    import labs
    from fastapi.testclient import TestClient

    from backend.app import create_app
    from backend.cli import main
    from tests.scaleout.queue_lab import QUEUE_LAB

    database = postgres_url.replace("postgres@", f"postgres:{SECRET}@")  # trust auth: any password connects
    assert SECRET in database
    # Default recovery settings: a 2 s outage is far inside the 15 s lease (no run is stopped for it).
    env = {k: v for k, v in queue_env(database, password_redis.url).items() if k not in FAST_RECOVERY}
    (worker,) = start_workers(service_processes, env, 1)
    webs = [service_processes.serve(env) for _ in range(2)]

    monkeypatch.setitem(labs.registry(), QUEUE_LAB.id, QUEUE_LAB)
    app = create_app(Settings(database_url=database, queue_url=password_redis.url, secret_key="queue-test",
                              run_wall_time_s=30, workers=1))
    with TestClient(app) as client:
        run_id = start_sleep_run(client, signed_in(app), postgres_url, 4.0, service_processes.logs)
        password_redis.stop()  # mid-run
        time.sleep(2.0)
        password_redis.start()
        row = wait_until(lambda: finished_row(postgres_url, run_id), 40, "the run finished after the blip",
                         service_processes.logs)
        assert row.status == "done" and row.executions == 1, row.error
        assert worker.alive(), worker.describe()
    headers = bearer(postgres_url)
    for k, web in enumerate(webs):  # the worker takes runs again, and both web processes are woken
        r = httpx.post(f"{web.url}{API}/runs", params={"wait": 30}, json=clutch_bodies(1, offset=k)[0],
                       headers=headers, timeout=40)
        assert r.status_code == 201 and r.json()["status"] == "done", (r.text, service_processes.logs())

    outputs = [p.log_tail(1 << 22) for p in service_processes.started]  # 2 x serve, worker
    # Every other command, in this process (an interpreter start each would cost seconds), on the same
    # URLs, and with URLs that fail (a library's error may quote the URL it was given).
    unreachable_db = re.sub(r":\d+/", ":1/", database)
    commands = [
        ["demo", "--database", database],
        ["user", "add", "ada", "--role", "teacher", "--database", database],
        ["user", "set-password", "ada", "--database", database],
        ["lti", "list-platforms", "--database", database],
        ["run", "clutch-start", "vehicle-start"],
        ["worker", "--database", database, "--queue-url", f"redis://:{SECRET}@127.0.0.1:{free_port()}/0"],
        ["worker", "--database", unreachable_db, "--queue-url", password_redis.url],
        ["demo", "--database", unreachable_db],
        ["demo", "--database", f"nonsense+nodriver://vdlab:{SECRET}@x/y"],
    ]
    for argv in commands:
        code = main(argv)
        captured = capfd.readouterr()
        outputs.append(f"vdlab {argv[:2]} -> {code}\n{captured.out}{captured.err}")
    leaked = [o for o in outputs if SECRET in o]
    assert not leaked, leaked[0][-3000:]
    assert sum("***" in o for o in outputs) >= 6  # the URLs are still named, masked
