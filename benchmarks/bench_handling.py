"""Handling-lab benchmarks: medians of repeats, with a baseline measured in the same run.

Bars (issue 10): trim plus linearisation <= 0.5 s; a 500-point Bode of both models <= 50 ms;
a steady-cornering run <= 1 s; a 5 s step steer <= 1 s. The time responses run the compiled
right-hand side (models/vehicles/handling_kernel.py, numba, cached on disk); the warm-up call of each
case loads it, so a process's very first step steer also pays that load (printed below the table).
Baseline: 10^5 iterations of a scalar Python loop (the interpreter's speed on this machine), so the
ratios (CPU time over the baseline's CPU time) compare across machines. Wall and CPU medians are both
printed: on a shared machine the wall time includes the other processes. Every "cold" case starts
with no cached trim or linearisation.
Run: .venv/bin/python benchmarks/bench_handling.py [repeats]
"""

from __future__ import annotations

import math
import os
import statistics
import sys
import time

import numpy as np

import labs.handling_linear as H
from models.linear import bode
from models.vehicles.handling_car import linearise_car, trim_car

REPEATS = int(sys.argv[1]) if len(sys.argv) > 1 else 9


def median_time(fn, repeats: int = REPEATS) -> float:
    """Median wall time; the median CPU time of this process is kept in ``median_time.last_cpu``
    (less sensitive to the other processes on a shared machine, which the wall time includes)."""
    fn()  # warm up (imports, first calls)
    ts, cs = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    median_time.last_cpu = statistics.median(cs)
    return statistics.median(ts)


def baseline() -> None:
    x = 0.0
    for k in range(100_000):
        x += k * 1e-9


def cold(fn):
    def run():
        H._straight.cache_clear()
        H._linear.cache_clear()
        H._effective_steering_ratio.cache_clear()
        return fn()
    return run


def main() -> None:
    p = H.HandlingParameters()
    car = H.car_parameters(p)
    lin = H._vehicle_outputs(linearise_car(trim_car(car, 30.0)).sys)
    bike = H.reference_bicycle(p).state_space(30.0)
    w = np.logspace(-1, 2.5, 500)

    def both_bodes():
        for out in ("yaw_rate", "lateral_acceleration"):
            bode(lin, w, 0, out)
            bode(bike, w, 0, out)

    def yaw_bodes():
        bode(lin, w, 0, "yaw_rate")
        bode(bike, w, 0, "yaw_rate")

    t0 = time.perf_counter()
    H.LAB.run("step-steer", p.model_dump(), {"duration": 5.0})  # first in this process: loads the kernel
    first_step = time.perf_counter() - t0
    rows = []

    def case(name, fn, bar, repeats=REPEATS):
        t = median_time(fn, repeats)
        rows.append((name, t, median_time.last_cpu, bar))

    case("baseline: 1e5 scalar loop iterations", baseline, None)
    t_base, c_base = rows[0][1], rows[0][2]
    for name, fn, bar, *rep in [
        ("trim + linearisation (31 states), 30 m/s", lambda: linearise_car(trim_car(car, 30.0)), 0.5),
        ("500-point Bode r/delta_H, both models", yaw_bodes, 0.050),
        ("500-point Bode r and a_y, both models", both_bodes, None),
        ("steady-cornering run (cold, lab)", cold(lambda: H.LAB.run(
            "steady-cornering", p.model_dump(), {"speed": 30.0, "steering_wheel_angle": 10.0})), 1.0),
        ("5 s step steer (cold, lab, 251 samples)", cold(lambda: H.LAB.run(
            "step-steer", p.model_dump(), {"duration": 5.0})), 1.0),
        ("5 s step steer (trim cached: the integration)", lambda: H.LAB.run(
            "step-steer", p.model_dump(), {"duration": 5.0}), None),
        ("sine steer on ice, 4 s (trim cached)", lambda: H.LAB.run("sine-steer", p.model_dump(), {}), None),
        ("linearise experiment (cold, 300-point Bode)", cold(lambda: H.LAB.run(
            "linearise", p.model_dump(), {})), None),
        ("driver-loop experiment, 3 preview times", lambda: H.LAB.run("driver-loop", p.model_dump(), {}), None),
        ("reference answers of one parameter set (cold)", cold(lambda: H.LAB.reference_answers(
            p.model_dump())), None, max(3, REPEATS // 3)),
    ]:
        case(name, fn, bar, *rep)
    print(f"first step steer in this process (compiled kernel loaded from its cache, or compiled): "
          f"{first_step * 1e3:.0f} ms wall")
    print(f"load average: {', '.join(f'{x:.2f}' for x in os.getloadavg())}; repeats {REPEATS}")
    print(f"{'case':50s} {'wall':>10s} {'cpu':>10s} {'bar':>8s} {'ratio':>8s}  ok (wall)")
    for name, t, c, bar in rows:
        ratio = c / c_base  # CPU over CPU: the least load-dependent comparison
        ok = "" if bar is None else ("yes" if t <= bar else "NO")
        print(f"{name:50s} {t * 1e3:8.2f}ms {c * 1e3:8.2f}ms {'' if bar is None else f'{bar * 1e3:.0f}ms':>8s} "
              f"{ratio:8.2f}  {ok}")


if __name__ == "__main__":
    main()
