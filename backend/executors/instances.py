"""Who owns an embedded run, and the start-up clean-up that fails only runs nobody owns any more.

A process with an embedded pool registers a ``service_instances`` row and beats in it every
``instance_heartbeat_s``; its runs carry ``Run.runner`` = that row's id. When a process starts, it fails
the active runs whose owner has not beaten for ``instance_stale_s`` (or has no row: runs older than
owners, or a crashed process whose row was removed), never the runs of another live process. Runs
owned by the queue (``Run.runner == "queue"``) are left to the queue's own recovery (queue_worker).
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
import uuid
from datetime import timedelta

from sqlalchemy import delete, or_, select, update
from sqlalchemy.orm import Session, sessionmaker

from backend.db.tables import Run, ServiceInstance
from backend.executors.job import ACTIVE, STATUS_FAILED, utcnow

log = logging.getLogger("vdlab.runs")

QUEUE_OWNER = "queue"
LEFTOVER_MESSAGE = "server restarted before the run finished; submit it again"


def fail_orphaned_runs(sessionmaker_: sessionmaker[Session], stale_after_s: float) -> int:
    """Fail the active embedded runs whose owner stopped beating; forget stale instances. Returns the count."""
    cutoff = utcnow() - timedelta(seconds=stale_after_s)
    with sessionmaker_() as db:
        live = select(ServiceInstance.id).where(ServiceInstance.heartbeat_at >= cutoff)
        n = db.execute(
            update(Run).where(Run.status.in_(ACTIVE),
                              or_(Run.runner.is_(None), (Run.runner != QUEUE_OWNER) & Run.runner.not_in(live)))
            .values(status=STATUS_FAILED, error=LEFTOVER_MESSAGE, finished_at=utcnow())
            .execution_options(synchronize_session=False)
        ).rowcount
        db.execute(delete(ServiceInstance).where(ServiceInstance.heartbeat_at < cutoff))
        db.commit()
    if n:
        log.warning("marked %d unfinished run(s) of a stopped server as failed", n)
    return n


class InstanceHeartbeat:
    """This process's ``service_instances`` row, beaten by a daemon thread until :meth:`stop`."""

    def __init__(self, sessionmaker_: sessionmaker[Session], interval_s: float, stale_after_s: float | None = None):
        self.sessionmaker = sessionmaker_
        self.interval_s = interval_s
        # Also sweep now and then: a process that crashed and came back within stale_after_s did not
        # fail its old runs at start (its old row still looked live); a later sweep does.
        self.stale_after_s = stale_after_s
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
                if self.stale_after_s and time.monotonic() - last_sweep >= self.stale_after_s:
                    last_sweep = time.monotonic()
                    fail_orphaned_runs(self.sessionmaker, self.stale_after_s)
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
