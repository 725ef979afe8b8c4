"""The harness itself: a server comes up healthy, SIGKILL takes its whole process group down."""

from __future__ import annotations

import os

import httpx2 as httpx
import pytest


def test_serve_starts_healthy_and_kill_takes_the_group(service_processes, tmp_path):
    env = {"VDLAB_DATABASE_URL": f"sqlite:///{tmp_path / 'h.db'}", "VDLAB_SECRET_KEY": "harness"}
    web = service_processes.serve(env)
    assert httpx.get(web.url + "/api/v1/health", timeout=5).status_code == 200
    group = web.pid
    web.kill()
    assert not web.alive()
    with pytest.raises(ProcessLookupError):
        os.killpg(group, 0)  # nothing of the group (the simulation pool included) is left
    with pytest.raises(httpx.HTTPError):
        httpx.get(web.url + "/api/v1/health", timeout=2)


def test_a_process_that_exits_early_fails_with_its_log(service_processes, tmp_path):
    env = {"VDLAB_DATABASE_URL": "nosuchdriver://x/y", "VDLAB_SECRET_KEY": "harness"}
    with pytest.raises(pytest.fail.Exception) as failed:
        service_processes.serve(env, timeout_s=30)
    assert "exited before it answered" in str(failed.value) and "nosuchdriver" in str(failed.value)
