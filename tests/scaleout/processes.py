"""Start real `vdlab serve` and `vdlab worker` processes for scale-out tests, and always stop them.

Each process is a subprocess of the venv's ``vdlab`` entry point in its own process group (so a
kill reaches the simulation pool it forks too), with an environment built from scratch: the
caller's ``VDLAB_*`` variables are dropped and only the ones a test passes are set, so a test
states exactly which database, queue and secret a process sees. stdout and stderr go to one log
file per process; a process that fails to start, or a test that asks, gets that log's tail into
the failure message.

Use the ``service_processes`` fixture (tests/scaleout/conftest.py re-exports it)::

    def test_x(service_processes, postgres_url):
        env = {"VDLAB_DATABASE_URL": postgres_url, "VDLAB_SECRET_KEY": "s"}
        a = service_processes.serve(env)
        b = service_processes.serve(env)
        w = service_processes.worker(["worker", "--queue", url], env)   # argv after `vdlab`
        ...
        a.kill()            # SIGKILL to the whole group: a crashed machine
        b.stop()            # SIGTERM, then SIGKILL after a grace period

Everything started is stopped when the test ends, pass or fail.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import httpx2 as httpx  # the test extra; plain httpx is not installed
import pytest

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def vdlab_command() -> list[str]:
    """The installed entry point next to this interpreter (the venv's), else the module."""
    exe = Path(sys.executable).with_name("vdlab")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "backend.cli"]


def clean_env(env: Mapping[str, str] | None) -> dict[str, str]:
    """The caller's environment without VDLAB_* (no setting leaks in from the shell), plus ``env``."""
    base = {k: v for k, v in os.environ.items() if not k.startswith("VDLAB_")}
    base.setdefault("VDLAB_WORKERS", "1")  # 2 cores shared: one simulation worker unless a test says more
    base.update(env or {})
    return {k: v for k, v in base.items() if v is not None}


class ServiceProcess:
    """One `vdlab ...` subprocess in its own process group, its output in ``log_path``."""

    def __init__(self, name: str, argv: Sequence[str], env: Mapping[str, str], cwd: Path, log_path: Path):
        self.name = name
        self.argv = [*vdlab_command(), *argv]
        self.env = dict(env)
        self.cwd = cwd
        self.log_path = log_path
        self.popen: subprocess.Popen | None = None
        self._log = None

    def start(self) -> "ServiceProcess":
        self.cwd.mkdir(parents=True, exist_ok=True)
        self._log = self.log_path.open("w")
        self.popen = subprocess.Popen(self.argv, cwd=self.cwd, env=self.env, stdin=subprocess.DEVNULL,
                                      stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)
        return self

    @property
    def pid(self) -> int:
        assert self.popen is not None
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def log_tail(self, chars: int = 4000) -> str:
        try:
            text = self.log_path.read_text(errors="replace")
        except FileNotFoundError:
            return "(no log)"
        return text[-chars:]

    def describe(self) -> str:
        code = None if self.popen is None else self.popen.poll()
        state = "running" if code is None else f"exited with {code}"
        return f"{self.name} ({' '.join(self.argv[-6:])}) {state}; log {self.log_path}:\n{self.log_tail()}"

    def _signal_group(self, sig: int) -> None:
        if self.popen is None:
            return
        try:
            os.killpg(self.popen.pid, sig)  # start_new_session: the group id is the leader's pid
        except ProcessLookupError:
            pass

    def kill(self) -> None:
        """SIGKILL to the whole process group (the server and its simulation pool): a machine lost."""
        self._signal_group(signal.SIGKILL)
        if self.popen is not None:
            self.popen.wait(timeout=30)
        self.wait_group_gone()
        self._close_log()

    def group_alive(self) -> bool:
        if self.popen is None:
            return False
        try:
            os.killpg(self.popen.pid, 0)
        except ProcessLookupError:
            return False
        return True

    def wait_group_gone(self, timeout_s: float = 10.0) -> None:
        """Until no member of the group is left (killed children are reaped by init a moment later)."""
        deadline = time.monotonic() + timeout_s
        while self.group_alive() and time.monotonic() < deadline:
            time.sleep(0.05)

    def stop(self, grace_s: float = 20.0) -> int | None:
        """SIGTERM (uvicorn and the worker shut down cleanly), SIGKILL to the group after ``grace_s``."""
        if self.popen is None:
            return None
        if self.popen.poll() is None:
            self._signal_group(signal.SIGTERM)
            try:
                self.popen.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                pass
        # Children of a cleanly stopped leader (a pool worker still busy) are stopped too.
        self._signal_group(signal.SIGKILL)
        code = self.popen.wait(timeout=30)
        self.wait_group_gone()
        self._close_log()
        return code

    def _close_log(self) -> None:
        if self._log is not None and not self._log.closed:
            self._log.close()


