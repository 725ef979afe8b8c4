"""Who owns an embedded run, and how a live process takes over the runs nobody owns any more.

A process with an embedded pool registers a ``service_instances`` row and beats in it every
``instance_heartbeat_s``; its runs carry ``Run.runner`` = that row's id. When a process starts (and every
``instance_stale_s`` after), it takes over the active runs whose owner has not beaten for
``instance_stale_s`` (or has no row: runs older than owners, or a crashed process whose row was removed),
never the runs of another live process: queued ones are run, running ones run again once (issue 20:
after a kill -9 they were all failed, though nothing about them was wrong). Runs owned by the queue
(``Run.runner == "queue"``) are left to the queue's own recovery (queue_worker).
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
import uuid
from datetime import timedelta
from typing import Any, Callable

from sqlalchemy import delete, or_, select, update
from sqlalchemy.orm import Session, sessionmaker

from backend.config import Settings
from backend.db.tables import Run, ServiceInstance
from backend.executors import Executor, ExecutorUnavailable
from backend.executors.job import (ACTIVE, STATUS_FAILED, STATUS_QUEUED, STATUS_RUNNING, make_payload, store_outcome,
                                   utcnow)
from labs import get_lab
from labs.base import LabError

log = logging.getLogger("vdlab.runs")

QUEUE_OWNER = "queue"


def retried_out_message(executions: int) -> str:
    again = " (it was run again after the first)" if executions > 1 else ""
    return f"the server process running it stopped {executions} time(s){again}; submit it again"


def take_over_orphaned_runs(sessionmaker_: sessionmaker[Session], settings: Settings, executor: Executor) -> dict[str, int]:
    """Take over the active embedded runs whose owner stopped beating; forget stale instances.

    A run left ``queued`` is handed to ``executor`` as it is (nothing about it was wrong); one left
    ``running`` counts the lost execution in ``Run.executions`` and is run again while that stays within
    ``settings.queue_retries`` (as the queue retries a run whose worker died), else it is failed with the
    reason. Each row changes owner with a compare-and-set on its old owner and status, so two live
    processes sweeping at once never both take one run. Returns the counts ``{"requeued", "failed"}``.
    """
    cutoff = utcnow() - timedelta(seconds=settings.instance_stale_s)
    taken, counts = [], {"requeued": 0, "failed": 0}
    with sessionmaker_() as db:
        live = select(ServiceInstance.id).where(ServiceInstance.heartbeat_at >= cutoff)
        orphans = db.execute(
            select(Run.id, Run.runner, Run.status, Run.executions, Run.user_id, Run.lab_id, Run.experiment_id,
                   Run.parameters, Run.inputs)
            .where(Run.status.in_(ACTIVE),
                   or_(Run.runner.is_(None), (Run.runner != QUEUE_OWNER) & Run.runner.not_in(live)))
            .order_by(Run.id)).all()
        for o in orphans:
            executions = (o.executions or 0) + (o.status == STATUS_RUNNING)  # a run that started was executed
            if executions > settings.queue_retries:
                values = {"status": STATUS_FAILED, "error": retried_out_message(executions), "finished_at": utcnow()}
            else:
                values = {"status": STATUS_QUEUED, "runner": executor.owner, "progress": 0.0, "started_at": None}
            unchanged = [Run.id == o.id, Run.status == o.status,
                         Run.runner.is_(None) if o.runner is None else Run.runner == o.runner]
            if db.execute(update(Run).where(*unchanged).values(executions=executions, **values)
                          .execution_options(synchronize_session=False)).rowcount:
                counts["requeued" if values["status"] == STATUS_QUEUED else "failed"] += 1
                if values["status"] == STATUS_QUEUED:
                    taken.append(o)
        db.execute(delete(ServiceInstance).where(ServiceInstance.heartbeat_at < cutoff))
        db.commit()
    for o in taken:
        _start_again(sessionmaker_, settings, executor, o)
    if any(counts.values()):
        log.warning("runs of a stopped server: %(requeued)d taken over, %(failed)d failed after their retry", counts)
    return counts


def _start_again(sessionmaker_: sessionmaker[Session], settings: Settings, executor: Executor, o) -> None:
    """Hand a taken-over run to the executor; failed with the reason when that cannot be done."""
    try:
        lab = get_lab(o.lab_id)
        experiment = lab.experiment(o.experiment_id)
        payload = make_payload(o.id, lab, experiment.id, o.parameters or {}, o.inputs or {},
                               settings.max_output_points, owner=o.user_id)
        executor.start(o.id, payload, getattr(experiment, "wall_time_s", None))
    except (LabError, ExecutorUnavailable) as exc:
        store_outcome(sessionmaker_, o.id, {"status": STATUS_FAILED, "finished_at": utcnow(),
                                            "error": f"could not be run again after its server stopped: {exc}"})


class InstanceHeartbeat:
    """This process's ``service_instances`` row, beaten by a daemon thread until :meth:`stop`."""

    def __init__(self, sessionmaker_: sessionmaker[Session], interval_s: float, stale_after_s: float | None = None,
                 sweep: Callable[[], Any] | None = None):
        self.sessionmaker = sessionmaker_
        self.interval_s = interval_s
        # Also sweep (``sweep()``, every stale_after_s): a process that crashed and came back within
        # stale_after_s did not take over its old runs at start (its old row still looked live); a later
        # sweep does.
        self.stale_after_s, self.sweep = stale_after_s, sweep
        self.id = f"{socket.gethostname()[:40]}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        with sessionmaker_() as db:
            db.add(ServiceInstance(id=self.id, host=socket.gethostname()[:255], pid=os.getpid()))
            db.commit()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="vdlab-instance-heartbeat", daemon=True)
        self._thread.start()

    def beat(self) -> None:
        with self.sessionmaker() as db:
            n = db.execute(update(ServiceInstance).where(ServiceInstance.id == self.id)
                           .values(heartbeat_at=utcnow())).rowcount
            if not n:  # removed as stale by another process (we were paused): be known again
                db.add(ServiceInstance(id=self.id, host=socket.gethostname()[:255], pid=os.getpid()))
            db.commit()

    def _loop(self) -> None:
        last_sweep = time.monotonic()
        while not self._stop.wait(self.interval_s):
            try:
                self.beat()
                if self.sweep and self.stale_after_s and time.monotonic() - last_sweep >= self.stale_after_s:
                    last_sweep = time.monotonic()
                    self.sweep()
            except Exception:  # noqa: BLE001 - a database hiccup must not end the heartbeat
                log.exception("instance heartbeat failed")

    def stop(self) -> None:
        """End the heartbeat and remove the row (a clean shutdown has failed its own runs already)."""
        self._stop.set()
        self._thread.join(self.interval_s + 5)
        try:
            with self.sessionmaker() as db:
                db.execute(delete(ServiceInstance).where(ServiceInstance.id == self.id))
                db.commit()
        except Exception:  # noqa: BLE001
            log.exception("could not remove service instance %s", self.id)
