"""A student's parameter draw (values and reference answers) computed outside the web process.

Why: the reference answers of a lab may simulate (truck-braking, awd-coupling: ~3 s of CPU per
student). Computed in the request of a student's first open, each held an admission slot (and the
GIL) for that long: 30 students opening an AWD assignment at once took 96 s, and every other request
of the class (``/auth/me``, polls) got 503s meanwhile. Here the draw runs in a small process pool of
its own, and that request gives its slot back while it waits (``backend.api.assignments``
``my_parameter_set``), as ``POST /runs?wait=`` does. Every other reference computation of the app
(re-roll, manual values, CSV import) runs here too, through :func:`reference_answers`.

Why not the run executor: its jobs are runs with a Run row and a stored result; a draw is neither,
and it must work the same whether runs go to the embedded pool or to RQ workers elsewhere.
"""

from __future__ import annotations

import asyncio
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from fastapi.concurrency import run_in_threadpool

from backend.errors import ApiError
from backend.executors.job import lab_module_of, resolve_lab
from labs.base import Lab, LabError


class ReferencePool:
    """``workers`` processes for parameter draws, started on first use (see :func:`pool_for`)."""

    def __init__(self, workers: int):
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()

    def _executor(self) -> ProcessPoolExecutor:
        with self._lock:
            if self._pool is None:
                from backend.executors.embedded import worker_context

                # The run workers' context: forked from the same fork server, with numpy, scipy and
                # control already imported.
                self._pool = ProcessPoolExecutor(self.workers, mp_context=worker_context(),
                                                 initializer=_exit_with, initargs=(os.getpid(),))
            return self._pool

    async def draw(self, lab: Lab, secret: str, assignment_id: int, overrides: dict[str, Any], student_id: int,
                   roll: int) -> tuple[str, dict, dict]:
        """``backend.params.draw_for`` for these arguments, in a pool process; its ApiError re-raised here."""
        from backend.params import draw_for

        loop = asyncio.get_running_loop()
        outcome = await loop.run_in_executor(self._executor(), _draw_in_process, lab.id, lab_module_of(lab),
                                             secret, assignment_id, overrides, student_id, roll)
        if outcome[0] == "unresolvable":
            return await run_in_threadpool(draw_for, lab, secret, assignment_id, overrides, student_id, roll)
        return _drawn(outcome)

    def draw_many(self, lab: Lab, secret: str, assignment_id: int, overrides: dict[str, Any],
                  student_ids: list[int], roll: int) -> list[tuple[str, dict, dict]]:
        """Blocking (from a request thread, which then leaves the GIL to the others): the draws of many
        students, in parallel over the pool's processes. An ApiError of one is raised here."""
        from backend.params import draw_for

        module = lab_module_of(lab)
        jobs = [self._executor().submit(_draw_in_process, lab.id, module, secret, assignment_id, overrides, sid, roll)
                for sid in student_ids]
        out = []
        for sid, job in zip(student_ids, jobs):
            outcome = job.result()
            out.append(draw_for(lab, secret, assignment_id, overrides, sid, roll) if outcome[0] == "unresolvable"
                       else _drawn(outcome))
        return out

    def answers(self, lab: Lab, values: dict[str, Any]) -> dict[str, Any]:
        """Blocking: ``lab.reference_answers(values)`` in a pool process (see :func:`reference_answers`)."""
        kind, *rest = self._executor().submit(_answers_in_process, lab.id, lab_module_of(lab), values).result()
        if kind == "unresolvable":
            return lab.reference_answers(values)
        if kind == "raised":
            raise rest[0]
        return rest[0]


_pools: dict[int, ReferencePool] = {}
_pools_lock = threading.Lock()
_serving: ReferencePool | None = None  # the pool of this process's app, if it has one


def serving() -> ReferencePool | None:
    return _serving


def serve_from(pool: ReferencePool) -> None:
    """Make ``pool`` the one :func:`reference_answers` uses in this process (``backend.app`` does)."""
    global _serving
    _serving = pool


def reference_answers(lab: Lab, values: dict[str, Any]) -> dict[str, Any]:
    """``lab.reference_answers(values)``: in the app's pool when this process has one (a request thread
    waits without holding the GIL: a teacher's re-roll, CSV import or "generate all" of a simulating lab
    no longer stalls the web process), else here (the CLI, the pool's own processes)."""
    pool = _serving
    return lab.reference_answers(values) if pool is None else pool.answers(lab, values)


def pool_for(workers: int) -> ReferencePool:
    """One pool per process (and size): its processes outlive an app, and a process that builds many
    apps (the tests) does not start new ones for each. Python stops them at exit."""
    with _pools_lock:
        return _pools.setdefault(workers, ReferencePool(workers))


def _drawn(outcome: tuple) -> tuple[str, dict, dict]:
    """A pool process's answer to a draw: (seed, values, answers), or its ApiError raised here (an
    ApiError does not pickle: its __init__ takes more than the message). "unresolvable" (a lab that
    process cannot find by its id and module, such as one built inside a test) is the caller's to
    draw in this process, as before the pool."""
    kind, *rest = outcome
    if kind == "error":
        status, message, fields = rest
        raise ApiError(status, message, fields=fields)
    seed, values, answers = rest
    return seed, values, answers


def _exit_with(server_pid: int) -> None:
    """In each pool process: end when the process that owns the pool is gone. A pool process waits on a
    queue whose writing end it holds itself, so it never sees its owner die (after a kill -9 of
    ``vdlab serve`` its pool processes, the fork server and the resource tracker stayed behind)."""
    def watch() -> None:
        while True:
            time.sleep(1.0)
            try:
                os.kill(server_pid, 0)
            except ProcessLookupError:
                os._exit(0)
            except PermissionError:  # the pid now belongs to another user's process: ours is gone
                os._exit(0)

    threading.Thread(target=watch, name="vdlab-reference-watch", daemon=True).start()


def _lab_here(lab_id: str, lab_module: str | None) -> Lab | None:
    """In a pool process: the lab the request meant (found by id in its module or the registry), or
    None when this process cannot find that very lab."""
    try:
        lab = resolve_lab(lab_id, lab_module)
    except LabError:
        return None
    # the registry's lab of that id is not the one the request meant
    return None if lab_module and lab_module_of(lab) != lab_module else lab


def _answers_in_process(lab_id: str, lab_module: str | None, values: dict[str, Any]) -> tuple:
    lab = _lab_here(lab_id, lab_module)
    if lab is None:
        return ("unresolvable",)
    try:
        return ("ok", lab.reference_answers(values))
    except Exception as exc:  # noqa: BLE001 - given back to the caller as it was raised
        # A built-in exception (ZeroDivisionError, a math domain ValueError...) pickles as it is; any
        # other is raised again by computing in the caller's process.
        return ("raised", exc) if type(exc).__module__ == "builtins" else ("unresolvable",)


def _draw_in_process(lab_id: str, lab_module: str | None, secret: str, assignment_id: int,
                     overrides: dict[str, Any], student_id: int, roll: int) -> tuple:
    from backend.params import draw_for

    lab = _lab_here(lab_id, lab_module)
    if lab is None:
        return ("unresolvable",)
    try:
        return ("ok", *draw_for(lab, secret, assignment_id, overrides, student_id, roll))
    except ApiError as exc:
        return ("error", exc.status_code, exc.detail, exc.fields)