class WebProcess(ServiceProcess):
    """`vdlab serve` on a free loopback port."""

    def __init__(self, name: str, env: Mapping[str, str], cwd: Path, log_path: Path, port: int,
                 extra_args: Sequence[str] = ()):
        super().__init__(name, ["serve", "--host", "127.0.0.1", "--port", str(port), *extra_args], env, cwd,
                         log_path)
        self.port = port
        self.url = f"http://127.0.0.1:{port}"

    def wait_healthy(self, timeout_s: float = 90.0) -> "WebProcess":
        """Until GET /api/v1/health answers 200 (migrations applied, pool up); fail with the log."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                if httpx.get(self.url + "/api/v1/health", timeout=2).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            if not self.alive():
                pytest.fail(f"{self.name} exited before it answered /api/v1/health\n{self.describe()}",
                            pytrace=False)
            if time.monotonic() > deadline:
                pytest.fail(f"{self.name} did not answer /api/v1/health within {timeout_s:.0f} s\n"
                            f"{self.describe()}", pytrace=False)
            time.sleep(0.2)


class ServiceProcesses:
    """A factory of service processes for one test; ``stop_all`` ends every one it started."""

    def __init__(self, workdir: Path):
        self.workdir = workdir
        self.started: list[ServiceProcess] = []

    def _paths(self, name: str) -> tuple[Path, Path]:
        # Each process gets its own working directory: a file one process writes to "its" disk is
        # not visible to another, as on two machines.
        cwd = self.workdir / name
        cwd.mkdir(parents=True, exist_ok=True)
        return cwd, self.workdir / f"{name}.log"

    def _name(self, kind: str) -> str:
        return f"{kind}{sum(p.name.startswith(kind) for p in self.started) + 1}"

    def serve(self, env: Mapping[str, str] | None = None, *, extra_args: Sequence[str] = (),
              wait: bool = True, timeout_s: float = 90.0) -> WebProcess:
        """Start `vdlab serve` on a free port; by default wait until it is healthy."""
        name = self._name("web")
        cwd, log = self._paths(name)
        proc = WebProcess(name, clean_env(env), cwd, log, free_port(), extra_args)
        self.started.append(proc)
        proc.start()
        if wait:
            proc.wait_healthy(timeout_s)
        return proc

    def worker(self, argv: Sequence[str], env: Mapping[str, str] | None = None, *,
               ready: str | None = None, timeout_s: float = 60.0) -> ServiceProcess:
        """Start `vdlab <argv...>` (e.g. ["worker", ...]); with ``ready``, wait until the log shows it."""
        name = self._name("worker")
        cwd, log = self._paths(name)
        proc = ServiceProcess(name, argv, clean_env(env), cwd, log)
        self.started.append(proc)
        proc.start()
        if ready is not None:
            self.wait_for_log(proc, ready, timeout_s)
        return proc

    @staticmethod
    def wait_for_log(proc: ServiceProcess, text: str, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while text not in proc.log_tail(1 << 20):
            if not proc.alive():
                pytest.fail(f"{proc.name} exited before its log showed {text!r}\n{proc.describe()}", pytrace=False)
            if time.monotonic() > deadline:
                pytest.fail(f"{proc.name}: {text!r} not in its log within {timeout_s:.0f} s\n{proc.describe()}",
                            pytrace=False)
            time.sleep(0.2)

    def stop_all(self) -> None:
        for proc in reversed(self.started):
            try:
                proc.stop()
            except Exception:  # one that will not stop must not keep the others running
                proc.kill()

    def logs(self) -> str:
        """Every started process's state and log tail, for a failure message."""
        return "\n\n".join(p.describe() for p in self.started)


@pytest.fixture
def service_processes(tmp_path) -> Iterator[ServiceProcesses]:
    procs = ServiceProcesses(tmp_path / "processes")
    procs.workdir.mkdir(parents=True, exist_ok=True)
    try:
        yield procs
    finally:
        procs.stop_all()
