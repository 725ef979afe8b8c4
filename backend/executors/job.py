"""One run's job: its payload, what executing it means, and how its outcome is stored.

Shared by every executor (``embedded`` and ``redis_queue``), so a run computes and is stored the same
way whichever one runs it: resolve the lab, run the experiment with a progress callback, check the
output size, summarize + pack the result, and store the outcome with one UPDATE of the Run row that
applies only while the row is still queued or running (a run finished once stays as it was stored).
"""

from __future__ import annotations

import functools
import importlib
import time
import traceback
from datetime import datetime, timezone
from typing import Any, Callable, Mapping

from pydantic import ValidationError
from sqlalchemy import Update, bindparam, update
from sqlalchemy.orm import Session, sessionmaker

from backend.db.tables import Run
from labs import get_lab
from labs.base import Lab

STATUS_QUEUED, STATUS_RUNNING, STATUS_DONE, STATUS_FAILED = "queued", "running", "done", "failed"
ACTIVE = (STATUS_QUEUED, STATUS_RUNNING)
PROGRESS_DB_INTERVAL_S = 0.5  # progress reaches the Run row at most this often
PROGRESS_SEND_INTERVAL_S = 0.1  # a lab's progress callback is passed on at most this often
RUNNING_WRITE_DELAY_S = 0.5  # a run going longer than this is marked running in the database


def utcnow() -> datetime:
    return datetime.now(timezone.utc)


def lab_module_of(lab: Lab) -> str | None:
    """The module that defines the lab's run functions (the worker imports it to find the lab)."""
    for e in lab.experiments:
        module = getattr(e.run, "__module__", None)
        if module:
            return module
    return None


def make_payload(run_id: int, lab: Lab, experiment_id: str, parameters: Mapping[str, Any],
                 inputs: Mapping[str, Any], max_points: int, owner: int | None = None) -> dict[str, Any]:
    """Everything a worker needs, as plain JSON-able data (it crosses a pipe or the queue); ``owner``
    (the user id) is what the queue shares fairly by."""
    return {"run_id": run_id, "lab": lab.id, "module": lab_module_of(lab), "experiment": experiment_id,
            "parameters": dict(parameters), "inputs": dict(inputs), "max_points": int(max_points), "owner": owner}


def wall_limit(settings, experiment_limit_s: float | None) -> float:
    """A run's wall-time limit: the setting (``run_wall_time_s``), or the experiment's own when larger."""
    return max(settings.run_wall_time_s, experiment_limit_s or 0.0)


def wall_time_message(limit_s: float) -> str:
    return (f"stopped after {limit_s:g} s: the wall-time limit of one run (VDLAB_RUN_WALL_TIME_S); "
            "ask for a shorter duration or a coarser setting")


def resolve_lab(lab_id: str, module_name: str | None) -> Lab:
    """The lab by id: looked up in the module that defines its run functions (so a lab defined
    outside ``labs/``, e.g. in a test module, works), else in the registry ``labs.get_lab``."""
    if module_name:
        try:
            module = importlib.import_module(module_name)
        except Exception:  # noqa: BLE001 - fall back to the registry
            module = None
        for value in vars(module).values() if module else ():
            if isinstance(value, Lab) and value.id == lab_id:
                return value
    return get_lab(lab_id)


def import_labs() -> None:
    """Import every lab (numpy, scipy, control...) once, before the first job: each process that
    executes runs calls this at start, and processes forked from it start with them loaded."""
    try:
        import labs

        labs.registry()
    except Exception:  # noqa: BLE001 - a broken lab must not take the worker down
        traceback.print_exc()


def warm_up_labs() -> list[str]:
    """Run each lab's ``warm_up`` experiment once with its defaults (``Lab.warm_up``), so the compiled
    kernels are loaded in this process and every process forked from it; returns what ran. Not for the
    embedded pool: its workers live long, and only their first run pays the loading."""
    import labs

    done = []
    for lab in labs.registry().values():
        if lab.warm_up is None:
            continue
        try:
            lab.run(lab.warm_up, {}, {})
            done.append(f"{lab.id}/{lab.warm_up}")
        except Exception:  # noqa: BLE001 - a failing warm-up only costs speed; the runs report errors
            traceback.print_exc()
    return done


