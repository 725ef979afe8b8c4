"""Throw-away database and queue servers for the tests: PostgreSQL and Redis on free loopback ports.

Each server lives in a temporary folder of its own and is gone after ``stop()``; nothing system-wide
is started or changed (Debian's packages start no service here, and we never use one). ``make services``
installs the binaries; when they are missing, :func:`postgres_missing` / :func:`redis_missing` say why
and the fixtures in tests/conftest.py skip (or fail under CI).

PostgreSQL runs with ``fsync=off``, ``full_page_writes=off`` and ``synchronous_commit=off``: a crash of
the machine would lose the cluster, which for a cluster deleted after the tests costs nothing, and every
commit stops waiting for the disk. Isolation and locking are PostgreSQL's own, which is what the tests are
for. initdb refuses to run as root, so as root the cluster is made and run as the ``postgres`` system
user (Debian's package creates it), in a folder under the system temp dir that this user owns (pytest's
own temp folders are private to root).
"""

from __future__ import annotations

import itertools
import os
import shutil
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

PG_SUPERUSER = "postgres"
_db_counter = itertools.count(1)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def postgres_bin_dir() -> Path | None:
    """Debian keeps initdb and pg_ctl in /usr/lib/postgresql/<version>/bin (not on PATH): the newest."""
    found = shutil.which("pg_ctl")
    if found and (Path(found).resolve().parent / "initdb").exists():
        return Path(found).resolve().parent
    versions = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"),
                      key=lambda p: int(p.parent.parent.name) if p.parent.parent.name.isdigit() else 0)
    return versions[-1].parent if versions else None


def _as_root() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0


def postgres_missing() -> str | None:
    """Why a PostgreSQL server cannot be started here, or None."""
    if postgres_bin_dir() is None:
        return "PostgreSQL is not installed (initdb not found): make services, or apt-get install postgresql"
    if _as_root():
        import pwd

        try:
            pwd.getpwnam("postgres")
        except KeyError:
            return "running as root and there is no 'postgres' user to run initdb as (initdb refuses root)"
        if shutil.which("runuser") is None:
            return "running as root and runuser is missing (initdb refuses root)"
    return None


def redis_missing() -> str | None:
    if shutil.which("redis-server") is None:
        return "redis-server is not installed: make services, or apt-get install redis-server"
    return None


def _run(cmd: list[str], *, as_postgres: bool, log: Path | None = None) -> None:
    if as_postgres:
        cmd = ["runuser", "-u", "postgres", "--", *cmd]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if result.returncode != 0:
        detail = result.stdout + result.stderr
        if log is not None and log.exists():
            detail += "\n--- server log ---\n" + log.read_text(errors="replace")[-4000:]
        raise RuntimeError(f"{' '.join(cmd)} failed ({result.returncode}):\n{detail}")


