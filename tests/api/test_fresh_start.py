"""A fresh `make run`-style start (vdlab demo, then vdlab serve for a moment) leaves `git status` clean
(issue 11.3: the signing key `<db>.secret` showed as untracked, one `git add -A` from being committed;
since issue 12.3 the key is in the database and no key file is written),
and the server refuses an oversized request head (issue 11.6: a 10 MB header was answered 200).

The start runs in a scratch git repository holding the project's own .gitignore, with the working
directory, environment and default database URL that `make run` uses.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx2 as httpx  # the test extra (Starlette's TestClient uses it too); plain httpx is not installed
import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _git(cwd: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout


def _raw_request(port: int, head: bytes) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        try:
            s.sendall(head)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the server closed the connection while the head was still arriving
        chunks = []
        try:
            while chunk := s.recv(65536):
                chunks.append(chunk)
        except (ConnectionResetError, socket.timeout):
            pass
        return b"".join(chunks)


@pytest.fixture(scope="module")
def fresh_start(tmp_path_factory):
    work = tmp_path_factory.mktemp("fresh-clone")
    _git(work, "init", "-q")
    shutil.copy(ROOT / ".gitignore", work / ".gitignore")
    _git(work, "add", ".gitignore")
    _git(work, "-c", "user.name=t", "-c", "user.email=t@example.org", "commit", "-qm", "gitignore")
    env = {k: v for k, v in os.environ.items() if not k.startswith("VDLAB_")}  # the defaults, as make run
    env["VDLAB_WORKERS"] = "1"
    cli = [sys.executable, "-m", "backend.cli"]
    demo = subprocess.run([*cli, "demo"], cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert demo.returncode == 0, demo.stderr
    port = _free_port()
    log = (tmp_path_factory.mktemp("log") / "serve.log").open("w")
    server = subprocess.Popen([*cli, "serve", "--host", "127.0.0.1", "--port", str(port)], cwd=work, env=env,
                              stdout=log, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/api/v1/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert server.poll() is None and time.monotonic() < deadline, "the server did not start"
            time.sleep(0.3)
        yield work, port
    finally:
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
        log.close()


def test_a_fresh_start_leaves_git_status_clean(fresh_start):
    work, port = fresh_start
    r = httpx.post(f"http://127.0.0.1:{port}/api/v1/auth/token", data={"username": "nobody", "password": "x"})
    assert r.status_code == 401  # the server wrote to its database
    written = sorted(p.name for p in work.iterdir() if p.name not in (".git", ".gitignore"))
    assert "vdlab.db" in written, written
    # the generated signing key lives in the database now (issue 12.3: one for every web process), so
    # no key file is written at all; the .gitignore entries stay for installs from before
    assert not any("secret" in name for name in written), written
    assert _git(work, "status", "--porcelain", "--untracked-files=all") == ""
    ignored = _git(work, "status", "--porcelain", "--ignored", "--untracked-files=all")
    assert "vdlab.db" in ignored


def test_an_oversized_request_head_is_refused(fresh_start):
    _work, port = fresh_start
    big = b"GET /api/v1/health HTTP/1.1\r\nHost: x\r\nX-Big: " + b"a" * (1 << 20) + b"\r\n\r\n"
    answer = _raw_request(port, big)
    assert not answer.startswith(b"HTTP/1.1 200"), answer[:200]
    assert answer == b"" or answer.split(b" ", 2)[1] in (b"400", b"431"), answer[:200]
    ok = _raw_request(port, b"GET /api/v1/health HTTP/1.1\r\nHost: x\r\nX-Small: " + b"a" * 8000
                      + b"\r\nConnection: close\r\n\r\n")
    assert ok.startswith(b"HTTP/1.1 200"), ok[:200]