def execute(payload: Mapping[str, Any], progress: Callable[[float], None],
            started: Callable[[], None] = lambda: None) -> dict[str, Any]:
    """Run one payload; returns the outcome ``{"status", "error", "summary", "blob", "wall_time_s"}``.

    ``started()`` is called once the lab is loaded, just before the experiment runs (not at all when
    the lab cannot be loaded); ``progress(f)`` at most every PROGRESS_SEND_INTERVAL_S with f in 0..1.
    A lab exception is a failed outcome, never an exception.
    """
    from backend.results import pack, summarize

    try:
        lab = resolve_lab(payload["lab"], payload.get("module"))
        lab.experiment(payload["experiment"])  # raises a clear LabError
    except Exception as exc:  # noqa: BLE001
        return failed(f"could not load the lab: {type(exc).__name__}: {exc}", 0.0)
    started()
    last = [time.monotonic(), -1.0]  # the first progress after an interval: most runs end before it

    def throttled(fraction: float) -> None:
        try:
            f = min(1.0, max(0.0, float(fraction)))
        except (TypeError, ValueError):
            return
        now = time.monotonic()
        if now - last[0] >= PROGRESS_SEND_INTERVAL_S and abs(f - last[1]) >= 0.005:
            last[0], last[1] = now, f
            progress(f)

    t0 = time.perf_counter()
    try:
        result = lab.run(payload["experiment"], payload["parameters"], payload["inputs"], throttled)
        n = result.n_points()
        if n > payload["max_points"]:
            return failed(f"the result has {n} numbers, more than the limit of {payload['max_points']} per run "
                          "(VDLAB_MAX_OUTPUT_POINTS); ask for a shorter duration, a coarser output step or "
                          "fewer sweep values", time.perf_counter() - t0)
        summary = summarize(result)
        blob = pack(result)
        return {"status": STATUS_DONE, "error": None, "summary": summary, "blob": blob,
                "wall_time_s": time.perf_counter() - t0}
    except Exception as exc:  # noqa: BLE001 - a lab exception is a failed run, never a crash
        if type(exc).__name__ == "JobTimeoutException":  # the queue's wall-time limit: not the lab's fault
            raise
        text = str(exc)
        if isinstance(exc, ValidationError):
            text = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())
        traceback.print_exc()
        return failed(f"the experiment failed: {type(exc).__name__}: {text}", time.perf_counter() - t0)


def failed(error: str, wall_time_s: float | None = None) -> dict[str, Any]:
    return {"status": STATUS_FAILED, "error": error, "summary": None, "blob": None, "wall_time_s": wall_time_s}


def outcome_values(outcome: Mapping[str, Any], started_at: datetime | None) -> dict[str, Any]:
    """The Run columns an outcome sets (the dict that waiters of ?wait=S are given as well)."""
    finished = utcnow()
    status = outcome["status"]
    values: dict[str, Any] = {"status": status, "finished_at": finished, "error": outcome.get("error"),
                              "started_at": started_at or finished}
    if outcome.get("wall_time_s") is not None:
        values["wall_time_s"] = float(outcome["wall_time_s"])
    if status == STATUS_DONE:
        summary = outcome.get("summary") or {}
        values.update(progress=1.0, summary=outcome.get("summary"), metrics=summary.get("metrics"),
                      data=outcome.get("blob"))
    return values


@functools.lru_cache(maxsize=32)
def _update_unfinished(columns: tuple[str, ...], count_execution: bool) -> Update:
    """``UPDATE runs SET <columns> WHERE id = :run_id AND status IN (queued, running)``, built once per
    set of columns: building the SQL expression anew for every run cost more CPU than executing it,
    and every run is written through here at least once."""
    table = Run.__table__
    values: dict[str, Any] = {c: bindparam(f"set_{c}", type_=table.c[c].type) for c in columns}
    if count_execution:
        values["executions"] = table.c.executions + 1
    return update(table).where(table.c.id == bindparam("run_id"), table.c.status.in_(ACTIVE)).values(**values)


def _write_unfinished(sessionmaker_: sessionmaker[Session], run_id: int, values: Mapping[str, Any],
                      count_execution: bool = False) -> bool:
    """Apply ``values`` to the Run row while it is unfinished, committed; True when a row was changed."""
    statement = _update_unfinished(tuple(sorted(values)), count_execution)
    with sessionmaker_() as db:
        n = db.connection().execute(statement, {"run_id": run_id, **{f"set_{k}": v for k, v in values.items()}}).rowcount
        db.commit()
    return bool(n)


def store_outcome(sessionmaker_: sessionmaker[Session], run_id: int, values: Mapping[str, Any], *,
                  count_execution: bool = False) -> bool:
    """One UPDATE, no read first, committed before anyone hears of it (a run reported done is
    stored); only over an unfinished row. True when this call finished the run.

    ``count_execution``: add this execution to ``Run.executions`` in the same UPDATE (the embedded
    pool, which never retries, counts a run's one execution when it ends; the queue counts each
    execution as it starts, see :func:`claim`)."""
    return _write_unfinished(sessionmaker_, run_id, values, count_execution)


def update_active(sessionmaker_: sessionmaker[Session], run_id: int, **values: Any) -> bool:
    """Progress or status "running" of an unfinished run (a late write never touches a finished one)."""
    return _write_unfinished(sessionmaker_, run_id, values)


def claim(sessionmaker_: sessionmaker[Session], run_id: int) -> bool:
    """Count one more execution of a run that is still unfinished; False when it is finished
    already (a retry of a run that was stored, or failed meanwhile): then it must not run again.

    Atomic in the database (``executions = executions + 1`` in the UPDATE), so two workers that
    both start the same run are both counted."""
    return _write_unfinished(sessionmaker_, run_id, {}, count_execution=True)
