"""Where runs execute, behind one small interface; chosen by configuration, unseen by labs and routers.

* ``embedded`` (default): an in-process pool of worker processes; ``make run`` needs nothing else.
* ``redis_queue``: a queue on Redis, chosen when ``VDLAB_QUEUE_URL`` (redis://...) is set; ``vdlab worker``
  (``queue_worker``) executes the runs on any machine that reaches the database and Redis.

Both execute a run with the same code (``backend.executors.job``: payload, execution, stored outcome).
``backend.runs.RunService`` validates, caches and creates the Run row, then hands the payload to
``executor.start``; ``GET /runs/{id}`` and ``POST /runs?wait=S`` ask the executor for what only it
knows (live progress of the embedded pool, the wake-up when a run finishes).
"""

from __future__ import annotations

from typing import Any, Protocol

from sqlalchemy.orm import Session, sessionmaker

from backend.config import Settings


class ExecutorUnavailable(Exception):
    """The run could not be handed over (shutting down, the queue unreachable): the Run row is failed
    with ``message`` and the client told ``status_code`` (+ Retry-After when ``retry_after`` is set)."""

    def __init__(self, message: str, *, status_code: int = 503, retry_after: int | None = None):
        super().__init__(message)
        self.message, self.status_code, self.retry_after = message, status_code, retry_after


class Executor(Protocol):
    owner: str  # Run.runner of the runs it executes ("queue", or this process's service-instance id)
    stats: dict[str, int]

    def start(self, run_id: int, payload: dict[str, Any], wall_limit_s: float | None) -> None:
        """Hand a stored, queued run over for execution; raises ExecutorUnavailable."""

    async def wait_outcome_async(self, run_id: int, timeout: float) -> dict[str, Any] | None:
        """Wait up to ``timeout`` s without a thread; the stored outcome if known, else None (read the row)."""

    def live_progress(self, run_id: int) -> float | None:
        """Progress known in memory beyond the Run row (None: the row is the truth)."""

    def live_status(self, run_id: int) -> str | None:
        """Status known in memory beyond the Run row (None: the row is the truth)."""

    def shutdown(self) -> None: ...


def executor_for(settings: Settings, sessionmaker_: sessionmaker[Session], **options: Any) -> Executor:
    """The queue when ``settings.queue_url`` is set, else the embedded pool."""
    if settings.queue_url:
        from backend.executors.redis_queue import QueueExecutor

        return QueueExecutor(settings, sessionmaker_)
    from backend.executors.embedded import EmbeddedExecutor

    return EmbeddedExecutor(settings, sessionmaker_, **options)
