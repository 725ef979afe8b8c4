"""Runs left behind by a `vdlab serve` killed with SIGKILL are taken over by the next process (issue 20):
the queued ones are run, the running one is run again (its lost execution counted in ``executions``).

Before: all were failed ("server restarted before the run finished; submit it again") although
nothing about them was wrong. Real processes (tests/scaleout/processes.py), one SQLite file.
"""

from __future__ import annotations

import json
import time

import httpx2 as httpx
import pytest
from sqlalchemy import select

from backend.db.session import dispose_engines, init_database
from backend.db.tables import Run
from benchmarks.load_class import create_class

pytestmark = pytest.mark.timeout(240)

# A run that lasts long enough to be caught running: the AWD urban cycle (~1 s of CPU, more in a fresh
# worker that loads its compiled kernels); a clutch sweep takes 0.25 s, which the 0.1 s polling misses.
LONG_RUN = {"lab": "awd-coupling", "experiment": "urban-cycle", "inputs": {}}


def _runs(url: str) -> dict[int, Run]:
    with init_database(url)() as db:
        return {r.id: r for r in db.scalars(select(Run))}


def test_a_killed_servers_queued_and_running_runs_are_done_by_the_next_one(service_processes, tmp_path):
    url = f"sqlite:///{tmp_path / 'left.db'}"
    with init_database(url)() as db:
        _, people = create_class(db, "clutch-start", 1, None, "LEFT")
        db.commit()
        token = people[0][1]
    env = {"VDLAB_DATABASE_URL": url, "VDLAB_SECRET_KEY": "left", "VDLAB_WORKERS": "1",
           "VDLAB_INSTANCE_HEARTBEAT_S": "1", "VDLAB_INSTANCE_STALE_S": "3"}
    doomed = service_processes.serve(env)
    headers = {"Authorization": f"Bearer {token}"}
    ids = []
    for body in [LONG_RUN] + [{"lab": "clutch-start", "experiment": "vehicle-start",
                            "inputs": {"clutch_ramp_time": 0.1 * k}} for k in (1, 2, 3)]:
        r = httpx.post(doomed.url + "/api/v1/runs", json=body, headers=headers, timeout=30)
        assert r.status_code == 202, r.text
        ids.append(r.json()["id"])
    deadline = time.monotonic() + 60
    while _runs(url)[ids[0]].status != "running":  # the cycle is under way, the others wait behind it
        assert time.monotonic() < deadline, service_processes.logs()
        time.sleep(0.1)
    doomed.kill()
    left = _runs(url)
    assert left[ids[0]].status == "running" and [left[i].status for i in ids[1:]] == ["queued"] * 3, \
        {i: left[i].status for i in ids}

    service_processes.serve(env)
    deadline = time.monotonic() + 150
    while any(r.status in ("queued", "running") for r in _runs(url).values()):
        assert time.monotonic() < deadline, service_processes.logs()
        time.sleep(0.5)
    done = _runs(url)
    dispose_engines(url)
    assert {i: (done[i].status, done[i].error) for i in ids} == {i: ("done", None) for i in ids}
    assert done[ids[0]].executions == 2 and [done[i].executions for i in ids[1:]] == [1, 1, 1]
    assert json.loads(json.dumps(done[ids[0]].summary))["datasets"]  # the retried run's result is whole