@dataclass
class PgServer:
    """A running cluster. ``url`` is the superuser's URL of its ``postgres`` database (SQLAlchemy form)."""

    url: str
    port: int
    root: Path
    bin_dir: Path
    as_postgres: bool
    _stopped: bool = field(default=False, repr=False)

    def database_url(self, name: str) -> str:
        return f"postgresql+psycopg://{PG_SUPERUSER}@127.0.0.1:{self.port}/{name}"

    def _admin(self, *statements: str) -> None:
        import psycopg

        # CREATE/DROP DATABASE cannot run in a transaction: autocommit.
        with psycopg.connect(host="127.0.0.1", port=self.port, user=PG_SUPERUSER, dbname="postgres",
                             autocommit=True) as conn:
            for statement in statements:
                conn.execute(statement)

    def create_database(self, template: str | None = None, name: str | None = None) -> str:
        """A new empty database (or a copy of ``template``, which must have no open connections); its URL."""
        name = name or f"t{os.getpid()}_{next(_db_counter)}"
        self._admin(f'CREATE DATABASE "{name}"' + (f' TEMPLATE "{template}"' if template else ""))
        return self.database_url(name)

    def drop_database(self, name: str) -> None:
        # FORCE (PostgreSQL 13+) ends connections a test left open, so one test cannot block the next.
        self._admin(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')

    def stop(self) -> None:
        if self._stopped:
            return
        self._stopped = True
        try:
            # immediate: no checkpoint for data that is deleted next.
            _run([str(self.bin_dir / "pg_ctl"), "stop", "-D", str(self.root / "data"), "-m", "immediate", "-w"],
                 as_postgres=self.as_postgres)
        finally:
            shutil.rmtree(self.root, ignore_errors=True)


def start_postgres(tmpdir: Path | str | None = None, attempts: int = 3) -> PgServer:
    """initdb a cluster in a new temp folder and start it on a free 127.0.0.1 port (tries again on a clash).

    As root the folder is made under the system temp dir (``tmpdir`` is usually private to root);
    otherwise under ``tmpdir``.
    """
    reason = postgres_missing()
    if reason:
        raise RuntimeError(reason)
    bin_dir = postgres_bin_dir()
    as_postgres = _as_root()
    root = Path(tempfile.mkdtemp(prefix="vdlab-pg-", dir=None if as_postgres else tmpdir))
    root.chmod(0o755)
    data, sockets, log = root / "data", root / "sockets", root / "server.log"
    sockets.mkdir()
    if as_postgres:
        shutil.chown(root, "postgres")
        shutil.chown(sockets, "postgres")
    try:
        # trust on loopback: a throw-away cluster reachable only from this machine, no password to keep.
        _run([str(bin_dir / "initdb"), "-D", str(data), "-U", PG_SUPERUSER, "--auth=trust", "--encoding=UTF8",
              "--locale=C", "--no-sync"], as_postgres=as_postgres)
        for _ in range(attempts):
            port = free_port()
            options = " ".join([
                f"-p {port}", "-c listen_addresses=127.0.0.1", f"-c unix_socket_directories={sockets}",
                "-c fsync=off", "-c full_page_writes=off", "-c synchronous_commit=off",
                # The concurrency tests hold ~50 threads' connections plus the app's pool.
                "-c max_connections=300", "-c shared_buffers=64MB",
            ])
            try:
                _run([str(bin_dir / "pg_ctl"), "start", "-D", str(data), "-l", str(log), "-w", "-t", "60",
                      "-o", options], as_postgres=as_postgres, log=log)
            except RuntimeError:
                if "could not bind" in (log.read_text(errors="replace") if log.exists() else ""):
                    continue  # another process took the port between free_port() and the bind
                raise
            return PgServer(url=f"postgresql+psycopg://{PG_SUPERUSER}@127.0.0.1:{port}/postgres", port=port,
                            root=root, bin_dir=bin_dir, as_postgres=as_postgres)
        raise RuntimeError(f"PostgreSQL found no free port in {attempts} attempts")
    except BaseException:
        shutil.rmtree(root, ignore_errors=True)
        raise


@dataclass
class RedisServer:
    """A running redis-server without persistence; ``url`` is ``redis://127.0.0.1:<port>/0``."""

    url: str
    port: int
    root: Path
    process: subprocess.Popen

    def flushall(self) -> None:
        with socket.create_connection(("127.0.0.1", self.port), timeout=5) as s:
            s.sendall(b"*1\r\n$8\r\nFLUSHALL\r\n")
            reply = s.recv(64)
        if not reply.startswith(b"+OK"):
            raise RuntimeError(f"redis FLUSHALL answered {reply!r}")

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10)
        shutil.rmtree(self.root, ignore_errors=True)


def _redis_ping(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=1) as s:
            s.sendall(b"*1\r\n$4\r\nPING\r\n")
            return s.recv(16).startswith(b"+PONG")
    except OSError:
        return False


def start_redis(tmpdir: Path | str | None = None, attempts: int = 3) -> RedisServer:
    """redis-server on a free 127.0.0.1 port, no RDB snapshots and no append-only file, in a temp folder."""
    reason = redis_missing()
    if reason:
        raise RuntimeError(reason)
    root = Path(tempfile.mkdtemp(prefix="vdlab-redis-", dir=tmpdir))
    for _ in range(attempts):
        port = free_port()
        log = root / f"redis-{port}.log"
        process = subprocess.Popen(
            ["redis-server", "--port", str(port), "--bind", "127.0.0.1", "--save", "", "--appendonly", "no",
             "--dir", str(root), "--logfile", str(log), "--daemonize", "no"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and process.poll() is None:
            if _redis_ping(port):
                return RedisServer(url=f"redis://127.0.0.1:{port}/0", port=port, root=root, process=process)
            time.sleep(0.05)
        if process.poll() is None:
            process.kill()
        process.wait(timeout=10)
        text = log.read_text(errors="replace") if log.exists() else ""
        if "Address already in use" not in text:
            shutil.rmtree(root, ignore_errors=True)
            raise RuntimeError(f"redis-server did not start on port {port}:\n{text[-4000:]}")
    shutil.rmtree(root, ignore_errors=True)
    raise RuntimeError(f"redis-server found no free port in {attempts} attempts")
