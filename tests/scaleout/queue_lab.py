"""A test lab for the queue tests: runs that take wall time, get stuck in C code, or crash their process.

Importable by a `vdlab worker` subprocess started with the repository on PYTHONPATH: the payload names
this module (backend.executors.job.resolve_lab), so the worker finds the lab without a registry entry.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np

from labs.base import Dataset, Experiment, ExperimentInputs, Lab, Metric, ParameterSet, Result, Series, param


class QueueParams(ParameterSet):
    gain: float = param(2.0, unit="-", description="static gain", gt=0, le=50)


class SleepInputs(ExperimentInputs):
    seconds: float = param(0.5, unit="s", description="wall time to sleep", ge=0, le=600)
    steps: int = param(5, unit="-", description="progress steps", ge=1, le=1000)


def sleep_run(p: QueueParams, i: SleepInputs, progress) -> Result:
    for k in range(i.steps):
        time.sleep(i.seconds / i.steps)
        progress((k + 1) / i.steps)
    t = np.linspace(0.0, 1.0, 11)
    return Result(metrics={"slept": Metric(i.seconds, "s"), "gain": Metric(p.gain, "-")},
                  datasets=[Dataset("time", Series("time", "s", t), [Series("y", "-", p.gain * t)])])


def stuck_run(p: QueueParams, i: SleepInputs, progress) -> Result:
    # Like a numba / scipy kernel that never returns to Python bytecode: a timeout alarm in the process
    # would be blocked, so only a SIGKILL from outside stops this.
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
    time.sleep(i.seconds)
    return Result(metrics={"slept": Metric(i.seconds, "s")})


class NoInputs(ExperimentInputs):
    pass


def crash_run(p, i, progress) -> Result:
    os._exit(3)  # a segfault or the OOM killer looks like this to the worker


def boom_run(p, i, progress) -> Result:
    raise ZeroDivisionError("the model divided by zero")


QUEUE_LAB = Lab(
    id="test-queue",
    title="Queue test lab",
    summary="runs that sleep, get stuck or crash",
    version="1",
    parameters=QueueParams,
    experiments=[
        Experiment("sleep", "Sleep", "sleeps with progress", SleepInputs, sleep_run),
        Experiment("stuck", "Stuck", "sleeps with the timeout alarm blocked", SleepInputs, stuck_run),
        Experiment("crash", "Crash", "kills its process", NoInputs, crash_run),
        Experiment("boom", "Failing model", "raises", NoInputs, boom_run),
    ],
    tasks=[],
)
